"""
Faults mid-mission with real processes (issue 6, part 3): kill -9 and restart.

- kill -9 of the simulator: the guidance node reports ``odometry stale`` within its
  ``odom_timeout`` and stops commanding; a restarted simulator brings the commands back and
  the mission completes. Run twice: on the wall clock and with ``use_sim_time`` (the
  simulator's ``/clock`` dies with it).
- kill -9 of the waypoint publisher: the path in use is unaffected.
- kill -9 of the guidance node: a restarted one, given the path again, resumes on the
  segment the vehicle projects onto (not waypoint 0), and the mission completes.

The simulator runs free at ``real_time_factor`` 10. Every process is started from the
source tree and stopped by PID at teardown. Measured recovery times are printed and written
to ``/tmp/quatlos_faults.json``.
"""

import json
import math
import os
import signal
import sys
import time

import pytest

rclpy = pytest.importorskip('rclpy')

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402, I100 (after importorskip)
from geometry_msgs.msg import QuaternionStamped  # noqa: E402
import hostile  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from nav_msgs.msg import Path  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
import ros_testing  # noqa: E402

from quatlos_ros.guidance import Guidance  # noqa: E402, I100
from quatlos_ros.guidance import GuidanceConfig  # noqa: E402
from quatlos_ros.guidance import los  # noqa: E402
from quatlos_ros.guidance.path import PathManager  # noqa: E402
from quatlos_ros.ros import diagnostics as diag  # noqa: E402
from quatlos_ros.ros import guidance_node  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.multiprocess]


RESULTS = '/tmp/quatlos_faults.json'
RTF = 10.0
ODOM_TIMEOUT = 0.5          # s, node clock
LOOKAHEAD = 8.0
RADIUS = 3.0
DIAG = diag.GUIDANCE_STATUS_NAME
# A "U": on the third leg the vehicle is nowhere near leg 0's end, so only projection
# (not the switching rules) can put a restarted node on the right segment.
U_PATH = [[0.0, 0.0, 2.0], [45.0, 0.0, 3.0], [45.0, 25.0, 3.0], [-40.0, 25.0, 3.0]]
# The U mission starts on leg 1 heading east (x, y, z, theta, psi, u, v, w, q, r), and runs
# slower: the vehicle keeps its last command while no guidance is up (~3.5 s wall).
U_START = [45.0, 5.0, 3.0, 0.0, math.pi / 2, 1.5, 0.0, 0.0, 0.0, 0.0]
U_RTF = 4.0
# Straight-ish mission for the simulator faults.
L_PATH = [[0.0, 0.0, 2.0], [40.0, 0.0, 4.0], [40.0, 40.0, 4.0]]
GUIDANCE_CONFIG = {'lookahead_horizontal': LOOKAHEAD, 'lookahead_vertical': LOOKAHEAD,
                   'acceptance_radius': RADIUS}
GUIDANCE_PARAMS = dict(GUIDANCE_CONFIG, odom_timeout=ODOM_TIMEOUT)


def _record(key: str, value) -> None:
    try:
        with open(RESULTS, encoding='utf-8') as f:
            data = json.load(f)
    except (OSError, ValueError):
        data = {}
    data[key] = value
    with open(RESULTS, 'w', encoding='utf-8') as f:
        json.dump(data, f, indent=2, sort_keys=True)
    print(f'\nfault recovery [{key}]: {json.dumps(value, sort_keys=True)}')


class Observer:
    """The test's own node: timestamps every desired attitude, odometry and state."""

    def __init__(self):
        self.h = hostile.Harness(lambda ctx: rclpy.create_node('fault_observer', context=ctx))
        d = self.h.driver
        self.attitudes = []       # (monotonic s, msg)
        self.odometry = []        # (monotonic s, msg)
        self.states = []          # (monotonic s, state, segment, hardware id)
        d.create_subscription(QuaternionStamped, 'desired_attitude',
                              lambda m: self.attitudes.append((time.monotonic(), m)), 1000)
        d.create_subscription(Odometry, 'odom',
                              lambda m: self.odometry.append((time.monotonic(), m)), 1000)
        d.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 100)
        self.path_pub = None

    def _on_diag(self, msg):
        for status in msg.status:
            if status.name == DIAG:
                v = hostile.status_values(status)
                self.states.append((time.monotonic(), v.get(diag.GUIDANCE_STATE),
                                    v.get(diag.GUIDANCE_ACTIVE_SEGMENT), v))

    def state(self):
        return self.states[-1][1] if self.states else None

    def last(self):
        return self.states[-1][3] if self.states else {}

    def wait(self, predicate, timeout):
        return self.h.spin_until(predicate, timeout)

    def send_path(self, waypoints):
        """Publish the path like ``ros2 topic pub --once`` (reliable, volatile, depth 1)."""
        if self.path_pub is None:
            self.path_pub = self.h.publisher(Path, 'waypoints', depth=1)
        else:
            assert self.wait(lambda: self.path_pub.get_subscription_count() > 0, 15.0)
        self.path_pub.publish(ros_testing.path_message(waypoints))

    def close(self):
        self.h.close()


