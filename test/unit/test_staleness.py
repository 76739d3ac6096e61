"""
The guidance node's odometry staleness and stamp-order logic, on injected clocks.

``StalenessMonitor`` gets the node clock and the steady clock as integer nanoseconds, so
every case (a slow simulation, a frozen ``/clock``, a clock that jumps back, a publisher
that restarts its stamps) is a deterministic sequence of calls, no DDS, no waiting.
"""

from hypothesis import given
from hypothesis import strategies as st
import pytest

from quatlos_ros.ros.staleness import OdometryVerdict
from quatlos_ros.ros.staleness import StalenessMonitor

S = 1_000_000_000
TIMEOUT = S // 2          # odom_timeout 0.5 s
TICK = S // 10            # the node's check period


class Run:
    """A monitor driven like the node: odometry callbacks and a periodic check."""

    def __init__(self, now=10 * S, steady=1000 * S):
        self.now = now
        self.steady = steady
        self.monitor = StalenessMonitor(TIMEOUT, now, steady)

    def tick(self, node_dt=TICK, steady_dt=TICK):
        """Advance both clocks and run one check; return whether it just went stale."""
        self.now += node_dt
        self.steady += steady_dt
        return self.monitor.check(self.now, self.steady)

    def odometry(self, stamp=None):
        return self.monitor.on_odometry(self.now if stamp is None else stamp)


def test_fresh_odometry_is_not_stale_and_becomes_stale_after_the_timeout():
    run = Run()
    assert run.odometry() is OdometryVerdict.ACCEPTED
    assert not run.tick()                         # this check notices the arrival
    went_stale = [run.tick() for _ in range(5)]   # 0.5 s after the arrival: not beyond
    assert went_stale == [False] * 5 and not run.monitor.stale
    assert run.tick()                             # 0.6 s: beyond the timeout
    assert run.monitor.stale
    assert not run.tick()                         # reported once, not on every check


def test_no_odometry_at_all_is_stale_after_the_timeout_from_start():
    run = Run()
    assert [run.tick() for _ in range(6)] == [False] * 5 + [True]
    assert run.monitor.received == 0


def test_odometry_after_a_stale_period_resumes_the_output():
    run = Run()
    run.odometry()
    for _ in range(7):
        run.tick()
    assert run.monitor.stale
    assert run.odometry() is OdometryVerdict.RESUMED
    assert not run.monitor.stale
    assert run.odometry() is OdometryVerdict.ACCEPTED


def test_regular_odometry_never_goes_stale():
    run = Run()
    for _ in range(200):
        run.odometry()
        assert not run.tick()
    assert run.monitor.received == 200


