"""
Sideslip and angle-of-attack compensation at its edges, in every form of the laws (MATH.md §4).

beta = atan2(v, u cos theta + w sin theta) and alpha = atan2(w, u), each taken as zero
below ``min_speed``. Checked here where a careless implementation differs: exactly at
``min_speed`` (compensated), a zero velocity with ``min_speed = 0`` (not compensated, no
NaN), pure sway and pure heave (+-90 deg), going astern (180 deg), and no attitude (level).
Scalar quaternion laws, their batch forms and the Euler reference laws must all agree.
"""

import math

import numpy as np
import pytest
from quatlos_ros.guidance import los
from quatlos_ros.guidance import quaternion as quat

ON_PATH = ((30.0, 0.0, 10.0), (0.0, 0.0, 10.0), (100.0, 0.0, 10.0))   # level, north


def _forms(velocity, min_speed, attitude=None):
    """Return (psi_d, theta_d) of every coupled form for a vehicle on a level north path."""
    p, a, b = ON_PATH
    scalar = los.coupled(p, a, b, 8.0, 8.0, velocity, attitude, min_speed=min_speed)
    batch = los.coupled_batch(np.array([p]), a, b, 8.0, 8.0, np.array([velocity]),
                              None if attitude is None else np.array([attitude]),
                              min_speed=min_speed)
    euler = los.euler_coupled(p, a, b, 8.0, 8.0, velocity, attitude, min_speed=min_speed)
    euler_batch = los.euler_coupled_batch(np.array([p]), a, b, 8.0, 8.0,
                                          np.array([velocity]),
                                          None if attitude is None else np.array([attitude]),
                                          min_speed=min_speed)
    return {'scalar': quat.to_yaw_pitch(scalar.quaternion),
            'batch': quat.to_yaw_pitch(batch.quaternion[0]),
            'euler': euler,
            'euler batch': (float(euler_batch[0][0]), float(euler_batch[1][0]))}


def _plane_forms(velocity, min_speed):
    """Return psi_d of the horizontal law and theta_d of the vertical law, scalar and batch."""
    p, a, b = ON_PATH
    rows, vel = np.array([p]), np.array([velocity])
    return {
        'horizontal': quat.yaw(los.horizontal(p, a, b, 8.0, velocity,
                                              min_speed=min_speed).quaternion),
        'horizontal batch': quat.yaw(los.horizontal_batch(rows, a, b, 8.0, vel,
                                                          min_speed=min_speed).quaternion[0]),
        'euler horizontal': los.euler_horizontal(p, a, b, 8.0, velocity,
                                                 min_speed=min_speed)[0],
    }, {
        'vertical': quat.pitch(los.vertical(p, a, b, 8.0, velocity,
                                            min_speed=min_speed).quaternion),
        'vertical batch': quat.pitch(los.vertical_batch(rows, a, b, 8.0, vel,
                                                        min_speed=min_speed).quaternion[0]),
        'euler vertical': los.euler_vertical(p, a, b, 8.0, velocity, min_speed=min_speed)[1],
    }


def _wrapped(a, b):
    return abs(math.atan2(math.sin(a - b), math.cos(a - b)))


@pytest.mark.parametrize('velocity, psi, theta', [
    ((3.0, 4.0, 0.0), -math.atan2(4.0, 3.0), 0.0),    # |(u, v)| = 5 = min_speed exactly
    ((3.0, 0.0, 4.0), 0.0, math.atan2(4.0, 3.0)),     # |(u, w)| = 5 = min_speed exactly
])
def test_a_speed_exactly_at_min_speed_is_compensated(velocity, psi, theta):
    for name, (psi_d, theta_d) in _forms(velocity, 5.0).items():
        assert _wrapped(psi_d, psi) <= 1e-12, name
        assert theta_d == pytest.approx(theta, abs=1e-12), name
    headings, pitches = _plane_forms(velocity, 5.0)
    for name, psi_d in headings.items():
        assert _wrapped(psi_d, math.atan2(-velocity[1], velocity[0])) <= 1e-12, name
    for name, theta_d in pitches.items():
        assert theta_d == pytest.approx(math.atan2(velocity[2], velocity[0]), abs=1e-12), name
    # Just below min_speed: nothing is compensated.
    slower = tuple(math.nextafter(c, 0.0) for c in velocity)
    for name, (psi_d, theta_d) in _forms(slower, 5.0).items():
        assert psi_d == pytest.approx(0.0, abs=1e-12) and theta_d == pytest.approx(
            0.0, abs=1e-12), name


