"""
5-DOF torpedo AUV with real actuators: Prestero's REMUS 100 and a second plant (MATH.md §7).

State vector (numpy ``(10,)``, SI units)::

    [x, y, z, theta, psi, u, v, w, q, r]
     NED position (m), pitch and yaw (rad), body surge/sway/heave (m/s), pitch/yaw rate (rad/s)

Actuators (:class:`Controls`, beside the state): propeller thrust (N), rudder and stern-plane
deflections (rad). A command is clipped to the plant's limits; the thrust follows it with a
first-order lag, the fins at a bounded rate (:meth:`VehicleModel.step`).

Dynamics, eq. (2) written with the relative velocity ``nu_r = nu - nu_c`` (Fossen 2021,
§10.3)::

    M nu_r' + C(nu_r) nu_r + D(nu_r) nu_r + g(eta) = tau(thrust, rudder, stern_plane)
    nu' = nu_r' + nu_c',   nu_c = R(theta, psi)^T v_c   (v_c: constant current in NED)

term by term the 5-DOF (roll and roll rate zero) part of Prestero's force and moment sums
(Prestero 2001, eq. 4.49 with the coefficients of his Appendix B; docs/vehicle-model.md)::

    X = -(W-B) s(th) + X_uu u|u| + (X_wq - m) w q + X_qq q^2 + (X_vr + m) v r + X_rr r^2 + T
    Y = Y_vv v|v| + Y_rr r|r| + Y_uv u v + (Y_ur - m) u r - m z_g q r + Y_uudr u|u| dr
    Z = (W-B) c(th) + Z_ww w|w| + Z_qq q|q| + Z_uw u w + (Z_uq + m) u q + m z_g q^2
        + Z_uuds u|u| ds
    M = -z_g W s(th) + M_ww w|w| + M_qq q|q| + M_uw u w + M_uq u q + m z_g (v r - w q)
        + M_uuds u|u| ds
    N = N_vv v|v| + N_rr r|r| + N_uv u v + N_ur u r + N_uudr u|u| dr

(x_g = x_b = z_b = 0 shown; the code has the general restoring terms). The velocity-product
terms are evaluated as two parts: ``C(nu_r) nu_r`` in Kirchhoff form from the momentum
``M nu_r`` (rigid body plus added mass, power-free: ``nu^T C nu = 0``), which gives exactly
Prestero's added-mass cross terms X_wq = Z_wdot, X_vr = -Y_vdot, X_qq = Z_qdot,
X_rr = -Y_rdot and the Munk parts of his combined Y_ur, Z_uq, M_uw, M_uq, N_uv, N_ur; and the
remainder of the combined coefficients (body and fin lift), a dissipative ``|u|``-weighted
2x2 block per plane. Cross-flow drag is Prestero's split (``Y_vv v|v| + Y_rr r|r|`` ...) or,
for the MSS plant, the strip integral over the hull (:func:`strip_crossflow`). With
``u >= 0`` the sum is Prestero's equations to rounding; with
``u < 0`` the lift and fin terms change sign with the flow (``|u|``, ``u|u|``) instead of
pumping energy in. With no thrust, fins centred and no current the mechanical energy
(:func:`energy`) never increases.

Plants (:data:`PLANTS`, :func:`plant`): ``'remus100'`` (Prestero 2001, default) and
``'mss_remus100'`` (Fossen's MSS ``remus100.m``, mapped onto the same structure). Every
coefficient, deviation and sign convention: docs/vehicle-model.md.

Sign conventions (Prestero's, Figs. 4-1, 4-2): a positive rudder ``dr`` puts the trailing edge
to port, pushes the tail to starboard (Y > 0) and turns the nose to PORT (N < 0, r < 0); a
positive stern plane ``ds`` puts the trailing edge down, lifts the tail (Z < 0) and pitches
the nose DOWN (M < 0). Fossen's MSS uses the opposite rudder sign; its plant is converted.

The hot path (:meth:`VehicleModel.step`) works on plain floats, not numpy: for a 10-state
model numpy's per-call overhead dominates. ``M^-1`` is precomputed once per parameter set,
and a still-water derivative (``nu_c = 0``, the default) is chosen once per run
(:meth:`VehicleModel.stepper`).
"""

from dataclasses import asdict, dataclass, fields, replace
import functools
import math
from typing import Callable, Dict, NamedTuple, Optional, Sequence, Tuple, Union

import numpy as np

from quatlos_ros.guidance import quaternion

STATE_SIZE = 10
STATE_NAMES = ('x', 'y', 'z', 'theta', 'psi', 'u', 'v', 'w', 'q', 'r')
#: Actuator signals, in the order of :class:`Controls`: N, rad, rad.
ACTUATOR_NAMES = ('thrust', 'rudder', 'stern_plane')

_TWO_PI = 2.0 * math.pi


class Controls(NamedTuple):
    """
    Actuator signals: a command, or the actuator positions.

    ``thrust``: propeller thrust on the hull, N (forward > 0); ``rudder``: rudder deflection,
    rad (> 0 turns the nose to port); ``stern_plane``: stern-plane deflection, rad (> 0
    pitches the nose down). Prestero's sign conventions, see the module docstring.
    """

    thrust: float = 0.0
    rudder: float = 0.0
    stern_plane: float = 0.0


