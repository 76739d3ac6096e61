"""Tests of the vectorised fleet: run_missions(backend='vectorized') against 'serial'."""

from dataclasses import replace
import math
import time
import warnings

from hypothesis import example, given, settings, strategies as st
import numpy as np
import pytest

from quatlos_ros.guidance import GuidanceConfig, quaternion
from quatlos_ros.sim import MissionSpec, run_missions, RunSettings, vehicle, VehicleSetup
from quatlos_ros.sim.autopilot import Autopilot, AutopilotGains
from quatlos_ros.sim.fleet import _Fleet, run_fleet, vectorised_guidance

L_PATH = [[0.0, 0.0, 0.0], [30.0, 0.0, 4.0], [30.0, 25.0, 4.0]]
WEST = [[0.0, 0.0, 0.0], [-40.0, 1.0, 2.0]]          # heading about pi: the yaw wraps
DIVE = [[0.0, 0.0, 0.0], [20.0, 0.0, 30.0]]          # steeper than the pitch limits
#: The mixed fleet's results must equal serial's to this (m, rad, N): the brief's 1e-6 m.
TOLERANCE = 1e-6


def _g(**settings) -> GuidanceConfig:
    """Return the settings on sharp corners unless they say otherwise (the fleet's tiers)."""
    return GuidanceConfig(**{'turn_radius': 0.0, **settings})


def _mission(waypoints, duration, guidance=None, setup=None, **run) -> MissionSpec:
    return MissionSpec(waypoints, guidance=guidance or _g(),
                       vehicle=setup or VehicleSetup(),
                       run=RunSettings(max_duration=duration, **run))


def _mixed():
    """Return a fleet of every kind: laws, lookaheads, fillets, currents, plants, rules."""
    mss = vehicle.mss_remus100()
    quick = vehicle.remus100(thrust_time_constant=0.0, fin_rate=math.inf)
    low_bound = vehicle.remus100(max_pitch=0.3)
    return [
        _mission(L_PATH, 30.0),
        _mission(L_PATH, 22.0, _g(lookahead_horizontal=5.0, compensate_sideslip=False),
                 VehicleSetup(current_ned=(0.1, 0.25, 0.0))),
        _mission(L_PATH, 35.0, _g(law='ilos'),
                 VehicleSetup(current_ned=(0.0, 0.3, 0.0)), velocity_feedback='water'),
        _mission(L_PATH, 26.0, _g(law='alos', turn_radius=8.0),
                 VehicleSetup(current_ned=(0.0, 0.2, 0.0),
                              current_schedule=((10.0, 0.2, 0.0, 0.0),)),
                 velocity_feedback='water'),
        _mission(L_PATH[:2], 40.0, _g(command_filter_bandwidth=1.0,
                                      lookahead_horizontal_decay=0.02)),
        _mission(L_PATH[:2], 40.0, _g(end_behavior='stop'),
                 stop_on_complete=False, velocity_feedback='none'),
        _mission(L_PATH[:2], 40.0, _g(end_behavior='extrapolate'),
                 stop_on_complete=False),
        _mission(WEST, 30.0, _g(mode='horizontal', representation='euler')),
        _mission(DIVE, 25.0, setup=VehicleSetup(
            gains=AutopilotGains(restoring_compensation=False, rate_feedforward=False,
                                 max_pitch_command=0.2)), surge_speed=1.2),
        _mission(DIVE, 20.0, setup=VehicleSetup(params=low_bound)),
        _mission(L_PATH, 24.0, setup=VehicleSetup(params=mss, current_ned=(0.0, 0.1, 0.0))),
        _mission(L_PATH, 18.0, _g(law='ilos'), VehicleSetup(params=mss)),
        _mission(L_PATH[:2], 15.0, setup=VehicleSetup(params=quick, physics_rate=20.0),
                 guidance_rate=5.0),
        _mission(L_PATH, 20.0, _g(start_from_current_position=True),
                 VehicleSetup(initial_state=(-8.0, 6.0, 1.0, 0.0, 0.3, 1.5, 0, 0, 0, 0))),
        _mission(L_PATH, 20.0, _g(select_segment_by_projection=False),
                 VehicleSetup(initial_state=(20.0, 20.0, 4.0, 0.0, 0.0, 1.5, 0, 0, 0, 0))),
    ]


def _assert_same(result, expected):
    """Assert ``result`` is ``expected`` to rounding: every signal, every field."""
    assert result.spec == expected.spec
    np.testing.assert_array_equal(result.t, expected.t)
    for name in ('position', 'attitude', 'velocity', 'desired_attitude', 'tau',
                 'cross_track_error', 'vertical_track_error', 'along_track_error',
                 'los_point', 'distance_to_go', 'drift_estimate'):
        np.testing.assert_allclose(getattr(result, name), getattr(expected, name),
                                   rtol=0.0, atol=TOLERANCE, err_msg=name)
    np.testing.assert_array_equal(result.active_segment, expected.active_segment)
    np.testing.assert_array_equal(result.waypoints, expected.waypoints)
    np.testing.assert_array_equal(result.flown_path, expected.flown_path)
    assert (result.completed, result.completion_time, result.duration) == (
        expected.completed, expected.completion_time, expected.duration)
    assert result.pitch_limit_count == expected.pitch_limit_count
    assert result.settings == expected.settings
    assert result.warnings == expected.warnings
    assert result.convergence_threshold == expected.convergence_threshold
    assert result.wall_time > 0.0


def test_a_mixed_fleet_flies_as_the_serial_runner_flies_each_mission():
    specs = _mixed()
    serial, fleet = run_missions(specs), run_missions(specs, backend='vectorized')
    assert len(fleet) == len(specs)
    for result, expected in zip(fleet, serial):
        _assert_same(result, expected)
    # the fleet exercises what it is meant to
    assert {r.completed for r in serial} == {True, False}
    assert len({len(r.t) for r in serial}) >= 8                 # different lengths
    assert serial[9].pitch_limit_count > 0                      # the pitch bound
    assert np.abs(serial[7].attitude[:, 3]).max() > 0.99        # heading about pi
    assert serial[5].completed and serial[5].duration == 40.0   # flown on after 'stop'
    assert abs(serial[6].along_track_error[-1]) > 30.0          # extrapolated
    assert np.abs(serial[2].drift_estimate).max() > 0.0         # ILOS integrated
    assert len(serial[13].waypoints) == 4                       # the position prepended
    assert serial[14].active_segment[0] == 0                  # not the nearer segment 1


