"""
In-process tests of guidance_node over real DDS (loopback), driven like a user drives it.

Each test gets a fresh rclpy Context with the guidance node and a client node in one
SingleThreadedExecutor; every wait is bounded. The oracle for every command is the
library's LOS law (``quatlos_ros.guidance.los``) evaluated on the same inputs: the harness
runs the node with ``law: los`` and the command filter off (each command then depends on its
own sample only) and every other setting at the library's default (``GuidanceConfig()``,
read, never restated); the laws with memory, their parameters and the drift estimate are
tested in ``test_guidance_laws_node.py``.
"""

import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import paths
import pytest

rclpy = pytest.importorskip('rclpy')

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402, I100 (after the importorskip)
from diagnostic_msgs.msg import DiagnosticStatus  # noqa: E402
from geometry_msgs.msg import PointStamped  # noqa: E402
from geometry_msgs.msg import QuaternionStamped  # noqa: E402
from geometry_msgs.msg import Vector3Stamped  # noqa: E402
from log_recorder import LogRecorder  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from nav_msgs.msg import Path  # noqa: E402
from rcl_interfaces.srv import GetParameters  # noqa: E402
from rcl_interfaces.srv import SetParameters  # noqa: E402
from rcl_interfaces.srv import SetParametersAtomically  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.parameter import parameter_value_to_python  # noqa: E402
from rclpy.qos import QoSProfile  # noqa: E402
from rclpy.qos import ReliabilityPolicy  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from std_srvs.srv import SetBool  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402
from visualization_msgs.msg import Marker  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402
import yaml  # noqa: E402

from quatlos_ros.guidance import Guidance  # noqa: E402, I100
from quatlos_ros.guidance import GuidanceConfig  # noqa: E402
from quatlos_ros.guidance import los  # noqa: E402
from quatlos_ros.guidance import quaternion as quat  # noqa: E402
from quatlos_ros.ros import conversions as conv  # noqa: E402
from quatlos_ros.ros import diagnostics as diag  # noqa: E402
from quatlos_ros.ros import guidance_node  # noqa: E402
from quatlos_ros.ros import parameters  # noqa: E402
from quatlos_ros.ros.log_limiter import LogLimiter  # noqa: E402
from quatlos_ros.ros.parameters import ParameterError  # noqa: E402

pytestmark = pytest.mark.ros

TIMEOUT = 5.0
PATH_A = [[0.0, 0.0, 0.0], [60.0, 0.0, 6.0], [60.0, 60.0, 6.0]]
PATH_B = [[0.0, 0.0, 0.0], [0.0, 80.0, 0.0]]
POSITION = (5.0, 2.0, 1.0)           # projects onto the first segment of both paths
VELOCITY = (1.4, 0.12, -0.05)
ATTITUDE = quat.from_yaw_pitch(0.2, -0.1)
REPO = paths.REPO
DEFAULTS = GuidanceConfig()
#: The settings of the harness's node beyond the defaults: the memoryless law, no filter.
MEMORYLESS = (('law', 'los'), ('command_filter_bandwidth', 0.0))
#: The shipped parameter files, and what each sets apart from the declared defaults.
PARAMETER_FILES = {'guidance.yaml': {}, 'guidance_enu.yaml': {'world_frame': 'odom'}}