@pytest.fixture
def observer():
    obs = Observer()
    try:
        yield obs
    finally:
        obs.close()


def _position(msg: Odometry):
    p = msg.pose.pose.position
    return (p.x, p.y, p.z)


def _compensation() -> dict:
    """Return the law's compensation settings as the node has them (its defaults)."""
    cfg = GuidanceConfig(**GUIDANCE_CONFIG)
    return {'min_speed': cfg.min_speed, 'compensate_sideslip': cfg.compensate_sideslip,
            'compensate_angle_of_attack': cfg.compensate_angle_of_attack}


def _on_the_leg(position, segment: int) -> bool:
    """
    Return whether the node's guidance, at ``position``, follows ``segment`` itself.

    The library with the node's settings (a fillet of the default turn radius makes the
    law follow the arc's tangent near a corner, MATH.md §9.3, not the leg).
    """
    guidance = Guidance(GuidanceConfig(**GUIDANCE_CONFIG))
    guidance.set_path(U_PATH, position)
    out = guidance.step(position)
    return out.segment == segment and not out.turning


def _start_mission(procs, observer, path, sim_time: bool):
    sim_params = {'real_time_factor': RTF, 'publish_clock': sim_time}
    g_params = dict(GUIDANCE_PARAMS, use_sim_time=sim_time)
    sim = procs.add(hostile.spawn_node_process('simulator_node', params=sim_params))
    guid = procs.add(hostile.spawn_node_process('guidance_node', params=g_params))
    assert observer.wait(lambda: observer.state() is not None and observer.odometry, 20.0), (
        procs.logs())
    observer.send_path(path)
    assert observer.wait(lambda: observer.state() == 'following' and observer.attitudes,
                         15.0), procs.logs()
    return sim, guid, sim_params, g_params


def _wait_complete(observer, procs, timeout):
    ok = observer.wait(lambda: observer.state() == 'complete', timeout)
    assert ok, f'mission not completed: {observer.last()}\n{procs.logs()}'


@pytest.mark.parametrize('sim_time', [False, True], ids=['wall_clock', 'use_sim_time'])
def test_simulator_killed_and_restarted_mid_mission(procs, observer, sim_time):
    """Kill -9 the simulator: stale reported, commands stop; a restart resumes them."""
    sim, guid, sim_params, _ = _start_mission(procs, observer, L_PATH, sim_time)
    observer.wait(lambda: False, 1.0)     # fly a while
    os.kill(sim.pid, signal.SIGKILL)
    t_kill = time.monotonic()
    sim.wait(timeout=5)
    stale = observer.wait(lambda: observer.state() == 'odometry stale', ODOM_TIMEOUT + 5.0)
    t_stale = time.monotonic() - t_kill
    observer.wait(lambda: False, 0.5)
    late = [t for t, _ in observer.attitudes if t > t_kill + 0.2]
    result = {'sim_time': sim_time, 'odom_timeout_s': ODOM_TIMEOUT,
              'stale_detected': stale, 'stale_detection_s': round(t_stale, 3),
              'commands_after_kill': len(late)}
    if not stale:
        _record(f'simulator_kill_{"sim_time" if sim_time else "wall"}', result)
    assert stale, (f'guidance never reported odometry stale after the simulator died '
                   f'(state {observer.state()!r})')
    assert t_stale < ODOM_TIMEOUT + 1.0, f'stale reported only after {t_stale:.2f} s'
    assert not late, f'{len(late)} desired attitudes after the simulator died'

    n_before = len(observer.attitudes)
    t_restart = time.monotonic()
    procs.add(hostile.spawn_node_process('simulator_node', params=sim_params))
    resumed = observer.wait(lambda: len(observer.attitudes) > n_before, 20.0)
    result['resumed'] = resumed
    if resumed:
        result['restart_to_first_command_s'] = round(
            observer.attitudes[n_before][0] - t_restart, 3)
        # (The observer may discover the new simulator after the guidance node does.)
        first_odom = next((t for t, _ in observer.odometry if t > t_restart), None)
        if first_odom is not None:
            result['restart_to_first_odometry_seen_by_observer_s'] = round(
                first_odom - t_restart, 3)
    _record(f'simulator_kill_{"sim_time" if sim_time else "wall"}', result)
    assert resumed, f'guidance did not resume after the simulator restarted\n{procs.logs()}'
    assert observer.wait(lambda: observer.state() in ('following', 'complete'), 5.0)
    _wait_complete(observer, procs, 60.0)
    assert guid.poll() is None, procs.logs()


