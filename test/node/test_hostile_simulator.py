"""
Hostile set-points into ``simulator_node`` over real DDS (issue 6, part 1).

A free-running simulator (real-time factor 20) gets one valid desired attitude and surge,
then a flood of zero / tiny / NaN / inf / huge / non-unit quaternions and NaN / inf /
out-of-range surges. The node must stay up, keep the last valid command (the vehicle turns
to the valid heading and holds the valid speed), publish only finite odometry, count every
refusal in ``/diagnostics``, and keep its log rate-limited.

Sizes: ``QUATLOS_FULL=1`` sends 10,000 desired attitudes and 2,000 surges; the default
fewer. Counts go to ``/tmp/quatlos_hostile_simulator.json``.
"""

import collections
import json
import math
import time

import pytest

rclpy = pytest.importorskip('rclpy')

from geometry_msgs.msg import QuaternionStamped  # noqa: E402, I100 (after importorskip)
import hostile  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from std_msgs.msg import Float64  # noqa: E402

from quatlos_ros.guidance import quaternion as quat  # noqa: E402, I100
from quatlos_ros.ros import diagnostics as diag  # noqa: E402
from quatlos_ros.ros.simulator_node import SimulatorNode  # noqa: E402

pytestmark = pytest.mark.ros

SEED = 19830421
N_ATTITUDES = hostile.sized(2_000, 10_000)
N_SURGES = hostile.sized(400, 2_000)
PSI_VALID = 1.2          # rad, heading of the one valid command
U_VALID = 1.0            # m/s, the one valid surge set-point
RESULTS = '/tmp/quatlos_hostile_simulator.json'
REFUSED_Q = diag.SIMULATOR_REJECTED_ATTITUDES     # counter and diagnostics key
REFUSED_U = diag.SIMULATOR_REJECTED_SURGES


def _make_simulator(context):
    return SimulatorNode(context=context, parameter_overrides=[
        Parameter('real_time_factor', value=20.0), Parameter('surge_speed', value=1.5)])


@pytest.fixture
def harness():
    h = hostile.Harness(_make_simulator, Odometry, 'odom')
    try:
        yield h
    finally:
        h.close()


def _finite_odometry(msg: Odometry) -> bool:
    p, o = msg.pose.pose.position, msg.pose.pose.orientation
    v, w = msg.twist.twist.linear, msg.twist.twist.angular
    values = (p.x, p.y, p.z, o.w, o.x, o.y, o.z, v.x, v.y, v.z, w.x, w.y, w.z)
    return all(math.isfinite(c) for c in values)


def _heading_and_speed(msg: Odometry):
    o = msg.pose.pose.orientation
    return quat.yaw((o.w, o.x, o.y, o.z)), msg.twist.twist.linear.x


def test_hostile_setpoints_keep_the_last_valid_command(harness, capfd):
    """A flood of bad attitudes and surges changes nothing: the valid command holds."""
    h = harness
    sim = h.node
    att_pub = h.publisher(QuaternionStamped, 'desired_attitude', depth=100)
    surge_pub = h.publisher(Float64, 'desired_surge', depth=100)
    q_valid = hostile.yaw_pitch_quaternion(PSI_VALID, 0.0)
    att_pub.publish(hostile.attitude_message(hostile.AttitudeCommand('valid', q_valid,
                                                                     expect='accept')))
    surge_pub.publish(Float64(data=U_VALID))
    assert h.spin_until(lambda: sim.simulator.command[1] == U_VALID, 5.0)
    command = sim.simulator.command

    rng = hostile.rng_for(SEED)
    per_kind = collections.Counter()
    refused_attitudes = 0
    t0 = time.monotonic()
    for i in range(N_ATTITUDES):
        kind = hostile.ATTITUDE_KINDS[i % len(hostile.ATTITUDE_KINDS)]
        cmd = hostile.hostile_attitude(rng, kind, base=q_valid)
        att_pub.publish(hostile.attitude_message(cmd))
        per_kind['attitude_' + kind] += 1
        if i % 5 == 4:
            # Barrier: the node has counted every refusal so far (this simulator documents
            # that it refuses non-unit quaternions too, |norm - 1| > 1e-3).
            assert h.spin_until(lambda: sim.counters.get(REFUSED_Q, 0) >= i + 1,
                                5.0), (i, sim.counters)
        refused_attitudes += 1
    bad_surges = (math.nan, math.inf, -math.inf, -1.0, 1e6, 1e300, -1e300)
    for i in range(N_SURGES):
        surge_pub.publish(Float64(data=float(bad_surges[i % len(bad_surges)])))
        per_kind['surge'] += 1
        if i % 5 == 4:
            assert h.spin_until(lambda: sim.counters.get(REFUSED_U, 0) >= i + 1,
                                5.0), (i, sim.counters)
    elapsed = time.monotonic() - t0
    h.spin_until(lambda: sim.counters.get(REFUSED_U, 0) >= N_SURGES, 5.0)
    counters = sim.counters
    assert counters.get(REFUSED_U, 0) == N_SURGES, counters
    h.spin_until(lambda: sim.counters.get(REFUSED_Q, 0) >= N_ATTITUDES, 5.0)
    counters = sim.counters
    assert counters.get(REFUSED_Q, 0) == refused_attitudes == N_ATTITUDES
    # The command in force is still the valid one (a normalised non-unit copy of it is
    # the same command).
    q_now, u_now = sim.simulator.command
    assert u_now == U_VALID
    assert max(abs(a - b) for a, b in zip(q_now, command[0])) < 1e-9, (q_now, command)

    # The vehicle keeps flying the valid command: finite odometry, heading -> PSI_VALID.
    del h.answers[:]
    assert h.spin_until(lambda: bool(h.answers) and abs(math.remainder(
        _heading_and_speed(h.answers[-1])[0] - PSI_VALID, 2 * math.pi)) < 0.05
        and abs(_heading_and_speed(h.answers[-1])[1] - U_VALID) < 0.1, 20.0), (
        _heading_and_speed(h.answers[-1]) if h.answers else 'no odometry')
    assert all(_finite_odometry(m) for m in h.answers)

    # Diagnostics count the refusals.
    def reported():
        status = h.status(diag.SIMULATOR_STATUS_SUFFIX) or {}
        return (status.get(REFUSED_Q) == str(counters[REFUSED_Q])
                and status.get(REFUSED_U) == str(N_SURGES))
    assert h.spin_until(reported, 3.0), h.status(diag.SIMULATOR_STATUS_SUFFIX)
    assert h.status(diag.SIMULATOR_STATUS_SUFFIX)[diag.SIMULATOR_LAST_REJECTION]
    out, err = capfd.readouterr()
    log_lines = hostile.count_lines(out + err, 'keeping the last command')
    with open(RESULTS, 'w', encoding='utf-8') as f:
        json.dump({'sent': dict(per_kind), 'refused_attitudes':
                   counters[REFUSED_Q], 'refused_surges':
                   counters[REFUSED_U], 'log_lines': log_lines, 'crashes': 0,
                   'seconds': round(elapsed, 2)}, f, indent=2, sort_keys=True)
    assert 1 <= log_lines <= 2.0 * (elapsed + 1.0) + 2, (
        f'{log_lines} log lines for {N_ATTITUDES + N_SURGES} refused set-points')


