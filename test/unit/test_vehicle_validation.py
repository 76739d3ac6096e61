"""
Validation of the plants against published figures (docs/vehicle-model.md, its table).

Prestero (2001) figures: his propeller point (Table C.9) and cruise speed (Table 8.1), his
simulated rudder and stern-plane steps (Figs. 8-1 to 8-15, values read off the plots), the
sea-trial turn (Sec. 7.5.1), his fin coefficients and combined cross terms (Tables B.1,
B.2, C.10, 2.2), the open-loop instability of his linearised depth plane (Ch. 9). The MSS
plant against an independent transcription of Fossen's ``remus100.m``.
"""

import dataclasses
import math

import numpy as np
import pytest

from quatlos_ros.sim import vehicle

D2R = math.pi / 180.0
#: Prestero's propeller thrust at 1500 rpm (Table C.9) and the resulting speed (Table 8.1).
X_PROP, U_CRUISE = 3.86, 1.54


def _prestero(**changes):
    """Prestero's runs: fins that move at once (his model has no servo), as given."""
    return vehicle.remus100(fin_rate=math.inf, **changes)


def _neutral(**changes):
    p = _prestero(**changes)
    return dataclasses.replace(p, buoyancy=p.weight)


def _run(params, schedule, seconds, u0=U_CRUISE, dt=0.01):
    return vehicle.simulate(params, schedule, seconds, vehicle.initial_state(u=u0), dt=dt)


# ------------------------------------------------------------------------ steady speed


def test_prestero_propeller_thrust_gives_the_thesis_cruise_speed():
    p = _neutral()
    u_steady = math.sqrt(X_PROP / -p.X_uu)                 # X_prop + X_uu u|u| = 0
    assert u_steady == pytest.approx(U_CRUISE, abs=0.005)
    assert vehicle.nominal_thrust(p, u_steady) == pytest.approx(X_PROP, rel=1e-12)

    # and the vehicle gets there from 1 m/s; a stern-plane pitch hold keeps the open-loop
    # unstable pitch-heave mode down (the u-q coupling of the CG below the CB excites it)
    def pitch_hold(t, s):
        return X_PROP, 0.0, 1.0 * s[3] + 1.0 * s[8]

    _, states = _run(p, pitch_hold, 200.0, u0=1.0, dt=0.02)
    assert states[-1, 5] == pytest.approx(u_steady, abs=1e-3)
    assert abs(states[-1, 3]) < 1e-4


def test_the_seven_newtons_of_buoyancy_cost_thrust_on_a_level_run():
    p = vehicle.remus100()
    state, controls = vehicle.trim(p, 1.5)
    theta = state[3]
    assert theta < 0.0 and state[7] < 0.0            # nose down, flow from below the hull
    # the surge balance of the trim: thrust = drag + the buoyancy's share along the axis
    assert controls.thrust == pytest.approx(vehicle.nominal_thrust(p, 1.5)
                                            + p.net_buoyancy * -math.sin(theta), rel=1e-6)
    assert abs(controls.stern_plane) < p.max_fin_angle     # held within the stern planes
    # below about 1.2 m/s there is not enough stern plane to hold the depth
    assert abs(vehicle.trim(p, 1.1)[1].stern_plane) > p.max_fin_angle


# ------------------------------------------------------------------------ turning