class Harness:
    """A guidance node plus a client node that publishes, subscribes and calls services."""

    def __init__(self, overrides=(), cli_args=None, memoryless=True):
        given = dict(overrides)
        if memoryless:
            overrides = [(k, v) for k, v in MEMORYLESS if k not in given] + list(overrides)
        self.context = rclpy.Context()
        self.context.init()
        self.executor = SingleThreadedExecutor(context=self.context)
        self.node = None
        self.client = None
        try:
            self.node = guidance_node.GuidanceNode(
                context=self.context, cli_args=cli_args,
                parameter_overrides=[Parameter(k, value=v) for k, v in overrides])
            self.client = rclpy.create_node('guidance_test_client', context=self.context)
            self.executor.add_node(self.node)
            self.executor.add_node(self.client)
            c = self.client
            self.attitudes, self.errors, self.los_points = [], [], []
            self.diagnostics, self.markers = [], []
            c.create_subscription(QuaternionStamped, 'desired_attitude',
                                  self.attitudes.append, 100)
            c.create_subscription(Vector3Stamped, 'guidance/track_errors',
                                  self.errors.append, 100)
            c.create_subscription(PointStamped, 'guidance/los_point',
                                  self.los_points.append, 100)
            c.create_subscription(DiagnosticArray, '/diagnostics', self.diagnostics.append, 100)
            c.create_subscription(MarkerArray, 'guidance/markers', self.markers.append, 100)
            # ros2 topic pub's default publisher: reliable, volatile, depth 1.
            self.path_pub = c.create_publisher(Path, 'waypoints', parameters.qos_waypoints())
            self.odom_pub = c.create_publisher(
                Odometry, 'odom', QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
            self.set_client = c.create_client(SetParameters, '/guidance/set_parameters')
            self.get_client = c.create_client(GetParameters, '/guidance/get_parameters')
            self.reset_client = c.create_client(Trigger, '/guidance/reset')
            self.enable_client = c.create_client(SetBool, '/guidance/enable')
            self.spin_until(lambda: self.path_pub.get_subscription_count() >= 1
                            and self.odom_pub.get_subscription_count() >= 1
                            and c.count_publishers('desired_attitude') >= 1
                            and c.count_publishers('/diagnostics') >= 1,
                            what='discovery')
        except BaseException:
            self.close()
            raise

    def close(self):
        self.executor.shutdown(timeout_sec=1.0)
        for n in (self.client, self.node):
            if n is not None:
                n.destroy_node()
        self.context.try_shutdown()

    # ---------------------------------------------------------------- helpers

    def spin_until(self, predicate, timeout=TIMEOUT, what='condition'):
        deadline = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > deadline:
                raise AssertionError(f'timed out after {timeout} s waiting for {what}')
            self.executor.spin_once(timeout_sec=0.02)

    def spin_for(self, duration):
        deadline = time.monotonic() + duration
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.02)

    def diag_values(self, msg=None):
        msg = msg or self.diagnostics[-1]
        (status,) = [s for s in msg.status if s.name == diag.GUIDANCE_STATUS_NAME]
        return {kv.key: kv.value for kv in status.values}, status

    def wait_diag(self, predicate, what):
        start = len(self.diagnostics)

        def seen():
            return any(predicate(*self.diag_values(m)) for m in self.diagnostics[start:])
        self.spin_until(seen, what=what)

    def send_path(self, points, frame='world_ned', expect='accepted'):
        key = (diag.GUIDANCE_ACCEPTED_PATHS if expect == 'accepted'
               else diag.GUIDANCE_REJECTED_PATHS)
        before = self.diag_values()[0][key] if self.diagnostics else '0'
        msg = conv.waypoints_to_path(points, frame) if not isinstance(points, Path) else points
        self.path_pub.publish(msg)
        self.wait_diag(lambda v, s: int(v[key]) == int(before) + 1, f'path {expect}')
        return self.diag_values()

    def odometry(self, t, position=POSITION, velocity=VELOCITY, attitude=ATTITUDE,
                 frame='world_ned'):
        return conv.make_odometry(conv.seconds_to_stamp(t), frame, 'base_link_frd',
                                  position, attitude, velocity)

    def send_odom(self, t, expect_output=True, **kwargs):
        """Publish odometry at stamp t; return the answering desired_attitude (or None)."""
        start = len(self.attitudes)
        self.odom_pub.publish(self.odometry(t, **kwargs))
        stamp = conv.seconds_to_stamp(t)
        if expect_output:
            self.spin_until(lambda: any(a.header.stamp == stamp
                                        for a in self.attitudes[start:]),
                            what=f'desired_attitude at t={t}')
            return [a for a in self.attitudes[start:] if a.header.stamp == stamp][-1]
        self.spin_for(0.3)
        assert [a for a in self.attitudes[start:] if a.header.stamp == stamp] == []
        return None

    def call(self, client, request):
        assert client.wait_for_service(timeout_sec=TIMEOUT), client.srv_name
        future = client.call_async(request)
        self.spin_until(future.done, what=f'{client.srv_name} response')
        return future.result()

    def set_params(self, **values):
        request = SetParameters.Request(
            parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in values.items()])
        return self.call(self.set_client, request).results

    def get_param(self, name):
        response = self.call(self.get_client, GetParameters.Request(names=[name]))
        return parameter_value_to_python(response.values[0])


@pytest.fixture
def make_harness():
    made = []

    def factory(**kwargs):
        h = Harness(**kwargs)
        made.append(h)
        return h
    yield factory
    for h in made:
        h.close()


@pytest.fixture
def harness(make_harness):
    return make_harness()


def _library(node):
    """Return a library Guidance with the node's settings in force (the oracle)."""
    return Guidance(node._guidance.config)


def _q(msg):
    return conv.msg_to_quaternion(msg.quaternion)


def _coupled(path, lookahead_h=DEFAULTS.lookahead_horizontal,
             lookahead_v=DEFAULTS.lookahead_vertical, position=POSITION, **kwargs):
    return los.coupled(position, path[0], path[1], lookahead_h, lookahead_v, VELOCITY,
                       ATTITUDE, min_speed=DEFAULTS.min_speed, **kwargs)


# ------------------------------------------------------------------ commands

def test_path_then_odometry_gives_the_library_command_with_the_same_stamp(harness):
    harness.send_path(PATH_A)
    att = harness.send_odom(10.5)
    ref = _coupled(PATH_A)
    assert att.header.frame_id == 'world_ned'
    assert att.header.stamp == conv.seconds_to_stamp(10.5)
    np.testing.assert_allclose(_q(att), ref.quaternion, rtol=0, atol=1e-12)
    harness.spin_until(lambda: harness.errors and harness.los_points, what='track errors')
    err = harness.errors[-1]
    assert err.header.stamp == att.header.stamp
    np.testing.assert_allclose(
        (err.vector.x, err.vector.y, err.vector.z),
        (ref.along_track_error, ref.cross_track_error, ref.vertical_track_error),
        rtol=0, atol=1e-12)
    los_msg = harness.los_points[-1]
    np.testing.assert_allclose((los_msg.point.x, los_msg.point.y, los_msg.point.z),
                               ref.los_point, rtol=0, atol=1e-12)


