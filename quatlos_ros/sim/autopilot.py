"""
On-board autopilot of the simulated AUV: quaternion attitude control of the fins, PI thrust.

MATH.md §7. Inputs are exactly what the guidance node publishes: a desired attitude
quaternion ``q_d`` (w, x, y, z) and a surge set-point ``u_d`` (m/s). Outputs are actuator
commands, :class:`quatlos_ros.sim.vehicle.Controls`: propeller thrust (N), rudder and
stern-plane deflections (rad), each saturated at its limit, with a flag per actuator.

Attitude (no Euler angles)::

    q_e = q* ⊗ q_d                    error rotation, expressed in body axes
    s   = sign(w_e)  (+1 at w_e = 0)  take the short way round
    e   = 2 s (e_x, e_y, e_z)         ~ the error rotation vector for small errors
    M_d = K_p,theta e_y - K_d,theta (|u| / u_s) (q - q_r) + K_i,theta ∫ e_y dt
          + g_theta(theta) + M_trim
    N_d = K_p,psi   e_z - K_d,psi   (|u| / u_s) (r - r_r)

``M_d`` and ``N_d`` are the pitch and yaw moments wanted (N m); the fins make them:
``stern_plane = M_d / (M_uuds u|u|)``, ``rudder = N_d / (N_uudr u|u|)`` with the plant's fin
coefficients (speed scheduling: the same moment per rad of error at every speed and on every
plant, and the fin sign convention comes from the coefficients). The rate gains grow with
``|u| / u_s`` (``u_s = schedule_speed``) as the hydrodynamic damping and the Munk moment do,
which keeps the closed-loop damping of the open-loop unstable REMUS about constant from 0.8
to 2.5 m/s. The moments are saturated at what the fins can give,
``|M_uuds| u^2 max_fin_angle``, so a saturation flag means a fin at its stop. ``g_theta``
cancels the CG-CB restoring moment; ``M_trim`` (:func:`trim_moment`) is the stern-plane
moment of the level trim, which a positively buoyant vehicle needs against the Munk moment of
its angle of attack; the integral removes the rest of the steady pitch error, with
conditional-integration anti-windup. The pitch command is clipped to
``+-max_pitch_command`` (both signs).

``q_r``, ``r_r`` are the set-points' own pitch and yaw rates (MATH.md §7.12), estimated by
:meth:`Autopilot.set_reference` from consecutive set-points, ``2 vec(q_prev* ⊗ q_d) / h``
over the control time ``h`` between them: damping only the rate relative to them removes
the heading lag ``K_d r / K_p`` of a turn. No rate from a first set-point, a jump (above
``max_reference_rate``) or after a gap (above ``max_reference_interval``); a rate expires
two intervals after its set-point.

With pitch ``theta != 0`` a heading error ``dpsi`` about the world down axis appears in
body axes as ``dpsi (-sin theta, 0, cos theta)``: the yaw moment sees ``dpsi cos theta``
and the yaw rate moves ``psi`` at ``r / cos theta``, so the two cosines cancel in the
heading loop. Roll is not actuated (5-DOF), ``e_x`` is ignored.

Surge: ``T = T_ff(u_d) + K_p,u (u_d - u) + K_i,u ∫(u_d - u) dt`` with the drag feed-forward
``T_ff = -(X_u + X_uu |u_d|) u_d`` and the same anti-windup on the thrust limits.
"""

from dataclasses import dataclass, fields
import math
from typing import NamedTuple, Sequence, Tuple

from quatlos_ros.guidance import quaternion
from quatlos_ros.sim import vehicle
from quatlos_ros.sim.vehicle import Controls, VehicleParameters

_sqrt = math.sqrt


class Saturation(NamedTuple):
    """Per actuator: True if the last command was clipped at its limit."""

    thrust: bool = False
    rudder: bool = False
    stern_plane: bool = False


_NONE_SATURATED = Saturation()


