"""
guidance_node with the laws with memory, the corner and lookahead settings (issue 11).

In-process over real DDS (loopback), bounded waits. The oracle is the library itself:
a :class:`quatlos_ros.guidance.Guidance` built with the node's settings and fed the same
samples, with the stamps the node reads from the odometry headers (sec + 1e-9 nanosec).
The closed loop at the end runs ``simulator_node`` and ``guidance_node`` in one process in
lockstep, in a cross current the odometry does not show (``odometry_velocity: water``).
"""

import math

import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy')

from geometry_msgs.msg import Vector3Stamped  # noqa: E402, I100 (after the importorskip)
from nav_msgs.msg import Path  # noqa: E402
from rcl_interfaces.srv import SetParametersAtomically  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from quatlos_ros.guidance import Guidance  # noqa: E402, I100
from quatlos_ros.guidance import GuidanceConfig  # noqa: E402
from quatlos_ros.guidance import quaternion as quat  # noqa: E402
from quatlos_ros.ros import conversions as conv  # noqa: E402
from quatlos_ros.ros import diagnostics as diag  # noqa: E402
from quatlos_ros.ros import parameters  # noqa: E402
from quatlos_ros.ros.guidance_node import GuidanceNode  # noqa: E402
from quatlos_ros.ros.simulator_node import SimulatorNode  # noqa: E402
from ros_testing import wait_for  # noqa: E402
from test_guidance_node import Harness  # noqa: E402

pytestmark = pytest.mark.ros

DEFAULTS = GuidanceConfig()
LINE = [[0.0, 0.0, 5.0], [400.0, 0.0, 5.0]]
ATTITUDE = quat.from_yaw_pitch(0.05, 0.02)
VELOCITY = (1.5, 0.0, 0.0)
#: Two valid values per setting: the first that is not the default must go live when set.
CHOICES = {
    'mode': ('horizontal', 'vertical'), 'lookahead_horizontal': (6.5, 9.5),
    'lookahead_vertical': (5.5, 9.0), 'acceptance_radius': (2.5, 4.0),
    'compensate_sideslip': (False, True), 'compensate_angle_of_attack': (False, True),
    'end_behavior': ('extrapolate', 'stop'), 'start_from_current_position': (True, False),
    'select_segment_by_projection': (False, True), 'representation': ('euler', 'quaternion'),
    'min_speed': (0.2, 0.1), 'law': ('alos', 'ilos'),
    'ilos_kappa_horizontal': (0.4, 0.6), 'ilos_kappa_vertical': (0.3, 0.5),
    'alos_gamma_horizontal': (0.01, 0.02), 'alos_gamma_vertical': (0.02, 0.03),
    'alos_max_estimate': (0.5, 0.4), 'alos_projection_margin': (0.05, 0.08),
    'max_integration_step': (0.5, 0.25), 'lookahead_horizontal_min': (3.0, 2.5),
    'lookahead_vertical_min': (2.0, 3.5), 'lookahead_horizontal_decay': (0.05, 0.1),
    'lookahead_vertical_decay': (0.1, 0.2), 'turn_radius': (7.0, 12.0),
    'command_filter_bandwidth': (0.8, 1.2),
}
CHANGES = {name: next(v for v in values if v != getattr(DEFAULTS, name))
           for name, values in CHOICES.items()}
#: Invalid values of the settings of issue 11, each refused with a reason naming it.
REFUSED = [
    ('law', 'pid'), ('law', 1.0),
    ('ilos_kappa_horizontal', -0.1), ('ilos_kappa_vertical', math.nan),
    ('alos_gamma_horizontal', -1e-3), ('alos_gamma_vertical', math.inf),
    ('alos_max_estimate', 0.0), ('alos_max_estimate', 1.56),   # M + epsilon >= pi/2
    ('alos_projection_margin', 0.0), ('max_integration_step', 0.0),
    ('lookahead_horizontal_min', 0.0), ('lookahead_vertical_min', -1.0),
    ('lookahead_horizontal_decay', -0.01), ('lookahead_vertical_decay', 1e3),
    ('turn_radius', -1.0), ('turn_radius', 5),                 # integer: wrong type
    ('command_filter_bandwidth', -0.5),
]


