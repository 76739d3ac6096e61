"""
Batch forms of the LOS laws (numpy): many positions, and optionally many segments, at once.

:func:`coupled_batch`, :func:`horizontal_batch` and :func:`vertical_batch` evaluate the
trig-free laws of :mod:`~quatlos_ros.guidance.los` (MATH.md §2–§5) over positions of shape
(N, 3), with one segment (3,) or one per row (N, 3), and velocities and attitudes shared
(3,), (4,) or per row; :func:`euler_coupled_batch` is the vectorised Euler reference
(MATH.md §3.3, §4). Each law states only what is its own (which track errors, which angles
it combines); the tails are shared: the lookahead triangles (§5.1), the compensations (§4,
§5.2), the quaternion (§5.3–5.4) and the LOS point.

Where the scalar laws normalise every (cos, sin) pair, the batch forms carry each angle
as an unnormalised vector along it: the lookahead triangle (Delta, error) of length D
(§5.1), the body velocity (u, w) itself for the angle of attack (§4), their sums by the
addition formulae (§5.2, lengths multiply), the half angle as the bisector of (1, 0) and
the vector (:func:`_half_vector`, §5.3), and one normalisation at the end, of the
quaternion (§5.4). The coupled law then takes four square roots a row where the scalar
law takes eight, and one division; numpy's cost is one pass over the rows per operation,
so every operation saved counts (``bench/bench_batch.py`` times this against the Euler
batch law plus conversion). The results equal the scalar laws to rounding (a few ulp);
the track errors are the scalar law's operations in the same order, and the
minimum-speed decisions are the scalar law's, row for row. Rows are evaluated in chunks of
:data:`BATCH_CHUNK`, written straight into the result arrays; a row's result never
depends on the rows beside it.
"""

import functools
import math
from typing import Callable, NamedTuple, Optional, Sequence, Tuple, Union

import numpy as np

from quatlos_ros.guidance import quaternion as quat
from quatlos_ros.guidance.geometry import (
    angle_difference, angle_sum, check_lookahead, DEFAULT_MIN_SPEED)


class LOSBatch(NamedTuple):
    """Arrays of the signals of :class:`~quatlos_ros.guidance.los.LOSCommand` over N rows."""

    quaternion: np.ndarray            # (N, 4)
    along_track_error: np.ndarray     # (N,)
    cross_track_error: np.ndarray     # (N,)
    vertical_track_error: np.ndarray  # (N,)
    los_point: np.ndarray             # (N, 3)


#: Rows per chunk of the batch forms: a chunk's temporaries (128 KiB per array) stay in
#: the CPU caches, and the per-chunk cost of numpy's calls (about 70 of them) is spread
#: over enough rows. From the sweep of bench/bench_batch.py (``chunk_sweep`` in
#: bench/results/batch.json), 2 cores, 3 runs: 16 Ki rows was the fastest or within 5 %
#: of it at 1e5 and 1e6 rows (12.3–12.7 M evals/s at 1e6 against 11.0–12.0 for 8 Ki and
#: 32 Ki, 9.1–10.1 for 64 Ki, 6.8–6.9 for 1 Ki).
BATCH_CHUNK = 16384


# ---------------------------------------------------------------------------------------
# The rows of one call


def _as_rows(a, name: str, width: int = 3) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    if a.ndim not in (1, 2) or a.shape[-1] != width:
        raise ValueError(f'{name} must have shape ({width},) or (N, {width}), got {a.shape}')
    return a


def _shared_or_rows(a, name: str, width: int, n: int) -> np.ndarray:
    """Return ``a`` as one shared row (width,) or as n rows (n, width)."""
    a = _as_rows(a, name, width)
    if a.ndim == 2 and len(a) != n:
        if len(a) != 1:
            raise ValueError(f'{name} has {len(a)} rows, positions {n}')
        a = a[0]
    return a


