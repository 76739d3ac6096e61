"""
Oracle and property tests of the laws with memory, ILOS and ALOS (MATH.md §8).

For each law (horizontal, vertical, coupled) with ILOS and with ALOS, on random geometries,
random estimator states and, on half the rows, a velocity and an attitude:

- the trig-free quaternion law, given the states (the ALOS estimates as (cos, sin) pairs),
  equals MATH.md (8.1)–(8.6) written out here with numpy trigonometry and converted by
  scipy (``Rotation.from_euler('ZYX', [psi, theta, 0])``), up to sign, to 1e-12;
- the package's Euler forms equal the same formulae;
- and hypothesis properties: unit norm and w >= 0 everywhere (vertical segments, pitch near
  ±90°, large states), the plain law exactly when kappa = 0 or the estimates are zero, and
  the signs of MATH.md §1.5.
"""

import math
import os

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest
from quatlos_ros.guidance import los
from quatlos_ros.guidance import quaternion as quat
from scipy.spatial.transform import Rotation

FULL = os.environ.get('QUATLOS_FULL', '') not in ('', '0')
N = 100_000 if FULL else 5_000
MIN_SPEED = los.DEFAULT_MIN_SPEED
TOLERANCE = 1e-12
CASES = [(law, memory) for law in ('horizontal', 'vertical', 'coupled')
         for memory in ('ilos', 'alos')]
CASE_IDS = [f'{law}-{memory}' for law, memory in CASES]


def _geometries(seed):
    """Random segments, positions, lookaheads, states, velocities and attitudes."""
    rng = np.random.default_rng(seed)
    azimuth = rng.uniform(-math.pi, math.pi, N)
    elevation = rng.uniform(-1.4, 1.4, N)
    elevation[rng.random(N) < 0.1] = 0.0
    d = rng.uniform(2.0, 300.0, N)[:, None] * np.column_stack(
        (np.cos(elevation) * np.cos(azimuth), np.cos(elevation) * np.sin(azimuth),
         -np.sin(elevation)))
    wp_from = rng.uniform(-500.0, 500.0, (N, 3))
    offset = rng.normal(0.0, 15.0, (N, 3))
    offset[rng.random(N) < 0.05] *= 100.0
    position = wp_from + rng.uniform(-0.5, 1.5, N)[:, None] * d + offset
    moving = rng.random(N) < 0.5
    velocity = np.column_stack((rng.uniform(0.2, 2.5, N), rng.normal(0.0, 0.4, N),
                                rng.normal(0.0, 0.4, N)))
    attitude = np.roll(Rotation.from_euler('ZYX', np.column_stack(
        (rng.uniform(-math.pi, math.pi, N), rng.uniform(-1.3, 1.3, N), np.zeros(N)))
    ).as_quat(), 1, axis=1)
    return {
        'position': position, 'wp_from': wp_from, 'wp_to': wp_from + d,
        'lookahead_h': rng.uniform(0.5, 40.0, N), 'lookahead_v': rng.uniform(0.5, 40.0, N),
        'kappa_h': rng.uniform(0.0, 1.0, N), 'kappa_v': rng.uniform(0.0, 1.0, N),
        'y_int': rng.normal(0.0, 30.0, N), 'z_int': rng.normal(0.0, 30.0, N),
        'beta_hat': rng.uniform(-0.6, 0.6, N), 'alpha_hat': rng.uniform(-0.6, 0.6, N),
        'moving': moving, 'velocity': velocity, 'attitude': attitude,
    }