@dataclass(frozen=True)
class VehicleParameters:
    """
    Physical parameters of a 5-DOF torpedo AUV (defaults: Prestero's REMUS 100).

    Marine (SNAME) notation: ``X_udot``, ``N_rr`` ... are the hydrodynamic derivatives, negative
    for added mass and damping. Units: kg, m, s, N, rad. The body origin is the centre of
    buoyancy (CB). Table numbers are Prestero (2001)'s; docs/vehicle-model.md lists every
    value with its source and every deviation. Build variants with :func:`remus100` /
    :func:`plant` overrides or ``dataclasses.replace``; the constructor validates the set.
    """

    name: str = 'remus100'
    source: str = ('Prestero (2001), MIT/WHOI MSc thesis, Appendix B / C coefficients')
    # --- rigid body and hydrostatics ------------------------------------------------------
    weight: float = 299.0        # N, W; Table 2.3
    buoyancy: float = 306.0      # N, B; Table 2.3 (ballasted ~1.5 lbf positive, Sec. 2.4)
    gravity: float = 9.81        # m/s^2 (m = W / g = 30.48 kg)
    length: float = 1.33         # m, hull length; Table 2.1
    diameter: float = 0.191      # m, maximum hull diameter; Table 2.1
    rho: float = 1030.0          # kg/m^3, sea water; Prestero Ch. 4
    I_yy: float = 3.45           # kg m^2 about the CB; measured (Prestero Ch. 2)
    I_zz: float = 3.45           # kg m^2 about the CB; measured (Prestero Ch. 2)
    x_g: float = 0.0             # m, CG w.r.t. the CB; Prestero Ch. 2
    z_g: float = 0.0196          # m, CG below the CB (BG > 0: pitch-stable); Prestero Ch. 2
    x_b: float = 0.0             # m, CB w.r.t. the origin (origin at the CB)
    z_b: float = 0.0             # m
    # --- added mass (Table C.5) -------------------------------------------------------------
    X_udot: float = -0.93        # kg
    Y_vdot: float = -35.5        # kg
    Z_wdot: float = -35.5        # kg
    M_qdot: float = -4.88        # kg m^2
    N_rdot: float = -4.88        # kg m^2
    Y_rdot: float = 1.93         # kg m
    N_vdot: float = 1.93         # kg m   (= Y_rdot: symmetric added mass)
    Z_qdot: float = -1.93        # kg m
    M_wdot: float = -1.93        # kg m   (= Z_qdot)
    #: True: the added-mass Coriolis/centripetal terms (Prestero's cross terms, Tables
    #: C.6-C.8, and the Munk parts of the combined coefficients) are in the model. False:
    #: MSS's 5-DOF choice (its C_A Munk and pitching entries zeroed), and the combined
    #: coefficients below are lift only.
    added_mass_coriolis: bool = True
    # --- axial and cross-flow drag (Tables C.1, C.2; Appendix B) ---------------------------
    X_uu: float = -1.62          # kg/m; Table C.1 (with T = 3.86 N: the thesis's 1.54 m/s)
    Y_vv: float = -1310.0        # kg/m; Table C.2 / B.1: -131 x 10, Prestero's sea-trial
    #                              adjustment (Table 8.2). Not a misprint: see the docs.
    Y_rr: float = 0.632          # kg m/rad^2; Table C.2
    Z_ww: float = -131.0         # kg/m; Table C.2 / B.1 (Table 8.2's x 10 not carried over)
    Z_qq: float = -0.632         # kg m/rad^2; Table C.2
    M_ww: float = 3.18           # kg; Table C.2
    M_qq: float = -188.0         # kg m^2/rad^2; Table C.2 / B.2
    N_vv: float = -3.18          # kg; Table C.2
    N_rr: float = -94.0          # kg m^2/rad^2; Table C.2 / B.2
    #: Cross-flow drag as a strip integral instead (MSS's form, 0 = off): each station x of
    #: a cylinder of half-length ``crossflow_half_length`` (m) takes
    #: ``-crossflow_coefficient (v + x r)|v + x r|`` per metre (kg/m^2, 1/2 rho D C_d).
    crossflow_coefficient: float = 0.0
    crossflow_half_length: float = 0.0
    # --- combined lift / Munk terms (Tables B.1, B.2: body lift + fin lift + added mass) ---
    Y_uv: float = -28.6          # kg/m
    Y_ur: float = 5.22           # kg/rad
    Z_uw: float = -28.6          # kg/m
    Z_uq: float = -5.22          # kg/rad
    M_uw: float = 24.0           # kg
    M_uq: float = -2.0           # kg m/rad
    N_uv: float = -24.0          # kg
    N_ur: float = -2.0           # kg m/rad
    # --- linear damping: none in Prestero's model (measured and decided: docs) -----------
    X_u: float = 0.0             # kg/s
    Y_v: float = 0.0             # kg/s
    Z_w: float = 0.0             # kg/s
    M_q: float = 0.0             # kg m^2/s
    N_r: float = 0.0             # kg m^2/s
    # --- fins (Table C.10 lift; Table 2.2 geometry and limit) -----------------------------
    Y_uudr: float = 9.64         # kg/(m rad), rudder side force per u|u| dr
    N_uudr: float = -6.15        # kg/rad, rudder yaw moment per u|u| dr
    Z_uuds: float = -9.64        # kg/(m rad), stern-plane heave force per u|u| ds
    M_uuds: float = -6.15        # kg/rad, stern-plane pitch moment per u|u| ds
    X_uudrdr: float = 0.0        # kg/(m rad^2), rudder drag (none in Prestero; MSS has it)
    X_uudsds: float = 0.0        # kg/(m rad^2), stern-plane drag
    x_fin: float = -0.638        # m, fin post behind the CB; Table 2.2 (= N_uudr / Y_uudr)
    max_fin_angle: float = math.radians(13.6)  # rad; Table 2.2
    fin_rate: float = math.radians(30.0)  # rad/s; ASSUMED servo slew rate (docs)
    # --- propeller -------------------------------------------------------------------------
    max_thrust: float = 10.0     # N; ~2.5 m/s top speed (REMUS 100), 3.86 N cruise
    max_reverse_thrust: float = 5.0  # N; ASSUMED, half of max_thrust
    thrust_time_constant: float = 0.5  # s; propeller-speed lag 1 s (MSS) on T ~ n^2
    rpm_reference: float = 1500.0  # rpm at thrust_reference; Table C.9
    thrust_reference: float = 3.86  # N at rpm_reference; Table C.9 (T ~ n|n| assumed)
    # --- simulator bound -------------------------------------------------------------------
    max_pitch: float = math.radians(80.0)  # rad; |theta| is held below this (psi' = r/cos)

    def __post_init__(self) -> None:
        """Validate the parameter set; raise ``ValueError`` listing every problem."""
        problems = []
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, (str, bool)):
                continue
            if not isinstance(value, (int, float)) or math.isnan(value) or (
                    math.isinf(value) and f.name != 'fin_rate'):
                problems.append(f'{f.name} must be a finite number (got {value!r})')
        if problems:
            raise ValueError('invalid vehicle parameters: ' + '; '.join(problems))
        for key in ('weight', 'buoyancy', 'length', 'diameter', 'rho', 'gravity', 'I_yy',
                    'I_zz', 'max_fin_angle', 'fin_rate', 'max_thrust', 'rpm_reference',
                    'thrust_reference'):
            if getattr(self, key) <= 0.0:
                problems.append(f'{key} must be > 0 (got {getattr(self, key)!r})')
        for key in ('max_reverse_thrust', 'thrust_time_constant', 'crossflow_coefficient',
                    'crossflow_half_length'):
            if getattr(self, key) < 0.0:
                problems.append(f'{key} must be >= 0 (got {getattr(self, key)!r})')
        for key in ('X_udot', 'Y_vdot', 'Z_wdot', 'M_qdot', 'N_rdot', 'X_uu', 'Y_vv',
                    'Z_ww', 'M_qq', 'N_rr', 'X_u', 'Y_v', 'Z_w', 'M_q', 'N_r', 'X_uudrdr',
                    'X_uudsds'):
            if getattr(self, key) > 0.0:
                problems.append(f'{key} must be <= 0 (marine sign convention; '
                                f'got {getattr(self, key)!r})')
        if self.Y_rdot != self.N_vdot:
            problems.append(f'added mass must be symmetric: Y_rdot ({self.Y_rdot}) != '
                            f'N_vdot ({self.N_vdot})')
        if self.Z_qdot != self.M_wdot:
            problems.append(f'added mass must be symmetric: Z_qdot ({self.Z_qdot}) != '
                            f'M_wdot ({self.M_wdot})')
        if not 0.0 < self.max_pitch < 0.5 * math.pi:
            problems.append(f'max_pitch must be in (0, pi/2) rad (got {self.max_pitch!r})')
        if not 0.0 < self.max_fin_angle < 0.5 * math.pi:
            problems.append(f'max_fin_angle must be in (0, pi/2) rad '
                            f'(got {self.max_fin_angle!r})')
        if not problems:
            problems += _dissipation_problems(self)
            eig = np.linalg.eigvalsh(_mass_matrix(self))
            if eig.min() <= 0.0:
                problems.append(f'mass matrix not positive definite (eigenvalues {eig})')
        if problems:
            raise ValueError('invalid vehicle parameters: ' + '; '.join(problems))

    @property
    def mass(self) -> float:
        """Return the mass m = W / g (kg)."""
        return self.weight / self.gravity

    @property
    def net_buoyancy(self) -> float:
        """Return B - W (N); > 0: the vehicle floats up."""
        return self.buoyancy - self.weight

    def lift_blocks(self) -> Tuple[Tuple[float, float, float, float],
                                   Tuple[float, float, float, float]]:
        """
        Return the lift remainder of the combined coefficients, per plane.

        ``((Y_v, Y_r, N_v, N_r), (Z_w, Z_q, M_w, M_q))`` (kg/m, kg/rad, kg, kg m/rad): the
        combined coefficients minus the Munk parts the Kirchhoff-form Coriolis already has
        (when ``added_mass_coriolis``). Each block times ``|u|`` is the lift force/moment
        per unit cross-flow (v, r) or (w, q).
        """
        k = 1.0 if self.added_mass_coriolis else 0.0
        horizontal = (self.Y_uv, self.Y_ur - k * self.X_udot,
                      self.N_uv - k * (self.Y_vdot - self.X_udot), self.N_ur - k * self.Y_rdot)
        vertical = (self.Z_uw, self.Z_uq + k * self.X_udot,
                    self.M_uw - k * (self.X_udot - self.Z_wdot), self.M_uq + k * self.Z_qdot)
        return horizontal, vertical

    def as_dict(self) -> dict:
        """Return the parameters as a plain dict (for logging / YAML)."""
        return asdict(self)


def _dissipation_problems(p: VehicleParameters) -> list:
    """Return why the drag or lift terms could put energy in (empty when they cannot)."""
    problems = []
    for plane, (a, b, c, d) in zip(('horizontal (Y_uv, Y_ur, N_uv, N_ur)',
                                    'vertical (Z_uw, Z_uq, M_uw, M_uq)'), p.lift_blocks()):
        h = 0.5 * (b + c)
        sym = np.array([[a, h], [h, d]])
        if np.linalg.eigvalsh(sym).max() > 1e-12:
            problems.append(f'{plane} lift is not dissipative (symmetric part {sym.tolist()})')
    for plane, coefficients in (
            ('sway-yaw cross-flow (Y_vv, Y_rr, N_vv, N_rr)', (p.Y_vv, p.Y_rr, p.N_vv, p.N_rr)),
            ('heave-pitch cross-flow (Z_ww, Z_qq, M_ww, M_qq)',
             (p.Z_ww, p.Z_qq, p.M_ww, p.M_qq))):
        if _peak_crossflow_power(*coefficients) > 1e-12:
            problems.append(f'{plane} drag is not dissipative')
    return problems


def _peak_crossflow_power(k_ss: float, k_sr: float, k_rs: float, k_rr: float) -> float:
    """
    Return the largest power of a cross-flow drag on the unit circle of (sway, yaw) rates.

    The power ``k_ss |c|^3 + k_sr c s |s| + k_rs s c |c| + k_rr |s|^3`` is homogeneous of
    degree 3, so its sign on the unit circle ``(c, s) = (cos phi, sin phi)`` decides. It has
    period pi; on the half circle ``c >= 0`` it is the cubic form ``f(c, s) = k_ss c^3 +
    sigma k_rs c^2 s + sigma k_sr c s^2 + k_rr s^3`` on the quarter ``c, s >= 0`` with
    ``s -> sigma s``, ``sigma = +-1``. Its largest value there is at an end (``k_ss``,
    ``k_rr``) or where ``c f_s - s f_c = 0``: with ``t = s / c`` a cubic in ``t``, whose
    roots with a positive real part are all tried (a near-double root may come out
    complex: trying its real part too costs nothing and misses no peak). Any finite
    coefficients.
    """
    if not (k_ss or k_sr or k_rs or k_rr):
        return 0.0                              # no cross-flow drag
    peak = max(k_ss, k_rr)
    for sigma in (1.0, -1.0):
        # f / c^3 = k_ss + k_1 t + k_2 t^2 + k_rr t^3
        k_1, k_2 = sigma * k_rs, sigma * k_sr
        cubic = np.array((-k_2, 3.0 * k_rr - 2.0 * k_1, 2.0 * k_2 - 3.0 * k_ss, k_1))
        # Scaled, and terms below 1e-14 of the largest dropped: a tiny leading term
        # (even a subnormal one) would overflow the companion matrix. Dropping one moves
        # a root by about 1e-14 (or to within 1e-14 rad of an end, whose value the ends
        # give), and the value at a critical point only to second order.
        cubic /= np.abs(cubic).max()
        cubic[np.abs(cubic) < 1e-14] = 0.0
        roots = np.roots(cubic)
        for t in roots.real[roots.real > 0.0].tolist():
            c = 1.0 / math.sqrt(1.0 + t * t)
            s = t * c
            peak = max(peak, k_ss * c ** 3 + k_1 * c * c * s + k_2 * c * s * s + k_rr * s ** 3)
    return peak


# ---------------------------------------------------------------------------------------
# plants


def remus100(**overrides) -> VehicleParameters:
    """Return Prestero's REMUS 100 (the default plant), with optional field overrides."""
    return replace(VehicleParameters(), **overrides) if overrides else VehicleParameters()