def test_guidance_killed_and_restarted_resumes_on_the_projected_segment(procs, observer):
    """Kill -9 guidance on leg 2 of a U; the restarted node resumes on leg 2."""
    # The first path comes from a separate publisher process that is then killed -9.
    code = (
        'import sys, time, rclpy\n'
        'sys.path.insert(0, "test")\n'
        'import ros_testing\n'
        'from nav_msgs.msg import Path\n'
        'from quatlos_ros.ros import parameters\n'
        'rclpy.init()\n'
        'n = rclpy.create_node("doomed_waypoint_publisher")\n'
        'pub = n.create_publisher(Path, "waypoints", parameters.qos_waypoints())\n'
        f'msg = ros_testing.path_message({U_PATH!r})\n'
        'while pub.get_subscription_count() == 0:\n'
        '    rclpy.spin_once(n, timeout_sec=0.05)\n'
        'pub.publish(msg)\n'
        'print("published", flush=True)\n'
        'while True:\n'
        '    rclpy.spin_once(n, timeout_sec=0.1)\n')
    sim = procs.add(hostile.spawn_node_process(
        'simulator_node', params={'real_time_factor': U_RTF, 'initial_state': U_START}))
    guid = procs.add(hostile.spawn_node_process('guidance_node', params=GUIDANCE_PARAMS))
    assert observer.wait(lambda: observer.state() is not None and observer.odometry, 20.0), (
        procs.logs())
    import subprocess
    publisher = subprocess.Popen([sys.executable, '-c', code], cwd=ros_testing.os.path.dirname(
        os.path.dirname(os.path.abspath(__file__))), env=ros_testing.ros_env(),
        stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        start_new_session=True)
    try:
        assert observer.wait(lambda: observer.state() == 'following', 20.0), procs.logs()
        os.kill(publisher.pid, signal.SIGKILL)
        publisher.wait(timeout=5)
    finally:
        if publisher.poll() is None:
            publisher.kill()
            publisher.wait(timeout=5)
    t_pub_kill = time.monotonic()
    # The path in use is unaffected: commands keep flowing, no new path, no idle state.
    observer.wait(lambda: False, 1.0)
    recent = [t for t, _ in observer.attitudes if t > t_pub_kill]
    assert len(recent) > 20, 'commands stopped after the waypoint publisher died'
    gaps = [b - a for a, b in zip(recent, recent[1:])]
    assert max(gaps) < 0.5
    assert observer.last().get(diag.GUIDANCE_ACCEPTED_PATHS) == '1'
    assert observer.state() == 'following'

    # Fly to the straight part of the third leg (segment 2: past its corner's fillet,
    # where the law follows the leg itself), then kill the guidance node.
    assert observer.wait(lambda: observer.last().get(diag.GUIDANCE_ACTIVE_SEGMENT) == '2', 60.0), (
        observer.last())
    assert observer.wait(lambda: _on_the_leg(_position(observer.odometry[-1][1]), 2), 30.0), (
        _position(observer.odometry[-1][1]))
    observer.wait(lambda: False, 0.3)
    os.kill(guid.pid, signal.SIGKILL)
    t_kill = time.monotonic()
    guid.wait(timeout=5)
    observer.wait(lambda: False, 0.3)
    n_before = len(observer.attitudes)
    n_states = len(observer.states)

    t_restart = time.monotonic()
    guid2 = procs.add(hostile.spawn_node_process('guidance_node', params=GUIDANCE_PARAMS))
    # Resend the path once the new node is up and has odometry (like an operator would).
    assert observer.wait(lambda: len(observer.states) > n_states
                         and observer.last().get(diag.GUIDANCE_ODOMETRY_AGE), 20.0), procs.logs()
    t_odom = next(t for t, _, _, v in observer.states[n_states:]
                  if v.get(diag.GUIDANCE_ODOMETRY_AGE))
    position = _position(observer.odometry[-1][1])
    manager = PathManager(RADIUS)
    manager.set_path(U_PATH)
    projected = manager.select_segment(position)
    assert projected == 2, f'vehicle at {position} does not project onto leg 2'
    observer.send_path(U_PATH)
    assert observer.wait(lambda: len(observer.attitudes) > n_before, 15.0), procs.logs()
    t_first = observer.attitudes[n_before][0]
    # Its diagnostics may reach the observer after its first answers (a loaded machine).

    def accepted_states():
        return [v for t, _, _, v in observer.states if t >= t_restart
                and v.get(diag.GUIDANCE_ACCEPTED_PATHS) == '1']
    assert observer.wait(lambda: bool(accepted_states()), 5.0), (
        'restarted node never reported the accepted path')
    accepted = accepted_states()
    segment = accepted[0].get(diag.GUIDANCE_ACTIVE_SEGMENT)
    # The first answers follow leg 2's law at the odometry they answer (the observer may
    # have missed a best-effort odometry message under load: take the first pair it has).
    observer.wait(lambda: False, 0.3)
    by_stamp = {(m.header.stamp.sec, m.header.stamp.nanosec): m
                for _, m in observer.odometry}
    pairs = [(a, by_stamp.get((a.header.stamp.sec, a.header.stamp.nanosec)))
             for _, a in observer.attitudes[n_before:n_before + 20]]
    pairs = [(a, m) for a, m in pairs if m is not None]
    assert pairs, 'none of the first answers matches an observed odometry stamp'
    first, odom = pairs[0]
    v = odom.twist.twist.linear
    o = odom.pose.pose.orientation
    want = los.coupled(_position(odom), U_PATH[2], U_PATH[3], LOOKAHEAD, LOOKAHEAD,
                       (v.x, v.y, v.z), hostile.normalized((o.w, o.x, o.y, o.z)),
                       **_compensation()).quaternion
    q = first.quaternion
    result = {'kill_to_restart_s': round(t_restart - t_kill, 3),
              'restart_to_node_has_odometry_s': round(t_odom - t_restart, 3),
              'restart_to_first_command_s': round(t_first - t_restart, 3),
              'position_at_resend': [round(c, 2) for c in position],
              'projected_segment': projected, 'resumed_segment': segment,
              'publisher_killed_commands_in_1s': len(recent)}
    _record('guidance_kill', result)
    assert segment == str(projected), f'restarted node resumed on segment {segment}'
    assert max(abs(a - b) for a, b in zip((q.w, q.x, q.y, q.z), want)) < 1e-6
    _wait_complete(observer, procs, 60.0)
    assert sim.poll() is None and guid2.poll() is None, procs.logs()
    assert math.isfinite(t_first)


