"""
ROS-free closed-loop missions: guidance + autopilot + 5-DOF REMUS 100 (MATH.md §7).

- :func:`run_mission`: one closed-loop mission, path manager + LOS law
  (:class:`quatlos_ros.guidance.Guidance`) at ``guidance_rate``, autopilot + physics at
  ``physics_rate`` (:class:`quatlos_ros.sim.simulator.AUVSimulator`); returns a
  :class:`MissionResult` with every signal as numpy arrays and the track-error metrics.
- :func:`run_missions`: many :class:`quatlos_ros.sim.config.MissionSpec` in one call,
  serially, in a process pool or on any ``concurrent.futures.Executor``.

The settings are the ROS parameters' (:mod:`quatlos_ros.sim.config`)::

    from quatlos_ros.guidance import GuidanceConfig
    from quatlos_ros.sim import RunSettings, VehicleSetup, run_mission
    result = run_mission([[0, 0, 0], [100, 0, 10], [100, 100, 10]],
                         guidance=GuidanceConfig(lookahead_horizontal=6.0),
                         vehicle=VehicleSetup(current_ned=(0.0, 0.3, 0.0)),
                         run=RunSettings(surge_speed=1.2))
    result.completed, result.summary()
"""

from concurrent.futures import Executor
from dataclasses import asdict, dataclass, field
import math
import os
import time as _time
from typing import Any, Callable, Dict, List, NamedTuple, Optional, Sequence

import numpy as np

from quatlos_ros.guidance import Guidance, GuidanceConfig, quaternion
from quatlos_ros.guidance.path import PathState
from quatlos_ros.sim import vehicle
from quatlos_ros.sim.config import CONVERGENCE_THRESHOLD, MissionSpec, RunSettings
from quatlos_ros.sim.config import VehicleSetup
from quatlos_ros.sim.simulator import AUVSimulator

#: "Steady" errors: converged samples at least this far along their segment (x_e), m;
#: about four lookaheads, so a 90 deg turn has settled: the straight part of each leg.
STEADY_ALONG_TRACK = 30.0


# ---------------------------------------------------------------------------------------
# closed-loop missions