def _rows_of(a: Optional[np.ndarray], lo: int, hi: int) -> Optional[np.ndarray]:
    return a[lo:hi] if a is not None and a.ndim == 2 else a


def _segment_angles(d: np.ndarray, attitudes: Optional[np.ndarray]):
    """
    Return (cos pi_h, sin pi_h, cos pi_v, sin pi_v) of segments ``d``, trig-free (MATH.md §2).

    As :func:`~quatlos_ros.guidance.geometry.segment_angles` (the same operations): a
    vertical segment takes the vehicle's heading from ``attitudes``, or north without
    one; coincident points raise ``ValueError``.
    """
    dx, dy, dz = d[..., 0], d[..., 1], d[..., 2]
    l_h = np.sqrt(dx * dx + dy * dy)
    length = np.sqrt(l_h * l_h + dz * dz)
    if not np.all(length > 0.0):
        raise ValueError('wp_from and wp_to coincide in at least one segment')
    vertical_seg = l_h == 0.0
    if not np.any(vertical_seg):
        c_h, s_h = dx / l_h, dy / l_h
    else:
        safe_lh = np.where(vertical_seg, 1.0, l_h)
        c_h = np.where(vertical_seg, 1.0, dx / safe_lh)
        s_h = np.where(vertical_seg, 0.0, dy / safe_lh)
        if attitudes is not None:
            # quaternion.yaw_cos_sin per row: (1, 0) where the heading is undefined.
            w, x, y, z = np.moveaxis(attitudes, -1, 0)
            hc, hs = 1.0 - 2.0 * (y * y + z * z), 2.0 * (w * z + x * y)
            norm = np.hypot(hc, hs)
            ok = vertical_seg & (norm > 0.0)
            norm = np.where(norm > 0.0, norm, 1.0)
            c_h = np.where(ok, hc / norm, c_h)
            s_h = np.where(ok, hs / norm, s_h)
    return c_h, s_h, l_h / length, -dz / length


class _Rows:
    """
    The inputs of one batch call, checked once and handed out a chunk at a time.

    Positions (N, 3) or one (3,); every other input shared (one row) or per row. The
    segment angles are computed once when every row shares them.
    """

    def __init__(self, positions, wp_from, wp_to, velocities=None, attitudes=None) -> None:
        p = _as_rows(positions, 'positions')
        self.single = p.ndim == 1
        self.p = p[None, :] if self.single else p
        self.n = n = len(self.p)
        self.p0 = _shared_or_rows(wp_from, 'wp_from', 3, n)
        self.d = _shared_or_rows(wp_to, 'wp_to', 3, n) - self.p0
        self.vel = None if velocities is None else _shared_or_rows(velocities, 'velocities',
                                                                   3, n)
        self.att = None if attitudes is None else _shared_or_rows(attitudes, 'attitudes',
                                                                  4, n)
        self._angles = None
        if self.d.ndim == 1:
            shared_att = self.att is None or self.att.ndim == 1
            angles = _segment_angles(self.d, self.att if shared_att else None)
            if shared_att or angles[2] > 0.0:    # else each row's heading (vertical)
                self._angles = tuple(float(a) for a in angles)

    def chunk(self, lo: int, hi: int):
        """Return (p, p0, segment angles, velocities, attitudes) of rows lo:hi."""
        att = _rows_of(self.att, lo, hi)
        angles = self._angles or _segment_angles(_rows_of(self.d, lo, hi), att)
        return (self.p[lo:hi], _rows_of(self.p0, lo, hi), angles,
                _rows_of(self.vel, lo, hi), att)

    def evaluate(self, kernel: Callable[..., None], per_row: Sequence = ()) -> LOSBatch:
        """
        Run ``kernel(chunk, out, *per_row)`` over the chunks, writing into the result arrays.

        ``per_row``: further arguments of the kernel, each a number shared by every row or
        an array (N,) of one per row, handed to the kernel a chunk at a time.
        """
        n = self.n
        for a in per_row:
            if np.ndim(a) == 1 and len(a) != n:
                raise ValueError(f'a per-row argument has {len(a)} rows, positions {n}')
        q = np.empty((n, 4))
        errors = np.empty((3, n))           # along, cross, vertical: contiguous rows
        los_point = np.empty((n, 3))
        for lo in range(0, n, BATCH_CHUNK):
            hi = min(lo + BATCH_CHUNK, n)
            out = LOSBatch(q[lo:hi], errors[0, lo:hi], errors[1, lo:hi], errors[2, lo:hi],
                           los_point[lo:hi])
            kernel(self.chunk(lo, hi), out,
                   *(a[lo:hi] if np.ndim(a) == 1 else a for a in per_row))
        out = LOSBatch(q, errors[0], errors[1], errors[2], los_point)
        return LOSBatch(*(f[0] for f in out)) if self.single else out