class AutopilotConstants(NamedTuple):
    """
    What an :class:`Autopilot` derives from its gains and plant, in the units it uses.

    Read by whoever runs the same law elsewhere (the vectorised fleet); the autopilot
    itself keeps them in its own slots for its hot path.
    """

    kd_pitch: float             #: pitch rate gain per m/s of surge, N m s / rad / (m/s)
    kd_yaw: float               #: yaw rate gain per m/s of surge, N m s / rad / (m/s)
    trim_moment: float          #: M_trim, N m (0 without trim feed-forward)
    restoring_z: float          #: z_g W - z_b B, N m (0 without restoring compensation)
    restoring_x: float          #: x_g W - x_b B, N m (0 without restoring compensation)
    min_schedule_speed: float   #: m/s: the fin effectiveness and rate gains hold below it
    max_thrust: float           #: N: the thrust command's upper limit
    min_thrust: float           #: N (<= 0): its lower limit
    sin_max_pitch: float        #: sin(max_pitch_command)

    @property
    def restoring(self) -> bool:
        """Return True if a restoring moment is compensated (MATH.md §7)."""
        return self.restoring_z != 0.0 or self.restoring_x != 0.0


@dataclass(slots=True)
class AutopilotGains:
    """
    Autopilot gains and command limits (SI units; defaults tuned for both plants).

    Moment gains are in N m per rad of attitude error: the fins are scheduled with the
    speed, so one set fits every speed. The thrust limits cap the command further than
    the plant's own ``max_thrust`` / ``max_reverse_thrust`` if they are lower.
    """

    kp_pitch: float = 20.0          # N m / rad
    kd_pitch: float = 20.0          # N m s / rad, at schedule_speed
    ki_pitch: float = 2.0           # N m / (rad s)
    kp_yaw: float = 20.0            # N m / rad
    kd_yaw: float = 20.0            # N m s / rad, at schedule_speed
    kp_surge: float = 20.0          # N / (m/s)
    ki_surge: float = 2.0           # N / m
    surge_feedforward: bool = True  # add the drag at the set-point, -(X_u + X_uu|u_d|) u_d
    restoring_compensation: bool = True  # cancel the CG-CB restoring moment in pitch
    trim_feedforward: bool = True   # add the stern-plane moment of the level trim (buoyancy)
    max_pitch_command: float = math.radians(45.0)  # rad; |theta_d| clipped to this
    max_surge_force: float = 100.0  # N, thrust command limit (and the plant's max_thrust)
    max_reverse_force: float = 10.0  # N, reverse-thrust command limit (and the plant's)
    min_schedule_speed: float = 0.5  # m/s; below it the fins are scheduled as at this speed
    schedule_speed: float = 1.5     # m/s; the rate gains kd_* hold here and scale with |u|
    rate_feedforward: bool = True   # damp the rates relative to the set-points' own rates
    max_reference_rate: float = 0.5  # rad/s; a set-point change implying more is a jump
    max_reference_interval: float = 1.0  # s; set-points further apart give no rate

    def validate(self) -> list:
        """Return the reasons this gain set is invalid (empty when it is valid)."""
        problems = []
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool):
                continue
            if not math.isfinite(value):
                problems.append(f'{f.name} must be finite (got {value!r})')
            elif value < 0.0:
                problems.append(f'{f.name} must be >= 0 (got {value!r})')
        if self.max_surge_force <= 0.0:
            problems.append('max_surge_force must be > 0')
        if self.min_schedule_speed <= 0.0:
            problems.append('min_schedule_speed must be > 0')
        if self.schedule_speed <= 0.0:
            problems.append('schedule_speed must be > 0')
        if self.max_reference_rate <= 0.0:
            problems.append('max_reference_rate must be > 0')
        if self.max_reference_interval <= 0.0:
            problems.append('max_reference_interval must be > 0')
        if not 0.0 < self.max_pitch_command < 0.5 * math.pi:
            problems.append('max_pitch_command must be in (0, pi/2) rad')
        return problems


def trim_moment(params: VehicleParameters, u: float = 1.5) -> float:
    """
    Return the stern-plane pitch moment (N m) of the straight, level trim at ``u`` (m/s).

    ``M_uuds u^2 ds_trim`` with the trim of :func:`quatlos_ros.sim.vehicle.trim`: what the
    fins hold against the Munk moment of the angle of attack that buoyancy forces and the
    restoring moment of the trim pitch. It varies little with speed (REMUS 100: 1.83 N m at
    1 m/s, 2.21 at 1.5, 2.35 at 2), so one value is the feed-forward; the integral takes
    the rest. 0 for a neutrally buoyant vehicle, and 0 where there is no trim (the
    integral alone then).
    """
    try:
        _, controls = vehicle.trim(params, u)
    except ValueError:
        return 0.0
    return params.M_uuds * u * u * controls.stern_plane