def test_path_given_before_any_odometry_starts_on_the_projected_segment():
    """A restarted node that gets the path before odometry still resumes on leg 2."""
    overrides = [Parameter(k, value=v) for k, v in GUIDANCE_PARAMS.items()]
    h = hostile.Harness(lambda ctx: guidance_node.GuidanceNode(
        context=ctx, parameter_overrides=overrides), QuaternionStamped, 'desired_attitude')
    try:
        pub = h.publisher(Path, 'waypoints', depth=1)
        pub.publish(ros_testing.path_message(U_PATH))
        assert h.spin_until(
            lambda: (h.status(DIAG) or {}).get(diag.GUIDANCE_ACCEPTED_PATHS) == '1', 5.0)
        odom = h.publisher(Odometry, 'odom')
        position = (20.0, 26.0, 3.0)        # on leg 2, far from leg 0's end
        sample = hostile.OdometrySample('valid', 10 ** 12, 'world_ned', 'base_link_frd',
                                        position, hostile.yaw_pitch_quaternion(math.pi, 0.0),
                                        (1.5, 0.0, 0.0), (0.0, 0.0, 0.0))
        odom.publish(hostile.odometry_message(sample))
        assert h.spin_until(lambda: bool(h.answers), 5.0)
        q = h.answers[0].quaternion
        want = los.coupled(position, U_PATH[2], U_PATH[3], LOOKAHEAD, LOOKAHEAD,
                           sample.linear, sample.orientation, **_compensation()).quaternion
        assert max(abs(a - b) for a, b in zip((q.w, q.x, q.y, q.z), want)) < 1e-9, (
            f'answered with segment {(h.status(DIAG) or {}).get(diag.GUIDANCE_ACTIVE_SEGMENT)}'
            "'s law")
    finally:
        h.close()
