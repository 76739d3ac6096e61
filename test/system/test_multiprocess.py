"""
Multi-process tests: ``guidance_node`` + ``simulator_node`` as real processes over DDS.

The console scripts run as subprocesses (installed non-editably: ``python -m pip install
--no-deps --force-reinstall .``); the mission is the README's ``ros2 topic pub --once``
line turned into a nav_msgs/Path and published the way ``ros2 topic pub`` does. Every
assertion is taken from the odometry stream, against the path flown as the library draws
it for the nodes' settings (``Guidance.flown_path()``: the waypoints, each corner rounded
by its fillet when ``turn_radius`` > 0, MATH.md §9.2; :mod:`flown_path`): the vehicle
passes every corner's point of that path within the acceptance radius, and on the
straight part of each leg its offsets from the path stay within the steady bound.

The simulators run in lockstep, without /clock (several vehicles and test runs share
one domain; a second /clock publisher would confuse ``use_sim_time`` nodes).
"""

import os
import signal
import time

import numpy as np
import paths
import pytest

rclpy = pytest.importorskip('rclpy')

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402, I100 (after importorskip)
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from rclpy.serialization import deserialize_message  # noqa: E402

import flown_path  # noqa: E402, I100
from quatlos_ros.guidance import GuidanceConfig  # noqa: E402, I100
from quatlos_ros.ros import conversions  # noqa: E402
from quatlos_ros.ros.executor import LeanExecutor  # noqa: E402
import ros_testing  # noqa: E402, I100
from ros_testing import publish_once, read_log, readme_path_message  # noqa: E402
from ros_testing import readme_waypoints, wait_for  # noqa: E402

ACCEPTANCE_RADIUS = GuidanceConfig().acceptance_radius   # the guidance default (m)
STEADY_ALONG_TRACK = 30.0        # m into a leg (about 4 lookaheads: a 90 deg turn has settled)
STEADY_LIMIT = 0.5               # m, the vehicle issue's steady |y_e| (and |z_e|) bound
LOCKSTEP_PARAMS = {'lockstep': True, 'lockstep_timeout': 1.0, 'publish_clock': False}
MISSION_WALL_TIMEOUT = 90.0
VEHICLE_NICENESS = 5
# The probe must see every odometry sample of vehicles running flat out. A reliable
# writer repairs a sample lost on the way (the reader asks for it again) only while the
# sample is in its history, and the default depth 10 is 10 lockstep cycles; the simulator
# lets its odometry QoS be overridden (qos_overrides), so the test's vehicles keep 1,000 s
# of simulation time, and the probe's reader as much.
ODOM_HISTORY = 10_000
ORACLE_PERIOD = 0.5              # s of wall time between full oracle checks near a leg's end
SIM_TIME_LIMIT = 400.0           # s of simulation time for the README mission

# A second mission for the two-vehicle test: west, then south (far from the first).
OTHER_MISSION = [[0.0, 0.0, 3.0], [0.0, -60.0, 3.0], [-50.0, -60.0, 7.0]]


@pytest.fixture
def graph():
    """Yield (context, node, executor) of a private rclpy context for the test process."""
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('multiprocess_probe', context=context)
    executor = LeanExecutor(context=context)     # the nodes' own: less work per sample
    executor.add_node(node)
    try:
        yield node, executor
    finally:
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        rclpy.try_shutdown(context=context)


