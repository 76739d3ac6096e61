"""Tests of the 5-DOF vehicle model and its actuators (quatlos_ros.sim.vehicle, MATH.md §7)."""

import dataclasses
from fractions import Fraction
import math

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

from quatlos_ros.guidance import quaternion
from quatlos_ros.sim import vehicle


DT = 0.02
PLANTS = sorted(vehicle.PLANTS)


def _simulate(state, controls, seconds, params=None, current=(0.0, 0.0, 0.0), dt=DT):
    """Integrate with the actuators held at ``controls`` via the public rk4_step."""
    s = np.asarray(state, dtype=float)
    for _ in range(int(round(seconds / dt))):
        s, _ = vehicle.rk4_step(s, controls, dt, params, current)
    return s


def _neutral(params=None):
    """Return ``params`` (default REMUS 100) made neutrally buoyant (B = W)."""
    p = params or vehicle.remus100()
    return dataclasses.replace(p, buoyancy=p.weight)


def _undamped(params):
    """Return ``params`` with every drag and lift term zero (the Munk parts kept)."""
    zero = dict.fromkeys(('X_u', 'Y_v', 'Z_w', 'M_q', 'N_r', 'X_uu', 'Y_vv', 'Y_rr', 'Z_ww',
                          'Z_qq', 'M_ww', 'M_qq', 'N_vv', 'N_rr', 'Y_uv', 'Z_uw',
                          'crossflow_coefficient'), 0.0)
    p = params
    # the combined coefficients reduced to their added-mass (Kirchhoff) parts, if any
    k = 1.0 if p.added_mass_coriolis else 0.0
    munk = {'Y_ur': k * p.X_udot, 'Z_uq': -k * p.X_udot, 'M_uw': k * (p.X_udot - p.Z_wdot),
            'M_uq': -k * p.Z_qdot, 'N_uv': k * (p.Y_vdot - p.X_udot), 'N_ur': k * p.Y_rdot}
    return dataclasses.replace(params, **zero, **munk)


def _random_state(rng, speed=2.0, rate=0.5, pitch=0.8):
    return np.concatenate((rng.uniform(-50, 50, 3), [rng.uniform(-pitch, pitch),
                           rng.uniform(-3, 3)], rng.uniform(-speed, speed, 3),
                           rng.uniform(-rate, rate, 2)))


# ------------------------------------------------------------------------ steady states


@pytest.mark.parametrize('name', PLANTS)
@pytest.mark.parametrize('thrust', [2.0, 4.0, 6.0])
def test_steady_surge_speed_matches_thrust_drag_balance(name, thrust):
    # z_g = 0: accelerating from rest then pitches nothing (the CG-below-CB coupling of
    # M would excite the open-loop pitch-heave mode of the REMUS, see test_vehicle_validation)
    p = _neutral(vehicle.plant(name, z_g=0.0))
    # Thrust = drag: T = -(X_u + X_uu u) u for u > 0, solved for u (quadratic).
    a, b = -p.X_uu, -p.X_u
    expected = (-b + math.sqrt(b * b + 4.0 * a * thrust)) / (2.0 * a)
    s = _simulate(vehicle.initial_state(), (thrust, 0.0, 0.0), 200.0, p)
    assert s[5] == pytest.approx(expected, rel=2e-4)
    assert vehicle.nominal_thrust(p, expected) == pytest.approx(thrust, rel=1e-12)
    # straight: no sway, no yaw, heading unchanged, level
    assert abs(s[6]) < 1e-9 and abs(s[9]) < 1e-9 and abs(s[4]) < 1e-9 and abs(s[3]) < 1e-9


@pytest.mark.parametrize('name', PLANTS)
def test_at_rest_neutrally_buoyant_and_level_nothing_moves(name):
    p = _neutral(vehicle.plant(name))
    s0 = vehicle.initial_state((10.0, -5.0, 20.0), psi=1.0)
    d = vehicle.derivative(s0, (0.0, 0.0, 0.0), p)
    assert np.all(np.abs(d) < 1e-15)
    s = _simulate(s0, (0.0, 0.0, 0.0), 60.0, p)
    assert np.max(np.abs(s - s0)) < 1e-12


def test_default_remus_is_seven_newtons_light_and_floats_up_at_its_terminal_speed():
    p = vehicle.remus100()
    assert (p.weight, p.buoyancy, p.net_buoyancy) == (299.0, 306.0, 7.0)
    s = _simulate(vehicle.initial_state((0.0, 0.0, 20.0)), (0.0, 0.0, 0.0), 60.0, p)
    # heave drag balances the net buoyancy, Z_ww w|w| = W - B, to within the few per cent
    # that the rising vehicle pitches (M_ww w|w|, 2 deg) and glides forward
    assert vehicle.ned_velocity(s)[2] == pytest.approx(-math.sqrt(p.net_buoyancy / -p.Z_ww),
                                                       rel=0.03)
    assert s[2] < 20.0 - 10.0


def test_heavy_vehicle_sinks_and_light_vehicle_rises():
    heavy = vehicle.remus100(buoyancy=294.0)
    light = vehicle.remus100(buoyancy=304.0)
    s0 = vehicle.initial_state((0.0, 0.0, 10.0))
    assert _simulate(s0, (0.0, 0.0, 0.0), 20.0, heavy)[2] > 10.5   # z down
    assert _simulate(s0, (0.0, 0.0, 0.0), 20.0, light)[2] < 9.5


