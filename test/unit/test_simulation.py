"""Tests of the simulator and the ROS-free closed-loop runner (quatlos_ros.sim.missions)."""

from dataclasses import replace
import math
import time

import numpy as np
import pytest

from quatlos_ros.guidance import Guidance, GuidanceConfig, quaternion
from quatlos_ros.guidance.path import PathRejected
from quatlos_ros.sim import AUVSimulator, MissionSpec, run_mission, run_missions
from quatlos_ros.sim import RunSettings, vehicle, VehicleSetup
from quatlos_ros.sim.autopilot import AutopilotGains

LINE = [[0.0, 0.0, 0.0], [400.0, 0.0, 0.0]]
# descend, three legs at 15 m with two 90 deg turns, ascend
SURVEY = [[0.0, 0.0, 0.0], [60.0, 0.0, 15.0], [160.0, 0.0, 15.0], [160.0, 30.0, 15.0],
          [60.0, 30.0, 15.0], [60.0, 60.0, 15.0], [160.0, 60.0, 15.0], [220.0, 60.0, 0.0]]


def _offset_start(y0, u=1.5):
    return vehicle.initial_state((0.0, y0, 0.0), psi=0.0, u=u)


def _time_inside(result, tolerance):
    """Return the first time after which |y_e| stays below ``tolerance`` (s), or inf."""
    outside = np.flatnonzero(np.abs(result.cross_track_error) >= tolerance)
    if outside.size == 0:
        return 0.0
    if outside[-1] + 1 >= result.t.size:
        return math.inf
    return float(result.t[outside[-1] + 1])


@pytest.fixture
def survey_result():
    # Function scope on purpose: a shared result would be computed by the first test only,
    # and mutation testing would credit run_mission to that test alone (0.2 s per use).
    return run_mission(SURVEY)


# ------------------------------------------------------------------ AUVSimulator API


def test_simulator_advance_counts_physics_steps_and_time():
    sim = AUVSimulator(physics_rate=50.0)
    assert sim.advance(1.0) == 50
    assert sim.time == pytest.approx(1.0)
    sim.step()
    assert sim.steps == 51


def test_before_any_step_the_actuators_and_their_command_are_the_trim():
    sim = AUVSimulator(initial_state=vehicle.initial_state(u=1.5))
    trim = vehicle.trim_actuators(sim.params, sim.state)
    assert sim.actuators == trim and sim.actuator_command == trim
    assert AUVSimulator().gains == AutopilotGains()
    with pytest.raises(ValueError) as refused:
        sim.step(-1)
    assert str(refused.value) == 'n must be >= 0 physics steps, got -1'


def test_simulator_rejects_bad_commands_and_keeps_the_last_one():
    sim = AUVSimulator()
    good = quaternion.from_yaw_pitch(0.3, 0.1)
    sim.set_command(good, 1.2)
    for q, u in (((0.0, 0.0, 0.0, 0.0), 1.0), ((math.nan, 0.0, 0.0, 1.0), 1.0),
                 ((1.0, math.inf, 0.0, 0.0), 1.0), (good, math.nan), ((1.0, 0.0), 1.0)):
        with pytest.raises(ValueError):
            sim.set_command(q, u)
    q, u = sim.command
    np.testing.assert_allclose(q, good, atol=1e-15)
    assert u == 1.2


def test_simulator_normalises_the_commanded_quaternion():
    sim = AUVSimulator()
    sim.set_command((2.0, 0.0, 0.0, 0.0), 0.0)
    assert sim.command[0] == (1.0, 0.0, 0.0, 0.0)


def test_simulator_reset_returns_to_the_initial_state():
    s0 = vehicle.initial_state((1.0, 2.0, 3.0), psi=0.5, u=1.0)
    sim = AUVSimulator(initial_state=s0)
    sim.set_command(quaternion.from_yaw_pitch(1.5, 0.2), 2.0)
    sim.advance(5.0)
    assert np.linalg.norm(sim.position - s0[:3]) > 1.0
    sim.reset()
    np.testing.assert_array_equal(sim.state, s0)
    assert sim.time == 0.0 and not sim.pitch_limited
    # the actuators too: back at the trim of the initial surge speed
    np.testing.assert_array_equal(sim.last_tau, vehicle.trim_actuators(sim.params, s0))