def test_a_zero_velocity_with_min_speed_zero_compensates_nothing():
    for name, (psi_d, theta_d) in _forms((0.0, 0.0, 0.0), 0.0).items():
        assert psi_d == 0.0 and theta_d == pytest.approx(0.0, abs=1e-15), name
    headings, pitches = _plane_forms((0.0, 0.0, 0.0), 0.0)
    for name, angle in {**headings, **pitches}.items():
        assert angle == pytest.approx(0.0, abs=1e-15), name


@pytest.mark.parametrize('velocity, beta, alpha', [
    ((0.0, 0.6, 0.0), math.pi / 2, 0.0),        # pure sway to starboard
    ((0.0, 1.0, 0.0), math.pi / 2, 0.0),        # at exactly 1 m/s
    ((0.0, -0.6, 0.0), -math.pi / 2, 0.0),      # pure sway to port
    ((-0.6, 0.0, 0.0), math.pi, math.pi),       # astern
])
def test_pure_sway_and_going_astern_give_the_full_angles(velocity, beta, alpha):
    headings, _ = _plane_forms(velocity, 0.05)
    for name, psi_d in headings.items():
        assert _wrapped(psi_d, -beta) <= 1e-12, name
    p, a, b = ON_PATH
    expected = quat.from_yaw_pitch(-beta, alpha)
    for name, q in (('scalar', los.coupled(p, a, b, 8.0, 8.0, velocity).quaternion),
                    ('batch', los.coupled_batch(np.array([p]), a, b, 8.0, 8.0,
                                                np.array([velocity])).quaternion[0]),
                    ('euler', quat.from_yaw_pitch(*los.euler_coupled(p, a, b, 8.0, 8.0,
                                                                     velocity)))):
        q = np.asarray(q)
        assert min(np.abs(q - expected).max(), np.abs(q + expected).max()) <= 1e-12, name


def test_pure_heave_gives_a_right_angle_of_attack():
    _, pitches = _plane_forms((0.0, 0.0, 0.6), 0.05)
    for name, theta_d in pitches.items():
        assert _wrapped(theta_d, math.pi / 2) <= 1e-12, name


def test_without_attitude_the_sideslip_is_taken_level():
    velocity = (1.2, 0.3, 0.4)
    level = _forms(velocity, 0.05, quat.IDENTITY)
    for name, angles in _forms(velocity, 0.05).items():
        assert angles == pytest.approx(level[name], abs=1e-12), name
    pitched = _forms(velocity, 0.05, quat.from_yaw_pitch(0.0, 0.5))['euler']
    assert pitched[0] != pytest.approx(level['euler'][0], abs=1e-3)


@pytest.mark.parametrize('compensate', [True, False])
def test_each_law_reports_the_angles_it_compensated(compensate):
    p, a, b = ON_PATH
    u, v, w = 1.5, 0.2, 0.1
    beta, alpha = (math.atan2(v, u), math.atan2(w, u)) if compensate else (0.0, 0.0)
    horizontal = los.horizontal(p, a, b, 8.0, (u, v, w), compensate=compensate)
    vertical = los.vertical(p, a, b, 8.0, (u, v, w), compensate=compensate)
    coupled = los.coupled(p, a, b, 8.0, 8.0, (u, v, w), compensate_sideslip=compensate,
                          compensate_angle_of_attack=compensate)
    assert (horizontal.sideslip, horizontal.angle_of_attack) == pytest.approx((beta, 0.0))
    assert (vertical.sideslip, vertical.angle_of_attack) == pytest.approx((0.0, alpha))
    assert (coupled.sideslip, coupled.angle_of_attack) == pytest.approx((beta, alpha))