def test_missions_of_different_lengths_finish_independently():
    long = _mission(L_PATH, 30.0)
    specs = [_mission(L_PATH, 5.0), long, _mission(L_PATH, 12.0),
             _mission(L_PATH[:2], 60.0)]
    fleet = run_missions(specs, backend='vectorized')
    assert [r.duration for r in fleet[:3]] == [5.0, 30.0, 12.0]
    assert [len(r.t) for r in fleet[:3]] == [51, 301, 121]
    assert fleet[3].completed and fleet[3].duration == fleet[3].completion_time < 60.0
    # the others' ends leave the one still flying as it flies alone
    for result, expected in zip(fleet, run_missions(specs)):
        _assert_same(result, expected)


def test_a_one_mission_fleet_equals_the_serial_flight():
    spec = _mission(L_PATH, 25.0, setup=VehicleSetup(current_ned=(0.0, 0.2, 0.0)))
    _assert_same(run_fleet([spec])[0], run_missions([spec])[0])


def test_restoring_compensation_of_one_vehicle_holds_beside_one_without_it():
    # one group (the same plant and rates), the compensated vehicle first: the group's
    # restoring term must not take the last vehicle's setting for all
    bare = VehicleSetup(gains=AutopilotGains(restoring_compensation=False))
    specs = [_mission(DIVE, 8.0), _mission(DIVE, 8.0, setup=bare)]
    serial = run_missions(specs)
    assert not np.allclose(serial[0].tau, serial[1].tau)        # the setting matters
    for result, expected in zip(run_missions(specs, backend='vectorized'), serial):
        _assert_same(result, expected)


def test_slowing_below_the_schedule_speed_on_reverse_thrust_flies_as_serial():
    # from 2.5 m/s to 0.2 m/s: the thrust clipped at full reverse, then the fin gains held
    # at the minimum schedule speed; beside a start on the nearer segment 1 (projection)
    fast = (0.0, 0.0, 0.0, 0.0, 0.0, 2.5, 0.0, 0.0, 0.0, 0.0)
    near_corner = (30.0, 12.0, 4.0, 0.0, 1.5, 1.5, 0.0, 0.0, 0.0, 0.0)
    specs = [_mission(L_PATH[:2], 15.0, setup=VehicleSetup(initial_state=fast),
                      surge_speed=0.2),
             _mission(L_PATH, 10.0, setup=VehicleSetup(initial_state=near_corner)),
             _mission(L_PATH, 10.0, _g(law='ilos'), VehicleSetup(current_ned=(0.0, 0.3, 0.0)))]
    serial = run_missions(specs)
    reverse = vehicle.remus100().max_reverse_thrust                # thrust lags its command
    assert serial[0].tau[:, 0].min() == pytest.approx(-reverse, abs=1e-3)
    assert serial[0].velocity[:, 0].min() < 0.3
    assert serial[1].active_segment[0] == 1
    for result, expected in zip(run_missions(specs, backend='vectorized'), serial):
        _assert_same(result, expected)


def test_a_group_all_on_schedules_from_still_water_feels_the_current():
    setup = VehicleSetup(current_schedule=((4.0, 0.0, 0.4, 0.0),))
    spec = _mission(L_PATH, 12.0, setup=setup)
    expected = run_missions([spec])[0]
    assert np.ptp(expected.position[:, 1]) > 0.0
    started = time.perf_counter()
    result = run_fleet([spec])[0]
    assert result.wall_time <= time.perf_counter() - started
    _assert_same(result, expected)


def test_a_plant_without_a_rudder_flies_as_serial_with_no_rudder_command():
    no_rudder = vehicle.remus100(N_uudr=0.0)
    spec = _mission(DIVE, 6.0, setup=VehicleSetup(params=no_rudder))
    expected = run_missions([spec])[0]
    assert np.all(expected.tau[:, 1] == 0.0)
    _assert_same(run_missions([spec], backend='vectorized')[0], expected)


def test_a_centre_of_gravity_ahead_of_the_buoyancy_is_compensated_as_serial():
    # x_g != x_b: a restoring pitch moment at level trim too (the bgx term)
    spec = _mission(DIVE, 6.0, setup=VehicleSetup(params=vehicle.remus100(x_g=0.02)))
    _assert_same(run_missions([spec], backend='vectorized')[0], run_missions([spec])[0])


def test_a_four_segment_path_with_a_vertical_leg_is_flown_to_its_end_as_serial():
    path = [[0.0, 0.0, 0.0], [20.0, 0.0, 2.0], [20.0, 0.0, 8.0], [20.0, 20.0, 8.0],
            [40.0, 20.0, 8.0]]
    specs = [_mission(path, 80.0), _mission(path, 80.0, stop_on_complete=False),
             _mission(path, 80.0, _g(end_behavior='stop'), stop_on_complete=False)]
    assert all(vectorised_guidance(spec) for spec in specs)
    serial = run_missions(specs)
    assert all(r.completed and set(r.active_segment) == {0, 1, 2, 3} for r in serial)
    assert serial[0].duration < serial[1].duration == 80.0
    for result, expected in zip(run_missions(specs, backend='vectorized'), serial):
        _assert_same(result, expected)


def test_a_mission_ending_at_its_first_update_leaves_the_others_as_serial():
    specs = [_mission(L_PATH, 0.05), _mission(L_PATH, 3.0)]
    serial = run_missions(specs)
    assert len(serial[0].t) == 1
    for result, expected in zip(run_missions(specs, backend='vectorized'), serial):
        _assert_same(result, expected)


def test_an_empty_list_gives_no_results():
    assert run_missions([], backend='vectorized') == []
    assert run_fleet(()) == []