@pytest.fixture
def make_harness():
    made = []

    def factory(**kwargs):
        h = Harness(memoryless=False, **kwargs)
        made.append(h)
        return h
    yield factory
    for h in made:
        h.close()


def _node_stamp(t):
    """Return the stamp of odometry at t (s) as the node reads it: sec + 1e-9 nanosec."""
    stamp = conv.seconds_to_stamp(t)
    return stamp.sec + 1e-9 * stamp.nanosec


def _feed(h, oracle, samples, path=LINE):
    """Send ``samples`` (t, position) as odometry; return (node command, library output)."""
    got = []
    for t, position in samples:
        att = h.send_odom(t, position=position, velocity=VELOCITY, attitude=ATTITUDE)
        ref = oracle.step(position, VELOCITY, ATTITUDE, _node_stamp(t))
        got.append((conv.msg_to_quaternion(att.quaternion), ref))
    return got


def _drift_listener(h):
    drift = []
    h.client.create_subscription(Vector3Stamped, 'guidance/drift_estimate', drift.append, 100)
    h.spin_until(lambda: h.node._drift_pub.get_subscription_count() >= 1,
                 what='drift_estimate subscription')
    return drift


def _held_off_the_line(n, start=0.0, offset=(2.0, 1.0)):
    """Return samples of a vehicle 2 m to starboard, 1 m below the line, every 0.1 s."""
    return [(start + 0.1 * k, (10.0 + 0.15 * k, offset[0], LINE[0][2] + offset[1]))
            for k in range(n)]


# --------------------------------------------------------------- parameters

def test_every_setting_has_a_valid_change_listed_here():
    assert set(CHOICES) == set(GuidanceConfig.field_names())
    assert GuidanceConfig(**CHANGES).validate() == []


def test_every_setting_goes_live_on_a_parameter_update(make_harness):
    h = make_harness()
    h.send_path(LINE)
    for name, value in CHANGES.items():
        (result,) = h.set_params(**{name: value})
        assert result.successful, (name, result.reason)
        assert getattr(h.node._guidance.config, name) == value, name
        assert h.get_param(name) == value
    # All of them together are what the node's guidance runs on.
    assert h.node._guidance.config == GuidanceConfig(**CHANGES)


@pytest.mark.parametrize('name, value', REFUSED, ids=[f'{n}={v!r}' for n, v in REFUSED])
def test_invalid_law_settings_are_refused_with_a_reason_and_the_old_value_kept(
        make_harness, name, value):
    h = make_harness()
    old = h.get_param(name)
    (result,) = h.set_params(**{name: value})
    assert not result.successful
    assert name in result.reason or 'type' in result.reason, result.reason
    assert h.get_param(name) == old
    assert getattr(h.node._guidance.config, name) == old


def test_a_minimum_above_its_lookahead_is_refused_once_the_lookahead_varies(make_harness):
    h = make_harness()
    client = h.client.create_client(SetParametersAtomically,
                                    '/guidance/set_parameters_atomically')
    above = DEFAULTS.lookahead_horizontal + 1.0
    request = SetParametersAtomically.Request(parameters=[
        Parameter('lookahead_horizontal_decay', value=0.1).to_parameter_msg(),
        Parameter('lookahead_horizontal_min', value=above).to_parameter_msg()])
    result = h.call(client, request).result
    assert not result.successful
    assert 'lookahead_horizontal_min' in result.reason
    assert 'lookahead_horizontal_decay' in result.reason
    # Alone, with a constant lookahead, the same minimum is fine.
    (alone,) = h.set_params(lookahead_horizontal_min=above)
    assert alone.successful, alone.reason