# ------------------------------------------------------------------------ energy


@pytest.mark.parametrize('name', PLANTS)
def test_energy_never_increases_without_thrust_fins_or_current(name):
    p = vehicle.plant(name)
    rng = np.random.default_rng(1234)
    for _ in range(12):
        s = _random_state(rng)
        nu = s[5:]
        kinetic = 0.5 * nu @ vehicle.mass_matrix(p) @ nu
        e = [vehicle.energy(s, p)]
        for _ in range(1000):
            s, limited = vehicle.rk4_step(s, (0.0, 0.0, 0.0), DT, p)
            assert not limited
            e.append(vehicle.energy(s, p))
        e = np.array(e)
        increase = np.diff(e).max()
        assert increase <= 1e-9 * abs(e[0]), f'energy rose by {increase} J in one step'
        assert e[-1] < e[0] - 0.4 * kinetic       # and drag really dissipates, in 20 s


@pytest.mark.parametrize('name', PLANTS)
def test_energy_is_conserved_without_damping(name):
    """
    Coriolis (rigid + added mass) is power-free and g is conservative: E stays put.

    This is the check that :func:`vehicle.energy` is the right energy for the model, so
    the dissipativity test above is meaningful.
    """
    p = _undamped(vehicle.plant(name, buoyancy=vehicle.plant(name).weight + 3.0))
    s = np.array([0.0, 0.0, 5.0, 0.3, 0.5, 1.2, 0.3, -0.2, 0.15, -0.2])
    e0 = vehicle.energy(s, p)
    s = _simulate(s, (0.0, 0.0, 0.0), 10.0, p, dt=0.005)
    assert vehicle.energy(s, p) == pytest.approx(e0, rel=1e-6)


def test_lift_is_dissipative_only_as_a_whole_and_a_parameter_set_that_pumps_energy_is_refused():
    p = vehicle.remus100()
    for a, b, c, d in p.lift_blocks():
        sym = np.array([[a, 0.5 * (b + c)], [0.5 * (b + c), d]])
        assert np.linalg.eigvalsh(sym).max() < 0.0
    with pytest.raises(ValueError, match='not dissipative'):
        vehicle.remus100(N_uv=+30.0)
    with pytest.raises(ValueError, match='not dissipative'):
        vehicle.remus100(M_ww=-400.0)


# ------------------------------------------------------------------------ restoring, pitch


def test_pitch_disturbance_decays_at_rest():
    p = _neutral()
    s = vehicle.initial_state(theta=math.radians(20.0))
    peak_late = 0.0
    for k in range(int(60.0 / DT)):
        s, _ = vehicle.rk4_step(s, (0.0, 0.0, 0.0), DT, p)
        if k * DT > 45.0:
            peak_late = max(peak_late, abs(s[3]))
    # only the quadratic M_qq damps at rest (no linear damping): slower than exponential
    assert peak_late < 0.02 * math.radians(20.0)
    assert abs(s[8]) < 2e-3


def test_restoring_moment_points_nose_back_to_level():
    for name in PLANTS:
        p = vehicle.plant(name)
        for theta in (0.3, -0.3):
            d = vehicle.derivative(vehicle.initial_state(theta=theta), (0.0, 0.0, 0.0), p)
            assert math.copysign(1.0, d[8]) == -math.copysign(1.0, theta)   # q' opposes it


def test_pitch_bound_is_reported_and_held():
    p = vehicle.remus100(max_pitch=math.radians(30.0))
    s = vehicle.initial_state(u=1.5)
    hits = 0
    for _ in range(int(20.0 / DT)):
        s, limited = vehicle.rk4_step(s, (6.0, 0.0, -p.max_fin_angle), DT, p)   # nose-up
        hits += limited
        assert s[3] <= p.max_pitch + 1e-15
    assert hits > 0
    assert s[3] == pytest.approx(p.max_pitch)


def test_yaw_is_wrapped_to_pi():
    s = vehicle.initial_state(psi=math.pi - 0.01)
    s[9] = 0.5
    s, _ = vehicle.rk4_step(s, (0.0, 0.0, 0.0), 0.1)
    assert -math.pi < s[4] <= math.pi
    assert s[4] < 0.0


# ------------------------------------------------------------------------ kinematics, current


def test_kinematics_match_paper_rotation():
    """Position rates are R_z(psi) R_y(theta) (u, v, w), eqs. (4)-(6); psi' = r/cos."""
    rng = np.random.default_rng(7)
    for _ in range(20):
        angles = [rng.uniform(-1.2, 1.2), rng.uniform(-3, 3)]
        s = np.concatenate((rng.uniform(-5, 5, 3), angles, rng.uniform(-2, 2, 5)))
        th, psi = s[3], s[4]
        rz = np.array([[math.cos(psi), -math.sin(psi), 0.0],
                       [math.sin(psi), math.cos(psi), 0.0], [0.0, 0.0, 1.0]])
        ry = np.array([[math.cos(th), 0.0, math.sin(th)], [0.0, 1.0, 0.0],
                       [-math.sin(th), 0.0, math.cos(th)]])
        d = vehicle.derivative(s, (rng.uniform(-5, 5), *rng.uniform(-0.2, 0.2, 2)))
        np.testing.assert_allclose(d[:3], rz @ ry @ s[5:8], atol=1e-12)
        assert d[3] == pytest.approx(s[8])
        assert d[4] == pytest.approx(s[9] / math.cos(th))
        np.testing.assert_allclose(vehicle.ned_velocity(s), d[:3], atol=1e-12)
        # the attitude quaternion rotates body vectors the same way
        q = vehicle.attitude_quaternion(s)
        np.testing.assert_allclose(quaternion.rotate(q, s[5:8]), d[:3], atol=1e-12)


