"""
Tests of quatlos_ros.ros.conversions: message <-> core round trips, field types, validation.

conftest.py sets ROS_PYTHON_CHECK_FIELDS=1, so every assignment of a non-float to a
float64 field inside the conversions raises instead of publishing garbage.
"""

import math
import os

import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy')

from geometry_msgs.msg import Point  # noqa: E402, I100 (after the importorskip)
from geometry_msgs.msg import Quaternion  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from nav_msgs.msg import Path  # noqa: E402
from rclpy.serialization import deserialize_message  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402

from quatlos_ros.guidance import path  # noqa: E402, I100
from quatlos_ros.ros import conversions as conv  # noqa: E402
from quatlos_ros.ros import names as topics  # noqa: E402

pytestmark = pytest.mark.ros


def _float_fields(msg, prefix=''):
    """
    Yield (name, value) for every scalar float field of a message, recursively.

    Fixed-size float arrays (covariances) are numpy float64 arrays in rclpy; they cannot
    hold a wrong type, so they are checked for dtype only.
    """
    for name, ftype in msg.get_fields_and_field_types().items():
        value = getattr(msg, name)
        if ftype in ('double', 'float'):
            yield prefix + name, value
        elif ftype.startswith('double[') or ftype.startswith('float['):
            assert np.asarray(value).dtype in (np.float64, np.float32), name
        elif hasattr(value, 'get_fields_and_field_types'):
            yield from _float_fields(value, prefix + name + '.')
        elif isinstance(value, list):
            for i, item in enumerate(value):
                if hasattr(item, 'get_fields_and_field_types'):
                    yield from _float_fields(item, f'{prefix}{name}[{i}].')


def test_field_checks_are_active_in_this_test_run():
    assert os.environ.get('ROS_PYTHON_CHECK_FIELDS') == '1'
    p = Point()
    with pytest.raises(AssertionError):
        p.x = 1   # an int into a float64 field


# ------------------------------------------------------------------------ time

@pytest.mark.parametrize('t, sec, nanosec', [
    (0.0, 0, 0), (1.5, 1, 500_000_000), (12.000000001, 12, 1),
    (1.9999999999, 2, 0), (-0.25, -1, 750_000_000),
])
def test_seconds_to_stamp_splits_and_carries(t, sec, nanosec):
    stamp = conv.seconds_to_stamp(t)
    assert (stamp.sec, stamp.nanosec) == (sec, nanosec)
    assert conv.stamp_to_seconds(stamp) == pytest.approx(t, abs=1e-9)
    assert conv.stamp_to_nanoseconds(stamp) == sec * 1_000_000_000 + nanosec


def test_seconds_to_stamp_accepts_numpy_and_int():
    assert conv.seconds_to_stamp(np.float32(2.0)).sec == 2
    assert conv.seconds_to_stamp(3).sec == 3


# ------------------------------------------------------------------ quaternions

def test_quaternion_to_msg_reorders_scalar_first_to_scalar_last():
    q = (0.1, 0.2, 0.3, 0.4)  # (w, x, y, z), deliberately distinct
    msg = conv.quaternion_to_msg(q)
    assert (msg.x, msg.y, msg.z, msg.w) == (0.2, 0.3, 0.4, 0.1)
    assert conv.msg_to_quaternion(msg) == q


def test_msg_to_quaternion_reads_w_first():
    msg = Quaternion(x=1.0, y=2.0, z=3.0, w=4.0)
    assert conv.msg_to_quaternion(msg) == (4.0, 1.0, 2.0, 3.0)


def test_quaternion_to_msg_accepts_numpy_and_int_components():
    msg = conv.quaternion_to_msg(np.array([1, 0, 0, 0], dtype=np.float32))
    assert (msg.w, msg.x) == (1.0, 0.0)
    msg = conv.quaternion_to_msg((1, 0, 0, 0))
    assert all(isinstance(v, float) for v in (msg.w, msg.x, msg.y, msg.z))


# -------------------------------------------------------------------- odometry

