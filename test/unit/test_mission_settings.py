"""
Tests of the mission settings (quatlos_ros.sim.config) as run_mission uses them.

Every GuidanceConfig field must reach the flown guidance (each with an effect a test can
see), every field of the three groups must be validated with its name in the message,
and a MissionSpec must pickle (sweeps run in other processes).
"""

from dataclasses import fields, replace
import math
import pickle

import numpy as np
import pytest

from quatlos_ros.guidance import GuidanceConfig
from quatlos_ros.guidance.path import PathRejected
from quatlos_ros.sim import MissionSpec, run_mission, RunSettings, vehicle, VehicleSetup
from quatlos_ros.sim.autopilot import AutopilotGains

LINE = [[0.0, 0.0, 0.0], [400.0, 0.0, 0.0]]


def _start(x=0.0, y=0.0, z=0.0, psi=0.0, u=1.5):
    return vehicle.initial_state((x, y, z), psi=psi, u=u)


def _settled_after(errors, t, tolerance):
    """Return the time from which |errors| stays below ``tolerance`` (s), or inf."""
    outside = np.flatnonzero(np.abs(errors) >= tolerance)
    if outside.size == 0:
        return 0.0
    return float(t[outside[-1] + 1]) if outside[-1] + 1 < t.size else math.inf


# ------------------------------------------------------------------ every field reachable
#
# One case per GuidanceConfig field: a mission, the non-default value, and what the
# value must change in the flown result. ``fly(**changes)`` flies the same mission with
# other guidance settings (the default result is ``fly()``); a case may name the other
# settings its mission is flown with (a sixth entry, e.g. the law whose gain it is).


def _mode_horizontal(r, fly):
    assert np.max(np.abs(r.position[:, 2] - 5.0)) < 0.05          # depth held
    assert fly().position[-1, 2] == pytest.approx(30.0, abs=1.0)   # coupled dives


def _mode_vertical(r, fly):
    assert r.cross_track_error[-1] == pytest.approx(10.0, abs=0.1)  # heading held
    assert abs(fly().cross_track_error[-1]) < 0.1


def _lookahead_horizontal(r, fly):
    t = _settled_after(r.cross_track_error, r.t, 0.5)
    assert t < _settled_after(fly().cross_track_error, r.t, 0.5) < math.inf


def _lookahead_vertical(r, fly):
    # 10 m below a level path, at rest in w: theta_d = atan(z_e / Delta_v) (MATH.md §3.2).
    assert r.theta_d[0] == pytest.approx(math.atan(10.0 / 4.0), abs=1e-12)
    default = GuidanceConfig().lookahead_vertical
    assert default != 4.0
    assert fly().theta_d[0] == pytest.approx(math.atan(10.0 / default), abs=1e-12)


def _first_switch(r):
    return r.t[np.argmax(r.active_segment == 1)]


def _acceptance_radius(r, fly):
    assert _first_switch(r) < _first_switch(fly()) - 2.0   # 7 m earlier at 1.5 m/s


def _compensate_sideslip(r, fly):
    late = r.t > 100.0
    assert np.mean(np.abs(r.cross_track_error[late])) > 1.0        # offset in the current
    assert np.max(np.abs(fly().cross_track_error[late])) < 0.1


def _compensate_angle_of_attack(r, fly):
    late = r.t > 100.0
    # Prestero's REMUS settles about 0.2 m off without it, on the line with it.
    assert np.mean(np.abs(r.vertical_track_error[late])) > 0.1
    assert np.max(np.abs(fly().vertical_track_error[late])) < 0.01


def _end_behavior(r, fly):
    # after the last waypoint (10 m deep): on down the last line, not level
    assert r.position[-1, 2] > 20.0
    assert fly().position[-1, 2] < 12.0


def _start_from_current_position(r, fly):
    np.testing.assert_array_equal(r.waypoints, [[0.0, 20.0, 0.0], [50.0, 0.0, 0.0],
                                                [150.0, 0.0, 0.0]])
    assert len(fly().waypoints) == 2


