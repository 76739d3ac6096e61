"""
Waypoint path management: validation, segment switching, progress (MATH.md §6).

A path is a list of waypoints ``p_0 … p_N`` (NED, metres) followed segment by segment.
:func:`validate_waypoints` checks a candidate path and merges consecutive duplicates;
:class:`PathManager` holds the active segment ``k`` (``p_k -> p_{k+1}``) and advances it
when the vehicle passes the segment end along the track, ``x_e >= l_k - R``, where
``x_e`` is the projection of ``p - p_k`` on the segment's unit direction ``u``.

This one rule is both rules of MATH.md §6: the sphere of acceptance ``|p_{k+1} - p| <= R``
is implied by it. With ``p_{k+1} = p_k + l_k u`` and ``|u| = 1``,
``x_e = (p - p_k)·u = l_k + (p - p_{k+1})·u >= l_k - |p - p_{k+1}|`` (Cauchy-Schwarz),
so inside the sphere ``x_e >= l_k - R``: the sphere can never switch where the along-track
rule does not, and a separate sphere test would be dead code. A vehicle that misses the
sphere still switches once it is abreast of the segment end.

In ``planar`` mode the rule uses only the horizontal coordinates (x, y) (the same proof
holds in the plane): this is for the horizontal guidance mode, where the vehicle's depth
need not match the waypoints' depth.

With a ``turn_radius`` R_t > 0 each corner is rounded by a circular fillet
(:mod:`~quatlos_ros.guidance.fillets`, MATH.md §9.2–9.4): the vehicle switches to segment
k + 1 where the fillet starts (a half-plane through the entry tangent point, no angle),
follows the arc, and leaves it at the half-plane through its exit point. On an arc the
progress names a virtual segment (the foot point and the arc's unit tangent there) for the
law to follow, so every law applies unchanged; the errors are then measured from the arc.

:meth:`PathManager.update` costs O(1) amortised whatever the path length: the segment
index only moves forward, and every per-segment quantity (unit direction, length,
remaining length after the segment) is precomputed once per path.
"""

from dataclasses import dataclass
import enum
import math
from typing import List, Optional, Sequence, Tuple

import numpy as np

from quatlos_ros.guidance import fillets as fillet

Point = Tuple[float, float, float]

#: What the path manager does after the last waypoint (MATH.md §6): ``'stop'`` reports
#: the path complete and holds the last course, ``'extrapolate'`` keeps following the
#: last segment's line. The one definition (guidance and the node import it).
END_BEHAVIORS = ('stop', 'extrapolate')

#: Largest plausible |coordinate| of a waypoint or a vehicle position, m: 1e9 m, a million
#: km, more than any vehicle travels. Anything beyond is corrupt, not a path: the squares
#: in the geometry would lose precision or overflow (1e155 squared is inf), while at 1e9 m
#: a float still resolves 0.2 µm. The package's one limit (odometry is checked against it).
MAX_COORDINATE = 1.0e9

# At most this many merge warnings are listed one by one; the rest are summarised.
_MAX_MERGE_WARNINGS = 10


class PathRejected(ValueError):
    """
    A candidate path that cannot be followed; the previous path stays active.

    ``reason`` is a stable code: ``'bad_shape'``, ``'non_finite'``, ``'out_of_range'``,
    ``'too_few_waypoints'`` or ``'acceptance_radius_too_large'``; ``str(error)`` is the
    human-readable explanation.
    """

    def __init__(self, reason: str, message: str) -> None:
        """Create the error with its reason code and message."""
        super().__init__(message)
        self.reason = reason

    def __reduce__(self) -> Tuple[type, Tuple[str, str]]:
        """Pickle as (reason, message): a sweep's worker process raises it to the parent."""
        return PathRejected, (self.reason, str(self))


class PathState(str, enum.Enum):
    """State of the path manager."""

    IDLE = 'idle'
    FOLLOWING = 'following'
    COMPLETE = 'complete'