def _odometry(position=(1.0, -2.0, 3.5), attitude=(0.9, 0.1, -0.3, 0.2),
              velocity=(1.5, 0.1, -0.05), rates=(0.01, -0.02, 0.03), t=12.25):
    return conv.make_odometry(conv.seconds_to_stamp(t), topics.WORLD_FRAME,
                              topics.BODY_FRAME, position, attitude, velocity, rates)


def test_odometry_round_trip_through_serialisation():
    q = (0.9, 0.1, -0.3, 0.2)
    n = math.sqrt(sum(c * c for c in q))
    msg = deserialize_message(serialize_message(_odometry(attitude=q)), Odometry)
    state = conv.odometry_to_state(msg)
    assert state.stamp_s == pytest.approx(12.25, abs=1e-9)
    assert state.stamp_ns == 12_250_000_000
    assert state.frame_id == 'world_ned' and state.child_frame_id == 'base_link_frd'
    assert state.position == (1.0, -2.0, 3.5)
    assert state.attitude == pytest.approx(tuple(c / n for c in q), abs=1e-15)
    assert state.body_velocity == (1.5, 0.1, -0.05)
    assert state.body_rates == (0.01, -0.02, 0.03)


def test_odometry_pose_is_scalar_last_on_the_wire():
    msg = _odometry(attitude=(0.5, 0.5, -0.5, 0.5))
    o = msg.pose.pose.orientation
    assert (o.x, o.y, o.z, o.w) == (0.5, -0.5, 0.5, 0.5)


def test_make_odometry_with_numpy_and_int_inputs_has_only_float_fields():
    msg = conv.make_odometry(
        conv.seconds_to_stamp(1.0), 'world_ned', 'base_link_frd',
        np.array([1, 2, 3], dtype=np.int64), np.array([1, 0, 0, 0], dtype=np.float32),
        [np.float32(1.25), 0, np.array(0.5)], (0, 0, 1))
    fields = dict(_float_fields(msg))
    assert len(fields) == 3 + 4 + 3 + 3
    assert all(type(v) is float for v in fields.values()), fields
    assert msg.pose.pose.position.z == 3.0
    assert msg.twist.twist.linear.x == 1.25 and msg.twist.twist.linear.z == 0.5
    assert msg.twist.twist.angular.z == 1.0


def test_make_odometry_leaves_covariance_zero():
    msg = _odometry()
    assert list(msg.pose.covariance) == [0.0] * 36
    assert list(msg.twist.covariance) == [0.0] * 36


def test_odometry_to_state_normalises_a_non_unit_quaternion():
    state = conv.odometry_to_state(_odometry(attitude=(2.0, 0.0, 0.0, 0.0)))
    assert state.attitude == (1.0, 0.0, 0.0, 0.0)


def test_odometry_to_state_refuses_a_zero_quaternion():
    with pytest.raises(ValueError) as info:
        conv.odometry_to_state(_odometry(attitude=(0.0, 0.0, 0.0, 0.0)))
    assert str(info.value) == 'orientation quaternion is zero or not finite'


def test_odometry_to_state_takes_a_quaternion_of_the_least_norm_and_refuses_below():
    tiny = conv.MIN_QUATERNION_NORM
    state = conv.odometry_to_state(_odometry(attitude=(tiny, 0.0, 0.0, 0.0)))
    assert state.attitude == (1.0, 0.0, 0.0, 0.0)
    with pytest.raises(ValueError):
        conv.odometry_to_state(_odometry(attitude=(math.nextafter(tiny, 0.0), 0.0, 0.0,
                                                   0.0)))


def test_valid_odometry_passes_validation():
    assert conv.validate_odometry(_odometry()) is None
    # exactly at the plausible-speed limit is still fine
    assert conv.validate_odometry(_odometry(velocity=(100.0, 0.0, 0.0))) is None


@pytest.mark.parametrize('kwargs, words', [
    ({'position': (math.nan, 0.0, 0.0)}, 'position'),
    ({'position': (0.0, math.inf, 0.0)}, 'position'),
    ({'position': (0.0, 0.0, -1e300)}, 'position'),
    ({'attitude': (math.nan, 0.0, 0.0, 1.0)}, 'orientation'),
    ({'attitude': (0.0, 0.0, 0.0, 0.0)}, 'zero'),
    ({'attitude': (1e-9, 0.0, 0.0, 0.0)}, 'zero'),
    ({'velocity': (0.0, -math.inf, 0.0)}, 'linear'),
    ({'rates': (0.0, 0.0, math.nan)}, 'angular'),
    ({'velocity': (80.0, 80.0, 0.0)}, 'speed'),
])
def test_invalid_odometry_is_explained(kwargs, words):
    reason = conv.validate_odometry(_odometry(**kwargs))
    assert reason is not None and words in reason