# ---------------------------------------------------------------------------------------
# Geometry (MATH.md §2)


def _lookaheads(name: str, value) -> Union[float, np.ndarray]:
    """Return a lookahead (m): one for every row, or an array (N,) of one per row."""
    if np.ndim(value) == 0:
        return check_lookahead(name, value)
    a = np.asarray(value, dtype=float)
    if a.ndim != 1 or not np.all(np.isfinite(a) & (a > 0.0)):
        raise ValueError(f'{name} must be finite distances > 0 m, one per row, got {value!r}')
    return a


def _track_errors(p, p0, c_h, s_h, c_v, s_v, x_e, y_e, z_e) -> None:
    """Write (x_e, y_e, z_e) = Ry(pi_v)^T Rz(pi_h)^T (p - p_k), m (§2; track_errors)."""
    rx = p[:, 0] - p0[..., 0]
    ry = p[:, 1] - p0[..., 1]
    rz = p[:, 2] - p0[..., 2]
    a = c_h * rx + s_h * ry
    np.subtract(c_v * a, s_v * rz, out=x_e)
    np.add(-s_h * rx, c_h * ry, out=y_e)
    np.add(s_v * a, c_v * rz, out=z_e)


def _los_point(out, p0, distance, direction) -> None:
    """Write the point ``distance`` m from p_k along ``direction``, per column (§2.5)."""
    for k, component in enumerate(direction):
        np.multiply(distance, component, out=out[:, k])
        out[:, k] += p0[..., k]


# ---------------------------------------------------------------------------------------
# The shared tails: compensations, half angles, quaternion


@functools.lru_cache(maxsize=16)
def _speed_threshold(min_speed: float) -> float:
    """
    Return the least t with ``sqrt(t) >= min_speed`` and ``t > 0`` (MATH.md §4.5).

    The scalar laws take an angle as zero when ``sqrt(x*x + y*y) < min_speed`` or the
    speed is 0; sqrt is correctly rounded and monotonic, so ``x*x + y*y >= t`` makes the
    same decision for every row, bit for bit, without a square root.
    """
    tiny = 5e-324                            # the least positive float: speed > 0
    if not min_speed > 0.0:
        return tiny if not math.isnan(min_speed) else math.nan
    t = min_speed * min_speed
    while t > 0.0 and math.sqrt(math.nextafter(t, 0.0)) >= min_speed:
        t = math.nextafter(t, 0.0)
    while math.sqrt(t) < min_speed:
        t = math.nextafter(t, math.inf)
    return max(t, tiny)


#: Squared speeds, (m/s)², between which the unnormalised velocity vectors keep every
#: product of the tail far from overflow and underflow; outside, rows are normalised.
_SAFE_SQUARED_SPEED = (2.0 ** -300, 2.0 ** 300)