@dataclass(frozen=True, slots=True)
class PathProgress:
    """
    Result of one :meth:`PathManager.update`.

    ``segment`` is the active segment index ``k`` (``wp_from = p_k``, ``wp_to = p_{k+1}``,
    NED m); after completion it stays on the last segment. ``switched`` is true when this
    update advanced the segment or completed the path. ``distance_to_go`` (m) is the
    remaining length of the path flown (the fillets included, MATH.md §9.3), ``max(l_k -
    x_e, 0)`` plus the later segments' lengths without fillets (horizontal lengths in
    planar mode), and 0 once complete.

    ``turning`` is true on a fillet (the arc at ``wp_from``, MATH.md §9.3);
    ``track_from`` and ``track_to`` are the straight line the law follows: the segment
    itself, or on a fillet the foot point and the foot point plus the arc's unit tangent.
    ``along_track_error`` is x_e along the segment (horizontal in planar mode), and on a
    fillet the flown distance to its exit taken from x_e there (so it is continuous when
    the arc gives way to the line).
    """

    state: PathState
    segment: int
    num_segments: int
    wp_from: Point
    wp_to: Point
    switched: bool
    distance_to_go: float
    turning: bool = False
    track_from: Optional[Point] = None
    track_to: Optional[Point] = None
    along_track_error: float = 0.0


def _check_radius(acceptance_radius: float) -> float:
    """Return the radius as a float; raise ``ValueError`` unless finite and > 0."""
    try:
        radius = float(acceptance_radius)
    except (TypeError, ValueError):
        raise ValueError(
            f'acceptance radius must be a number of metres, got {acceptance_radius!r}'
        ) from None
    if not (math.isfinite(radius) and radius > 0.0):
        raise ValueError(f'acceptance radius must be finite and > 0 m, got {radius!r}')
    return radius


def _check_turn_radius(turn_radius: float) -> float:
    """Return the turn radius as a float; raise ``ValueError`` unless finite and >= 0."""
    try:
        radius = float(turn_radius)
    except (TypeError, ValueError):
        raise ValueError(f'turn radius must be a number of metres, got {turn_radius!r}') \
            from None
    if not (math.isfinite(radius) and radius >= 0.0):
        raise ValueError(f'turn radius must be finite and >= 0 m, got {radius!r}')
    return radius


def _label(index: int, prepended: bool) -> str:
    """Name input point ``index`` in messages (point 0 may be the vehicle position)."""
    if not prepended:
        return f'waypoint {index}'
    if index == 0:
        return 'the current position'
    return f'waypoint {index - 1}'


def _validate(waypoints, acceptance_radius: float, merge_tolerance: float,
              prepended: bool) -> Tuple[np.ndarray, List[str]]:
    """Validate ``waypoints``; ``prepended`` means row 0 is the vehicle position."""
    radius = _check_radius(acceptance_radius)
    tolerance = float(merge_tolerance)
    if not (math.isfinite(tolerance) and tolerance >= 0.0):
        raise ValueError(f'merge tolerance must be finite and >= 0 m, got {tolerance!r}')
    try:
        points = np.array(waypoints, dtype=float)
    except (TypeError, ValueError) as error:
        raise PathRejected(
            'bad_shape', f'waypoints must be an N x 3 array of numbers (NED m): {error}'
        ) from None
    if points.size == 0:
        raise PathRejected('too_few_waypoints',
                           'the path is empty: at least 2 waypoints (one segment) needed')
    if points.ndim != 2 or points.shape[1] != 3:
        raise PathRejected(
            'bad_shape',
            f'waypoints must be an N x 3 array (x, y, z NED m), got shape {points.shape}')

    finite = np.isfinite(points)
    if not finite.all():
        row, col = np.argwhere(~finite)[0]
        raise PathRejected(
            'non_finite',
            f'{_label(int(row), prepended)} has a non-finite coordinate '
            f'{"xyz"[col]} = {float(points[row, col])!r}: {points[row].tolist()}')

    too_far = np.abs(points) > MAX_COORDINATE
    if too_far.any():
        row, col = np.argwhere(too_far)[0]
        raise PathRejected(
            'out_of_range',
            f'{_label(int(row), prepended)} has coordinate {"xyz"[col]} = '
            f'{float(points[row, col]):g} m, beyond the plausible {MAX_COORDINATE:g} m')

    warnings: List[str] = []
    if len(points) > 1:
        step = np.sqrt(np.sum(np.diff(points, axis=0) ** 2, axis=1))
        keep = np.concatenate(([True], step > tolerance))
        if not keep.all():
            # Runs of dropped points, each merged into the kept point just before it.
            dropped = np.flatnonzero(~keep)
            breaks = np.flatnonzero(np.diff(dropped) > 1)
            starts = dropped[np.concatenate(([0], breaks + 1))]
            ends = dropped[np.concatenate((breaks, [len(dropped) - 1]))]
            for first, last in zip(starts[:_MAX_MERGE_WARNINGS], ends[:_MAX_MERGE_WARNINGS]):
                into = _label(int(first) - 1, prepended)
                if first == last:
                    what = f'{_label(int(first), prepended)} coincides'
                else:
                    what = (f'{_label(int(first), prepended)} to '
                            f'{_label(int(last), prepended)} coincide')
                warnings.append(f'{what} with {into} (within {tolerance:g} m): '
                                f'merged into {into}')
            if len(starts) > _MAX_MERGE_WARNINGS:
                rest = len(starts) - _MAX_MERGE_WARNINGS
                warnings.append(f'{rest} more group(s) of consecutive duplicate waypoints '
                                f'merged ({len(dropped)} waypoints dropped in all)')
            points = points[keep]

    if len(points) < 2:
        if warnings:
            message = ('all waypoints coincide (within '
                       f'{tolerance:g} m): at least 2 distinct waypoints needed')
        else:
            message = 'only 1 waypoint: at least 2 waypoints (one segment) needed'
        raise PathRejected('too_few_waypoints', message)

    lengths = np.sqrt(np.sum(np.diff(points, axis=0) ** 2, axis=1))
    shortest = int(np.argmin(lengths))
    if radius >= lengths[shortest]:
        raise PathRejected(
            'acceptance_radius_too_large',
            f'acceptance radius {radius:g} m must be smaller than every segment; '
            f'segment {shortest} ({points[shortest].tolist()} -> '
            f'{points[shortest + 1].tolist()}) is {lengths[shortest]:.6g} m long')
    return points, warnings