def test_vehicle_at_rest_drifts_with_the_current():
    p = _neutral()
    current = (0.2, -0.3, 0.0)
    seconds = 1000.0
    s = _simulate(vehicle.initial_state(psi=0.7), (0.0, 0.0, 0.0), seconds, p, current)
    # quadratic drag only: the relative speed decays like 1/t, below (m - X_udot) / (-X_uu t)
    bound = (p.mass - p.X_udot) / (-p.X_uu * seconds)
    assert np.linalg.norm(vehicle.ned_velocity(s) - current) < bound


def test_vehicle_moving_with_the_water_feels_no_force():
    """A vehicle with nu = nu_c (no relative velocity) keeps drifting with the water."""
    p = _neutral()
    current = np.array([0.3, 0.4, 0.0])
    th, psi = 0.0, 0.4
    s = vehicle.initial_state(psi=psi, theta=th)
    s[5:8] = _body_current(th, psi, current)
    s = _simulate(s, (0.0, 0.0, 0.0), 30.0, p, current)
    np.testing.assert_allclose(vehicle.ned_velocity(s), current, atol=1e-9)
    np.testing.assert_allclose(s[3:5], [th, psi], atol=1e-9)


def _body_current(theta, psi, current):
    c = np.asarray(current, dtype=float)
    cth, sth, cps, sps = math.cos(theta), math.sin(theta), math.cos(psi), math.sin(psi)
    t1 = cps * c[0] + sps * c[1]
    return np.array([cth * t1 - sth * c[2], -sps * c[0] + cps * c[1], sth * t1 + cth * c[2]])


@pytest.mark.parametrize('name', PLANTS)
def test_motion_in_a_uniform_current_is_the_still_water_motion_carried_along(name):
    """
    Galilean invariance: relative to the water a constant current changes nothing.

    Same thrust and fins, same velocity relative to the water: the attitude history is
    identical and the position is the still-water one plus ``v_c t``, while the vehicle
    turns and pitches (so the body-axes current keeps changing).
    """
    p = vehicle.plant(name)
    current = np.array([0.25, -0.35, 0.05])
    controls = (8.0, -0.15, 0.05)
    still = vehicle.initial_state((0.0, 0.0, 10.0), psi=0.3, theta=0.1, u=1.2)
    still[8], still[9] = 0.05, -0.1
    moving = still.copy()
    moving[5:8] += _body_current(still[3], still[4], current)
    seconds = 20.0
    a = _simulate(still, controls, seconds, p)
    b = _simulate(moving, controls, seconds, p, current)
    assert abs(a[4] - still[4]) > 0.5                      # it really turned
    np.testing.assert_allclose(b[:3], a[:3] + current * seconds, atol=1e-7)
    np.testing.assert_allclose(b[3:5], a[3:5], atol=1e-9)
    np.testing.assert_allclose(b[5:8] - _body_current(b[3], b[4], current), a[5:8],
                               atol=1e-9)
    np.testing.assert_allclose(b[8:], a[8:], atol=1e-9)


# ------------------------------------------------------------------------ the oracle


def _prestero_derivative(s, controls, p, current):
    """
    Oracle: the 5-DOF part of Prestero's force and moment sums (his eq. 4.49), term by term.

    Written as he writes them, every added-mass cross term explicit (X_wq = Z_wdot,
    X_vr = -Y_vdot, ...; none when ``added_mass_coriolis`` is off), the combined
    coefficients multiplying ``u v``, ``u r``... directly, the rigid-body terms moved to the
    right-hand side; ``u_r > 0`` (Prestero's ``u^2`` is ``u|u|``). Relative velocities in a
    current, ``nu' = nu_r' - omega x nu_c``; solved with ``np.linalg.solve``.
    """
    th, psi = s[3], s[4]
    nu = np.asarray(s[5:], dtype=float)
    cth, sth = math.cos(th), math.sin(th)
    rz = np.array([[math.cos(psi), -math.sin(psi), 0.0],
                   [math.sin(psi), math.cos(psi), 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cth, 0.0, sth], [0.0, 1.0, 0.0], [-sth, 0.0, cth]])
    rot = rz @ ry
    nu_c = rot.T @ np.asarray(current, dtype=float)
    u, v, w, q, r = nu - np.concatenate((nu_c, [0.0, 0.0]))
    T, dr, ds = controls
    k = 1.0 if p.added_mass_coriolis else 0.0
    X_wq, X_qq, X_vr, X_rr = k * p.Z_wdot, k * p.Z_qdot, -k * p.Y_vdot, -k * p.Y_rdot
    m, xg, zg = p.mass, p.x_g, p.z_g
    W, B = p.weight, p.buoyancy
    X = (-(W - B) * sth + (p.X_uu * abs(u) + p.X_u) * u + (X_wq - m) * w * q
         + (X_qq + m * xg) * q * q + (X_vr + m) * v * r + (X_rr + m * xg) * r * r + T
         + (p.X_uudrdr * dr * dr + p.X_uudsds * ds * ds) * u * u)
    Y = ((p.Y_vv * abs(v) + p.Y_v) * v + p.Y_rr * r * abs(r) + p.Y_uv * u * v
         + (p.Y_ur - m) * u * r - m * zg * q * r + p.Y_uudr * u * u * dr)
    Z = ((W - B) * cth + (p.Z_ww * abs(w) + p.Z_w) * w + p.Z_qq * q * abs(q) + p.Z_uw * u * w
         + (p.Z_uq + m) * u * q + m * zg * q * q + p.Z_uuds * u * u * ds)
    M = (-(zg * W - p.z_b * B) * sth - (xg * W - p.x_b * B) * cth
         + p.M_ww * w * abs(w) + (p.M_qq * abs(q) + p.M_q) * q + (p.M_uq - m * xg) * u * q
         + m * zg * (v * r - w * q) + p.M_uw * u * w + p.M_uuds * u * u * ds)
    N = (p.N_vv * v * abs(v) + (p.N_rr * abs(r) + p.N_r) * r + (p.N_ur - m * xg) * u * r
         + p.N_uv * u * v + p.N_uudr * u * u * dr)
    if p.crossflow_coefficient:       # MSS: cross-flow drag over the hull, strip by strip
        y_cf, n_cf = _strip_integral(v, r, p.crossflow_coefficient, p.crossflow_half_length)
        z_cf, m_cf = _strip_integral(w, -q, p.crossflow_coefficient, p.crossflow_half_length)
        Y, N, Z, M = Y + y_cf, N + n_cf, Z + z_cf, M - m_cf
    nu_r_dot = np.linalg.solve(vehicle.mass_matrix(p), [X, Y, Z, M, N])
    omega_full = np.array([-nu[4] * sth / cth, nu[3], nu[4]])   # zero roll: p = -r tan(th)
    nu_dot = nu_r_dot + np.concatenate((-np.cross(omega_full, nu_c), [0.0, 0.0]))
    return np.concatenate((rot @ nu[:3], [nu[3], nu[4] / cth], nu_dot))