@dataclass
class MissionResult:
    """
    Everything one closed-loop mission produced (Fossen MSS style: all signals).

    Time series are sampled once per guidance step (``t`` in s): ``position`` (N, 3) NED
    m, ``attitude`` (N, 4) (w, x, y, z), ``velocity`` (N, 5) = (u, v, w, q, r),
    ``desired_attitude`` (N, 4), ``cross_track_error``, ``vertical_track_error``,
    ``along_track_error`` (N,) m, ``active_segment`` (N,) int, ``los_point`` (N, 3),
    ``distance_to_go`` (N,) m, ``tau`` (N, 3) = the actuator positions (thrust N, rudder
    rad, stern plane rad, :data:`quatlos_ros.sim.vehicle.ACTUATOR_NAMES`) at the sample,
    ``drift_estimate`` (N, 4) = the guidance's estimator
    states (β̂ rad, α̂ rad, y_int s, z_int s; MATH.md §8) after the sample, and
    ``flown_path`` (M, 3) NED m, the path as flown, fillets drawn (MATH.md §9.2).

    Metrics (:meth:`track_error_metrics`, :meth:`summary`): errors count from
    convergence, the first sample with ``sqrt(y_e² + z_e²) < convergence_threshold``
    (m); "steady" errors are the converged samples at least ``steady_along_track`` m
    along their segment. ``settings``: what was flown, flat, under the ROS parameter
    names (the :class:`quatlos_ros.guidance.GuidanceConfig` fields, ``current_ned``,
    ``physics_rate``, ``surge_speed``, ``guidance_rate``, ``max_duration``, ...) and
    ``actuator_limits``; ``spec`` the :class:`MissionSpec` itself (None for a run
    recorded over ROS).
    """

    t: np.ndarray
    position: np.ndarray
    attitude: np.ndarray
    velocity: np.ndarray
    desired_attitude: np.ndarray
    cross_track_error: np.ndarray
    vertical_track_error: np.ndarray
    along_track_error: np.ndarray
    active_segment: np.ndarray
    los_point: np.ndarray
    distance_to_go: np.ndarray
    tau: np.ndarray
    waypoints: np.ndarray
    completed: bool
    completion_time: Optional[float]
    duration: float
    wall_time: float
    pitch_limit_count: int
    settings: Dict[str, Any] = field(default_factory=dict)
    warnings: List[str] = field(default_factory=list)
    convergence_threshold: float = CONVERGENCE_THRESHOLD
    steady_along_track: float = STEADY_ALONG_TRACK
    spec: Optional[MissionSpec] = None
    drift_estimate: Optional[np.ndarray] = None
    flown_path: Optional[np.ndarray] = None

    # -------------------------------------------------------------- derived signals

    @property
    def psi(self) -> np.ndarray:
        """Return the yaw angle (rad) per sample."""
        return quaternion.to_yaw_pitch_batch(self.attitude)[0]

    @property
    def theta(self) -> np.ndarray:
        """Return the pitch angle (rad) per sample."""
        return quaternion.to_yaw_pitch_batch(self.attitude)[1]

    @property
    def psi_d(self) -> np.ndarray:
        """Return the desired yaw (rad) per sample."""
        return quaternion.to_yaw_pitch_batch(self.desired_attitude)[0]

    @property
    def theta_d(self) -> np.ndarray:
        """Return the desired pitch (rad) per sample."""
        return quaternion.to_yaw_pitch_batch(self.desired_attitude)[1]

    @property
    def track_error(self) -> np.ndarray:
        """Return the distance to the path line, ``sqrt(y_e² + z_e²)`` (m)."""
        return np.hypot(self.cross_track_error, self.vertical_track_error)

    @property
    def along_path_distance(self) -> np.ndarray:
        """Return the distance travelled along the path (m): segments done + x_e."""
        wp = self.waypoints
        lengths = np.linalg.norm(np.diff(wp, axis=0), axis=1)
        before = np.concatenate(([0.0], np.cumsum(lengths)))
        seg = np.clip(self.active_segment, 0, len(lengths) - 1)
        return before[seg] + self.along_track_error

    @property
    def converged(self) -> np.ndarray:
        """Return the mask of the samples from convergence on (see the class doc)."""
        idx = np.flatnonzero(self.track_error < self.convergence_threshold)
        mask = np.zeros(self.t.shape, dtype=bool)
        if idx.size:
            mask[idx[0]:] = True
        return mask

    @property
    def steady(self) -> np.ndarray:
        """Return the mask of converged samples >= ``steady_along_track`` m along."""
        return self.converged & (self.along_track_error >= self.steady_along_track)

    @property
    def convergence_time(self) -> Optional[float]:
        """Return the first time (s) the track error fell below the threshold, or None."""
        idx = np.flatnonzero(self.track_error < self.convergence_threshold)
        return float(self.t[idx[0]]) if idx.size else None

    @property
    def real_time_factor(self) -> float:
        """Return simulated seconds per wall-clock second."""
        return self.duration / self.wall_time if self.wall_time > 0.0 else math.inf

    def track_error_metrics(self) -> Dict[str, Any]:
        """
        Return the track-error figures in a JSON-ready form (m, s).

        ``convergence``: ``{'definition': text, 'time_s': convergence time or None}``;
        ``cross_track_error`` and ``vertical_track_error`` after convergence, and
        ``steady_cross_track_error`` / ``steady_vertical_track_error`` on the steady
        samples, each :func:`error_statistics` (``{'rms', 'max', 'samples'}``).
        """
        converged, steady = self.converged, self.steady
        return {
            'convergence': {
                'definition': 'from the first sample with sqrt(y_e^2 + z_e^2) < '
                              f'{self.convergence_threshold:g} m; steady = converged '
                              f'samples at least {self.steady_along_track:g} m along the '
                              'active segment',
                'time_s': self.convergence_time,
            },
            'cross_track_error': error_statistics(self.cross_track_error[converged]),
            'vertical_track_error': error_statistics(self.vertical_track_error[converged]),
            'steady_cross_track_error': error_statistics(self.cross_track_error[steady]),
            'steady_vertical_track_error':
                error_statistics(self.vertical_track_error[steady]),
        }

    def summary(self) -> Dict[str, Any]:
        """
        Return the headline figures (m, s), flat; NaN for errors with no samples.

        Keys: completed, time_to_complete, convergence_time, rms/max cross-track and
        vertical-track error after convergence, the same on the steady samples
        (``rms_steady_cross_track_error``, ...), duration, real_time_factor,
        pitch_limit_count. The figures are :meth:`track_error_metrics`'.
        """
        metrics = self.track_error_metrics()
        figures = {}
        for prefix in ('', 'steady_'):
            for key in ('cross_track_error', 'vertical_track_error'):
                stats = metrics[prefix + key]
                for stat in ('rms', 'max'):
                    value = stats[stat]
                    figures[f'{stat}_{prefix}{key}'] = math.nan if value is None else value
        return {
            'completed': self.completed,
            'time_to_complete': self.completion_time,
            'convergence_time': metrics['convergence']['time_s'],
            **figures,
            'duration': self.duration,
            'real_time_factor': self.real_time_factor,
            'pitch_limit_count': self.pitch_limit_count,
        }

    @property
    def rms_cross_track_error(self) -> float:
        """Return the RMS cross-track error after convergence (m)."""
        return self.summary()['rms_cross_track_error']

    @property
    def max_cross_track_error(self) -> float:
        """Return the largest |cross-track error| after convergence (m)."""
        return self.summary()['max_cross_track_error']

    @property
    def rms_vertical_track_error(self) -> float:
        """Return the RMS vertical-track error after convergence (m)."""
        return self.summary()['rms_vertical_track_error']

    @property
    def max_vertical_track_error(self) -> float:
        """Return the largest |vertical-track error| after convergence (m)."""
        return self.summary()['max_vertical_track_error']


