"""
The one place that converts between ROS message objects and the quatlos_ros core types.

(The lockstep path's three messages are read and written as bytes by :mod:`.wire`, which
hands its odometry fields to :func:`check_odometry` here.)

Conventions (MATH.md §1, REP 103/105 with the marine variant):

- Odometry pose is in the world NED frame (``world_ned``), twist in the body FRD frame
  (``base_link_frd``, the ``child_frame_id``): ``twist.linear`` = (u, v, w) m/s,
  ``twist.angular`` = (p, q, r) rad/s.
- The core stores quaternions scalar-first (w, x, y, z); ``geometry_msgs/Quaternion`` is
  (x, y, z, w). The functions here are the only place the order changes.
- Covariance: ``nav_msgs/Odometry`` defines no "unknown" flag. :func:`make_odometry`
  leaves both covariance matrices at the message default, all zeros, which is what
  simulators and most drivers publish for "not estimated" (the ``-1`` in element 0 of
  ``sensor_msgs/Imu`` is an Imu-only convention and would break consumers that take the
  square root of the diagonal).
- Every float field is assigned through ``float()`` (``ROS_PYTHON_CHECK_FIELDS=1`` safe):
  ints, numpy scalars or 0-d arrays assigned to float64 fields otherwise publish garbage.
"""

from dataclasses import dataclass
import math
from typing import Optional, Sequence, Tuple

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point
from geometry_msgs.msg import PointStamped
from geometry_msgs.msg import PoseStamped
from geometry_msgs.msg import Quaternion
from geometry_msgs.msg import QuaternionStamped
from geometry_msgs.msg import Vector3
from geometry_msgs.msg import Vector3Stamped
from nav_msgs.msg import Odometry
from nav_msgs.msg import Path
import numpy as np

from ..guidance.path import MAX_COORDINATE

__all__ = [
    'MAX_COORDINATE', 'MAX_SPEED', 'OdometryFields', 'OdometryRejected', 'OdometryState',
    'check_odometry', 'fill_odometry', 'make_odometry', 'odometry_fields',
    'make_point_stamped', 'make_quaternion_stamped', 'make_vector3_stamped',
    'msg_to_quaternion', 'nanoseconds_to_stamp', 'odometry_to_state', 'path_to_waypoints',
    'quaternion_to_msg',
    'read_odometry', 'seconds_to_stamp', 'set_point', 'set_quaternion', 'set_vector3',
    'stamp_to_nanoseconds', 'stamp_to_seconds', 'validate_odometry', 'waypoints_to_path',
]

#: Largest plausible vehicle speed, m/s; faster odometry is rejected as corrupt.
MAX_SPEED = 100.0
# MAX_COORDINATE (imported above): the largest plausible |coordinate| of a position or
# waypoint, m; the path manager's limit, so odometry and paths are judged alike.
#: Quaternion norms below this are treated as "no attitude" (zero quaternion).
MIN_QUATERNION_NORM = 1e-6

Vec3 = Tuple[float, float, float]
Quat = Tuple[float, float, float, float]


# ------------------------------------------------------------------------ time

def stamp_to_seconds(stamp: Time) -> float:
    """Convert a ``builtin_interfaces/Time`` to seconds (float)."""
    return stamp.sec + stamp.nanosec * 1e-9