def test_invalid_inputs_are_refused_with_a_reason():
    spec = _mission(L_PATH, 5.0)
    with pytest.raises(ValueError, match=r'specs\[1\] must be a MissionSpec, got dict'):
        run_missions([spec, {}], backend='vectorized')
    with pytest.raises(ValueError, match=r'specs\[0\] must be a MissionSpec, got list'):
        run_fleet([L_PATH])
    with pytest.raises(ValueError, match="workers applies to backend='processes' only"):
        run_missions([spec], backend='vectorized', workers=2)


@pytest.mark.parametrize('change', [
    {'law': 'ilos'}, {'law': 'alos'}, {'mode': 'horizontal'}, {'mode': 'vertical'},
    {'representation': 'euler'}, {'command_filter_bandwidth': 0.5}, {'turn_radius': 5.0},
    {'lookahead_horizontal_decay': 0.01}, {'lookahead_vertical_decay': 0.01}])
def test_guidance_beyond_plain_los_runs_per_vehicle(change):
    spec = _mission(L_PATH, 5.0)
    assert vectorised_guidance(spec)
    assert not vectorised_guidance(replace(spec, guidance=replace(spec.guidance, **change)))


def test_the_fleet_vectorises_the_guidance_of_exactly_the_missions_named_vectorisable():
    # one group: plain LOS vectorised beside the per-vehicle tier (ILOS, fillets, water)
    specs = [_mission(L_PATH, 5.0), _mission(L_PATH, 5.0, _g(law='ilos')),
             _mission(L_PATH, 5.0, velocity_feedback='none'),
             _mission(L_PATH, 5.0, _g(turn_radius=5.0)),
             _mission(L_PATH, 5.0, velocity_feedback='water')]
    fleet = _Fleet(specs)
    assert fleet.vector.tolist() == [vectorised_guidance(spec) for spec in specs]
    assert fleet.vector_columns.tolist() == [0, 2]
    assert fleet.scalar_columns.tolist() == [1, 3, 4]


@pytest.mark.parametrize('feedback, vectorised',
                         [('ground', True), ('none', True), ('water', False)])
def test_water_relative_feedback_runs_per_vehicle(feedback, vectorised):
    spec = _mission(L_PATH, 5.0, velocity_feedback=feedback)
    assert vectorised_guidance(spec) is vectorised


def _number(low: float, high: float):
    # No subnormal-small values: the scalar strip integral divides by r^2 (underflow).
    return st.floats(low, high).map(lambda x: 0.0 if abs(x) < 1e-9 else x)


_angle = _number(-1.2, 1.2)
_rate = _number(-0.6, 0.6)
_PLANTS = {name: vehicle.plant(name) for name in ('remus100', 'mss_remus100')}


#: A vehicle state (x, y, z, theta, psi, u, v, w, q, r), actuator positions, a current.
_STATE = st.tuples(_number(-50, 50), _number(-50, 50), _number(0, 30), _angle,
                   _number(-3.2, 3.2), _number(-0.5, 2.5), _number(-0.5, 0.5),
                   _number(-0.5, 0.5), _rate, _rate)
_ACTUATORS = st.tuples(_number(-5, 10), _number(-0.3, 0.3), _number(-0.3, 0.3))
_CURRENT = st.tuples(_number(-0.5, 0.5), _number(-0.5, 0.5), _number(-0.2, 0.2))


@settings(max_examples=40, deadline=None)
@given(state=_STATE, actuators=_ACTUATORS, current=_CURRENT,
       plant=st.sampled_from(sorted(_PLANTS)))
def test_the_batch_model_is_the_scalar_model_column_by_column(
        state, actuators, current, plant):
    scalar, batch = vehicle.model(_PLANTS[plant]), vehicle.BatchModel(_PLANTS[plant])
    # two columns: the drawn one and a mirrored one (another sign of every velocity)
    mirrored = state[:5] + tuple(-v for v in state[5:])
    s = np.array([state, mirrored]).T
    a = np.array([actuators, actuators]).T
    c = np.array([current, (0.0, 0.0, 0.0)]).T
    got = batch.derivative(s, a, c)
    expected = [scalar.derivative(*state[3:], *actuators, *current),
                scalar.derivative(*mirrored[3:], *actuators, 0.0, 0.0, 0.0)]
    np.testing.assert_allclose(got.T, expected, rtol=1e-12, atol=1e-12)
    still = batch.derivative(s[:, 1:], a[:, 1:])
    np.testing.assert_allclose(still[:, 0], expected[1], rtol=1e-12, atol=1e-12)


def _scalar_rk4(scalar, state, a0, a_mid, a1, current, h):
    """RK4 of the scalar model's derivative over given actuator positions (the oracle)."""
    def f(x, a):
        return np.array(scalar.derivative(*x[3:], *a, *current))
    x = np.array(state, dtype=float)
    k1 = f(x, a0)
    k2 = f(x + 0.5 * h * k1, a_mid)
    k3 = f(x + 0.5 * h * k2, a_mid)
    k4 = f(x + h * k3, a1)
    return x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


@settings(max_examples=30, deadline=None)
@given(states=st.lists(_STATE, min_size=1, max_size=4), actuators=_ACTUATORS,
       current=_CURRENT, plant=st.sampled_from(sorted(_PLANTS)))
def test_the_batch_rk4_step_is_the_scalar_models_rk4_column_by_column(
        states, actuators, current, plant):
    scalar, batch = vehicle.model(_PLANTS[plant]), vehicle.BatchModel(_PLANTS[plant])
    h = 0.02
    a0 = np.array(actuators)
    a_mid = a0 * np.array([1.1, 0.5, -0.5])       # the positions differ at each stage time
    a1 = a0 * np.array([1.2, 0.0, -1.0])
    n = len(states)
    s = np.array(states, dtype=float).T
    # every other column in still water: the current is per column
    currents = [current if j % 2 == 0 else (0.0, 0.0, 0.0) for j in range(n)]
    for c in (np.array(currents).T, None):
        got = batch.rk4_step(s, *(np.tile(a[:, None], n) for a in (a0, a_mid, a1)), c, h)
        for j in range(n):
            expected = _scalar_rk4(scalar, states[j], a0, a_mid, a1,
                                   (0.0, 0.0, 0.0) if c is None else currents[j], h)
            np.testing.assert_allclose(got[:, j], expected, rtol=1e-11, atol=1e-11)
        assert got is not s
        np.testing.assert_array_equal(s, np.array(states, dtype=float).T)   # s untouched