def _select_segment_by_projection(r, fly):
    assert r.active_segment[0] == 0 and r.completed
    assert fly().active_segment[0] == 2                      # nearest to the start


def _steady(errors, t, after):
    return float(np.max(np.abs(errors[t > after])))


def _law(r, fly):
    # an unseen cross current (water-relative velocity): plain LOS keeps an offset
    assert _steady(r.cross_track_error, r.t, 250.0) < 0.2
    assert _steady(fly().cross_track_error, r.t, 250.0) > 1.5


def _integral_gain_off(error):
    def check(r, fly):
        # no integral action: the offset stays where the default gain removes it
        assert _steady(getattr(r, error), r.t, 250.0) > 0.3
        assert _steady(getattr(fly(), error), r.t, 250.0) < 0.05
    return check


def _alos_bound(r, fly):
    # the crab angle (about 0.25 rad) is beyond M + epsilon: the estimate stops there
    assert r.drift_estimate[-1, 0] == pytest.approx(0.12, abs=1e-9)
    assert _steady(r.cross_track_error, r.t, 250.0) > 0.5
    assert _steady(fly().cross_track_error, r.t, 250.0) < 0.05


def _alos_margin(r, fly):
    # a wide margin lets the estimate reach the crab angle past M = 0.1 rad
    assert _steady(r.cross_track_error, r.t, 250.0) < 0.05
    assert fly().drift_estimate[-1, 0] == pytest.approx(0.12, abs=1e-9)


def _max_integration_step(r, fly):
    # capped below the 0.1 s between stamps, the estimate grows half as fast
    assert r.drift_estimate[50, 0] == pytest.approx(0.5 * fly().drift_estimate[50, 0],
                                                    rel=0.05)


def _converges_faster(error, tolerance, by):
    """``by`` s sooner than the default inside ``tolerance`` m (later when ``by`` < 0)."""
    def check(r, fly):
        t = _settled_after(getattr(r, error), r.t, tolerance)
        default = _settled_after(getattr(fly(), error), r.t, tolerance)
        assert max(t, default) < math.inf
        assert (t < default - by) if by > 0.0 else (t > default - by)
    return check


def _lookahead(delta_max, delta_min, decay, error):
    """Return the time-varying lookahead at ``error`` m (MATH.md §9.1), m."""
    return (delta_max - delta_min) * math.exp(-decay * error * error) + delta_min


def _first_pitch_command(delta, default_delta):
    """10 m below a level path at rest in w: theta_d = atan(z_e / Delta_v(z_e)) (§3.2)."""
    def check(r, fly):
        assert r.theta_d[0] == pytest.approx(math.atan(10.0 / delta), abs=1e-12)
        assert fly().theta_d[0] == pytest.approx(math.atan(10.0 / default_delta), abs=1e-12)
    return check


def _turn_radius(r, fly):
    # fillets keep close to the path where sharp corners overshoot
    assert r.max_cross_track_error < 1.5
    assert fly().max_cross_track_error > 3.0


def _command_filter_bandwidth(r, fly):
    # the filtered command turns at most 2 omega h per sample and plane at the corner
    step = np.abs(np.angle(np.exp(1j * np.diff(r.psi_d))))
    assert step.max() <= 2.0 * 0.2 * 0.1 + 1e-12
    assert np.abs(np.angle(np.exp(1j * np.diff(fly().psi_d)))).max() > 0.5


def _representation(r, fly):
    assert np.max(np.abs(r.position - fly().position)) <= 1e-9


def _min_speed(r, fly):
    # above the speed, beta = alpha = 0: as with both compensations off
    off = fly(compensate_sideslip=False, compensate_angle_of_attack=False)
    assert np.max(np.abs(r.position - off.position)) <= 1e-9
    assert np.max(np.abs(r.position - fly().position)) > 0.5