def _velocity_direction(x, y, min_speed: float):
    """
    Return a vector along atan2(y, x) per row: (x, y) itself, (1, 0) below ``min_speed``.

    The body velocity components as the direction of the sideslip or the angle of
    attack (§4), unnormalised: its length only scales the vector it turns (§5.2).
    """
    sq = x * x + y * y
    ok = sq >= _speed_threshold(min_speed)
    if not np.all(ok):
        x, y = np.where(ok, x, 1.0), np.where(ok, y, 0.0)
    # Each row on its own (a row's result never depends on the rows beside it).
    lo, hi = _SAFE_SQUARED_SPEED
    if np.size(sq) and not (lo <= np.min(sq, where=ok, initial=lo)
                            and np.max(sq, where=ok, initial=hi) <= hi):
        extreme = ok & ~((sq >= lo) & (sq <= hi))
        speed = np.sqrt(np.where(extreme, sq, 1.0))
        x, y = np.where(extreme, x / speed, x), np.where(extreme, y / speed, y)
    return x, y


def _horizontal_speed(u, w, attitudes):
    """Return u cos theta + w sin theta from zero-roll attitudes, u when level (§4.2)."""
    if attitudes is None:
        return u
    s_p = np.clip(2.0 * (attitudes[..., 0] * attitudes[..., 2]
                         - attitudes[..., 1] * attitudes[..., 3]), -1.0, 1.0)
    return u * np.sqrt(1.0 - s_p * s_p) + w * s_p


def _half_vector(c, s):
    """
    Return a vector along a/2 from a vector (c, s) along a, a in (-pi, pi] (MATH.md §5.3).

    With n = |(c, s)|: (n + c, s) for c >= 0 and sgn(s) (s, n - c) for c < 0, sgn(0) = +1.
    As 1 + cos a = 2 cos²(a/2), 1 - cos a = 2 sin²(a/2) and sin a = 2 sin(a/2) cos(a/2),
    these are 2 n cos(a/2) and 2 n |sin(a/2)| times (cos(a/2), sin(a/2)): the branches of
    (5.4) without their square roots, each a sum of terms of one sign, and the first
    component >= 0 on both.
    """
    n = np.sqrt(c * c + s * s)
    pos = c >= 0.0
    if np.all(pos):
        return n + c, s
    return (np.where(pos, n + c, np.abs(s)),
            np.where(pos, s, np.where(s < 0.0, c - n, n - c)))


def _quaternion(out, pc, ps, tc, ts) -> None:
    """
    Write q_z(psi) ⊗ q_y(theta) / n from half-angle vectors of psi and theta (§5.4).

    [cψ cθ, −sψ sθ, cψ sθ, sψ cθ] is normalised once, by the product of the two lengths;
    its w is >= 0 as both first components are.
    """
    inv = 1.0 / np.sqrt((pc * pc + ps * ps) * (tc * tc + ts * ts))
    a = pc * inv
    b = ps * inv
    np.multiply(a, tc, out=out[:, 0])
    np.multiply(b, ts, out=out[:, 1])
    np.negative(out[:, 1], out=out[:, 1])
    np.multiply(a, ts, out=out[:, 2])
    np.multiply(b, tc, out=out[:, 3])


# ---------------------------------------------------------------------------------------
# The laws