def test_one_command_per_odometry_message_each_with_its_stamp(harness):
    harness.send_path(PATH_A)
    # A burst within the subscription depth (10, best effort): none may be lost.
    stamps = [20.0 + 0.1 * i for i in range(10)]
    for i, t in enumerate(stamps):
        harness.odom_pub.publish(harness.odometry(t, position=(2.0 + 0.5 * i, 1.0, 0.5)))
    harness.spin_until(lambda: len(harness.attitudes) >= len(stamps), what='10 commands')
    harness.spin_for(0.1)
    got = [conv.stamp_to_nanoseconds(a.header.stamp) for a in harness.attitudes]
    assert got == [conv.stamp_to_nanoseconds(conv.seconds_to_stamp(t)) for t in stamps]
    for i, a in enumerate(harness.attitudes):
        ref = _coupled(PATH_A, position=(2.0 + 0.5 * i, 1.0, 0.5))
        np.testing.assert_allclose(_q(a), ref.quaternion, rtol=0, atol=1e-12)


def test_new_valid_path_replaces_the_old_one(harness):
    harness.send_path(PATH_A)
    harness.send_odom(1.0)
    harness.send_path(PATH_B)
    att = harness.send_odom(2.0)
    np.testing.assert_allclose(_q(att), _coupled(PATH_B).quaternion, rtol=0, atol=1e-12)


def test_no_output_without_a_path(harness):
    harness.send_odom(1.0, expect_output=False)
    harness.wait_diag(lambda v, s: v[diag.GUIDANCE_STATE] == 'idle'
                      and v[diag.GUIDANCE_PATH_STATE] == 'idle', 'idle diagnostics')


def test_odometry_in_an_empty_world_frame_config_stamps_output_in_the_odometry_frame(
        make_harness):
    h = make_harness(overrides=[('world_frame', '')])
    h.send_path(PATH_A, frame='map_ned')
    att = h.send_odom(1.0, frame='odom_ned')
    assert att.header.frame_id == 'odom_ned'
    np.testing.assert_allclose(_q(att), _coupled(PATH_A).quaternion, rtol=0, atol=1e-12)


@pytest.mark.parametrize('by_projection, segment', [(True, 2), (False, 0)])
def test_new_path_starts_on_the_segment_the_vehicle_projects_onto(
        make_harness, by_projection, segment):
    h = make_harness(overrides=[('select_segment_by_projection', by_projection)])
    u_turn = [[0.0, 0.0, 0.0], [60.0, 0.0, 0.0], [60.0, 30.0, 0.0], [0.0, 30.0, 0.0]]
    on_last_segment = (30.0, 31.0, 0.5)   # halfway along segment 0 as well: no switch
    h.send_odom(1.0, expect_output=False, position=on_last_segment)   # idle: no path yet
    h.send_path(u_turn)
    att = h.send_odom(2.0, position=on_last_segment)
    ref = _coupled(u_turn[segment:segment + 2], position=on_last_segment)
    np.testing.assert_allclose(_q(att), ref.quaternion, rtol=0, atol=1e-12)
    h.wait_diag(lambda v, s: v[diag.GUIDANCE_ACTIVE_SEGMENT] == str(segment), 'active segment')


# ----------------------------------------------------------------- bad paths

BAD_PATHS = {
    'too_few_waypoints': ([[1.0, 2.0, 3.0]], 'world_ned', 'too_few'),
    'empty': ([], 'world_ned', 'too_few'),
    'non_finite': ([[0.0, 0.0, 0.0], [math.nan, 10.0, 0.0], [20.0, 0.0, 0.0]],
                   'world_ned', 'non_finite'),
    'infinite': ([[0.0, 0.0, 0.0], [math.inf, 10.0, 0.0]], 'world_ned', 'non_finite'),
    'duplicates_only': ([[5.0, 5.0, 1.0]] * 4, 'world_ned', 'too_few'),
    'radius_too_large': ([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [2.0, 40.0, 0.0]],
                         'world_ned', 'acceptance_radius'),
    'huge_coordinate': ([[0.0, 0.0, 0.0], [1e300, 0.0, 0.0]], 'world_ned', 'out_of_range'),
    'wrong_frame': (PATH_B, 'map', 'wrong frame'),
    'empty_frame': (PATH_B, '', 'wrong frame'),
}


@pytest.mark.parametrize('case', sorted(BAD_PATHS))
def test_bad_path_is_rejected_and_the_old_path_kept(harness, case):
    points, frame, reason_word = BAD_PATHS[case]
    harness.send_path(PATH_A)
    harness.send_odom(1.0)
    values, status = harness.send_path(points, frame=frame, expect='rejected')
    assert reason_word in values[diag.GUIDANCE_LAST_REJECTION_REASON]
    assert values[diag.GUIDANCE_STATE] == 'following'          # state unchanged
    assert status.level == DiagnosticStatus.WARN
    assert 'rejected path' in status.message
    att = harness.send_odom(2.0)
    np.testing.assert_allclose(_q(att), _coupled(PATH_A).quaternion, rtol=0, atol=1e-12)