@pytest.mark.parametrize('call, name', [
    (lambda bad: los.horizontal((1, 2, 3), (0, 0, 0), (9, 0, 0), bad), 'lookahead'),
    (lambda bad: los.vertical((1, 2, 3), (0, 0, 0), (9, 0, 0), bad), 'lookahead'),
    (lambda bad: los.coupled((1, 2, 3), (0, 0, 0), (9, 0, 0), bad, 5.0), 'lookahead_h'),
    (lambda bad: los.coupled((1, 2, 3), (0, 0, 0), (9, 0, 0), 5.0, bad), 'lookahead_v'),
    (lambda bad: los.horizontal_batch([(1, 2, 3)], (0, 0, 0), (9, 0, 0), bad), 'lookahead'),
    (lambda bad: los.coupled_batch([(1, 2, 3)], (0, 0, 0), (9, 0, 0), 5.0, bad),
     'lookahead_v'),
])
def test_a_bad_lookahead_is_named_in_the_error(call, name):
    with pytest.raises(ValueError) as error:
        call(-2.0)
    assert str(error.value) == f'{name} must be a finite distance > 0 m, got -2.0'


@pytest.mark.parametrize('sign', [1.0, -1.0], ids=['nose-up', 'nose-down'])
def test_an_attitude_just_past_vertical_from_rounding_is_taken_as_vertical(sign):
    # 2 (w y - x z) = 1.0002 sign: cos theta = 0, sin theta = sign, so the sideslip is
    # beta = atan2(v, u cos theta + w sin theta) = atan2(v, sign w), never a math error.
    attitude = (0.7072, 0.0, sign * 0.7072, 0.0)
    p, a, b = ON_PATH
    u, v, w = 1.5, 0.3, 0.4
    beta, alpha = math.atan2(v, sign * w), math.atan2(w, u)
    expected = np.array(quat.from_yaw_pitch(-beta, alpha))
    for q in (los.coupled(p, a, b, 8.0, 8.0, (u, v, w), attitude).quaternion,
              los.coupled_batch(np.array([p]), a, b, 8.0, 8.0, np.array([(u, v, w)]),
                                np.array([attitude])).quaternion[0]):
        q = np.asarray(q)
        assert min(np.abs(q - expected).max(), np.abs(q + expected).max()) <= 1e-12


def test_pure_heave_at_exactly_one_metre_per_second_points_the_coupled_law_down_the_flow():
    p, a, b = ON_PATH
    expected = np.array(quat.from_yaw_pitch(0.0, math.pi / 2))     # alpha = atan2(1, 0)
    q = np.asarray(los.coupled(p, a, b, 8.0, 8.0, (0.0, 0.0, 1.0)).quaternion)
    assert min(np.abs(q - expected).max(), np.abs(q + expected).max()) <= 1e-12


def test_a_degenerate_segment_is_named_in_the_error():
    for law in (lambda: los.coupled((1, 2, 3), (4.0, 4.0, 4.0), (4.0, 4.0, 4.0), 5.0, 5.0),
                lambda: los.horizontal((1, 2, 3), (4.0, 4.0, 4.0), (4.0, 4.0, 4.0), 5.0),
                lambda: los.vertical((1, 2, 3), (4.0, 4.0, 4.0), (4.0, 4.0, 4.0), 5.0)):
        with pytest.raises(ValueError) as error:
            law()
        assert str(error.value) == ('wp_from and wp_to coincide: a segment needs two distinct '
                                    'points (got (4.0, 4.0, 4.0))')