def coupled_batch(positions, wp_from, wp_to, lookahead_h: float, lookahead_v: float,
                  velocities=None, attitudes=None, *,
                  min_speed: float = DEFAULT_MIN_SPEED,
                  compensate_sideslip: bool = True,
                  compensate_angle_of_attack: bool = True) -> LOSBatch:
    """
    Vectorised :func:`~quatlos_ros.guidance.los.coupled` (MATH.md §3.3, §5).

    ``lookahead_h`` and ``lookahead_v`` (m): one for all rows, or one per row, (N,).
    """
    delta_h = _lookaheads('lookahead_h', lookahead_h)
    delta_v = _lookaheads('lookahead_v', lookahead_v)
    sideslip = velocities is not None and compensate_sideslip
    attack = velocities is not None and compensate_angle_of_attack

    def kernel(rows, out: LOSBatch, delta_h, delta_v) -> None:
        p, p0, (c_h, s_h, c_v, s_v), vel, att = rows
        q, x_e, y_e, z_e, los_point = out
        _track_errors(p, p0, c_h, s_h, c_v, s_v, x_e, y_e, z_e)
        c_psi, s_psi = angle_sum(c_h, s_h, delta_h, -y_e)        # pi_h + phi (5.1)
        c_th, s_th = angle_sum(c_v, s_v, delta_v, z_e)           # pi_v + vartheta (5.2)
        if sideslip:                                             # minus beta (4.2)
            u_h = _horizontal_speed(vel[..., 0], vel[..., 2], att)
            c_psi, s_psi = angle_difference(
                c_psi, s_psi, *_velocity_direction(u_h, vel[..., 1], min_speed))
        if attack:                                               # plus alpha (4.3)
            c_th, s_th = angle_sum(
                c_th, s_th, *_velocity_direction(vel[..., 0], vel[..., 2], min_speed))
        _quaternion(q, *_half_vector(c_psi, s_psi), *_half_vector(c_th, s_th))
        _los_point(los_point, p0, x_e + delta_h, (c_v * c_h, c_v * s_h, -s_v))
    return _Rows(positions, wp_from, wp_to, velocities, attitudes).evaluate(
        kernel, (delta_h, delta_v))


def horizontal_batch(positions, wp_from, wp_to, lookahead: float, velocities=None, *,
                     min_speed: float = DEFAULT_MIN_SPEED,
                     compensate: bool = True, attitudes=None) -> LOSBatch:
    """Vectorised :func:`~quatlos_ros.guidance.los.horizontal` (MATH.md §3.1, §5)."""
    delta = check_lookahead('lookahead', lookahead)
    sideslip = velocities is not None and compensate

    def kernel(rows, out: LOSBatch) -> None:
        p, p0, (c_h, s_h, _, _), vel, _ = rows
        q, x_e, y_e, z_e, los_point = out
        # The horizontal law ignores depth: x_e, y_e in the plane, the LOS point at the
        # vehicle's own depth.
        rx = p[:, 0] - p0[..., 0]
        ry = p[:, 1] - p0[..., 1]
        np.add(c_h * rx, s_h * ry, out=x_e)
        np.add(-s_h * rx, c_h * ry, out=y_e)
        z_e[...] = 0.0
        c_psi, s_psi = angle_sum(c_h, s_h, delta, -y_e)          # pi_h + phi (5.1)
        if sideslip:                                             # minus beta (4.1)
            c_psi, s_psi = angle_difference(
                c_psi, s_psi, *_velocity_direction(vel[..., 0], vel[..., 1], min_speed))
        _quaternion(q, *_half_vector(c_psi, s_psi), 1.0, 0.0)
        _los_point(los_point, p0, x_e + delta, (c_h, s_h))
        los_point[:, 2] = p[:, 2]
    return _Rows(positions, wp_from, wp_to, velocities, attitudes).evaluate(kernel)


def vertical_batch(positions, wp_from, wp_to, lookahead: float, velocities=None, *,
                   min_speed: float = DEFAULT_MIN_SPEED,
                   compensate: bool = True, attitudes=None) -> LOSBatch:
    """Vectorised :func:`~quatlos_ros.guidance.los.vertical` (MATH.md §3.2, §5)."""
    delta = check_lookahead('lookahead', lookahead)
    attack = velocities is not None and compensate

    def kernel(rows, out: LOSBatch) -> None:
        p, p0, (c_h, s_h, c_v, s_v), vel, _ = rows
        q, x_e, y_e, z_e, los_point = out
        _track_errors(p, p0, c_h, s_h, c_v, s_v, x_e, y_e, z_e)
        c_th, s_th = angle_sum(c_v, s_v, delta, z_e)             # pi_v + vartheta (5.2)
        if attack:                                               # plus alpha (4.3)
            c_th, s_th = angle_sum(
                c_th, s_th, *_velocity_direction(vel[..., 0], vel[..., 2], min_speed))
        _quaternion(q, *_half_vector(c_h, s_h), *_half_vector(c_th, s_th))
        _los_point(los_point, p0, x_e + delta, (c_v * c_h, c_v * s_h, -s_v))
    return _Rows(positions, wp_from, wp_to, velocities, attitudes).evaluate(kernel)