def test_path_with_a_pose_in_another_frame_is_rejected(harness):
    harness.send_path(PATH_A)
    msg = conv.waypoints_to_path(PATH_B, 'world_ned')
    msg.poses[1].header.frame_id = 'map'
    values, _ = harness.send_path(msg, expect='rejected')
    assert 'map' in values[diag.GUIDANCE_LAST_REJECTION_REASON]


def test_first_bad_path_leaves_the_node_idle(harness):
    values, _ = harness.send_path([[0.0, 0.0, 0.0]], expect='rejected')
    assert values[diag.GUIDANCE_PATH_STATE] == 'idle'
    harness.send_odom(1.0, expect_output=False)


# ------------------------------------------------------------- bad odometry

@pytest.mark.parametrize('kwargs', [
    {'position': (math.nan, 0.0, 0.0)},
    {'position': (0.0, 1e300, 0.0)},
    {'attitude': (0.0, 0.0, 0.0, 0.0)},
    {'velocity': (math.inf, 0.0, 0.0)},
    {'velocity': (150.0, 0.0, 0.0)},
    {'frame': 'map'},
], ids=['nan_position', 'huge_position', 'zero_quaternion', 'inf_velocity', 'absurd_speed',
        'wrong_frame'])
def test_bad_odometry_is_dropped_counted_and_the_node_carries_on(harness, kwargs):
    harness.send_path(PATH_A)
    harness.send_odom(1.0, expect_output=False, **kwargs)
    att = harness.send_odom(2.0)
    np.testing.assert_allclose(_q(att), _coupled(PATH_A).quaternion, rtol=0, atol=1e-12)
    # refused as bad input, not by an error on the way (which would be counted too)
    harness.wait_diag(lambda v, s: v[diag.GUIDANCE_REJECTED_ODOMETRY] == '1'
                      and v[diag.GUIDANCE_CALLBACK_ERRORS] == '0', 'rejected odometry count')


def test_odometry_older_than_the_last_is_dropped_and_equal_stamps_pass(harness):
    harness.send_path(PATH_A)
    harness.send_odom(5.0)
    harness.send_odom(4.0, expect_output=False)
    start = len(harness.attitudes)
    harness.send_odom(5.0)                        # equal to the last accepted: fine
    assert len(harness.attitudes) == start + 1
    harness.wait_diag(lambda v, s: v[diag.GUIDANCE_OUT_OF_ORDER_ODOMETRY] == '1',
                      'out-of-order count')


def test_unexpected_exception_in_a_callback_is_counted_not_fatal(harness, monkeypatch):
    harness.send_path(PATH_A)

    def explode(*args, **kwargs):
        raise RuntimeError('boom')
    monkeypatch.setattr(harness.node._guidance, 'step', explode)
    harness.send_odom(1.0, expect_output=False)
    monkeypatch.undo()
    att = harness.send_odom(2.0)
    assert att is not None
    harness.wait_diag(lambda v, s: v[diag.GUIDANCE_CALLBACK_ERRORS] == '1',
                      'callback error count')


# ---------------------------------------------------------------- staleness

def test_stale_odometry_stops_output_and_recovers(make_harness):
    h = make_harness(overrides=[('odom_timeout', 0.3)])
    h.send_path(PATH_A)
    h.send_odom(1.0)
    h.wait_diag(lambda v, s: v[diag.GUIDANCE_STATE] == diag.STATE_STALE, 'odometry stale')
    values, status = h.diag_values()
    assert status.level == DiagnosticStatus.WARN
    assert h.node.state == diag.STATE_STALE
    att = h.send_odom(1.5)                         # fresh odometry: output again
    np.testing.assert_allclose(_q(att), _coupled(PATH_A).quaternion, rtol=0, atol=1e-12)
    h.wait_diag(lambda v, s: v[diag.GUIDANCE_STATE] == 'following', 'recovery')


def _sim_clock(h):
    clock_pub = h.client.create_publisher(Clock, '/clock', 10)
    h.spin_until(lambda: clock_pub.get_subscription_count() >= 1, what='/clock discovery')

    def set_clock(t):
        clock_pub.publish(Clock(clock=conv.seconds_to_stamp(t)))
        h.spin_until(lambda: h.node.get_clock().now().nanoseconds == int(t * 1e9),
                     what=f'sim time {t}')
    return set_clock


