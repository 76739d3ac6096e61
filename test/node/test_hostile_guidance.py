"""
Hostile input into ``guidance_node`` over real DDS (issue 6, part 1).

Seeded generators (``test/hostile.py``) send bad paths and bad odometry into a running
node; after every small batch a valid odometry message must be answered with the LOS law
of the *old* path (oracle: ``quatlos_ros.guidance.los.coupled`` on segment 0), every rejection must
show up in the ``/diagnostics`` counters, no callback may fail, and the node's log must
stay rate-limited (far fewer rejection lines than hostile messages).

Sizes: ``QUATLOS_FULL=1`` (``make test-full``) sends 10,000 hostile messages per class
family (paths, odometry); the default sends fewer. Counts go to
``/tmp/quatlos_hostile_guidance.json``.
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
from nav_msgs.msg import Path  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.serialization import deserialize_message  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
import ros_testing  # noqa: E402

from quatlos_ros.guidance import GuidanceConfig  # noqa: E402, I100
from quatlos_ros.guidance import los  # noqa: E402
from quatlos_ros.ros import diagnostics as diag  # noqa: E402
from quatlos_ros.ros import guidance_node  # noqa: E402

pytestmark = pytest.mark.ros


SEED = 20130601
LOOKAHEAD = 8.0
RADIUS = 3.0
DIAG = diag.GUIDANCE_STATUS_NAME
N_PATHS = hostile.sized(900, 10_000)
N_ODOMETRY = hostile.sized(2_000, 10_000)
RESULTS = '/tmp/quatlos_hostile_guidance.json'
# Path rejections are expected to be rate-limited like the odometry ones (issue 6: "logs
# one clear reason (rate-limited, not one line per message)").
MAX_LOG_LINES_PER_SECOND = 2.0


def _value(h, key: str, default=None):
    """Return one value of the newest guidance status (``default`` without one)."""
    return (h.status(DIAG) or {}).get(key, default)


def _record(key: str, value) -> None:
    try:
        with open(RESULTS, encoding='utf-8') as f:
            data = json.load(f)
    except (OSError, ValueError):
        data = {}
    data[key] = value
    with open(RESULTS, 'w', encoding='utf-8') as f:
        json.dump(data, f, indent=2, sort_keys=True)


def _make_guidance(overrides=()):
    # The memoryless law without the command filter: each answer is the oracle's law of
    # its own sample, whatever the library's default law.
    params = [Parameter('lookahead_horizontal', value=LOOKAHEAD),
              Parameter('lookahead_vertical', value=LOOKAHEAD),
              Parameter('acceptance_radius', value=RADIUS),
              Parameter('law', value='los'), Parameter('command_filter_bandwidth', value=0.0),
              Parameter('odom_timeout', value=600.0)]
    params += [Parameter(k, value=v) for k, v in overrides]

    def make(context):
        return guidance_node.GuidanceNode(context=context, parameter_overrides=params)
    return make


@pytest.fixture
def harness():
    h = hostile.Harness(_make_guidance(), QuaternionStamped, 'desired_attitude')
    try:
        yield h
    finally:
        h.close()


def _oracle(sample: hostile.OdometrySample, wp_from, wp_to):
    """Return the expected desired attitude: the coupled law on the first segment."""
    d = GuidanceConfig()     # the node's compensation settings: the defaults
    return los.coupled(sample.position, wp_from, wp_to, LOOKAHEAD, LOOKAHEAD,
                       sample.linear, hostile.normalized(sample.orientation),
                       min_speed=d.min_speed, compensate_sideslip=d.compensate_sideslip,
                       compensate_angle_of_attack=d.compensate_angle_of_attack).quaternion


def _assert_answer(answer: QuaternionStamped, sample: hostile.OdometrySample, wp_from, wp_to):
    q = answer.quaternion
    got = (q.w, q.x, q.y, q.z)
    want = _oracle(sample, wp_from, wp_to)
    assert answer.header.stamp.sec * 10 ** 9 + answer.header.stamp.nanosec == sample.stamp_ns
    assert all(math.isfinite(c) for c in got), got
    assert max(abs(a - b) for a, b in zip(got, want)) < 1e-9, (sample, got, want)


class Driver:
    """Sends odometry and checks the answers in order against the oracle."""

    def __init__(self, h: hostile.Harness, wp_from, wp_to, seed):
        self.h = h
        self.wp_from, self.wp_to = wp_from, wp_to
        self.pub = h.publisher(Odometry, 'odom', depth=100)
        self.stream = hostile.OdometryStream(seed, wp_from, wp_to)
        self.expected = []      # accepted samples, in send order
        self.checked = 0

    def send(self, sample: hostile.OdometrySample) -> None:
        self.pub.publish(hostile.odometry_message(sample))
        if sample.expect == 'accept':
            self.stream.accepted(sample)
            self.expected.append(sample)

    def prime(self, timeout: float = 10.0) -> None:
        """Send valid odometry until one is answered (a new reader may miss the first)."""
        deadline = time.monotonic() + timeout
        while not self.h.answers:
            assert time.monotonic() < deadline, 'no answer to valid odometry'
            self.send(self.stream.valid())
            self.h.spin_until(lambda: bool(self.h.answers), 0.2)
        self.h.spin_for(0.2)
        del self.h.answers[:]
        self.expected = []
        self.checked = 0

    def barrier(self, timeout: float = 5.0) -> None:
        """Send a valid sample and wait until every accepted sample so far is answered."""
        self.send(self.stream.valid())
        ok = self.h.spin_until(lambda: len(self.h.answers) >= len(self.expected), timeout)
        assert ok, (f'{len(self.h.answers)} answers for {len(self.expected)} accepted '
                    f'odometry messages after {timeout} s: the node stalled or dropped '
                    f'valid odometry (last sent: {self.expected[-1]})')
        # Let a spurious extra answer (to a message that should have been refused) arrive.
        self.h.executor.spin_once(timeout_sec=0.0)
        for i in range(self.checked, len(self.expected)):
            _assert_answer(self.h.answers[i], self.expected[i], self.wp_from, self.wp_to)
        self.checked = len(self.expected)
        assert len(self.h.answers) == len(self.expected), (
            'the node answered odometry it should have refused: '
            f'{len(self.h.answers)} answers for {len(self.expected)} accepted')


def _send_path(h, pub, path_msg, expect_rejected: int, timeout: float = 5.0) -> None:
    """Publish a path and wait for the diagnostics that count it."""
    pub.publish(path_msg)
    ok = h.spin_until(
        lambda: _value(h, diag.GUIDANCE_REJECTED_PATHS) == str(expect_rejected), timeout)
    assert ok, f'rejection {expect_rejected} not reported: {h.status(DIAG)}'


COUNTER_KEYS = {'accepted_paths': diag.GUIDANCE_ACCEPTED_PATHS,
                'rejected_paths': diag.GUIDANCE_REJECTED_PATHS,
                'rejected_odometry': diag.GUIDANCE_REJECTED_ODOMETRY,
                'out_of_order_odometry': diag.GUIDANCE_OUT_OF_ORDER_ODOMETRY,
                'callback_errors': diag.GUIDANCE_CALLBACK_ERRORS}


def _wait_counters(h, timeout=3.0, **expected) -> dict:
    keys = {COUNTER_KEYS[k]: str(v) for k, v in expected.items()}

    def match():
        status = h.status(DIAG) or {}
        return all(status.get(k) == v for k, v in keys.items())
    h.spin_until(match, timeout)
    status = h.status(DIAG) or {}
    assert {k: status.get(k) for k in keys} == keys, status
    return status


def test_hostile_paths_keep_the_old_path_and_are_counted(harness, capfd):
    """Every hostile path class is refused; the first path stays in force throughout."""
    h = harness
    rng = hostile.rng_for(SEED)
    first = hostile.valid_path(rng, 3, min_length=60.0)
    wp_from, wp_to = first[0], first[1]
    path_pub = h.publisher(Path, 'waypoints', depth=1)
    path_pub.publish(ros_testing.path_message(first))
    assert h.spin_until(lambda: _value(h, diag.GUIDANCE_ACCEPTED_PATHS) == '1', 5.0)
    driver = Driver(h, wp_from, wp_to, SEED + 1)
    driver.barrier()

    per_kind = collections.Counter()
    t0 = time.monotonic()
    for i, bad in enumerate(hostile.hostile_paths(SEED + 2, N_PATHS, acceptance_radius=RADIUS)):
        assert bad.expect == 'reject'
        _send_path(h, path_pub, hostile.path_message(bad), i + 1)
        per_kind[bad.kind] += 1
        if i % 10 == 9:
            driver.barrier()      # the old path still answers with the old law
    driver.barrier()
    elapsed = time.monotonic() - t0
    status = _wait_counters(h, accepted_paths=1, rejected_paths=N_PATHS, callback_errors=0)
    assert status[diag.GUIDANCE_STATE] == 'following'
    assert status[diag.GUIDANCE_ACTIVE_SEGMENT] == '0'
    assert status[diag.GUIDANCE_LAST_REJECTION_REASON]
    out, err = capfd.readouterr()
    log_lines = hostile.count_lines(out + err, 'rejected path')
    _record('paths', {'sent': N_PATHS, 'per_kind': dict(per_kind), 'crashes': 0,
                      'log_lines': log_lines, 'seconds': round(elapsed, 2)})
    assert log_lines >= 1, 'no rejection reason was logged'


def test_path_rejections_are_rate_limited_in_the_log(harness, capfd):
    """200 bad paths in about a second give a handful of log lines, not 200."""
    h = harness
    path_pub = h.publisher(Path, 'waypoints', depth=1)
    n = 200
    t0 = time.monotonic()
    for i, bad in enumerate(hostile.hostile_paths(SEED + 3, n, acceptance_radius=RADIUS)):
        _send_path(h, path_pub, hostile.path_message(bad), i + 1)
    elapsed = time.monotonic() - t0
    out, err = capfd.readouterr()
    log_lines = hostile.count_lines(out + err, 'rejected path')
    assert 1 <= log_lines <= MAX_LOG_LINES_PER_SECOND * (elapsed + 1.0) + len(
        hostile.PATH_KINDS), (f'{log_lines} log lines for {n} rejected paths in '
                              f'{elapsed:.1f} s: path rejections are not rate-limited')


def test_hostile_odometry_is_refused_counted_and_rate_limited(harness, capfd):
    """Bad odometry gives no output and is counted; valid odometry still gets the law."""
    h = harness
    rng = hostile.rng_for(SEED + 10)
    first = hostile.valid_path(rng, 3, min_length=60.0)
    wp_from, wp_to = first[0], first[1]
    path_pub = h.publisher(Path, 'waypoints', depth=1)
    path_pub.publish(ros_testing.path_message(first))
    assert h.spin_until(lambda: _value(h, diag.GUIDANCE_ACCEPTED_PATHS) == '1', 5.0)
    driver = Driver(h, wp_from, wp_to, SEED + 11)
    driver.barrier()

    kinds = list(hostile.ODOM_KINDS)
    per_kind = collections.Counter()
    rejected = out_of_order = sent = 0
    t0 = time.monotonic()
    while sent < N_ODOMETRY:
        batch = 0
        while batch < 6 and sent < N_ODOMETRY:
            kind = kinds[sent % len(kinds)]
            for sample in driver.stream.hostile(kind):
                driver.send(sample)
                batch += 1
                sent += 1
                per_kind[kind] += 1
                if sample.expect == 'reject':
                    if kind.startswith('stamp_'):
                        out_of_order += 1
                    else:
                        rejected += 1
        driver.barrier()
    elapsed = time.monotonic() - t0
    out, err = capfd.readouterr()
    log_lines = hostile.count_lines(out + err, 'odometry')
    _record('odometry', {'sent': sent, 'per_kind': dict(per_kind), 'expected_rejected':
                         rejected, 'expected_out_of_order': out_of_order, 'crashes': 0,
                         'log_lines': log_lines, 'seconds': round(elapsed, 2)})
    _wait_counters(h, rejected_odometry=rejected, out_of_order_odometry=out_of_order,
                   callback_errors=0)
    assert log_lines >= 1
    assert log_lines <= MAX_LOG_LINES_PER_SECOND * (elapsed + 1.0) + 2, (
        f'{log_lines} odometry log lines for {sent} hostile messages in {elapsed:.1f} s')


def _on_a_path(h, seed: int):
    """Send a valid 3-waypoint path, wait for it; return its publisher and a driver on it."""
    first = hostile.valid_path(hostile.rng_for(seed), 3, min_length=60.0)
    path_pub = h.publisher(Path, 'waypoints', depth=1)
    path_pub.publish(ros_testing.path_message(first))
    assert h.spin_until(lambda: _value(h, diag.GUIDANCE_ACCEPTED_PATHS) == '1', 5.0)
    return path_pub, Driver(h, first[0], first[1], seed + 1)


def test_bytes_that_are_no_odometry_are_refused_and_counted(harness):
    """The subscription is raw (ros/wire.py): cut or broken bytes are refusals, not errors."""
    h = harness
    _, driver = _on_a_path(h, SEED + 80)
    driver.barrier()
    msg = Odometry()
    msg.header.frame_id, msg.child_frame_id = 'world_ned', 'base_link_frd'
    data = serialize_message(msg)
    broken = bytearray(data)
    broken[16 + len('world_ned')] = ord('x')       # the frame's NUL
    bad = [data[:n] for n in (3, 11, 40, 100, len(data) - 1)] + [bytes(broken),
                                                                 b'\x00\x05' + data[2:]]
    for payload in bad:
        driver.pub.publish(payload)
    driver.barrier()
    status = _wait_counters(h, rejected_odometry=len(bad), callback_errors=0)
    assert status[diag.GUIDANCE_LAST_ODOMETRY_REJECTION_REASON]


def test_path_with_overflowing_coordinates_is_refused_and_old_path_kept(harness):
    """Coordinates of 1e155..1e308 m (finite, squares overflow): refused, old path in force."""
    h = harness
    path_pub, driver = _on_a_path(h, SEED + 60)
    n = hostile.sized(50, 500)
    for i, bad in enumerate(hostile.hostile_paths(SEED + 62, n, hostile.OVERFLOW_PATH_KINDS,
                                                  acceptance_radius=RADIUS)):
        path_pub.publish(hostile.path_message(bad))
        h.spin_until(lambda: int(_value(h, diag.GUIDANCE_ACCEPTED_PATHS, '1'))
                     + int(_value(h, diag.GUIDANCE_REJECTED_PATHS, '0')) >= i + 2, 5.0)
        driver.barrier()
    _wait_counters(h, accepted_paths=1, rejected_paths=n, callback_errors=0)


def test_odometry_with_overflowing_position_is_refused_with_a_reason(harness):
    """A position of 1e155..1e308 m is refused as invalid odometry, not a callback error."""
    h = harness
    _, driver = _on_a_path(h, SEED + 70)
    n = hostile.sized(60, 600)
    for i in range(n):
        for sample in driver.stream.hostile('huge_position'):
            driver.send(sample)
        if i % 6 == 5:
            driver.barrier()
    driver.barrier()
    _wait_counters(h, rejected_odometry=n, callback_errors=0)


def test_path_with_empty_frame_id_is_judged_consistently(harness):
    """An empty frame id (world_frame set) is either refused or used; never half of each."""
    h = harness
    rng = hostile.rng_for(SEED + 20)
    first = hostile.valid_path(rng, 3, min_length=60.0)
    second = hostile.valid_path(rng, 3, min_length=60.0, start=(0.0, 0.0, 20.0))
    path_pub = h.publisher(Path, 'waypoints', depth=1)
    path_pub.publish(ros_testing.path_message(first))
    assert h.spin_until(lambda: _value(h, diag.GUIDANCE_ACCEPTED_PATHS) == '1', 5.0)
    path_pub.publish(ros_testing.path_message(second, frame_id=''))
    assert h.spin_until(lambda: _value(h, diag.GUIDANCE_ACCEPTED_PATHS) == '2'
                        or _value(h, diag.GUIDANCE_REJECTED_PATHS) == '1', 5.0)
    in_force = second if _value(h, diag.GUIDANCE_ACCEPTED_PATHS) == '2' else first
    driver = Driver(h, in_force[0], in_force[1], SEED + 21)
    for _ in range(5):
        driver.barrier()


def test_path_of_100000_poses_is_accepted_without_stalling(harness):
    """A valid 100,000-pose path replaces the old one within seconds; odometry flows on."""
    h = harness
    path_pub = h.publisher(Path, 'waypoints', depth=1)
    first = hostile.valid_path(hostile.rng_for(SEED + 30), 3, min_length=60.0)
    path_pub.publish(ros_testing.path_message(first))
    assert h.spin_until(lambda: _value(h, diag.GUIDANCE_ACCEPTED_PATHS) == '1', 5.0)
    big = hostile.long_path(100_000, spacing=10.0, seed=SEED + 31)
    msg = ros_testing.path_message(big)
    # What rclpy alone needs to turn the 100,000 poses into Python objects, measured here
    # under the same machine load: the node cannot do better than this.
    # (A tenth of the path, times ten: the conversion is linear in the poses.)
    tenth = serialize_message(ros_testing.path_message(big[:len(big) // 10]))
    t0 = time.monotonic()
    deserialize_message(tenth, Path)
    conversion_s = 10.0 * (time.monotonic() - t0)
    t0 = time.monotonic()
    path_pub.publish(msg)
    publish_s = time.monotonic() - t0    # serialisation in this (the test's) thread
    assert h.spin_until(lambda: _value(h, diag.GUIDANCE_ACCEPTED_PATHS) == '2', 60.0), (
        h.status(DIAG))
    accepted_s = time.monotonic() - t0 - publish_s
    assert _value(h, diag.GUIDANCE_NUM_SEGMENTS) == str(len(big) - 1)
    # Odometry on the first segment of the big path at 20 Hz for 3.5 s (three 1 Hz
    # diagnostics / marker periods): all answered with its law. Node and driver share one
    # executor, so the longest single spin is the longest the node blocks (a stall).
    driver = Driver(h, big[0], big[1], SEED + 32)
    driver.stream.fraction = 0.2
    longest = 0.0
    next_send = t_end = time.monotonic()
    t_end += 3.5
    while time.monotonic() < t_end:
        if time.monotonic() >= next_send:
            driver.send(driver.stream.valid())
            next_send += 0.05
        t1 = time.monotonic()
        h.executor.spin_once(timeout_sec=0.005)
        longest = max(longest, time.monotonic() - t1)
    driver.barrier(timeout=10.0)
    _record('long_path', {'poses': len(big), 'publish_seconds': round(publish_s, 3),
                          'rclpy_conversion_seconds': round(conversion_s, 3),
                          'accept_seconds': round(accepted_s, 3),
                          'longest_callback_after_accept_s': round(longest, 4),
                          'odometry_answered': len(h.answers)})
    assert accepted_s < 2.0 * conversion_s + 3.0, (
        f'accepting 100,000 poses took the node {accepted_s:.1f} s (rclpy conversion '
        f'alone: {conversion_s:.1f} s)')
    assert longest < 0.25, (
        f'with a 100,000-pose path active the node blocks for {longest:.2f} s at a time '
        '(odometry waits meanwhile): it stalls')


# A future stamp (a day ahead) then normal stamps: stale after odom_timeout, then the
# normal stream again. Pure staleness logic, now a deterministic unit test:
# test/unit/test_staleness.py::test_a_future_stamp_locks_out_normal_odometry_only_until_stale


@pytest.mark.multiprocess
def test_hostile_paths_and_odometry_into_the_real_process(procs):
    """The guidance process under hostile paths and odometry: alive, counted, quiet log."""
    node = procs.add(hostile.spawn_node_process(
        'guidance_node', params={'lookahead_horizontal': LOOKAHEAD,
                                 'lookahead_vertical': LOOKAHEAD,
                                 'acceptance_radius': RADIUS, 'odom_timeout': 600.0,
                                 'law': 'los', 'command_filter_bandwidth': 0.0}))
    h = hostile.Harness(lambda ctx: rclpy.create_node('hostile_observer', context=ctx),
                        QuaternionStamped, 'desired_attitude')
    try:
        first = hostile.valid_path(hostile.rng_for(SEED + 50), 3, min_length=60.0)
        path_pub = h.publisher(Path, 'waypoints', depth=1)
        path_pub.publish(ros_testing.path_message(first))
        assert h.spin_until(lambda: _value(h, diag.GUIDANCE_ACCEPTED_PATHS) == '1',
                            10.0), procs.logs()
        driver = Driver(h, first[0], first[1], SEED + 51)
        driver.prime()
        driver.barrier()
        n_paths = hostile.sized(200, 2_000)
        for i, bad in enumerate(hostile.hostile_paths(SEED + 52, n_paths,
                                                      acceptance_radius=RADIUS)):
            _send_path(h, path_pub, hostile.path_message(bad), i + 1)
            if i % 20 == 19:
                driver.barrier()
        n_odom = hostile.sized(600, 3_000)
        rejected = 0
        kinds = [k for k in hostile.ODOM_KINDS if not k.startswith('stamp_')
                 and k != 'non_unit_quaternion']
        for i in range(n_odom):
            for sample in driver.stream.hostile(kinds[i % len(kinds)]):
                driver.send(sample)
                rejected += sample.expect == 'reject'
            if i % 6 == 5:
                driver.barrier()
        driver.barrier()
        _wait_counters(h, rejected_paths=n_paths, rejected_odometry=rejected,
                       callback_errors=0)
        assert node.poll() is None, procs.logs()
        log = ros_testing.read_log(node)
        path_lines = hostile.count_lines(log, 'rejected path')
        odom_lines = hostile.count_lines(log, 'rejected odometry')
        _record('real_process', {'paths': n_paths, 'odometry': n_odom, 'crashes': 0,
                                 'path_log_lines': path_lines, 'odom_log_lines': odom_lines})
        assert odom_lines >= 1 and path_lines >= 1
        assert odom_lines < n_odom / 20
        # Path log lines: see test_path_rejections_are_rate_limited_in_the_log.
    finally:
        h.close()
