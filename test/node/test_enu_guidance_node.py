"""
An ENU / FLU vehicle end to end through ``guidance_node`` (REP 103; MATH.md §1.6).

The node starts with the shipped ``config/guidance_enu.yaml`` (world frame ``odom``), is
sent the shipped ``config/mission_square_enu.yaml``, and is fed odometry in ENU world /
FLU body (frame ``odom``, child ``base_link``, as robot_localization publishes it). The
oracle is the NED guidance on the same vehicle states converted to NED
(``mission_square.yaml``, the same square): every desired attitude the node publishes
is that NED command converted to ENU / FLU, its track errors are (x_e, -y_e, -z_e), and
every output (attitude, errors, LOS point, markers) is stamped in ``odom``. A NED path is
refused by the ENU node.
"""

import os
import time

from enu import angle_between, attitude_to_enu, attitude_to_ned, BODY, point_to_enu, WORLD
import numpy as np
import paths
import pytest

rclpy = pytest.importorskip('rclpy')

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402, I100 (after the importorskip)
from geometry_msgs.msg import PointStamped  # noqa: E402
from geometry_msgs.msg import QuaternionStamped  # noqa: E402
from geometry_msgs.msg import Vector3Stamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from nav_msgs.msg import Path  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402

from quatlos_ros.guidance import quaternion as quat  # noqa: E402, I100
from quatlos_ros.guidance.guidance import Guidance  # noqa: E402
from quatlos_ros.ros import conversions as conv  # noqa: E402
from quatlos_ros.ros import diagnostics as diag  # noqa: E402
from quatlos_ros.ros import guidance_node  # noqa: E402
from quatlos_ros.ros import parameters  # noqa: E402
from quatlos_ros.sim.mission_file import load_mission  # noqa: E402
from ros_testing import wait_for  # noqa: E402

pytestmark = pytest.mark.ros

CONFIG = os.path.join(paths.REPO, 'config')
ENU_PARAMS = os.path.join(CONFIG, 'guidance_enu.yaml')
ENU_FRAME = 'odom'
ENU_BODY = 'base_link'
STATES = 40
TIMEOUT = 10.0