def test_start_values_of_the_new_settings_are_checked_by_the_core():
    context = rclpy.Context()
    context.init()
    try:
        with pytest.raises(parameters.ParameterError, match='pi/2'):
            GuidanceNode(context=context, parameter_overrides=[
                Parameter('alos_max_estimate', value=1.5),
                Parameter('alos_projection_margin', value=0.1)])
    finally:
        context.try_shutdown()


# --------------------------------------------------------- laws on the stamps

@pytest.mark.parametrize('law', ['ilos', 'alos'])
def test_the_laws_with_memory_integrate_on_the_odometry_stamps(make_harness, law):
    h = make_harness(overrides=[('law', law), ('command_filter_bandwidth', 0.0)])
    h.send_path(LINE)
    oracle = Guidance(h.node._guidance.config)
    oracle.set_path(LINE)
    got = _feed(h, oracle, _held_off_the_line(30))
    for q, ref in got:
        np.testing.assert_allclose(q, ref.quaternion, rtol=0, atol=1e-12)
    # The estimates moved (held off the line, towards the line) and the node's are the
    # library's on the same stamps.
    estimate = h.node._guidance.drift_estimate
    np.testing.assert_allclose(estimate, oracle.drift_estimate, rtol=0, atol=1e-15)
    if law == 'alos':
        assert estimate.beta_hat > 0.0 and estimate.alpha_hat > 0.0
    else:
        assert estimate.y_int > 0.0 and estimate.z_int > 0.0


def test_the_command_filter_runs_on_the_stamps_and_a_repeated_stamp_holds_it(make_harness):
    h = make_harness(overrides=[('law', 'los'), ('command_filter_bandwidth', 0.5)])
    h.send_path(LINE)
    oracle = Guidance(h.node._guidance.config)
    oracle.set_path(LINE)
    # Closing on the line from 6 m: the law's command turns, the filtered one lags it.
    samples = [(t, (x, 6.0 - 0.5 * k, z)) for k, (t, (x, _, z)) in
               enumerate(_held_off_the_line(10))]
    samples.insert(5, samples[4])            # the same stamp again: no time has passed
    for q, ref in _feed(h, oracle, samples):
        np.testing.assert_allclose(q, ref.quaternion, rtol=0, atol=1e-12)
    # Filtered: the command lags the law's own.
    last = oracle.step(samples[-1][1], VELOCITY, ATTITUDE, _node_stamp(samples[-1][0]))
    assert abs(quat.yaw(last.quaternion) - quat.yaw(last.law_quaternion)) > 1e-3


def test_law_switch_at_run_time_changes_the_law_and_resets_the_estimates(make_harness):
    h = make_harness(overrides=[('law', 'alos'), ('command_filter_bandwidth', 0.0)])
    h.send_path(LINE)
    oracle = Guidance(h.node._guidance.config)
    oracle.set_path(LINE)
    _feed(h, oracle, _held_off_the_line(20))
    assert h.node._guidance.drift_estimate.beta_hat > 0.0
    h.wait_diag(lambda v, s: v[diag.GUIDANCE_LAW] == 'alos'
                and float(v[diag.GUIDANCE_CRAB_ANGLE_ESTIMATE]) > 0.0, 'ALOS estimate')
    (result,) = h.set_params(law='ilos')
    assert result.successful, result.reason
    h.wait_diag(lambda v, s: v[diag.GUIDANCE_LAW] == 'ilos'
                and float(v[diag.GUIDANCE_CRAB_ANGLE_ESTIMATE]) == 0.0, 'law switched')
    oracle.configure(h.node._guidance.config)
    got = _feed(h, oracle, _held_off_the_line(10, start=2.0))
    for q, ref in got:
        np.testing.assert_allclose(q, ref.quaternion, rtol=0, atol=1e-12)
    estimate = h.node._guidance.drift_estimate
    assert estimate.beta_hat == 0.0 and estimate.y_int > 0.0