def error_statistics(values: Sequence[float]) -> Dict[str, Any]:
    """Return ``{'rms', 'max' (of |value|), 'samples'}`` (m); rms and max None if empty."""
    a = np.abs(np.asarray(values, dtype=float))    # any shape: the figures take every element
    if a.size == 0:
        return {'rms': None, 'max': None, 'samples': 0}
    return {'rms': float(np.sqrt(np.mean(a * a))), 'max': float(a.max()),
            'samples': int(a.size)}


def run_mission(waypoints: Sequence[Sequence[float]], *,
                guidance: Optional[GuidanceConfig] = None,
                vehicle: Optional[VehicleSetup] = None,
                run: Optional[RunSettings] = None) -> MissionResult:
    """
    Fly one closed-loop mission without ROS and return every signal.

    Guidance (path manager + LOS law, :mod:`quatlos_ros.guidance`) runs at
    ``run.guidance_rate`` Hz on the true position and attitude, with the velocity
    ``run.velocity_feedback`` asks for and the simulation time as the stamp (its
    estimators and filter integrate on it); its desired attitude and ``run.surge_speed``
    (m/s) are held for the autopilot + RK4 physics running at ``vehicle.physics_rate`` Hz
    (a whole multiple of the guidance rate).

    Parameters
    ----------
    waypoints
        (N, 3) NED m, N >= 2 (or 1 with ``start_from_current_position``).
    guidance
        every guidance setting, named as ``guidance_node``'s parameters (default
        ``GuidanceConfig()``).
    vehicle
        the simulated vehicle: parameters, gains, ``current_ned``, initial state,
        physics rate (default ``VehicleSetup()``; :mod:`quatlos_ros.sim.config`).
    run
        surge set-point, guidance rate, duration, stop rule, convergence threshold
        (default ``RunSettings()``).

    Raises ``ValueError`` for invalid settings (naming the field) and
    ``quatlos_ros.guidance.path.PathRejected`` for an invalid path.

    """
    given = {'guidance': guidance, 'vehicle': vehicle, 'run': run}
    return _fly(MissionSpec(waypoints, **{k: v for k, v in given.items() if v is not None}))