@pytest.mark.parametrize('axis', [0, 1, 2])
def test_odometry_and_paths_share_the_path_managers_coordinate_limit(axis):
    """One limit: odometry beyond path.MAX_COORDINATE is refused, as such a waypoint is."""
    limit = path.MAX_COORDINATE
    assert conv.MAX_COORDINATE == limit
    at, beyond = [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]
    at[axis], beyond[axis] = -limit, math.nextafter(limit, math.inf)
    assert conv.validate_odometry(_odometry(position=tuple(at))) is None
    assert 'beyond the plausible' in conv.validate_odometry(_odometry(position=tuple(beyond)))
    with pytest.raises(path.PathRejected):
        path.validate_waypoints([[0.0, 0.0, 0.0], beyond], 1.0)


def test_read_odometry_agrees_with_odometry_to_state():
    msg = _odometry(attitude=(0.3, -0.2, 0.6, 0.1))
    position, velocity, attitude = conv.read_odometry(msg)
    state = conv.odometry_to_state(msg)
    assert position == state.position
    assert velocity == state.body_velocity
    assert attitude == state.attitude
    assert math.fsum(c * c for c in attitude) == pytest.approx(1.0, abs=1e-15)


_POSE = (1.0, -2.0, 3.5, 0.1, -0.3, 0.2, 0.9)        # x, y, z, qx, qy, qz, qw
_TWIST = (1.5, 0.1, -0.05, 0.01, -0.02, 0.03)       # u, v, w, p, q, r
_REASONS = ['non-finite position'] * 3 + ['non-finite orientation'] * 4