SQUARE = [[0.0, 0.0, 0.0], [100.0, 0.0, 0.0], [100.0, 100.0, 0.0], [0.0, 100.0, 0.0]]
UNSEEN_CROSS = VehicleSetup(current_ned=(0.0, 0.4, 0.0))
UNSEEN_DOWN = VehicleSetup(current_ned=(0.0, 0.0, 0.1))
WATER_RUN = RunSettings(max_duration=300.0, stop_on_complete=False, velocity_feedback='water')
LONG_LINE = [[0.0, 0.0, 10.0], [800.0, 0.0, 10.0]]
FIELD_CASES = {
    # field: (value, waypoints, vehicle, run, check)
    # Level attitude holds depth only on a neutrally buoyant vehicle (the default is 7 N light).
    'mode': ('horizontal', [[0.0, 0.0, 5.0], [100.0, 50.0, 30.0], [200.0, 0.0, 30.0]],
             VehicleSetup(params=vehicle.remus100(buoyancy=vehicle.remus100().weight),
                          initial_state=_start(z=5.0)), RunSettings(), _mode_horizontal),
    'mode=vertical': ('vertical', [[0.0, 0.0, 0.0], [200.0, 0.0, 20.0]],
                      VehicleSetup(initial_state=_start(y=10.0)), RunSettings(),
                      _mode_vertical),
    'lookahead_horizontal': (4.0, LINE, VehicleSetup(initial_state=_start(y=20.0)),
                             RunSettings(max_duration=90.0, stop_on_complete=False),
                             _lookahead_horizontal),
    'lookahead_vertical': (4.0, LINE, VehicleSetup(initial_state=_start(z=10.0)),
                           RunSettings(max_duration=90.0, stop_on_complete=False),
                           _lookahead_vertical),
    'acceptance_radius': (10.0, SQUARE[:3], VehicleSetup(), RunSettings(),
                          _acceptance_radius, {'turn_radius': 0.0}),     # a sharp corner
    'compensate_sideslip': (False, LINE, VehicleSetup(current_ned=(0.0, 0.3, 0.0)),
                            RunSettings(max_duration=150.0, stop_on_complete=False),
                            _compensate_sideslip),
    'compensate_angle_of_attack': (False, [[0.0, 0.0, 5.0], [400.0, 0.0, 5.0]],
                                   VehicleSetup(current_ned=(0.0, 0.0, 0.1),
                                                initial_state=_start(z=5.0)),
                                   RunSettings(max_duration=150.0, stop_on_complete=False),
                                   _compensate_angle_of_attack),
    'end_behavior': ('extrapolate', [[0.0, 0.0, 0.0], [60.0, 0.0, 10.0]], VehicleSetup(),
                     RunSettings(max_duration=100.0, stop_on_complete=False), _end_behavior),
    'start_from_current_position': (True, [[50.0, 0.0, 0.0], [150.0, 0.0, 0.0]],
                                    VehicleSetup(initial_state=_start(y=20.0)),
                                    RunSettings(), _start_from_current_position),
    'select_segment_by_projection': (False, SQUARE,
                                     VehicleSetup(initial_state=_start(50.0, 95.0,
                                                                       psi=math.pi)),
                                     RunSettings(), _select_segment_by_projection),
    'representation': ('euler', [[0.0, 0.0, 0.0], [60.0, 0.0, 15.0], [160.0, 0.0, 15.0],
                                 [160.0, 30.0, 15.0]],
                       VehicleSetup(current_ned=(0.1, 0.2, 0.05)), RunSettings(),
                       _representation),
    'min_speed': (2.0, [[0.0, 0.0, 0.0], [400.0, 0.0, 20.0]],
                  VehicleSetup(current_ned=(0.0, 0.3, 0.1)),
                  RunSettings(max_duration=60.0, stop_on_complete=False), _min_speed),
    'law': ('ilos', LONG_LINE, UNSEEN_CROSS, WATER_RUN, _law),
    'law=alos': ('alos', LONG_LINE, UNSEEN_CROSS, WATER_RUN, _law),
    'ilos_kappa_horizontal': (0.0, LONG_LINE, UNSEEN_CROSS, WATER_RUN,
                              _integral_gain_off('cross_track_error'), {'law': 'ilos'}),
    'ilos_kappa_vertical': (0.0, LONG_LINE, UNSEEN_DOWN, WATER_RUN,
                            _integral_gain_off('vertical_track_error'), {'law': 'ilos'}),
    'alos_gamma_horizontal': (0.0, LONG_LINE, UNSEEN_CROSS, WATER_RUN,
                              _integral_gain_off('cross_track_error'), {'law': 'alos'}),
    'alos_gamma_vertical': (0.0, LONG_LINE, UNSEEN_DOWN, WATER_RUN,
                            _integral_gain_off('vertical_track_error'), {'law': 'alos'}),
    'alos_max_estimate': (0.1, LONG_LINE, UNSEEN_CROSS, WATER_RUN, _alos_bound,
                          {'law': 'alos'}),
    'alos_projection_margin': (0.3, LONG_LINE, UNSEEN_CROSS, WATER_RUN, _alos_margin,
                               {'law': 'alos', 'alos_max_estimate': 0.1}),
    'max_integration_step': (0.05, LONG_LINE, UNSEEN_CROSS, WATER_RUN,
                             _max_integration_step, {'law': 'alos'}),
    'lookahead_horizontal_min': (2.0, LINE, VehicleSetup(initial_state=_start(y=20.0)),
                                 RunSettings(max_duration=90.0, stop_on_complete=False),
                                 _converges_faster('cross_track_error', 2.0, 0.5),
                                 {'lookahead_horizontal_decay': 0.05}),
    'lookahead_vertical_min': (12.0, LINE, VehicleSetup(initial_state=_start(z=10.0)),
                               RunSettings(max_duration=90.0, stop_on_complete=False),
                               _first_pitch_command(_lookahead(16.0, 12.0, 0.05, 10.0),
                                                    _lookahead(16.0, 4.0, 0.05, 10.0)),
                               {'lookahead_vertical': 16.0,
                                'lookahead_vertical_decay': 0.05}),
    'lookahead_horizontal_decay': (0.05, LINE, VehicleSetup(initial_state=_start(y=20.0)),
                                   RunSettings(max_duration=90.0, stop_on_complete=False),
                                   _converges_faster('cross_track_error', 2.0, 2.0)),
    'lookahead_vertical_decay': (0.05, LINE, VehicleSetup(initial_state=_start(z=10.0)),
                                 RunSettings(max_duration=90.0, stop_on_complete=False),
                                 _first_pitch_command(_lookahead(16.0, 4.0, 0.05, 10.0), 16.0),
                                 {'lookahead_vertical': 16.0}),
    'turn_radius': (10.0, SQUARE, VehicleSetup(), RunSettings(), _turn_radius,
                    {'turn_radius': 0.0}),
    'command_filter_bandwidth': (0.2, SQUARE, VehicleSetup(), RunSettings(),
                                 _command_filter_bandwidth, {'turn_radius': 0.0}),
}