def validate_waypoints(waypoints, acceptance_radius: float,
                       merge_tolerance: float = 1e-6) -> Tuple[np.ndarray, List[str]]:
    """
    Check a candidate path (MATH.md §6) and return ``(points, warnings)``.

    ``waypoints`` is anything array-like of shape (N, 3), NED metres. Consecutive
    waypoints closer than ``merge_tolerance`` (m) are merged into the first of them, with
    a warning naming the indices. Raises :class:`PathRejected` with reason
    ``'bad_shape'`` (not N x 3 numbers), ``'non_finite'`` (names the waypoint),
    ``'too_few_waypoints'`` (fewer than 2 after merging) or
    ``'acceptance_radius_too_large'`` (``R >=`` the shortest segment; names it and its
    length). Raises ``ValueError`` unless ``acceptance_radius`` (m) is finite and > 0.
    Vectorised: 100,000 waypoints take milliseconds.
    """
    return _validate(waypoints, acceptance_radius, merge_tolerance, prepended=False)


def _position(position, what: str = 'position') -> Point:
    """Return a finite NED position as a float 3-tuple; raise ``ValueError`` otherwise."""
    try:
        x, y, z = position
        p = (float(x), float(y), float(z))
    except (TypeError, ValueError):
        raise ValueError(f'{what} must be 3 numbers (x, y, z NED m), got {position!r}') \
            from None
    if not (math.isfinite(p[0]) and math.isfinite(p[1]) and math.isfinite(p[2])):
        raise ValueError(f'{what} must be finite, got {p!r}')
    return p


