"""
A vectorised fleet: many closed-loop missions in one numpy RK4 (MATH.md §7).

:func:`run_fleet` is ``run_missions(specs, backend='vectorized')``. It flies the same
missions as :func:`quatlos_ros.sim.missions.run_mission` and returns the same
:class:`~quatlos_ros.sim.missions.MissionResult` for each, but the vehicles of a group
advance together: the autopilot (:class:`quatlos_ros.sim.autopilot.Autopilot`), the
actuators (clip, thrust lag, fin rate limit) and the RK4 of the 5-DOF model
(:class:`quatlos_ros.sim.vehicle.BatchModel`) are numpy expressions over the fleet axis.
The results equal the serial ones to rounding: the model's force sums are one matrix
product here, and ``np.sin`` may differ from ``math.sin`` in the last bit.

Groups: one integration per (plant parameters, physics rate, guidance rate). Within a
group everything else may differ per vehicle: autopilot gains, current (constant or
scheduled), initial state, surge set-point, duration, stop rule, velocity feedback and
every guidance setting. Missions of different lengths finish independently: a vehicle
whose mission is over (complete with ``stop_on_complete``, or at its ``max_duration``)
leaves the arrays and is no longer integrated.

Guidance, at the guidance rate, in one of two ways per vehicle:

- vectorised (:func:`vectorised_guidance` says which): plain LOS (``law='los'``) in the
  coupled mode and the quaternion representation, constant lookaheads, no fillets
  (``turn_radius`` 0, not the default), no command filter, ground or no velocity
  feedback. The path manager's switching rule and progress run over the fleet on each
  path's own
  :attr:`quatlos_ros.guidance.path.PathManager.segment_table`, the law is
  :func:`quatlos_ros.guidance.batch.coupled_batch` with a lookahead per row, once per
  distinct set of the other law settings (compensations, min_speed, feedback);
- per vehicle, everything else (ILOS / ALOS and their estimators, fillets, the
  time-varying lookahead, the command filter, the other modes and the Euler
  representation, water-relative velocity feedback): the vehicle's own
  :class:`quatlos_ros.guidance.Guidance`, called exactly as the serial runner calls it.
  It is about an eighth of a serial mission's time (cProfile), so these vehicles still
  gain the vectorised physics.

A current schedule is evaluated per vehicle at each physics step (only for the vehicles
that have one). Nothing falls back to a serial flight.

Every ``MissionResult`` field is produced from the same per-sample signals as the
serial runner's, except ``wall_time``: a group's wall-clock time is shared evenly by its
vehicles (so ``real_time_factor`` is per vehicle of the fleet).
"""

import math
import time as _time
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from quatlos_ros.guidance import quaternion
from quatlos_ros.guidance.batch import coupled_batch
from quatlos_ros.guidance.estimators import DriftEstimate
from quatlos_ros.guidance.geometry import segment_angles
from quatlos_ros.guidance.path import PathManager, PathState
from quatlos_ros.sim import vehicle
from quatlos_ros.sim.autopilot import Autopilot
from quatlos_ros.sim.config import MissionSpec
from quatlos_ros.sim.current import CurrentSchedule
from quatlos_ros.sim.missions import _prepare, _Record, _velocity_feedback, MissionResult
from quatlos_ros.sim.simulator import checked_initial_state