def test_simulator_read_outs_are_copies_with_documented_shapes():
    sim = AUVSimulator(initial_state=vehicle.initial_state(u=1.0))
    st = sim.state
    st[0] = 99.0
    assert sim.state[0] == 0.0
    assert sim.position.shape == (3,) and sim.body_velocity.shape == (3,)
    assert sim.nu.shape == (5,) and sim.last_tau.shape == (3,)
    assert len(sim.attitude) == 4
    assert quaternion.norm(sim.attitude) == pytest.approx(1.0)


def test_simulator_fast_read_outs_are_the_state_itself_not_copies():
    sim = AUVSimulator(initial_state=vehicle.initial_state((1.0, 2.0, 3.0), u=1.0))
    assert sim.state_tuple is sim.state_tuple                  # no copy per read
    assert isinstance(sim.state_tuple, tuple) and isinstance(sim.last_tau_tuple, tuple)
    np.testing.assert_array_equal(sim.state_tuple, sim.state)
    sim.set_command(quaternion.from_yaw_pitch(0.5, 0.1), 1.5)
    sim.step()
    np.testing.assert_array_equal(sim.last_tau_tuple, sim.last_tau)
    np.testing.assert_array_equal(sim.state_tuple, sim.state)


def test_step_n_equals_n_single_steps_bitwise():
    q = quaternion.from_yaw_pitch(0.8, -0.2)
    one, many = AUVSimulator(), AUVSimulator()
    for sim in (one, many):
        sim.set_command(q, 1.5)
    for _ in range(37):
        one.step()
    many.step(37)
    assert many.state_tuple == one.state_tuple and many.steps == one.steps == 37
    assert many.last_tau_tuple == one.last_tau_tuple
    many.step(0)
    assert many.steps == 37
    with pytest.raises(ValueError):
        many.step(-1)
    with pytest.raises(TypeError):
        many.step(1.5)


def test_unchecked_command_flies_as_the_checked_one():
    q = quaternion.from_yaw_pitch(-1.0, 0.3)          # unit, as set_command stores it
    checked, unchecked = AUVSimulator(), AUVSimulator()
    checked.set_command(q, 1.2)
    unchecked.set_command_unchecked(q, 1.2)
    assert unchecked.command == checked.command
    checked.advance(10.0)
    unchecked.step(500)
    assert unchecked.state_tuple == checked.state_tuple


def test_simulator_reports_the_pitch_bound():
    p = vehicle.remus100(max_pitch=math.radians(20.0))
    sim = AUVSimulator(params=p, initial_state=vehicle.initial_state(u=1.5))
    sim.set_command(quaternion.from_yaw_pitch(0.0, math.radians(40.0)), 1.5)
    sim.advance(20.0)
    assert sim.pitch_limited and sim.pitch_limit_count > 0
    assert sim.state[3] <= p.max_pitch + 1e-12


def test_simulator_rejects_invalid_construction():
    with pytest.raises(ValueError):
        AUVSimulator(physics_rate=0.0)
    with pytest.raises(ValueError):
        AUVSimulator(initial_state=np.zeros(9))
    with pytest.raises(ValueError):
        AUVSimulator(current_ned=(0.0, math.nan, 0.0))


def test_simulator_defaults_are_50_hz_at_rest_with_a_zero_surge_command():
    sim = AUVSimulator()
    assert sim.physics_rate == 50.0 and sim.dt == 0.02
    assert sim.command == (quaternion.IDENTITY, 0.0)
    sim.set_command(quaternion.from_yaw_pitch(0.5, 0.0), 1.5)
    sim.advance(1.0)
    sim.reset()
    assert sim.command == (quaternion.IDENTITY, 0.0)


