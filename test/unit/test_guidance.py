"""Tests of the Guidance object: path manager + LOS law dispatch (no ROS)."""

from dataclasses import replace
import math

import numpy as np
import pytest

from quatlos_ros.guidance import Guidance, GuidanceConfig
from quatlos_ros.guidance import guidance as guidance_module
from quatlos_ros.guidance import los
from quatlos_ros.guidance import path as path_module
from quatlos_ros.guidance import quaternion as quat
from quatlos_ros.guidance.path import PathRejected, PathState

PATH = [[0.0, 0.0, 0.0], [100.0, 0.0, 10.0], [100.0, 100.0, 10.0]]


def _rng_state(rng):
    p = rng.normal(0.0, 20.0, 3) + np.array([30.0, 0.0, 3.0])
    vel = (1.5 + rng.normal(0.0, 0.1), rng.normal(0.0, 0.2), rng.normal(0.0, 0.2))
    att = quat.from_yaw_pitch(rng.uniform(-0.5, 0.5), rng.uniform(-0.3, 0.3))
    return tuple(p), vel, att


def test_default_config_is_valid():
    assert GuidanceConfig().validate() == []


def test_end_behaviors_are_the_path_managers_one_definition():
    assert guidance_module.END_BEHAVIORS is path_module.END_BEHAVIORS
    for end_behavior in path_module.END_BEHAVIORS:
        assert GuidanceConfig(end_behavior=end_behavior).validate() == []


@pytest.mark.parametrize('field, value', [
    ('mode', 'diagonal'), ('end_behavior', 'loop'), ('representation', 'rpy'),
    ('lookahead_horizontal', 0.0), ('lookahead_horizontal', -1.0),
    ('lookahead_vertical', float('nan')), ('acceptance_radius', float('inf')),
    ('acceptance_radius', 'three'), ('min_speed', -0.1), ('compensate_sideslip', 1),
])
def test_invalid_setting_is_named_in_the_reason(field, value):
    cfg = GuidanceConfig(**{field: value})
    reasons = cfg.validate()
    assert len(reasons) == 1 and field in reasons[0]
    with pytest.raises(ValueError, match=field):
        Guidance(cfg)


NUMBER_BOUNDS = [
    ('lookahead_horizontal', 0.0, 'distance > 0 m'),
    ('lookahead_vertical', -2.0, 'distance > 0 m'),
    ('acceptance_radius', float('nan'), 'distance > 0 m'),
    ('lookahead_horizontal_min', 0.0, 'distance > 0 m'),
    ('lookahead_vertical_min', float('inf'), 'distance > 0 m'),
    ('min_speed', -0.1, 'speed >= 0 m/s'),
    ('ilos_kappa_horizontal', -0.38, 'gain >= 0 m/s'),
    ('ilos_kappa_vertical', float('inf'), 'gain >= 0 m/s'),
    ('alos_gamma_horizontal', -0.006, 'gain >= 0 1/(m s)'),
    ('alos_gamma_vertical', float('nan'), 'gain >= 0 1/(m s)'),
    ('lookahead_horizontal_decay', -0.1, 'rate >= 0 1/m^2'),
    ('lookahead_vertical_decay', -0.1, 'rate >= 0 1/m^2'),
    ('turn_radius', -10.0, 'distance >= 0 m'),
    ('command_filter_bandwidth', -1.0, 'bandwidth >= 0 rad/s'),
    ('alos_max_estimate', 0.0, 'angle > 0 rad'),
    ('alos_projection_margin', -0.02, 'angle > 0 rad'),
    ('max_integration_step', 0.0, 'time > 0 s'),
]


@pytest.mark.parametrize('field, value, bound', NUMBER_BOUNDS,
                         ids=[field for field, _, _ in NUMBER_BOUNDS])
def test_a_number_out_of_range_is_refused_with_its_quantity_bound_and_unit(field, value,
                                                                           bound):
    # The reason guidance_node gives for refusing the parameter: one form for every number.
    assert GuidanceConfig(**{field: value}).validate() == [
        f'{field} must be a finite {bound}; got {value!r}']


def test_configure_refuses_invalid_and_keeps_old_settings():
    g = Guidance(GuidanceConfig(lookahead_horizontal=5.0))
    with pytest.raises(ValueError):
        g.configure(GuidanceConfig(lookahead_horizontal=-5.0))
    assert g.config.lookahead_horizontal == 5.0