def test_the_batch_gain_keeps_the_mass_matrix_blocks_exactly_apart():
    """Sway and yaw take nothing from the surge / heave / pitch forces, and the reverse."""
    for p in _PLANTS.values():
        gain = vehicle.BatchModel(p).gain
        col = {name: i for i, name in enumerate(vehicle.BATCH_TERMS)}
        for name in ('T', 'sin theta', 'cos theta', 'u_r', 'w_r', 'fin ds'):
            assert gain[1, col[name]] == 0.0 and gain[4, col[name]] == 0.0
        for name in ('v_r', 'fin dr', 'r|r|'):
            assert gain[0, col[name]] == gain[2, col[name]] == gain[3, col[name]] == 0.0
        assert (gain[:, [col['cos psi'], col['sin psi']]] == 0.0).all()


def test_a_weak_cross_flow_is_integrated_by_the_batch_model_too():
    """A cross-flow coefficient below 1 kg/m^2 still counts (the strip is on above 0)."""
    weak = vehicle.mss_remus100(crossflow_coefficient=0.5)
    none = vehicle.mss_remus100(crossflow_coefficient=0.0)
    state = (0.0, 0.0, 5.0, 0.1, 0.3, 1.2, 0.4, -0.3, 0.05, -0.2)
    a = (10.0, 0.1, -0.1)
    s, actuators = np.array([state]).T, np.array([a]).T
    got = vehicle.BatchModel(weak).derivative(s, actuators)[:, 0]
    np.testing.assert_allclose(got, vehicle.model(weak).derivative(*state[3:], *a, 0, 0, 0),
                               rtol=1e-12, atol=1e-12)
    without = vehicle.BatchModel(none).derivative(s, actuators)[:, 0]
    assert np.abs(got - without).max() > 1e-6


def test_the_batch_model_resizes_and_forgets_the_current_between_calls():
    """One model, fleets of other sizes and with and without a current, in any order."""
    p = _PLANTS['remus100']
    batch, scalar = vehicle.BatchModel(p), vehicle.model(p)
    state = (1.0, 2.0, 3.0, 0.2, 0.5, 1.4, 0.1, -0.05, 0.02, -0.03)
    a = (8.0, 0.1, -0.05)
    current = (0.3, -0.2, 0.1)
    with_current = scalar.derivative(*state[3:], *a, *current)
    still = scalar.derivative(*state[3:], *a, 0.0, 0.0, 0.0)
    for n, c in ((3, current), (2, None), (3, None), (1, current), (2, current), (1, None)):
        s = np.tile(np.array(state)[:, None], n)
        actuators = np.tile(np.array(a)[:, None], n)
        got = batch.derivative(s, actuators, None if c is None else
                               np.tile(np.array(c)[:, None], n))
        expected = still if c is None else with_current
        assert got.shape == (10, n)
        for j in range(n):
            np.testing.assert_allclose(got[:, j], expected, rtol=1e-12, atol=1e-12)
        again = batch.derivative(s, actuators)
        assert again is not got            # a new array each call, not the model's buffer
        np.testing.assert_allclose(again[:, 0], still, rtol=1e-12, atol=1e-12)


def test_the_batch_model_keeps_its_work_arrays_while_the_fleet_keeps_its_size():
    """Its per-call cost is numpy's calls alone: no new work arrays or views per step."""
    batch = vehicle.BatchModel(_PLANTS['remus100'])
    s = np.tile(np.array((0.0, 0.0, 0.0, 0.1, 0.2, 1.5, 0.0, 0.0, 0.0, 0.0))[:, None], 4)
    a = np.tile(np.array((10.0, 0.05, -0.02))[:, None], 4)
    first = batch.rk4_step(s, a, a, a, None, 0.02)
    work = batch._terms, batch._stage_views
    second = batch.rk4_step(s, a, a, a, np.zeros((3, 4)), 0.02)
    assert batch._terms is work[0] and batch._stage_views is work[1]
    np.testing.assert_allclose(first, second, rtol=1e-14, atol=1e-14)   # zero current
    batch.rk4_step(s[:, :3], a[:, :3], a[:, :3], a[:, :3], None, 0.02)
    assert batch._terms is not work[0] and batch._terms.shape[-1] == 3


@settings(max_examples=60, deadline=None)
@given(v=_number(-2.0, 2.0), r=_number(-2.0, 2.0))
def test_the_strip_cross_flow_over_arrays_is_the_scalar_integral(v, r):
    k, a = 120.0, 0.8
    force, moment = vehicle.strip_crossflow_batch(np.array([v, -v, 0.0]),
                                                  np.array([r, r, r]), k, a)
    for i, vi in enumerate((v, -v, 0.0)):
        expected = vehicle.strip_crossflow(vi, r, k, a)
        assert force[i] == pytest.approx(expected[0], rel=1e-12, abs=1e-12)
        assert moment[i] == pytest.approx(expected[1], rel=1e-12, abs=1e-12)


def test_the_strip_cross_flow_over_arrays_warns_of_nothing_in_either_case():
    # pure sway (r = 0, the whole hull on one side), at rest, a split hull and a
    # reversed one: numpy evaluates both cases everywhere, so none may divide by zero
    v = np.array([0.5, 0.0, -0.5, 0.1, -0.1, 0.0])
    r = np.array([0.0, 0.0, 0.0, 1.0, -1.0, 2.0])
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        force, moment = vehicle.strip_crossflow_batch(v, r, 120.0, 0.8)
    for i in range(v.size):
        assert (force[i], moment[i]) == pytest.approx(
            vehicle.strip_crossflow(float(v[i]), float(r[i]), 120.0, 0.8), rel=1e-12,
            abs=1e-12)
    assert force[0] < 0.0 < force[2] and force[1] == 0.0 == moment[1]