def _strip_integral(v, r, k, a):
    """``-k ∫ (v + x r)|v + x r| (1, x) dx`` on [-a, a]: 2-point Gauss on each side of 0."""
    cuts = [-a, a]
    if r != 0.0 and abs(v / r) < a:
        cuts.insert(1, -v / r)          # where the local flow changes side
    force = moment = 0.0
    for lo, hi in zip(cuts[:-1], cuts[1:]):
        mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
        for x in (mid - half / math.sqrt(3.0), mid + half / math.sqrt(3.0)):
            z = v + x * r
            force -= k * half * z * abs(z)
            moment -= k * half * x * z * abs(z)
    return force, moment


def test_strip_crossflow_is_the_integral_over_the_hull():
    rng = np.random.default_rng(3)
    for _ in range(500):
        v, r = rng.normal(0.0, 0.3), rng.normal(0.0, 0.3) * rng.choice([0.0, 1e-9, 1.0])
        expected = _strip_integral(v, r, 77.9, 0.84)
        np.testing.assert_allclose(vehicle.strip_crossflow(v, r, 77.9, 0.84), expected,
                                   rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize('r', [1e-150, -1e-160, 1e-200, 5e-324])
@pytest.mark.parametrize('share', [0.0, 0.4, -0.9])
def test_strip_crossflow_stays_finite_when_the_yaw_rate_is_vanishingly_small(r, share):
    # The flow changes side inside the hull (|v| < a|r|) however small r is; the forces
    # are then of order k a^3 r^2 and k a^4 r^2: zero in double precision, not an error.
    k, a = 77.9, 0.84
    force, moment = vehicle.strip_crossflow(share * a * r, r, k, a)
    assert math.isfinite(force) and math.isfinite(moment)
    assert abs(force) <= 4.0 * k * a ** 3 * r * r + 1e-300
    assert abs(moment) <= 4.0 * k * a ** 4 * r * r + 1e-300
    batch = vehicle.strip_crossflow_batch(np.array([share * a * r]), np.array([r]), k, a)
    assert (batch[0][0], batch[1][0]) == (force, moment)


@pytest.mark.parametrize('name', PLANTS)
@pytest.mark.parametrize('current', [(0.0, 0.0, 0.0), (0.3, -0.2, 0.1), (1.0, 0.0, 0.0),
                                     (0.0, 0.0, -1.0)])
def test_derivative_is_prestero_force_sums_term_by_term(name, current):
    # every restoring term, off-centre CG, both plants (MSS: no added-mass Coriolis)
    p = vehicle.plant(name, buoyancy=vehicle.plant(name).weight + 3.0, x_g=0.01, z_b=-0.002)
    rng = np.random.default_rng(11)
    for _ in range(50):
        s = _random_state(rng, speed=2.0, rate=0.6, pitch=1.0)
        s[5] = rng.uniform(0.5, 2.5) + _body_current(s[3], s[4], current)[0]   # u_r > 0
        controls = (rng.uniform(-5, 10), *rng.uniform(-0.3, 0.3, 2))
        expected = _prestero_derivative(s, controls, p, current)
        got = vehicle.derivative(s, controls, p, current)
        np.testing.assert_allclose(got, expected, rtol=1e-11, atol=1e-11)


def test_lift_and_fins_follow_the_flow_when_going_astern():
    """Going astern (u < 0) the lift terms take |u| and the fins u|u|: they turn over."""
    p = vehicle.remus100()
    ahead = vehicle.derivative([0, 0, 0, 0, 0, 1.5, 0.1, 0, 0, 0], (0.0, 0.1, 0.0), p)
    astern = vehicle.derivative([0, 0, 0, 0, 0, -1.5, 0.1, 0, 0, 0], (0.0, 0.1, 0.0), p)
    fins_only = (vehicle.derivative([0, 0, 0, 0, 0, 1.5, 0, 0, 0, 0], (0.0, 0.1, 0.0), p)
                 - vehicle.derivative([0, 0, 0, 0, 0, 1.5, 0, 0, 0, 0], (0.0, 0.0, 0.0), p))
    fins_astern = (vehicle.derivative([0, 0, 0, 0, 0, -1.5, 0, 0, 0, 0], (0.0, 0.1, 0.0), p)
                   - vehicle.derivative([0, 0, 0, 0, 0, -1.5, 0, 0, 0, 0], (0.0, 0.0, 0.0), p))
    np.testing.assert_allclose(fins_astern[5:], -fins_only[5:], atol=1e-14)
    assert ahead[6] < 0.0 and astern[6] < 0.0          # sway lift opposes the sway either way


@pytest.mark.parametrize('name', PLANTS)
def test_still_water_derivative_and_step_equal_the_general_ones_without_current(name):
    mdl = vehicle.model(vehicle.plant(name))
    rng = np.random.default_rng(5)
    for _ in range(200):
        s = tuple(float(c) for c in np.concatenate((
            rng.uniform(-50, 50, 3), [rng.uniform(-1.2, 1.2), rng.uniform(-3, 3)],
            rng.uniform(-2.5, 2.5, 3), rng.uniform(-1, 1, 2))))
        a = (float(rng.uniform(-5, 20)), *(float(c) for c in rng.uniform(-0.3, 0.3, 2)))
        c = (float(rng.uniform(-5, 20)), *(float(c) for c in rng.uniform(-0.3, 0.3, 2)))
        args = s[3:] + a + (0.0, 0.0, 0.0)
        assert mdl.derivative_still_water(*args) == mdl.derivative(*args)   # bitwise
        assert (mdl.step_still_water(s, a, c, 0.0, 0.0, 0.0, DT)
                == mdl.step(s, a, c, 0.0, 0.0, 0.0, DT))


def test_stepper_uses_the_still_water_step_only_without_current():
    mdl = vehicle.model()
    assert mdl.stepper((0.0, 0.0, 0.0)) is mdl.step_still_water
    assert mdl.stepper((0.0, -0.0, 0.0)) is mdl.step_still_water
    for current in ((0.1, 0.0, 0.0), (0.0, -0.2, 0.0), (0.0, 0.0, 1e-9)):
        assert mdl.stepper(current) is mdl.step
    # a current really changes the step (the general one is not a still-water copy)
    s = (0.0, 0.0, 0.0, 0.1, 0.2, 1.5, 0.0, 0.0, 0.0, 0.0)
    a = (4.0, 0.0, 0.0)
    still, _, _ = mdl.step(s, a, a, 0.0, 0.0, 0.0, DT)
    moving, _, _ = mdl.step(s, a, a, 0.0, 0.3, 0.0, DT)
    assert max(abs(x - y) for x, y in zip(moving[5:], still[5:])) > 1e-3   # m/s, rad/s


# ------------------------------------------------------------------------ actuators


def test_thrust_follows_its_command_with_the_first_order_lag_exactly():
    p = vehicle.remus100()
    tau = p.thrust_time_constant
    t, _, act = vehicle.simulate_actuated(p, (5.0, 0.0, 0.0), 3.0,
                                          vehicle.initial_state(u=1.0), dt=0.02,
                                          initial_actuators=(1.0, 0.0, 0.0))
    np.testing.assert_allclose(act[:, 0], 5.0 - 4.0 * np.exp(-t / tau), rtol=0, atol=1e-12)


def test_fins_slew_at_the_rate_limit_and_stop_at_the_published_maximum():
    p = vehicle.remus100()
    assert p.max_fin_angle == pytest.approx(math.radians(13.6))
    command = (vehicle.nominal_thrust(p, 1.5), math.radians(30.0), -math.radians(4.0))
    t, _, act = vehicle.simulate_actuated(p, command, 1.0, vehicle.initial_state(u=1.5),
                                          dt=0.01, initial_actuators=(command[0], 0.0, 0.0))
    np.testing.assert_allclose(act[:, 1], np.minimum(p.fin_rate * t, p.max_fin_angle),
                               atol=1e-12)
    np.testing.assert_allclose(act[:, 2], np.maximum(-p.fin_rate * t, -math.radians(4.0)),
                               atol=1e-12)
    assert np.max(np.abs(act[:, 1:])) <= p.max_fin_angle


def test_commands_beyond_the_limits_are_clipped_and_ideal_actuators_follow_at_once():
    p = vehicle.remus100(fin_rate=math.inf, thrust_time_constant=0.0)
    _, _, act = vehicle.simulate_actuated(p, (50.0, -1.0, 1.0), 0.1, dt=0.02)
    np.testing.assert_array_equal(act[-1], [p.max_thrust, -p.max_fin_angle, p.max_fin_angle])
    _, _, act = vehicle.simulate_actuated(p, (-50.0, 0.0, 0.0), 0.1, dt=0.02)
    assert act[-1, 0] == -p.max_reverse_thrust


def test_positive_rudder_turns_to_port_and_positive_stern_plane_pitches_nose_down():
    """Prestero's convention (his Figs. 4-1, 4-2), on both plants."""
    for name in PLANTS:
        p = _neutral(vehicle.plant(name))
        u = 1.5
        thrust = vehicle.nominal_thrust(p, u)
        s0 = vehicle.initial_state(u=u)
        _, turn = vehicle.simulate(p, (thrust, 0.1, 0.0), 5.0, s0)
        assert turn[-1, 9] < 0.0 and turn[-1, 4] < -0.05        # yaw rate and heading to port
        _, dive = vehicle.simulate(p, (thrust, 0.0, 0.1), 2.0, s0)
        assert dive[-1, 3] < -0.02 and dive[-1, 8] < 0.0         # nose down


def test_fin_force_and_moment_scale_with_u_abs_u():
    p = vehicle.remus100()
    inv = np.linalg.inv(vehicle.mass_matrix(p))

    def fin_accel(u, controls):
        s = vehicle.initial_state(u=u)
        return vehicle.derivative(s, controls, p)[5:] - vehicle.derivative(s, (0, 0, 0), p)[5:]

    for u in (0.7, 1.5, 2.2):
        np.testing.assert_allclose(fin_accel(u, (0.0, 0.1, 0.0)),
                                   inv @ [0, p.Y_uudr, 0, 0, p.N_uudr] * u * u * 0.1,
                                   rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(fin_accel(u, (0.0, 0.0, 0.1)),
                                   inv @ [0, 0, p.Z_uuds, p.M_uuds, 0] * u * u * 0.1,
                                   rtol=1e-12, atol=1e-15)


def test_simulate_takes_a_schedule_and_returns_states_in_state_names_order():
    p = vehicle.remus100()
    calls = []

    def schedule(t, state):
        calls.append((t, state.copy()))
        return vehicle.Controls(thrust=4.0, rudder=0.05 if t >= 1.0 else 0.0)

    s0 = vehicle.initial_state((1.0, 2.0, 3.0), u=1.5)
    t, states = vehicle.simulate(vehicle.model(p), schedule, duration=2.0, initial_state=s0,
                                 dt=0.02)
    assert states.shape == (101, vehicle.STATE_SIZE) and t.shape == (101,)
    assert len(vehicle.STATE_NAMES) == vehicle.STATE_SIZE == 10
    np.testing.assert_array_equal(states[0], s0)
    np.testing.assert_allclose(t, np.arange(101) * 0.02)
    assert [c[0] for c in calls] == pytest.approx(list(t[:-1]))
    np.testing.assert_array_equal(calls[30][1], states[30])   # the state the step starts from
    # the same run stepped by hand through the model's step (one implementation)
    mdl = vehicle.model(p)
    s, a = tuple(s0), (4.0, 0.0, 0.0)
    for k in range(100):
        s, a, _ = mdl.step_still_water(s, a, (4.0, 0.05 if k * 0.02 >= 1.0 else 0.0, 0.0),
                                       0.0, 0.0, 0.0, 0.02)
    np.testing.assert_array_equal(states[-1], s)


def test_rk4_with_moving_actuators_is_fourth_order():
    """The actuator positions at the stage times are exact: the step keeps RK4's order."""
    p = vehicle.remus100()
    s0 = vehicle.initial_state(u=1.2)
    command = (8.0, math.radians(13.0), -math.radians(13.0))   # fins ramp all the way

    def final(dt):
        _, states = vehicle.simulate(p, command, 0.4, s0, dt=dt,
                                     initial_actuators=(2.0, 0.0, 0.0))
        return states[-1]

    ref = final(0.0025)
    e1 = np.max(np.abs(final(0.04) - ref))
    e2 = np.max(np.abs(final(0.02) - ref))
    assert 12.0 < e1 / e2 < 20.0


# ------------------------------------------------------------------------ parameters


def test_mass_matrix_symmetric_positive_definite():
    for name in PLANTS:
        m = vehicle.mass_matrix(vehicle.plant(name))
        np.testing.assert_array_equal(m, m.T)
        assert np.linalg.eigvalsh(m).min() > 0.0
    m = vehicle.mass_matrix(vehicle.remus100())
    assert m[0, 0] == pytest.approx(299.0 / 9.81 + 0.93)    # m - X_udot (Prestero)


@pytest.mark.parametrize('change, word', [
    ({'weight': -1.0}, 'weight'),
    ({'Y_rdot': 2.5}, 'symmetric'),
    ({'X_uu': 1.62}, 'X_uu'),
    ({'max_pitch': 2.0}, 'max_pitch'),
    ({'I_yy': float('nan')}, 'I_yy'),
    ({'fin_rate': 0.0}, 'fin_rate'),
    ({'max_fin_angle': 2.0}, 'max_fin_angle'),
    ({'thrust_time_constant': -0.1}, 'thrust_time_constant'),
])
def test_invalid_parameters_are_rejected_with_reason(change, word):
    with pytest.raises(ValueError, match=word):
        vehicle.remus100(**change)


def test_plants_are_selected_by_name_and_unknown_names_are_refused():
    assert vehicle.plant('remus100') == vehicle.remus100()
    assert vehicle.plant('mss_remus100', buoyancy=320.0).buoyancy == 320.0
    assert {vehicle.plant(n).name for n in vehicle.PLANTS} == set(vehicle.PLANTS)
    with pytest.raises(ValueError, match='mss_remus100'):
        vehicle.plant('remus600')


def test_rpm_map_goes_through_prestero_propeller_point_and_inverts():
    p = vehicle.remus100()
    assert vehicle.thrust_from_rpm(p, 1500.0) == pytest.approx(3.86)   # Table C.9
    for rpm in (-900.0, 300.0, 1500.0, 2100.0):
        assert vehicle.rpm_from_thrust(p, vehicle.thrust_from_rpm(p, rpm)) == pytest.approx(rpm)


def test_state_with_wrong_size_is_rejected():
    with pytest.raises(ValueError, match='10'):
        vehicle.derivative(np.zeros(9), (0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match='dt'):
        vehicle.rk4_step(np.zeros(10), (0.0, 0.0, 0.0), 0.0)
    with pytest.raises(ValueError, match='controls'):
        vehicle.simulate(vehicle.remus100(), (1.0, 0.0), 1.0)


def test_jacobian_has_the_kinematic_rows_in_closed_form_and_sees_the_current():
    p = vehicle.remus100()
    th, psi = 0.3, -1.1
    s = np.array([5.0, -2.0, 10.0, th, psi, 1.4, 0.1, -0.05, 0.02, -0.03])
    controls = (4.0, 0.05, -0.02)
    current = (0.3, -0.2, 0.1)
    jac = vehicle.jacobian(p, s, controls, current)
    rz = np.array([[math.cos(psi), -math.sin(psi), 0.0],
                   [math.sin(psi), math.cos(psi), 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[math.cos(th), 0.0, math.sin(th)], [0.0, 1.0, 0.0],
                   [-math.sin(th), 0.0, math.cos(th)]])
    np.testing.assert_allclose(jac[0:3, 5:8], rz @ ry, atol=1e-8)     # (x, y, z)' = R (u, v, w)
    assert jac[3, 8] == pytest.approx(1.0, abs=1e-8)                   # theta' = q
    assert jac[4, 9] == pytest.approx(1.0 / math.cos(th), abs=1e-8)    # psi' = r / cos(theta)
    # the dynamics rows: central differences of the derivative in that current
    for i in (3, 4, 5, 7):
        step = np.zeros(10)
        step[i] = 1e-6
        expected = (vehicle.derivative(s + step, controls, p, current)
                    - vehicle.derivative(s - step, controls, p, current)) / 2e-6
        np.testing.assert_allclose(jac[:, i], expected, rtol=1e-9, atol=1e-12)
    still = vehicle.jacobian(p, s, controls)
    assert np.max(np.abs(still[5:, 3:5] - jac[5:, 3:5])) > 1e-3    # the current matters


def test_open_loop_inputs_are_refused_naming_the_argument():
    p = vehicle.remus100()
    s0 = vehicle.initial_state(u=1.0)
    cases = [
        (lambda: vehicle.rk4_step(s0, (1.0, 0.0), DT, p),
         'controls (thrust, rudder, stern_plane) must be 3 finite numbers'),
        (lambda: vehicle.rk4_step(s0, (1.0, 0.0, 0.0), DT, p, (0.0, math.nan, 0.0)),
         'current_ned must be 3 finite numbers'),
        (lambda: vehicle.simulate(p, (1.0, 0.0, 0.0), 1.0, s0, current_ned=(0.0, 0.0)),
         'current_ned must be 3 finite numbers'),
        (lambda: vehicle.simulate(p, (1.0, 0.0, math.inf), 1.0, s0),
         'controls (thrust, rudder, stern_plane) must be 3 finite numbers'),
        (lambda: vehicle.simulate(p, lambda t, s: (1.0, 0.0), 1.0, s0),
         'controls returned by the schedule must be 3 finite numbers'),
        (lambda: vehicle.simulate(p, (1.0, 0.0, 0.0), 1.0, s0, initial_actuators=(0.0,)),
         'initial_actuators must be 3 finite numbers'),
    ]
    for call, message in cases:
        with pytest.raises(ValueError) as refused:
            call()
        assert str(refused.value).startswith(message + ', got ')
    for dt in (0.0, -0.02, math.nan, math.inf):
        with pytest.raises(ValueError) as refused:
            vehicle.simulate(p, (1.0, 0.0, 0.0), 1.0, s0, dt=dt)
        assert str(refused.value) == f'dt must be a positive finite time step, got {dt!r}'
    for duration in (-1.0, math.nan, math.inf):
        with pytest.raises(ValueError) as refused:
            vehicle.simulate(p, (1.0, 0.0, 0.0), duration, s0)
        assert str(refused.value) == f'duration must be finite and >= 0 s, got {duration!r}'
    t, states = vehicle.simulate(p, (1.0, 0.0, 0.0), 0.0, s0)     # no time: the start only
    np.testing.assert_array_equal(t, [0.0])
    np.testing.assert_array_equal(states, [s0])


def test_simulate_flies_the_model_step_in_the_current_from_the_actuators_given():
    p = vehicle.remus100()
    mdl = vehicle.model(p)
    current = (0.2, -0.1, 0.05)
    s0 = vehicle.initial_state(u=1.2, psi=0.4)
    command, start = (5.0, 0.1, -0.05), (2.0, -0.1, 0.1)
    t, states, acts = vehicle.simulate_actuated(p, command, 0.5, s0, current_ned=current,
                                                initial_actuators=start)
    np.testing.assert_allclose(np.diff(t), 0.02, atol=1e-15)      # the default step
    s, a = tuple(s0), start
    for k in range(25):
        s, a, _ = mdl.step(s, a, command, *current, 0.02)
        np.testing.assert_array_equal(states[k + 1], s)
        np.testing.assert_array_equal(acts[k + 1], a)
    t2, states2 = vehicle.simulate(p, command, 0.5, s0, current_ned=current,
                                   initial_actuators=start)
    np.testing.assert_array_equal(states2, states)


def test_energy_is_the_kinetic_energy_plus_every_restoring_potential():
    p = vehicle.remus100(x_g=0.01, x_b=0.003, z_b=-0.002)
    s = np.array([3.0, -1.0, 12.0, 0.4, 1.0, 1.3, 0.2, -0.1, 0.05, -0.04])
    nu = s[5:]
    W, B = p.weight, p.buoyancy
    expected = (0.5 * nu @ vehicle.mass_matrix(p) @ nu
                + (p.z_g * W - p.z_b * B) * (1.0 - math.cos(0.4))
                + (p.x_g * W - p.x_b * B) * math.sin(0.4) - (W - B) * 12.0)
    assert vehicle.energy(s, p) == pytest.approx(expected, rel=1e-14)
    level = s.copy()
    level[3] = 0.0
    assert vehicle.energy(level, p) == pytest.approx(
        0.5 * nu @ vehicle.mass_matrix(p) @ nu - (W - B) * 12.0, rel=1e-14)


def test_vector_inputs_must_be_flat_finite_numbers_and_the_message_shows_the_value():
    p = vehicle.remus100()
    s0 = vehicle.initial_state(u=1.0)
    names = 'state [x, y, z, theta, psi, u, v, w, q, r]'
    cases = [
        (lambda: vehicle.derivative(s0[:9], (1.0, 0.0, 0.0), p), s0[:9],
         f'{names} must be 10 finite numbers'),
        (lambda: vehicle.derivative([s0[:5], s0[5:9]], (1.0, 0.0, 0.0), p),
         [s0[:5], s0[5:9]], f'{names} must be 10 numbers'),              # ragged
        (lambda: vehicle.derivative([None] * 10, (1.0, 0.0, 0.0), p), [None] * 10,
         f'{names} must be 10 finite numbers'),                          # NaN as floats
        (lambda: vehicle.rk4_step([math.inf] + [0.0] * 9, (1.0, 0.0, 0.0), DT, p),
         [math.inf] + [0.0] * 9, f'{names} must be 10 finite numbers'),
        (lambda: vehicle.energy(['x'] * 10, p), ['x'] * 10, f'{names} must be 10 numbers'),
        (lambda: vehicle.derivative(s0, (1.0, None, 0.0), p), (1.0, None, 0.0),
         'controls (thrust, rudder, stern_plane) must be 3 finite numbers'),
        (lambda: vehicle.derivative(s0, ((1.0, 0.0), (0.0, 0.0)), p), ((1.0, 0.0), (0.0, 0.0)),
         'controls (thrust, rudder, stern_plane) must be 3 finite numbers'),
        (lambda: vehicle.derivative(s0, (1.0, 0.0, 0.0), p, ('n', 'e', 'd')), ('n', 'e', 'd'),
         'current_ned must be 3 numbers'),
        (lambda: vehicle.initial_state((1.0, 2.0)), (1.0, 2.0),
         'position must be 3 finite numbers'),
        (lambda: vehicle.initial_state((1.0, None, 2.0)), (1.0, None, 2.0),
         'position must be 3 finite numbers'),
    ]
    for call, value, message in cases:
        with pytest.raises(ValueError) as refused:
            call()
        assert str(refused.value) == f'{message}, got {value!r}'
    # what is taken: the right count of numbers in any shape, as Python floats
    np.testing.assert_array_equal(vehicle.derivative(s0.reshape(2, 5), (1.0, 0.0, 0.0), p),
                                  vehicle.derivative(s0, (1.0, 0.0, 0.0), p))
    taken = vehicle.initial_state(np.array([1, 2, 3]), psi=0.5)
    assert taken.dtype == float and taken[:3].tolist() == [1.0, 2.0, 3.0]
    assert vehicle.finite_vector(np.arange(3), 3, 'v') == (0.0, 1.0, 2.0)
    assert all(type(c) is float for c in vehicle.finite_vector((True, 2, 3.5), 3, 'v'))


@settings(max_examples=300, deadline=None)
@given(a=st.floats(-1e6, 1e6))
def test_wrap_angle_is_the_exact_remainder_into_minus_pi_exclusive_to_pi(a):
    wrapped = vehicle.wrap_angle(a)
    assert -math.pi < wrapped <= math.pi
    # exact: a - wrapped is a whole number of the float 2 pi, with no rounding on the way
    turns = (Fraction(a) - Fraction(wrapped)) / Fraction(2.0 * math.pi)
    assert turns.denominator == 1
    if -math.pi < a <= math.pi:
        assert wrapped == a


def test_wrap_angle_sends_minus_pi_and_odd_multiples_of_pi_to_pi():
    assert vehicle.wrap_angle(-math.pi) == math.pi
    assert vehicle.wrap_angle(math.pi) == math.pi
    assert vehicle.wrap_angle(3.0 * math.pi) == math.pi
    assert vehicle.wrap_angle(-3.0 * math.pi) == math.pi
    assert vehicle.wrap_angle(0.1) == 0.1
    assert vehicle.wrap_angle(-0.0) == 0.0
    just_below = math.nextafter(-math.pi, 0.0)
    assert vehicle.wrap_angle(just_below) == just_below
    assert vehicle.wrap_angle(4.0) == 4.0 - 2.0 * math.pi