def test_rudder_steps_turn_as_in_prestero_figures_and_near_the_sea_trial_rate():
    """
    Figs. 8-1 to 8-3: +4 deg rudder at 10-40 s, -4 deg at 40-70 s from Table 8.1's state.

    His model turns at -9.0 deg/s (mean 25-38 s) and +9.3 deg/s (50-68 s) at 1.38-1.40 m/s;
    REMUS at sea turned at about 10 deg/s with 4 deg of rudder (Sec. 7.5.1).
    """
    p = _neutral()

    def steps(t, s):
        return X_PROP, (4.0 if 10.0 <= t < 40.0 else -4.0 if 40.0 <= t < 70.0 else 0.0) * D2R, 0

    t, states = _run(p, steps, 70.0)
    r = np.degrees(states[:, 9])
    port, starboard = (t >= 25.0) & (t <= 38.0), (t >= 50.0) & (t <= 68.0)
    assert np.mean(r[port]) == pytest.approx(-9.0, rel=0.05)       # to port: dr > 0
    assert np.mean(r[starboard]) == pytest.approx(9.3, rel=0.05)
    assert np.mean(states[port, 5]) == pytest.approx(1.39, abs=0.02)
    assert abs(np.mean(r[port])) == pytest.approx(10.0, rel=0.15)  # sea trial, approximate


def test_full_rudder_turning_circle_is_the_same_at_every_speed():
    """Fin lift and hull forces both scale with u^2 and there is no linear damping."""
    p = _neutral()
    diameters = []
    for u in (1.0, 1.5, 2.0):
        thrust = vehicle.nominal_thrust(p, u)
        _, states = _run(p, (thrust, p.max_fin_angle, 0.0), 80.0, u0=u, dt=0.02)
        late = states[-1000:]
        speed = np.mean(np.hypot(late[:, 5], late[:, 6]))
        diameters.append(2.0 * speed / abs(np.mean(late[:, 9])))
    assert max(diameters) / min(diameters) < 1.01
    assert 8.0 < diameters[1] / p.length < 11.0            # about 9 body lengths (12.1 m)


# ------------------------------------------------------------------------ pitching


@pytest.mark.parametrize('stern, weight_minus_buoyancy, thesis_pitch', [
    (-4.0, 2.26, 24.5),     # Figs. 8-6 to 8-10: pitching up
    (8.0, -6.63, -36.5),    # Figs. 8-11 to 8-15: pitching down
])
def test_stern_plane_steps_pitch_the_thesis_way_a_quarter_slower(stern, weight_minus_buoyancy,
                                                                 thesis_pitch):
    """
    Step at 2 s from Table 8.1's state, the ballast his force plots show; pitch at 3.8 s.

    The Appendix B coefficients pitch 20-30 % less than his own figures (his figures do not
    follow from his printed coefficients; docs/vehicle-model.md): the test allows 35 %.
    """
    p = _prestero(buoyancy=299.0 - weight_minus_buoyancy)
    t, states = _run(p, lambda t, s: (X_PROP, 0.0, stern * D2R if t >= 2.0 else 0.0), 3.8)
    pitch = math.degrees(states[-1, 3])
    assert math.copysign(1.0, pitch) == math.copysign(1.0, thesis_pitch)
    assert 0.65 < pitch / thesis_pitch < 1.0
    # a negative stern plane pitches the nose up, a positive one down (Prestero Fig. 4-2)
    assert math.copysign(1.0, pitch) == -math.copysign(1.0, stern)


# ------------------------------------------------------------------------ stability


def _plane_eigenvalues(params, u):
    p = dataclasses.replace(params, buoyancy=params.weight)
    s = vehicle.initial_state(u=u)
    jac = vehicle.jacobian(p, s, (vehicle.nominal_thrust(p, u), 0.0, 0.0))
    sway_yaw = jac[np.ix_([6, 9], [6, 9])]
    heave_pitch = jac[np.ix_([7, 8, 3], [7, 8, 3])]
    return np.linalg.eigvals(sway_yaw), np.linalg.eigvals(heave_pitch), np.linalg.eigvals(
        jac[np.ix_([3, 5, 6, 7, 8, 9], [3, 5, 6, 7, 8, 9])])