# ---------------------------------------------------------------------------------------
# The vectorised path manager's bookkeeping and the law settings, against serial


def _start(x, y, z, psi=0.0, u=1.5) -> VehicleSetup:
    return VehicleSetup(initial_state=(x, y, z, 0.0, psi, u, 0.0, 0.0, 0.0, 0.0))


def _same_as_serial(specs, vectorised=True):
    """Assert the fleet flies ``specs`` as the serial runner; return the serial results."""
    assert all(vectorised_guidance(spec) is vectorised for spec in specs)
    serial = run_missions(specs)
    for result, expected in zip(run_missions(specs, backend='vectorized'), serial):
        _assert_same(result, expected)
    return serial


def test_a_start_beside_a_later_leg_of_a_folded_path_follows_that_leg_as_serial():
    # the nearest segment is the third; on the first the vehicle is far from its end
    folded = [[0.0, 0.0, 2.0], [40.0, 0.0, 2.0], [40.0, 20.0, 2.0], [0.0, 20.0, 2.0]]
    serial = _same_as_serial([_mission(folded, 4.0, setup=_start(30.0, 18.0, 2.0, math.pi))])
    assert serial[0].active_segment[0] == 2


def test_a_vehicle_exactly_on_the_switching_boundary_switches_at_once_as_serial():
    # x_e = l - R exactly (30 - 3 m) at the first update, on the line and off it in 3-D
    level = [[0.0, 0.0, 2.0], [30.0, 0.0, 2.0], [30.0, 20.0, 2.0]]
    serial = _same_as_serial([_mission(level, 2.0, setup=_start(27.0, 0.0, 2.0)),
                              _mission(level, 2.0, setup=_start(27.0, 0.5, 3.0))])
    assert [r.active_segment[0] for r in serial] == [1, 1]


def test_a_vehicle_swept_back_behind_its_last_waypoint_stays_complete_as_serial():
    # a head current stronger than the vehicle: complete at the first update, then carried
    # back up the last segment, behind x_e = l - R; the path stays complete (0 to go)
    short = [[0.0, 0.0, 2.0], [10.0, 0.0, 2.0]]
    setup = VehicleSetup(initial_state=(7.2, 0.0, 2.0, 0.0, 0.0, 0.3, 0, 0, 0, 0),
                         current_ned=(-2.0, 0.0, 0.0))
    serial = _same_as_serial([_mission(short, 8.0, _g(end_behavior='extrapolate'), setup,
                                       surge_speed=0.3, stop_on_complete=False)])
    assert serial[0].completion_time == 0.0
    assert serial[0].along_track_error[-1] < 10.0 - 3.0
    assert np.all(serial[0].distance_to_go == 0.0)


def test_the_distance_to_go_after_a_switch_counts_later_legs_in_3d_as_serial():
    # after the first switch the remaining leg climbs: its 3-D length, not the horizontal
    path = [[0.0, 0.0, 2.0], [20.0, 0.0, 2.0], [20.0, 20.0, 2.0], [40.0, 20.0, 12.0]]
    serial = _same_as_serial([_mission(path, 12.0)])
    assert 1 in serial[0].active_segment


def test_a_small_acceptance_radius_counts_the_distance_to_go_to_the_end_as_serial():
    # R = 0.4 m: the vehicle comes within a metre of a segment's end before switching
    short = [[0.0, 0.0, 2.0], [6.0, 0.0, 2.0], [6.0, 6.0, 2.0]]
    serial = _same_as_serial([_mission(short, 20.0, _g(acceptance_radius=0.4),
                                       _start(0.0, 0.0, 2.0))])
    first = serial[0].active_segment == 0
    assert serial[0].completed
    assert np.any(serial[0].along_track_error[first] > 6.0 - 1.0)


def test_the_law_settings_of_each_vehicle_hold_in_one_fleet_as_serial():
    # a speed floor above the speed (no sideslip or angle of attack taken), no angle of
    # attack compensation, the defaults: three law groups of one fleet, in a current
    setup = VehicleSetup(current_ned=(0.1, 0.3, 0.1))
    serial = _same_as_serial([_mission(L_PATH, 8.0, _g(min_speed=3.0), setup),
                              _mission(L_PATH, 8.0, _g(compensate_angle_of_attack=False),
                                       setup),
                              _mission(L_PATH, 8.0, setup=setup)])
    assert not np.allclose(serial[0].desired_attitude, serial[2].desired_attitude)
    assert not np.allclose(serial[1].desired_attitude, serial[2].desired_attitude)


def test_stopping_on_a_vertical_last_leg_holds_the_heading_flown_as_serial():
    # a vertical last segment has no azimuth: 'stop' levels on the vehicle's heading
    dive = [[0.0, 0.0, 2.0], [10.0, 0.0, 2.0], [10.0, 0.0, 8.0]]
    serial = _same_as_serial([_mission(dive, 30.0, _g(end_behavior='stop'),
                                       _start(0.0, 2.0, 2.0, 0.4), stop_on_complete=False)])
    assert serial[0].completed


def test_per_vehicle_guidance_steps_on_after_a_vehicle_before_it_ends_as_serial():
    # three vehicles of the per-vehicle tier in one group, the first one's mission shorter
    _same_as_serial([_mission(L_PATH, 2.0, _g(law='ilos')),
                     _mission(L_PATH, 4.0, _g(law='ilos')),
                     _mission(L_PATH, 4.0, _g(law='alos'))], vectorised=False)


# ---------------------------------------------------------------------------------------
# The fleet's autopilot against the scalar autopilot, step by step