class EnuHarness:
    """The guidance node with the ENU parameter file, and a client node."""

    def __init__(self):
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.node = guidance_node.GuidanceNode(
            context=self.context, cli_args=['--ros-args', '--params-file', ENU_PARAMS])
        self.client = rclpy.create_node('enu_client', context=self.context)
        for n in (self.node, self.client):
            self.executor.add_node(n)
        c = self.client
        self.attitudes, self.errors, self.los, self.markers, self.diags = [], [], [], [], []
        c.create_subscription(QuaternionStamped, 'desired_attitude', self.attitudes.append, 100)
        c.create_subscription(Vector3Stamped, 'guidance/track_errors', self.errors.append, 100)
        c.create_subscription(PointStamped, 'guidance/los_point', self.los.append, 100)
        c.create_subscription(MarkerArray, 'guidance/markers', self.markers.append, 100)
        c.create_subscription(DiagnosticArray, '/diagnostics', self.diags.append, 100)
        self.path_pub = c.create_publisher(Path, 'waypoints', parameters.qos_waypoints())
        self.odom_pub = c.create_publisher(
            Odometry, 'odom', QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        assert self.wait(lambda: self.path_pub.get_subscription_count() >= 1
                         and self.odom_pub.get_subscription_count() >= 1
                         and c.count_publishers('desired_attitude') >= 1)

    def wait(self, predicate, timeout=TIMEOUT):
        return wait_for(predicate, timeout, spin=self.executor, period=0.01)

    def guidance_value(self, key):
        for msg in reversed(self.diags):
            for status in msg.status:
                if status.name == diag.GUIDANCE_STATUS_NAME:
                    return {kv.key: kv.value for kv in status.values}.get(key)
        return None

    def close(self):
        self.executor.shutdown(timeout_sec=1.0)
        self.client.destroy_node()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def harness():
    h = EnuHarness()
    try:
        yield h
    finally:
        h.close()


def _states(seed, start):
    """Yield (position, velocity, attitude) NED / FRD near the square's first leg."""
    rng = np.random.default_rng(seed)
    for _ in range(STATES):
        position = np.asarray(start) + rng.uniform([-5.0, -6.0, -2.0], [45.0, 6.0, 2.0])
        velocity = rng.uniform([0.5, -0.3, -0.2], [2.0, 0.3, 0.2])
        attitude = quat.from_yaw_pitch(rng.uniform(-0.6, 0.6), rng.uniform(-0.3, 0.3))
        yield position, velocity, attitude


def test_enu_odometry_and_path_give_the_enu_desired_attitude_end_to_end(harness):
    h = harness
    assert h.node.get_parameter('world_frame').value == ENU_FRAME
    enu_mission = load_mission(os.path.join(CONFIG, 'mission_square_enu.yaml'))
    ned_mission = load_mission(os.path.join(CONFIG, 'mission_square.yaml'))
    # The two files are the same square, in the two conventions (1.6).
    assert np.allclose(enu_mission['waypoints'], WORLD.apply(ned_mission['waypoints']),
                       atol=1e-12)
    h.path_pub.publish(conv.waypoints_to_path(enu_mission['waypoints'].tolist(), ENU_FRAME))
    assert h.wait(lambda: h.guidance_value(diag.GUIDANCE_ACCEPTED_PATHS) == '1')
    # The library in NED with the node's settings (those of the ENU parameter file).
    oracle = Guidance(h.node._guidance.config)
    oracle.set_path(ned_mission['waypoints'])
    worst = 0.0
    for k, (p, v, q) in enumerate(_states(5, ned_mission['waypoints'][0])):
        stamp = conv.nanoseconds_to_stamp((k + 1) * 100_000_000)
        msg = conv.make_odometry(stamp, ENU_FRAME, ENU_BODY, point_to_enu(p).tolist(),
                                 attitude_to_enu(q), BODY.apply(v).tolist())
        n = len(h.attitudes)
        h.odom_pub.publish(msg)
        assert h.wait(lambda: len(h.attitudes) > n and len(h.errors) > n - 1)
        answer = h.attitudes[-1]
        assert answer.header.stamp == stamp and answer.header.frame_id == ENU_FRAME
        want = oracle.step(p, v, q, stamp.sec + 1e-9 * stamp.nanosec)
        got = conv.msg_to_quaternion(answer.quaternion)
        worst = max(worst, angle_between(attitude_to_ned(got), want.quaternion))
    assert worst < 1e-12, worst
    assert h.wait(lambda: h.errors and h.errors[-1].header.stamp == stamp)
    e = h.errors[-1]
    assert e.header.frame_id == ENU_FRAME
    # In ENU the cross- and vertical-track errors change sign (1.9).
    assert np.allclose([e.vector.x, e.vector.y, e.vector.z],
                       [want.along_track_error, -want.cross_track_error,
                        -want.vertical_track_error], atol=1e-9)


def test_every_output_and_marker_of_an_enu_vehicle_is_in_the_enu_frame(harness):
    h = harness
    mission = load_mission(os.path.join(CONFIG, 'mission_square_enu.yaml'))
    h.path_pub.publish(conv.waypoints_to_path(mission['waypoints'].tolist(), ENU_FRAME))
    assert h.wait(lambda: h.guidance_value(diag.GUIDANCE_ACCEPTED_PATHS) == '1')
    start = time.monotonic()
    k = 0

    def flowing():
        nonlocal k
        k += 1
        h.odom_pub.publish(conv.make_odometry(
            conv.nanoseconds_to_stamp(k * 100_000_000), ENU_FRAME, ENU_BODY,
            [1.0, 10.0, -5.5], attitude_to_enu(quat.from_yaw_pitch(0.1, 0.0)),
            [1.5, 0.0, 0.0]))
        namespaces = {m.ns for a in h.markers for m in a.markers}
        return h.los and {'path', 'waypoints', 'los', 'active_segment'} <= namespaces
    assert h.wait(flowing, 15.0), (time.monotonic() - start, len(h.markers))
    assert h.los[-1].header.frame_id == ENU_FRAME
    frames = {m.header.frame_id for a in h.markers for m in a.markers}
    assert frames == {ENU_FRAME}, frames


def test_the_enu_node_refuses_a_ned_path(harness):
    h = harness
    ned = load_mission(os.path.join(CONFIG, 'mission_square.yaml'))
    h.path_pub.publish(conv.waypoints_to_path(ned['waypoints'].tolist(), ned['frame_id']))
    assert h.wait(lambda: h.guidance_value(diag.GUIDANCE_REJECTED_PATHS) == '1')
    reason = h.guidance_value(diag.GUIDANCE_LAST_REJECTION_REASON)
    assert "'world_ned' is not the world frame 'odom'" in reason, reason