def test_staleness_follows_the_node_clock_not_steady_time():
    """A slow simulation (real-time factor 0.25): 1 s of steady time is 0.25 s of sim time."""
    run = Run()
    run.odometry()
    run.tick()
    for _ in range(10):
        assert not run.tick(node_dt=TICK // 4, steady_dt=TICK)
    assert not run.monitor.stale
    assert run.tick(node_dt=S - 10 * TICK // 4)    # 1 s of node time since the odometry
    assert run.monitor.stale


def test_frozen_node_clock_is_stale_after_the_timeout_of_steady_time():
    """The simulator died and took /clock with it: the node clock stops, odometry too."""
    run = Run()
    run.odometry()
    run.tick()
    frozen = [run.tick(node_dt=0) for _ in range(6)]
    assert frozen == [False] * 5 + [True]          # 0.6 s steady > 0.5 s timeout
    run.now += TICK                                 # the simulator is back
    assert run.odometry() is OdometryVerdict.RESUMED


def test_a_node_clock_that_froze_just_after_the_last_odometry_is_stale_too():
    """/clock faster than odometry (e.g. 1 kHz vs 10 Hz): the last /clock is a bit later."""
    run = Run()
    run.odometry()
    run.tick()
    assert not run.tick(node_dt=TICK // 100)       # one more /clock, then nothing
    frozen = [run.tick(node_dt=0) for _ in range(6)]
    assert frozen == [False] * 5 + [True]


def test_a_node_clock_that_moves_a_little_is_not_frozen():
    run = Run()
    run.odometry()
    run.tick()
    assert [run.tick(node_dt=1, steady_dt=S) for _ in range(3)] == [False] * 3


def test_older_stamps_are_dropped_and_equal_stamps_pass():
    run = Run()
    assert run.odometry(5 * S) is OdometryVerdict.ACCEPTED
    assert run.odometry(4 * S) is OdometryVerdict.OUT_OF_ORDER
    assert run.odometry(5 * S) is OdometryVerdict.ACCEPTED
    assert run.odometry(5 * S - 1) is OdometryVerdict.OUT_OF_ORDER
    assert (run.monitor.out_of_order, run.monitor.received) == (2, 2)


def test_dropped_odometry_does_not_count_as_fresh():
    run = Run()
    run.odometry(100 * S)
    run.tick()
    for _ in range(6):
        assert run.odometry(1 * S) is OdometryVerdict.OUT_OF_ORDER
        went_stale = run.tick()
    assert went_stale and run.monitor.stale


def test_a_restarted_publisher_is_accepted_after_the_timeout():
    """Stamps restart from a lower value after a gap: accepted once odometry went stale."""
    run = Run()
    run.odometry(100 * S)
    run.tick()
    assert run.odometry(1 * S) is OdometryVerdict.OUT_OF_ORDER    # no gap yet: refused
    for _ in range(6):
        run.tick()
    assert run.monitor.stale
    assert run.odometry(1 * S) is OdometryVerdict.RESUMED


def test_a_future_stamp_locks_out_normal_odometry_only_until_stale():
    """One stamp a day ahead: the normal stream is dropped, then taken again after stale."""
    run = Run()
    run.odometry(10 * S)
    run.tick()
    assert run.odometry(86_400 * S) is OdometryVerdict.ACCEPTED
    verdicts = []
    for k in range(1, 20):
        verdicts.append(run.odometry(10 * S + k * TICK))
        run.tick()
        if verdicts[-1] is not OdometryVerdict.OUT_OF_ORDER:
            break
    assert verdicts[-1] is OdometryVerdict.RESUMED
    assert set(verdicts[:-1]) == {OdometryVerdict.OUT_OF_ORDER}
    # Within about the timeout plus one check of the last accepted arrival.
    assert len(verdicts) - 1 <= TIMEOUT // TICK + 2


def test_the_node_clock_jumping_back_forgets_the_stamp_order():
    """A simulation restart or a bag loop: the clock and the stamps start again lower."""
    run = Run(now=500 * S)
    run.odometry(500 * S)
    run.tick()
    run.now = 3 * S
    assert not run.tick(node_dt=0)
    assert not run.monitor.stale
    assert run.odometry(3 * S) is OdometryVerdict.ACCEPTED
    assert run.monitor.age_ns(run.now) == 0


def test_after_the_clock_jumped_back_the_timeout_counts_from_the_jump():
    run = Run(now=500 * S)
    run.odometry()
    run.tick()
    run.now = 3 * S
    run.tick(node_dt=0)
    assert [run.tick() for _ in range(6)] == [False] * 5 + [True]


def test_reset_forgets_the_stamp_order():
    run = Run()
    run.odometry(100 * S)
    run.monitor.reset()
    assert run.odometry(1 * S) is OdometryVerdict.ACCEPTED


def test_age_is_node_time_since_the_check_that_saw_the_last_odometry():
    run = Run()
    run.odometry()
    run.tick()
    arrival = run.now
    run.tick(node_dt=3 * TICK)
    assert run.monitor.age_ns(run.now) == run.now - arrival == 3 * TICK


def test_a_changed_timeout_applies_at_the_next_check():
    run = Run()
    run.odometry()
    run.tick()
    run.tick(node_dt=3 * TICK)
    assert not run.monitor.stale
    run.monitor.timeout_ns = 2 * TICK
    assert run.tick(node_dt=0, steady_dt=0)


@given(st.lists(st.tuples(st.booleans(), st.sampled_from([0, 1, TICK, 3 * TICK]),
                          st.integers(0, 3 * TICK)), max_size=80))
def test_stale_exactly_when_the_last_arrival_is_older_than_the_timeout(steps):
    """Property: on a monotonic node clock, stale == (age > timeout or clock frozen)."""
    run = Run()
    arrival = run.now
    moved = run.steady            # steady time of the last clock movement or arrival
    noticed = True
    for send, node_dt, steady_dt in steps:
        if send:
            run.odometry()
            noticed = False
        elif run.monitor.stale:
            continue
        run.tick(node_dt, steady_dt)
        if node_dt or not noticed:
            moved = run.steady
        if not noticed:
            arrival, noticed = run.now, True
            assert not run.monitor.stale
            continue
        frozen = run.steady - moved > TIMEOUT
        assert run.monitor.stale == (run.now - arrival > TIMEOUT or frozen)


@pytest.mark.parametrize('stamp', [-S, 0, 1, S, 2 ** 62])
def test_the_first_stamp_is_always_accepted(stamp):
    assert Run().odometry(stamp) is OdometryVerdict.ACCEPTED


def _reset(run):
    run.monitor.reset()


def _went_stale(run):
    for _ in range(6):
        run.tick()
    assert run.monitor.stale


def _clock_jumped_back(run):
    run.now = 3 * S
    run.tick(node_dt=0)


@pytest.mark.parametrize('forget', [_reset, _went_stale, _clock_jumped_back])
@pytest.mark.parametrize('stamp', [-S, 0])
def test_once_the_order_is_forgotten_any_stamp_passes_even_the_earliest(forget, stamp):
    run = Run(now=500 * S)
    run.odometry(500 * S)
    run.tick()
    forget(run)
    assert run.odometry(stamp) is not OdometryVerdict.OUT_OF_ORDER
    assert run.odometry(stamp - 1) is OdometryVerdict.OUT_OF_ORDER     # the order again


def test_a_node_clock_that_never_moved_since_the_start_is_stale_after_the_timeout():
    """No /clock yet (the simulator never started): the steady clock decides, from start."""
    run = Run()
    assert [run.tick(node_dt=0) for _ in range(6)] == [False] * 5 + [True]