def test_remus_is_open_loop_unstable_in_yaw_and_pitch_as_prestero_finds():
    """
    The Munk moments (in N_uv, M_uw) beat the fin and body lift.

    A sway-yaw divergence that grows with speed, and Prestero's unstable oscillatory
    depth-plane pair (his Ch. 9).
    """
    p = vehicle.remus100()
    divergence = []
    for u in (1.0, 1.5, 2.0):
        sway_yaw, heave_pitch, _ = _plane_eigenvalues(p, u)
        assert np.sum(sway_yaw.real > 0.0) == 1 and np.all(sway_yaw.imag == 0.0)
        divergence.append(sway_yaw.real.max() / u)
        if u <= 1.5:
            pair = heave_pitch[np.abs(heave_pitch.imag) > 0.0]
            assert pair.size == 2 and np.all(pair.real > 0.0)
    # the yaw divergence rate is proportional to the speed (all terms scale with u)
    assert max(divergence) / min(divergence) < 1.001


def test_mss_plant_is_open_loop_stable():
    p = vehicle.mss_remus100()
    for u in (1.0, 1.5, 2.0):
        *_, full = _plane_eigenvalues(p, u)
        assert np.all(full.real < 0.0)


# ------------------------------------------------------------------------ coefficients


def test_prestero_combined_coefficients_put_the_fins_at_x_fin_minus_0_638():
    """
    The fin post of Table 2.2, x_fin = -0.638 m, is where Prestero's coefficients put it.

    The fin coefficients (Table C.10) and the combined cross terms (Tables B.1, B.2): fin
    lift at the local angle of attack ``dr - (v + x_fin r)/u`` (eqs. 4.41-4.45) plus the
    Munk parts.
    """
    p = vehicle.remus100()
    assert p.N_uudr / p.Y_uudr == pytest.approx(-0.638, abs=5e-4)
    assert -p.M_uuds / p.Z_uuds == pytest.approx(-0.638, abs=5e-4)

    def implied(x_fin):
        return {'Y_ur': p.X_udot - p.Y_uudr * x_fin,
                'Z_uq': -p.X_udot - p.Z_uuds * x_fin,
                'M_uq': -p.Z_qdot + p.Z_uuds * x_fin * x_fin,
                'N_ur': p.Y_rdot - p.Y_uudr * x_fin * x_fin}

    for name, value in implied(p.x_fin).items():
        assert getattr(p, name) == pytest.approx(value, abs=0.02), name
    # the -0.6827 m of some re-implementations does not reproduce them
    assert max(abs(getattr(p, n) - v) for n, v in implied(-0.6827).items()) > 0.3


# ------------------------------------------------------------------------ the MSS plant


def _mss_remus100_m_terms():
    """
    Return the fixed terms of MSS ``remus100.m`` as it computes them (see below).

    rho, length, dia, a, b (the spheroid's half axes), g, m (kg), z_g, m_rb (6x6 rigid
    body about the CO), mass (m_rb + Lamb's added mass, 6x6).
    """
    rho, length, dia = 1026.0, 1.6, 0.19
    a, b = 1.0096 * length / 2.0, 1.0096 * dia / 2.0
    s2 = math.sin(math.radians(63.446827)) ** 2
    g = 9.7803253359 * (1 + 0.001931853 * s2) / math.sqrt(1 - 0.00669438 * s2)
    m = 4.0 / 3.0 * math.pi * 1025.0 * a * b * b
    i_y = 0.2 * m * (a * a + b * b)
    z_g = 0.02
    skew = (lambda v: np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]]))
    h = np.eye(6)
    h[:3, 3:] = skew([0.0, 0.0, z_g]).T
    m_rb = h.T @ np.diag([m, m, m, 0.4 * m * b * b, i_y, i_y]) @ h
    m_a0 = 4.0 / 3.0 * math.pi * rho * a * b * b
    e = math.sqrt(1 - (b / a) ** 2)
    lg = math.log((1 + e) / (1 - e))
    al = 2 * (1 - e * e) / e ** 3 * (0.5 * lg - e)
    be = 1 / e ** 2 - (1 - e * e) / (2 * e ** 3) * lg
    kp = e ** 4 * (be - al) / ((2 - e * e) * (2 * e * e - (2 - e * e) * (be - al)))
    i_a = kp * 0.2 * m_a0 * (a * a + b * b)
    mass = m_rb + np.diag([m_a0 * al / (2 - al), m_a0 * be / (2 - be), m_a0 * be / (2 - be),
                           0.3 * 0.4 * m_a0 * b * b, i_a, i_a])
    return {'rho': rho, 'length': length, 'dia': dia, 'a': a, 'b': b, 'g': g, 'm': m,
            'z_g': z_g, 'm_rb': m_rb, 'mass': mass}