@pytest.mark.parametrize('bad', [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize('index', range(13))
def test_check_odometry_refuses_each_non_finite_value_alone(index, bad):
    pose, twist = list(_POSE), list(_TWIST)
    if index < 7:
        pose[index] = bad
        reason = _REASONS[index]
    else:
        twist[index - 7] = bad
        reason = 'non-finite linear velocity' if index < 10 else 'non-finite angular velocity'
    with pytest.raises(conv.OdometryRejected) as info:
        conv.check_odometry(pose, twist)
    assert str(info.value) == reason


def test_check_odometry_norm_boundary_and_reasons():
    tiny = conv.MIN_QUATERNION_NORM
    position, velocity, attitude = conv.check_odometry((0.0, 0.0, 0.0, 0.0, 0.0, 0.0, tiny),
                                                       _TWIST)
    assert attitude == (1.0, 0.0, 0.0, 0.0)
    below = math.nextafter(tiny, 0.0)
    with pytest.raises(conv.OdometryRejected) as info:
        conv.check_odometry((0.0, 0.0, 0.0, 0.0, 0.0, 0.0, below), _TWIST)
    assert str(info.value) == 'zero orientation quaternion'
    with pytest.raises(conv.OdometryRejected) as info:
        conv.check_odometry(_POSE, (0.0, 0.0, -120.0, 0.0, 0.0, 0.0))
    assert str(info.value) == 'speed 120.0 m/s above the plausible 100.0 m/s'
    assert conv.check_odometry(_POSE, _TWIST) == conv.read_odometry(
        _odometry(position=_POSE[:3], attitude=_POSE[6:] + _POSE[3:6], velocity=_TWIST[:3],
                  rates=_TWIST[3:]))


def test_read_odometry_raises_with_the_validation_reason():
    msg = _odometry(velocity=(0.0, 0.0, -120.0))
    with pytest.raises(conv.OdometryRejected) as info:
        conv.read_odometry(msg)
    assert str(info.value) == conv.validate_odometry(msg)


def test_validate_odometry_speed_limit_is_configurable():
    msg = _odometry(velocity=(5.0, 0.0, 0.0))
    assert conv.validate_odometry(msg, max_speed=4.0) is not None
    assert conv.validate_odometry(msg, max_speed=6.0) is None


# ------------------------------------------------------------------------ paths

def test_path_round_trip_through_serialisation():
    points = np.array([[0.0, 0.0, 0.0], [50.0, 10.0, 5.0], [100.0, -20.0, 12.5]])
    msg = conv.waypoints_to_path(points, 'world_ned', conv.seconds_to_stamp(3.0))
    msg = deserialize_message(serialize_message(msg), Path)
    waypoints, frame = conv.path_to_waypoints(msg)
    assert frame == 'world_ned'
    assert waypoints.dtype == np.float64 and waypoints.shape == (3, 3)
    np.testing.assert_array_equal(waypoints, points)
    assert msg.header.stamp.sec == 3
    assert all(p.pose.orientation.w == 1.0 for p in msg.poses)


def test_each_coordinate_of_a_path_lands_in_its_own_column():
    points = [[1.0, 2.0, 3.0], [-4.0, -5.0, -6.0]]
    waypoints, _ = conv.path_to_waypoints(conv.waypoints_to_path(points, 'world_ned'))
    np.testing.assert_array_equal(waypoints, points)
    assert waypoints.dtype == np.float64


def test_waypoints_that_are_no_3_vectors_are_refused_with_a_value_error():
    with pytest.raises(ValueError):
        conv.waypoints_to_path([[0.0, 1.0], [2.0, 3.0]], 'world_ned')


def test_waypoints_to_path_accepts_integer_lists():
    msg = conv.waypoints_to_path([[0, 0, 0], [10, 0, 2]], 'world_ned')
    fields = dict(_float_fields(msg))
    assert all(type(v) is float for v in fields.values())
    assert msg.poses[1].pose.position.z == 2.0


def test_empty_path_gives_no_waypoints():
    waypoints, frame = conv.path_to_waypoints(Path())
    assert waypoints.shape == (0, 3) and frame == ''


def test_path_with_a_pose_in_another_frame_is_refused():
    msg = conv.waypoints_to_path([[0, 0, 0], [10, 0, 0]], 'world_ned')
    msg.poses[1].header.frame_id = 'map'
    with pytest.raises(ValueError, match='map'):
        conv.path_to_waypoints(msg)


def test_path_poses_without_frame_inherit_the_path_frame():
    msg = conv.waypoints_to_path([[0, 0, 0], [10, 0, 0]], 'world_ned')
    for pose in msg.poses:
        pose.header.frame_id = ''
    waypoints, frame = conv.path_to_waypoints(msg)
    assert frame == 'world_ned' and waypoints.shape == (2, 3)


# ---------------------------------------------------------------- stamped types

def test_stamped_builders_copy_stamp_frame_and_values():
    stamp = conv.seconds_to_stamp(7.125)
    q = conv.make_quaternion_stamped(stamp, 'world_ned', (0.0, 1.0, 0.0, 0.0))
    v = conv.make_vector3_stamped(stamp, 'world_ned', np.array([1, -2, 3]))
    p = conv.make_point_stamped(stamp, 'world_ned', (4, 5.5, np.float32(6.0)))
    for msg in (q, v, p):
        assert msg.header.stamp == stamp and msg.header.frame_id == 'world_ned'
        assert all(type(val) is float for _, val in _float_fields(msg))
    assert (q.quaternion.w, q.quaternion.x) == (0.0, 1.0)
    assert (v.vector.x, v.vector.y, v.vector.z) == (1.0, -2.0, 3.0)
    assert (p.point.x, p.point.y, p.point.z) == (4.0, 5.5, 6.0)


@pytest.mark.parametrize('t_ns', [0, 1, 999_999_999, 1_000_000_000, 164_900_000_000,
                                  2**40 + 7])
def test_nanoseconds_to_stamp_is_exact_and_inverts_stamp_to_nanoseconds(t_ns):
    stamp = conv.nanoseconds_to_stamp(t_ns)
    assert 0 <= stamp.nanosec < 1_000_000_000
    assert conv.stamp_to_nanoseconds(stamp) == t_ns