_REMUS = vehicle.remus100()
#: Plants of one group each: fins of equal and of unequal authority, a fin missing.
_FIN_PLANTS = {
    'remus100': _REMUS,
    'weak rudder': vehicle.remus100(N_uudr=-3.0),
    'no stern plane': vehicle.remus100(M_uuds=0.0),
    'no rudder': vehicle.remus100(N_uudr=0.0),
    'centre of gravity ahead': vehicle.remus100(x_g=0.02),
}
#: Gain sets: the defaults, and the corners where a command sits exactly on its limit.
_GAINS = {
    'default': AutopilotGains(),
    'no feed-forward rate': AutopilotGains(rate_feedforward=False),
    # no gains on a fin-less channel or on the thrust, no reverse: command 0 = limit 0
    'zero gains, no reverse': AutopilotGains(
        kp_pitch=0.0, kd_pitch=0.0, ki_pitch=0.0, kp_yaw=0.0, kd_yaw=0.0, kp_surge=0.0,
        ki_surge=0.0, surge_feedforward=False, restoring_compensation=False,
        trim_feedforward=False, max_reverse_force=0.0),
    'slow schedule, strong integrators': AutopilotGains(
        min_schedule_speed=2.0, ki_pitch=40.0, ki_surge=40.0, kp_surge=1.0,
        max_reference_rate=2.0),
    'fast references': AutopilotGains(max_reference_rate=10.0, max_reference_interval=2.0),
    # limits met exactly by the examples below: the rate of a 0.02 rad pitch step in
    # 0.5 s, a set-point pitch of 0.25 rad (sin theta_d = sin 0.25 to the bit)
    'rate limit on the step': AutopilotGains(
        max_reference_rate=4.0 * quaternion.from_yaw_pitch(0.0, 0.02)[2]),
    'pitch limit on the step': AutopilotGains(max_pitch_command=0.25, trim_feedforward=False,
                                              restoring_compensation=False),
    # the surge feed-forward at 1.5 m/s exactly on the thrust limit, no feedback
    'feed-forward on the thrust limit': AutopilotGains(
        kp_surge=0.0, ki_surge=0.0, max_surge_force=(-_REMUS.X_u - _REMUS.X_uu * 1.5) * 1.5),
}
_angle = st.sampled_from((0.0, 0.05, -0.05, 0.3, -0.3, 1.0, -1.0, 1.3, -1.3))
_yaw = st.sampled_from((0.0, 0.3, -1.0, 0.5 * math.pi, -0.5 * math.pi, 3.0, -3.0))
#: Set-point changes: none (the same set-point again), small (a rate within the limit),
#: large (a jump), half a turn (q_base . q_d = 0 from +-pi/2) and a pitch beyond the limit.
_change = st.sampled_from((0.0, 0.0, 0.0, 0.02, -0.02, 0.1, -0.3, 1.2, -math.pi))
_speed = st.sampled_from((0.0, 0.5, -0.5, 2.0, -2.0, 0.2, 1.5, 2.5))
_rate = st.sampled_from((0.0, 0.1, -0.1, 0.5))
#: A physics step of one column: set-point yaw and pitch changes (applied when a
#: set-point is due), attitude yaw and pitch, u, q, r.
_step = st.tuples(_change, _change, _yaw, _angle, _speed, _rate, _rate)
_STEADY = (0.0, 0.0, 0.0, 0.0, 1.5, 0.0, 0.0)
_PITCH_UP = (0.0, 0.02, 0.0, 0.0, 1.5, 0.0, 0.0)
_PITCH_DOWN = (0.0, -0.02, 0.0, 0.0, 1.5, 0.0, 0.0)
_TURN = (0.02, 0.0, 0.0, 0.0, 1.2, 0.0, 0.0)
_SLOWER = (0.0, 0.0, 0.0, 0.0, 1.2, 0.0, 0.0)
_UP = (0.0, 0.25, 0.0, 0.25, 1.5, 0.0, 0.0)
_DOWN = (0.0, -0.25, 0.0, -0.25, 1.5, 0.0, 0.0)
_BEYOND_DOWN = (0.0, -0.02, 0.0, -0.27, 1.5, 0.0, 0.0)
_NOSE_UP = (0.0, 0.3, 0.0, 0.0, 2.0, 0.0, 0.0)
_NOSE_DOWN = (0.0, -0.3, 0.0, 0.0, 2.0, 0.0, 0.0)
_FAST = (0.0, 0.0, 0.0, 0.0, 2.5, 0.0, 0.0)
_SLOW = (0.0, 0.0, 0.0, 0.0, 0.8, 0.0, 0.0)


def _close(x):
    return pytest.approx(x, rel=1e-9, abs=1e-12)


# a pitch and a yaw rate from the second set-point, then the same set-point again: the
# rates expire two intervals after it, exactly on a physics step; the pitch rate exactly
# on its limit, the thrust exactly on its limit
@example(plant='remus100', gains=['rate limit on the step', 'feed-forward on the thrust limit'],
         start=(0.0, 0.0), steps=[[_STEADY] * 2] * 4 + [[_PITCH_UP, _TURN]]
         + [[_STEADY, _SLOWER]] * 19)
# set-points pitched exactly to the pitch-command limit, up and down: not clipped; then
# one beyond it (clipped: the clipped pitch has no rate) as the other's rate expires
@example(plant='remus100', gains=['pitch limit on the step'] * 2, start=(0.0, 0.0),
         steps=[[_STEADY] * 2] * 4 + [[_UP, _DOWN]] + [[_STEADY] * 2] * 7
         + [[_STEADY, _BEYOND_DOWN]] + [[_STEADY] * 2] * 3)
# the surge integrator wound down to full reverse thrust, then a speed below the
# set-point: integrated again, out of the stop
@example(plant='remus100', gains=['slow schedule, strong integrators'] * 2, start=(0.0, 0.0),
         steps=[[_FAST] * 2] * 3 + [[_SLOW] * 2] * 2)
# commands exactly on limits of zero: no stern plane and no pitch gains (moment 0, limit
# 0), no reverse thrust and no surge gains (thrust 0, limit -0): the integrators integrate
@example(plant='no stern plane', gains=['zero gains, no reverse'] * 2, start=(0.0, 0.0),
         steps=[[_NOSE_UP, _NOSE_DOWN]] * 2)
# the same set-point twice, then a new one exactly max_reference_interval (1 s) after the
# one before it: its rate is taken
@example(plant='remus100', gains=['default'] * 2, start=(0.0, 0.0),
         steps=[[_STEADY] * 2] * 8 + [[_PITCH_UP, _TURN]] + [[_STEADY] * 2] * 3)