def _oracle(law, memory, g):
    """Return (psi_d, theta_d) of MATH.md (8.1)–(8.6) with numpy trigonometry."""
    d = g['wp_to'] - g['wp_from']
    pi_h = np.arctan2(d[:, 1], d[:, 0])
    pi_v = np.arctan2(-d[:, 2], np.hypot(d[:, 0], d[:, 1]))
    r = g['position'] - g['wp_from']
    along = np.cos(pi_h) * r[:, 0] + np.sin(pi_h) * r[:, 1]
    y_e = -np.sin(pi_h) * r[:, 0] + np.cos(pi_h) * r[:, 1]
    z_e = np.sin(pi_v) * along + np.cos(pi_v) * r[:, 2]
    u, v, w = g['velocity'].T
    theta = Rotation.from_quat(np.roll(g['attitude'], -1, axis=1)).as_euler('ZYX')[:, 1]
    if law == 'horizontal':
        u_h = u
    else:
        u_h = u * np.cos(theta) + w * np.sin(theta)
    beta = np.where(g['moving'] & (np.hypot(u_h, v) >= MIN_SPEED), np.arctan2(v, u_h), 0.0)
    alpha = np.where(g['moving'] & (np.hypot(u, w) >= MIN_SPEED), np.arctan2(w, u), 0.0)
    zero = np.zeros(N)
    ilos = memory == 'ilos'
    y_eff = y_e + (g['kappa_h'] * g['y_int'] if ilos else zero)
    z_eff = z_e + (g['kappa_v'] * g['z_int'] if ilos else zero)
    beta_hat = zero if ilos else g['beta_hat']
    alpha_hat = zero if ilos else g['alpha_hat']
    psi = pi_h - beta - beta_hat - np.arctan(y_eff / g['lookahead_h'])        # (8.1), (8.5)
    theta_d = pi_v + alpha + alpha_hat + np.arctan(z_eff / g['lookahead_v'])  # (8.2), (8.6)
    if law == 'horizontal':
        theta_d = zero
    elif law == 'vertical':
        psi = pi_h
    return psi, theta_d


def _arguments(law, memory, g, i, euler):
    """Return the call of law ``law`` with memory ``memory`` on row ``i``."""
    p, a, b = g['position'][i].tolist(), g['wp_from'][i].tolist(), g['wp_to'][i].tolist()
    velocity = g['velocity'][i].tolist() if g['moving'][i] else None
    attitude = g['attitude'][i].tolist()
    beta, alpha = float(g['beta_hat'][i]), float(g['alpha_hat'][i])
    states = {
        'beta_hat': beta if euler else (math.cos(beta), math.sin(beta)),
        'alpha_hat': alpha if euler else (math.cos(alpha), math.sin(alpha)),
        'kappa_h': float(g['kappa_h'][i]), 'kappa_v': float(g['kappa_v'][i]),
        'y_int': float(g['y_int'][i]), 'z_int': float(g['z_int'][i]),
    }
    if law == 'coupled':
        keep = (('kappa_h', 'kappa_v', 'y_int', 'z_int') if memory == 'ilos' else
                ('beta_hat', 'alpha_hat'))
        kwargs = {k: states[k] for k in keep}
        if euler:
            function = los.euler_coupled
        else:
            function = los.coupled_ilos if memory == 'ilos' else los.coupled_alos
        return function(p, a, b, float(g['lookahead_h'][i]), float(g['lookahead_v'][i]),
                        velocity, attitude, **kwargs)
    horizontal = law == 'horizontal'
    if memory == 'ilos':
        kwargs = ({'kappa': states['kappa_h'], 'y_int': states['y_int']} if horizontal else
                  {'kappa': states['kappa_v'], 'z_int': states['z_int']})
    else:
        kwargs = ({'beta_hat': states['beta_hat']} if horizontal else
                  {'alpha_hat': states['alpha_hat']})
    if horizontal:
        function = los.euler_horizontal if euler else los.horizontal
        delta = float(g['lookahead_h'][i])
    else:
        function = los.euler_vertical if euler else los.vertical
        delta = float(g['lookahead_v'][i])
    return function(p, a, b, delta, velocity, attitude=attitude, **kwargs)


def _sign_free_difference(q, reference):
    return np.minimum(np.abs(q - reference).max(axis=1), np.abs(q + reference).max(axis=1))


@pytest.mark.parametrize('case', CASES, ids=CASE_IDS)
def test_quaternion_form_equals_the_euler_form_converted_by_scipy(case):
    law, memory = case
    g = _geometries(1100 + CASES.index(case))
    psi, theta = _oracle(law, memory, g)
    expected = np.roll(Rotation.from_euler('ZYX', np.column_stack(
        (psi, theta, np.zeros(N)))).as_quat(), 1, axis=1)
    q = np.array([_arguments(law, memory, g, i, euler=False).quaternion for i in range(N)])
    angles = np.array([_arguments(law, memory, g, i, euler=True) for i in range(N)])
    assert np.abs(np.linalg.norm(q, axis=1) - 1.0).max() <= 1e-14
    assert np.all(q[:, 0] >= 0.0)
    assert _sign_free_difference(q, expected).max() <= TOLERANCE
    assert np.abs(np.angle(np.exp(1j * (angles[:, 0] - psi)))).max() <= TOLERANCE
    assert np.abs(np.angle(np.exp(1j * (angles[:, 1] - theta)))).max() <= TOLERANCE