# ---------------------------------------------------------------------------------------
# The Euler reference


def _chunked(batch_law):
    """Evaluate ``batch_law`` in chunks of ``BATCH_CHUNK`` rows; same results (elementwise)."""
    @functools.wraps(batch_law)
    def wrapper(positions, *args, **kwargs):
        p = np.asarray(positions, dtype=float)
        n = len(p) if p.ndim == 2 else 0
        if n <= BATCH_CHUNK:
            return batch_law(p, *args, **kwargs)

        def rows(a, lo, hi):
            # Per-row arrays (wp_from, wp_to, velocities, attitudes of shape (N, k)) are
            # sliced; scalars and single segments (3,) are shared by every chunk.
            if isinstance(a, (list, tuple, np.ndarray)):
                arr = np.asarray(a, dtype=float)
                if arr.ndim == 2 and len(arr) == n:
                    return arr[lo:hi]
            return a
        out = None
        for lo in range(0, n, BATCH_CHUNK):
            hi = min(lo + BATCH_CHUNK, n)
            part = batch_law(p[lo:hi], *(rows(a, lo, hi) for a in args),
                             **{k: rows(v, lo, hi) for k, v in kwargs.items()})
            if out is None:
                out = [np.empty((n,) + np.shape(f)[1:]) for f in part]
            for dst, src in zip(out, part):
                dst[lo:hi] = src
        return tuple(out)
    return wrapper


@_chunked
def euler_coupled_batch(positions, wp_from, wp_to, lookahead_h: float,
                        lookahead_v: float, velocities=None, attitudes=None, *,
                        min_speed: float = DEFAULT_MIN_SPEED,
                        compensate_sideslip: bool = True,
                        compensate_angle_of_attack: bool = True
                        ) -> Tuple[np.ndarray, np.ndarray]:
    """Vectorised :func:`~quatlos_ros.guidance.euler.euler_coupled`: (psi_d, theta_d), rad."""
    delta_h = check_lookahead('lookahead_h', lookahead_h)
    delta_v = check_lookahead('lookahead_v', lookahead_v)
    p = _as_rows(positions, 'positions')
    p0 = _as_rows(wp_from, 'wp_from')
    d = _as_rows(wp_to, 'wp_to') - p0
    pi_h = np.arctan2(d[..., 1], d[..., 0])
    pi_v = np.arctan2(-d[..., 2], np.hypot(d[..., 0], d[..., 1]))
    r = p - p0
    a = np.cos(pi_h) * r[..., 0] + np.sin(pi_h) * r[..., 1]
    y_e = -np.sin(pi_h) * r[..., 0] + np.cos(pi_h) * r[..., 1]
    z_e = np.sin(pi_v) * a + np.cos(pi_v) * r[..., 2]
    beta = alpha = 0.0
    if velocities is not None:
        vel = _as_rows(velocities, 'velocities')
        u, v, w = vel[..., 0], vel[..., 1], vel[..., 2]
        if compensate_sideslip:
            theta = 0.0 if attitudes is None else quat.to_yaw_pitch_batch(attitudes)[1]
            u_h = u * np.cos(theta) + w * np.sin(theta)
            beta = np.where(np.hypot(u_h, v) >= min_speed, np.arctan2(v, u_h), 0.0)
        if compensate_angle_of_attack:
            alpha = np.where(np.hypot(u, w) >= min_speed, np.arctan2(w, u), 0.0)
    return (pi_h - beta + np.arctan(-y_e / delta_h),
            pi_v + alpha + np.arctan(z_e / delta_v))