def test_configure_refuses_radius_larger_than_shortest_segment_of_current_path():
    g = Guidance(GuidanceConfig(acceptance_radius=2.0))
    g.set_path([[0, 0, 0], [10, 0, 0], [10, 5, 0]])
    with pytest.raises(ValueError):
        g.configure(GuidanceConfig(acceptance_radius=6.0))
    assert g.config.acceptance_radius == 2.0
    g.configure(GuidanceConfig(acceptance_radius=4.0))
    assert g.config.acceptance_radius == 4.0


def test_idle_guidance_commands_nothing():
    g = Guidance()
    assert g.state is PathState.IDLE
    assert g.step((0.0, 0.0, 0.0)) is None


@pytest.mark.parametrize('mode', ['coupled', 'horizontal', 'vertical'])
def test_step_equals_the_library_law_of_the_mode(mode):
    cfg = GuidanceConfig(mode=mode, lookahead_horizontal=7.0, lookahead_vertical=9.0)
    g = Guidance(cfg)
    g.set_path(PATH, position=(0.0, 0.0, 0.0))
    rng = np.random.default_rng(3)
    for _ in range(200):
        p, vel, att = _rng_state(rng)
        out = g.step(p, vel, att)
        wp_from, wp_to = out.wp_from, out.wp_to
        if mode == 'coupled':
            ref = los.coupled(p, wp_from, wp_to, 7.0, 9.0, vel, att)
        elif mode == 'horizontal':
            ref = los.horizontal(p, wp_from, wp_to, 7.0, vel, attitude=att)
        else:
            ref = los.vertical(p, wp_from, wp_to, 9.0, vel, attitude=att)
        if out.state is PathState.FOLLOWING:
            assert out.quaternion == pytest.approx(ref.quaternion, abs=1e-15)
        assert out.cross_track_error == pytest.approx(ref.cross_track_error, abs=1e-12)
        assert out.vertical_track_error == pytest.approx(ref.vertical_track_error,
                                                         abs=1e-12)


@pytest.mark.parametrize('mode', ['coupled', 'horizontal', 'vertical'])
def test_euler_representation_matches_quaternion_up_to_rounding(mode):
    # Unequal lookaheads: each plane law must be given its own plane's Delta.
    rng = np.random.default_rng(5)
    cfg = GuidanceConfig(mode=mode, lookahead_horizontal=7.0, lookahead_vertical=9.0)
    gq = Guidance(cfg)
    ge = Guidance(replace(cfg, representation='euler'))
    for g in (gq, ge):
        g.set_path(PATH, position=(0.0, 0.0, 0.0))
    for _ in range(200):
        p, vel, att = _rng_state(rng)
        a, b = gq.step(p, vel, att), ge.step(p, vel, att)
        assert np.allclose(a.quaternion, b.quaternion, atol=1e-12)
        assert a.segment == b.segment


def test_stop_at_the_end_holds_the_last_azimuth_level():
    g = Guidance(GuidanceConfig(end_behavior='stop', acceptance_radius=2.0))
    g.set_path([[0, 0, 0], [20, 0, 0], [20, 20, 5]])
    out = g.step((20.5, 21.0, 6.0), (1.5, 0.0, 0.0), quat.IDENTITY)
    assert out.state is PathState.COMPLETE
    psi, theta = quat.to_yaw_pitch(out.quaternion)
    assert psi == pytest.approx(math.pi / 2, abs=1e-12)
    assert theta == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize('attitude, heading', [(quat.from_yaw_pitch(1.0, 0.3), 1.0),
                                               (None, 0.0)], ids=['attitude', 'none'])
def test_stop_after_a_vertical_last_segment_holds_the_vehicles_heading_level(
        attitude, heading):
    g = Guidance(GuidanceConfig(end_behavior='stop', acceptance_radius=2.0))
    g.set_path([[0, 0, 0], [20, 0, 0], [20, 0, 20]])
    out = g.step((20.0, 0.5, 20.5), (1.5, 0.0, 0.0), attitude)
    assert out.state is PathState.COMPLETE
    psi, theta = quat.to_yaw_pitch(out.quaternion)
    assert psi == pytest.approx(heading, abs=1e-12)
    assert theta == pytest.approx(0.0, abs=1e-12)