def _mss_remus100_m(s, thrust, rudder_fossen, stern):
    """
    Independent transcription of MSS ``CRAFT/AUV/models/remus100.m``, 5-DOF (p = phi = 0).

    Its formulas as it writes them: spheroid rigid body about the CO (H' M H), Lamb's added
    mass with ``C_A`` zeroed, ``Dmtrx`` with the faded surge term, ``forceLiftDrag`` in
    alpha, the 21-strip ``crossFlowDrag`` with ``cylinderDrag``'s C_d(Re), fin forces on
    ``U_rh^2``/``U_rv^2``. ``thrust`` is the net ``(1 - t) X_prop``; Fossen's rudder sign.
    """
    t = _mss_remus100_m_terms()
    rho, length, dia, a, b = t['rho'], t['length'], t['dia'], t['a'], t['b']
    g, m, z_g, m_rb, mass = t['g'], t['m'], t['z_g'], t['m_rb'], t['mass']
    skew = (lambda v: np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]]))
    th, psi, u, v, w, q, r = s[3:]
    nu = np.array([u, v, w, 0.0, q, r])
    n1 = m_rb[:3, :3] @ nu[:3] + m_rb[:3, 3:] @ nu[3:]
    n2 = m_rb[3:, :3] @ nu[:3] + m_rb[3:, 3:] @ nu[3:]
    coriolis = np.block([[np.zeros((3, 3)), -skew(n1)], [-skew(n1), -skew(n2)]]) @ nu
    weight = m * g
    w5 = math.sqrt(weight * z_g / mass[4, 4])
    damping = np.array([mass[0, 0] / 20 * math.exp(-3 * math.sqrt(u + v * v)),
                        mass[1, 1] / 20, mass[2, 2] / 20, 0.0, mass[4, 4] * 1.6 * w5,
                        mass[5, 5]]) * nu
    area = 0.7 * length * dia
    cd_0 = 0.42 * math.pi * b * b / area
    aspect = dia * dia / area
    cl_alpha = math.pi * aspect / (1 + math.sqrt(1 + (aspect / 2) ** 2))
    alpha = math.atan2(w, u)
    speed2 = u * u + v * v + w * w
    cl = cl_alpha * alpha
    drag = 0.5 * rho * speed2 * area * (cd_0 + cl * cl / (math.pi * 0.3 * aspect))
    lift = 0.5 * rho * speed2 * area * cl
    re = math.hypot(v, w) * length * 1e6
    cd = np.interp(re, [10211.0, 60881.0, 118086.0, 214709.0, 230940.0, 271581.0, 297098.0,
                        325252.0], [1.20769, 1.21093, 1.21134, 1.21171, 1.20109, 1.16918,
                                    1.11163, 1.00926])
    kappa = np.interp(length / dia, [5, 10], [0.62, 0.68] if re < 2e5 else [0.80, 0.82])
    k = 0.5 * 1025.0 * dia * cd * kappa
    cross = np.zeros(6)
    for x in np.linspace(-length / 2, length / 2, 21):
        yh, zh = (v + x * r) * abs(v + x * r), (w + x * q) * abs(w + x * q)
        cross += -k * length / 20 * np.array([0, yh, zh, 0, x * zh, x * yh])
    urh2, urv2 = u * u + v * v, u * u + w * w
    y_r = -0.5 * rho * urh2 * 2 * 0.00665 * 0.5 * rudder_fossen
    z_s = -0.5 * rho * urv2 * 2 * 0.00665 * 0.7 * stern
    x_fins = (y_r * rudder_fossen + z_s * stern)
    tau = np.array([thrust + x_fins - math.cos(alpha) * drag + math.sin(alpha) * lift, y_r,
                    z_s - math.sin(alpha) * drag - math.cos(alpha) * lift, 0.0, a * z_s,
                    -a * y_r])
    restoring = np.array([0.0, 0.0, 0.0, 0.0, z_g * weight * math.sin(th), 0.0])
    rows = [0, 1, 2, 4, 5]
    rhs = (tau + cross - coriolis - damping - restoring)[rows]
    nu_dot = np.linalg.solve(mass[np.ix_(rows, rows)], rhs)
    uh = math.cos(th) * u + math.sin(th) * w
    return np.array([math.cos(psi) * uh - math.sin(psi) * v, math.sin(psi) * uh
                     + math.cos(psi) * v, math.cos(th) * w - math.sin(th) * u, q,
                     r / math.cos(th), *nu_dot])