def mss_remus100(**overrides) -> VehicleParameters:
    """
    Return Fossen's MSS ``remus100.m`` (1.6 m, 31.9 kg) mapped onto this model's structure.

    Every value is computed from MSS's own formulas (``CRAFT/AUV/models/remus100.m``,
    ``spheroid.m``, ``imlay61.m``, ``Dmtrx.m``, ``forceLiftDrag.m``, ``crossFlowDrag.m``
    with the ``'cylinder'`` drag of ``cylinderDrag.m``); what maps exactly, what is
    linearised and what is left out: docs/vehicle-model.md.
    """
    rho = 1026.0                                  # remus100.m
    length, diameter = 1.6, 0.19
    a = 1.0096 * length / 2.0                     # spheroid scaled to m = 31.9 kg
    b = 1.0096 * diameter / 2.0
    mass = 4.0 / 3.0 * math.pi * 1025.0 * a * b * b      # spheroid.m uses rho = 1025
    s2 = math.sin(math.radians(63.446827)) ** 2   # gravity(mu), WGS-84, Trondheim
    gravity = 9.7803253359 * (1.0 + 0.001931853 * s2) / math.sqrt(1.0 - 0.00669438 * s2)
    z_g = 0.02                                    # r_bG = [0 0 0.02]
    i_y = 0.2 * mass * (a * a + b * b)            # about the CG; + m z_g^2 about the CO
    # added mass, imlay61.m: Lamb's k-factors of a prolate spheroid (rho = 1026)
    m_a = 4.0 / 3.0 * math.pi * rho * a * b * b
    i_a = 0.2 * m_a * (a * a + b * b)
    e = math.sqrt(1.0 - (b / a) ** 2)
    log_e = math.log((1.0 + e) / (1.0 - e))
    alpha_0 = 2.0 * (1.0 - e * e) / e ** 3 * (0.5 * log_e - e)
    beta_0 = 1.0 / e ** 2 - (1.0 - e * e) / (2.0 * e ** 3) * log_e
    k1 = alpha_0 / (2.0 - alpha_0)
    k2 = beta_0 / (2.0 - beta_0)
    k_prime = e ** 4 * (beta_0 - alpha_0) / (
        (2.0 - e * e) * (2.0 * e * e - (2.0 - e * e) * (beta_0 - alpha_0)))
    X_udot, Y_vdot, M_qdot = -m_a * k1, -m_a * k2, -k_prime * i_a
    I_yy = i_y + mass * z_g * z_g
    # linear damping, Dmtrx.m: T1 = T2 = T3 = 20 s, zeta5 = 0.8, T6 = 1 s (surge: faded,
    # exp(-3 U), not mapped)
    m22 = mass - Y_vdot
    m55 = I_yy - M_qdot
    m66 = i_y - M_qdot
    w5 = math.sqrt(mass * gravity * z_g / m55)
    # lift and drag, forceLiftDrag.m / coeffLiftDrag.m, linearised in alpha = w / u
    area = 0.7 * length * diameter                # planform S
    cd_0 = 0.42 * math.pi * b * b / area          # Allen et al. (2000) Cd = 0.42
    aspect = diameter * diameter / area
    cl_alpha = math.pi * aspect / (1.0 + math.sqrt(1.0 + (aspect / 2.0) ** 2))
    # cross-flow drag, crossFlowDrag.m: 21 strips of L/20; cylinderDrag.m subcritical
    # (cross-flow Re < 2e5, below 0.13 m/s): Cd 1.21 x kappa(L/B = 8.42) 0.661
    # (the 21 strips of width L/20 span 21/20 L: the integral over that length)
    k_cf = 0.5 * 1025.0 * diameter * (1.21 * (0.62 + (length / diameter - 5.0) / 5.0 * 0.06))
    # fins: Y_r = -1/2 rho U^2 A_r CL_r dr at x_r = -a (Fossen's sign: here dr -> -dr)
    fin_area = 2.0 * 0.00665
    rudder = 0.5 * rho * fin_area * 0.5
    stern = 0.5 * rho * fin_area * 0.7
    # propeller (Wageningen B3, Allen et al. 2000): thrust at 1525 rpm on the 2.5 m/s run
    rps = 1525.0 / 60.0
    d_prop = 0.14
    j_a = 0.944 * 2.5 / (d_prop * rps)
    kt = 0.4566 + (0.1798 - 0.4566) / 0.6632 * j_a
    thrust_max = 0.9 * rho * d_prop ** 4 * kt * rps * rps      # (1 - t), t = 0.1
    reverse_max = 0.9 * rho * d_prop ** 4 * 0.4566 * rps * rps
    base = VehicleParameters(
        name='mss_remus100',
        source='Fossen, MSS CRAFT/AUV/models/remus100.m (Handbook of Marine Craft '
               'Hydrodynamics and Motion Control), mapped',
        weight=mass * gravity, buoyancy=mass * gravity, gravity=gravity, length=length,
        diameter=diameter, rho=rho, I_yy=I_yy, I_zz=i_y, x_g=0.0, z_g=z_g,
        X_udot=X_udot, Y_vdot=Y_vdot, Z_wdot=Y_vdot, M_qdot=M_qdot, N_rdot=M_qdot,
        Y_rdot=0.0, N_vdot=0.0, Z_qdot=0.0, M_wdot=0.0, added_mass_coriolis=False,
        X_uu=-0.5 * rho * area * cd_0,
        Y_vv=0.0, Y_rr=0.0, Z_ww=0.0, Z_qq=0.0, M_ww=0.0, M_qq=0.0, N_vv=0.0, N_rr=0.0,
        crossflow_coefficient=k_cf, crossflow_half_length=21.0 / 40.0 * length,
        Y_uv=0.0, Y_ur=0.0, Z_uw=-0.5 * rho * area * (cl_alpha + cd_0), Z_uq=0.0,
        M_uw=0.0, M_uq=0.0, N_uv=0.0, N_ur=0.0,
        X_u=0.0, Y_v=-m22 / 20.0, Z_w=-(mass - Y_vdot) / 20.0,
        M_q=-m55 * 2.0 * 0.8 * w5, N_r=-m66 / 1.0,
        Y_uudr=rudder, N_uudr=-a * rudder, Z_uuds=-stern, M_uuds=-a * stern,
        X_uudrdr=-rudder, X_uudsds=-stern, x_fin=-a,
        max_fin_angle=math.radians(20.0), fin_rate=math.radians(30.0),
        max_thrust=thrust_max, max_reverse_thrust=reverse_max, thrust_time_constant=0.5,
        rpm_reference=1525.0, thrust_reference=thrust_max)
    return replace(base, **overrides) if overrides else base


#: The plants by name: each a function ``(**overrides) -> VehicleParameters``.
PLANTS: Dict[str, Callable[..., VehicleParameters]] = {
    'remus100': remus100,
    'mss_remus100': mss_remus100,
}


def plant(name: str, **overrides) -> VehicleParameters:
    """Return the parameters of the plant called ``name`` (see :data:`PLANTS`)."""
    try:
        make = PLANTS[name]
    except (KeyError, TypeError):
        raise ValueError(f'unknown plant {name!r}; known plants: '
                         f'{", ".join(sorted(PLANTS))}') from None
    return make(**overrides)


# ---------------------------------------------------------------------------------------
# steady-state relations


def _mass_matrix(p: VehicleParameters) -> np.ndarray:
    m = p.mass
    return np.array([
        [m - p.X_udot, 0.0, 0.0, m * p.z_g, 0.0],
        [0.0, m - p.Y_vdot, 0.0, 0.0, m * p.x_g - p.Y_rdot],
        [0.0, 0.0, m - p.Z_wdot, -m * p.x_g - p.Z_qdot, 0.0],
        [m * p.z_g, 0.0, -m * p.x_g - p.M_wdot, p.I_yy - p.M_qdot, 0.0],
        [0.0, m * p.x_g - p.N_vdot, 0.0, 0.0, p.I_zz - p.N_rdot],
    ])


def mass_matrix(params: Optional[VehicleParameters] = None) -> np.ndarray:
    """Return the 5x5 mass matrix ``M = M_RB + M_A`` over (u, v, w, q, r) (Prestero 6.8)."""
    return _mass_matrix(params or VehicleParameters())


def surge_drag(u: float, params: Optional[VehicleParameters] = None) -> float:
    """
    Return the resistance (N, positive opposing motion) at relative surge speed u (m/s).

    Straight, level flight with the fins centred: ``-(X_u + X_uu |u|) u``. At a steady
    speed this equals the thrust, so it is also the thrust needed to hold ``u``.
    """
    p = params or VehicleParameters()
    return -(p.X_u + p.X_uu * abs(u)) * u


def _params_of(model_or_params: Union['VehicleModel', VehicleParameters, None]
               ) -> VehicleParameters:
    if model_or_params is None:
        return VehicleParameters()
    if isinstance(model_or_params, VehicleParameters):
        return model_or_params
    return model_or_params.params


def nominal_thrust(model: Union['VehicleModel', VehicleParameters], u: float) -> float:
    """
    Return the thrust (N) for a steady straight run at surge speed ``u`` (m/s) in still water.

    The fins centred and ``v = w = q = r = 0`` (:func:`surge_drag`); a vehicle that is not
    neutrally buoyant needs a trim (pitch, stern plane) to hold depth, whose drag is not in
    this figure.
    """
    return surge_drag(float(u), _params_of(model))


def thrust_from_rpm(params: VehicleParameters, rpm: float) -> float:
    """
    Return the thrust (N) at propeller speed ``rpm`` by ``T = T_ref (n / n_ref)|n / n_ref|``.

    Through the plant's reference point (REMUS 100: 3.86 N at 1500 rpm, Prestero Table C.9).
    The square law holds along steady runs (fixed advance ratio); a documented assumption.
    """
    k = float(rpm) / params.rpm_reference
    return params.thrust_reference * k * abs(k)


def rpm_from_thrust(params: VehicleParameters, thrust: float) -> float:
    """Return the propeller speed (rpm) for ``thrust`` (N): :func:`thrust_from_rpm` inverted."""
    k = math.sqrt(abs(float(thrust)) / params.thrust_reference)
    return math.copysign(k * params.rpm_reference, thrust)


# ---------------------------------------------------------------------------------------
# the compiled model (hot path)


def strip_crossflow(v: float, r: float, k: float, a: float) -> Tuple[float, float]:
    """
    Return the cross-flow drag force and moment of a cylinder, integrated exactly.

    ``Y = -k ∫ (v + x r)|v + x r| dx`` and ``N = ∫ x dY`` over ``x`` in ``[-a, a]`` (m):
    sway velocity ``v`` (m/s), yaw rate ``r`` (rad/s), ``k = 1/2 rho D C_d`` (kg/m^2).
    Heave and pitch are the same with ``(w, -q)`` and ``M = -N`` (the station velocity is
    ``w - x q``). Closed form, piecewise in whether the local flow changes side along the
    hull; power ``v Y + r N = -k ∫ |v + x r|^3 dx <= 0``. MSS's ``crossFlowDrag.m`` sums the
    same over 21 strips.
    """
    if abs(v) >= a * abs(r):        # the flow crosses the whole hull from one side
        av = abs(v)
        y = -2.0 * k * a * (av * v + a * a * r * r * (1.0 if v >= 0.0 else -1.0) / 3.0)
        return y, -4.0 / 3.0 * k * a * a * a * av * r
    # It changes side at x = -t, t = v / r inside the hull: the station velocity is
    # r (t + x), and with p = t + a > 0 > m = t - a the integrals are r|r| times
    # polynomials in p and m (no division by r^2, which underflows for |r| < 1e-154).
    t = v / r
    p, m = t + a, t - a
    cubes = (p * p * p + m * m * m) / 3.0
    c = -k * r * abs(r)
    return c * cubes, c * ((p ** 4 + m ** 4) / 4.0 - t * cubes)


