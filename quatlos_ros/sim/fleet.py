"""
A vectorised fleet: many closed-loop missions in one numpy RK4 (MATH.md §7).

:func:`run_fleet` is ``run_missions(specs, backend='vectorized')``. It flies the same
missions as :func:`quatlos_ros.sim.missions.run_mission`, with the same
:class:`~quatlos_ros.sim.missions.MissionResult` for each, but the physics of all the
vehicles of a group advances together: the autopilot, the actuators (clip, thrust lag,
fin rate limit) and the RK4 of the 5-DOF model are numpy expressions over the fleet axis,
elementwise the scalar model's operations in its order
(:func:`quatlos_ros.sim.vehicle.batch_derivative`), so the results equal the serial ones
to rounding (``np.sin`` and ``math.sin`` may differ in the last bit).

Grouping: one integration per (plant parameters, physics rate, guidance rate); within a
group every other setting may differ per vehicle: autopilot gains, current (constant or
scheduled), initial state, surge set-point, duration, stop rule, velocity feedback and
every guidance setting. Missions of different lengths finish independently: a vehicle
whose mission is over (complete with ``stop_on_complete``, or at its ``max_duration``) is
taken out of the arrays and no longer integrated.

The guidance of each vehicle (path manager, fillets, LOS / ILOS / ALOS law, estimators,
time-varying lookahead, command filter: :class:`quatlos_ros.guidance.Guidance`) runs per
vehicle at the guidance rate on the vehicle's own object, exactly as in a serial run: it
is called ``substeps`` times less often than the physics and takes about an eighth of a
serial mission's time (cProfile), so every guidance setting is supported without a
second implementation of the path logic. A current schedule is evaluated per vehicle in
Python at each physics step (only for the vehicles that have one). Nothing falls back
to a serial flight.

``workers`` > 1 splits the groups' vehicles over that many processes (each a vectorised
fleet of its share); the results are the same.

Every ``MissionResult`` field is produced as the serial runner does, from the same
per-sample signals, except ``wall_time``: the fleet's wall-clock time is shared evenly by
the vehicles of its group (so ``real_time_factor`` is per vehicle of the fleet).
"""

from concurrent.futures import ProcessPoolExecutor
import math
import time as _time
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from quatlos_ros.guidance import quaternion
from quatlos_ros.guidance.path import PathState
from quatlos_ros.sim import vehicle
from quatlos_ros.sim.autopilot import Autopilot
from quatlos_ros.sim.config import MissionSpec
from quatlos_ros.sim.current import CurrentSchedule
from quatlos_ros.sim.missions import _prepare, _Record, _velocity_feedback, MissionResult
from quatlos_ros.sim.simulator import checked_initial_state

#: The per-vehicle arrays of a :class:`_Fleet`, compacted together when vehicles finish.
_ARRAYS = (
    # state (x, y, z, theta, psi, u, v, w, q, r), attitude, actuators, current
    'x0', 'x1', 'x2', 'x3', 'x4', 'x5', 'x6', 'x7', 'x8', 'x9', 'qw', 'qx', 'qy', 'qz',
    'thrust', 'rudder', 'stern', 'cn', 'ce', 'cd', 'limits',
    # the command: desired attitude (pitch-limited), whether it was limited, surge
    'dw', 'dx', 'dy', 'dz', 'clipped', 'thrust_ff', 'u_d',
    # autopilot state: integrators and the set-point rate estimate (MATH.md §7.12)
    'pitch_integral', 'surge_integral', 'ref_w', 'ref_x', 'ref_y', 'ref_z', 'has_ref',
    'base_w', 'base_x', 'base_y', 'base_z', 'has_base', 'ref_interval', 'ref_elapsed',
    'q_ref', 'r_ref',
    # autopilot constants per vehicle (its gains on the group's plant)
    'kp_pitch', 'kd_pitch', 'ki_pitch', 'm_trim', 'bgz', 'bgx', 'kp_yaw', 'kd_yaw',
    'u_min', 'kp_surge', 'ki_surge', 't_max', 't_min', 'sin_max_pitch', 'rate_ff',
    'max_rate_sq', 'max_interval',
    # which vehicle each column is
    'ids')