def test_staleness_runs_on_the_node_clock_and_the_steady_clock(make_harness):
    """
    The node feeds its ROS clock (sim time) and the steady clock to the staleness monitor.

    A slow simulation (0.25 s of sim time per s of wall time) stays fresh for longer than
    odom_timeout of wall time; then the simulator dies and takes /clock with it: stale
    after odom_timeout of steady time. The cases themselves: test/unit/test_staleness.py.
    """
    h = make_harness(overrides=[('use_sim_time', True), ('odom_timeout', 0.5)])
    set_clock = _sim_clock(h)
    set_clock(10.0)
    h.send_path(PATH_A)
    h.send_odom(10.0)
    for k in range(1, 11):
        set_clock(10.0 + 0.025 * k)
        h.spin_for(0.1)
    assert h.node.state == 'following'
    h.send_odom(10.25)                        # the last odometry; then /clock stops too
    h.spin_until(lambda: h.node.state == diag.STATE_STALE, timeout=5.0,
                 what='stale with a frozen clock')
    set_clock(10.3)                           # the simulator is back
    assert h.send_odom(10.3) is not None
    assert h.node.state == 'following'


# ----------------------------------------------------------------- services

def test_reset_drops_the_path_and_goes_idle(harness):
    harness.send_path(PATH_A)
    harness.send_odom(1.0)
    response = harness.call(harness.reset_client, Trigger.Request())
    assert response.success
    harness.wait_diag(lambda v, s: v[diag.GUIDANCE_PATH_STATE] == 'idle', 'idle after reset')
    harness.send_odom(2.0, expect_output=False)
    harness.send_path(PATH_B)
    att = harness.send_odom(3.0)
    np.testing.assert_allclose(_q(att), _coupled(PATH_B).quaternion, rtol=0, atol=1e-12)


def _record_logs(harness):
    """Swap the node's logger (and its rate limiter's) for a recorder; return it."""
    log = LogRecorder()
    harness.node._logger = log
    harness.node._limited = LogLimiter(log, guidance_node.LOG_THROTTLE)
    return log


def _path_markers_seen(arrays):
    return any(m.ns == 'path' for a in arrays for m in a.markers)


def test_reset_answers_logs_and_clears_the_markers_for_good(harness):
    harness.send_path(PATH_A)
    harness.send_odom(1.0)
    harness.spin_until(lambda: _path_markers_seen(harness.markers), what='path markers')
    log = _record_logs(harness)
    start = len(harness.markers)
    response = harness.call(harness.reset_client, Trigger.Request())
    assert (response.success, response.message) == (True, 'path dropped, idle')
    assert ('I', 'reset: path dropped, idle') in log.lines
    harness.spin_until(lambda: any(m.action == Marker.DELETEALL for a in harness.markers[start:]
                                   for m in a.markers), what='markers cleared')
    # the diagnostics timer (1 Hz) republishes the path markers while a path is held
    harness.spin_for(1.5)
    assert not _path_markers_seen(harness.markers[start:])


def test_a_failing_reset_is_answered_counted_and_the_node_carries_on(harness):
    harness.send_path(PATH_A)

    def broken():
        raise RuntimeError('no reset today')
    harness.node._guidance.reset = broken
    for count in (1, 2):
        response = harness.call(harness.reset_client, Trigger.Request())
        assert response.success is False
        assert response.message == "reset failed: RuntimeError('no reset today')"
        harness.wait_diag(lambda v, s: v[diag.GUIDANCE_CALLBACK_ERRORS] == str(count),
                          f'{count} callback error(s)')
    att = harness.send_odom(1.0)
    np.testing.assert_allclose(_q(att), _coupled(PATH_A).quaternion, rtol=0, atol=1e-12)


def test_each_rejected_odometry_is_counted_and_logged_with_its_reason(harness):
    harness.send_path(PATH_A)
    log = _record_logs(harness)
    harness.send_odom(1.0, expect_output=False, position=(math.nan, 0.0, 0.0))
    harness.send_odom(2.0, expect_output=False, frame='map')     # its own log key
    harness.send_odom(3.0, expect_output=False, position=(0.0, math.inf, 0.0))  # held back
    harness.wait_diag(lambda v, s: v[diag.GUIDANCE_REJECTED_ODOMETRY] == '3'
                      and v[diag.GUIDANCE_CALLBACK_ERRORS] == '0', 'three rejections')
    warnings = [text for level, text in log.lines
                if level == 'W' and text.startswith('rejected odometry')]
    assert len(warnings) == 2, warnings
    assert warnings[0].startswith('rejected odometry: ') and 'position' in warnings[0]
    assert warnings[1] == "rejected odometry: frame 'map' is not the world frame 'world_ned'"


def test_enable_false_pauses_output_and_true_resumes(harness):
    harness.send_path(PATH_A)
    harness.send_odom(1.0)
    assert harness.call(harness.enable_client, SetBool.Request(data=False)).success
    harness.wait_diag(lambda v, s: v[diag.GUIDANCE_OUTPUT] == 'paused', 'paused')
    harness.send_odom(2.0, expect_output=False)
    assert harness.call(harness.enable_client, SetBool.Request(data=True)).success
    att = harness.send_odom(3.0)
    np.testing.assert_allclose(_q(att), _coupled(PATH_A).quaternion, rtol=0, atol=1e-12)


# --------------------------------------------------------------- parameters

