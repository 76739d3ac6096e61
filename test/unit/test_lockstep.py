"""
The simulator's lockstep handshake and its step clock, on injected clocks (no DDS).

``Lockstep`` is driven here exactly as ``simulator_node`` drives it: ``published`` after
every odometry, ``answer`` for every valid ``desired_attitude``, ``timeout`` when the
answer timer fires, ``rearm`` on ``sim/reset``. A small loop plays the node (it advances
and republishes as told), so holding, answering, dropping, timing out and re-arming are
checked step by step with exact stamps.
"""

from fractions import Fraction

from hypothesis import given
from hypothesis import strategies as st
import pytest

from quatlos_ros.ros.lockstep import Action
from quatlos_ros.ros.lockstep import Lockstep
from quatlos_ros.ros.step_clock import StepClock

MS = 1_000_000
S = 1_000_000_000
TIMEOUT = 250 * MS
PERIOD = S // 10          # odometry period: physics 50 Hz, 5 steps per odometry


class Simulator:
    """The node's side of the handshake: stamps, advancing, the last command."""

    def __init__(self, timeout=TIMEOUT):
        self.steady = 7 * S
        self.clock = StepClock(0.0, 50.0)
        self.lockstep = Lockstep(timeout)
        self.published = []          # odometry stamps, in publication order
        self.command = None
        self.publish()

    def publish(self):
        self.published.append(self.clock.now_ns)
        self.lockstep.published(self.clock.now_ns, self.steady)

    def act(self, action):
        if action in (Action.ADVANCE, Action.ADVANCE_ON_TIMEOUT):
            self.clock.advance(5)
            self.publish()
        elif action is Action.REPUBLISH:
            self.publish()
        return action

    def answer(self, stamp_ns, command='q'):
        action = self.lockstep.answer(stamp_ns)
        if action is Action.ADVANCE:
            self.command = command
        return self.act(action)

    def wait(self, dt):
        """Let ``dt`` ns of steady time pass, then fire the answer timer."""
        self.steady += dt
        return self.act(self.lockstep.timeout(self.steady))


def test_holds_before_the_first_answer_republishing_the_same_stamp():
    sim = Simulator()
    assert sim.lockstep.holding
    actions = [sim.wait(TIMEOUT) for _ in range(4)]
    assert actions == [Action.REPUBLISH] * 4
    assert sim.published == [0] * 5
    assert sim.lockstep.holding and sim.command is None


def test_the_answer_for_the_awaited_stamp_advances_one_odometry_period():
    sim = Simulator()
    for k in range(30):
        assert sim.lockstep.awaiting_ns == k * PERIOD
        assert sim.answer(k * PERIOD) is Action.ADVANCE
    assert sim.published == [k * PERIOD for k in range(31)]
    assert not sim.lockstep.holding


def test_answers_with_other_stamps_are_dropped_and_nothing_moves():
    sim = Simulator()
    for stamp in (PERIOD, 12345, -1, 2 ** 63):
        assert sim.answer(stamp) is Action.DROP
    assert sim.published == [0] and sim.lockstep.holding and sim.command is None
    assert sim.answer(0) is Action.ADVANCE


def test_a_second_answer_for_the_same_stamp_is_dropped():
    sim = Simulator()
    sim.answer(0)
    assert sim.answer(0) is Action.DROP
    assert sim.published == [0, PERIOD]


def test_after_the_first_answer_a_timeout_advances_with_the_last_command():
    sim = Simulator()
    sim.answer(0, command='q0')
    actions = [sim.wait(TIMEOUT) for _ in range(5)]
    assert actions == [Action.ADVANCE_ON_TIMEOUT] * 5
    assert sim.published == [k * PERIOD for k in range(7)]
    assert sim.command == 'q0'
    assert sim.answer(6 * PERIOD) is Action.ADVANCE      # a late guidance catches up