def strip_crossflow_batch(v: np.ndarray, r: np.ndarray, k: float,
                          a: float) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return :func:`strip_crossflow` elementwise over arrays ``v`` (m/s) and ``r`` (rad/s).

    Both of its cases are evaluated with the same operations and the one that applies
    taken per element.
    """
    av = abs(v)
    whole = av >= a * abs(r)
    # sign(v) (|v|^2 + a^2 r^2 / 3): at v = 0 the whole case has r = 0 too
    y_whole = -2.0 * k * a * np.sign(v) * (av * av + a * a * r * r / 3.0)
    n_whole = -4.0 / 3.0 * k * a * a * a * av * r
    t = v / np.where(whole, np.inf, r)      # the split case has r != 0; t unused elsewhere
    p, m = t + a, t - a
    cubes = (p * p * p + m * m * m) / 3.0
    c = -k * r * abs(r)
    return (np.where(whole, y_whole, c * cubes),
            np.where(whole, n_whole, c * ((p ** 4 + m ** 4) / 4.0 - t * cubes)))


class VehicleModel:
    """
    Compiled 5-DOF dynamics and actuators for one parameter set (plain-float hot path).

    Use :func:`model` to get a cached instance.

    - ``derivative(theta, psi, u, v, w, q, r, thrust, rudder, stern_plane, cn, ce, cd)``:
      the state derivative (10 floats) at those actuator positions and the NED current
      ``(cn, ce, cd)``; ``derivative_still_water`` is the same for ``nu_c = 0`` (it ignores
      the current arguments) and bitwise equal to it there.
    - ``step(s, a, c, cn, ce, cd, h) -> (s, a, pitch_limited)``: one physics step of ``h``
      seconds from state ``s`` (10-tuple) and actuator positions ``a`` with the command
      ``c`` (both ``(thrust, rudder, stern_plane)``): the command clipped to the limits,
      the thrust lagged (exact first order), the fins rate-limited, then RK4 on the rigid
      body with the actuator positions at each stage's time. ``step_still_water`` likewise;
      :meth:`stepper` picks one of the two.
    """

    __slots__ = ('params', 'derivative', 'step', 'derivative_still_water',
                 'step_still_water', 'minv')

    def __init__(self, params: VehicleParameters) -> None:
        """Precompute constants and ``M^-1`` and build the closures."""
        p = params
        self.params = p
        mass = _mass_matrix(p)
        minv = np.linalg.inv(mass)
        self.minv = minv
        m = p.mass
        WmB = p.weight - p.buoyancy
        BGz = p.z_g * p.weight - p.z_b * p.buoyancy    # (z_g W - z_b B)
        BGx = p.x_g * p.weight - p.x_b * p.buoyancy    # (x_g W - x_b B)
        # Momentum coefficients of the Kirchhoff-form C(nu) nu: rigid body, plus the added
        # mass when added_mass_coriolis (then they are the entries of M).
        k_a = 1.0 if p.added_mass_coriolis else 0.0
        Cu = m - k_a * p.X_udot
        Cv = m - k_a * p.Y_vdot
        Cw = m - k_a * p.Z_wdot
        Cuq = m * p.z_g
        Cvr = m * p.x_g - k_a * p.Y_rdot
        Cwq = -m * p.x_g - k_a * p.Z_qdot
        nmzg = -m * p.z_g
        # M^-1 blocks: {u, w, q} and {v, r} (the only couplings this parametrisation has)
        mi = minv.tolist()
        i_uu, i_uw, i_uq = mi[0][0], mi[0][2], mi[0][3]
        i_ww, i_wq, i_qq = mi[2][2], mi[2][3], mi[3][3]
        i_vv, i_vr, i_rr = mi[1][1], mi[1][4], mi[4][4]
        Xu, Xuu, Yv, Yvv, Yrr, Zw, Zww, Zqq = (p.X_u, p.X_uu, p.Y_v, p.Y_vv, p.Y_rr, p.Z_w,
                                               p.Z_ww, p.Z_qq)
        Mq, Mww, Mqq, Nr, Nvv, Nrr = p.M_q, p.M_ww, p.M_qq, p.N_r, p.N_vv, p.N_rr
        (Lyv, Lyr, Lnv, Lnr), (Lzw, Lzq, Lmw, Lmq) = p.lift_blocks()
        Ydr, Ndr, Zds, Mds = p.Y_uudr, p.N_uudr, p.Z_uuds, p.M_uuds
        Xdrdr, Xdsds = p.X_uudrdr, p.X_uudsds
        strip = p.crossflow_coefficient > 0.0 and p.crossflow_half_length > 0.0
        k_cf, a_cf = p.crossflow_coefficient, p.crossflow_half_length
        cos = math.cos
        sin = math.sin
        fabs = abs

        def derivative(th, psi, u, v, w, q, r, T, dr, ds, cn, ce, cd):
            cth = cos(th)
            sth = sin(th)
            cps = cos(psi)
            sps = sin(psi)
            # current in body axes, nu_c = R^T v_c, and its rate (constant in NED):
            # nu_c' = -omega x nu_c, omega = (p, q, r) with p = -r tan(theta) (zero roll)
            t1 = cps * cn + sps * ce
            uc = cth * t1 - sth * cd
            vc = -sps * cn + cps * ce
            wc = sth * t1 + cth * cd
            pe = -r * sth / cth
            ur = u - uc
            vr = v - vc
            wr = w - wc
            # momentum (linear a, roll angular b) for the Kirchhoff form of C(nu_r) nu_r
            ax = Cu * ur + Cuq * q
            ay = Cv * vr + Cvr * r
            az = Cw * wr + Cwq * q
            bx = nmzg * vr
            aur = fabs(ur)
            avr = fabs(vr) * vr                 # v|v|, w|w|, q|q|, r|r|: cross-flow drag
            awr = fabs(wr) * wr
            aq = fabs(q) * q
            ar = fabs(r) * r
            fin = ur * aur                      # u|u|: fin lift and drag scale
            # right-hand side tau - C nu_r - D nu_r - g, rows u, v, w, q, r
            fu = (T - (q * az - r * ay) + (Xu + Xuu * aur) * ur
                  + (Xdrdr * dr * dr + Xdsds * ds * ds) * fin - WmB * sth)
            fv = (-r * ax + Yv * vr + Yvv * avr + Yrr * ar
                  + aur * (Lyv * vr + Lyr * r) + Ydr * fin * dr)
            fw = (q * ax + Zw * wr + Zww * awr + Zqq * aq
                  + aur * (Lzw * wr + Lzq * q) + Zds * fin * ds + WmB * cth)
            fq = (-(r * bx + wr * ax - ur * az) + Mww * awr + Mq * q + Mqq * aq
                  + aur * (Lmw * wr + Lmq * q) + Mds * fin * ds - BGz * sth - BGx * cth)
            fr = (-(ur * ay - q * bx - vr * ax) + Nvv * avr + Nr * r + Nrr * ar
                  + aur * (Lnv * vr + Lnr * r) + Ndr * fin * dr)
            if strip:
                y_cf, n_cf = strip_crossflow(vr, r, k_cf, a_cf)
                z_cf, m_cf = strip_crossflow(wr, -q, k_cf, a_cf)
                fv += y_cf
                fr += n_cf
                fw += z_cf
                fq -= m_cf
            uh = cth * u + sth * w    # kinematics, eqs. (4)-(8), (x, y, z)' = R (u, v, w)
            return (cps * uh - sps * v,
                    sps * uh + cps * v,
                    cth * w - sth * u,
                    q,
                    r / cth,
                    i_uu * fu + i_uw * fw + i_uq * fq + r * vc - q * wc,
                    i_vv * fv + i_vr * fr + pe * wc - r * uc,
                    i_uw * fu + i_ww * fw + i_wq * fq + q * uc - pe * vc,
                    i_uq * fu + i_wq * fw + i_qq * fq,
                    i_vr * fv + i_rr * fr)

        def derivative_still_water(th, psi, u, v, w, q, r, T, dr, ds,
                                   cn=0.0, ce=0.0, cd=0.0):
            # derivative() with nu_c = 0 (cn, ce, cd ignored): nu_r = nu and no current
            # rate; the same floating-point operations in the same order, so bitwise equal.
            cth = cos(th)
            sth = sin(th)
            cps = cos(psi)
            sps = sin(psi)
            ax = Cu * u + Cuq * q
            ay = Cv * v + Cvr * r
            az = Cw * w + Cwq * q
            bx = nmzg * v
            au = fabs(u)
            avr = fabs(v) * v
            awr = fabs(w) * w
            aq = fabs(q) * q
            ar = fabs(r) * r
            fin = u * au
            fu = (T - (q * az - r * ay) + (Xu + Xuu * au) * u
                  + (Xdrdr * dr * dr + Xdsds * ds * ds) * fin - WmB * sth)
            fv = (-r * ax + Yv * v + Yvv * avr + Yrr * ar
                  + au * (Lyv * v + Lyr * r) + Ydr * fin * dr)
            fw = (q * ax + Zw * w + Zww * awr + Zqq * aq
                  + au * (Lzw * w + Lzq * q) + Zds * fin * ds + WmB * cth)
            fq = (-(r * bx + w * ax - u * az) + Mww * awr + Mq * q + Mqq * aq
                  + au * (Lmw * w + Lmq * q) + Mds * fin * ds - BGz * sth - BGx * cth)
            fr = (-(u * ay - q * bx - v * ax) + Nvv * avr + Nr * r + Nrr * ar
                  + au * (Lnv * v + Lnr * r) + Ndr * fin * dr)
            if strip:
                y_cf, n_cf = strip_crossflow(v, r, k_cf, a_cf)
                z_cf, m_cf = strip_crossflow(w, -q, k_cf, a_cf)
                fv += y_cf
                fr += n_cf
                fw += z_cf
                fq -= m_cf
            uh = cth * u + sth * w
            return (cps * uh - sps * v,
                    sps * uh + cps * v,
                    cth * w - sth * u,
                    q,
                    r / cth,
                    i_uu * fu + i_uw * fw + i_uq * fq,
                    i_vv * fv + i_vr * fr,
                    i_uw * fu + i_ww * fw + i_wq * fq,
                    i_uq * fu + i_wq * fw + i_qq * fq,
                    i_vr * fv + i_rr * fr)

        self.derivative = derivative
        self.step = _stepper(derivative, p)
        self.derivative_still_water = derivative_still_water
        self.step_still_water = _stepper(derivative_still_water, p)

    def stepper(self, current_ned: Sequence[float] = (0.0, 0.0, 0.0)) -> Callable:
        """
        Return the physics step for a constant current: :meth:`step` or ``step_still_water``.

        Both have the signature of :meth:`step`; the still-water one is chosen when every
        component of ``current_ned`` (m/s, NED) is zero and gives the same result, faster.
        """
        cn, ce, cd = current_ned
        if cn == 0.0 and ce == 0.0 and cd == 0.0:
            return self.step_still_water
        return self.step


def _stepper(derivative: Callable, p: VehicleParameters) -> Callable:
    """
    Build the physics step over ``derivative`` (plain floats; MATH.md §7).

    ``step(s, a, c, cn, ce, cd, h) -> (new_state, new_actuators, pitch_limited)``.
    Actuators: the command ``c`` clipped to ``[-max_reverse_thrust, max_thrust]`` and
    ``+-max_fin_angle``; thrust ``T' = (T_c - T) / tau`` solved exactly over the step (an
    instant thrust when ``tau = 0``); each fin moves toward its command at most
    ``fin_rate h`` (a linear ramp; instant when the rate is infinite). RK4 on the rigid
    body sees the actuators at the stage times (start, middle, end), exact for both
    profiles. Pitch held inside ``+-max_pitch`` (outward pitch rate zeroed), yaw wrapped to
    (-pi, pi].
    """
    pi = math.pi
    two_pi = _TWO_PI
    max_pitch = p.max_pitch
    t_max, t_min = p.max_thrust, -p.max_reverse_thrust
    f_max = p.max_fin_angle
    f_min = -f_max
    tau = p.thrust_time_constant
    rate = p.fin_rate
    instant_fins = math.isinf(rate)
    exp = math.exp
    lag = [None, 0.0, 0.0]        # cached (h, exp(-h/tau), exp(-h/(2 tau)))

    def step(s, a, c, cn, ce, cd, h):
        x0, x1, x2, x3, x4, x5, x6, x7, x8, x9 = s
        T0, r0, d0 = a
        Tc, rc, dc = c
        if Tc > t_max:
            Tc = t_max
        elif Tc < t_min:
            Tc = t_min
        if rc > f_max:
            rc = f_max
        elif rc < f_min:
            rc = f_min
        if dc > f_max:
            dc = f_max
        elif dc < f_min:
            dc = f_min
        if tau > 0.0:
            if lag[0] != h:
                lag[0], lag[1], lag[2] = h, exp(-h / tau), exp(-0.5 * h / tau)
            e = T0 - Tc
            T1 = Tc + e * lag[1]
            Tm = Tc + e * lag[2]
        else:
            T0 = Tm = T1 = Tc
        if instant_fins:
            r0 = rm = r1 = rc
            d0 = dm = d1 = dc
        else:
            lim = rate * h
            e = rc - r0
            if e > lim:
                e = lim
            elif e < -lim:
                e = -lim
            r1 = r0 + e
            rm = r0 + 0.5 * e
            e = dc - d0
            if e > lim:
                e = lim
            elif e < -lim:
                e = -lim
            d1 = d0 + e
            dm = d0 + 0.5 * e
        h2 = 0.5 * h
        # positions (x0..x2) do not enter the derivative: stages pass x3..x9 only
        a0, a1, a2, a3, a4, a5, a6, a7, a8, a9 = derivative(
            x3, x4, x5, x6, x7, x8, x9, T0, r0, d0, cn, ce, cd)
        b0, b1, b2, b3, b4, b5, b6, b7, b8, b9 = derivative(
            x3 + h2 * a3, x4 + h2 * a4, x5 + h2 * a5, x6 + h2 * a6,
            x7 + h2 * a7, x8 + h2 * a8, x9 + h2 * a9, Tm, rm, dm, cn, ce, cd)
        c0, c1, c2, c3, c4, c5, c6, c7, c8, c9 = derivative(
            x3 + h2 * b3, x4 + h2 * b4, x5 + h2 * b5, x6 + h2 * b6,
            x7 + h2 * b7, x8 + h2 * b8, x9 + h2 * b9, Tm, rm, dm, cn, ce, cd)
        d0_, d1_, d2_, d3_, d4_, d5_, d6_, d7_, d8_, d9_ = derivative(
            x3 + h * c3, x4 + h * c4, x5 + h * c5, x6 + h * c6,
            x7 + h * c7, x8 + h * c8, x9 + h * c9, T1, r1, d1, cn, ce, cd)
        h6 = h / 6.0
        th = x3 + h6 * (a3 + 2.0 * (b3 + c3) + d3_)
        psi = x4 + h6 * (a4 + 2.0 * (b4 + c4) + d4_)
        q = x8 + h6 * (a8 + 2.0 * (b8 + c8) + d8_)
        limited = False
        if th > max_pitch:
            th = max_pitch
            limited = True
            if q > 0.0:
                q = 0.0
        elif th < -max_pitch:
            th = -max_pitch
            limited = True
            if q < 0.0:
                q = 0.0
        if psi > pi:
            psi -= two_pi
        elif psi <= -pi:
            psi += two_pi
        return ((x0 + h6 * (a0 + 2.0 * (b0 + c0) + d0_),
                 x1 + h6 * (a1 + 2.0 * (b1 + c1) + d1_),
                 x2 + h6 * (a2 + 2.0 * (b2 + c2) + d2_),
                 th, psi,
                 x5 + h6 * (a5 + 2.0 * (b5 + c5) + d5_),
                 x6 + h6 * (a6 + 2.0 * (b6 + c6) + d6_),
                 x7 + h6 * (a7 + 2.0 * (b7 + c7) + d7_),
                 q,
                 x9 + h6 * (a9 + 2.0 * (b9 + c9) + d9_)), (T1, r1, d1), limited)

    return step


@functools.lru_cache(maxsize=64)
def model(params: Optional[VehicleParameters] = None) -> VehicleModel:
    """Return the (cached) compiled model for ``params`` (default REMUS 100)."""
    return VehicleModel(params if params is not None else VehicleParameters())


#: The monomials of the 5-DOF forces over a fleet (:class:`BatchModel`), one row each:
#: the relative velocities nu_r = (u_r, v_r, w_r, q, r), their x|x|, |u_r| (v_r, w_r, q, r),
#: u_r (v_r, w_r, q, r), q (v_r, w_r, q, r), r v_r, r^2, the fin terms u_r|u_r| (dr, ds),
#: u_r|u_r| (dr^2, ds^2), the thrust, cos and sin of theta and psi (the psi rows carry no
#: force: the stage's trigonometry, kept for the kinematics); the strip cross-flow forces
#: after them when the plant has them (Y, N, Z, M).
BATCH_TERMS = ('u_r', 'v_r', 'w_r', 'q', 'r',
               'u_r|u_r|', 'v_r|v_r|', 'w_r|w_r|', 'q|q|', 'r|r|',
               '|u_r|v_r', '|u_r|w_r', '|u_r|q', '|u_r|r',
               'u_r v_r', 'u_r w_r', 'u_r q', 'u_r r',
               'q v_r', 'q w_r', 'q^2', 'q r', 'r v_r', 'r^2',
               'fin dr', 'fin ds', 'fin dr^2', 'fin ds^2', 'T',
               'cos theta', 'cos psi', 'sin theta', 'sin psi',
               'Y_cf', 'N_cf', 'Z_cf', 'M_cf')
#: The stages of one RK4 step (:meth:`BatchModel.rk4_step`).
_RK4_STAGES = 4
#: The terms of the current's rate in body axes, after the forces when there is a current:
#: nu_c' = -omega x nu_c with omega = (p, q, r), p = -r tan(theta) (zero roll), so
#: (u_r, v_r, w_r)' = nu' + (r v_c - q w_c, -r tan(theta) w_c - r u_c,
#: q u_c + r tan(theta) v_c). Added as they are, not through M^-1.
CURRENT_TERMS = ('q u_c', 'q v_c', 'q w_c', 'r u_c', 'r v_c', 'r w_c',
                 'r tan(theta) v_c', 'r tan(theta) w_c')
_CURRENT_RATE = {'q w_c': (0, -1.0), 'r v_c': (0, 1.0), 'r u_c': (1, -1.0),
                 'r tan(theta) w_c': (1, -1.0), 'q u_c': (2, 1.0),
                 'r tan(theta) v_c': (2, 1.0)}


def _force_matrix(p: VehicleParameters) -> np.ndarray:
    """
    Return F (5, len(BATCH_TERMS)): the forces (X, Y, Z, M, N) = F @ terms (MATH.md §7).

    :meth:`VehicleModel.derivative`'s sums expanded term by term (its momentum products
    multiplied out); the cross-flow columns are zero unless the plant has the strip
    integral.
    """
    m = p.mass
    k_a = 1.0 if p.added_mass_coriolis else 0.0
    Cu, Cv, Cw = m - k_a * p.X_udot, m - k_a * p.Y_vdot, m - k_a * p.Z_wdot
    Cuq, Cvr, Cwq = m * p.z_g, m * p.x_g - k_a * p.Y_rdot, -m * p.x_g - k_a * p.Z_qdot
    nmzg = -m * p.z_g
    WmB = p.weight - p.buoyancy
    BGz = p.z_g * p.weight - p.z_b * p.buoyancy
    BGx = p.x_g * p.weight - p.x_b * p.buoyancy
    (Lyv, Lyr, Lnv, Lnr), (Lzw, Lzq, Lmw, Lmq) = p.lift_blocks()
    col = {name: i for i, name in enumerate(BATCH_TERMS)}
    f = np.zeros((5, len(BATCH_TERMS)))
    rows = (
        # X = T - (q a_z - r a_y) + (X_u + X_uu |u_r|) u_r + fin drag - (W - B) sin theta
        {'T': 1.0, 'q w_r': -Cw, 'q^2': -Cwq, 'r v_r': Cv, 'r^2': Cvr, 'u_r': p.X_u,
         'u_r|u_r|': p.X_uu, 'fin dr^2': p.X_uudrdr, 'fin ds^2': p.X_uudsds,
         'sin theta': -WmB},
        # Y = -r a_x + damping + lift + rudder + cross-flow
        {'u_r r': -Cu, 'q r': -Cuq, 'v_r': p.Y_v, 'v_r|v_r|': p.Y_vv, 'r|r|': p.Y_rr,
         '|u_r|v_r': Lyv, '|u_r|r': Lyr, 'fin dr': p.Y_uudr, 'Y_cf': 1.0},
        # Z = q a_x + damping + lift + stern plane + (W - B) cos theta + cross-flow
        {'u_r q': Cu, 'q^2': Cuq, 'w_r': p.Z_w, 'w_r|w_r|': p.Z_ww, 'q|q|': p.Z_qq,
         '|u_r|w_r': Lzw, '|u_r|q': Lzq, 'fin ds': p.Z_uuds, 'cos theta': WmB, 'Z_cf': 1.0},
        # M = -(r b_x + w_r a_x - u_r a_z) + damping + lift + stern plane - restoring
        {'r v_r': -nmzg, 'u_r w_r': Cw - Cu, 'q w_r': -Cuq, 'u_r q': Cwq,
         'w_r|w_r|': p.M_ww, 'q': p.M_q, 'q|q|': p.M_qq, '|u_r|w_r': Lmw, '|u_r|q': Lmq,
         'fin ds': p.M_uuds, 'sin theta': -BGz, 'cos theta': -BGx, 'M_cf': -1.0},
        # N = -(u_r a_y - q b_x - v_r a_x) + damping + lift + rudder + cross-flow
        {'u_r v_r': Cu - Cv, 'u_r r': -Cvr, 'q v_r': nmzg + Cuq, 'v_r|v_r|': p.N_vv,
         'r': p.N_r, 'r|r|': p.N_rr, '|u_r|v_r': Lnv, '|u_r|r': Lnr, 'fin dr': p.N_uudr,
         'N_cf': 1.0},
    )
    for i, row in enumerate(rows):
        for name, value in row.items():
            f[i, col[name]] += value
    return f


class _StageViews(NamedTuple):
    """The views one RK4 stage of :class:`BatchModel` reads and writes (``_stage``)."""

    angles: np.ndarray
    cos_out: np.ndarray
    sin_out: np.ndarray
    nu: np.ndarray
    v_r: np.ndarray
    cps: np.ndarray
    current: np.ndarray
    a: np.ndarray
    sps: np.ndarray
    pair: np.ndarray
    b: np.ndarray
    t1_vc: np.ndarray
    cth: np.ndarray
    t1_dc: np.ndarray
    sth: np.ndarray
    mdc_t1: np.ndarray
    uw_c: np.ndarray
    v_c: np.ndarray
    vc_row: np.ndarray
    nu_c: np.ndarray
    qr: np.ndarray
    nu_c_row: np.ndarray
    rate_terms: np.ndarray
    r: np.ndarray
    r_tan: np.ndarray
    vw_c: np.ndarray
    tan_terms: np.ndarray
    magnitude: np.ndarray
    squares: np.ndarray
    f_au: np.ndarray
    au: np.ndarray
    f_u: np.ndarray
    u_r: np.ndarray
    f_q: np.ndarray
    q_r: np.ndarray
    factors: np.ndarray
    vwqr: np.ndarray
    products: np.ndarray
    r_r: np.ndarray
    vr_rr: np.ndarray
    r_products: np.ndarray
    uu: np.ndarray
    fins: np.ndarray
    fin_terms: np.ndarray
    fin_squares: np.ndarray
    thrust_term: np.ndarray
    thrust: np.ndarray
    crossflow_in: np.ndarray
    crossflow_terms: np.ndarray
    terms_still: np.ndarray
    terms: np.ndarray
    dynamics: np.ndarray
    theta_rate: np.ndarray
    q: np.ndarray
    psi_rate: np.ndarray


class BatchModel:
    """
    The 5-DOF model over a fleet of N vehicles of one plant: states (10, N) at once.

    :meth:`derivative` is :meth:`VehicleModel.derivative` column by column, and
    :meth:`rk4_step` the RK4 of :func:`_stepper` over given actuator positions, with the
    forces (and the current's rate) as one matrix product ``gain @ terms``
    (:data:`BATCH_TERMS`, :data:`CURRENT_TERMS`) instead of a sum per row: equal to
    rounding (the sums are grouped differently), a few dozen numpy operations per stage
    whatever N. The dynamics do not depend on the position, so an RK4 step evaluates the
    position rates of its four stages together, once, after them. The pitch bound and the
    yaw wrap of the plant are the caller's (the fleet's physics step). An instance keeps
    its work arrays between calls: one fleet per instance, not shared between threads.

    At a fleet's size (about 100 vehicles) numpy costs per call, not per element: every
    operation writes into a work array, and the views it reads and writes are made once
    per fleet size (:meth:`_buffers`), not at each call.
    """

    __slots__ = ('params', 'gain', 'gain_still_water', 'strip', '_n', '_terms', '_stages',
                 '_rates', '_actuators', '_current', '_stage_views', '_kinematics',
                 '_rk4_views')

    def __init__(self, params: VehicleParameters) -> None:
        """
        Precompute ``gain = [M^-1 F, current rate]``.

        ``M^-1`` keeps the zero blocks of ``M`` ({u, w, q} against {v, r}) exactly: the LU
        factorisation moves no value across them (0 times a pivot row adds nothing).
        """
        p = params
        self.params = p
        self.strip = p.crossflow_coefficient > 0.0 and p.crossflow_half_length > 0.0
        forces = np.linalg.inv(_mass_matrix(p)) @ _force_matrix(p)
        if not self.strip:
            forces = forces[:, :BATCH_TERMS.index('Y_cf')]
        rate = np.zeros((5, len(CURRENT_TERMS)))
        for name, (row, sign) in _CURRENT_RATE.items():
            rate[row, CURRENT_TERMS.index(name)] = sign
        self.gain = np.ascontiguousarray(np.hstack((forces, rate)))
        self.gain_still_water = np.ascontiguousarray(forces)    # its terms: a prefix
        self._n = -1

    def _buffers(self, n: int) -> None:
        """Size the work arrays for ``n`` vehicles, make their views (kept while n is)."""
        self._n = n
        forces = self.gain_still_water.shape[1]     # the current's terms come after
        # Per RK4 stage: its terms, whose cos / sin rows are also the stage's trigonometry
        # (read again by the kinematics), the state's rows 3..9 (theta, psi, u, v, w, q,
        # r) and the state derivative. Zeros, so that a stage not yet written holds
        # finite numbers (the position rates run over all four).
        self._terms = np.zeros((_RK4_STAGES, self.gain.shape[1], n))
        self._stages = np.zeros((_RK4_STAGES, 7, n))
        self._rates = np.zeros((_RK4_STAGES, 10, n))
        self._actuators = np.zeros((3, 3, n))       # at the step's start, middle, end
        self._current = np.zeros((3, n))            # NED, held over the step
        rotated = np.zeros((4, n))      # -d_c, t_1, d_c, v_c (_stage's rotation)
        pair = np.zeros((2, n))         # (e_c, -n_c)
        a, b = np.zeros((2, 2, n))
        nu_c = np.zeros((5, n))         # (u_c, v_c, w_c, 0, 0): the current, body axes
        r_tan = np.zeros(n)
        magnitude = np.zeros((5, n))    # |nu_r|
        factors = np.zeros((3, n))      # (|u_r|, u_r, q), times (v_r, w_r, q, r)
        i, j = BATCH_TERMS.index('cos theta'), BATCH_TERMS.index('Y_cf')
        start, middle, end = self._actuators
        self._stage_views = []
        for k, actuators in enumerate((start, middle, middle, end)):
            y, terms, out = self._stages[k], self._terms[k], self._rates[k]
            trig = terms[i:i + 4]
            cth, cps, sth, sps = trig
            v_r = terms[0:5]
            self._stage_views.append(_StageViews(
                angles=y[:2], cos_out=trig[:2], sin_out=trig[2:], nu=y[2:], v_r=v_r,
                # the current in body axes (_stage's rotation), and its rate terms
                cps=cps, current=self._current[0:2], a=a, sps=sps, pair=pair, b=b,
                t1_vc=rotated[1::2], cth=cth, t1_dc=rotated[1:3], sth=sth,
                mdc_t1=rotated[0:2], uw_c=nu_c[0:3:2], v_c=nu_c[1], vc_row=rotated[3],
                nu_c=nu_c, qr=y[5:, None], nu_c_row=nu_c[None, 0:3],
                rate_terms=terms[forces:forces + 6].reshape(2, 3, n), r=y[6], r_tan=r_tan,
                vw_c=nu_c[1:3], tan_terms=terms[forces + 6:],
                # |x| x, (|u_r|, u_r, q) x (v_r, w_r, q, r), r (v_r, r)
                magnitude=magnitude, squares=terms[5:10], f_au=factors[0],
                au=magnitude[0], f_u=factors[1], u_r=v_r[0], f_q=factors[2], q_r=v_r[3],
                factors=factors[:, None, :], vwqr=v_r[None, 1:],
                products=terms[10:22].reshape(3, 4, n), r_r=v_r[4], vr_rr=v_r[1::3],
                r_products=terms[22:24],
                # the fins and the thrust
                uu=terms[5], fins=actuators[1:], fin_terms=terms[24:26],
                fin_squares=terms[26:28], thrust_term=terms[28], thrust=actuators[0],
                # the strip cross-flow's inputs and rows (a plant's with one)
                crossflow_in=v_r[1:3], crossflow_terms=terms[j:j + 4],
                # the rates
                terms_still=terms[:forces], terms=terms, dynamics=out[5:],
                theta_rate=out[3], q=y[5], psi_rate=out[4]))
        cth, cps, sth, sps = self._terms[:, i:i + 4].transpose(1, 0, 2)
        y, out = self._stages, self._rates
        self._kinematics = (cth, cps, sth, sps, y[:, 2], y[:, 3], y[:, 4],
                            out[:, 0], out[:, 1], out[:, 2], *np.zeros((3, _RK4_STAGES, n)))
        k1, k2, k3, k4 = self._rates
        self._rk4_views = (rotated, pair, y[0], y[1], y[2], y[3], k1[3:], k2[3:], k3[3:],
                           np.zeros((7, n)), k1, k2, k3, k4, np.zeros((10, n)))

    def _stage(self, k: int, still_water: bool) -> None:
        """
        Stage ``k``'s dynamics: ``_rates[k, 3:]`` from ``_stages[k]`` (MATH.md §7).

        Its actuators and the current are the work arrays' (:meth:`_prepare`); its cos /
        sin of theta, psi stay in ``_terms[k]`` for the kinematics (:meth:`_positions`).
        """
        (angles, cos_out, sin_out, nu, v_r,
         cps, current, a, sps, pair, b, t1_vc, cth, t1_dc, sth, mdc_t1, uw_c, v_c, vc_row,
         nu_c, qr, nu_c_row, rate_terms, r, r_tan, vw_c, tan_terms,
         magnitude, squares, f_au, au, f_u, u_r, f_q, q_r, factors, vwqr, products, r_r,
         vr_rr, r_products, uu, fins, fin_terms, fin_squares, thrust_term, thrust,
         crossflow_in, crossflow_terms, terms_still, terms, dynamics, theta_rate, q,
         psi_rate) = self._stage_views[k]
        np.cos(angles, out=cos_out)
        np.sin(angles, out=sin_out)
        if still_water:
            v_r[...] = nu
            gain, used = self.gain_still_water, terms_still
        else:
            # nu_c = R^T v_c in two plane rotations: (t_1, v_c) by -psi of (n_c, e_c),
            # then (u_c, w_c) by theta of (t_1, d_c); rotated holds -d_c, t_1, d_c, v_c
            np.multiply(cps, current, out=a)
            np.multiply(sps, pair, out=b)
            np.add(a, b, out=t1_vc)
            np.multiply(cth, t1_dc, out=a)
            np.multiply(sth, mdc_t1, out=b)
            np.add(a, b, out=uw_c)
            v_c[...] = vc_row
            np.subtract(nu, nu_c, out=v_r)
            np.multiply(qr, nu_c_row, out=rate_terms)
            np.multiply(r, sth, out=r_tan)
            np.divide(r_tan, cth, out=r_tan)
            np.multiply(r_tan, vw_c, out=tan_terms)
            gain, used = self.gain, terms
        np.abs(v_r, out=magnitude)
        np.multiply(magnitude, v_r, out=squares)
        f_au[...] = au
        f_u[...] = u_r
        f_q[...] = q_r
        np.multiply(factors, vwqr, out=products)
        np.multiply(r_r, vr_rr, out=r_products)
        np.multiply(uu, fins, out=fin_terms)
        np.multiply(fin_terms, fins, out=fin_squares)
        thrust_term[...] = thrust
        if self.strip:
            k_cf, a_cf = self.params.crossflow_coefficient, self.params.crossflow_half_length
            force, moment = strip_crossflow_batch(crossflow_in, np.array((v_r[4], -v_r[3])),
                                                  k_cf, a_cf)
            crossflow_terms[...] = force[0], moment[0], force[1], moment[1]   # Y N Z M
        np.matmul(gain, used, out=dynamics)
        theta_rate[...] = q                 # theta' = q, psi' = r / cos(theta)
        np.divide(r, cth, out=psi_rate)

    def _positions(self) -> None:
        """Write the position rates of the four stages: (x, y, z)' = R (u, v, w)."""
        cth, cps, sth, sps, u, v, w, x_rate, y_rate, z_rate, uh, a, b = self._kinematics
        np.multiply(cth, u, out=a)      # kinematics, eqs. (4)-(8)
        np.multiply(sth, w, out=b)
        np.add(a, b, out=uh)
        np.multiply(cps, uh, out=a)
        np.multiply(sps, v, out=b)
        np.subtract(a, b, out=x_rate)
        np.multiply(sps, uh, out=a)
        np.multiply(cps, v, out=b)
        np.add(a, b, out=y_rate)
        np.multiply(cth, w, out=a)
        np.multiply(sth, u, out=b)
        np.subtract(a, b, out=z_rate)

    def _prepare(self, n: int, current: Optional[np.ndarray]) -> None:
        if n != self._n:
            self._buffers(n)
        if current is not None:
            rotated, pair = self._rk4_views[:2]
            self._current[...] = current
            np.negative(current[2], out=rotated[0])
            rotated[2] = current[2]
            pair[0] = current[1]
            np.negative(current[0], out=pair[1])

    def derivative(self, s: np.ndarray, actuators: np.ndarray,
                   current: Optional[np.ndarray] = None) -> np.ndarray:
        """
        Return the state derivatives (10, N) of states ``s`` (10, N) (MATH.md §7).

        ``actuators`` (3, N): thrust N, rudder rad, stern plane rad; ``current`` (3, N)
        NED m/s, or None for still water.
        """
        self._prepare(s.shape[1], current)
        self._stages[0] = s[3:]
        self._actuators[0] = actuators
        self._stage(0, current is None)
        self._positions()
        return self._rates[0].copy()

    def rk4_step(self, s: np.ndarray, a0: np.ndarray, a_mid: np.ndarray, a1: np.ndarray,
                 current: Optional[np.ndarray], h: float) -> np.ndarray:
        """
        Return the states (10, N) one RK4 step of ``h`` s after ``s`` (MATH.md §7).

        The actuator positions (3, N) at the step's start, middle and end: ``a0``,
        ``a_mid``, ``a1``; ``current`` as for :meth:`derivative`, held over the step.
        """
        self._prepare(s.shape[1], current)
        still = current is None
        _, _, y0, y1, y2, y3, r0, r1, r2, step, k1, k2, k3, k4, total = self._rk4_views
        actuators = self._actuators
        actuators[0], actuators[1], actuators[2] = a0, a_mid, a1
        y0[...] = s[3:]
        self._stage(0, still)
        np.multiply(r0, 0.5 * h, out=step)
        np.add(y0, step, out=y1)
        self._stage(1, still)
        np.multiply(r1, 0.5 * h, out=step)
        np.add(y0, step, out=y2)
        self._stage(2, still)
        np.multiply(r2, h, out=step)
        np.add(y0, step, out=y3)
        self._stage(3, still)
        self._positions()
        # s + h / 6 (k1 + 2 (k2 + k3) + k4)
        np.add(k2, k3, out=total)
        np.multiply(total, 2.0, out=total)
        np.add(k1, total, out=total)
        np.add(total, k4, out=total)
        np.multiply(total, h / 6.0, out=total)
        return s + total