def test_bytes_that_are_no_desired_attitude_are_refused_and_the_command_kept(harness):
    """The subscription is raw (ros/wire.py): cut or broken bytes are refusals, not errors."""
    h = harness
    sim = h.node
    att_pub = h.publisher(QuaternionStamped, 'desired_attitude', depth=100)
    q_valid = hostile.yaw_pitch_quaternion(PSI_VALID, 0.0)
    valid = hostile.attitude_message(hostile.AttitudeCommand('valid', q_valid,
                                                             expect='accept'))
    att_pub.publish(valid)
    assert h.spin_until(lambda: sim.simulator.command[0] != (1.0, 0.0, 0.0, 0.0), 5.0)
    command = sim.simulator.command
    data = serialize_message(valid)
    broken = bytearray(data)
    broken[16 + len(valid.header.frame_id)] = ord('x')      # the frame's NUL
    bad = [data[:n] for n in (2, 9, 20, len(data) - 1)] + [bytes(broken),
                                                           b'\x00\x05' + data[2:]]
    for payload in bad:
        att_pub.publish(payload)
    assert h.spin_until(lambda: sim.counters.get(REFUSED_Q, 0) >= len(bad), 5.0), (
        sim.counters)
    assert sim.counters.get(REFUSED_Q, 0) == len(bad)
    assert sim.counters.get(diag.SIMULATOR_CALLBACK_ERRORS, 0) == 0
    assert sim.simulator.command == command


def test_lockstep_answer_with_nan_quaternion_falls_back_to_the_last_command():
    """In lockstep, a NaN answer to the awaited stamp is refused; the timeout advances."""
    def make(context):
        return SimulatorNode(context=context, parameter_overrides=[
            Parameter('lockstep', value=True), Parameter('lockstep_timeout', value=0.1)])
    h = hostile.Harness(make, Odometry, 'odom')
    try:
        sim = h.node
        pub = h.publisher(QuaternionStamped, 'desired_attitude', depth=100)
        q_valid = hostile.yaw_pitch_quaternion(PSI_VALID, 0.0)
        assert h.spin_until(lambda: bool(h.answers), 5.0)
        rng = hostile.rng_for(SEED + 1)
        # Answer the first few stamps validly, then with hostile quaternions.
        for step in range(40):
            assert h.spin_until(lambda: bool(h.answers), 5.0)
            odom = h.answers[-1]
            del h.answers[:]
            if step < 5:
                cmd = hostile.AttitudeCommand('valid', q_valid, expect='accept')
            else:
                cmd = hostile.hostile_attitude(rng, ('zero', 'nan', 'inf')[step % 3])
            msg = hostile.attitude_message(cmd)
            msg.header.stamp = odom.header.stamp
            pub.publish(msg)
        assert h.spin_until(lambda: bool(h.answers), 5.0)
        assert all(_finite_odometry(m) for m in h.answers)
        counters = sim.counters
        assert counters.get(REFUSED_Q, 0) >= 30, counters
        assert counters.get(diag.SIMULATOR_LOCKSTEP_TIMEOUTS, 0) >= 30, counters
        q_now, _ = sim.simulator.command
        assert max(abs(a - b) for a, b in zip(q_now, q_valid)) < 1e-9
    finally:
        h.close()