def test_simulator_accepts_any_positive_rate_and_array_shape_of_the_right_size():
    assert AUVSimulator(physics_rate=1.0).dt == 1.0
    sim = AUVSimulator(current_ned=[[0.0], [0.3], [0.0]],
                       initial_state=np.arange(10.0).reshape(2, 5) * 0.1)
    assert sim.current_ned == (0.0, 0.3, 0.0)
    np.testing.assert_allclose(sim.state, np.arange(10.0) * 0.1)


@pytest.mark.parametrize('kwargs, message', [
    ({'physics_rate': -5.0}, 'physics_rate must be a finite rate > 0 Hz, got -5.0'),
    ({'physics_rate': 'fast'}, "physics_rate must be a finite rate > 0 Hz, got 'fast'"),
    ({'physics_rate': None}, 'physics_rate must be a finite rate > 0 Hz, got None'),
    ({'current_ned': (0.0, 1.0)}, 'current_ned must be 3 finite numbers'),
    ({'current_ned': ('north', 'east', 'down')}, 'current_ned must be 3 numbers'),
    ({'initial_state': [object()] * 10}, 'initial_state [x, y, z, theta, psi, u, v, w, q, r] '
                                         'must be 10 numbers'),
    ({'initial_state': vehicle.initial_state(theta=1.4)},
     'initial_state: pitch 1.4 rad is beyond the pitch bound'),
])
def test_simulator_construction_errors_name_the_argument(kwargs, message):
    with pytest.raises(ValueError) as error:
        AUVSimulator(**kwargs)
    assert str(error.value).startswith(message)


def test_simulator_checks_the_initial_pitch_not_the_heading():
    bound = vehicle.remus100().max_pitch
    AUVSimulator(initial_state=vehicle.initial_state(psi=3.0, theta=0.99 * bound))
    with pytest.raises(ValueError, match='pitch bound'):
        AUVSimulator(initial_state=vehicle.initial_state(theta=-bound))


@pytest.mark.parametrize('q, u, message', [
    ('wxyz', 1.0, 'q_desired must be 4 numbers (w, x, y, z)'),
    ((1.0, 0.0, 0.0), 1.0, 'q_desired must have 4 components (w, x, y, z), got 3'),
    ((0.0, 0.0, 0.0, 0.0), 1.0, 'cannot normalise quaternion'),
    ((1.0, 0.0, 0.0, 0.0), math.inf, 'surge_setpoint must be finite, got inf'),
])
def test_simulator_command_errors_name_what_is_wrong(q, u, message):
    with pytest.raises(ValueError) as error:
        AUVSimulator().set_command(q, u)
    assert str(error.value).startswith(message)


def test_simulator_advance_takes_any_finite_duration_from_zero():
    sim = AUVSimulator(initial_state=vehicle.initial_state(u=1.0))
    before = sim.state
    assert sim.advance(0.0) == 0
    np.testing.assert_array_equal(sim.state, before)
    assert sim.advance(0.5) == 25 and sim.steps == 25
    for bad in (-0.1, math.inf, math.nan):
        with pytest.raises(ValueError, match='duration must be finite and >= 0 s'):
            sim.advance(bad)
    assert sim.steps == 25


def test_simulator_counts_every_physics_step_ended_on_the_pitch_bound():
    # One step at a time, the count is checked against the state itself; in chunks of
    # 0.3 s the simulator must count the same steps (the trajectories are identical).
    p = vehicle.remus100(max_pitch=math.radians(15.0))
    command = quaternion.from_yaw_pitch(0.0, math.radians(40.0))
    single = AUVSimulator(params=p, initial_state=vehicle.initial_state(u=1.5))
    chunks = AUVSimulator(params=p, initial_state=vehicle.initial_state(u=1.5))
    for sim in (single, chunks):
        sim.set_command(command, 1.5)
    on_bound = 0
    for _ in range(600):
        single.step()
        on_bound += single.state[3] == p.max_pitch
    for _ in range(40):
        chunks.advance(0.3)
    assert on_bound > 100
    assert single.pitch_limit_count == on_bound == chunks.pitch_limit_count
    np.testing.assert_array_equal(single.state, chunks.state)