def test_mss_plant_coefficients_are_the_terms_remus100_m_computes():
    """
    Every coefficient of the MSS plant is the term ``remus100.m`` computes, mapped.

    Against the transcription's own matrices and formulas: weight and buoyancy, the rigid
    body and added mass (diagonal of M), ``Dmtrx``'s time constants and pitch damping,
    ``forceLiftDrag`` linearised at alpha = 0, the fins at x = -a, the subcritical strip
    cross-flow of ``crossFlowDrag`` / ``cylinderDrag`` over 21 strips of L/20, and the
    actuator limits of the header: fins +-20 deg, the Wageningen B3 propeller at 1525 rpm.
    """
    p = vehicle.mss_remus100()
    t = _mss_remus100_m_terms()
    rho, length, dia, a, b = t['rho'], t['length'], t['dia'], t['a'], t['b']
    m_rb, mass, weight = t['m_rb'], t['mass'], t['m'] * t['g']
    exact = pytest.approx
    assert (p.rho, p.length, p.diameter, p.x_g, p.z_g) == (rho, length, dia, 0.0, t['z_g'])
    assert p.weight == exact(weight, rel=1e-12) and p.buoyancy == exact(weight, rel=1e-12)
    assert p.gravity == exact(t['g'], rel=1e-12)
    assert p.I_yy == exact(m_rb[4, 4], rel=1e-12) and p.I_zz == exact(m_rb[5, 5], rel=1e-12)
    added = np.diag(mass - m_rb)
    assert (p.X_udot, p.Y_vdot, p.Z_wdot) == exact(tuple(-added[:3]), rel=1e-12)
    assert (p.M_qdot, p.N_rdot) == exact(tuple(-added[4:]), rel=1e-12)
    # Dmtrx: T2 = T3 = 20 s, T6 = 1 s, pitch zeta5 = 0.8 of w5 = sqrt(W z_g / M55)
    w5 = math.sqrt(weight * t['z_g'] / mass[4, 4])
    damping = (-mass[1, 1] / 20.0, -mass[2, 2] / 20.0, -mass[5, 5])
    assert (p.Y_v, p.Z_w, p.N_r) == exact(damping, rel=1e-12)
    assert p.M_q == exact(-mass[4, 4] * 2.0 * 0.8 * w5, rel=1e-12)
    area = 0.7 * length * dia
    cd_0 = 0.42 * math.pi * b * b / area
    aspect = dia * dia / area
    cl_alpha = math.pi * aspect / (1.0 + math.sqrt(1.0 + (aspect / 2.0) ** 2))
    assert p.X_uu == exact(-0.5 * rho * area * cd_0, rel=1e-12)
    assert p.Z_uw == exact(-0.5 * rho * area * (cl_alpha + cd_0), rel=1e-12)
    rudder, stern = 0.5 * rho * 2 * 0.00665 * 0.5, 0.5 * rho * 2 * 0.00665 * 0.7
    assert (p.Y_uudr, p.N_uudr, p.X_uudrdr) == exact((rudder, -a * rudder, -rudder), rel=1e-12)
    assert (p.Z_uuds, p.M_uuds, p.X_uudsds) == exact((-stern, -a * stern, -stern), rel=1e-12)
    assert p.x_fin == exact(-a, rel=1e-12)
    # subcritical cross-flow: C_d 1.21 (cylinderDrag's plateau, 1.2077-1.2117 below
    # Re 2e5) times kappa(L/D) interpolated between 0.62 (L/D 5) and 0.68 (L/D 10)
    kappa = float(np.interp(length / dia, [5.0, 10.0], [0.62, 0.68]))
    assert p.crossflow_coefficient == exact(0.5 * 1025.0 * dia * 1.21 * kappa, rel=1e-12)
    assert p.crossflow_half_length == exact(21 * length / 20 / 2, rel=1e-12)
    # the header's limits; the propeller: KT(J) of the B3 line through (0, 0.4566) and
    # (0.6632, 0.1798), J = 0.944 U / (n D) at U = 2.5 m/s, 1525 rpm, thrust deduction 0.1
    n, d_prop = 1525.0 / 60.0, 0.14

    def kt(j):
        return 0.4566 - (0.4566 - 0.1798) * j / 0.6632
    forward = 0.9 * rho * d_prop ** 4 * kt(0.944 * 2.5 / (n * d_prop)) * n * n
    assert p.max_fin_angle == exact(math.radians(20.0), rel=1e-12)
    assert p.fin_rate == exact(math.radians(30.0), rel=1e-12)
    assert p.max_thrust == exact(forward, rel=1e-12) == exact(41.2, abs=0.05)
    assert p.max_reverse_thrust == exact(0.9 * rho * d_prop ** 4 * kt(0.0) * n * n, rel=1e-12)
    assert (p.rpm_reference, p.thrust_reference) == exact((1525.0, forward), rel=1e-12)
    assert p.thrust_time_constant == 0.5