def test_every_guidance_field_has_a_reachability_case():
    covered = {name.split('=')[0] for name in FIELD_CASES}
    assert covered == {f.name for f in fields(GuidanceConfig)}


@pytest.mark.parametrize('case', sorted(FIELD_CASES))
def test_each_guidance_field_reaches_the_flown_guidance(case):
    name = case.split('=')[0]
    value, waypoints, vehicle_setup, run, check, *base = FIELD_CASES[case]
    base = base[0] if base else {}

    def fly(**changes):
        return run_mission(waypoints, guidance=GuidanceConfig(**{**base, **changes}),
                           vehicle=vehicle_setup, run=run)

    result = fly(**{name: value})
    assert result.settings[name] == value
    assert getattr(result.spec.guidance, name) == value
    check(result, fly)


# ------------------------------------------------------------------ vehicle / run fields


def test_default_initial_state_is_on_the_first_waypoint_along_the_first_segment():
    wps = [[10.0, 5.0, 2.0], [40.0, 35.0, 2.0]]
    r = run_mission(wps, run=RunSettings(surge_speed=1.2))
    np.testing.assert_array_equal(r.position[0], wps[0])
    assert r.psi[0] == pytest.approx(math.pi / 4.0, abs=1e-12)
    assert r.theta[0] == 0.0
    np.testing.assert_array_equal(r.velocity[0], [1.2, 0.0, 0.0, 0.0, 0.0])