def test_the_autopilot_compensates_the_restoring_moment_of_the_simulated_vehicle():
    # Held at 0.3 rad nose up at 1.5 m/s, no error: the stern plane the compensation adds
    # makes exactly the CG-CB restoring moment of the simulator's own vehicle parameters.
    p = vehicle.remus100(z_g=0.03)
    theta, u = 0.3, 1.5
    s0 = vehicle.initial_state(theta=theta, u=u)
    stern = {}
    for on in (True, False):
        gains = AutopilotGains(restoring_compensation=on, trim_feedforward=False)
        sim = AUVSimulator(params=p, gains=gains, initial_state=s0)
        assert sim.autopilot.params is p
        sim.set_command(vehicle.attitude_quaternion(s0), u)
        sim.step()
        assert not sim.saturation.stern_plane
        stern[on] = sim.actuator_command.stern_plane
    restoring = ((p.z_g * p.weight - p.z_b * p.buoyancy) * math.sin(theta)
                 + (p.x_g * p.weight - p.x_b * p.buoyancy) * math.cos(theta))
    added = (stern[True] - stern[False]) * p.M_uuds * u * u
    assert added == pytest.approx(restoring, rel=1e-9)


def test_set_state_moves_the_vehicle_wraps_the_heading_and_keeps_the_integrator():
    sim = AUVSimulator(initial_state=vehicle.initial_state(u=1.0))
    sim.set_command(quaternion.IDENTITY, 1.5)
    sim.advance(2.0)
    integral = sim.autopilot.surge_integral
    state = np.array([1.0, 2.0, 3.0, 0.2, 3.0 * math.pi, 1.1, 0.1, 0.05, 0.01, -0.02])
    sim.set_state(state)
    expected = state.copy()
    expected[4] = math.pi
    np.testing.assert_allclose(sim.state, expected, atol=1e-15)
    np.testing.assert_array_equal(sim.position, (1.0, 2.0, 3.0))
    np.testing.assert_allclose(sim.attitude, quaternion.from_yaw_pitch(math.pi, 0.2),
                               atol=1e-15)
    assert sim.autopilot.surge_integral == integral
    sim.step()
    assert np.linalg.norm(sim.position - (1.0, 2.0, 3.0)) < 0.1
    with pytest.raises(ValueError, match='state must be 10 finite numbers'):
        sim.set_state(state[:9])
    np.testing.assert_allclose(sim.position, (1.0, 2.0, 3.0), atol=0.1)


# ------------------------------------------------------------------ closed loop


@pytest.mark.parametrize('y0', [20.0, -20.0])
def test_converges_from_20m_cross_track_offset_without_overshoot(y0):
    r = run_mission(LINE, vehicle=VehicleSetup(initial_state=_offset_start(y0)),
                    run=RunSettings(max_duration=90.0, stop_on_complete=False))
    assert _time_inside(r, 0.5) < 60.0
    # no overshoot beyond 1 m to the other side of the path
    assert np.max(-np.sign(y0) * r.cross_track_error) < 1.0


def test_3d_survey_completes_every_waypoint(survey_result):
    r = survey_result
    assert r.completed
    n = len(SURVEY) - 1
    # every segment was active, in order
    assert list(np.unique(r.active_segment)) == list(range(n))
    assert np.all(np.diff(r.active_segment) >= 0)
    # each waypoint was passed close by (acceptance radius 3 m, or the along-track rule)
    for wp in SURVEY[1:]:
        assert np.min(np.linalg.norm(r.position - wp, axis=1)) < 5.0
    # on the depth legs the vehicle holds the depth
    legs = (r.active_segment >= 2) & (r.active_segment <= 5)
    assert np.max(np.abs(r.vertical_track_error[legs])) < 1.0
    assert r.pitch_limit_count == 0 and not r.warnings