def test_parameter_update_through_the_service_changes_the_law(harness):
    harness.send_path(PATH_A)
    (result,) = harness.set_params(lookahead_horizontal=3.5)
    assert result.successful, result.reason
    att = harness.send_odom(1.0)
    ref = _coupled(PATH_A, lookahead_h=3.5)
    np.testing.assert_allclose(_q(att), ref.quaternion, rtol=0, atol=1e-12)
    assert harness.get_param('lookahead_horizontal') == 3.5


def test_mode_update_switches_to_the_horizontal_law(harness):
    harness.send_path(PATH_A)
    (result,) = harness.set_params(mode='horizontal', compensate_sideslip=False)[:1]
    assert result.successful, result.reason
    att = harness.send_odom(1.0)
    ref = los.horizontal(POSITION, PATH_A[0], PATH_A[1], DEFAULTS.lookahead_horizontal,
                         VELOCITY, compensate=False, attitude=ATTITUDE,
                         min_speed=DEFAULTS.min_speed)
    np.testing.assert_allclose(_q(att), ref.quaternion, rtol=0, atol=1e-12)


REFUSED = [
    ('lookahead_horizontal', math.nan),
    ('lookahead_horizontal', math.inf),
    ('lookahead_horizontal', -2.0),
    ('lookahead_horizontal', 0.0),
    ('lookahead_vertical', 0.0),
    ('acceptance_radius', -1.0),
    ('acceptance_radius', 70.0),        # not below PATH_A's shortest segment (60 m)
    ('odom_timeout', 0.0),
    ('odom_timeout', math.nan),
    ('min_speed', -0.1),
    ('mode', 'spiral'),
    ('end_behavior', 'loop'),
    ('representation', 'rpy'),
    ('lookahead_horizontal', 8),        # integer: wrong type
    ('lookahead_horizontal', 'far'),
    ('compensate_sideslip', 1),
    ('mode', 2.0),
    ('world_frame', 'map'),             # read-only
]


@pytest.mark.parametrize('name, value', REFUSED, ids=[f'{n}={v!r}' for n, v in REFUSED])
def test_invalid_parameter_is_refused_with_a_reason_and_the_old_value_kept(
        harness, name, value):
    harness.send_path(PATH_A)
    old = harness.get_param(name)
    (result,) = harness.set_params(**{name: value})
    assert not result.successful
    assert result.reason
    assert harness.get_param(name) == old
    # still commanding with the old settings
    att = harness.send_odom(1.0)
    np.testing.assert_allclose(_q(att), _coupled(PATH_A).quaternion, rtol=0, atol=1e-12)
    harness.wait_diag(lambda v, s: v[diag.GUIDANCE_LAST_PARAMETER_REFUSAL] == result.reason,
                      'refusal in diagnostics')


def test_atomic_update_with_one_bad_value_changes_nothing(harness):
    harness.send_path(PATH_A)
    client = harness.client.create_client(SetParametersAtomically,
                                          '/guidance/set_parameters_atomically')
    req = SetParametersAtomically.Request(parameters=[
        Parameter('lookahead_horizontal', value=4.0).to_parameter_msg(),
        Parameter('mode', value='spiral').to_parameter_msg()])
    assert not harness.call(client, req).result.successful
    assert harness.get_param('lookahead_horizontal') == DEFAULTS.lookahead_horizontal
    assert harness.get_param('mode') == DEFAULTS.mode


def test_on_set_callback_only_validates_and_the_post_set_callback_applies(harness):
    """The on-set callback decides without side effects; only post-set changes state."""
    node = harness.node
    harness.send_path(PATH_A)
    before = node._guidance.config
    ok = node._params.on_set([Parameter('lookahead_horizontal', value=3.5),
                              Parameter('odom_timeout', value=9.0)])
    refused = node._params.on_set([Parameter('acceptance_radius', value=70.0)])
    assert ok.successful and not refused.successful
    assert 'shortest segment' in refused.reason
    assert node._guidance.config == before
    assert node._staleness.timeout_ns == 1_000_000_000
    assert node._params['lookahead_horizontal'] == DEFAULTS.lookahead_horizontal
    (result,) = node.set_parameters([Parameter('lookahead_horizontal', value=3.5)])
    assert result.successful
    assert node._guidance.config.lookahead_horizontal == 3.5
    assert node._params['lookahead_horizontal'] == 3.5


def test_guidance_is_built_from_the_start_values_before_any_update(make_harness):
    h = make_harness(overrides=[('lookahead_horizontal', 4.0), ('odom_timeout', 2.5),
                                ('mode', 'horizontal')])
    cfg = h.node._guidance.config
    assert (cfg.lookahead_horizontal, cfg.mode) == (4.0, 'horizontal')
    assert h.node._staleness.timeout_ns == 2_500_000_000