# set-points half a turn apart (q_base . q_d = 0 exactly) and further (< 0: the short
# way round is the other way), within a fast rate limit
@example(plant='remus100', gains=['fast references'] * 2, start=(0.5 * math.pi, 0.0),
         steps=[[_STEADY] * 2] * 4 + [[(-math.pi,) + _STEADY[1:], (-3.3,) + _STEADY[1:]]]
         + [[_STEADY] * 2] * 3)
# no rudder: the stern plane's own limit bounds the pitch moment, not the rudder's zero
@example(plant='no rudder', gains=['default'] * 2, start=(0.0, 0.0),
         steps=[[_PITCH_UP, _PITCH_DOWN]] * 2)
@settings(max_examples=50, deadline=None)
@given(plant=st.sampled_from(sorted(_FIN_PLANTS)),
       gains=st.lists(st.sampled_from(sorted(_GAINS)), min_size=2, max_size=2),
       start=st.tuples(_yaw, _angle),
       steps=st.lists(st.lists(_step, min_size=2, max_size=2), min_size=8, max_size=40))
def test_the_fleet_autopilot_is_the_scalar_autopilot_column_by_column(plant, gains, start,
                                                                      steps):
    # Autopilot.set_reference per set-point and update_fast per physics step, as the
    # simulator calls them, against _command and _autopilot over two columns. Dyadic
    # times (8 Hz physics, a set-point every 4 steps): a rate expires exactly on its
    # boundary of two intervals; a set-point repeated exactly is no new sample.
    params = _FIN_PLANTS[plant]
    specs = [MissionSpec(L_PATH, guidance=_g(),
                         vehicle=VehicleSetup(params=params, gains=_GAINS[name],
                                              physics_rate=8.0),
                         run=RunSettings(max_duration=10.0, guidance_rate=2.0,
                                         surge_speed=1.5))
             for name in gains]
    fleet = _Fleet(specs)
    scalar = [Autopilot(spec.vehicle.gains, params) for spec in specs]
    dt = fleet.dt
    assert dt == 0.125 and fleet.substeps == 4
    angles = [start] * len(specs)
    for n, columns in enumerate(steps):
        if n % fleet.substeps == 0:
            angles = [(yaw + d_yaw, pitch + d_pitch) for (yaw, pitch), (d_yaw, d_pitch, *_)
                      in zip(angles, columns)]
            set_points = [quaternion.from_yaw_pitch(*a) for a in angles]
            fleet._command(np.array(set_points).T)
            for ap, q_d in zip(scalar, set_points):
                ap.set_reference(q_d)
        attitudes = [quaternion.from_yaw_pitch(yaw, pitch) for _, _, yaw, pitch, *_ in columns]
        for j, (_, _, yaw, pitch, u, q, r) in enumerate(columns):
            fleet.att[:, j] = attitudes[j]
            fleet.s[3, j], fleet.s[4, j] = pitch, yaw
            fleet.s[5, j], fleet.s[8, j], fleet.s[9, j] = u, q, r
        with warnings.catch_warnings():
            warnings.simplefilter('error')          # a missing fin is no 0/0 warning
            out = fleet._autopilot()
        for j, (ap, (_, _, _, _, u, q, r)) in enumerate(zip(scalar, columns)):
            expected = ap.update_fast(attitudes[j], u, q, r, set_points[j], 1.5, dt)
            np.testing.assert_allclose(out[:, j], expected, rtol=1e-9, atol=1e-12)
            assert fleet.pitch_integral[j] == _close(ap.pitch_integral)
            assert fleet.surge_integral[j] == _close(ap.surge_integral)
            assert (fleet.q_ref[j], fleet.r_ref[j]) == _close(ap.reference_rate)


# ---------------------------------------------------------------------------------------
# The physics step's bounds: pitch inside +-max_pitch, yaw in (-pi, pi]

CLIMB = [[0.0, 0.0, 30.0], [20.0, 0.0, 0.0]]         # steeper than the pitch limits, up


def test_vehicles_on_both_pitch_bounds_beside_one_inside_them_fly_as_serial():
    # one group on a plant bounded at 0.3 rad: a climb and a dive held on the bound (the
    # outward pitch rate zeroed, the inward one kept) while the third flies inside it
    bounded = vehicle.remus100(max_pitch=0.3)
    specs = [_mission(CLIMB, 20.0, setup=VehicleSetup(params=bounded)),
             _mission(DIVE, 20.0, setup=VehicleSetup(params=bounded)),
             _mission([[0.0, 0.0, 2.0], [30.0, 0.0, 2.0], [30.0, 25.0, 2.0]], 20.0,
                      setup=VehicleSetup(params=bounded))]
    serial = _same_as_serial(specs)
    pitch = [np.arcsin(np.clip(2.0 * (r.attitude[:, 0] * r.attitude[:, 2]
                                      - r.attitude[:, 1] * r.attitude[:, 3]), -1.0, 1.0))
             for r in serial]
    assert pitch[0].max() == pytest.approx(0.3) and pitch[1].min() == pytest.approx(-0.3)
    assert serial[0].pitch_limit_count > 0 and serial[1].pitch_limit_count > 0
    assert serial[2].pitch_limit_count == 0


def _one_step(params, state, stern_plane=None):
    """
    Return a one-vehicle fleet after one physics step from ``state``, its attitude held.

    The stern plane starts at ``stern_plane`` rad if given, else trimmed.
    """
    spec = MissionSpec(L_PATH, guidance=_g(),
                       vehicle=VehicleSetup(params=params, initial_state=state),
                       run=RunSettings(max_duration=1.0))
    fleet = _Fleet([spec])
    if stern_plane is not None:
        fleet.act[2, 0] = stern_plane
    fleet._command(fleet.att.copy())
    fleet._physics_step()
    return fleet