def _steady_cross_track(compensate):
    r = run_mission([[0.0, 0.0, 0.0], [500.0, 0.0, 0.0]],
                    guidance=GuidanceConfig(compensate_sideslip=compensate),
                    vehicle=VehicleSetup(current_ned=(0.0, 0.3, 0.0)),
                    run=RunSettings(max_duration=200.0, stop_on_complete=False))
    steady = r.t > 120.0
    return r.cross_track_error[steady], r


def test_sideslip_compensation_removes_the_steady_offset_in_a_cross_current():
    with_comp, _ = _steady_cross_track(True)
    without, r = _steady_cross_track(False)
    assert np.max(np.abs(with_comp)) < 0.3
    assert np.min(np.abs(without)) > 1.0
    # Without compensation the steady state is the LOS fixed point: ground cross-track
    # speed u_r sin(psi) + V_c = 0 with u = u_r + V_c sin(psi) held at 1.5 m/s, and
    # psi = atan(-y_e / Delta). Solve the quadratic for sin(psi).
    u, vc, delta = 1.5, 0.3, GuidanceConfig().lookahead_horizontal
    s = (u - math.sqrt(u * u + 4.0 * vc * vc)) / (2.0 * vc)
    expected = -delta * math.tan(math.asin(s))
    assert np.mean(without) == pytest.approx(expected, rel=0.01)


def test_euler_and_quaternion_representations_fly_the_same_trajectory(survey_result):
    r_e = run_mission(SURVEY, guidance=GuidanceConfig(representation='euler'))
    r_q = survey_result
    assert r_e.t.shape == r_q.t.shape
    assert np.max(np.abs(r_e.position - r_q.position)) <= 1e-9


def test_horizontal_mode_holds_depth():
    # Horizontal mode commands a level attitude: level flight only for a neutrally buoyant
    # vehicle (the default REMUS, 7 N light, flies at an angle of attack and climbs).
    neutral = vehicle.remus100(buoyancy=vehicle.remus100().weight)
    r = run_mission([[0.0, 0.0, 5.0], [100.0, 50.0, 30.0], [200.0, 0.0, 30.0]],
                    guidance=GuidanceConfig(mode='horizontal'),
                    vehicle=VehicleSetup(
                        params=neutral,
                        initial_state=vehicle.initial_state((0.0, 0.0, 5.0), u=1.5)))
    assert r.completed
    assert np.max(np.abs(r.position[:, 2] - 5.0)) < 0.05


def test_vertical_mode_reaches_depth_on_the_segment_heading():
    r = run_mission([[0.0, 0.0, 0.0], [200.0, 0.0, 20.0]],
                    guidance=GuidanceConfig(mode='vertical'))
    assert r.completed
    assert r.position[-1, 2] == pytest.approx(20.0, abs=1.0)
    assert np.max(np.abs(r.psi)) < 1e-6