class _Prepared(NamedTuple):
    """What a flight needs before its first step (:func:`_prepare`)."""

    guidance: Guidance
    warnings: List[str]
    max_duration: float
    max_updates: int
    settings: Dict[str, Any]


def _prepare(spec: MissionSpec, position: Sequence[float]) -> _Prepared:
    """Set the guidance on ``spec``'s path from ``position``; the run's limits, settings."""
    setup, run = spec.vehicle, spec.run
    guidance = Guidance(spec.guidance)
    warnings = list(guidance.set_path(spec.waypoints, position=position))
    u_d = run.surge_speed
    max_duration = run.max_duration
    if max_duration is None:
        wp = guidance.waypoints
        length = float(np.sum(np.linalg.norm(np.diff(wp, axis=0), axis=1)))
        max_duration = 60.0 + 3.0 * length / max(abs(u_d), 0.1)
    max_updates = int(math.floor(max_duration * run.guidance_rate + 1e-9))
    settings = {
        **asdict(spec.guidance),
        'current_ned': setup.current_ned, 'current_schedule': setup.current_schedule,
        'initial_state': spec.initial_state,
        'physics_rate': setup.physics_rate, 'vehicle': setup.params.name,
        'surge_speed': u_d, 'guidance_rate': run.guidance_rate, 'max_duration': max_duration,
        'stop_on_complete': run.stop_on_complete,
        'velocity_feedback': run.velocity_feedback,
        'actuator_limits': {
            'max_thrust': min(setup.gains.max_surge_force, setup.params.max_thrust),
            'max_reverse_thrust': min(setup.gains.max_reverse_force,
                                      setup.params.max_reverse_thrust),
            'max_fin_angle': setup.params.max_fin_angle},
    }
    return _Prepared(guidance, warnings, max_duration, max_updates, settings)


class _Record:
    """
    One sample per guidance step, as flat lists of floats (``extend``), arrays at the end.

    Much cheaper than arrays of tuples; ``scalars`` holds (y_e, z_e, x_e, segment,
    distance_to_go) per sample.
    """

    __slots__ = ('states', 'attitudes', 'desired', 'los_points', 'taus', 'estimates',
                 'scalars')

    def __init__(self) -> None:
        """Start empty."""
        self.states, self.attitudes, self.desired, self.los_points = [], [], [], []
        self.taus, self.estimates, self.scalars = [], [], []

    def add(self, state, attitude, out, tau) -> None:
        """Record one sample: the state, attitude and actuators before the step, ``out``."""
        self.states.extend(state)
        self.attitudes.extend(attitude)
        self.desired.extend(out.quaternion)
        self.los_points.extend(out.los_point)
        self.taus.extend(tau)
        self.estimates.extend(out.drift_estimate)
        self.scalars.extend((out.cross_track_error, out.vertical_track_error,
                             out.along_track_error, out.segment, out.distance_to_go))

    def result(self, spec: MissionSpec, prepared: _Prepared, k: int,
               completion_time: Optional[float], wall: float, pitch_limit_count: int,
               ) -> MissionResult:
        """Return the :class:`MissionResult` of ``k + 1`` samples (the last at step k)."""
        run = spec.run
        dt_g = 1.0 / run.guidance_rate
        completed = completion_time is not None
        warnings = list(prepared.warnings)
        if pitch_limit_count:
            warnings.append(f'pitch bound of {math.degrees(spec.vehicle.params.max_pitch):.1f} '
                            f'deg hit in {pitch_limit_count} physics steps; the attitude '
                            'there is clipped, not physical')
        if not completed:
            warnings.append(f'mission not completed within {prepared.max_duration:.1f} s')
        n = k + 1
        t = np.arange(n) * dt_g             # = k * dt_g, as in the loop
        state_rows = np.array(self.states, dtype=float).reshape(n, vehicle.STATE_SIZE)
        columns = np.array(self.scalars, dtype=float).reshape(n, 5).T
        guidance = prepared.guidance
        return MissionResult(
            t=t,
            position=state_rows[:, :3].copy(),
            attitude=np.array(self.attitudes, dtype=float).reshape(n, 4),
            velocity=state_rows[:, 5:].copy(),
            desired_attitude=np.array(self.desired, dtype=float).reshape(n, 4),
            cross_track_error=columns[0].copy(),
            vertical_track_error=columns[1].copy(),
            along_track_error=columns[2].copy(),
            active_segment=np.array(self.scalars[3::5], dtype=int),
            los_point=np.array(self.los_points, dtype=float).reshape(n, 3),
            distance_to_go=columns[4].copy(),
            tau=np.array(self.taus, dtype=float).reshape(n, 3),
            waypoints=np.array(guidance.waypoints, dtype=float),
            completed=completed,
            completion_time=completion_time,
            duration=float(k * dt_g),
            wall_time=wall,
            pitch_limit_count=pitch_limit_count,
            settings=prepared.settings,
            warnings=warnings,
            convergence_threshold=run.convergence_threshold,
            spec=spec,
            drift_estimate=np.array(self.estimates, dtype=float).reshape(n, 4),
            flown_path=guidance.flown_path(),
        )