def test_default_max_duration_scales_with_the_path_length_and_speed():
    r = run_mission([[0.0, 0.0, 0.0], [50.0, 0.0, 0.0]],
                    run=RunSettings(stop_on_complete=False))
    assert r.duration == pytest.approx(60.0 + 3.0 * 50.0 / 1.5, abs=1e-9)
    assert r.completed and r.completion_time < r.duration


def test_the_default_duration_allows_three_times_the_3d_path_length_at_the_set_speed():
    # 5 m (3 north, 4 down) then 12 m east: 17 m of path; at 1.5 m/s ahead or astern,
    # and at 0.1 m/s for any slower set-point (zero included)
    path = [[0.0, 0.0, 0.0], [3.0, 0.0, 4.0], [3.0, 12.0, 4.0]]
    for surge, expected in ((1.5, 94.0), (-1.5, 94.0), (0.05, 570.0)):
        r = run_mission(path, run=RunSettings(surge_speed=surge))
        assert r.settings['max_duration'] == pytest.approx(expected, rel=1e-12), surge


def test_a_duration_of_whole_guidance_steps_is_flown_to_its_end_despite_rounding():
    # 0.29 s x 100 Hz = 28.999999999999996 in floating point: still 29 steps
    setup = VehicleSetup(physics_rate=100.0)
    r = run_mission(LINE, vehicle=setup, run=RunSettings(guidance_rate=100.0, max_duration=0.29))
    assert r.t.size == 30 and r.duration == pytest.approx(0.29, abs=1e-12)
    # a duration between two steps ends at the last whole step
    r = run_mission(LINE, vehicle=setup, run=RunSettings(guidance_rate=100.0, max_duration=0.295))
    assert r.t.size == 30 and r.duration == pytest.approx(0.29, abs=1e-12)
    assert r.warnings == ['mission not completed within 0.3 s']


def test_the_settings_record_what_was_flown_under_the_parameter_names():
    guidance = GuidanceConfig(lookahead_horizontal=7.0)
    params = vehicle.remus100(max_reverse_thrust=4.0)
    gains = AutopilotGains(max_surge_force=8.0)     # the gains bind ahead, the plant astern
    setup = VehicleSetup(params=params, gains=gains, current_ned=(0.1, -0.2, 0.0),
                         physics_rate=40.0, initial_state=_start(y=3.0, u=1.2))
    run = RunSettings(surge_speed=1.2, guidance_rate=8.0, max_duration=2.0,
                      stop_on_complete=False, velocity_feedback='water')
    r = run_mission(LINE, guidance=guidance, vehicle=setup, run=run)
    assert r.settings == {
        **{f.name: getattr(guidance, f.name) for f in fields(guidance)},
        'current_ned': (0.1, -0.2, 0.0), 'current_schedule': None,
        'initial_state': setup.initial_state, 'physics_rate': 40.0, 'vehicle': 'remus100',
        'surge_speed': 1.2, 'guidance_rate': 8.0, 'max_duration': 2.0,
        'stop_on_complete': False, 'velocity_feedback': 'water',
        'actuator_limits': {'max_thrust': 8.0, 'max_reverse_thrust': 4.0,
                            'max_fin_angle': params.max_fin_angle}}