class OdomLog:
    """
    Odometry of one vehicle keyed by stamp (ns), kept as the serialised messages.

    The subscription is raw (no deserialisation in the callback) so the probe keeps up
    with several lockstep vehicles running flat out on a small machine; positions are
    decoded on demand.
    """

    def __init__(self, node, topic='odom'):
        qos = QoSProfile(depth=ODOM_HISTORY, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
        self.sub = node.create_subscription(Odometry, topic, self._on_odom, qos, raw=True)
        self.raw = {}
        self._decoded = {}
        self.latest = None

    def _on_odom(self, data):
        msg = deserialize_message(data, Odometry) if self.latest is None else None
        # The stamp is the first field: sec (int32) and nanosec (uint32) after the
        # 4-byte CDR encapsulation header.
        sec = int.from_bytes(data[4:8], 'little', signed=True)
        nanosec = int.from_bytes(data[8:12], 'little')
        ns = sec * 1_000_000_000 + nanosec
        if msg is not None:
            assert conversions.stamp_to_nanoseconds(msg.header.stamp) == ns
        self.raw[ns] = bytes(data)
        if self.latest is None or ns > self.latest:
            self.latest = ns

    @property
    def position(self):
        """Return {stamp ns: (x, y, z)}, decoding what is new."""
        for ns in self.raw.keys() - self._decoded.keys():
            p = deserialize_message(self.raw[ns], Odometry).pose.pose.position
            self._decoded[ns] = (p.x, p.y, p.z)
        return self._decoded

    def track(self):
        """Return (t (N,) s, positions (N, 3)) sorted by stamp."""
        position = self.position
        stamps = sorted(position)
        return (np.asarray(stamps, dtype=float) * 1e-9,
                np.asarray([position[s] for s in stamps], dtype=float).reshape(-1, 3))


def flown(waypoints):
    """Return the path flown by guidance_node at its defaults (the nodes run with them)."""
    return flown_path.flown_path(waypoints, GuidanceConfig())


def start_vehicle(procs, namespace=None, extra_sim_params=None):  # noqa: F811
    """Start guidance_node + simulator_node (lockstep) for one vehicle."""
    odom = f"{namespace or ''}/odom"
    sim_params = dict(LOCKSTEP_PARAMS, **{f'qos_overrides.{odom}.publisher.depth': ODOM_HISTORY},
                      **(extra_sim_params or {}))
    # Below the probe's priority: two lockstep vehicles flat out on two cores could
    # otherwise starve it, and a reliable depth-10 writer overwrites what it has not taken
    # (one run lost 58.7 s of a vehicle's odometry).
    procs.spawn('guidance_node', namespace=namespace, niceness=VEHICLE_NICENESS)
    procs.spawn('simulator_node', namespace=namespace, params=sim_params,
                niceness=VEHICLE_NICENESS)


def wait_for_vehicle(node, executor, procs, prefix=''):  # noqa: F811
    """Wait until guidance and simulator of a vehicle are connected (bounded)."""
    def connected():
        return (node.count_subscribers(f'{prefix}waypoints') >= 1
                and node.count_publishers(f'{prefix}odom') >= 1
                and node.count_subscribers(f'{prefix}desired_attitude') >= 1
                and node.count_publishers(f'{prefix}desired_attitude') >= 1)
    assert wait_for(connected, 20.0, spin=executor), procs.logs()


def run_mission(node, executor, procs, log, waypoints, path_msg,  # noqa: F811
                prefix='', wall_timeout=MISSION_WALL_TIMEOUT):
    """Publish the mission once (like ros2 topic pub) and wait until the legs are done."""
    assert wait_for(lambda: log.latest is not None, 15.0, spin=executor), procs.logs()
    assert publish_once(node, f'{prefix}waypoints', path_msg, spin=executor)
    done = finished_check(log, waypoints)
    t0 = time.monotonic()
    finished = wait_for(done, wall_timeout, spin=executor)
    if finished:
        settle_past_the_end(log, executor)
    return finished, time.monotonic() - t0


def settle_past_the_end(log, executor, sim_seconds=5.0):
    """
    Keep recording ``sim_seconds`` more of simulation time.

    The closest approach to the last waypoint may come just after the switching
    condition fired.
    """
    end = log.latest + int(sim_seconds * 1e9)
    wait_for(lambda: log.latest >= end, 10.0, spin=executor)


def finished_check(log, waypoints):
    """
    Return a cheap predicate: the last leg is done (or the time budget spent).

    Cheap on purpose: the probe must keep up with the lockstep odometry rate, so the
    full oracle runs only once the newest sample is at the last leg's end, and then at
    most every ``ORACLE_PERIOD`` s of wall time.
    """
    wp = np.asarray(waypoints, dtype=float)
    d = wp[-1] - wp[-2]
    length = float(np.linalg.norm(d))
    points = flown_path.pass_points(waypoints, flown(waypoints))
    state = {'done': False, 'checked': None, 'oracle_at': -ORACLE_PERIOD}

    def done():
        last = log.latest
        if state['done'] or last is None or last == state['checked']:
            return state['done']
        state['checked'] = last
        if last * 1e-9 > SIM_TIME_LIMIT:
            state['done'] = True
            return True
        pos = deserialize_message(log.raw[last], Odometry).pose.pose.position
        p = np.asarray([pos.x, pos.y, pos.z])
        near_end = (np.linalg.norm(wp[-1] - p) <= ACCEPTANCE_RADIUS
                    or np.dot(p - wp[-2], d) / length >= length - ACCEPTANCE_RADIUS)
        if near_end and time.monotonic() - state['oracle_at'] >= ORACLE_PERIOD:
            state['oracle_at'] = time.monotonic()
            closest = flown_path.closest_approaches(log.track()[1], points)
            state['done'] = bool(np.all(closest <= ACCEPTANCE_RADIUS))
        return state['done']
    return done


def assert_followed(log, waypoints, label=''):
    """Assert every corner of the path flown was passed and the steady errors are small."""
    t, pos = log.track()
    path = flown(waypoints)
    closest = flown_path.closest_approaches(pos, flown_path.pass_points(waypoints, path))
    gap = float(np.max(np.diff(t))) if len(t) > 1 else 0.0
    # Lockstep: the probe saw every sample (a lost one would be a hole in the oracle).
    assert gap <= 0.1 + 1e-6, \
        f'{label}: samples missing, largest gap {gap:.3g} s (closest approaches {closest})'
    assert np.all(closest <= ACCEPTANCE_RADIUS), f'{label}: closest approaches {closest}'
    # Steady: on the straight part of a leg, 30 m past its start (a turn has settled) and
    # short of its end by the acceptance radius (where a sharp corner's turn begins).
    e = flown_path.path_errors(pos, path)
    steady = e.straight & (e.along >= STEADY_ALONG_TRACK) & (e.remaining >= ACCEPTANCE_RADIUS)
    assert steady.sum() > 50, f'{label}: too few steady samples'
    worst_cross = float(np.max(np.abs(e.cross[steady])))
    worst_vert = float(np.max(np.abs(e.vertical[steady])))
    assert worst_cross < STEADY_LIMIT, f'{label}: steady |y_e| up to {worst_cross:.3f} m'
    assert worst_vert < STEADY_LIMIT, f'{label}: steady |z_e| up to {worst_vert:.3f} m'
    return worst_cross, worst_vert


def test_readme_mission_completed_within_guidance_thresholds(procs, graph):  # noqa: F811
    node, executor = graph
    start_vehicle(procs)
    log = OdomLog(node)
    wait_for_vehicle(node, executor, procs)
    waypoints = readme_waypoints()
    finished, wall = run_mission(node, executor, procs, log, waypoints,
                                 readme_path_message())
    assert finished, f'mission not finished in {MISSION_WALL_TIMEOUT} s\n{procs.logs()}'
    t, _ = log.track()
    assert t[-1] < SIM_TIME_LIMIT, f'took {t[-1]:.0f} s of simulation time'
    assert_followed(log, waypoints, 'README mission')
    # Lockstep: the stamps advance by exactly one odometry period (no gaps, no jumps).
    stamps = sorted(log.position)
    steps = np.diff(stamps)
    assert set(steps.tolist()) <= {100_000_000}, set(steps.tolist())
    for proc in procs.procs:
        assert proc.poll() is None, read_log(proc)


def test_lockstep_two_runs_give_identical_odometry(procs, graph):  # noqa: F811
    node, executor = graph
    n_compare = 400                       # first 40 s of simulation time
    runs = []
    for _ in range(2):
        first = len(procs.procs)
        log = OdomLog(node)
        try:
            start_vehicle(procs)
            wait_for_vehicle(node, executor, procs)
            assert wait_for(lambda: log.latest is not None, 15.0, spin=executor)
            assert publish_once(node, 'waypoints', readme_path_message(), spin=executor)
            assert wait_for(lambda: len(log.raw) > n_compare, 60.0, spin=executor), \
                procs.logs()
            runs.append(log)
        finally:
            for proc in procs.procs[first:]:
                ros_testing.stop(proc)
        node.destroy_subscription(log.sub)
        # Let the old processes leave the graph before the next run starts.
        assert wait_for(lambda: node.count_publishers('odom') == 0
                        and node.count_subscribers('waypoints') == 0, 15.0, spin=executor)
    a, b = runs
    stamps = sorted(a.raw)[:n_compare]
    assert stamps == sorted(b.raw)[:n_compare]
    differing = [s for s in stamps if a.raw[s] != b.raw[s]]
    assert not differing, f'{len(differing)} odometry messages differ, first at ' \
                          f'{differing[0] * 1e-9:.1f} s'
    # The runs did move (identical because deterministic, not because static).
    assert a.position[stamps[-1]] != a.position[stamps[0]]


def test_two_vehicles_in_namespaces_follow_their_own_missions(procs, graph):  # noqa: F811
    node, executor = graph
    missions = {'/auv1': readme_waypoints(), '/auv2': OTHER_MISSION}
    logs = {}
    for ns in missions:
        start_vehicle(procs, namespace=ns)
        logs[ns] = OdomLog(node, f'{ns}/odom')
    for ns in missions:
        wait_for_vehicle(node, executor, procs, prefix=f'{ns}/')
    for ns, waypoints in missions.items():
        assert wait_for(lambda: logs[ns].latest is not None, 15.0, spin=executor)
        assert publish_once(node, f'{ns}/waypoints', ros_testing.path_message(waypoints),
                            spin=executor)

    checks = [finished_check(logs[ns], wps) for ns, wps in missions.items()]

    def both_done():
        return all(check() for check in checks)
    assert wait_for(both_done, 2 * MISSION_WALL_TIMEOUT, spin=executor), procs.logs()
    for log in logs.values():
        settle_past_the_end(log, executor)
    for ns, waypoints in missions.items():
        assert_followed(logs[ns], waypoints, ns)
    # No cross-talk: neither vehicle ever goes near the other's waypoints.
    for ns, other in (('/auv1', '/auv2'), ('/auv2', '/auv1')):
        _, pos = logs[ns].track()
        for wp in np.asarray(missions[other])[1:]:
            nearest = float(np.min(np.linalg.norm(pos - wp, axis=1)))
            assert nearest > 20.0, f"{ns} came within {nearest:.1f} m of {other}'s {wp}"


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
@pytest.mark.parametrize('exe', ['simulator_node', 'guidance_node'])
def test_node_process_shuts_down_cleanly(procs, graph, exe, sig):  # noqa: F811
    node, executor = graph
    ns = f'/shutdown_{exe}_{int(sig)}'
    ready = []
    if exe == 'simulator_node':
        # The first odometry is published at the end of the node's start-up.
        node.create_subscription(Odometry, f'{ns}/odom', ready.append, 10)
    else:
        # The guidance publishes its first diagnostics at the end of its start-up.
        node.create_subscription(
            DiagnosticArray, '/diagnostics',
            lambda m: ready.extend(s for s in m.status if s.hardware_id == f'{ns}/guidance'),
            10)
    proc = procs.spawn(exe, namespace=ns)
    assert wait_for(lambda: ready, 15.0, spin=executor), read_log(proc)
    proc.send_signal(sig)
    assert proc.wait(timeout=10.0) == 0, read_log(proc)
    assert 'Traceback' not in read_log(proc)


def test_simulator_node_refuses_invalid_start_parameters(procs):  # noqa: F811
    proc = procs.spawn('simulator_node', params={'odom_rate': 7.0})
    assert proc.wait(timeout=15.0) == 2
    log = read_log(proc)
    assert 'physics_rate / odom_rate' in log
    assert 'Traceback' not in log


def test_simulator_node_applies_the_shipped_params_file(procs, graph, tmp_path):  # noqa: F811
    node, executor = graph
    config = os.path.join(paths.REPO,
                          'config', 'simulator.yaml')
    with open(config, encoding='utf-8') as f:
        text = f.read()
    assert 'world_frame: world_ned' in text
    # The shipped file with one value changed: proves its node key matches a namespaced
    # auv_simulator (the /**/ wildcard) and that the values are applied.
    params_file = tmp_path / 'simulator.yaml'
    params_file.write_text(text.replace('world_frame: world_ned', 'world_frame: test_world'))
    ns = '/params_file'
    frames = []
    node.create_subscription(Odometry, f'{ns}/odom',
                             lambda m: frames.append((m.header.frame_id, m.child_frame_id)),
                             10)
    proc = procs.spawn('simulator_node', '--params-file', str(params_file), namespace=ns)
    assert wait_for(lambda: frames, 15.0, spin=executor), read_log(proc)
    assert frames[0] == ('test_world', 'base_link_frd')
    assert proc.poll() is None