def _model_of(model_or_params: Union[VehicleModel, VehicleParameters, None]) -> VehicleModel:
    if isinstance(model_or_params, VehicleModel):
        return model_or_params
    return model(model_or_params)


# ---------------------------------------------------------------------------------------
# numpy-facing API (validation, tests, one-off use)


def finite_vector(value, size: int, what: str) -> Tuple[float, ...]:
    """
    Return ``value`` as ``size`` floats; ``ValueError`` naming ``what`` otherwise.

    ``value``: ``size`` finite numbers in an array of any shape (a column, a row, a
    matrix: read in C order) or a sequence; ragged nesting, other sizes, NaN, infinities
    and what is not a number are refused.
    """
    try:
        a = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f'{what} must be {size} numbers, got {value!r}') from None
    if a.shape != (size,) or not np.all(np.isfinite(a)):
        raise ValueError(f'{what} must be {size} finite numbers, got {value!r}')
    return tuple(a.tolist())


def _as_state(state: Sequence[float]) -> Tuple[float, ...]:
    return finite_vector(state, STATE_SIZE, f'state [{", ".join(STATE_NAMES)}]')


def _as3(v: Sequence[float], what: str) -> Tuple[float, float, float]:
    return finite_vector(v, 3, what)


def initial_state(position: Sequence[float] = (0.0, 0.0, 0.0), psi: float = 0.0,
                  theta: float = 0.0, u: float = 0.0) -> np.ndarray:
    """Return a state vector at ``position`` (NED m) with heading/pitch (rad), surge (m/s)."""
    x, y, z = _as3(position, 'position')
    return np.array([x, y, z, theta, psi, u, 0.0, 0.0, 0.0, 0.0])