def test_a_pitch_landing_exactly_on_its_bound_keeps_its_rate_and_counts_no_limit():
    # the bound is |theta| > max_pitch (vehicle._stepper): a step that ends exactly on
    # +-max_pitch is inside it; on a plant bounded a little lower the same step is held
    for sign in (1.0, -1.0):
        state = (0.0, 0.0, 5.0, 0.2 * sign, 0.0, 1.5, 0.0, 0.0, 0.3 * sign, 0.0)
        free = _one_step(vehicle.remus100(max_pitch=1.0), state)
        theta, q = float(free.s[3, 0]), float(free.s[8, 0])
        assert abs(theta) > 0.2 and q * sign > 0.0                  # outward, still
        on = _one_step(vehicle.remus100(max_pitch=abs(theta)), state)
        np.testing.assert_array_equal(on.s, free.s)
        assert on.limits[0] == 0
        below = _one_step(vehicle.remus100(max_pitch=abs(theta) - 1e-6), state)
        assert below.s[3, 0] == sign * (abs(theta) - 1e-6) and below.s[8, 0] == 0.0
        assert below.limits[0] == 1


def test_a_pitch_carried_past_its_bound_as_its_rate_turns_inward_keeps_that_rate():
    # the stern plane hard over against an outward pitch rate that reverses within the
    # step: the step ends beyond the bound (held there) with a rate already inward (kept)
    for sign in (1.0, -1.0):
        fin = sign * _REMUS.max_fin_angle                       # M_uuds < 0: nose inward
        state = (0.0, 0.0, 5.0, 0.2 * sign, 0.0, 1.5, 0.0, 0.0, 0.0, 0.0)
        turn = float(_one_step(_REMUS, state, fin).s[8, 0])      # the rate a step adds
        assert turn * sign < 0.0
        state = state[:8] + (-0.75 * turn, 0.0)
        free = _one_step(_REMUS, state, fin)
        theta, q = float(free.s[3, 0]), float(free.s[8, 0])
        assert abs(theta) > 0.2 and q * sign < 0.0                  # beyond, turned
        bound = 0.5 * (abs(theta) + 0.2)
        held = _one_step(vehicle.remus100(max_pitch=bound), state, fin)
        assert held.s[3, 0] == sign * bound and held.limits[0] == 1
        assert held.s[8, 0] == q


def test_turns_across_a_heading_of_pi_both_ways_wrap_the_yaw_as_serial():
    # headings 3.0 and -3.0 rad turning onto legs at -2.99 and 2.99 rad: the yaw crosses
    # +pi upwards and -pi downwards, beside a vehicle of the same group that does not
    specs = [_mission([[0.0, 0.0, 2.0], [-40.0, -6.0, 2.0]], 12.0, setup=_start(0, 0, 2, 3.0)),
             _mission([[0.0, 0.0, 2.0], [-40.0, 6.0, 2.0]], 12.0, setup=_start(0, 0, 2, -3.0)),
             _mission(L_PATH, 12.0)]
    serial = _same_as_serial(specs)
    for result, start in zip(serial[:2], (3.0, -3.0)):
        w, z = result.attitude[:, 0], result.attitude[:, 3]
        yaw = 2.0 * np.arctan2(z, w)                                # zero roll, w > 0
        assert np.all(w > 0.0) and np.all(np.abs(yaw) <= math.pi)
        assert yaw[0] == pytest.approx(start) and yaw[-1] * start < 0.0   # crossed pi


def test_a_yaw_held_exactly_on_pi_stays_and_minus_pi_wraps_to_pi():
    # (-pi, pi] as vehicle._stepper: holding its heading exactly (no sway, no yaw rate, the
    # set-point its own attitude) a vehicle keeps psi = pi; psi = -pi, where an integration
    # may land (an initial state is wrapped first), becomes pi
    level = (0.0, 0.0, 5.0, 0.0, math.pi, 1.5, 0.0, 0.0, 0.0, 0.0)
    spec = MissionSpec(L_PATH, guidance=_g(), vehicle=VehicleSetup(initial_state=level),
                       run=RunSettings(max_duration=1.0))
    fleet = _Fleet([spec, spec])
    fleet.s[4, 1] = -math.pi
    fleet.att[:, 1] = quaternion.from_yaw_pitch(-math.pi, 0.0)
    fleet._command(fleet.att.copy())
    for _ in range(3):
        fleet._physics_step()
        assert fleet.s[4].tolist() == [math.pi, math.pi]
    np.testing.assert_allclose(fleet.s[:, 1], fleet.s[:, 0], rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(fleet.att[:, 1], fleet.att[:, 0], rtol=0.0, atol=1e-12)


def test_a_group_shares_its_wall_clock_time_evenly_among_its_vehicles():
    specs = [_mission(L_PATH, 2.0), _mission(L_PATH, 3.0), _mission(L_PATH[:2], 2.0)]
    started = time.perf_counter()
    results = run_fleet(specs)
    elapsed = time.perf_counter() - started
    assert len({r.wall_time for r in results}) == 1
    assert 0.0 < sum(r.wall_time for r in results) <= elapsed


def test_two_set_points_between_physics_steps_take_their_rate_as_the_scalar_autopilot():
    # Autopilot.set_reference twice with no update between: the second set-point is no new
    # sample time, its rate comes from the base before the first over that interval
    spec = MissionSpec(L_PATH, guidance=_g(),
                       vehicle=VehicleSetup(gains=_GAINS['fast references'], physics_rate=8.0),
                       run=RunSettings(max_duration=10.0, guidance_rate=2.0))
    fleet, ap = _Fleet([spec]), Autopilot(spec.vehicle.gains, _REMUS)
    level = quaternion.from_yaw_pitch(0.0, 0.0)
    turns = [quaternion.from_yaw_pitch(0.05, 0.02), quaternion.from_yaw_pitch(0.08, 0.03)]
    fleet._command(np.array([level]).T)
    ap.set_reference(level)
    for _ in range(4):
        fleet._autopilot()
        ap.update_fast(level, 1.5, 0.0, 0.0, level, 1.5, fleet.dt)
    for q_d in turns:
        fleet._command(np.array([q_d]).T)
        ap.set_reference(q_d)
        assert (fleet.q_ref[0], fleet.r_ref[0]) == _close(ap.reference_rate)
    assert ap.reference_rate[1] == pytest.approx(0.08 / 0.5, rel=0.01)    # not 0.03 rad
