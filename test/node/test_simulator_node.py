"""
In-process tests of ``simulator_node`` (node ``auv_simulator``) with a real executor.

Each test gets a fresh rclpy Context holding the simulator node and a probe node (which
plays the guidance: it reads odometry and publishes desired attitudes), both on one
SingleThreadedExecutor spun with timeouts.
"""

import dataclasses
import math
import time

import numpy as np
import paths
import pytest

rclpy = pytest.importorskip('rclpy')

from geometry_msgs.msg import QuaternionStamped  # noqa: E402, I100 (after the importorskip)
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import ReliabilityPolicy  # noqa: E402
from std_msgs.msg import Float64  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

from quatlos_ros.guidance import quaternion  # noqa: E402, I100
from quatlos_ros.ros import conversions  # noqa: E402
from quatlos_ros.ros import diagnostics as diag  # noqa: E402
from quatlos_ros.ros import simulator_node  # noqa: E402
from quatlos_ros.ros.parameters import ParameterError  # noqa: E402
from quatlos_ros.ros.simulator_node import SimulatorNode  # noqa: E402
from quatlos_ros.sim import vehicle  # noqa: E402
from quatlos_ros.sim.autopilot import AutopilotGains  # noqa: E402
from ros_testing import wait_for  # noqa: E402

NS = 1_000_000_000


class Harness:
    """A simulator node plus a probe node on one executor, in a private context."""

    def __init__(self, cli_args=None, **params):
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        overrides = [Parameter(k, value=v) for k, v in params.items()]
        self.sim = SimulatorNode(context=self.context, parameter_overrides=overrides,
                                 cli_args=cli_args)
        self.probe = rclpy.create_node('probe', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.sim)
        self.executor.add_node(self.probe)
        self.odom = []
        self.odom_wall = []
        self.probe.create_subscription(Odometry, 'odom', self._on_odom, 1000)
        self.attitude_pub = self.probe.create_publisher(QuaternionStamped,
                                                        'desired_attitude', 10)
        self.surge_pub = self.probe.create_publisher(Float64, 'desired_surge', 10)
        assert self.wait(lambda: self.attitude_pub.get_subscription_count() > 0, 5.0)

    def _on_odom(self, msg):
        self.odom.append(msg)
        self.odom_wall.append(time.monotonic())

    def wait(self, predicate, timeout):
        return wait_for(predicate, timeout, spin=self.executor, period=0.01)

    def spin_for(self, seconds):
        self.wait(lambda: False, seconds)

    def command(self, q, stamp_ns=0, frame='world_ned'):
        msg = QuaternionStamped()
        msg.header.stamp = _stamp(stamp_ns)
        msg.header.frame_id = frame
        msg.quaternion.w = float(q[0])
        msg.quaternion.x = float(q[1])
        msg.quaternion.y = float(q[2])
        msg.quaternion.z = float(q[3])
        self.attitude_pub.publish(msg)

    def stamps(self):
        return [conversions.stamp_to_nanoseconds(m.header.stamp) for m in self.odom]

    def close(self):
        self.executor.shutdown(timeout_sec=1.0)
        self.sim.destroy_node()
        self.probe.destroy_node()
        rclpy.try_shutdown(context=self.context)