@pytest.mark.parametrize('how', ['parameter_overrides', 'command_line'])
def test_unknown_parameter_is_warned_about_with_the_closest_name_and_ignored(
        make_harness, capfd, how):
    if how == 'parameter_overrides':
        h = make_harness(overrides=[('lookahead_horizantal', 5.0)])
    else:
        h = make_harness(cli_args=['--ros-args', '-p', 'lookahead_horizantal:=5.0'])
    out, err = capfd.readouterr()
    (line,) = [ln for ln in (out + err).splitlines() if 'lookahead_horizantal' in ln]
    assert 'WARN' in line and "did you mean 'lookahead_horizontal'" in line, line
    assert h.node._params.unknown == [('lookahead_horizantal', 'lookahead_horizontal')]
    assert not h.node.has_parameter('lookahead_horizantal')
    assert h.node.get_parameter('lookahead_horizontal').value == DEFAULTS.lookahead_horizontal
    h.send_path(PATH_A)
    att = h.send_odom(1.0)                   # the node runs, with the default lookahead
    np.testing.assert_allclose(_q(att), _coupled(PATH_A).quaternion, rtol=0, atol=1e-12)


def test_ros_own_parameters_are_never_unknown(make_harness, capfd):
    h = make_harness(overrides=[('use_sim_time', False),
                                ('qos_overrides./odom.subscription.depth', 5)])
    assert h.node._params.unknown == []
    out, err = capfd.readouterr()
    assert 'unknown parameter' not in out + err


def test_closest_name_is_the_most_similar_declared_name():
    declared = [s.name for s in guidance_node.PARAMETERS]
    assert parameters.closest_name('lookahead_horizantal', declared) == 'lookahead_horizontal'
    assert parameters.closest_name('lookahead_vert', declared) == 'lookahead_vertical'
    assert parameters.closest_name('odom_time_out', declared) == 'odom_timeout'
    assert parameters.closest_name('x', []) is None
    assert parameters.unknown_overrides(
        ['mode', 'use_sim_time', 'qos_overrides./a.publisher.depth', 'Mode'], declared
    ) == [('Mode', 'mode')]


def test_descriptors_carry_ranges_choices_and_read_only(harness):
    node = harness.node
    d = node.describe_parameter('lookahead_horizontal')
    assert d.floating_point_range and d.floating_point_range[0].from_value > 0.0
    assert d.description
    assert 'horizontal' in node.describe_parameter('mode').additional_constraints
    assert 'los, ilos, alos' in node.describe_parameter('law').additional_constraints
    assert node.describe_parameter('world_frame').read_only
    for spec in guidance_node.PARAMETERS:
        d = node.describe_parameter(spec.name)
        assert d.description, spec.name
        if isinstance(spec.default, float):
            # Every double has a range and a unit (or is a ratio, said so).
            assert d.floating_point_range, spec.name
            assert spec.unit, spec.name


@pytest.mark.parametrize('overrides, words', [
    ([('mode', 'spiral')], 'mode'),
    ([('lookahead_horizontal', -1.0)], 'lookahead_horizontal'),
    ([('lookahead_vertical', math.nan)], 'lookahead_vertical'),
    ([('acceptance_radius', 8)], 'wrong type'),
])
def test_invalid_start_parameters_refuse_to_start(overrides, words):
    context = rclpy.Context()
    context.init()
    try:
        with pytest.raises(ParameterError, match=words):
            guidance_node.GuidanceNode(
                context=context,
                parameter_overrides=[Parameter(k, value=v) for k, v in overrides])
    finally:
        context.try_shutdown()


def test_main_exits_non_zero_on_an_invalid_parameter_file_value(tmp_path):
    params_file = tmp_path / 'bad.yaml'
    params_file.write_text('/**:\n  guidance:\n    ros__parameters:\n'
                           '      lookahead_horizontal: -3.0\n')
    code = guidance_node.main(['guidance_node', '--ros-args', '--params-file',
                               str(params_file)])
    assert code == 2


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_node_process_shuts_down_cleanly_on_signal(sig):
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join(p for p in (REPO, env.get('PYTHONPATH')) if p)
    proc = subprocess.Popen([sys.executable, '-m', 'quatlos_ros.ros.guidance_node'], cwd=REPO,
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + 15.0
        lines = []
        while time.monotonic() < deadline:       # wait for the 'ready' log line
            line = proc.stdout.readline()
            lines.append(line)
            if 'guidance ready' in line or not line:
                break
        assert any('guidance ready' in line for line in lines), lines
        proc.send_signal(sig)
        out, _ = proc.communicate(timeout=10.0)
        assert proc.returncode == 0, out
        assert 'Traceback' not in out, out
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=5.0)


def _declared_defaults():
    return {spec.name: spec.default for spec in guidance_node.PARAMETERS}


def test_every_guidance_setting_is_a_parameter_with_the_library_default():
    declared = _declared_defaults()
    fields = GuidanceConfig.field_names()
    assert set(fields) <= set(declared), set(fields) - set(declared)
    for name in fields:
        value = getattr(DEFAULTS, name)
        assert declared[name] == value and type(declared[name]) is type(value), name