def test_extrapolate_at_the_end_keeps_following_the_last_line():
    cfg = GuidanceConfig(end_behavior='extrapolate', acceptance_radius=2.0)
    g = Guidance(cfg)
    g.set_path([[0, 0, 0], [20, 0, 0]])
    out = g.step((40.0, 5.0, 0.0))
    assert out.state is PathState.COMPLETE
    ref = los.coupled((40.0, 5.0, 0.0), (0, 0, 0), (20, 0, 0), cfg.lookahead_horizontal,
                      cfg.lookahead_vertical)
    assert out.quaternion == pytest.approx(ref.quaternion, abs=1e-15)
    # Starboard of a north-going line: steer to port, i.e. psi_d < 0.
    assert quat.yaw(out.quaternion) < 0.0


def test_rejected_path_keeps_the_previous_one():
    g = Guidance()
    g.set_path(PATH)
    with pytest.raises(PathRejected):
        g.set_path([[0, 0, 0], [float('nan'), 0, 0]])
    assert np.array_equal(g.waypoints, np.array(PATH))


def test_reset_goes_idle():
    g = Guidance()
    g.set_path(PATH)
    g.reset()
    assert g.state is PathState.IDLE and g.step((0.0, 0.0, 0.0)) is None


U_PATH = [[0.0, 0.0, 5.0], [60.0, 0.0, 5.0], [60.0, 40.0, 5.0], [0.0, 40.0, 5.0]]


def test_path_given_before_any_position_is_anchored_by_projection_on_first_step():
    """A restarted guidance gets the path before odometry: it resumes where the vehicle is."""
    g = Guidance()
    g.set_path(U_PATH)                         # no position known yet
    assert g.progress.segment == 0
    out = g.step((30.0, 41.0, 5.0))            # halfway along the third leg
    assert out.segment == 2
    cfg = GuidanceConfig()
    ref = los.coupled((30.0, 41.0, 5.0), U_PATH[2], U_PATH[3], cfg.lookahead_horizontal,
                      cfg.lookahead_vertical)
    assert out.quaternion == pytest.approx(ref.quaternion, abs=1e-15)


def test_path_given_before_any_position_is_anchored_by_prepending_when_asked():
    g = Guidance(GuidanceConfig(start_from_current_position=True,
                                select_segment_by_projection=False))
    g.set_path(U_PATH)
    out = g.step((-20.0, -20.0, 0.0))
    assert out.wp_from == pytest.approx((-20.0, -20.0, 0.0))
    assert out.wp_to == pytest.approx(tuple(U_PATH[0]))
    assert len(g.waypoints) == len(U_PATH) + 1


def test_anchoring_happens_once_only():
    g = Guidance()
    g.set_path(U_PATH)
    g.step((30.0, 41.0, 5.0))
    # Later steps follow the switching rules; no new projection jumps back to leg 0.
    assert g.step((1.0, 0.5, 5.0)).segment == 2


@pytest.mark.parametrize('law', ['los', 'ilos', 'alos'])
@pytest.mark.parametrize('mode', ['coupled', 'horizontal', 'vertical'])
def test_step_compensates_the_measured_body_velocity(mode, law):
    # On a level north-going path, on the line, level: the command is the compensation
    # alone, psi_d = -beta = -atan2(v, u) and theta_d = alpha = atan2(w, u) (MATH.md §4),
    # with every law (its estimates start at zero) and only as the settings ask.
    u, v, w = 1.5, 0.3, 0.1
    on = Guidance(GuidanceConfig(mode=mode, law=law))
    off = Guidance(GuidanceConfig(mode=mode, law=law, compensate_sideslip=False,
                                  compensate_angle_of_attack=False))
    for g in (on, off):
        g.set_path([[0.0, 0.0, 5.0], [100.0, 0.0, 5.0]], position=(0.0, 0.0, 5.0))
    psi, theta = quat.to_yaw_pitch(on.step((30.0, 0.0, 5.0), (u, v, w), quat.IDENTITY)
                                   .quaternion)
    assert psi == pytest.approx(0.0 if mode == 'vertical' else -math.atan2(v, u), abs=1e-12)
    assert theta == pytest.approx(0.0 if mode == 'horizontal' else math.atan2(w, u),
                                  abs=1e-12)
    plain = off.step((30.0, 0.0, 5.0), (u, v, w), quat.IDENTITY).quaternion
    assert quat.to_yaw_pitch(plain) == pytest.approx((0.0, 0.0), abs=1e-12)