@functools.lru_cache(maxsize=256)
def _trim(p: VehicleParameters, u: float, gamma: float) -> Tuple[Tuple[float, ...], Controls]:
    x = np.array([gamma, 0.0, 0.0, nominal_thrust(p, u)])    # theta, w, stern_plane, thrust
    tan_gamma = math.tan(gamma)

    def residual(x):
        th, w, ds, thrust = x
        d = derivative((0.0, 0.0, 0.0, th, 0.0, u, 0.0, w, 0.0, 0.0), (thrust, 0.0, ds), p)
        # u', w', q' = 0 and the path angle: -z' = tan(gamma) x'
        return np.array([d[5], d[7], d[8], (-d[2] - tan_gamma * d[0]) / u])

    for _ in range(30):
        f = residual(x)
        if np.max(np.abs(f)) < 1e-12:
            break
        jac = np.empty((4, 4))
        for i in range(4):
            dx = np.zeros(4)
            dx[i] = 1e-7
            jac[:, i] = (residual(x + dx) - f) / 1e-7
        try:
            x = x - np.linalg.solve(jac, f)
        except np.linalg.LinAlgError:
            break
        if not np.all(np.isfinite(x)) or abs(x[0]) >= 0.5 * math.pi:
            break
    th, w, ds, thrust = (float(c) for c in x)
    if not (abs(th) < 0.5 * math.pi and np.max(np.abs(residual(x))) < 1e-9):
        raise ValueError(f'no straight trim found at u = {u} m/s, path angle {gamma} rad')
    return (0.0, 0.0, 0.0, th, 0.0, u, 0.0, w, 0.0, 0.0), Controls(thrust, 0.0, ds)