def stamp_to_nanoseconds(stamp: Time) -> int:
    """Convert a ``builtin_interfaces/Time`` to integer nanoseconds (exact, for ordering)."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def nanoseconds_to_stamp(t_ns: int) -> Time:
    """Convert integer nanoseconds to a ``builtin_interfaces/Time`` (exact)."""
    sec, nanosec = divmod(int(t_ns), 1_000_000_000)
    return Time(sec=int(sec), nanosec=int(nanosec))


def seconds_to_stamp(t: float) -> Time:
    """Convert seconds to a ``builtin_interfaces/Time`` (nanosecond rounding, no overflow)."""
    total_ns = int(round(float(t) * 1e9))
    sec, nanosec = divmod(total_ns, 1_000_000_000)
    return Time(sec=int(sec), nanosec=int(nanosec))


# ------------------------------------------------------------------ quaternions

def quaternion_to_msg(q_wxyz: Sequence[float]) -> Quaternion:
    """Convert a core quaternion (w, x, y, z) to a ``geometry_msgs/Quaternion``."""
    return Quaternion(x=float(q_wxyz[1]), y=float(q_wxyz[2]), z=float(q_wxyz[3]),
                      w=float(q_wxyz[0]))


def set_quaternion(msg: Quaternion, q_wxyz: Sequence[float]) -> None:
    """Write a core quaternion (w, x, y, z) into an existing ``Quaternion`` message."""
    msg.w = float(q_wxyz[0])
    msg.x = float(q_wxyz[1])
    msg.y = float(q_wxyz[2])
    msg.z = float(q_wxyz[3])


def msg_to_quaternion(msg: Quaternion) -> Quat:
    """Convert a ``geometry_msgs/Quaternion`` to a core tuple (w, x, y, z), not normalised."""
    return (msg.w, msg.x, msg.y, msg.z)


def set_vector3(msg: Vector3, v: Sequence[float]) -> None:
    """Write a 3-vector into an existing ``Vector3`` message."""
    msg.x = float(v[0])
    msg.y = float(v[1])
    msg.z = float(v[2])


def set_point(msg: Point, p: Sequence[float]) -> None:
    """Write a 3-vector into an existing ``Point`` message."""
    msg.x = float(p[0])
    msg.y = float(p[1])
    msg.z = float(p[2])


# -------------------------------------------------------------------- odometry

@dataclass(frozen=True, slots=True)
class OdometryState:
    """
    Odometry in core types.

    ``position`` NED m, ``attitude`` unit (w, x, y, z) body→NED, ``body_velocity``
    (u, v, w) m/s, ``body_rates`` (p, q, r) rad/s; ``stamp_ns`` is the exact stamp.
    """

    stamp_s: float
    frame_id: str
    child_frame_id: str
    position: Vec3
    attitude: Quat
    body_velocity: Vec3
    body_rates: Vec3
    stamp_ns: int = 0


class OdometryRejected(ValueError):
    """Odometry unusable for guidance; ``str(e)`` is the human reason."""


#: Odometry as the guidance reads it: stamp (sec, nanosec), frame_id, child_frame_id, the
#: pose (x, y, z, qx, qy, qz, qw) in message order and the twist (u, v, w, p, q, r).
OdometryFields = Tuple[int, int, str, str, Tuple[float, ...], Tuple[float, ...]]


def odometry_fields(msg: Odometry) -> OdometryFields:
    """Return the fields of ``msg`` the guidance reads (``wire.read_odometry``'s tuple)."""
    header, pose, twist = msg.header, msg.pose.pose, msg.twist.twist
    p, o, v, w = pose.position, pose.orientation, twist.linear, twist.angular
    return (header.stamp.sec, header.stamp.nanosec, header.frame_id, msg.child_frame_id,
            (p.x, p.y, p.z, o.x, o.y, o.z, o.w), (v.x, v.y, v.z, w.x, w.y, w.z))


def read_odometry(msg: Odometry, max_speed: float = MAX_SPEED) -> Tuple[Vec3, Vec3, Quat]:
    """
    Read and check an ``Odometry``: (position, body_velocity, attitude).

    Position NED m, body velocity (u, v, w) m/s, attitude normalised (w, x, y, z). Raises
    :class:`OdometryRejected` as :func:`check_odometry` does.
    """
    fields = odometry_fields(msg)
    return check_odometry(fields[4], fields[5], max_speed)


def check_odometry(pose: Sequence[float], twist: Sequence[float],
                   max_speed: float = MAX_SPEED) -> Tuple[Vec3, Vec3, Quat]:
    """
    Check an odometry's pose and twist (:data:`OdometryFields` order) in one pass.

    The per-message fast path of the guidance node: every value is read once. Returns
    (position NED m, body velocity (u, v, w) m/s, attitude normalised (w, x, y, z)).
    Raises :class:`OdometryRejected` for a non-finite value, a position coordinate beyond
    ``MAX_COORDINATE``, a zero orientation quaternion (norm below 1e-6) or a linear speed
    above ``max_speed`` m/s.
    """
    px, py, pz, qx, qy, qz, qw = pose
    u, v, w, ang_p, ang_q, ang_r = twist
    isfinite = math.isfinite
    if not (isfinite(px) and isfinite(py) and isfinite(pz)):
        raise OdometryRejected('non-finite position')
    if not (abs(px) <= MAX_COORDINATE and abs(py) <= MAX_COORDINATE
            and abs(pz) <= MAX_COORDINATE):
        raise OdometryRejected(f'position beyond the plausible {MAX_COORDINATE:g} m')
    if not (isfinite(qw) and isfinite(qx) and isfinite(qy) and isfinite(qz)):
        raise OdometryRejected('non-finite orientation')
    n = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    if not n >= MIN_QUATERNION_NORM:
        raise OdometryRejected('zero orientation quaternion')
    if not (isfinite(u) and isfinite(v) and isfinite(w)):
        raise OdometryRejected('non-finite linear velocity')
    if not (isfinite(ang_p) and isfinite(ang_q) and isfinite(ang_r)):
        raise OdometryRejected('non-finite angular velocity')
    speed = math.sqrt(u * u + v * v + w * w)
    if speed > max_speed:
        raise OdometryRejected(f'speed {speed:.1f} m/s above the plausible '
                               f'{max_speed:.1f} m/s')
    return (px, py, pz), (u, v, w), (qw / n, qx / n, qy / n, qz / n)


def validate_odometry(msg: Odometry, max_speed: float = MAX_SPEED) -> Optional[str]:
    """
    Return why ``msg`` is unusable for guidance, or None when it is fine.

    Checks (see :func:`read_odometry`): finite position, orientation, linear and angular
    twist; position coordinates within ``MAX_COORDINATE`` m; a non-zero orientation
    quaternion (norm > 1e-6); linear speed at most ``max_speed`` m/s.
    """
    try:
        read_odometry(msg, max_speed)
    except OdometryRejected as exc:
        return str(exc)
    return None


def odometry_to_state(msg: Odometry) -> OdometryState:
    """
    Convert an ``Odometry`` message to :class:`OdometryState` (attitude normalised).

    Raises ``ValueError`` if the orientation is zero or not finite; call
    :func:`validate_odometry` first for a human reason.
    """
    p = msg.pose.pose.position
    o = msg.pose.pose.orientation
    v = msg.twist.twist.linear
    w = msg.twist.twist.angular
    n = math.sqrt(o.w * o.w + o.x * o.x + o.y * o.y + o.z * o.z)
    if not math.isfinite(n) or n < MIN_QUATERNION_NORM:
        raise ValueError('orientation quaternion is zero or not finite')
    stamp = msg.header.stamp
    return OdometryState(
        stamp_s=stamp_to_seconds(stamp), frame_id=msg.header.frame_id,
        child_frame_id=msg.child_frame_id, position=(p.x, p.y, p.z),
        attitude=(o.w / n, o.x / n, o.y / n, o.z / n), body_velocity=(v.x, v.y, v.z),
        body_rates=(w.x, w.y, w.z), stamp_ns=stamp_to_nanoseconds(stamp))


def make_odometry(stamp: Time, frame_id: str, child_frame_id: str,
                  position: Sequence[float], attitude: Sequence[float],
                  body_velocity: Sequence[float],
                  body_rates: Sequence[float] = (0.0, 0.0, 0.0)) -> Odometry:
    """
    Build an ``Odometry``: pose (NED m, (w, x, y, z)) in ``frame_id``, body twist.

    ``body_velocity`` (u, v, w) m/s and ``body_rates`` (p, q, r) rad/s are in
    ``child_frame_id``; the covariances stay all zeros (see the module docstring).
    """
    msg = Odometry()
    fill_odometry(msg, stamp_to_nanoseconds(stamp), frame_id, child_frame_id, position,
                  attitude, body_velocity, body_rates)
    return msg


def fill_odometry(msg: Odometry, stamp_ns: int, frame_id: str, child_frame_id: str,
                  position: Sequence[float], attitude: Sequence[float],
                  body_velocity: Sequence[float],
                  body_rates: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
    """
    Write everything :func:`make_odometry` sets into an existing ``Odometry``, in place.

    For a publisher that reuses one message (``publish`` serialises at once): building an
    ``Odometry`` allocates its nested messages and both covariance arrays, which costs
    more than the simulator's physics step. The covariances are left as they are.
    """
    header = msg.header
    header.stamp.sec, header.stamp.nanosec = divmod(int(stamp_ns), 1_000_000_000)
    header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    set_point(msg.pose.pose.position, position)
    set_quaternion(msg.pose.pose.orientation, attitude)
    set_vector3(msg.twist.twist.linear, body_velocity)
    set_vector3(msg.twist.twist.angular, body_rates)


# ------------------------------------------------------------------------ paths

def path_to_waypoints(msg: Path) -> Tuple[np.ndarray, str]:
    """
    Return the waypoints of a ``nav_msgs/Path`` as an (N, 3) float array and its frame.

    Positions only (the pose orientations carry no meaning for LOS guidance). A pose whose
    own ``header.frame_id`` is non-empty and differs from the path's raises ``ValueError``.
    """
    frame_id = msg.header.frame_id
    points = np.zeros((len(msg.poses), 3))
    for i, pose in enumerate(msg.poses):
        pose_frame = pose.header.frame_id
        if pose_frame and pose_frame != frame_id:
            raise ValueError(f"pose {i} is in frame '{pose_frame}', the path in "
                             f"'{frame_id}'")
        pos = pose.pose.position
        points[i, 0] = pos.x
        points[i, 1] = pos.y
        points[i, 2] = pos.z
    return points, frame_id


def waypoints_to_path(points: Sequence[Sequence[float]], frame_id: str,
                      stamp: Optional[Time] = None) -> Path:
    """
    Build a ``nav_msgs/Path`` from NED waypoints (m): every pose in ``frame_id``, identity.

    The one path builder of the package, the demo, the tests and the benchmarks. Values
    are copied as given (NaN and infinities too), so hostile tests can build bad paths.
    """
    msg = Path()
    msg.header.frame_id = frame_id
    if stamp is not None:
        msg.header.stamp = stamp
    poses = []
    for p in np.reshape(points, (-1, 3)).tolist():     # set_point makes them floats
        pose = PoseStamped()
        pose.header.frame_id = frame_id
        if stamp is not None:
            pose.header.stamp = stamp
        set_point(pose.pose.position, p)
        pose.pose.orientation.w = 1.0
        poses.append(pose)
    msg.poses = poses
    return msg


# ---------------------------------------------------------------- stamped types

def make_quaternion_stamped(stamp: Time, frame_id: str,
                            q_wxyz: Sequence[float]) -> QuaternionStamped:
    """Build a ``QuaternionStamped`` from a core quaternion (w, x, y, z)."""
    msg = QuaternionStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    set_quaternion(msg.quaternion, q_wxyz)
    return msg


def make_vector3_stamped(stamp: Time, frame_id: str, v: Sequence[float]) -> Vector3Stamped:
    """Build a ``Vector3Stamped`` from a 3-vector."""
    msg = Vector3Stamped()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    set_vector3(msg.vector, v)
    return msg


def make_point_stamped(stamp: Time, frame_id: str, p: Sequence[float]) -> PointStamped:
    """Build a ``PointStamped`` from a 3-vector (NED m)."""
    msg = PointStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    set_point(msg.point, p)
    return msg