class _Geometry:
    """
    Per-segment quantities of one validated path, with its fillets.

    One row per segment, fetched as a list of Python floats only for the active
    segment (so loading a path stays vectorised and an update stays cheap):
    ``ax ay az bx by bz ux uy uz l uhx uhy lh rest rest_h`` with ``a = p_k``,
    ``b = p_{k+1}``, ``u`` the unit direction, ``l`` the length, ``uh``/``lh`` the
    horizontal unit direction (zero for a vertical segment) and length, and
    ``rest``/``rest_h`` the total (horizontal) length flown after the segment's straight
    part: the later segments' straight parts and every later fillet (MATH.md §9.3). Then
    ``x0 x1 xh0 xh1``, where the straight part starts and ends along the segment (3-D
    and horizontal x_e), ``end`` (1.0 when a fillet follows) and that fillet's entry
    point ``tix tiy``. ``arcs`` holds the fillet rows by waypoint (:mod:`fillets`).
    """

    __slots__ = ('array', 'num_segments', 'shortest', 'table', 'fillets', 'any_fillet')

    def __init__(self, points: np.ndarray, turn_radius: float = 0.0) -> None:
        self.array = points
        d = np.diff(points, axis=0)
        length = np.sqrt(np.sum(d * d, axis=1))
        length_h = np.hypot(d[:, 0], d[:, 1])
        direction = d / length[:, None]
        with np.errstate(invalid='ignore', divide='ignore'):
            direction_h = np.where(length_h[:, None] > 0.0,
                                   d[:, :2] / length_h[:, None], 0.0)
        f = fillet.build(points, turn_radius)
        self.fillets = f
        self.any_fillet = bool(f.has.any())
        s_start, s_end = f.tangent_distance[:-1], f.tangent_distance[1:]
        with np.errstate(invalid='ignore', divide='ignore'):
            # The straight part of each segment, along it (3-D) and horizontally.
            x0 = np.where(s_start > 0.0, s_start * length / length_h, 0.0)
            x1 = length - np.where(s_end > 0.0, s_end * length / length_h, 0.0)
        xh0, xh1 = s_start, length_h - s_end
        # What is flown of segment k: its fillet at p_k and its straight part.
        flown = (x1 - x0) + f.length[:-1]
        flown_h = (xh1 - xh0) + f.length_h[:-1]
        # Reverse cumulative sums: rest[k] = sum of what is flown of segments k+1 ...
        rest = np.append(np.cumsum(flown[::-1])[::-1][1:], 0.0)
        rest_h = np.append(np.cumsum(flown_h[::-1])[::-1][1:], 0.0)
        entry = f.rows[1:, [fillet.ARC_COLUMNS.index('tix'), fillet.ARC_COLUMNS.index('tiy')]]
        self.num_segments = len(d)
        self.shortest = float(length.min())
        self.table = np.column_stack((points[:-1], points[1:], direction, length,
                                      direction_h, length_h, rest, rest_h,
                                      x0, x1, xh0, xh1, f.has[1:].astype(float), entry))

    def row(self, k: int) -> List[float]:
        """Return segment ``k``'s quantities as Python floats."""
        return self.table[k].tolist()

    def arc(self, k: int) -> Optional[List[float]]:
        """Return the fillet row at waypoint ``k`` (the start of segment k), or None."""
        if not self.fillets.has[k]:
            return None
        return self.fillets.rows[k].tolist()

    def warnings(self) -> List[str]:
        """Say which fillets were made smaller than the turn radius (MATH.md §9.2)."""
        f = self.fillets
        found = []
        for j in f.capped[:_MAX_MERGE_WARNINGS]:
            found.append(f'corner at {self.array[j].tolist()}: fillet radius reduced to '
                         f'{f.radius[j]:.3g} m (its tangent points, {f.tangent_distance[j]:.3g} '
                         'm away, capped at half the shorter adjacent leg)')
        if len(f.capped) > _MAX_MERGE_WARNINGS:
            found.append(f'{len(f.capped) - _MAX_MERGE_WARNINGS} more fillet(s) with a '
                         'reduced radius')
        return found