def trim(params: Optional[VehicleParameters], u: float,
         gamma: float = 0.0) -> Tuple[np.ndarray, Controls]:
    """
    Return the straight run at surge speed ``u`` (m/s) in still water: state, actuators.

    ``gamma``: path angle, rad, > 0 climbing (0: level, constant depth). Solves for the
    pitch, heave velocity, stern plane and thrust that hold ``u`` on that path with
    ``v = q = r = 0`` and the rudder centred (a buoyant vehicle flies level nose down, with
    a standing stern-plane angle). The stern plane may come out beyond ``max_fin_angle``:
    then the path cannot be held at that speed. ``ValueError`` if there is no trim (e.g.
    ``|u|`` below 0.2 m/s).
    """
    u = float(u)
    if not (math.isfinite(u) and abs(u) >= 0.2):
        raise ValueError(f'no straight trim at u = {u!r} m/s (|u| >= 0.2 needed)')
    state, controls = _trim(params or VehicleParameters(), u, float(gamma))
    return np.array(state), controls


def trim_actuators(params: Optional[VehicleParameters], state: Sequence[float]) -> Controls:
    """
    Return the actuators of a straight, level run at the state's surge speed (:func:`trim`).

    The thrust and the stern plane of the trim (clipped to the limits), the rudder centred;
    without a trim the straight-run thrust (:func:`nominal_thrust`) and the fins centred.
    """
    p = params or VehicleParameters()
    u = float(state[5])
    try:
        _, c = trim(p, u)
    except ValueError:
        c = Controls(nominal_thrust(p, u), 0.0, 0.0)
    return Controls(*_clip(c, p))