@pytest.mark.parametrize('name', sorted(PARAMETER_FILES))
def test_config_yaml_lists_every_declared_parameter_with_its_default(make_harness, name):
    path = os.path.join(REPO, 'config', name)
    with open(path, encoding='utf-8') as f:
        values = yaml.safe_load(f)['/**']['guidance']['ros__parameters']
    declared = _declared_defaults()
    assert set(values) == set(declared), (
        f'{name}: missing {sorted(set(declared) - set(values))}, '
        f'undeclared {sorted(set(values) - set(declared))}')
    # The library's own defaults (GuidanceConfig()), then the node's, then the file's own.
    expected = dict(declared, **{f: getattr(DEFAULTS, f) for f in GuidanceConfig.field_names()})
    expected.update(PARAMETER_FILES[name])
    stale = {k: (values[k], expected[k]) for k in values
             if values[k] != expected[k] or type(values[k]) is not type(declared[k])}
    assert not stale, f'{name}: key: (file value, default) to update: {stale}'
    h = make_harness(cli_args=['--ros-args', '--params-file', path], memoryless=False)
    for key, value in expected.items():
        assert h.node.get_parameter(key).value == value, key
    assert h.node._guidance.config == GuidanceConfig(**{
        f: expected[f] for f in GuidanceConfig.field_names()})


# -------------------------------------------------------- diagnostics, markers

def test_diagnostics_identify_the_node_and_repeat_at_one_hertz(harness):
    harness.send_path(PATH_A)
    harness.send_odom(1.0)
    start = len(harness.diagnostics)
    t0 = time.monotonic()
    harness.spin_until(lambda: len(harness.diagnostics) >= start + 2, timeout=3.5,
                       what='two periodic diagnostics')
    assert time.monotonic() - t0 < 3.0
    values, status = harness.diag_values()
    assert status.hardware_id == '/guidance'
    assert status.name == 'quatlos_ros: guidance'
    assert values[diag.GUIDANCE_ACTIVE_SEGMENT] == '0'
    assert values[diag.GUIDANCE_NUM_SEGMENTS] == '2'
    # The path flown (fillets with the default turn radius): the library on the same input.
    oracle = _library(harness.node)
    oracle.set_path(PATH_A, position=POSITION)
    expected = oracle.step(POSITION, VELOCITY, ATTITUDE, 1.0).distance_to_go
    assert float(values[diag.GUIDANCE_DISTANCE_TO_GO]) == pytest.approx(expected, abs=2e-3)
    for key in (diag.GUIDANCE_STATE, diag.GUIDANCE_LAST_REJECTION_REASON,
                diag.GUIDANCE_REJECTED_ODOMETRY, diag.GUIDANCE_REJECTED_PATHS,
                diag.GUIDANCE_LAST_PARAMETER_REFUSAL):
        assert key in values


def test_segment_switch_publishes_diagnostics_at_once(harness):
    harness.send_path(PATH_A)
    harness.send_odom(1.0)
    harness.send_odom(2.0, position=(59.5, 0.5, 6.0))   # inside the acceptance sphere
    harness.wait_diag(lambda v, s: v[diag.GUIDANCE_ACTIVE_SEGMENT] == '1', 'segment 1')


@pytest.mark.parametrize('turn_radius', [0.0, 10.0])
def test_markers_show_path_waypoints_segment_and_los_vector(make_harness, turn_radius):
    harness = make_harness(overrides=[('turn_radius', turn_radius)])
    harness.send_path(PATH_A)
    harness.spin_until(lambda: any(m.ns == 'path' for a in harness.markers for m in a.markers),
                       what='path markers')
    by_ns = {m.ns: m for a in harness.markers for m in a.markers}
    # The line is the path flown, fillets included: the library's, on the same settings.
    oracle = _library(harness.node)
    oracle.set_path(PATH_A, position=POSITION)
    flown = [tuple(p) for p in oracle.flown_path()]
    assert by_ns['path'].type == Marker.LINE_STRIP
    assert [(p.x, p.y, p.z) for p in by_ns['path'].points] == flown
    assert len(flown) == 3 if turn_radius == 0.0 else len(flown) > 3
    assert by_ns['waypoints'].type == Marker.SPHERE_LIST
    assert [(p.x, p.y, p.z) for p in by_ns['waypoints'].points] == [tuple(p) for p in PATH_A]
    assert by_ns['path'].header.frame_id == 'world_ned'
    harness.send_odom(1.0)
    harness.spin_until(lambda: any(m.ns == 'los' for a in harness.markers for m in a.markers),
                       what='LOS marker')
    arrow = [m for a in harness.markers for m in a.markers if m.ns == 'los'][-1]
    assert arrow.type == Marker.ARROW
    ref = _coupled(PATH_A)
    tip = arrow.points[1]
    np.testing.assert_allclose((tip.x, tip.y, tip.z), ref.los_point, atol=1e-12)
    segment = [m for a in harness.markers for m in a.markers if m.ns == 'active_segment'][-1]
    assert segment.type == Marker.LINE_LIST and len(segment.points) == 2


def test_dynamic_markers_are_throttled_not_per_message(harness):
    harness.send_path(PATH_A)
    harness.spin_for(0.1)
    start = len(harness.markers)
    t0 = time.monotonic()
    for i in range(40):
        harness.send_odom(1.0 + 0.01 * i)
    elapsed = time.monotonic() - t0
    los_arrays = [a for a in harness.markers[start:] if any(m.ns == 'los' for m in a.markers)]
    assert 1 <= len(los_arrays) <= 1 + elapsed / 0.2 + 1