class PathManager:
    """
    Follow a waypoint path segment by segment (MATH.md §6).

    ``acceptance_radius`` R (m, finite, > 0, below the shortest segment of the path);
    ``end_behavior`` ``'stop'`` or ``'extrapolate'``: either way the state becomes
    ``COMPLETE`` after the last waypoint and the segment stays the last one; with
    ``'extrapolate'`` the guidance keeps following that segment's line, with ``'stop'``
    it holds the last course. ``planar``: switch on horizontal (x, y) geometry only.
    ``turn_radius`` R_t (m, >= 0): round every corner by a fillet of that radius
    (MATH.md §9.2); 0 keeps the corners sharp.
    """

    def __init__(self, acceptance_radius: float, end_behavior: str = 'stop',
                 planar: bool = False, turn_radius: float = 0.0) -> None:
        """Create an idle manager (no path)."""
        self._radius = _check_radius(acceptance_radius)
        self._end_behavior = self._check_end_behavior(end_behavior)
        self._planar = bool(planar)
        self._turn_radius = _check_turn_radius(turn_radius)
        self._geometry: Optional[_Geometry] = None
        self._row: List[float] = []
        self._arc: Optional[List[float]] = None     # the fillet being flown, or None
        self._segment = 0
        self._state = PathState.IDLE
        self._progress: Optional[PathProgress] = None
        self._position: Optional[Point] = None

    # -- settings ------------------------------------------------------------------------

    @staticmethod
    def _check_end_behavior(end_behavior: str) -> str:
        if end_behavior not in END_BEHAVIORS:
            raise ValueError(
                f'end behavior must be one of {END_BEHAVIORS}, got {end_behavior!r}')
        return str(end_behavior)

    @property
    def acceptance_radius(self) -> float:
        """Return the sphere-of-acceptance radius R (m)."""
        return self._radius

    @acceptance_radius.setter
    def acceptance_radius(self, value: float) -> None:
        radius = _check_radius(value)
        g = self._geometry
        if g is not None and radius >= g.shortest:
            raise ValueError(
                f'acceptance radius {radius:g} m must be smaller than the shortest segment '
                f'of the current path ({g.shortest:.6g} m)')
        self._radius = radius

    @property
    def end_behavior(self) -> str:
        """Return the behaviour after the last waypoint: ``'stop'`` or ``'extrapolate'``."""
        return self._end_behavior

    @end_behavior.setter
    def end_behavior(self, value: str) -> None:
        self._end_behavior = self._check_end_behavior(value)

    @property
    def turn_radius(self) -> float:
        """Return the fillet radius R_t (m); 0 = sharp corners (MATH.md §9.2)."""
        return self._turn_radius

    @turn_radius.setter
    def turn_radius(self, value: float) -> None:
        radius = _check_turn_radius(value)
        if radius == self._turn_radius:
            return
        self._turn_radius = radius
        g = self._geometry
        if g is not None:
            # Round the current path anew; the vehicle stays on its segment.
            self._geometry = _Geometry(g.array, radius)
            self._row = self._geometry.row(self._segment)
            self._arc = None
            if self._state is PathState.FOLLOWING and self._position is not None:
                self._arc = self._arc_at(self._geometry, self._segment, self._position)

    @property
    def planar(self) -> bool:
        """Return whether switching uses only the horizontal coordinates (x, y)."""
        return self._planar

    @planar.setter
    def planar(self, value: bool) -> None:
        self._planar = bool(value)

    # -- state ---------------------------------------------------------------------------

    @property
    def state(self) -> PathState:
        """Return the current :class:`PathState`."""
        return self._state

    @property
    def segment(self) -> int:
        """Return the active segment index k (0 when idle)."""
        return self._segment

    @property
    def num_segments(self) -> int:
        """Return the number of segments of the current path (0 when idle)."""
        return 0 if self._geometry is None else self._geometry.num_segments

    @property
    def waypoints(self) -> np.ndarray:
        """Return a copy of the current (merged) waypoints, shape (N, 3); (0, 3) if idle."""
        if self._geometry is None:
            return np.zeros((0, 3))
        return self._geometry.array.copy()

    @property
    def segment_table(self) -> np.ndarray:
        """
        Return the per-segment quantities, one row per segment (a copy); (0, 22) if idle.

        Columns: ``ax ay az bx by bz ux uy uz l uhx uhy lh rest rest_h x0 x1 xh0 xh1 end
        tix tiy`` (:meth:`update` reads the active row: the segment's end points, unit
        direction, length, horizontal ones, what is flown after it, where its straight part
        starts and ends, whether a fillet follows and its entry point; m).
        """
        if self._geometry is None:
            return np.zeros((0, 22))
        return self._geometry.table.copy()

    @property
    def progress(self) -> Optional[PathProgress]:
        """Return the latest :class:`PathProgress`, or ``None`` when idle."""
        return self._progress

    def reset(self) -> None:
        """Drop the path and go idle."""
        self._geometry = None
        self._row = []
        self._arc = None
        self._position = None
        self._segment = 0
        self._state = PathState.IDLE
        self._progress = None

    # -- path ----------------------------------------------------------------------------

    def set_path(self, waypoints, position: Optional[Sequence[float]] = None,
                 start_from_current_position: bool = False,
                 select_by_projection: bool = True) -> List[str]:
        """
        Validate and activate a new path; return the merge warnings.

        With ``start_from_current_position`` and a ``position`` (NED m), the position is
        prepended as ``p_0`` (merged if it coincides with the first waypoint) and the
        path starts at segment 0. Otherwise, with ``select_by_projection`` and a
        position, it starts at :meth:`select_segment` (a restarted node resumes where the
        vehicle is); else at segment 0. Raises :class:`PathRejected` (a non-finite
        ``position`` is rejected as ``'non_finite'``); the old path and state are then
        untouched.
        """
        p = None
        if position is not None:
            try:
                p = _position(position, 'vehicle position')
            except ValueError as error:
                raise PathRejected('non_finite', str(error)) from None
        prepend = bool(start_from_current_position) and p is not None
        if prepend:
            try:
                rows = np.array(waypoints, dtype=float)
            except (TypeError, ValueError) as error:
                raise PathRejected(
                    'bad_shape',
                    f'waypoints must be an N x 3 array of numbers (NED m): {error}') from None
            if rows.size == 0:
                rows = rows.reshape(0, 3)
            if rows.ndim != 2 or rows.shape[1] != 3:
                raise PathRejected(
                    'bad_shape',
                    f'waypoints must be an N x 3 array (x, y, z NED m), got shape {rows.shape}')
            candidate = np.vstack((np.array(p)[None, :], rows))
        else:
            candidate = waypoints
        points, warnings = _validate(candidate, self._radius, 1e-6, prepended=prepend)
        geometry = _Geometry(points, self._turn_radius)

        segment = 0
        if not prepend and select_by_projection and p is not None:
            segment = self._select(geometry, p)
        self._geometry = geometry
        self._start(segment, p)
        return warnings + geometry.warnings()

    def start_at(self, position: Sequence[float]) -> None:
        """
        Restart the path in use on the segment nearest to ``position`` (NED m).

        The same as giving the path again with that position and ``select_by_projection``,
        without validating and building it again (a 100,000-pose path takes a noticeable
        fraction of a second to build). Raises ``RuntimeError`` when idle, ``ValueError``
        for a non-finite position.
        """
        if self._geometry is None:
            raise RuntimeError('no path: call set_path first')
        p = _position(position, 'vehicle position')
        self._start(self._select(self._geometry, p), p)

    def _start(self, segment: int, p: Optional[Point]) -> None:
        geometry = self._geometry
        self._segment = segment
        self._row = geometry.row(segment)
        self._arc = None if p is None else self._arc_at(geometry, segment, p)
        self._state = PathState.FOLLOWING
        self._position = p
        self._progress = self._make_progress(p, switched=False)

    @staticmethod
    def _arc_at(geometry: _Geometry, k: int, p: Point) -> Optional[List[float]]:
        """Return the fillet at p_k if ``p`` lies within its sweep (a start there)."""
        arc = geometry.arc(k)
        if arc is None:
            return None
        cx, cy = arc[0], arc[1]
        ax, ay, bx, by = arc[10:14]
        rx, ry = p[0] - cx, p[1] - cy
        return arc if rx * ax + ry * ay >= 0.0 and rx * bx + ry * by < 0.0 else None

    def select_segment(self, position: Sequence[float]) -> int:
        """
        Return the segment nearest to ``position`` (point-to-segment distance).

        Ties go to the earliest segment. Horizontal distance in planar mode. Vectorised
        over the segments. Raises ``RuntimeError`` when idle, ``ValueError`` for a
        non-finite position.
        """
        if self._geometry is None:
            raise RuntimeError('no path: call set_path first')
        return self._select(self._geometry, _position(position))

    def _select(self, geometry: _Geometry, p: Point) -> int:
        dims = 2 if self._planar else 3
        pts = geometry.array[:, :dims]
        start = pts[:-1]
        d = pts[1:] - start
        r = np.asarray(p[:dims]) - start
        l2 = np.einsum('ij,ij->i', d, d)
        with np.errstate(invalid='ignore', divide='ignore'):
            t = np.where(l2 > 0.0, np.einsum('ij,ij->i', r, d) / l2, 0.0)
        t = np.clip(t, 0.0, 1.0)
        e = r - t[:, None] * d
        dist = np.sqrt(np.einsum('ij,ij->i', e, e))
        best = dist.min()
        # Ties (within rounding) go to the earliest segment.
        return int(np.argmax(dist <= best + 1e-9 * (1.0 + best)))

    # -- per-sample update ---------------------------------------------------------------

    def update(self, position: Sequence[float]) -> Optional[PathProgress]:
        """
        Advance the active segment for the vehicle at ``position`` (NED m).

        Applies the switching rule (along-track, which includes the sphere of acceptance)
        as many times as it holds (several switches per call are possible). Returns the
        new :class:`PathProgress`, or ``None`` when idle. Raises ``ValueError`` for a
        non-finite position. O(1) amortised per call: the segment only moves forward.
        """
        g = self._geometry
        if g is None:
            return None
        p = _position(position)
        self._position = p
        switched = False
        if self._state is PathState.FOLLOWING:
            px, py, pz = p
            radius = self._radius
            planar = self._planar
            k = self._segment
            last = g.num_segments - 1
            while True:
                arc = self._arc
                if arc is not None:
                    # On the fillet at p_k: leave it past the half-plane through its exit
                    # point, (p - C) . b >= 0 (MATH.md §9.4).
                    if (px - arc[0]) * arc[12] + (py - arc[1]) * arc[13] < 0.0:
                        break
                    self._arc = None
                    continue
                row = self._row
                if row[19] > 0.0:
                    # A fillet follows: it starts past the half-plane through its entry
                    # point, (p - T_in) . u_h >= 0 (MATH.md §9.4).
                    if (px - row[20]) * row[10] + (py - row[21]) * row[11] < 0.0:
                        break
                    switched = True
                    k += 1
                    self._row = g.row(k)
                    self._arc = g.arc(k)
                    continue
                ax, ay, az, _, _, _, ux, uy, uz, length, uhx, uhy, length_h = row[:13]
                # x_e >= l - R; it includes the sphere |p_{k+1} - p| <= R (module docstring).
                if planar:
                    # A purely vertical segment has nothing to follow in x, y: its uh is
                    # zero, so x_e = 0 >= 0 - R and it is passed at once.
                    hit = (px - ax) * uhx + (py - ay) * uhy >= length_h - radius
                else:
                    hit = ((px - ax) * ux + (py - ay) * uy + (pz - az) * uz
                           >= length - radius)
                if not hit:
                    break
                switched = True
                if k == last:
                    self._state = PathState.COMPLETE
                    break
                k += 1
                self._row = g.row(k)
            self._segment = k
        self._progress = self._make_progress(p, switched)
        return self._progress

    def _make_progress(self, p: Optional[Point], switched: bool) -> PathProgress:
        row = self._row
        (ax, ay, az, bx, by, bz, ux, uy, uz, length, uhx, uhy, length_h, rest, rest_h,
         x0, x1, xh0, xh1) = row[:19]
        wp_from = (ax, ay, az)
        wp_to = (bx, by, bz)
        arc = self._arc
        if self._state is PathState.COMPLETE:
            to_go = along = 0.0
            if p is not None:
                along = ((p[0] - ax) * uhx + (p[1] - ay) * uhy if self._planar else
                         (p[0] - ax) * ux + (p[1] - ay) * uy + (p[2] - az) * uz)
        elif arc is not None and p is not None:
            # On the fillet at p_k: the law follows its tangent at the foot (MATH.md §9.3).
            foot, ahead, arc_to_go = fillet.arc_track(p[0], p[1], arc)
            if self._planar:
                arc_to_go /= arc[9]                     # horizontal length: / stretch
                along = xh0 - arc_to_go
                to_go = arc_to_go + (xh1 - xh0) + rest_h
            else:
                along = x0 - arc_to_go
                to_go = arc_to_go + (x1 - x0) + rest
            return PathProgress(self._state, self._segment, self._geometry.num_segments,
                                wp_from, wp_to, switched, to_go, True, foot, ahead, along)
        elif self._planar:
            to_go = xh1 - xh0 + rest_h
            along = xh0
            if p is not None and length_h > 0.0:
                along = (p[0] - ax) * uhx + (p[1] - ay) * uhy
                to_go = max(xh1 - along, 0.0) + rest_h
        else:
            to_go = x1 - x0 + rest
            along = x0
            if p is not None:
                along = (p[0] - ax) * ux + (p[1] - ay) * uy + (p[2] - az) * uz
                to_go = max(x1 - along, 0.0) + rest
        return PathProgress(self._state, self._segment, self._geometry.num_segments,
                            wp_from, wp_to, switched, to_go, False, wp_from, wp_to, along)

    def flown_path(self, spacing: float = 1.0) -> np.ndarray:
        """
        Return the path flown as a polyline (M, 3), NED m; (0, 3) when idle.

        The waypoints, with every fillet drawn by points at most ``spacing`` m apart
        (MATH.md §9.2): what the markers and plots draw.
        """
        g = self._geometry
        if g is None:
            return np.zeros((0, 3))
        return fillet.polyline(g.array, g.fillets, spacing)