def test_extrapolate_past_a_diving_last_segment_keeps_diving_and_steering_to_it():
    # Last segment heads east and dives 45 deg; the vehicle is past its end, 4 m to
    # starboard (south) of the extended line and on its depth.
    waypoints = [[0.0, 0.0, 0.0], [0.0, 20.0, 20.0]]
    position = (-4.0, 40.0, 40.0)
    extrapolate = Guidance(GuidanceConfig(end_behavior='extrapolate', acceptance_radius=2.0))
    stop = Guidance(GuidanceConfig(end_behavior='stop', acceptance_radius=2.0))
    for g in (extrapolate, stop):
        g.set_path(waypoints)
    ahead = extrapolate.step(position)
    held = stop.step(position)
    assert ahead.state is held.state is PathState.COMPLETE
    assert ahead.cross_track_error == pytest.approx(4.0)
    psi, theta = quat.to_yaw_pitch(ahead.quaternion)
    assert psi == pytest.approx(math.pi / 2 - math.atan(4.0 / 8.0), abs=1e-12)  # to port
    assert theta == pytest.approx(-math.pi / 4, abs=1e-12)                    # still diving
    assert quat.to_yaw_pitch(held.quaternion) == pytest.approx((math.pi / 2, 0.0), abs=1e-12)


# ---------------------------------------------------------------------------------------
# settings reach the path manager and the law


def test_field_names_are_the_settings_in_declaration_order():
    # guidance_node declares one parameter per name, in this order (docs/DESIGN.md).
    assert GuidanceConfig.field_names() == (
        'mode', 'lookahead_horizontal', 'lookahead_vertical', 'acceptance_radius',
        'compensate_sideslip', 'compensate_angle_of_attack', 'end_behavior',
        'start_from_current_position', 'select_segment_by_projection', 'representation',
        'min_speed', 'law', 'ilos_kappa_horizontal', 'ilos_kappa_vertical',
        'alos_gamma_horizontal', 'alos_gamma_vertical', 'alos_max_estimate',
        'alos_projection_margin', 'max_integration_step', 'lookahead_horizontal_min',
        'lookahead_vertical_min', 'lookahead_horizontal_decay', 'lookahead_vertical_decay',
        'turn_radius', 'command_filter_bandwidth')


def test_small_positive_distances_and_zero_min_speed_are_valid():
    cfg = GuidanceConfig(lookahead_horizontal=0.5, lookahead_vertical=1.0,
                         acceptance_radius=0.25, min_speed=0.0)
    assert cfg.validate() == []


def test_reasons_list_the_allowed_values_and_are_joined_in_one_error():
    cfg = GuidanceConfig(mode='spiral', lookahead_vertical=0.0)
    assert cfg.validate() == [
        "mode must be one of coupled, horizontal, vertical; got 'spiral'",
        'lookahead_vertical must be a finite distance > 0 m; got 0.0']
    message = '; '.join(cfg.validate())
    with pytest.raises(ValueError) as error:
        Guidance(cfg)
    assert str(error.value) == message
    with pytest.raises(ValueError) as error:
        Guidance().configure(cfg)
    assert str(error.value) == message


def test_horizontal_mode_switches_on_horizontal_geometry_from_the_start_and_after_configure():
    # 1.5 m short of p_1 in x, y but 20 m above it: planar switching only.
    dive = [[0.0, 0.0, 0.0], [20.0, 0.0, 20.0], [20.0, 20.0, 20.0]]
    position = (18.5, 0.0, 0.0)
    # Sharp corners: the switching rule of MATH.md §6 itself, no fillet.
    horizontal = Guidance(GuidanceConfig(mode='horizontal', acceptance_radius=2.0,
                                         turn_radius=0.0))
    coupled = Guidance(GuidanceConfig(mode='coupled', acceptance_radius=2.0, turn_radius=0.0))
    for g in (horizontal, coupled):
        g.set_path(dive, position=(0.0, 0.0, 0.0))
    assert horizontal.step(position).segment == 1
    assert coupled.step(position).segment == 0
    coupled.configure(GuidanceConfig(mode='horizontal', acceptance_radius=2.0, turn_radius=0.0))
    assert coupled.step(position).segment == 1
    horizontal.reset()
    horizontal.configure(GuidanceConfig(mode='vertical', acceptance_radius=2.0, turn_radius=0.0))
    horizontal.set_path(dive, position=(0.0, 0.0, 0.0))
    assert horizontal.step(position).segment == 0