def _stamp(t_ns):
    from builtin_interfaces.msg import Time
    return Time(sec=int(t_ns // NS), nanosec=int(t_ns % NS))


@pytest.fixture
def harness_factory():
    made = []

    def make(**params):
        h = Harness(**params)
        made.append(h)
        return h
    yield make
    for h in made:
        h.close()


def _yaw_pitch(msg):
    o = msg.pose.pose.orientation
    return quaternion.to_yaw_pitch((o.w, o.x, o.y, o.z))


# ------------------------------------------------------------------------ free running

def test_odometry_frames_and_float_fields_of_the_initial_state(harness_factory):
    # Lockstep holds the initial state, republishing it: an exact oracle.
    h = harness_factory(lockstep=True, lockstep_timeout=0.1,
                        initial_state=[3.0, -2.0, 4.0, 0.0, 0.5], start_time=100.0)
    assert h.wait(lambda: len(h.odom) >= 1, 5.0)
    msg = h.odom[0]
    assert msg.header.frame_id == 'world_ned'
    assert msg.child_frame_id == 'base_link_frd'
    assert conversions.stamp_to_nanoseconds(msg.header.stamp) == 100 * NS
    p = msg.pose.pose.position
    assert (p.x, p.y, p.z) == (3.0, -2.0, 4.0)
    o = msg.pose.pose.orientation
    assert math.isclose(math.sqrt(o.w ** 2 + o.x ** 2 + o.y ** 2 + o.z ** 2), 1.0,
                        abs_tol=1e-12)
    assert abs(_yaw_pitch(msg)[0] - 0.5) < 1e-12
    for value in (p.x, p.y, p.z, o.w, o.x, o.y, o.z, msg.twist.twist.linear.x,
                  msg.twist.twist.linear.y, msg.twist.twist.linear.z,
                  msg.twist.twist.angular.x, msg.twist.twist.angular.z):
        assert type(value) is float
    assert list(msg.pose.covariance) == [0.0] * 36
    assert list(msg.twist.covariance) == [0.0] * 36


def test_free_running_stamps_advance_by_odometry_period(harness_factory):
    # publish_clock: the stamps are simulation time, from start_time.
    h = harness_factory(real_time_factor=0.0, start_time=100.0, odom_rate=25.0,
                        publish_clock=True)
    assert h.wait(lambda: len(h.odom) >= 50, 10.0)
    stamps = h.stamps()[:50]
    assert stamps[0] >= 100 * NS and (stamps[0] - 100 * NS) % (NS // 25) == 0
    assert all(b - a == NS // 25 for a, b in zip(stamps, stamps[1:]))


def test_real_time_factor_paces_simulation_time(harness_factory):
    h = harness_factory(real_time_factor=4.0)
    assert h.wait(lambda: len(h.odom) >= 2, 5.0)
    n0, w0 = len(h.odom), time.monotonic()
    h.spin_for(1.5)
    sim_dt = (h.stamps()[-1] - h.stamps()[n0 - 1]) * 1e-9
    rate = sim_dt / (time.monotonic() - w0)
    assert 2.5 < rate < 4.5, rate


def test_constant_desired_attitude_turns_and_pitches_vehicle(harness_factory):
    h = harness_factory(real_time_factor=0.0, initial_state=[0.0, 0.0, 10.0],
                        publish_clock=True)
    psi_d, theta_d = math.radians(90.0), math.radians(10.0)
    q_d = quaternion.from_yaw_pitch(psi_d, theta_d)

    def commanded_long_enough():
        h.command(q_d)
        return h.odom and h.odom[-1].header.stamp.sec >= 60
    assert h.wait(commanded_long_enough, 30.0)
    psi, theta = _yaw_pitch(h.odom[-1])
    assert abs(psi - psi_d) < math.radians(3.0)
    assert abs(theta - theta_d) < math.radians(3.0)
    # At surge_speed 1.5 m/s heading east nose up: moving east and climbing (z decreases).
    last = h.odom[-1]
    assert abs(last.twist.twist.linear.x - 1.5) < 0.15
    assert last.pose.pose.position.y > 40.0
    assert last.pose.pose.position.z < 10.0 - 3.0


def test_desired_surge_overrides_surge_speed(harness_factory):
    h = harness_factory(real_time_factor=0.0, publish_clock=True)

    def run():
        h.command((1.0, 0.0, 0.0, 0.0))
        h.surge_pub.publish(Float64(data=0.8))
        return h.odom and h.odom[-1].header.stamp.sec >= 60
    assert h.wait(run, 30.0)
    assert abs(h.odom[-1].twist.twist.linear.x - 0.8) < 0.08


def test_bad_desired_attitudes_rejected_and_last_command_kept(harness_factory):
    h = harness_factory(real_time_factor=0.0)
    good = quaternion.from_yaw_pitch(math.radians(-45.0), 0.0)
    h.command(good)
    assert h.wait(lambda: h.sim.simulator.command[1] > 0.0, 5.0)
    bad = [(0.0, 0.0, 0.0, 0.0), (math.nan, 0.0, 0.0, 1.0), (2.0, 0.0, 0.0, 0.0),
           (0.9, 0.0, 0.0, 0.0)]
    for q in bad:
        h.command(q)
    h.command(good, frame='some_other_frame')
    surge_pub = h.surge_pub
    for u in (math.nan, -1.0, 50.0):
        surge_pub.publish(Float64(data=u))
    assert h.wait(lambda: h.sim.counters.get(diag.SIMULATOR_REJECTED_ATTITUDES, 0) == 5
                  and h.sim.counters.get(diag.SIMULATOR_REJECTED_SURGES, 0) == 3,
                  5.0), h.sim.counters
    q_kept, u_kept = h.sim.simulator.command
    assert max(abs(a - b) for a, b in zip(q_kept, good)) < 1e-12
    assert u_kept == 1.5
    n = len(h.odom)
    assert h.wait(lambda: len(h.odom) > n + 10, 5.0)   # still running


def test_reset_service_returns_to_initial_state_and_time_keeps_running(harness_factory):
    h = harness_factory(real_time_factor=0.0, initial_state=[5.0, 6.0, 7.0, 0.0, 1.0])
    assert h.wait(lambda: (h.command((1.0, 0.0, 0.0, 0.0)) or True)
                  and h.odom and h.odom[-1].pose.pose.position.x > 20.0, 30.0)
    client = h.probe.create_client(Trigger, 'sim/reset')
    assert client.wait_for_service(timeout_sec=5.0)
    n_before = len(h.odom)
    t_before = h.stamps()[-1]
    future = client.call_async(Trigger.Request())
    assert h.wait(future.done, 5.0)
    assert future.result().success
    assert h.wait(lambda: len(h.odom) > n_before + 5, 5.0)
    at_start = [m for m in h.odom[n_before:]
                if (m.pose.pose.position.x, m.pose.pose.position.y,
                    m.pose.pose.position.z) == (5.0, 6.0, 7.0)]
    assert at_start, 'no odometry at the initial state after the reset'
    assert abs(_yaw_pitch(at_start[0])[0] - 1.0) < 1e-12
    assert conversions.stamp_to_nanoseconds(at_start[0].header.stamp) > t_before
    stamps = h.stamps()
    assert all(b >= a for a, b in zip(stamps, stamps[1:])), 'time went backwards'


def test_parameter_updates_validated(harness_factory):
    h = harness_factory(real_time_factor=1.0)
    refused = [
        Parameter('real_time_factor', value=-1.0),
        Parameter('initial_state', value=[0.0] * 11),
        Parameter('current_ned', value=[0.0, 1.0]),
        Parameter('surge_speed', value=math.nan),
        Parameter('physics_rate', value=100.0),          # read-only
    ]
    for param in refused:
        result = h.sim.set_parameters([param])[0]
        assert not result.successful, param.name
        assert result.reason
    assert h.sim.get_parameter('real_time_factor').value == 1.0
    result = h.sim.set_parameters([Parameter('surge_speed', value=1.0)])[0]
    assert result.successful
    h.command((1.0, 0.0, 0.0, 0.0))
    assert h.wait(lambda: h.sim.simulator.command[1] == 1.0, 5.0)


@pytest.mark.parametrize('params', [
    {'physics_rate': 50.0, 'odom_rate': 7.0},          # 50 / 7 is not whole
    {'initial_state': [0.0, 0.0, 0.0, 1.6]},            # pitch beyond the bound
    {'world_frame': ''},
    {'autopilot.max_surge_force': 0.0},
])
def test_invalid_start_parameters_raise(params):
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        with pytest.raises(ParameterError):
            SimulatorNode(context=context, parameter_overrides=[
                Parameter(k, value=v) for k, v in params.items()])
    finally:
        rclpy.try_shutdown(context=context)


def test_odometry_qos_is_overridable_at_start(harness_factory):
    """``qos_overrides./odom.publisher.*`` (rclpy's QoS overrides) set the odometry QoS."""
    h = harness_factory(**{'qos_overrides./odom.publisher.depth': 5000,
                           'qos_overrides./odom.publisher.reliability': 'best_effort'})
    assert h.sim.get_parameter('qos_overrides./odom.publisher.depth').value == 5000
    assert h.wait(lambda: h.probe.get_publishers_info_by_topic('odom'), 5.0)
    [info] = h.probe.get_publishers_info_by_topic('odom')
    assert info.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
    # Only odometry: the node's other topics keep the default (reliable). rclpy writes the
    # overrides into the profile object it is given, so a shared one would carry them on.
    for topic in ('sim/trajectory', '/diagnostics'):
        assert h.wait(lambda: h.probe.get_publishers_info_by_topic(topic), 5.0), topic
        assert {i.qos_profile.reliability for i in
                h.probe.get_publishers_info_by_topic(topic)} == {ReliabilityPolicy.RELIABLE}
    assert {i.qos_profile.reliability for i in
            h.probe.get_subscriptions_info_by_topic('desired_attitude')
            if i.node_name == h.sim.get_name()} == {ReliabilityPolicy.RELIABLE}
    # Without overrides the odometry QoS is the documented default.
    d = harness_factory()
    assert d.sim.get_parameter('qos_overrides./odom.publisher.depth').value == 10


# ------------------------------------------------------------------------------ lockstep

def test_lockstep_holds_before_first_answer_without_spinning(harness_factory):
    h = harness_factory(lockstep=True, lockstep_timeout=0.25)
    cpu0 = time.process_time()
    h.spin_for(1.3)
    cpu = time.process_time() - cpu0
    stamps = h.stamps()
    assert stamps and set(stamps) == {0}, 'the vehicle advanced before any answer'
    # One publication at start plus one per timeout, not a busy loop.
    assert 3 <= len(stamps) <= 7, len(stamps)
    assert cpu < 0.6, f'holding used {cpu:.2f} s CPU in 1.3 s'
    p = h.odom[-1].pose.pose.position
    assert (p.x, p.y, p.z) == (0.0, 0.0, 0.0)


def test_lockstep_advances_only_on_matching_stamp(harness_factory):
    """The node asks the handshake: dropped answers move nothing, exact ones advance."""
    # The first odometry may predate the probe's subscription: the hold republishes it.
    h = harness_factory(lockstep=True, lockstep_timeout=1.5)
    q = quaternion.from_yaw_pitch(0.3, 0.0)
    assert h.wait(lambda: len(h.odom) >= 1, 10.0)
    # Answers with other stamps are dropped: nothing moves.
    h.command(q, stamp_ns=NS // 10)
    h.command(q, stamp_ns=12345)
    assert h.wait(lambda: h.sim.counters.get(diag.SIMULATOR_DROPPED_ANSWERS) == 2, 5.0)
    assert set(h.stamps()) == {0}
    # Answering each stamp exactly drives the simulation one odometry period at a time.
    for k in range(5):
        assert h.wait(lambda: h.stamps()[-1] == k * NS // 10, 5.0), (k, h.stamps()[-3:])
        h.command(q, stamp_ns=h.stamps()[-1])
    assert h.wait(lambda: h.stamps()[-1] == 5 * NS // 10, 5.0)
    assert sorted(set(h.stamps())) == [k * NS // 10 for k in range(6)]
    assert h.sim.counters.get(diag.SIMULATOR_LOCKSTEP_TIMEOUTS, 0) == 0


def test_lockstep_timeout_falls_back_to_last_command_after_first_answer(harness_factory):
    """The node's answer timer reaches the handshake (its cases: test/unit/test_lockstep.py)."""
    h = harness_factory(lockstep=True, lockstep_timeout=0.2)
    q = quaternion.from_yaw_pitch(math.radians(60.0), 0.0)
    assert h.wait(lambda: len(h.odom) >= 1, 5.0)
    h.command(q, stamp_ns=0)     # the first answer; then silence
    assert h.wait(lambda: len(set(h.stamps())) >= 4, 5.0)
    assert sorted(set(h.stamps()))[:4] == [k * NS // 10 for k in range(4)]
    assert h.sim.counters[diag.SIMULATOR_LOCKSTEP_TIMEOUTS] >= 2
    # ... and used the last command: the autopilot still steers towards it.
    q_kept, u_kept = h.sim.simulator.command
    assert max(abs(a - b) for a, b in zip(q_kept, q)) < 1e-12
    assert u_kept == 1.5


def test_reset_rearms_the_lockstep_hold(harness_factory):
    h = harness_factory(lockstep=True, lockstep_timeout=0.2, initial_state=[1.0, 2.0, 3.0])
    assert h.wait(lambda: len(h.odom) >= 1, 5.0)
    h.command((1.0, 0.0, 0.0, 0.0), stamp_ns=0)
    assert h.wait(lambda: NS // 10 in h.stamps(), 5.0)
    client = h.probe.create_client(Trigger, 'sim/reset')
    assert client.wait_for_service(timeout_sec=5.0)
    future = client.call_async(Trigger.Request())
    assert h.wait(future.done, 5.0) and future.result().success
    n = len(h.odom)
    assert h.wait(lambda: len(h.odom) >= n + 3, 5.0)   # republished while holding
    held = h.odom[n - 1:]
    assert {conversions.stamp_to_nanoseconds(m.header.stamp) for m in held} == {
        conversions.stamp_to_nanoseconds(held[0].header.stamp)}
    p = held[-1].pose.pose.position
    assert (p.x, p.y, p.z) == (1.0, 2.0, 3.0)


def test_unknown_parameter_is_warned_about_with_the_closest_name(harness_factory, capfd):
    """The old name of the current parameter: a warning pointing at ``current_ned``."""
    h = harness_factory(current_velocity=[0.5, 0.0, 0.0])
    out, err = capfd.readouterr()
    assert "unknown parameter 'current_velocity'" in out + err
    assert "did you mean 'current_ned'" in out + err
    assert not h.sim.has_parameter('current_velocity')
    assert list(h.sim.get_parameter('current_ned').value) == [0.0, 0.0, 0.0]
    assert h.sim.simulator.current_ned == (0.0, 0.0, 0.0)


def _flat(section, prefix=''):
    """Return a ROS parameter file's nested keys as dotted names (autopilot.kp_pitch)."""
    flat = {}
    for key, value in section.items():
        if isinstance(value, dict):
            flat.update(_flat(value, f'{prefix}{key}.'))
        else:
            flat[prefix + key] = value
    return flat


def test_config_simulator_yaml_lists_every_declared_parameter_with_its_default(
        harness_factory):
    import os
    import yaml
    path = os.path.join(paths.REPO, 'config', 'simulator.yaml')
    with open(path, encoding='utf-8') as f:
        data = yaml.safe_load(f)
    (key, section), = data.items()
    assert key.endswith('auv_simulator')
    values = _flat(section['ros__parameters'])
    specs = {spec.name: spec for spec in simulator_node.parameter_specs()}
    # Every declared parameter but the plant's actuator limits, whose defaults are the
    # chosen plant's own (a value in the file would pin one plant's on the other).
    plant_limits = {n for n in specs if n.startswith(simulator_node.ACTUATOR_PREFIX)}
    assert set(values) == set(specs) - plant_limits, (
        f'missing {sorted(set(specs) - plant_limits - set(values))}, '
        f'undeclared or plant-dependent {sorted(set(values) - (set(specs) - plant_limits))}')
    # The defaults, from the code: the autopilot's from AutopilotGains() itself.
    gains = AutopilotGains()
    expected = {name: spec.default for name, spec in specs.items()}
    expected.update({f'autopilot.{f.name}': getattr(gains, f.name)
                     for f in dataclasses.fields(AutopilotGains)})
    stale = {k: (v, expected[k]) for k, v in values.items()
             if v != expected[k] or type(v) is not type(specs[k].default)}
    assert not stale, f'key: (file value, default) to update: {stale}'
    # The file as a node reads it (nested keys, --params-file): the same values.
    h = harness_factory(cli_args=['--ros-args', '--params-file', path])
    for name, value in values.items():
        declared = h.sim.get_parameter(name).value
        assert (list(declared) if isinstance(value, list) else declared) == value, name
    assert h.sim._params.unknown == []


def test_trajectory_trail_is_decimated_and_bounded(harness_factory):
    from nav_msgs.msg import Path
    h = harness_factory(real_time_factor=0.0, trajectory_length=5, trajectory_period=2.0)
    trails = []
    h.probe.create_subscription(Path, 'sim/trajectory', trails.append, 10)

    def moving():
        h.command((1.0, 0.0, 0.0, 0.0))
        return len(trails) >= 2
    assert h.wait(moving, 10.0)
    trail = trails[-1]
    assert trail.header.frame_id == 'world_ned'
    assert len(trail.poses) == 5
    stamps = [conversions.stamp_to_nanoseconds(p.header.stamp) for p in trail.poses]
    assert all(b - a == 2 * NS for a, b in zip(stamps, stamps[1:]))
    assert stamps[-1] <= conversions.stamp_to_nanoseconds(trail.header.stamp)


# ------------------------------------------------------------- plant and actuators

@pytest.mark.parametrize('plant', sorted(vehicle.PLANTS))
def test_plant_parameter_picks_the_model_and_its_actuator_limits(harness_factory, plant):
    h = harness_factory(plant=plant, lockstep=True)
    params = vehicle.plant(plant)
    assert h.sim.simulator.params == params
    for name in simulator_node.ACTUATOR_LIMITS:
        assert h.sim.get_parameter(simulator_node.ACTUATOR_PREFIX + name).value == getattr(
            params, name), name
    assert h.sim.describe_parameter('plant').read_only
    assert ', '.join(sorted(vehicle.PLANTS)) in ', '.join(sorted(
        h.sim.describe_parameter('plant').additional_constraints[len('one of: '):].split(
            ', ')))
    result = h.sim.set_parameters([Parameter('plant', value='remus100')])[0]
    assert not result.successful


def test_an_unknown_plant_refuses_to_start_naming_the_plants():
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        with pytest.raises(ParameterError, match='mss_remus100'):
            SimulatorNode(context=context,
                          parameter_overrides=[Parameter('plant', value='remus600')])
    finally:
        rclpy.try_shutdown(context=context)


def test_actuator_limits_go_live_and_the_vehicle_state_is_kept(harness_factory):
    h = harness_factory(real_time_factor=0.0, plant='mss_remus100')
    assert h.wait(lambda: len(h.odom) > 20, 5.0)
    before = h.sim.simulator.state
    result = h.sim.set_parameters([
        Parameter('actuators.max_fin_angle', value=0.1),
        Parameter('actuators.max_thrust', value=15.0)])
    assert all(r.successful for r in result), [r.reason for r in result]
    params = h.sim.simulator.params
    assert (params.name, params.max_fin_angle, params.max_thrust) == (
        'mss_remus100', 0.1, 15.0)
    # The other fields are the plant's own; the vehicle carried on from where it was.
    assert params.fin_rate == vehicle.mss_remus100().fin_rate
    assert np.linalg.norm(h.sim.simulator.state[:3] - before[:3]) < 2.0
    for name, value in (('actuators.max_fin_angle', -0.1), ('actuators.max_fin_angle', 1.6),
                        ('actuators.fin_rate', math.inf),
                        ('actuators.max_reverse_thrust', math.nan)):
        (refused,) = h.sim.set_parameters([Parameter(name, value=value)])
        assert not refused.successful and name in refused.reason, (name, refused.reason)
    assert h.sim.simulator.params.max_fin_angle == 0.1


def test_every_autopilot_field_is_a_parameter_with_a_range():
    specs = {spec.name: spec for spec in simulator_node.parameter_specs()}
    fields = {f.name for f in dataclasses.fields(AutopilotGains)}
    assert set(simulator_node.AUTOPILOT_RANGES) <= fields, 'stale AUTOPILOT_RANGES entries'
    defaults = AutopilotGains()
    for name in fields:
        spec = specs[f'autopilot.{name}']
        assert spec.default == getattr(defaults, name), name
        if not isinstance(spec.default, bool):
            assert name in simulator_node.AUTOPILOT_RANGES, f'{name}: no unit and range'
            assert spec.unit and spec.from_value <= spec.default <= spec.to_value, name


# ------------------------------------------------------------- odometry velocity

STATE = [1.0, 2.0, 3.0, 0.1, 0.5, 1.5, 0.1, -0.05, 0.01, 0.02]
CURRENT = [0.2, -0.3, 0.05]


def _water_velocity():
    """nu_r = nu - R(theta, psi)^T v_c (MATH.md (8.18)), by scipy."""
    from scipy.spatial.transform import Rotation
    body_to_ned = Rotation.from_euler('ZY', [STATE[4], STATE[3]])
    return np.asarray(STATE[5:8]) - body_to_ned.inv().apply(CURRENT)


@pytest.mark.parametrize('kind', ['ground', 'water', 'none'])
def test_odometry_velocity_is_over_ground_relative_to_the_water_or_none(
        harness_factory, kind):
    # Lockstep holds the initial state, republishing it: an exact oracle.
    h = harness_factory(lockstep=True, lockstep_timeout=0.1, initial_state=STATE,
                        current_ned=CURRENT, odometry_velocity=kind)
    assert h.wait(lambda: len(h.odom) >= 1, 5.0)
    twist = h.odom[-1].twist.twist
    linear = (twist.linear.x, twist.linear.y, twist.linear.z)
    want = {'ground': STATE[5:8], 'water': _water_velocity(), 'none': [0.0] * 3}[kind]
    np.testing.assert_allclose(linear, want, rtol=0, atol=1e-12)
    # The gyro's rates are published whatever the velocity sensor.
    assert (twist.angular.x, twist.angular.y, twist.angular.z) == (0.0, STATE[8], STATE[9])


def test_odometry_velocity_switches_at_run_time(harness_factory):
    h = harness_factory(lockstep=True, lockstep_timeout=0.1, initial_state=STATE,
                        current_ned=CURRENT)
    assert h.sim.set_parameters([Parameter('odometry_velocity', value='water')])[0].successful
    n = len(h.odom)
    assert h.wait(lambda: len(h.odom) > n + 1, 5.0)
    linear = h.odom[-1].twist.twist.linear
    np.testing.assert_allclose((linear.x, linear.y, linear.z), _water_velocity(), atol=1e-12)
    (refused,) = h.sim.set_parameters([Parameter('odometry_velocity', value='dvl')])
    assert not refused.successful and 'odometry_velocity' in refused.reason


@pytest.mark.parametrize('law', ['los', 'ilos', 'alos'])
@pytest.mark.parametrize('mode', ['coupled', 'horizontal', 'vertical'])
def test_zero_twist_is_no_velocity_to_the_guidance(law, mode):
    """odometry_velocity none is honest: the guidance treats zeros as no velocity at all."""
    from quatlos_ros.guidance import Guidance, GuidanceConfig
    path = [[0.0, 0.0, 2.0], [80.0, 30.0, 9.0]]
    runs = []
    for velocity in ((0.0, 0.0, 0.0), None):
        g = Guidance(GuidanceConfig(law=law, mode=mode, min_speed=0.0))
        g.set_path(path, position=path[0])
        runs.append([g.step((5.0 + k, 3.0, 4.0), velocity,
                            quaternion.from_yaw_pitch(0.3, 0.05), 0.1 * k)
                     for k in range(20)])
    for zero, none in zip(*runs):
        assert zero == none


# ---------------------------------------------------------------- saturation

def test_actuator_saturation_is_in_the_diagnostics_per_actuator(harness_factory):
    from diagnostic_msgs.msg import DiagnosticArray
    h = harness_factory(real_time_factor=0.0)
    statuses = []
    h.probe.create_subscription(
        DiagnosticArray, '/diagnostics',
        lambda m: statuses.extend({kv.key: kv.value for kv in s.values} for s in m.status
                                  if s.name.endswith(diag.SIMULATOR_STATUS_SUFFIX)), 10)
    # Turn about: the rudder goes to its stop and stays there a while.
    about = quaternion.from_yaw_pitch(math.pi - 0.1, 0.0)

    def rudder_at_stop():
        h.command(about)
        return statuses and int(statuses[-1][diag.SIMULATOR_RUDDER_SATURATED_STEPS]) > 0
    assert h.wait(rudder_at_stop, 10.0), statuses[-1:]
    values = statuses[-1]
    for key in diag.SIMULATOR_SATURATED:
        assert values[key] in ('true', 'false'), key
    assert values[diag.SIMULATOR_PLANT] == 'remus100'
    assert values[diag.SIMULATOR_ODOMETRY_VELOCITY] == 'ground'
    steps = h.sim.saturation_steps
    assert steps[vehicle.ACTUATOR_NAMES.index('rudder')] > 0
    # New gains rebuild the core simulator: the count carries on, sim/reset clears it.
    assert h.sim.set_parameters([Parameter('autopilot.kp_yaw', value=30.0)])[0].successful
    assert all(a >= b for a, b in zip(h.sim.saturation_steps, steps))
    client = h.probe.create_client(Trigger, 'sim/reset')
    assert client.wait_for_service(timeout_sec=5.0)
    future = client.call_async(Trigger.Request())
    assert h.wait(future.done, 5.0) and future.result().success
    # (The run goes on from the reset: the count restarts with the new simulator's.)
    assert h.sim.saturation_steps == tuple(h.sim.simulator.saturation_counts)