def _fly(spec: MissionSpec) -> MissionResult:
    """Fly ``spec`` (module level: executors pickle it by name)."""
    setup, run = spec.vehicle, spec.run
    u_d = run.surge_speed
    substeps = spec.substeps
    sim = AUVSimulator(params=setup.params, gains=setup.gains, current_ned=setup.current_ned,
                       initial_state=spec.initial_state, physics_rate=setup.physics_rate,
                       current_schedule=setup.current_schedule)
    prepared = _prepare(spec, sim.position)
    max_updates = prepared.max_updates
    # The simulator's fast path: its state / attitude / tau tuples themselves (no copies), a
    # command normalised here once per step, ``step(n)`` for the physics in between.
    record = _Record()
    add = record.add
    sensed = _velocity_feedback(run.velocity_feedback, setup.current_ned,
                                None if setup.current_schedule is None else sim)
    complete = PathState.COMPLETE
    completion_time = None
    stop_on_complete = run.stop_on_complete
    step_guidance = prepared.guidance.step
    command = sim.set_command_unchecked
    run_physics = sim.step
    normalize = quaternion.normalize
    dt_g = 1.0 / run.guidance_rate
    wall0 = _time.perf_counter()
    k = 0
    while True:
        s = sim.state_tuple
        att = sim.attitude
        out = step_guidance(s[:3], sensed(s[5:8], att), att, k * dt_g)
        add(s, att, out, sim.last_tau_tuple)
        if out.state is complete and completion_time is None:
            completion_time = k * dt_g
            if stop_on_complete:
                break
        if k >= max_updates:
            break
        command(normalize(out.quaternion), u_d)
        run_physics(substeps)
        k += 1
    wall = _time.perf_counter() - wall0
    return record.result(spec, prepared, k, completion_time, wall, sim.pitch_limit_count)


def _velocity_feedback(kind: str, current_ned: Sequence[float],
                       sim: Optional[AUVSimulator] = None) -> Callable:
    """
    Return ``sensed(ground_velocity, attitude)``: what the guidance is given (MATH.md §8.6).

    ``'ground'``: the body velocity over ground itself; ``'water'``: ν − ν_c with the
    current in body axes ν_c = q* ⊗ v_c ⊗ q, v_c the constant ``current_ned`` or, given
    ``sim`` (a current changing in time), ``sim.current`` at the sample; ``'none'``: None.
    """
    if kind == 'none':
        return lambda velocity, attitude: None
    if kind == 'ground' or (sim is None and not any(current_ned)):
        return lambda velocity, attitude: velocity
    constant = tuple(float(c) for c in current_ned)
    rotate, conjugate = quaternion.rotate, quaternion.conjugate

    def water(velocity, attitude):
        cu, cv, cw = rotate(conjugate(attitude), constant if sim is None else sim.current)
        return (velocity[0] - cu, velocity[1] - cv, velocity[2] - cw)
    return water