def test_a_timer_that_fires_before_the_deadline_does_nothing():
    sim = Simulator()
    assert sim.wait(TIMEOUT - 1) is Action.WAIT
    assert sim.wait(1) is Action.REPUBLISH
    sim.answer(0)
    assert sim.wait(TIMEOUT // 2) is Action.WAIT
    assert sim.published == [0, 0, PERIOD]


def test_the_deadline_counts_from_the_latest_publication():
    sim = Simulator()
    sim.answer(0)                       # published PERIOD at steady t
    sim.steady += TIMEOUT - 1
    sim.answer(PERIOD)                  # published 2 * PERIOD just before the old deadline
    assert sim.wait(2) is Action.WAIT
    assert sim.wait(TIMEOUT) is Action.ADVANCE_ON_TIMEOUT


def test_rearm_holds_again_until_the_next_answer():
    sim = Simulator()
    sim.answer(0)
    sim.lockstep.rearm()
    sim.publish()                       # sim/reset republishes the state at once
    assert sim.lockstep.holding
    assert sim.wait(TIMEOUT) is Action.REPUBLISH
    assert sim.answer(PERIOD) is Action.ADVANCE
    assert sim.wait(TIMEOUT) is Action.ADVANCE_ON_TIMEOUT


def test_a_changed_timeout_applies_from_the_next_publication():
    sim = Simulator()
    sim.lockstep.timeout_ns = S
    sim.publish()
    assert sim.wait(TIMEOUT) is Action.WAIT
    assert sim.wait(S - TIMEOUT) is Action.REPUBLISH


def test_nothing_is_awaited_before_the_first_publication():
    lockstep = Lockstep(TIMEOUT)
    assert lockstep.answer(0) is Action.DROP
    assert lockstep.timeout(10 * S) is Action.WAIT


@given(st.lists(st.one_of(st.tuples(st.just('answer'), st.integers(-1, 4)),
                          st.tuples(st.just('wait'), st.integers(0, 2 * TIMEOUT))),
                max_size=60))
def test_stamps_never_go_back_and_advance_only_by_whole_periods(events):
    """Property: whatever the guidance does, odometry stamps are a staircase of periods."""
    sim = Simulator()
    for kind, value in events:
        if kind == 'answer':
            sim.answer(sim.published[-1] + value * PERIOD if value >= 0 else 7)
        else:
            sim.wait(value)
    steps = [b - a for a, b in zip(sim.published, sim.published[1:])]
    assert set(steps) <= {0, PERIOD}
    # Held (no answer yet): the vehicle never moved.
    if sim.lockstep.holding:
        assert set(sim.published) == {0}


# ----------------------------------------------------------------------- step clock

def test_step_clock_starts_at_start_time_and_counts_exact_periods():
    clock = StepClock(100.0, 50.0)
    assert clock.now_ns == clock.start_ns == 100 * S
    stamps = [clock.advance(2) for _ in range(50)]
    assert all(b - a == S // 25 for a, b in zip(stamps, stamps[1:]))
    assert clock.steps == 100 and clock.now_ns == 102 * S


@pytest.mark.parametrize('rate', [30.0, 7.0, 333.0, 1000.0, 60.0])
def test_step_clock_is_exact_for_rates_that_do_not_divide_a_second(rate):
    clock = StepClock(0.0, rate)
    n = int(rate)
    assert clock.time_ns(n) == S                       # one second after rate steps
    assert clock.time_ns(3600 * n) == 3600 * S         # one hour: no drift at all
    stamps = [clock.time_ns(k) for k in range(3 * n)]
    assert all(0 <= b - a - S // n <= 1 for a, b in zip(stamps, stamps[1:]))


def test_step_clock_does_not_drift_where_float_arithmetic_does():
    """10^13 + 1 steps at 30 Hz (about 10,500 years): the float product is microseconds off."""
    steps = 10 ** 13 + 1
    exact = round(Fraction(steps * S, 30))
    assert int(round(steps * 1e9 / 30.0)) != exact
    assert StepClock(0.0, 30.0).time_ns(steps) == exact


def test_step_clock_reads_start_time_and_rate_as_the_decimals_they_print_as():
    assert StepClock(0.1, 50.0).start_ns == 100 * MS
    assert StepClock(1e9, 50.0).start_ns == 10 ** 18
    assert StepClock(0.0, 33.3).time_ns(333) == 10 * S


@given(st.integers(0, 10 ** 15), st.sampled_from([1.0, 10.0, 30.0, 50.0, 64.0, 100.0, 33.3]))
def test_step_clock_is_the_rounded_exact_time(steps, rate):
    clock = StepClock(2.5, rate)
    exact = Fraction(5, 2) * S + steps * S / Fraction(repr(rate))
    assert abs(clock.time_ns(steps) - exact) <= Fraction(1, 2)


@pytest.mark.parametrize('start, rate', [(-1.0, 50.0), (0.0, 0.0), (0.0, -5.0)])
def test_step_clock_refuses_a_negative_start_or_a_non_positive_rate(start, rate):
    with pytest.raises(ValueError):
        StepClock(start, rate)


def test_the_states_are_plain_booleans_and_nothing_is_awaited_after_an_answer():
    lockstep = Lockstep(TIMEOUT)
    assert lockstep.holding is True and lockstep.awaiting_ns is None
    lockstep.published(5 * S, 7 * S)
    assert lockstep.awaiting_ns == 5 * S
    assert lockstep.answer(5 * S) is Action.ADVANCE
    assert lockstep.holding is False and lockstep.awaiting_ns is None
    # Answered, nothing published since: the timer has no deadline to act on, however late.
    assert lockstep.timeout(7 * S + 100 * TIMEOUT) is Action.WAIT
    lockstep.rearm()
    assert lockstep.holding is True


def test_step_clock_advances_one_step_by_default():
    clock = StepClock(0.0, 50.0)
    assert clock.advance() == 20_000_000 and clock.steps == 1


def test_step_clock_names_both_values_when_it_refuses_them():
    with pytest.raises(ValueError, match=r'start_time >= 0 s and physics_rate > 0 Hz; '
                                         r'got -1.0, 50.0'):
        StepClock(-1.0, 50.0)