def _group_key(spec: MissionSpec) -> Tuple:
    """Return what must match for two specs to share an integration."""
    return spec.vehicle.params, spec.vehicle.physics_rate, spec.run.guidance_rate


class _ScheduledCurrent:
    """``sim.current`` for :func:`_velocity_feedback`: a schedule at the fleet's time."""

    __slots__ = ('schedule', 'fleet')

    def __init__(self, schedule: CurrentSchedule, fleet: '_Fleet') -> None:
        self.schedule = schedule
        self.fleet = fleet

    @property
    def current(self) -> Tuple[float, float, float]:
        """Return the current (NED m/s) at the fleet's present time."""
        return self.schedule.at(self.fleet.time)


class _Fleet:
    """The vehicles of one group, integrated together (one column per vehicle)."""

    def __init__(self, specs: List[MissionSpec]) -> None:
        first = specs[0]
        p = first.vehicle.params
        self.specs = specs
        self.params = p
        self.dt = 1.0 / first.vehicle.physics_rate
        self.substeps = first.substeps
        self.dt_g = 1.0 / first.run.guidance_rate
        self.steps = 0                      # physics steps so far
        self.time = 0.0                     # s, = steps * dt as the simulator has it
        self.derivative = vehicle.batch_derivative(p)
        self.m_fin, self.n_fin, self.fin_max = p.M_uuds, p.N_uudr, p.max_fin_angle
        columns: Dict[str, list] = {name: [] for name in _ARRAYS}
        self.autopilots, self.schedules, self.prepared, self.records = [], [], [], []
        self.sensed = []
        for i, spec in enumerate(specs):
            setup, run = spec.vehicle, spec.run
            s0 = checked_initial_state(spec.initial_state, p)
            s0 = s0[:4] + (vehicle.wrap_angle(s0[4]),) + s0[5:]
            for j, value in enumerate(s0):
                columns[f'x{j}'].append(value)
            for name, value in zip(('qw', 'qx', 'qy', 'qz'), vehicle.attitude_quaternion(s0)):
                columns[name].append(value)
            for name, value in zip(('thrust', 'rudder', 'stern'),
                                   vehicle.trim_actuators(p, s0)):
                columns[name].append(value)
            for name, value in zip(('cn', 'ce', 'cd'), setup.current_ned):
                columns[name].append(value)
            ap = Autopilot(setup.gains, p)
            self.autopilots.append(ap)
            g = setup.gains
            u_d = run.surge_speed
            constants = {
                'kp_pitch': g.kp_pitch, 'kd_pitch': ap._kd_pitch, 'ki_pitch': g.ki_pitch,
                'm_trim': ap._m_trim, 'bgz': ap._bgz, 'bgx': ap._bgx, 'kp_yaw': g.kp_yaw,
                'kd_yaw': ap._kd_yaw, 'u_min': ap._u_min, 'kp_surge': g.kp_surge,
                'ki_surge': g.ki_surge, 't_max': ap._t_max, 't_min': ap._t_min,
                'sin_max_pitch': ap._sin_max_pitch, 'rate_ff': g.rate_feedforward,
                'max_rate_sq': g.max_reference_rate ** 2,
                'max_interval': g.max_reference_interval,
                'thrust_ff': (ap._ff_lin + ap._ff_quad * abs(u_d)) * u_d, 'u_d': u_d,
                'ids': i}
            for name, value in constants.items():
                columns[name].append(value)
            for name in _ARRAYS:
                if len(columns[name]) == i:
                    columns[name].append(0.0)
            schedule = None
            if setup.current_schedule is not None:
                schedule = CurrentSchedule(setup.current_ned, setup.current_schedule)
            self.schedules.append(schedule)
            self.prepared.append(_prepare(spec, s0[:3]))
            self.records.append(_Record())
            self.sensed.append(_velocity_feedback(
                run.velocity_feedback, setup.current_ned,
                None if schedule is None else _ScheduledCurrent(schedule, self)))
        for name in _ARRAYS:
            kind = (int if name in ('ids', 'limits') else
                    bool if name in ('has_ref', 'has_base', 'clipped', 'rate_ff') else float)
            setattr(self, name, np.array(columns[name], dtype=kind))
        self.completion: List[Optional[float]] = [None] * len(specs)
        self.last_step = [0] * len(specs)
        self.final_limits = [0] * len(specs)

    # ------------------------------------------------------------------ the loop

    def fly(self) -> List[MissionResult]:
        """Fly every mission of the group to its end; return the results in order."""
        wall0 = _time.perf_counter()
        k = 0
        complete = PathState.COMPLETE
        normalize = quaternion.normalize
        while self.ids.size:
            stamp = k * self.dt_g
            states = np.array((self.x0, self.x1, self.x2, self.x3, self.x4, self.x5,
                               self.x6, self.x7, self.x8, self.x9)).T.tolist()
            attitudes = np.array((self.qw, self.qx, self.qy, self.qz)).T.tolist()
            taus = np.array((self.thrust, self.rudder, self.stern)).T.tolist()
            keep = np.ones(self.ids.size, dtype=bool)
            commands = []
            for j, i in enumerate(self.ids.tolist()):
                s = tuple(states[j])
                att = tuple(attitudes[j])
                prepared = self.prepared[i]
                out = prepared.guidance.step(s[:3], self.sensed[i](s[5:8], att), att, stamp)
                self.records[i].add(s, att, out, taus[j])
                run = self.specs[i].run
                if out.state is complete and self.completion[i] is None:
                    self.completion[i] = stamp
                    if run.stop_on_complete:
                        keep[j] = False
                        continue
                if k >= prepared.max_updates:
                    keep[j] = False
                    continue
                commands.append(normalize(out.quaternion))
            if not keep.all():
                self._finish(np.flatnonzero(~keep), k)
                self._compact(keep)
                if not self.ids.size:
                    break
            self._command(np.array(commands).T)
            for _ in range(self.substeps):
                self._physics_step()
            self.time = self.steps * self.dt
            k += 1
        wall = _time.perf_counter() - wall0
        share = wall / len(self.specs)
        limits = self.final_limits
        return [self.records[i].result(spec, self.prepared[i], self.last_step[i],
                                       self.completion[i], share, limits[i])
                for i, spec in enumerate(self.specs)]

    def _finish(self, columns: np.ndarray, k: int) -> None:
        """Note the last step and the pitch-bound count of the vehicles at ``columns``."""
        for j in columns.tolist():
            i = int(self.ids[j])
            self.last_step[i] = k
            self.final_limits[i] = int(self.limits[j])

    def _compact(self, keep: np.ndarray) -> None:
        """Drop the columns of the vehicles whose missions are over."""
        for name in _ARRAYS:
            setattr(self, name, getattr(self, name)[keep])

    # ------------------------------------------------------------------ the autopilot

    def _command(self, q_desired: np.ndarray) -> None:
        """
        Take the new set-points (4, N) unit: ``Autopilot.set_reference`` per column.

        Also clips each set-point's pitch to ``max_pitch_command`` once (the command is
        held over the physics steps; the scalar autopilot clips it at each), per vehicle
        with the scalar autopilot's own ``_limit_pitch``.
        """
        dw, dx, dy, dz = q_desired
        same = (self.has_ref & (dw == self.ref_w) & (dx == self.ref_x)
                & (dy == self.ref_y) & (dz == self.ref_z))
        new = ~same
        take = new & ((self.ref_elapsed > 0.0) | ~self.has_ref)
        self.base_w = np.where(take, self.ref_w, self.base_w)
        self.base_x = np.where(take, self.ref_x, self.base_x)
        self.base_y = np.where(take, self.ref_y, self.base_y)
        self.base_z = np.where(take, self.ref_z, self.base_z)
        self.has_base = np.where(take, self.has_ref, self.has_base)
        self.ref_interval = np.where(take, self.ref_elapsed, self.ref_interval)
        self.ref_w = np.where(new, dw, self.ref_w)
        self.ref_x = np.where(new, dx, self.ref_x)
        self.ref_y = np.where(new, dy, self.ref_y)
        self.ref_z = np.where(new, dz, self.ref_z)
        self.has_ref = self.has_ref | new
        self.ref_elapsed = np.where(new, 0.0, self.ref_elapsed)
        h = self.ref_interval
        ok = (new & self.rate_ff & self.has_base & (h > 0.0) & (h <= self.max_interval))
        # omega_d = 2 vec(q_base* ⊗ q_d) / h, the short way round (MATH.md (7.21))
        bw, bx, by, bz = self.base_w, self.base_x, self.base_y, self.base_z
        h_safe = np.where(ok, h, 1.0)
        k = np.where(bw * dw + bx * dx + by * dy + bz * dz >= 0.0, 2.0 / h_safe, -2.0 / h_safe)
        q_rate = k * (bw * dy + bx * dz - by * dw - bz * dx)
        r_rate = k * (bw * dz - bx * dy + by * dx - bz * dw)
        ok &= q_rate * q_rate + r_rate * r_rate <= self.max_rate_sq
        self.q_ref = np.where(ok, q_rate, np.where(new, 0.0, self.q_ref))
        self.r_ref = np.where(ok, r_rate, np.where(new, 0.0, self.r_ref))
        # the pitch-command limit (trig-free: sin(theta_d) = 2 (w y - x z), zero roll)
        sd = 2.0 * (dw * dy - dx * dz)
        clipped = (sd > self.sin_max_pitch) | (sd < -self.sin_max_pitch)
        d = np.array(q_desired)
        for j in np.flatnonzero(clipped).tolist():
            ap = self.autopilots[int(self.ids[j])]
            d[:, j] = ap._limit_pitch(*d[:, j].tolist(), float(sd[j]))
        self.dw, self.dx, self.dy, self.dz = d
        self.clipped = clipped

    def _autopilot(self, u: np.ndarray, q: np.ndarray, r: np.ndarray
                   ) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return (thrust N, rudder rad, stern plane rad): ``Autopilot.update_fast``."""
        dt = self.dt
        # the set-points' rates, until they expire
        self.ref_elapsed = self.ref_elapsed + dt
        expired = (self.ref_elapsed > 2.0 * self.ref_interval) & (
            (self.q_ref != 0.0) | (self.r_ref != 0.0))
        if expired.any():
            self.q_ref = np.where(expired, 0.0, self.q_ref)
            self.r_ref = np.where(expired, 0.0, self.r_ref)
        q_ref = np.where(self.clipped, 0.0, self.q_ref)     # the clipped pitch holds
        qw, qx, qy, qz = self.qw, self.qx, self.qy, self.qz
        dw, dx, dy, dz = self.dw, self.dx, self.dy, self.dz
        # q_e = q* ⊗ q_d
        ew = qw * dw + qx * dx + qy * dy + qz * dz
        ey = qw * dy + qx * dz - qy * dw - qz * dx
        ez = qw * dz - qx * dy + qy * dx - qz * dw
        k = np.where(ew >= 0.0, 2.0, -2.0)
        e_pitch = k * ey
        au = abs(u)
        fast = au > self.u_min
        fin = np.where(fast, u * au, self.u_min * self.u_min)
        au = np.where(fast, au, self.u_min)
        m_cmd = (self.kp_pitch * e_pitch - self.kd_pitch * au * (q - q_ref)
                 + self.ki_pitch * self.pitch_integral + self.m_trim)
        sth = 2.0 * (qw * qy - qx * qz)
        cth2 = 1.0 - sth * sth
        cth = np.where(cth2 > 0.0, np.sqrt(np.maximum(cth2, 0.0)), 0.0)
        m_cmd = m_cmd + (self.bgz * sth + self.bgx * cth)
        b = self.m_fin * fin
        lim = abs(b) * self.fin_max
        high, low = m_cmd > lim, m_cmd < -lim
        integrate = np.where(high, e_pitch < 0.0, np.where(low, e_pitch > 0.0, True))
        self.pitch_integral = np.where(integrate, self.pitch_integral + e_pitch * dt,
                                       self.pitch_integral)
        m_cmd = np.where(high, lim, np.where(low, -lim, m_cmd))
        stern = m_cmd / b if self.m_fin != 0.0 else np.zeros_like(m_cmd)
        n_cmd = self.kp_yaw * k * ez - self.kd_yaw * au * (r - self.r_ref)
        b = self.n_fin * fin
        lim = abs(b) * self.fin_max
        n_cmd = np.where(n_cmd > lim, lim, np.where(n_cmd < -lim, -lim, n_cmd))
        rudder = n_cmd / b if self.n_fin != 0.0 else np.zeros_like(n_cmd)
        err = self.u_d - u
        thrust = self.thrust_ff + self.kp_surge * err + self.ki_surge * self.surge_integral
        high, low = thrust > self.t_max, thrust < self.t_min
        integrate = np.where(high, err < 0.0, np.where(low, err > 0.0, True))
        self.surge_integral = np.where(integrate, self.surge_integral + err * dt,
                                       self.surge_integral)
        thrust = np.where(high, self.t_max, np.where(low, self.t_min, thrust))
        return thrust, rudder, stern

    # ------------------------------------------------------------------ the physics

    def _physics_step(self) -> None:
        """One physics step of every vehicle: autopilot, actuators, RK4 (MATH.md §7)."""
        p = self.params
        h = self.dt
        if any(self.schedules):
            t = self.steps * h          # held over the step (MATH.md §7.8)
            for j, i in enumerate(self.ids.tolist()):
                schedule = self.schedules[i]
                if schedule is not None:
                    self.cn[j], self.ce[j], self.cd[j] = schedule.at(t)
        x3, x4, x5, x6, x7, x8, x9 = (self.x3, self.x4, self.x5, self.x6, self.x7,
                                      self.x8, self.x9)
        Tc, rc, dc = self._autopilot(x5, x8, x9)
        # the plant's actuators (vehicle._stepper): clip, thrust lag, fin rate limit
        f_max = p.max_fin_angle
        Tc = np.minimum(np.maximum(Tc, -p.max_reverse_thrust), p.max_thrust)
        rc = np.minimum(np.maximum(rc, -f_max), f_max)
        dc = np.minimum(np.maximum(dc, -f_max), f_max)
        tau = p.thrust_time_constant
        if tau > 0.0:
            e = self.thrust - Tc
            T0, Tm, T1 = self.thrust, Tc + e * math.exp(-0.5 * h / tau), Tc + e * math.exp(
                -h / tau)
        else:
            T0 = Tm = T1 = Tc
        if math.isinf(p.fin_rate):
            r0 = rm = r1 = rc
            d0 = dm = d1 = dc
        else:
            lim = p.fin_rate * h
            r0, d0 = self.rudder, self.stern
            e = np.minimum(np.maximum(rc - r0, -lim), lim)
            r1, rm = r0 + e, r0 + 0.5 * e
            e = np.minimum(np.maximum(dc - d0, -lim), lim)
            d1, dm = d0 + e, d0 + 0.5 * e
        cn, ce, cd = self.cn, self.ce, self.cd
        f = self.derivative
        h2 = 0.5 * h
        a = f(x3, x4, x5, x6, x7, x8, x9, T0, r0, d0, cn, ce, cd)
        b = f(x3 + h2 * a[3], x4 + h2 * a[4], x5 + h2 * a[5], x6 + h2 * a[6],
              x7 + h2 * a[7], x8 + h2 * a[8], x9 + h2 * a[9], Tm, rm, dm, cn, ce, cd)
        c = f(x3 + h2 * b[3], x4 + h2 * b[4], x5 + h2 * b[5], x6 + h2 * b[6],
              x7 + h2 * b[7], x8 + h2 * b[8], x9 + h2 * b[9], Tm, rm, dm, cn, ce, cd)
        d = f(x3 + h * c[3], x4 + h * c[4], x5 + h * c[5], x6 + h * c[6],
              x7 + h * c[7], x8 + h * c[8], x9 + h * c[9], T1, r1, d1, cn, ce, cd)
        h6 = h / 6.0
        x = [getattr(self, f'x{i}') + h6 * (a[i] + 2.0 * (b[i] + c[i]) + d[i])
             for i in range(vehicle.STATE_SIZE)]
        th, psi, q = x[3], x[4], x[8]
        max_pitch = p.max_pitch
        high, low = th > max_pitch, th < -max_pitch
        x[3] = np.where(high, max_pitch, np.where(low, -max_pitch, th))
        x[8] = np.where((high & (q > 0.0)) | (low & (q < 0.0)), 0.0, q)
        self.limits = self.limits + (high | low)
        x[4] = np.where(psi > math.pi, psi - 2.0 * math.pi,
                        np.where(psi <= -math.pi, psi + 2.0 * math.pi, psi))
        (self.x0, self.x1, self.x2, self.x3, self.x4, self.x5, self.x6, self.x7, self.x8,
         self.x9) = x
        self.thrust, self.rudder, self.stern = T1, r1, d1
        # attitude q_z(psi) ⊗ q_y(theta), w >= 0 (quaternion.from_yaw_pitch)
        half_psi, half_theta = 0.5 * x[4], 0.5 * x[3]
        cp, sp = np.cos(half_psi), np.sin(half_psi)
        ct, st = np.cos(half_theta), np.sin(half_theta)
        w = cp * ct
        sign = np.where(w < 0.0, -1.0, 1.0)
        self.qw, self.qx, self.qy, self.qz = (sign * w, sign * (-sp * st), sign * (cp * st),
                                              sign * (sp * ct))
        self.steps += 1


def _fly_group(specs: List[MissionSpec]) -> List[MissionResult]:
    """Fly one group (module level: a process pool pickles it by name)."""
    return _Fleet(specs).fly()


def run_fleet(specs: Sequence[MissionSpec], workers: Optional[int] = None
              ) -> List[MissionResult]:
    """
    Fly ``specs`` as vectorised fleets; return their results in order (module doc).

    One fleet per (plant, physics rate, guidance rate); ``workers`` (default 1) > 1
    splits each group over that many processes. Raises ``ValueError`` for an entry that
    is not a :class:`MissionSpec` or an invalid ``workers``.
    """
    specs = list(specs)
    for i, spec in enumerate(specs):
        if not isinstance(spec, MissionSpec):
            raise ValueError(f'specs[{i}] must be a MissionSpec, got {type(spec).__name__}')
    if workers is None:
        workers = 1
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f'workers must be a whole number >= 1, got {workers!r}')
    groups: Dict[Tuple, List[int]] = {}
    for i, spec in enumerate(specs):
        groups.setdefault(_group_key(spec), []).append(i)
    # each group split into at most ``workers`` contiguous shares
    shares = []
    for members in groups.values():
        size = -(-len(members) // workers)
        shares += [members[lo:lo + size] for lo in range(0, len(members), size)]
    results: List[Optional[MissionResult]] = [None] * len(specs)
    if workers == 1 or len(shares) == 1:
        flown = [_fly_group([specs[i] for i in share]) for share in shares]
    else:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            flown = list(pool.map(_fly_group, [[specs[i] for i in share]
                                               for share in shares]))
    for share, group_results in zip(shares, flown):
        for i, result in zip(share, group_results):
            results[i] = result
    return results