def test_run_settings_set_the_sampling_the_stop_rule_and_the_surge():
    r = run_mission(LINE, vehicle=VehicleSetup(physics_rate=100.0),
                    run=RunSettings(surge_speed=1.0, guidance_rate=20.0, max_duration=30.0,
                                    stop_on_complete=False, convergence_threshold=0.25))
    np.testing.assert_allclose(np.diff(r.t), 0.05, atol=1e-12)
    assert r.duration == pytest.approx(30.0) and not r.completed
    assert np.mean(r.velocity[-50:, 0]) == pytest.approx(1.0, abs=0.01)   # last 2.5 s
    assert r.convergence_threshold == 0.25


def test_velocity_feedback_decides_whether_the_guidance_sees_the_current():
    """Ground velocity shows the crab angle; water-relative or no velocity hides it."""
    late = {}
    for feedback in ('ground', 'water', 'none'):
        r = run_mission(LONG_LINE, vehicle=UNSEEN_CROSS,
                        run=RunSettings(max_duration=150.0, stop_on_complete=False,
                                        velocity_feedback=feedback))
        assert r.settings['velocity_feedback'] == feedback
        late[feedback] = _steady(r.cross_track_error, r.t, 100.0)
    assert late['ground'] < 0.05
    # with the current unseen, plain LOS settles Delta_h tan(beta_c) off (MATH.md §8.6)
    assert late['water'] == pytest.approx(late['none'], rel=1e-3)
    assert late['water'] > 2.0


def test_vehicle_setup_carries_parameters_gains_and_current_into_the_run():
    gains = AutopilotGains(max_surge_force=6.0)   # below the plant's 10 N: the gains bind
    params = vehicle.remus100(max_pitch=math.radians(30.0))
    setup = VehicleSetup(params=params, gains=gains, current_ned=(0.2, 0.0, 0.0))
    r = run_mission(LINE, vehicle=setup, run=RunSettings(max_duration=20.0))
    assert r.settings['actuator_limits']['max_thrust'] == 6.0
    assert r.settings['current_ned'] == (0.2, 0.0, 0.0)
    assert r.spec.vehicle.params is params
    assert np.max(r.tau[:, 0]) <= 6.0


def test_vehicle_setup_keeps_its_own_copy_of_the_gains():
    gains = AutopilotGains()
    setup = VehicleSetup(gains=gains)
    gains.kp_pitch = -1.0
    assert setup.gains.kp_pitch == AutopilotGains().kp_pitch


# ------------------------------------------------------------------ validation

INVALID_GUIDANCE = {
    'mode': 'diagonal', 'lookahead_horizontal': -1.0, 'lookahead_vertical': 0.0,
    'acceptance_radius': math.nan, 'compensate_sideslip': 1,
    'compensate_angle_of_attack': 'no', 'end_behavior': 'loop',
    'start_from_current_position': None, 'select_segment_by_projection': 0,
    'representation': 'rodrigues', 'min_speed': -1.0, 'law': 'pid',
    'ilos_kappa_horizontal': -0.1, 'ilos_kappa_vertical': math.inf,
    'alos_gamma_horizontal': math.nan, 'alos_gamma_vertical': -1e-3,
    'alos_max_estimate': 1.6, 'alos_projection_margin': 0.0, 'max_integration_step': 0.0,
    'lookahead_horizontal_min': 0.0, 'lookahead_vertical_min': -4.0,
    'lookahead_horizontal_decay': -1.0, 'lookahead_vertical_decay': math.inf,
    'turn_radius': -5.0, 'command_filter_bandwidth': 'fast',
}
INVALID_SETTINGS = [
    (VehicleSetup, 'params', 'remus'),
    (VehicleSetup, 'gains', AutopilotGains(kp_pitch=-1.0)),
    (VehicleSetup, 'gains', {'kp_pitch': 24.0}),
    (VehicleSetup, 'current_ned', (0.0, math.nan, 0.0)),
    (VehicleSetup, 'current_ned', (1.0, 2.0)),
    (VehicleSetup, 'initial_state', (0.0,) * 9),
    (VehicleSetup, 'initial_state', (0.0, 0.0, 0.0, 1.5) + (0.0,) * 6),
    (VehicleSetup, 'physics_rate', 0.0),
    (VehicleSetup, 'physics_rate', math.inf),
    (VehicleSetup, 'current_schedule', ((0.0, 0.1, 0.0, 0.0),)),
    (VehicleSetup, 'current_schedule', ((10.0, 0.1, 0.0, 0.0), (10.0, 0.2, 0.0, 0.0))),
    (VehicleSetup, 'current_schedule', ((10.0, 0.1, math.nan, 0.0),)),
    (VehicleSetup, 'current_schedule', ((10.0, 0.1, 0.0),)),
    (VehicleSetup, 'current_schedule', ()),
    (RunSettings, 'surge_speed', math.nan),
    (RunSettings, 'surge_speed', 'fast'),
    (RunSettings, 'guidance_rate', -10.0),
    (RunSettings, 'max_duration', 0.0),
    (RunSettings, 'max_duration', math.inf),
    (RunSettings, 'stop_on_complete', 'yes'),
    (RunSettings, 'convergence_threshold', 0.0),
    (RunSettings, 'velocity_feedback', 'gps'),
]