def _rk4_final(f, s, seconds, dt):
    s = np.array(s, dtype=float)
    for _ in range(int(round(seconds / dt))):
        k1 = f(s)
        k2 = f(s + 0.5 * dt * k1)
        k3 = f(s + 0.5 * dt * k2)
        k4 = f(s + dt * k3)
        s = s + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return s


@pytest.mark.parametrize('thrust, rudder, stern', [
    (14.0, 0.0, 0.0), (30.0, 0.0, 0.0), (14.0, 10.0, 0.0), (14.0, 20.0, 0.0),
    (14.0, 0.0, 10.0)])
def test_mss_plant_flies_like_fossen_remus100_m(thrust, rudder, stern):
    """Steady speed, turn rate and pitch within a few per cent of MSS's own equations."""
    p = vehicle.mss_remus100(fin_rate=math.inf)
    s0 = vehicle.initial_state(u=1.5)
    seconds = 60.0
    _, ours = vehicle.simulate(p, (thrust, rudder * D2R, stern * D2R), seconds, s0, dt=0.02)
    theirs = _rk4_final(lambda s: _mss_remus100_m(s, thrust, -rudder * D2R, stern * D2R),
                        s0, seconds, 0.05)
    ours = ours[-1]
    assert ours[5] == pytest.approx(theirs[5], rel=0.015)                # surge speed
    assert ours[9] == pytest.approx(theirs[9], rel=0.06, abs=1e-6)      # yaw rate
    assert ours[3] == pytest.approx(theirs[3], rel=0.02, abs=2e-3)      # pitch