#: The per-vehicle (column) arrays of a :class:`_Fleet`, compacted when vehicles finish.
_COLUMNS = (
    # the command: pitch-limited set-point as given to the attitude error, and surge
    'clipped', 'thrust_ff', 'u_d',
    # autopilot state: integrators and the set-point rate estimate (MATH.md §7.12)
    'pitch_integral', 'surge_integral', 'has_ref', 'has_base', 'ref_interval',
    'ref_elapsed', 'q_ref', 'r_ref', 'q_ref_used', 'limits',
    # autopilot constants per vehicle (its gains on the group's plant)
    'kp_pitch', 'kd_pitch', 'ki_pitch', 'm_trim', 'bgz', 'bgx', 'kp_yaw', 'kd_yaw',
    'u_min', 'u_min_sq', 'kp_surge', 'ki_surge', 't_max', 't_min', 'sin_max_pitch',
    'rate_ff', 'max_rate_sq', 'max_interval',
    # vectorised guidance: tier, path state and the law's settings group
    'vector', 'segment', 'last', 'complete', 'completed', 'radius', 'length', 'rest', 'x1', 'stop',
    'lookahead_h', 'lookahead_v',
    'law_group', 'max_updates', 'stop_on_complete',
    # which vehicle each column is
    'ids')
#: The (rows, N) arrays: state, attitude, actuators, current, set-point and the one before
#: it, segment start, end and unit direction. (What _command derives from the set-points,
#: the attitude-error rows among it, is written after each compaction: not compacted.)
_BLOCKS = ('s', 'att', 'act', 'current', 'ref', 'base', 'wp_a', 'wp_b', 'wp_u')
_BOOL = frozenset(('clipped', 'has_ref', 'has_base', 'rate_ff', 'vector', 'complete',
                   'completed', 'stop', 'stop_on_complete'))
_INT = frozenset(('limits', 'segment', 'last', 'law_group', 'max_updates', 'ids'))


def vectorised_guidance(spec: MissionSpec) -> bool:
    """Return True if the fleet evaluates ``spec``'s guidance vectorised (module doc)."""
    g = spec.guidance
    return (g.mode == 'coupled' and g.representation == 'quaternion' and g.law == 'los'
            and g.command_filter_bandwidth == 0.0 and g.turn_radius == 0.0
            and g.lookahead_horizontal_decay == 0.0 and g.lookahead_vertical_decay == 0.0
            and spec.run.velocity_feedback in ('ground', 'none'))


def _law_settings(spec: MissionSpec) -> Tuple:
    """Return what one ``coupled_batch`` call must share (the lookaheads are per row)."""
    g = spec.guidance
    return (g.min_speed, g.compensate_sideslip, g.compensate_angle_of_attack,
            spec.run.velocity_feedback == 'ground')


class _ScheduledCurrent:
    """``sim.current`` for :func:`_velocity_feedback`: a schedule at the fleet's time."""

    __slots__ = ('schedule', 'fleet')

    def __init__(self, schedule: CurrentSchedule, fleet: '_Fleet') -> None:
        self.schedule = schedule
        self.fleet = fleet

    @property
    def current(self) -> Tuple[float, float, float]:
        """Return the current of the schedule at the fleet's present time, NED m/s."""
        return self.schedule.at(self.fleet.time)