def test_every_settings_field_has_an_invalid_case():
    assert set(INVALID_GUIDANCE) == {f.name for f in fields(GuidanceConfig)}
    for group in (VehicleSetup, RunSettings):
        tested = {name for cls, name, _ in INVALID_SETTINGS if cls is group}
        assert tested == {f.name for f in fields(group)}, group.__name__


@pytest.mark.parametrize('name', sorted(INVALID_GUIDANCE))
def test_run_mission_refuses_each_invalid_guidance_field_by_name(name):
    value = INVALID_GUIDANCE[name]
    with pytest.raises(ValueError) as error:
        run_mission(LINE, guidance=GuidanceConfig(**{name: value}))
    assert name in str(error.value) and repr(value) in str(error.value)


@pytest.mark.parametrize('group, name, value', INVALID_SETTINGS,
                         ids=[f'{c.__name__}.{n}={v!r}' for c, n, v in INVALID_SETTINGS])
def test_settings_refuse_each_invalid_field_by_name(group, name, value):
    with pytest.raises(ValueError) as error:
        group(**{name: value})
    message = str(error.value)
    assert message.startswith(f'{group.__name__}.{name}')      # the reason leads with it
    if isinstance(value, (float, str)):
        assert repr(value) in message


def test_physics_rate_must_be_a_whole_multiple_of_the_guidance_rate():
    with pytest.raises(ValueError, match=r'^VehicleSetup\.physics_rate \(50\.0 Hz\) must be a '
                       r'whole multiple of RunSettings\.guidance_rate \(7\.0 Hz\)$'):
        MissionSpec(LINE, vehicle=VehicleSetup(physics_rate=50.0),
                    run=RunSettings(guidance_rate=7.0))


@pytest.mark.parametrize('name, value', [('guidance', {'mode': 'coupled'}),
                                         ('vehicle', RunSettings()),
                                         ('run', VehicleSetup())])
def test_mission_spec_refuses_a_group_of_the_wrong_type(name, value):
    with pytest.raises(ValueError, match=f'MissionSpec.{name} must be'):
        MissionSpec(LINE, **{name: value})


def test_vehicle_setup_normalises_numbers_to_floats_and_vectors_to_tuples():
    setup = VehicleSetup(current_ned=[0, 1, 0], physics_rate=np.int64(40),
                         current_schedule=[[10, 0, 0, 0]])
    assert type(setup.physics_rate) is float and setup.physics_rate == 40.0
    assert setup.current_ned == (0.0, 1.0, 0.0) and type(setup.current_ned[1]) is float
    assert setup.current_schedule == ((10.0, 0.0, 0.0, 0.0),)
    assert setup == VehicleSetup(current_ned=(0.0, 1.0, 0.0), physics_rate=40.0,
                                 current_schedule=((10.0, 0.0, 0.0, 0.0),))


