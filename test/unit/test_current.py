"""Tests of a current changing in time (quatlos_ros.sim.current, MATH.md §7.2)."""

import math

from hypothesis import given, strategies as st
import numpy as np
import pytest

from quatlos_ros.guidance import quaternion
from quatlos_ros.sim import AUVSimulator, run_mission, RunSettings, vehicle, VehicleSetup
from quatlos_ros.sim.current import checked_breakpoints, CurrentSchedule

BREAKPOINTS = ((10.0, 0.0, 0.2, 0.0), (20.0, 0.4, 0.2, 0.1))


def test_the_schedule_is_linear_between_breakpoints_and_held_after_the_last():
    s = CurrentSchedule((0.2, 0.0, 0.0), BREAKPOINTS)
    assert not s.constant
    assert s.at(0.0) == (0.2, 0.0, 0.0)
    assert s.at(5.0) == pytest.approx((0.1, 0.1, 0.0))
    assert s.at(10.0) == pytest.approx((0.0, 0.2, 0.0))
    assert s.at(15.0) == pytest.approx((0.2, 0.2, 0.05))
    assert s.at(20.0) == s.at(1e6) == (0.4, 0.2, 0.1)
    assert CurrentSchedule((0.2, 0.0, 0.0)).constant


@given(st.floats(-10.0, 30.0))
def test_the_schedule_matches_numpy_interpolation(t):
    """Also before t = 0, where both hold the first current."""
    s = CurrentSchedule((0.2, 0.0, 0.0), BREAKPOINTS)
    times = [0.0, 10.0, 20.0]
    rows = [(0.2, 0.0, 0.0)] + [row[1:] for row in BREAKPOINTS]
    expected = [np.interp(t, times, [row[i] for row in rows]) for i in range(3)]
    np.testing.assert_allclose(s.at(t), expected, rtol=0.0, atol=1e-15)


@pytest.mark.parametrize('rows, match', [
    ((), 'at least one row'),
    (((0.0, 0.1, 0.0, 0.0),), 'strictly increasing'),
    (((5.0, 0.1, 0.0, 0.0), (4.0, 0.1, 0.0, 0.0)), 'strictly increasing'),
    (((5.0, 0.1, math.inf, 0.0),), '4 finite numbers'),
    (((5.0, 0.1),), '4 finite numbers'),
    ('fast', 'rows of'),
])
def test_invalid_breakpoints_are_refused_with_the_reason(rows, match):
    with pytest.raises(ValueError, match=match):
        checked_breakpoints(rows)


def test_the_reason_names_the_setting_the_row_and_the_times_and_any_positive_start_is_fine():
    with pytest.raises(ValueError) as refused:
        checked_breakpoints(((5.0, 0.1, 0.0, 0.0), (4.0, 0.1, 0.0, 0.0)))
    assert str(refused.value) == ('current_schedule[1]: times must be > 0 s and strictly '
                                  'increasing, got t = 4.0 s after 5.0 s')
    assert checked_breakpoints([[0.5, 0, 0, 0]]) == ((0.5, 0.0, 0.0, 0.0),)


def test_a_schedule_that_holds_the_current_flies_as_the_constant_current_bitwise():
    c = (0.1, -0.3, 0.05)
    q = quaternion.from_yaw_pitch(0.5, 0.1)
    constant = AUVSimulator(current_ned=c, initial_state=vehicle.initial_state(u=1.5))
    held = AUVSimulator(current_ned=c, current_schedule=((4.0,) + c,),
                        initial_state=vehicle.initial_state(u=1.5))
    for sim in (constant, held):
        sim.set_command(q, 1.5)
        sim.advance(10.0)
    assert held.state_tuple == constant.state_tuple
    assert held.current == c


def test_a_current_that_sets_in_moves_the_vehicle_only_from_then_on():
    """Still water until 5 s (bitwise), then 0.5 m/s east within 1 s: the vehicle drifts."""
    still = AUVSimulator(initial_state=vehicle.initial_state(u=1.5))
    onset = AUVSimulator(current_schedule=((5.0, 0.0, 0.0, 0.0), (6.0, 0.0, 0.5, 0.0)),
                         initial_state=vehicle.initial_state(u=1.5))
    for sim in (still, onset):
        sim.set_command(quaternion.IDENTITY, 1.5)
        sim.advance(5.0)
    assert onset.state_tuple == still.state_tuple
    assert onset.current == (0.0, 0.0, 0.0)
    for sim in (still, onset):
        sim.advance(10.0)
    assert onset.current == (0.0, 0.5, 0.0)
    assert onset.position[1] - still.position[1] > 2.0


def test_a_mission_sees_the_current_in_force_through_the_water_relative_velocity():
    """A cross current ramped in settles plain LOS where the constant one does (8.17)."""
    line = [(0.0, 0.0, 10.0), (800.0, 0.0, 10.0)]
    run = RunSettings(velocity_feedback='water', max_duration=250.0, stop_on_complete=False)
    ramped = run_mission(line, vehicle=VehicleSetup(
        current_schedule=((30.0, 0.0, 0.4, 0.0),)), run=run)
    constant = run_mission(line, vehicle=VehicleSetup(current_ned=(0.0, 0.4, 0.0)), run=run)
    late = ramped.t > 200.0
    assert np.mean(ramped.cross_track_error[late]) == pytest.approx(
        np.mean(constant.cross_track_error[late]), rel=1e-3)
    assert np.mean(ramped.cross_track_error[late]) > 1.0
    assert ramped.settings['current_schedule'] == ((30.0, 0.0, 0.4, 0.0),)