# ---------------------------------------------------------------------------------------
# many missions


def _run_on(executor: Executor, specs: List[MissionSpec]) -> List[MissionResult]:
    """Submit every spec to ``executor``; return the results in order."""
    futures = [executor.submit(_fly, spec) for spec in specs]
    try:
        return [future.result() for future in futures]
    except BaseException:
        for future in futures:      # do not leave a failed sweep running
            future.cancel()
        raise


def _serial(specs: List[MissionSpec], workers: Optional[int]) -> List[MissionResult]:
    if workers is not None:
        raise ValueError(f"workers applies to backend='processes' only, got {workers!r}")
    return [_fly(spec) for spec in specs]


def _processes(specs: List[MissionSpec], workers: Optional[int]) -> List[MissionResult]:
    if workers is None:
        workers = os.cpu_count() or 1
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f'workers must be a whole number >= 1, got {workers!r}')
    from concurrent.futures import ProcessPoolExecutor
    with ProcessPoolExecutor(max_workers=workers) as pool:
        return _run_on(pool, specs)


def _vectorized(specs: List[MissionSpec], workers: Optional[int]) -> List[MissionResult]:
    if workers is not None:
        raise ValueError(f"workers applies to backend='processes' only, got {workers!r}")
    from quatlos_ros.sim.fleet import run_fleet     # it imports this module
    return run_fleet(specs)


#: How ``run_missions`` can run a list of missions; a new backend registers here.
BACKENDS: Dict[str, Callable[[List[MissionSpec], Optional[int]], List[MissionResult]]] = {
    'serial': _serial,
    'processes': _processes,
    'vectorized': _vectorized,
}


def run_missions(specs: Sequence[MissionSpec], *, backend: str = 'serial',
                 workers: Optional[int] = None,
                 executor: Optional[Executor] = None) -> List[MissionResult]:
    """
    Fly many missions; return their results in the order of ``specs``.

    ``backend``: ``'serial'`` (this process), ``'processes'`` (a
    ``ProcessPoolExecutor`` of ``workers`` processes, default one per CPU) or
    ``'vectorized'`` (this process, all vehicles in one numpy integration,
    :mod:`quatlos_ros.sim.fleet`: equal to rounding). Or give any
    ``concurrent.futures.Executor`` as ``executor`` (a process pool you manage, a
    ``dask.distributed`` client's ``get_executor()``, ...): each spec is submitted to it
    (so specs and results must pickle; they do), and ``backend`` / ``workers`` stay
    unset. Every way gives the same results as ``'serial'`` (``'vectorized'`` to
    rounding). Build sweeps with
    :func:`dataclasses.replace`::

        from dataclasses import replace
        base = MissionSpec(waypoints, run=RunSettings(max_duration=120.0))
        specs = [replace(base, guidance=replace(base.guidance, lookahead_horizontal=d,
                                                representation=law))
                 for d in (4.0, 8.0, 16.0) for law in ('quaternion', 'euler')]
        results = run_missions(specs, backend='processes', workers=2)

    Raises ``ValueError`` for an unknown backend, an invalid ``workers``, or an entry of
    ``specs`` that is not a :class:`MissionSpec`; a mission's own error is raised as it
    would be by :func:`run_mission` (the missions not yet started are cancelled).
    """
    specs = list(specs)
    for i, spec in enumerate(specs):
        if not isinstance(spec, MissionSpec):
            raise ValueError(f'specs[{i}] must be a MissionSpec, got {type(spec).__name__}')
    if executor is not None:
        if backend != 'serial' or workers is not None:
            raise ValueError('with executor= the missions run on that executor: leave '
                             f'backend and workers unset (got backend={backend!r}, '
                             f'workers={workers!r})')
        return _run_on(executor, specs)
    if backend not in BACKENDS:
        raise ValueError(f'backend must be one of {", ".join(map(repr, BACKENDS))}; '
                         f'got {backend!r}')
    return BACKENDS[backend](specs, workers)