def test_configure_changes_the_law_in_use():
    g = Guidance(GuidanceConfig(lookahead_horizontal=8.0))
    g.set_path(PATH, position=(0.0, 0.0, 0.0))
    p = (30.0, 5.0, 3.0)
    g.configure(GuidanceConfig(lookahead_horizontal=2.0, lookahead_vertical=3.0))
    expected = los.coupled(p, PATH[0], PATH[1], 2.0, 3.0)
    assert g.step(p).quaternion == expected.quaternion


def test_select_segment_by_projection_is_honoured_when_the_position_is_known():
    for select, segment in ((True, 2), (False, 0)):
        g = Guidance(GuidanceConfig(select_segment_by_projection=select))
        g.set_path(U_PATH, position=(30.0, 41.0, 5.0))
        assert g.progress.segment == segment


def test_a_path_given_with_a_position_is_never_anchored_again():
    # Set on leg 2; the first step is near leg 0: no projection may take it back there.
    g = Guidance()
    g.set_path(U_PATH, position=(30.0, 41.0, 5.0))
    assert g.step((1.0, 0.5, 5.0)).segment == 2
    prepend = Guidance(GuidanceConfig(start_from_current_position=True))
    prepend.set_path(U_PATH, position=(-10.0, 0.0, 5.0))
    prepend.step((-5.0, 30.0, 5.0))
    np.testing.assert_array_equal(prepend.waypoints[0], (-10.0, 0.0, 5.0))


def test_step_reports_the_path_state_with_the_command():
    g = Guidance(GuidanceConfig(acceptance_radius=2.0, turn_radius=0.0))     # a sharp corner
    g.set_path(PATH, position=(0.0, 0.0, 0.0))
    position = (99.0, 1.0, 10.0)             # abreast of p_1: switches onto segment 1
    out = g.step(position)
    cmd = los.coupled(position, PATH[1], PATH[2], 8.0, 8.0)
    assert out.switched is True and out.segment == 1 and out.num_segments == 2
    assert out.along_track_error == cmd.along_track_error
    assert out.distance_to_go == pytest.approx(100.0 - 1.0)
    assert out.los_point == cmd.los_point
    later = g.step((99.0, 2.0, 10.0))
    assert later.switched is False and later.distance_to_go == pytest.approx(98.0)


@pytest.mark.parametrize('law', ['los', 'ilos', 'alos'])
@pytest.mark.parametrize('mode', ['coupled', 'horizontal', 'vertical'])
def test_min_speed_of_the_config_applies_in_every_mode(mode, law):
    slow = (0.5, 0.2, 0.2)                   # 0.54 m/s: compensated at 0.05, not at 1.0
    g = Guidance(GuidanceConfig(mode=mode, law=law, min_speed=1.0))
    plain = Guidance(GuidanceConfig(mode=mode, law=law))
    for guidance in (g, plain):
        guidance.set_path(PATH, position=(0.0, 0.0, 0.0))
    p = (30.0, 1.0, 4.0)
    assert g.step(p, slow, quat.IDENTITY).quaternion == g.step(p).quaternion
    assert plain.step(p, slow, quat.IDENTITY).quaternion != plain.step(p).quaternion


VERTICAL_LAST = [[0.0, 0.0, 0.0], [20.0, 0.0, 0.0], [20.0, 0.0, 30.0]]


@pytest.mark.parametrize('mode', ['coupled', 'horizontal', 'vertical'])
@pytest.mark.parametrize('representation', ['quaternion', 'euler'])
def test_on_a_vertical_segment_every_mode_takes_the_heading_from_the_attitude(
        mode, representation):
    # On the vertical leg, 3 m to starboard of a vehicle heading east: y_e = +3 whatever
    # the mode and the representation (the Euler law itself has no azimuth there).
    g = Guidance(GuidanceConfig(mode=mode, representation=representation,
                                acceptance_radius=2.0))
    g.set_path(VERTICAL_LAST, position=(0.0, 0.0, 0.0))
    g.step((19.5, 0.0, 0.0))
    east = quat.from_yaw_pitch(math.pi / 2, 0.0)
    out = g.step((17.0, 0.0, 10.0), (1.0, 0.0, 0.0), east)
    assert out.segment == 1
    assert out.cross_track_error == pytest.approx(3.0)