# ---------------------------------------------------------------------------------------
# properties

_coordinate = st.floats(-1e4, 1e4)
_point = st.tuples(_coordinate, _coordinate, _coordinate)
_lookahead = st.floats(0.01, 1e3)
_state = st.floats(-1e6, 1e6)
_angle = st.floats(-1.5, 1.5)
_gain = st.floats(0.0, 10.0)


def _pair(angle):
    return (math.cos(angle), math.sin(angle))


def _valid_unit(q):
    return all(math.isfinite(c) for c in q) and abs(quat.norm(q) - 1.0) <= 1e-12 \
        and q[0] >= 0.0


@settings(max_examples=300, deadline=None)
@given(_point, _point, st.floats(1.0, 300.0), _lookahead, _lookahead, _gain, _gain,
       _state, _state, _angle, _angle, st.floats(-1.5707963, 1.5707963),
       st.floats(-math.pi, math.pi))
def test_memory_laws_stay_finite_and_unit_on_vertical_segments_and_near_vertical_pitch(
        position, wp_from, depth, d_h, d_v, k_h, k_v, y_int, z_int, beta, alpha, pitch, yaw):
    attitude = quat.from_yaw_pitch(yaw, pitch)
    wp_to = (wp_from[0], wp_from[1], wp_from[2] + depth)        # straight down
    velocity = (1.0, 0.3, -0.2)
    for cmd in (los.coupled_ilos(position, wp_from, wp_to, d_h, d_v, velocity, attitude,
                                 kappa_h=k_h, kappa_v=k_v, y_int=y_int, z_int=z_int),
                los.coupled_alos(position, wp_from, wp_to, d_h, d_v, velocity, attitude,
                                 beta_hat=_pair(beta), alpha_hat=_pair(alpha)),
                los.horizontal(position, wp_from, wp_to, d_h, velocity, attitude=attitude,
                               kappa=k_h, y_int=y_int, beta_hat=_pair(beta)),
                los.vertical(position, wp_from, wp_to, d_v, velocity, attitude=attitude,
                             kappa=k_v, z_int=z_int, alpha_hat=_pair(alpha))):
        assert _valid_unit(cmd.quaternion)


@settings(max_examples=300, deadline=None)
@given(_point, _point, _point, _lookahead, _lookahead, _state, _state,
       st.booleans(), st.floats(-1.5, 1.5))
def test_zero_gain_and_zero_estimates_give_exactly_the_plain_law(
        position, wp_from, wp_to, d_h, d_v, y_int, z_int, moving, pitch):
    if math.dist(wp_from, wp_to) < 1e-3:
        return
    velocity = (1.4, -0.2, 0.1) if moving else None
    attitude = quat.from_yaw_pitch(0.4, pitch)
    plain = los.coupled(position, wp_from, wp_to, d_h, d_v, velocity, attitude)
    # kappa = 0 (ILOS) and beta_hat = alpha_hat = 0 (ALOS, gamma = 0 keeps them there).
    assert los.coupled_ilos(position, wp_from, wp_to, d_h, d_v, velocity, attitude,
                            y_int=y_int, z_int=z_int) == plain
    assert los.coupled_alos(position, wp_from, wp_to, d_h, d_v, velocity, attitude,
                            beta_hat=(1.0, 0.0), alpha_hat=(1.0, 0.0)) == plain
    assert los.horizontal(position, wp_from, wp_to, d_h, velocity, y_int=y_int,
                          beta_hat=(1.0, 0.0)) == los.horizontal(position, wp_from, wp_to,
                                                                 d_h, velocity)
    assert los.vertical(position, wp_from, wp_to, d_v, velocity, z_int=z_int,
                        alpha_hat=(1.0, 0.0)) == los.vertical(position, wp_from, wp_to,
                                                              d_v, velocity)
    assert los.euler_coupled(position, wp_from, wp_to, d_h, d_v, velocity, attitude,
                             y_int=y_int, z_int=z_int) == los.euler_coupled(
        position, wp_from, wp_to, d_h, d_v, velocity, attitude)


