"""
RViz / Foxglove markers of the guidance: the path, the waypoints, the active segment, LOS.

Builders only (``visualization_msgs``); the guidance node decides when to publish them on
``guidance/markers``:

- :func:`path_markers`: namespace ``path`` (a LINE_STRIP along the path flown: the
  waypoints with each corner's fillet drawn, ``Guidance.flown_path()``, MATH.md §9.2) and
  ``waypoints`` (a SPHERE_LIST of the spheres of acceptance, diameter 2 R, at the
  waypoints), built once per path; lines longer than :data:`MAX_MARKER_POINTS` are
  decimated for display (the last point always kept). Stamp 0: "latest" for RViz's TF
  lookup.
- :func:`dynamic_markers`: namespace ``active_segment`` (a LINE_LIST along the line the
  law follows, :func:`active_track`: the segment p_k to p_k+1, or on a fillet the arc's
  tangent at the foot point) and ``los`` (an ARROW from the vehicle to the LOS point),
  stamped with the odometry; published at most every :data:`MARKER_PERIOD` s.

Every marker is id 0 of its namespace, action ADD (the message's defaults), in the pose
of its frame (identity orientation); colours and widths are the ``_STYLE`` table's.
"""

from typing import List, Optional, Sequence, Tuple

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point
import numpy as np
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker
from visualization_msgs.msg import MarkerArray

from ..guidance.guidance import GuidanceOutput

#: Minimum wall time between two publications of the dynamic markers, s (about 5 Hz).
MARKER_PERIOD = 0.2
#: Path markers carry at most this many points (longer paths are decimated for display).
MAX_MARKER_POINTS = 5000

#: Appearance only, per namespace: RGBA in [0, 1] and the line width (LINE_*) or the
#: shaft diameter, head diameter and head length (ARROW), m. Any colour with alpha > 0
#: and any positive size draw the same information, so these are not mutated (the tests
#: check that they are valid).
_STYLE = {
    'path': ((0.2, 0.6, 1.0, 1.0), (0.2,)),  # pragma: no mutate
    'waypoints': ((1.0, 0.8, 0.0, 0.35), ()),  # pragma: no mutate
    'active_segment': ((1.0, 0.2, 0.2, 1.0), (0.5,)),  # pragma: no mutate
    'los': ((0.1, 1.0, 0.3, 1.0), (0.15, 0.4, 0.6)),  # pragma: no mutate
}


def _marker(ns: str, kind: int, frame_id: str, points: List[Point]) -> Marker:
    """Return marker 0 of namespace ``ns``: its type, frame, points and ``_STYLE``."""
    (r, g, b, a), sizes = _STYLE[ns]
    marker = Marker(ns=ns, type=kind, points=points,          # id 0, ADD: the defaults
                    color=ColorRGBA(r=r, g=g, b=b, a=a))
    marker.header.frame_id = frame_id
    marker.pose.orientation.w = 1.0
    for axis, size in zip('xyz', sizes):
        setattr(marker.scale, axis, size)
    return marker


def _points(rows: Sequence[Sequence[float]]) -> List[Point]:
    return [Point(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in rows]


def decimate(waypoints: np.ndarray, max_points: int = MAX_MARKER_POINTS) -> np.ndarray:
    """Return at most ``max_points`` rows of ``waypoints`` (every k-th, the last kept)."""
    if len(waypoints) <= max_points:
        return waypoints
    stride = -(-len(waypoints) // max_points)
    return np.vstack((waypoints[:-1:stride], waypoints[-1:]))


def path_markers(waypoints: np.ndarray, frame_id: str, acceptance_radius: float,
                 flown_path: Optional[np.ndarray] = None) -> MarkerArray:
    """
    Build the path line and the acceptance spheres (radius m) of (N, 3) NED waypoints.

    The line follows ``flown_path`` ((M, 3) NED m, the fillets drawn), or the waypoints
    without one.
    """
    corners = _points(decimate(np.asarray(waypoints)).tolist())
    line = corners if flown_path is None or len(flown_path) < 2 else _points(
        decimate(np.asarray(flown_path)).tolist())
    path = _marker('path', Marker.LINE_STRIP, frame_id, line)
    spheres = _marker('waypoints', Marker.SPHERE_LIST, frame_id, corners)
    spheres.scale.x = spheres.scale.y = spheres.scale.z = float(2.0 * acceptance_radius)
    return MarkerArray(markers=[path, spheres])


def active_track(out: GuidanceOutput) -> Tuple[Sequence[float], Sequence[float]]:
    """
    Return the ends of the line the law followed at ``out`` (NED m), for display.

    The active segment (p_k, p_k+1) on a straight leg; on a fillet the arc's tangent from
    the foot point, drawn one horizontal lookahead long (``track_to`` is one metre along
    it, MATH.md §9.3).
    """
    start, end = out.track_from, out.track_to
    if start is None or end is None:
        return out.wp_from, out.wp_to
    if not out.turning:
        return start, end
    length = out.lookahead_horizontal
    return start, tuple(a + length * (b - a) for a, b in zip(start, end))


def dynamic_markers(stamp: Time, frame_id: str, position: Sequence[float],
                    track_from: Sequence[float], track_to: Sequence[float],
                    los_point: Sequence[float]) -> MarkerArray:
    """Build the active track (:func:`active_track`) and the LOS arrow (vehicle to LOS point)."""
    segment = _marker('active_segment', Marker.LINE_LIST, frame_id,
                      _points((track_from, track_to)))
    arrow = _marker('los', Marker.ARROW, frame_id, _points((position, los_point)))
    segment.header.stamp = arrow.header.stamp = stamp
    return MarkerArray(markers=[segment, arrow])


def delete_all() -> MarkerArray:
    """Return the array that clears every marker of this publisher (path dropped)."""
    return MarkerArray(markers=[Marker(action=Marker.DELETEALL)])