@pytest.mark.parametrize('mode', ['coupled', 'horizontal', 'vertical'])
@pytest.mark.parametrize('compensate, min_speed', [(True, 0.05), (False, 0.05), (True, 2.0)])
def test_euler_representation_is_the_euler_law_converted(mode, compensate, min_speed):
    g = Guidance(GuidanceConfig(mode=mode, representation='euler', min_speed=min_speed,
                                compensate_sideslip=compensate,
                                compensate_angle_of_attack=compensate))
    g.set_path(PATH, position=(0.0, 0.0, 0.0))
    p, vel, att = (30.0, 4.0, 1.0), (1.5, 0.1, 0.05), quat.from_yaw_pitch(0.2, 0.05)
    out = g.step(p, vel, att)
    args = (p, PATH[0], PATH[1])
    kwargs = {'min_speed': min_speed}
    if mode == 'coupled':
        euler = los.euler_coupled(*args, 8.0, 8.0, vel, att, compensate_sideslip=compensate,
                                  compensate_angle_of_attack=compensate, **kwargs)
        trig_free = los.coupled(*args, 8.0, 8.0, vel, att, compensate_sideslip=compensate,
                                compensate_angle_of_attack=compensate, **kwargs)
    else:
        plane = getattr(los, f'euler_{mode}')
        euler = plane(*args, 8.0, vel, compensate=compensate, **kwargs)
        trig_free = getattr(los, mode)(*args, 8.0, vel, compensate=compensate, **kwargs)
    assert out.quaternion == quat.from_yaw_pitch(*euler)
    assert np.allclose(out.quaternion, trig_free.quaternion, atol=1e-12)


@pytest.mark.parametrize('azimuth', [0.5, -2.0])
def test_stop_holds_the_azimuth_of_a_sloped_last_segment_level(azimuth):
    end = (40.0 * math.cos(azimuth), 40.0 * math.sin(azimuth), 30.0)   # diving
    g = Guidance(GuidanceConfig(end_behavior='stop', acceptance_radius=2.0))
    g.set_path([[0.0, 0.0, 0.0], end], position=(0.0, 0.0, 0.0))
    out = g.step(end)
    assert out.state is PathState.COMPLETE
    psi, theta = quat.to_yaw_pitch(out.quaternion)
    assert psi == pytest.approx(azimuth, abs=1e-12) and theta == pytest.approx(0.0, abs=1e-12)


def test_stop_after_a_vertical_last_segment_holds_the_current_heading_or_north():
    g = Guidance(GuidanceConfig(end_behavior='stop', acceptance_radius=2.0))
    g.set_path(VERTICAL_LAST, position=(0.0, 0.0, 0.0))
    g.step((20.0, 0.0, 0.0))
    heading = quat.from_yaw_pitch(1.2, -0.4)
    out = g.step((20.0, 0.0, 30.0), None, heading)
    assert out.state is PathState.COMPLETE
    assert quat.to_yaw_pitch(out.quaternion) == pytest.approx((1.2, 0.0), abs=1e-12)
    north = g.step((20.0, 0.0, 31.0)).quaternion
    assert north == pytest.approx((1.0, 0.0, 0.0, 0.0), abs=1e-15)


SLOPE = [[0.0, 0.0, 0.0], [40.0, 30.0, 10.0], [40.0, 80.0, 10.0]]


def test_the_along_track_error_is_the_laws_on_lines_and_the_turns_on_fillets():
    # sloped 3-D segments: the law's x_e (in the rotated frame) and the manager's
    # projection are computed differently; the output takes each where it is defined
    g = Guidance(GuidanceConfig(turn_radius=12.0))
    g.set_path(SLOPE, (0.0, 0.0, 0.0))
    turned = straight = 0
    for k in range(70):
        p = (min(1.0 * k, 40.0) + 0.3, 0.75 * k + 0.4, min(0.25 * k, 10.0) + 0.2)
        out = g.step(p)
        if out.turning:
            turned += 1
            assert out.along_track_error == g.progress.along_track_error
        else:
            straight += 1
            law = los.coupled(p, out.track_from, out.track_to, out.lookahead_horizontal,
                              out.lookahead_vertical)
            assert out.along_track_error == law.along_track_error
    assert turned and straight


def test_the_flown_path_is_the_path_managers_with_points_a_metre_apart_by_default():
    corner = [[0.0, 0.0, 0.0], [50.0, 0.0, 0.0], [50.0, 50.0, 0.0]]
    g = Guidance(GuidanceConfig(turn_radius=10.0))
    g.set_path(corner, (0.0, 0.0, 0.0))
    manager = path_module.PathManager(3.0, turn_radius=10.0)
    manager.set_path(corner)
    np.testing.assert_array_equal(g.flown_path(), manager.flown_path(1.0))