@settings(max_examples=200, deadline=None)
@given(_point, _point, _point, _lookahead, _lookahead, st.floats(0.01, 2.0),
       st.floats(0.01, 2.0), st.booleans(), st.floats(-1.5, 1.5))
def test_a_gain_without_an_integral_state_gives_exactly_the_plain_law(
        position, wp_from, wp_to, d_h, d_v, k_h, k_v, moving, pitch):
    """The integral states default to zero: kappa alone (a first step) adds nothing."""
    if math.dist(wp_from, wp_to) < 1e-3:
        return
    velocity = (1.4, -0.2, 0.1) if moving else None
    attitude = quat.from_yaw_pitch(0.4, pitch)
    assert los.coupled_ilos(position, wp_from, wp_to, d_h, d_v, velocity, attitude,
                            kappa_h=k_h, kappa_v=k_v) == \
        los.coupled(position, wp_from, wp_to, d_h, d_v, velocity, attitude)
    assert los.horizontal(position, wp_from, wp_to, d_h, velocity, kappa=k_h) == \
        los.horizontal(position, wp_from, wp_to, d_h, velocity)
    assert los.vertical(position, wp_from, wp_to, d_v, velocity, kappa=k_v) == \
        los.vertical(position, wp_from, wp_to, d_v, velocity)
    assert los.euler_coupled(position, wp_from, wp_to, d_h, d_v, velocity, attitude,
                             kappa_h=k_h, kappa_v=k_v) == \
        los.euler_coupled(position, wp_from, wp_to, d_h, d_v, velocity, attitude)
    for euler_plane, d in ((los.euler_horizontal, d_h), (los.euler_vertical, d_v)):
        plain = euler_plane(position, wp_from, wp_to, d, velocity)
        assert euler_plane(position, wp_from, wp_to, d, velocity, kappa=k_h) == plain
    # and a state with no gain (kappa = 0 by default) adds nothing either
    assert los.euler_horizontal(position, wp_from, wp_to, d_h, velocity, y_int=k_h) == \
        los.euler_horizontal(position, wp_from, wp_to, d_h, velocity)
    assert los.euler_vertical(position, wp_from, wp_to, d_v, velocity, z_int=k_v) == \
        los.euler_vertical(position, wp_from, wp_to, d_v, velocity)


_LEVEL_SEGMENT = ((0.0, 0.0, 10.0), (100.0, 0.0, 10.0))


@settings(max_examples=200, deadline=None)
@given(st.floats(-30.0, 30.0), st.floats(-5.0, 5.0), st.floats(0.01, 2.0),
       st.floats(0.1, 100.0), st.floats(0.01, 0.6))
def test_the_states_turn_the_command_the_ways_math_md_1_5_says(y_e, z_e, kappa, y_int,
                                                               estimate):
    """A vehicle held to starboard / below: the states turn it to port / nose up."""
    p = (40.0, y_e, 10.0 + z_e)
    a, b = _LEVEL_SEGMENT
    plain = los.coupled(p, a, b, 8.0, 8.0)
    ilos = los.coupled_ilos(p, a, b, 8.0, 8.0, kappa_h=kappa, kappa_v=kappa, y_int=y_int,
                            z_int=y_int)
    alos = los.coupled_alos(p, a, b, 8.0, 8.0, beta_hat=_pair(estimate),
                            alpha_hat=_pair(estimate))
    assert ilos.psi_d < plain.psi_d and ilos.theta_d > plain.theta_d
    # ALOS turns by exactly the estimates (rounding of the pairs aside).
    assert alos.psi_d == pytest.approx(plain.psi_d - estimate, abs=1e-12)
    assert alos.theta_d == pytest.approx(plain.theta_d + estimate, abs=1e-12)
    # The errors reported are the measured ones, not the corrected ones.
    assert ilos.cross_track_error == plain.cross_track_error == pytest.approx(y_e)
    assert ilos.vertical_track_error == plain.vertical_track_error