class _Fleet:
    """The vehicles of one group, integrated together (one column per vehicle)."""

    def __init__(self, specs: List[MissionSpec]) -> None:
        first = specs[0]
        p = first.vehicle.params
        self.specs = specs
        self.params = p
        self.model = vehicle.BatchModel(p)
        self.dt = 1.0 / first.vehicle.physics_rate
        self.substeps = first.substeps
        self.dt_g = 1.0 / first.run.guidance_rate
        self.steps = 0                      # physics steps so far
        self.time = 0.0                     # s, = steps * dt as the simulator has it
        h = self.dt
        tau = p.thrust_time_constant
        self.lag = (math.exp(-0.5 * h / tau), math.exp(-h / tau)) if tau > 0.0 else None
        self.fin_step = None if math.isinf(p.fin_rate) else p.fin_rate * h
        self.act_low = np.array([[-p.max_reverse_thrust], [-p.max_fin_angle],
                                 [-p.max_fin_angle]])
        self.act_high = -self.act_low
        self.act_high[0, 0] = p.max_thrust
        self.fin_gain = np.array([[p.M_uuds], [p.N_uudr]])  # moment per u|u| rad (pitch, yaw)
        self.fin_less = not self.fin_gain.all()     # a plant without a fin: no fin command
        columns: Dict[str, list] = {name: [] for name in _COLUMNS}
        blocks: Dict[str, list] = {name: [] for name in ('s', 'att', 'act', 'current')}
        self.autopilots, self.schedules, self.prepared, self.records = [], [], [], []
        self.sensed = []
        self.tables: Dict[int, np.ndarray] = {}     # segment tables of the vectorised tier
        law_groups: Dict[Tuple, int] = {}
        for i, spec in enumerate(specs):
            setup, run = spec.vehicle, spec.run
            s0 = checked_initial_state(spec.initial_state, p)
            s0 = s0[:4] + (vehicle.wrap_angle(s0[4]),) + s0[5:]
            blocks['s'].append(s0)
            blocks['att'].append(vehicle.attitude_quaternion(s0))
            blocks['act'].append(tuple(vehicle.trim_actuators(p, s0)))
            blocks['current'].append(setup.current_ned)
            ap = Autopilot(setup.gains, p)
            self.autopilots.append(ap)
            g, derived = setup.gains, ap.constants
            u_d = run.surge_speed
            prepared = _prepare(spec, s0[:3])
            self.prepared.append(prepared)
            self.records.append(_Record())
            vector = vectorised_guidance(spec)
            path = {}       # a per-vehicle column's path columns are never read
            if vector:
                cfg = spec.guidance
                # the segment table and the start segment only (the end behaviour is ours)
                manager = PathManager(cfg.acceptance_radius)
                manager.set_path(spec.waypoints, s0[:3],
                                 start_from_current_position=cfg.start_from_current_position,
                                 select_by_projection=cfg.select_segment_by_projection)
                table = self.tables[i] = manager.segment_table
                path = {'segment': manager.segment, 'last': len(table) - 1,
                        'radius': cfg.acceptance_radius}
            constants = {
                'kp_pitch': g.kp_pitch, 'kd_pitch': derived.kd_pitch, 'ki_pitch': g.ki_pitch,
                'm_trim': derived.trim_moment, 'bgz': derived.restoring_z,
                'bgx': derived.restoring_x, 'kp_yaw': g.kp_yaw, 'kd_yaw': derived.kd_yaw,
                'u_min': derived.min_schedule_speed,
                'u_min_sq': derived.min_schedule_speed * derived.min_schedule_speed,
                'kp_surge': g.kp_surge, 'ki_surge': g.ki_surge, 't_max': derived.max_thrust,
                't_min': derived.min_thrust, 'sin_max_pitch': derived.sin_max_pitch,
                'rate_ff': g.rate_feedforward, 'max_rate_sq': g.max_reference_rate ** 2,
                'max_interval': g.max_reference_interval,
                'thrust_ff': ap.thrust_feedforward(u_d), 'u_d': u_d,
                'vector': vector, 'stop': spec.guidance.end_behavior == 'stop',
                'lookahead_h': spec.guidance.lookahead_horizontal,
                'lookahead_v': spec.guidance.lookahead_vertical,
                'law_group': law_groups.setdefault(_law_settings(spec), len(law_groups)),
                'max_updates': prepared.max_updates,
                'stop_on_complete': run.stop_on_complete, 'ids': i, **path}
            for name in _COLUMNS:
                columns[name].append(constants.get(name, 0.0))
            schedule = None
            if setup.current_schedule is not None:
                schedule = CurrentSchedule(setup.current_ned, setup.current_schedule)
            self.schedules.append(schedule)
            self.sensed.append(_velocity_feedback(
                run.velocity_feedback, setup.current_ned,
                None if schedule is None else _ScheduledCurrent(schedule, self)))
        self.law_settings = {group: settings for settings, group in law_groups.items()}
        for name in _COLUMNS:
            kind = bool if name in _BOOL else int if name in _INT else float
            setattr(self, name, np.array(columns[name], dtype=kind))
        for name in blocks:
            setattr(self, name, np.array(blocks[name], dtype=float).T.copy())
        n = len(specs)
        # set-points (none yet: has_ref) and segments (_load_segment, vectorised columns)
        self.ref, self.base = np.zeros((4, n)), np.zeros((4, n))
        self.wp_a, self.wp_b, self.wp_u = np.zeros((3, n)), np.zeros((3, n)), np.zeros((3, n))
        for c in np.flatnonzero(self.vector).tolist():
            self._load_segment(c)
        self.restoring = any(ap.constants.restoring for ap in self.autopilots)
        self.scheduled = any(s is not None for s in self.schedules)
        self.still_water = not self.scheduled and not self.current.any()
        self.completion: List[Optional[float]] = [None] * len(specs)
        # per vehicle as it finishes: its last guidance step and its pitch-limit count
        self.last_step: Dict[int, int] = {}
        self.final_limits: Dict[int, int] = {}
        self.samples: List[Tuple[np.ndarray, ...]] = []     # (ids, s, att, act) per step
        self.guided: List[Tuple[np.ndarray, ...]] = []      # the vectorised guidance's
        self._partition()

    def _partition(self) -> None:
        """
        Index the columns by guidance tier and law settings (after a compaction).

        A selection of every column is a slice (views, not copies: the common case).
        """
        self.scalar_columns = np.flatnonzero(~self.vector)
        self.vector_columns = np.flatnonzero(self.vector)
        self.vector_count = self.vector_columns.size
        self.vector_select = (slice(None) if self.vector_count == self.ids.size
                              else self.vector_columns)
        groups = self.law_group[self.vector_columns]
        values = np.unique(groups).tolist()
        self.law_columns = [(self.law_settings[g], slice(None) if len(values) == 1
                             else np.flatnonzero(groups == g)) for g in values]

    def _load_segment(self, c: int) -> None:
        """Take column ``c``'s active segment from its table (PathManager.update's row)."""
        row = self.tables[int(self.ids[c])][self.segment[c]]
        self.wp_a[:, c], self.wp_b[:, c], self.wp_u[:, c] = row[0:3], row[3:6], row[6:9]
        self.length[c], self.rest[c], self.x1[c] = row[9], row[13], row[16]

    # ------------------------------------------------------------------ the loop

    def fly(self) -> List[MissionResult]:
        """Fly every mission of the group to its end; return the results in order."""
        wall0 = _time.perf_counter()
        k = 0
        while self.ids.size:
            stamp = k * self.dt_g
            self.samples.append((self.ids, self.s.copy(), self.att.copy(), self.act.copy()))
            commands = np.empty((4, self.ids.size))
            finished = np.zeros(self.ids.size, dtype=bool)
            if self.scalar_columns.size:
                self._scalar_guidance(k, stamp, commands, finished)
            if self.vector_count:
                self._vector_guidance(k, stamp, commands, finished)
            if finished.any():
                for j in np.flatnonzero(finished).tolist():
                    i = int(self.ids[j])
                    self.last_step[i] = k
                    self.final_limits[i] = int(self.limits[j])
                keep = ~finished
                for name in _COLUMNS:
                    setattr(self, name, getattr(self, name)[keep])
                for name in _BLOCKS:
                    setattr(self, name, getattr(self, name)[:, keep])
                commands = commands[:, keep]
                self._partition()
                if not self.ids.size:
                    break
            self._command(commands)
            for _ in range(self.substeps):
                self._physics_step()
            self.time = self.steps * self.dt
            k += 1
        wall = _time.perf_counter() - wall0
        return self._results(wall)

    def _scalar_guidance(self, k: int, stamp: float, commands: np.ndarray,
                         finished: np.ndarray) -> None:
        """Step the per-vehicle guidance objects (the serial runner's calls)."""
        cols = self.scalar_columns
        states = self.s[:, cols].T.tolist()
        attitudes = self.att[:, cols].T.tolist()
        complete = PathState.COMPLETE
        normalize = quaternion.normalize
        for j, i, s, att in zip(cols.tolist(), self.ids[cols].tolist(), states, attitudes):
            att = tuple(att)
            prepared = self.prepared[i]
            out = prepared.guidance.step(tuple(s[:3]), self.sensed[i](tuple(s[5:8]), att),
                                         att, stamp)
            self.records[i].add((), (), out, ())
            if out.state is complete and self.completion[i] is None:
                self.completion[i] = stamp
                if self.specs[i].run.stop_on_complete:
                    finished[j] = True
                    continue
            if k >= prepared.max_updates:
                finished[j] = True
                continue
            commands[:, j] = normalize(out.quaternion)

    def _vector_guidance(self, k: int, stamp: float, commands: np.ndarray,
                         finished: np.ndarray) -> None:
        """Path manager and plain LOS over the vectorised columns (MATH.md §3.3, §5, §6)."""
        cols = self.vector_select
        index = self.vector_columns
        p = self.s[0:3, cols]
        a = self.wp_a[:, cols]
        u = self.wp_u[:, cols]
        following = ~self.complete[cols]
        # The switching rule x_e >= l - R (PathManager.update), as often as it holds.
        while True:
            along = (p[0] - a[0]) * u[0] + (p[1] - a[1]) * u[1] + (p[2] - a[2]) * u[2]
            hit = following & (along >= self.length[cols] - self.radius[cols])
            if not hit.any():
                break
            for j in np.flatnonzero(hit).tolist():
                c = index[j]
                if self.segment[c] == self.last[c]:
                    self.complete[c] = True
                    following[j] = False
                    continue
                self.segment[c] += 1
                self._load_segment(c)
                a[:, j], u[:, j] = self.wp_a[:, c], self.wp_u[:, c]
        complete = ~following
        to_go = np.where(complete, 0.0, np.maximum(self.x1[cols] - along, 0.0)
                         + self.rest[cols])
        wp_b = self.wp_b[:, cols]
        segment = self.segment[cols]
        ids = self.ids[cols]
        n = self.vector_count
        q, los = np.empty((4, n)), np.empty((3, n))
        x_e, y_e, z_e = np.empty(n), np.empty(n), np.empty(n)
        positions, attitudes = p.T, self.att[:, cols].T
        velocities = self.s[5:8, cols].T
        d_h, d_v = self.lookahead_h[cols], self.lookahead_v[cols]
        for (min_speed, sideslip, attack, ground), rows in self.law_columns:
            cmd = coupled_batch(positions[rows], a.T[rows], wp_b.T[rows], d_h[rows], d_v[rows],
                                velocities[rows] if ground else None, attitudes[rows],
                                min_speed=min_speed, compensate_sideslip=sideslip,
                                compensate_angle_of_attack=attack)
            q[:, rows] = cmd.quaternion.T
            x_e[rows], y_e[rows], z_e[rows] = (cmd.along_track_error, cmd.cross_track_error,
                                               cmd.vertical_track_error)
            los[:, rows] = cmd.los_point.T
        hold = complete & self.stop[cols]
        for j in np.flatnonzero(hold).tolist():
            # end behaviour 'stop': level on the last segment's azimuth (MATH.md §6)
            c_h, s_h, _, _ = segment_angles(a[:, j], wp_b[:, j], tuple(attitudes[j]))
            q[:, j] = quaternion.from_cos_sin(c_h, s_h, 1.0, 0.0)
        self.guided.append((ids, q, x_e, y_e, z_e, los, segment.copy(), to_go))
        newly = complete & ~self.completed[cols]
        if newly.any():
            self.completed[index[newly]] = True
            for i in ids[newly].tolist():
                self.completion[i] = stamp
        done = (newly & self.stop_on_complete[cols]) | (k >= self.max_updates[cols])
        finished[cols] = done
        w, x, y, z = q
        n = np.sqrt(w * w + x * x + y * y + z * z)
        commands[:, cols] = q / n

    # ------------------------------------------------------------------ the autopilot

    def _command(self, q_desired: np.ndarray) -> None:
        """
        Take the new set-points (4, N), unit: ``Autopilot.set_reference`` per column.

        Also clips each set-point's pitch to ``max_pitch_command`` once (the command is
        held over the physics steps; the scalar autopilot clips it at each), per vehicle
        with the scalar autopilot's own ``clip_pitch``, and lays out the rows of the
        attitude error ``q* ⊗ q_d`` (w, y, z) for :meth:`_autopilot`.
        """
        ref, base = self.ref, self.base
        new = ~(self.has_ref & np.all(q_desired == ref, axis=0))
        take = new & ((self.ref_elapsed > 0.0) | ~self.has_ref)
        base[:, take] = ref[:, take]
        self.has_base = np.where(take, self.has_ref, self.has_base)
        self.ref_interval = np.where(take, self.ref_elapsed, self.ref_interval)
        ref[:, new] = q_desired[:, new]
        self.has_ref = self.has_ref | new
        self.ref_elapsed = np.where(new, 0.0, self.ref_elapsed)
        h = self.ref_interval
        # (a base is taken only after a physics step: with has_base, h > 0)
        ok = new & self.rate_ff & self.has_base & (h <= self.max_interval)
        # omega_d = 2 vec(q_base* ⊗ q_d) / h, the short way round (MATH.md (7.21))
        bw, bx, by, bz = base
        dw, dx, dy, dz = q_desired
        h_safe = np.where(ok, h, 1.0)
        k = np.where(bw * dw + bx * dx + by * dy + bz * dz >= 0.0, 2.0 / h_safe,
                     -2.0 / h_safe)
        q_rate = k * (bw * dy + bx * dz - by * dw - bz * dx)
        r_rate = k * (bw * dz - bx * dy + by * dx - bz * dw)
        ok &= q_rate * q_rate + r_rate * r_rate <= self.max_rate_sq
        self.q_ref = np.where(ok, q_rate, np.where(new, 0.0, self.q_ref))
        self.r_ref = np.where(ok, r_rate, np.where(new, 0.0, self.r_ref))
        # the pitch-command limit (trig-free: sin(theta_d) = 2 (w y - x z), zero roll)
        sd = 2.0 * (dw * dy - dx * dz)
        clipped = (sd > self.sin_max_pitch) | (sd < -self.sin_max_pitch)
        d = q_desired.copy()
        for j in np.flatnonzero(clipped).tolist():
            d[:, j] = self.autopilots[int(self.ids[j])].clip_pitch(d[:, j].tolist())
        self.clipped = clipped
        self.q_ref_used = np.where(clipped, 0.0, self.q_ref)   # the clipped pitch holds
        dw, dx, dy, dz = d
        # e_w = q . d, e_y = q . (d_y, d_z, -d_w, -d_x), e_z = q . (d_z, -d_y, d_x, -d_w)
        self.error_rows = np.array(((dw, dx, dy, dz), (dy, dz, -dw, -dx), (dz, -dy, dx, -dw)))
        self.two_interval = 2.0 * self.ref_interval

    def _autopilot(self) -> np.ndarray:
        """Return the commands (3, N), thrust N, rudder, stern plane rad (``update_fast``)."""
        dt = self.dt
        u, q, r = self.s[5], self.s[8], self.s[9]
        # the set-points' rates, until they expire (two intervals after their set-point)
        self.ref_elapsed = self.ref_elapsed + dt
        expired = self.ref_elapsed > self.two_interval
        if expired.any():
            self.q_ref = np.where(expired, 0.0, self.q_ref)
            self.r_ref = np.where(expired, 0.0, self.r_ref)
            self.q_ref_used = np.where(self.clipped, 0.0, self.q_ref)
        att = self.att
        e_w, e_y, e_z = (self.error_rows * att).sum(axis=1)
        k = np.where(e_w >= 0.0, 2.0, -2.0)
        e_pitch = k * e_y
        # fin effectiveness u|u| and rate-gain speed (held at min_schedule_speed and below)
        au = abs(u)
        fin = np.where(au > self.u_min, u * au, self.u_min_sq)
        au = np.maximum(au, self.u_min)
        moments = np.empty((2, u.size))
        m_cmd = (self.kp_pitch * e_pitch - self.kd_pitch * au * (q - self.q_ref_used)
                 + self.ki_pitch * self.pitch_integral + self.m_trim)
        if self.restoring:
            qw, qx, qy, qz = att
            sth = 2.0 * (qw * qy - qx * qz)
            cth = np.sqrt(np.maximum(1.0 - sth * sth, 0.0))
            m_cmd += self.bgz * sth + self.bgx * cth
        moments[0] = m_cmd
        moments[1] = self.kp_yaw * k * e_z - self.kd_yaw * au * (r - self.r_ref)
        b = self.fin_gain * fin
        lim = abs(b) * self.params.max_fin_angle
        # pitch integral: conditional integration, not into a stop it pushes against
        m_high, m_low = m_cmd > lim[0], m_cmd < -lim[0]
        hold = (m_high & (e_pitch >= 0.0)) | (m_low & (e_pitch <= 0.0))
        self.pitch_integral = np.where(hold, self.pitch_integral,
                                       self.pitch_integral + e_pitch * dt)
        np.minimum(np.maximum(moments, -lim, out=moments), lim, out=moments)
        out = np.empty((3, u.size))
        if self.fin_less:
            with np.errstate(invalid='ignore'):     # 0 / 0 only: clipped to a 0 limit
                fins = np.where(b != 0.0, moments / b, 0.0)
        else:
            fins = moments / b
        out[1], out[2] = fins[1], fins[0]
        err = self.u_d - u
        thrust = self.thrust_ff + self.kp_surge * err + self.ki_surge * self.surge_integral
        t_high, t_low = thrust > self.t_max, thrust < self.t_min
        hold = (t_high & (err >= 0.0)) | (t_low & (err <= 0.0))
        self.surge_integral = np.where(hold, self.surge_integral,
                                       self.surge_integral + err * dt)
        out[0] = np.minimum(np.maximum(thrust, self.t_min), self.t_max)
        return out

    # ------------------------------------------------------------------ the physics

    def _physics_step(self) -> None:
        """One physics step of every vehicle: autopilot, actuators, RK4 (MATH.md §7)."""
        p = self.params
        h = self.dt
        if self.scheduled:
            t = self.steps * h          # held over the step (MATH.md §7.8)
            for j, i in enumerate(self.ids.tolist()):
                schedule = self.schedules[i]
                if schedule is not None:
                    self.current[:, j] = schedule.at(t)
        # the plant's actuators (vehicle._stepper): clip, thrust lag, fin rate limit
        command = np.minimum(np.maximum(self._autopilot(), self.act_low), self.act_high)
        a0 = self.act
        if self.lag is None:
            a0 = a0.copy()
            a0[0] = command[0]
            a_mid, a1 = a0.copy(), a0.copy()
        else:
            a_mid, a1 = np.empty_like(a0), np.empty_like(a0)
            e = a0[0] - command[0]
            a_mid[0] = command[0] + e * self.lag[0]
            a1[0] = command[0] + e * self.lag[1]
        if self.fin_step is None:
            a0[1:] = a_mid[1:] = a1[1:] = command[1:]
        else:
            e = np.minimum(np.maximum(command[1:] - a0[1:], -self.fin_step), self.fin_step)
            a1[1:] = a0[1:] + e
            a_mid[1:] = a0[1:] + 0.5 * e
        s = self.model.rk4_step(self.s, a0, a_mid, a1,
                                None if self.still_water else self.current, h)
        th, q = s[3], s[8]
        max_pitch = p.max_pitch
        high, low = th > max_pitch, th < -max_pitch
        limited = high | low
        if limited.any():
            s[3] = np.minimum(np.maximum(th, -max_pitch), max_pitch)
            s[8] = np.where((high & (q > 0.0)) | (low & (q < 0.0)), 0.0, q)
            self.limits = self.limits + limited
        psi = s[4]
        if (abs(psi) >= math.pi).any():
            s[4] = np.where(psi > math.pi, psi - 2.0 * math.pi,
                            np.where(psi <= -math.pi, psi + 2.0 * math.pi, psi))
        self.s = s
        self.act = a1
        # attitude q_z(psi) ⊗ q_y(theta) (quaternion.from_yaw_pitch); w = cp ct > 0 as it
        # is: psi in (-pi, pi] and |theta| < pi/2 (the plant's bound) halve to cosines > 0
        half = 0.5 * s[3:5]
        (ct, cp), (st, sp) = np.cos(half), np.sin(half)
        self.att = np.array((cp * ct, -sp * st, cp * st, sp * ct))
        self.steps += 1

    # ------------------------------------------------------------------ the results

    def _results(self, wall: float) -> List[MissionResult]:
        """Split the fleet's samples by vehicle and build each ``MissionResult``."""
        n = len(self.specs)

        def by_vehicle(samples: List[Tuple[np.ndarray, ...]]) -> List[List[np.ndarray]]:
            """Return, per field after the ids, each vehicle's rows in time order."""
            if not samples:
                return []
            ids = np.concatenate([sample[0] for sample in samples])
            order = np.argsort(ids, kind='stable')
            bounds = np.searchsorted(ids[order], np.arange(n + 1))
            fields = []
            for f in range(1, len(samples[0])):
                rows = np.concatenate([np.asarray(sample[f]).T for sample in samples])[order]
                fields.append([rows[bounds[i]:bounds[i + 1]] for i in range(n)])
            return fields
        states, attitudes, taus = by_vehicle(self.samples)
        guided = by_vehicle(self.guided)
        share = wall / n
        results = []
        for i, spec in enumerate(self.specs):
            # rows per sample: _Record.result reshapes them; its scalars are read flat
            record = self.records[i]
            record.states, record.attitudes, record.taus = states[i], attitudes[i], taus[i]
            if guided and len(guided[0][i]):
                q, x_e, y_e, z_e, los, segment, to_go = (field[i] for field in guided)
                record.desired, record.los_points = q, los
                record.estimates = np.tile(DriftEstimate(), len(q))
                record.scalars = np.column_stack((y_e, z_e, x_e, segment, to_go)).ravel()
            results.append(record.result(spec, self.prepared[i], self.last_step[i],
                                         self.completion[i], share, self.final_limits[i]))
        return results


def run_fleet(specs: Sequence[MissionSpec]) -> List[MissionResult]:
    """
    Fly ``specs`` as vectorised fleets; return their results in order (module doc).

    One fleet per (plant, physics rate, guidance rate). Raises ``ValueError`` for an
    entry that is not a :class:`MissionSpec`.
    """
    specs = list(specs)
    for i, spec in enumerate(specs):
        if not isinstance(spec, MissionSpec):
            raise ValueError(f'specs[{i}] must be a MissionSpec, got {type(spec).__name__}')
    groups: Dict[Tuple, List[int]] = {}
    for i, spec in enumerate(specs):
        key = (spec.vehicle.params, spec.vehicle.physics_rate, spec.run.guidance_rate)
        groups.setdefault(key, []).append(i)
    results: List[Optional[MissionResult]] = [None] * len(specs)
    for members in groups.values():
        for i, result in zip(members, _Fleet([specs[i] for i in members]).fly()):
            results[i] = result
    return results