def derivative(state: Sequence[float], controls: Sequence[float],
               params: Optional[VehicleParameters] = None,
               current_ned: Sequence[float] = (0.0, 0.0, 0.0)) -> np.ndarray:
    """
    Return the state derivative, shape (10,), with the actuators at ``controls``.

    ``controls``: actuator positions ``(thrust N, rudder rad, stern_plane rad)`` as applied
    (not clipped); ``current_ned``: constant ocean current (m/s, NED). MATH.md §7.
    """
    s = _as_state(state)
    T, dr, ds = _as3(controls, 'controls (thrust, rudder, stern_plane)')
    cn, ce, cd = _as3(current_ned, 'current_ned')
    mdl = model(params)
    f = mdl.derivative if (cn, ce, cd) != (0.0, 0.0, 0.0) else mdl.derivative_still_water
    return np.array(f(s[3], s[4], s[5], s[6], s[7], s[8], s[9], T, dr, ds, cn, ce, cd))


def rk4_step(state: Sequence[float], controls: Sequence[float], dt: float,
             params: Optional[VehicleParameters] = None,
             current_ned: Sequence[float] = (0.0, 0.0, 0.0)) -> Tuple[np.ndarray, bool]:
    """
    Advance ``state`` by one fixed RK4 step ``dt`` (s) with the actuators held at ``controls``.

    ``controls`` (thrust N, rudder rad, stern_plane rad) is clipped to the plant's limits and
    held over the step (ideal actuators: no lag, no rate limit). Returns ``(new_state,
    pitch_limited)``; ``pitch_limited`` is True when the pitch had to be held at
    ``params.max_pitch`` (the kinematics ``psi' = r / cos(theta)`` are singular at 90 deg),
    in which case the outward pitch rate is zeroed. Yaw is wrapped to (-pi, pi].
    """
    if not (dt > 0.0 and math.isfinite(dt)):
        raise ValueError(f'dt must be a positive finite time step, got {dt!r}')
    s = _as_state(state)
    c = _clip(_as3(controls, 'controls (thrust, rudder, stern_plane)'),
              params or VehicleParameters())
    cn, ce, cd = _as3(current_ned, 'current_ned')
    step = model(params).stepper((cn, ce, cd))
    new, _, limited = step(s, c, c, cn, ce, cd, float(dt))
    return np.array(new), limited


def _clip(c: Sequence[float], p: VehicleParameters) -> Tuple[float, float, float]:
    fmax = p.max_fin_angle
    return (min(max(c[0], -p.max_reverse_thrust), p.max_thrust),
            min(max(c[1], -fmax), fmax), min(max(c[2], -fmax), fmax))


ControlInput = Union[Controls, Sequence[float], Callable[[float, np.ndarray], Sequence[float]]]


def simulate_actuated(model: Union[VehicleModel, VehicleParameters], controls: ControlInput,
                      duration: float, initial_state: Optional[Sequence[float]] = None,
                      dt: float = 0.02, current_ned: Sequence[float] = (0.0, 0.0, 0.0),
                      initial_actuators: Optional[Sequence[float]] = None
                      ) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Run the vehicle open loop; return ``(t, states, actuators)``.

    Like :func:`simulate`, and also the actuator positions ``(n, 3)`` (thrust N, rudder rad,
    stern_plane rad) at each sample.
    """
    mdl = _model_of(model)
    p = mdl.params
    h = float(dt)
    if not (h > 0.0 and math.isfinite(h)):
        raise ValueError(f'dt must be a positive finite time step, got {dt!r}')
    d = float(duration)
    if not (d >= 0.0 and math.isfinite(d)):
        raise ValueError(f'duration must be finite and >= 0 s, got {duration!r}')
    n = int(round(d / h))
    s = _as_state(np.zeros(STATE_SIZE) if initial_state is None else initial_state)
    cn, ce, cd = _as3(current_ned, 'current_ned')
    step = mdl.stepper((cn, ce, cd))
    schedule = controls if callable(controls) else None
    fixed = None if schedule else _as3(controls, 'controls (thrust, rudder, stern_plane)')

    def command(k, state):
        if schedule is None:
            return fixed
        return _as3(schedule(k * h, np.array(state)), 'controls returned by the schedule')

    c = command(0, s)
    a = _clip(c if initial_actuators is None else
              _as3(initial_actuators, 'initial_actuators'), p)
    states = [s]
    acts = [a]
    for k in range(n):
        if k:
            c = command(k, s)
        s, a, _ = step(s, a, c, cn, ce, cd, h)
        states.append(s)
        acts.append(a)
    return np.arange(n + 1) * h, np.array(states), np.array(acts)


def simulate(model: Union[VehicleModel, VehicleParameters], controls: ControlInput,
             duration: float, initial_state: Optional[Sequence[float]] = None,
             dt: float = 0.02, current_ned: Sequence[float] = (0.0, 0.0, 0.0),
             initial_actuators: Optional[Sequence[float]] = None
             ) -> Tuple[np.ndarray, np.ndarray]:
    """
    Run the vehicle open loop for ``duration`` s; return ``(t, states)``.

    ``controls``: a :class:`Controls` (or 3 numbers) held throughout, or a callable
    ``(t, state) -> Controls`` called at the start of every step of ``dt`` seconds (the
    actuator command; the plant clips it, lags the thrust and rate-limits the fins).
    ``initial_state``: default at rest at the origin. ``initial_actuators``: default the
    first command (clipped), so a held command has no actuator transient. ``states`` is
    ``(n, 10)`` in :data:`STATE_NAMES` order, ``t`` its ``(n,)`` times, ``n = steps + 1``.
    The physics step is the one the simulator uses (:meth:`VehicleModel.step`).
    """
    t, states, _ = simulate_actuated(model, controls, duration, initial_state, dt,
                                     current_ned, initial_actuators)
    return t, states


def jacobian(model: Union[VehicleModel, VehicleParameters], state: Sequence[float],
             controls: Sequence[float] = (0.0, 0.0, 0.0),
             current_ned: Sequence[float] = (0.0, 0.0, 0.0), eps: float = 1e-6) -> np.ndarray:
    """
    Return the (10, 10) Jacobian of :func:`derivative` at ``state``, central differences.

    For open-loop stability: the eigenvalues of its (theta, u, v, w, q, r) block, or of the
    plane blocks (v, r) and (w, q, theta), at a straight run (docs/vehicle-model.md).
    """
    p = _model_of(model).params
    s = np.asarray(_as_state(state))
    jac = np.zeros((STATE_SIZE, STATE_SIZE))
    for i in range(STATE_SIZE):
        ds = np.zeros(STATE_SIZE)
        ds[i] = eps
        jac[:, i] = (derivative(s + ds, controls, p, current_ned)
                     - derivative(s - ds, controls, p, current_ned)) / (2.0 * eps)
    return jac


def energy(state: Sequence[float], params: Optional[VehicleParameters] = None) -> float:
    """
    Return the mechanical energy in J (no current): kinetic + restoring potential.

    ``E = 1/2 nu^T M nu + (z_g W - z_b B)(1 - cos theta) + (x_g W - x_b B) sin theta
    - (W - B) z``; M includes the added mass. Without thrust, with the fins centred and
    no current, ``E`` never increases (drag and lift dissipate, Coriolis is power-free).
    """
    p = params or VehicleParameters()
    s = np.asarray(_as_state(state))
    nu = s[5:]
    W, B = p.weight, p.buoyancy
    kinetic = 0.5 * float(nu @ _mass_matrix(p) @ nu)
    th = s[3]
    potential = ((p.z_g * W - p.z_b * B) * (1.0 - math.cos(th))
                 + (p.x_g * W - p.x_b * B) * math.sin(th) - (W - B) * s[2])
    return kinetic + potential


def attitude_quaternion(state: Sequence[float]) -> quaternion.Quaternion:
    """Return the attitude ``q_z(psi) ⊗ q_y(theta)`` (w, x, y, z) of ``state``, w >= 0."""
    return quaternion.from_yaw_pitch(float(state[4]), float(state[3]))


def ned_velocity(state: Sequence[float]) -> np.ndarray:
    """Return the NED velocity (m/s), the kinematics of eqs. (4)-(6)."""
    th, psi, u, v, w = (float(state[i]) for i in (3, 4, 5, 6, 7))
    cth, sth, cps, sps = math.cos(th), math.sin(th), math.cos(psi), math.sin(psi)
    return np.array([cps * cth * u - sps * v + cps * sth * w,
                     sps * cth * u + cps * v + sps * sth * w,
                     -sth * u + cth * w])


def wrap_angle(a: float) -> float:
    """
    Wrap an angle (rad) to (-pi, pi]; an angle inside is returned as it is.

    ``math.remainder`` is exact (``a - n 2pi`` with the float ``2pi``, ``n`` the nearest
    integer), so no ulp is lost on the way; it gives [-pi, pi], and -pi becomes pi.
    """
    a = math.remainder(a, _TWO_PI)
    return math.pi if a == -math.pi else a