# ------------------------------------------------------------- drift estimate

@pytest.mark.parametrize('law', ['los', 'ilos', 'alos'])
def test_drift_estimate_carries_the_drift_angles_the_law_compensates(make_harness, law):
    h = make_harness(overrides=[('law', law)])
    drift = _drift_listener(h)
    h.send_path(LINE)
    oracle = Guidance(h.node._guidance.config)
    oracle.set_path(LINE)
    samples = _held_off_the_line(25)
    got = _feed(h, oracle, samples)
    stamp = conv.seconds_to_stamp(samples[-1][0])
    h.spin_until(lambda: any(m.header.stamp == stamp for m in drift), what='drift estimate')
    assert len({(m.header.stamp.sec, m.header.stamp.nanosec) for m in drift}) == len(samples)
    msg = [m for m in drift if m.header.stamp == stamp][-1]
    assert msg.header.frame_id == 'world_ned'
    ref = got[-1][1]
    e = ref.drift_estimate
    cfg = h.node._guidance.config
    if law == 'alos':
        want = (e.beta_hat, e.alpha_hat)
    elif law == 'ilos':
        # The angle the integral corrects by on the path: steady, the crab angle (§8.6).
        want = (math.atan(cfg.ilos_kappa_horizontal * e.y_int / ref.lookahead_horizontal),
                math.atan(cfg.ilos_kappa_vertical * e.z_int / ref.lookahead_vertical))
    else:
        want = (0.0, 0.0)
    np.testing.assert_allclose((msg.vector.x, msg.vector.y), want, rtol=0, atol=1e-15)
    assert msg.vector.z == 0.0
    if law != 'los':
        assert msg.vector.x > 0.0 and msg.vector.y > 0.0


def test_drift_estimate_is_built_only_while_someone_listens(make_harness, monkeypatch):
    h = make_harness(overrides=[('law', 'alos')])
    published = []
    monkeypatch.setattr(h.node._drift_pub, 'publish', published.append)
    h.send_path(LINE)
    for t, position in _held_off_the_line(3):
        h.send_odom(t, position=position)
    assert published == []


def test_diagnostics_report_the_law_and_the_estimator_states(make_harness):
    h = make_harness(overrides=[('law', 'ilos')])
    h.send_path(LINE)
    oracle = Guidance(h.node._guidance.config)
    oracle.set_path(LINE)
    _feed(h, oracle, _held_off_the_line(15))
    e = oracle.drift_estimate
    h.wait_diag(lambda v, s: v[diag.GUIDANCE_LAW] == 'ilos'
                and float(v[diag.GUIDANCE_CROSS_TRACK_INTEGRAL]) != 0.0, 'ILOS states')
    values, _ = h.diag_values()
    integrals = (float(values[diag.GUIDANCE_CROSS_TRACK_INTEGRAL]),
                 float(values[diag.GUIDANCE_VERTICAL_TRACK_INTEGRAL]))
    np.testing.assert_allclose(integrals, (e.y_int, e.z_int), rtol=0, atol=1e-6)
    assert float(values[diag.GUIDANCE_CRAB_ANGLE_ESTIMATE]) == 0.0
    assert float(values[diag.GUIDANCE_VERTICAL_DRIFT_ESTIMATE]) == 0.0
    assert values[diag.GUIDANCE_ON_FILLET] == 'false'


def test_on_a_fillet_the_diagnostics_say_so_and_the_errors_are_from_the_arc(make_harness):
    corner = [[0.0, 0.0, 5.0], [60.0, 0.0, 5.0], [60.0, 60.0, 5.0]]
    h = make_harness(overrides=[('turn_radius', 10.0), ('law', 'los'),
                                ('command_filter_bandwidth', 0.0)])
    h.send_path(corner)
    oracle = Guidance(h.node._guidance.config)
    oracle.set_path(corner)
    position = (57.0, 3.0, 5.0)              # past the fillet's entry, inside the corner
    (q, ref), = _feed(h, oracle, [(1.0, position)], path=corner)
    assert ref.turning
    np.testing.assert_allclose(q, ref.quaternion, rtol=0, atol=1e-12)
    h.wait_diag(lambda v, s: v.get(diag.GUIDANCE_ON_FILLET) == 'true', 'on fillet')
    values, _ = h.diag_values()
    assert float(values[diag.GUIDANCE_CROSS_TRACK_ERROR]) == pytest.approx(
        ref.cross_track_error, abs=1e-3)