def test_run_settings_normalise_numbers_to_floats_and_allow_a_zero_surge():
    run = RunSettings(surge_speed=0, guidance_rate=np.int64(10), max_duration=100,
                      convergence_threshold=np.float32(2.0))
    values = (run.surge_speed, run.guidance_rate, run.max_duration, run.convergence_threshold)
    assert values == (0.0, 10.0, 100.0, 2.0) and {type(v) for v in values} == {float}


@pytest.mark.parametrize('field, value, reason', [
    ('surge_speed', math.nan, 'a finite speed (m/s), got nan'),
    ('guidance_rate', -1.0, 'a finite rate > 0 Hz, got -1.0'),
    ('max_duration', 0.0, 'a finite time (s) > 0, got 0.0'),
    ('convergence_threshold', 0.0, 'a finite distance (m) > 0, got 0.0'),
    ('stop_on_complete', 'yes', "a bool, got 'yes'"),
    ('velocity_feedback', 'gps', "one of ground, water, none, got 'gps'"),
])
def test_run_settings_refusals_give_the_unit_and_the_value(field, value, reason):
    with pytest.raises(ValueError) as refused:
        RunSettings(**{field: value})
    assert str(refused.value) == f'RunSettings.{field} must be {reason}'


def test_vehicle_setup_refuses_parameters_of_the_wrong_type_and_says_how_to_make_them():
    with pytest.raises(ValueError) as refused:
        VehicleSetup(params={'mass': 30.0})
    assert str(refused.value) == ('VehicleSetup.params must be an instance of '
                                  'VehicleParameters (e.g. vehicle.remus100()), '
                                  "got {'mass': 30.0}")


def test_a_path_the_guidance_would_refuse_fails_where_the_spec_is_built():
    base = MissionSpec(LINE)
    with pytest.raises(PathRejected) as error:
        replace(base, waypoints=[[0.0, 0.0, 0.0], [2.0, 0.0, 0.0]])   # R = 3 m
    assert error.value.reason == 'acceptance_radius_too_large'
    with pytest.raises(PathRejected):
        MissionSpec([[0.0, 0.0, 0.0], [1.0, 2.0]])
    # one waypoint is a path once the start position is prepended
    start = MissionSpec([[50.0, 0.0, 0.0]], guidance=GuidanceConfig(
        start_from_current_position=True), vehicle=VehicleSetup(initial_state=_start()))
    assert start.waypoints == ((50.0, 0.0, 0.0),)


# ------------------------------------------------------------------ pickling


def test_mission_spec_pickles_to_an_equal_spec():
    spec = MissionSpec(
        np.array([[0.0, 0.0, 0.0], [80.0, 10.0, 5.0]]),
        guidance=GuidanceConfig(lookahead_horizontal=5.0, representation='euler',
                                end_behavior='extrapolate'),
        vehicle=VehicleSetup(params=vehicle.remus100(max_pitch=1.2),
                             gains=AutopilotGains(kp_pitch=30.0), current_ned=(0.1, 0.2, 0.0),
                             initial_state=_start(y=3.0), physics_rate=100.0),
        run=RunSettings(surge_speed=1.2, guidance_rate=20.0, max_duration=50.0,
                        stop_on_complete=False, convergence_threshold=0.5))
    copy = pickle.loads(pickle.dumps(spec))
    assert copy == spec and copy is not spec
    assert copy.waypoints == ((0.0, 0.0, 0.0), (80.0, 10.0, 5.0))
    result = run_mission(copy.waypoints, guidance=copy.guidance, vehicle=copy.vehicle,
                         run=copy.run)
    again = pickle.loads(pickle.dumps(result))
    np.testing.assert_array_equal(again.position, result.position)
    assert again.spec == spec