def test_mission_result_signals_have_documented_shapes(survey_result):
    r = survey_result
    n = r.t.size
    assert r.position.shape == (n, 3) and r.attitude.shape == (n, 4)
    assert r.velocity.shape == (n, 5) and r.desired_attitude.shape == (n, 4)
    for a in (r.cross_track_error, r.vertical_track_error, r.along_track_error,
              r.active_segment, r.distance_to_go):
        assert a.shape == (n,)
    assert r.tau.shape == (n, 3) and r.los_point.shape == (n, 3)
    np.testing.assert_allclose(np.linalg.norm(r.attitude, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.diff(r.t), 0.1, atol=1e-9)       # 10 Hz guidance
    s = r.summary()
    assert s['completed'] and s['time_to_complete'] == pytest.approx(r.t[-1])
    assert 0.0 <= s['rms_cross_track_error'] <= s['max_cross_track_error']
    assert 0.0 <= s['rms_vertical_track_error'] <= s['max_vertical_track_error']
    # the path is about 450 m long at 1.5 m/s
    assert 280.0 < s['time_to_complete'] < 400.0


def test_each_sample_holds_the_guidance_output_for_the_state_it_records():
    """Replaying the recorded states through a fresh guidance gives the recorded outputs."""
    config = GuidanceConfig(law='alos')          # drift estimates that move
    r = run_mission(SURVEY[:4], guidance=config,
                    vehicle=VehicleSetup(current_ned=(0.0, 0.2, 0.0)),
                    run=RunSettings(max_duration=60.0, stop_on_complete=False))
    guidance = Guidance(config)
    guidance.set_path(r.spec.waypoints, position=tuple(r.position[0]))
    for k in range(r.t.size):
        out = guidance.step(tuple(r.position[k]), tuple(r.velocity[k, :3]),
                            tuple(r.attitude[k]), k * 0.1)
        assert r.t[k] == k * 0.1
        np.testing.assert_array_equal(r.desired_attitude[k], out.quaternion)
        assert (r.cross_track_error[k], r.vertical_track_error[k], r.along_track_error[k],
                r.active_segment[k], r.distance_to_go[k]) == (
            out.cross_track_error, out.vertical_track_error, out.along_track_error,
            out.segment, out.distance_to_go)
        np.testing.assert_array_equal(r.los_point[k], out.los_point)
        np.testing.assert_array_equal(r.drift_estimate[k], out.drift_estimate)
    assert np.ptp(r.drift_estimate[:, 0]) > 1e-3 and np.ptp(r.active_segment) == 1
    np.testing.assert_array_equal(r.waypoints, guidance.waypoints)
    np.testing.assert_array_equal(r.flown_path, guidance.flown_path())


def test_the_wall_time_is_the_time_the_flight_took():
    started = time.perf_counter()
    r = run_mission(LINE, run=RunSettings(max_duration=20.0))
    assert 0.0 < r.wall_time <= time.perf_counter() - started
    assert r.real_time_factor == r.duration / r.wall_time


def test_lookahead_sweep_in_one_call_trades_speed_for_smoothness():
    base = MissionSpec(LINE, vehicle=VehicleSetup(initial_state=_offset_start(20.0)),
                       run=RunSettings(max_duration=120.0, stop_on_complete=False))
    specs = [replace(base, guidance=replace(base.guidance, lookahead_horizontal=d))
             for d in (4.0, 8.0, 16.0)]
    results = run_missions(specs)
    assert [r.settings['lookahead_horizontal'] for r in results] == [4.0, 8.0, 16.0]
    assert [r.spec for r in results] == specs
    times = [_time_inside(r, 0.5) for r in results]
    assert times[0] < times[1] < times[2] < 120.0      # longer lookahead: slower


def test_batch_over_initial_conditions():
    starts = [_offset_start(y0) for y0 in (-30.0, 5.0, 30.0)]
    run = RunSettings(max_duration=90.0, stop_on_complete=False)
    results = run_missions([MissionSpec(LINE, vehicle=VehicleSetup(initial_state=s0), run=run)
                            for s0 in starts])
    assert len(results) == 3
    for r, start in zip(results, starts):
        assert r.cross_track_error[0] == pytest.approx(start[1])
        assert abs(r.cross_track_error[-1]) < 0.1


def test_pitch_bound_hit_in_a_mission_is_reported():
    p = vehicle.remus100(max_pitch=math.radians(10.0))
    r = run_mission([[0.0, 0.0, 0.0], [60.0, 0.0, 40.0]], vehicle=VehicleSetup(params=p),
                    run=RunSettings(max_duration=60.0))
    assert r.pitch_limit_count > 0
    assert (f'pitch bound of 10.0 deg hit in {r.pitch_limit_count} physics steps; the '
            'attitude there is clipped, not physical') in r.warnings


def test_invalid_runner_settings_are_rejected():
    with pytest.raises(ValueError, match='multiple'):
        run_mission(LINE, vehicle=VehicleSetup(physics_rate=50.0),
                    run=RunSettings(guidance_rate=7.0))
    with pytest.raises(ValueError):
        run_mission(LINE, guidance=GuidanceConfig(lookahead_horizontal=-1.0))
    with pytest.raises(PathRejected):
        run_mission([[0.0, 0.0, 0.0]])