# ------------------------------------------------- closed loop in a cross current

class Loop:
    """simulator_node and guidance_node in one executor, lockstep, plus a listener."""

    def __init__(self, guidance, simulator):
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.nodes = []
        self.executor = SingleThreadedExecutor(context=self.context)
        try:
            for make, params in ((GuidanceNode, guidance), (SimulatorNode, simulator)):
                node = make(context=self.context, parameter_overrides=[
                    Parameter(k, value=v) for k, v in params.items()])
                self.nodes.append(node)
                self.executor.add_node(node)
            self.guidance, self.sim = self.nodes
            self.listener = rclpy.create_node('drift_listener', context=self.context)
            self.nodes.append(self.listener)
            self.executor.add_node(self.listener)
            self.drift = []
            self.errors = []
            self.listener.create_subscription(Vector3Stamped, 'guidance/drift_estimate',
                                              self.drift.append, 1000)
            self.listener.create_subscription(Vector3Stamped, 'guidance/track_errors',
                                              self.errors.append, 1000)
            assert self.wait(lambda: self.guidance._drift_pub.get_subscription_count() >= 1
                             and self.sim.count_subscribers('odom') >= 1, 10.0)
        except BaseException:
            self.close()
            raise

    def wait(self, predicate, timeout):
        return wait_for(predicate, timeout, spin=self.executor, period=0.0)

    def close(self):
        self.executor.shutdown(timeout_sec=1.0)
        for node in self.nodes:
            node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def test_alos_in_an_unseen_cross_current_estimates_the_crab_angle_over_ros():
    """
    Fly ALOS in 0.35 m/s across a northbound line, odometry relative to the water.

    The current shows only in the track. ALOS's published estimate settles on the crab
    angle the vehicle flies (course minus heading, from the simulator's truth) and the
    vehicle holds the line.
    """
    line = [[0.0, 0.0, 5.0], [600.0, 0.0, 5.0]]
    loop = Loop({'law': 'alos', 'alos_gamma_horizontal': 0.01, 'turn_radius': 0.0,
                 'command_filter_bandwidth': 0.0},
                {'lockstep': True, 'lockstep_timeout': 1.0, 'current_ned': [0.0, 0.35, 0.0],
                 'odometry_velocity': 'water',
                 'initial_state': [0.0, 0.0, 5.0, 0.0, 0.0, 1.5]})
    try:
        publisher = loop.listener.create_publisher(Path, 'waypoints',
                                                   parameters.qos_waypoints())
        assert loop.wait(lambda: publisher.get_subscription_count() >= 1, 10.0)
        publisher.publish(conv.waypoints_to_path(line, 'world_ned'))
        end = 150 * 1_000_000_000           # 150 s of simulation time
        assert loop.wait(lambda: loop.sim.sim_time_ns >= end, 60.0), loop.sim.sim_time
        loop.wait(lambda: False, 0.2)
        velocity = loop.sim.simulator.ned_velocity
        course = math.atan2(velocity[1], velocity[0])
        heading = quat.to_yaw_pitch(loop.sim.simulator.attitude)[0]
        crab = course - heading
        assert crab > 0.15                   # heading into the current, west of north
        last = loop.drift[-1]
        assert last.vector.x == pytest.approx(crab, abs=0.01), (last.vector.x, crab)
        assert abs(loop.errors[-1].vector.y) < 0.2, loop.errors[-1].vector
    finally:
        loop.close()