class Autopilot:
    """Quaternion-error PID fin autopilot and PI thrust controller (MATH.md §7)."""

    __slots__ = ('gains', 'params', '_surge_integral', '_pitch_integral', '_ff_lin', '_ff_quad',
                 '_bgz', '_bgx', '_restoring', '_m_trim', '_sin_max_pitch', '_cos_max_pitch',
                 '_t_max', '_t_min', '_m_fin', '_n_fin', '_fin_max', '_u_min', '_kd_pitch',
                 '_kd_yaw', '_ref_q', '_ref_base', '_ref_interval', '_ref_elapsed',
                 '_q_ref', '_r_ref', 'saturated', 'saturation_counts')

    def __init__(self, gains: AutopilotGains | None = None,
                 params: VehicleParameters | None = None) -> None:
        """Create an autopilot; ``ValueError`` if the gains are invalid."""
        self.gains = gains if gains is not None else AutopilotGains()
        problems = self.gains.validate()
        if problems:
            raise ValueError('invalid autopilot gains: ' + '; '.join(problems))
        self.params = params if params is not None else VehicleParameters()
        p, g = self.params, self.gains
        self._ff_lin = -p.X_u if g.surge_feedforward else 0.0
        self._ff_quad = -p.X_uu if g.surge_feedforward else 0.0
        if g.restoring_compensation:
            self._bgz = p.z_g * p.weight - p.z_b * p.buoyancy
            self._bgx = p.x_g * p.weight - p.x_b * p.buoyancy
        else:
            self._bgz = self._bgx = 0.0
        self._restoring = self._bgz != 0.0 or self._bgx != 0.0
        self._m_trim = trim_moment(p) if g.trim_feedforward else 0.0
        self._sin_max_pitch = math.sin(g.max_pitch_command)
        self._cos_max_pitch = math.cos(g.max_pitch_command)
        self._t_max = min(g.max_surge_force, p.max_thrust)
        self._t_min = -min(g.max_reverse_force, p.max_reverse_thrust)
        self._m_fin = p.M_uuds         # pitch moment per (u|u| rad) of stern plane
        self._n_fin = p.N_uudr         # yaw moment per (u|u| rad) of rudder
        self._fin_max = p.max_fin_angle
        self._u_min = g.min_schedule_speed
        self._kd_pitch = g.kd_pitch / g.schedule_speed     # per (m/s) of surge
        self._kd_yaw = g.kd_yaw / g.schedule_speed
        self.reset()

    def reset(self) -> None:
        """Clear the integrators, the reference rate and the saturation flags and counts."""
        self._surge_integral = 0.0
        self._pitch_integral = 0.0
        self._ref_q = None          # the newest set-point given to set_reference
        self._ref_base = None       # the one before it, at a different time
        self._ref_interval = 0.0    # s between the two
        self._ref_elapsed = 0.0     # s of update() since the newest
        self._q_ref = self._r_ref = 0.0
        self.saturated = _NONE_SATURATED
        self.saturation_counts = [0, 0, 0]

    def set_reference(self, q_desired: Tuple[float, float, float, float]) -> None:
        """
        Take a new attitude set-point (w, x, y, z), unit: estimate its rates (MATH.md §7.12).

        Call it when a set-point arrives (the simulator does, in ``set_command``); the rates
        of the desired attitude, from this set-point and the one before over the control
        time that passed between them (the ``dt`` of :meth:`update` since), are what the
        rate damping then leaves alone. A set-point equal to the newest is no new sample
        (a re-applied command); one given before any time passed replaces the newest. No
        rate (0) for the first set-point, after an interval above
        ``max_reference_interval`` or for a change implying more than
        ``max_reference_rate`` (a jump: a new path, a sharp corner); and the rate expires
        two intervals after its set-point if no new one comes.
        """
        if q_desired == self._ref_q:
            return
        if self._ref_elapsed > 0.0 or self._ref_q is None:
            self._ref_base, self._ref_interval = self._ref_q, self._ref_elapsed
        self._ref_q = q_desired
        self._ref_elapsed = 0.0
        self._q_ref = self._r_ref = 0.0
        g = self.gains
        h = self._ref_interval
        base = self._ref_base
        if not g.rate_feedforward or base is None or not 0.0 < h <= g.max_reference_interval:
            return
        # omega_d = 2 vec(q_base* ⊗ q_d) / h, the short way round (MATH.md (7.21))
        bw, bx, by, bz = base
        dw, dx, dy, dz = q_desired
        k = 2.0 / h if bw * dw + bx * dx + by * dy + bz * dz >= 0.0 else -2.0 / h
        q_rate = k * (bw * dy + bx * dz - by * dw - bz * dx)
        r_rate = k * (bw * dz - bx * dy + by * dx - bz * dw)
        if q_rate * q_rate + r_rate * r_rate <= g.max_reference_rate ** 2:
            self._q_ref, self._r_ref = q_rate, r_rate

    @property
    def constants(self) -> AutopilotConstants:
        """Return what this autopilot derives from its gains and plant."""
        return AutopilotConstants(self._kd_pitch, self._kd_yaw, self._m_trim, self._bgz,
                                  self._bgx, self._u_min, self._t_max, self._t_min,
                                  self._sin_max_pitch)

    def thrust_feedforward(self, surge_setpoint: float) -> float:
        """Return the thrust that holds ``surge_setpoint`` (m/s) against the drag, N."""
        return (self._ff_lin + self._ff_quad * abs(surge_setpoint)) * surge_setpoint

    @property
    def reference_rate(self) -> Tuple[float, float]:
        """Return the set-points' pitch and yaw rates (q_d, r_d) in force, rad/s."""
        return self._q_ref, self._r_ref

    @property
    def surge_integral(self) -> float:
        """Return the surge integrator state (m)."""
        return self._surge_integral

    @property
    def pitch_integral(self) -> float:
        """Return the pitch integrator state (rad s)."""
        return self._pitch_integral

    def update(self, attitude: Sequence[float], nu: Sequence[float],
               q_desired: Sequence[float], surge_setpoint: float,
               dt: float) -> Controls:
        """
        Return the actuator command for one control period ``dt`` (s).

        ``attitude``: current (w, x, y, z); ``nu``: (u, v, w, q, r) body velocities;
        ``q_desired``: desired (w, x, y, z), unit; ``surge_setpoint``: u_d (m/s). Returns
        ``Controls(thrust N, rudder rad, stern_plane rad)``; :attr:`saturated` says which
        were clipped.
        """
        a = tuple(float(c) for c in attitude)
        d = tuple(float(c) for c in q_desired)
        n = [float(c) for c in nu]
        if len(a) != 4 or len(d) != 4 or len(n) != 5:
            raise ValueError('attitude and q_desired need 4 components, nu needs 5')
        return Controls(*self.update_fast(a, n[0], n[3], n[4], d, float(surge_setpoint),
                                          float(dt)))

    def update_fast(self, attitude: Tuple[float, float, float, float], u: float,
                    q: float, r: float, q_desired: Tuple[float, float, float, float],
                    surge_setpoint: float, dt: float) -> Tuple[float, float, float]:
        """
        Plain-float form of :meth:`update` (the simulator's hot path).

        Takes the surge speed ``u`` (m/s) and the pitch/yaw rates ``q``, ``r`` (rad/s)
        instead of the whole ``nu``; returns a tuple ``(thrust, rudder, stern_plane)``.
        """
        g = self.gains
        qw, qx, qy, qz = attitude
        dw, dx, dy, dz = q_desired
        # the set-points' rates (set_reference), until they expire
        q_ref, r_ref = self._q_ref, self._r_ref
        self._ref_elapsed += dt
        if self._ref_elapsed > 2.0 * self._ref_interval and (q_ref or r_ref):
            q_ref = r_ref = self._q_ref = self._r_ref = 0.0
        # Pitch-command limit, trig-free: sin(theta_d) = 2 (w y - x z) for zero roll.
        sd = 2.0 * (dw * dy - dx * dz)
        s_max = self._sin_max_pitch
        if sd > s_max or sd < -s_max:
            dw, dx, dy, dz = self._limit_pitch(dw, dx, dy, dz, sd)
            q_ref = 0.0                   # the clipped pitch does not move
        # q_e = q* ⊗ q_d
        ew = qw * dw + qx * dx + qy * dy + qz * dz
        ey = qw * dy + qx * dz - qy * dw - qz * dx
        ez = qw * dz - qx * dy + qy * dx - qz * dw
        k = 2.0 if ew >= 0.0 else -2.0
        e_pitch = k * ey
        # fin effectiveness u|u| and rate-gain speed (held at min_schedule_speed and below)
        au = abs(u)
        if au > self._u_min:
            fin = u * au
        else:
            au = self._u_min
            fin = au * au
        # pitch: PID on e_y, rate damping, cancel the restoring moment at the current pitch
        m_cmd = (g.kp_pitch * e_pitch - self._kd_pitch * au * (q - q_ref)
                 + g.ki_pitch * self._pitch_integral + self._m_trim)
        if self._restoring:
            sth = 2.0 * (qw * qy - qx * qz)
            cth2 = 1.0 - sth * sth        # cos(theta)^2, >= 0 up to rounding
            cth = _sqrt(cth2) if cth2 > 0.0 else 0.0
            m_cmd += self._bgz * sth + self._bgx * cth
        b = self._m_fin * fin             # N m per rad of stern plane
        lim = abs(b) * self._fin_max
        sat_s = False
        if m_cmd > lim:
            m_cmd, sat_s = lim, True
            if e_pitch < 0.0:
                self._pitch_integral += e_pitch * dt
        elif m_cmd < -lim:
            m_cmd, sat_s = -lim, True
            if e_pitch > 0.0:
                self._pitch_integral += e_pitch * dt
        else:
            self._pitch_integral += e_pitch * dt
        stern = m_cmd / b if b != 0.0 else 0.0
        # yaw: PD on e_z with rate damping
        n_cmd = g.kp_yaw * k * ez - self._kd_yaw * au * (r - r_ref)
        b = self._n_fin * fin
        lim = abs(b) * self._fin_max
        sat_r = False
        if n_cmd > lim:
            n_cmd, sat_r = lim, True
        elif n_cmd < -lim:
            n_cmd, sat_r = -lim, True
        rudder = n_cmd / b if b != 0.0 else 0.0
        # surge: feed-forward + PI with conditional integration
        err = surge_setpoint - u
        thrust = ((self._ff_lin + self._ff_quad * abs(surge_setpoint)) * surge_setpoint
                  + g.kp_surge * err + g.ki_surge * self._surge_integral)
        sat_t = False
        if thrust > self._t_max:
            thrust, sat_t = self._t_max, True
            if err < 0.0:
                self._surge_integral += err * dt
        elif thrust < self._t_min:
            thrust, sat_t = self._t_min, True
            if err > 0.0:
                self._surge_integral += err * dt
        else:
            self._surge_integral += err * dt
        if sat_t or sat_r or sat_s:
            self.saturated = Saturation(sat_t, sat_r, sat_s)
            counts = self.saturation_counts
            counts[0] += sat_t
            counts[1] += sat_r
            counts[2] += sat_s
        else:
            self.saturated = _NONE_SATURATED
        return thrust, rudder, stern

    def clip_pitch(self, q_desired: Sequence[float]) -> Tuple[float, float, float, float]:
        """
        Return the set-point ``q_desired`` (w, x, y, z) as :meth:`update` flies it.

        Its pitch clipped to ``+-max_pitch_command``, same yaw, when beyond; unchanged
        otherwise.
        """
        w, x, y, z = (float(c) for c in q_desired)
        sd = 2.0 * (w * y - x * z)
        if sd > self._sin_max_pitch or sd < -self._sin_max_pitch:
            return self._limit_pitch(w, x, y, z, sd)
        return w, x, y, z

    def _limit_pitch(self, w: float, x: float, y: float, z: float,
                     sd: float) -> Tuple[float, float, float, float]:
        """Return ``q_d`` with its pitch clipped to ``max_pitch_command``, same yaw."""
        # yaw of q_d without trig: cos psi = 1 - 2(y² + z²), sin psi = 2(w z + x y)
        c = 1.0 - 2.0 * (y * y + z * z)
        s = 2.0 * (w * z + x * y)
        h = math.hypot(c, s)
        if h == 0.0:
            c, s = 1.0, 0.0
        else:
            c, s = c / h, s / h
        st = self._sin_max_pitch if sd > 0.0 else -self._sin_max_pitch
        return quaternion.from_cos_sin(c, s, self._cos_max_pitch, st)
