"""
The settings of a simulated mission, in the ROS parameter vocabulary (MATH.md §7).

A mission is :class:`MissionSpec` = waypoints + three groups of settings:

- :class:`quatlos_ros.guidance.GuidanceConfig`: the guidance (``guidance_node``'s
  parameters: ``lookahead_horizontal``, ``end_behavior``, ...);
- :class:`VehicleSetup`: the simulated vehicle (``simulator_node``'s: vehicle
  parameters, autopilot gains, ``current_ned``, ``initial_state``, ``physics_rate``);
- :class:`RunSettings`: how the closed loop is run (surge set-point, guidance rate,
  duration, stop rule, the convergence threshold of the metrics).

All three simulator-side groups are frozen and validated on construction (``ValueError``
naming the field and the value), and a :class:`MissionSpec` checks its path as the
flight will, so a sweep built with :func:`dataclasses.replace` fails where it is built,
not in a worker process; all of them pickle.
"""

from dataclasses import dataclass, field, replace
import math
from typing import Optional, Sequence, Tuple

import numpy as np

from quatlos_ros.guidance import Guidance, GuidanceConfig
from quatlos_ros.sim import vehicle
from quatlos_ros.sim.autopilot import AutopilotGains
from quatlos_ros.sim.current import checked_breakpoints
from quatlos_ros.sim.simulator import checked_initial_state, checked_rate
from quatlos_ros.sim.vehicle import finite_vector, VehicleParameters

#: Default convergence threshold of the metrics, m (:attr:`RunSettings.convergence_threshold`).
CONVERGENCE_THRESHOLD = 1.0

#: What velocity the guidance is given (:attr:`RunSettings.velocity_feedback`, MATH.md
#: §8.6): over ground (a DVL bottom-lock or GNSS-aided navigation), relative to the water
#: (a DVL water-track: the current is unseen), or none.
VELOCITY_FEEDBACKS = ('ground', 'water', 'none')


def _set(obj, name: str, value) -> None:
    object.__setattr__(obj, name, value)    # normalise a field of a frozen dataclass


def _require(owner: str, name: str, value, cls: type, hint: str = '') -> None:
    if not isinstance(value, cls):
        raise ValueError(f'{owner}.{name} must be an instance of {cls.__name__}{hint}, '
                         f'got {value!r}')


def _validated_copy(owner: str, name: str, value, cls: type):
    """Return a copy of a mutable settings object whose ``validate()`` lists its faults."""
    _require(owner, name, value, cls)
    reasons = value.validate()
    if reasons:
        raise ValueError(f'{owner}.{name}: ' + '; '.join(reasons))
    return replace(value)


def _finite(value, what: str, unit: str, *, positive: bool) -> float:
    """Return ``value`` as a float; ``ValueError`` unless finite (and > 0 if asked)."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        number = math.nan
    if isinstance(value, bool) or not math.isfinite(number) or (positive and number <= 0.0):
        bound = ' > 0' if positive else ''
        raise ValueError(f'{what} must be a finite {unit}{bound}, got {value!r}')
    return number


@dataclass(frozen=True)
class VehicleSetup:
    """
    The simulated vehicle (the ``simulator_node`` parameters; MATH.md §7).

    Attributes
    ----------
    params
        vehicle parameters (default REMUS 100, :func:`quatlos_ros.sim.vehicle.remus100`).
    gains
        autopilot gains and actuator limits (default :class:`AutopilotGains`); copied.
    current_ned
        ocean current, NED m/s: constant, or the current at t = 0 with a schedule.
    current_schedule
        None (default: the constant ``current_ned``), or breakpoints
        ``((t, c_n, c_e, c_d), ...)`` (s, NED m/s; times > 0, increasing) of a current
        changing in time: linear from ``current_ned`` at 0 s through them, the last held
        (:class:`quatlos_ros.sim.current.CurrentSchedule`).
    initial_state
        ``(x, y, z, theta, psi, u, v, w, q, r)`` (m, rad, m/s, rad/s); None: at the
        first waypoint, heading along the first segment, level, surging at the run's
        ``surge_speed``.
    physics_rate
        autopilot + RK4 rate, Hz; a whole multiple of the run's ``guidance_rate``.

    """

    params: VehicleParameters = field(default_factory=vehicle.remus100)
    gains: AutopilotGains = field(default_factory=AutopilotGains)
    current_ned: Tuple[float, float, float] = (0.0, 0.0, 0.0)
    initial_state: Optional[Tuple[float, ...]] = None
    physics_rate: float = 50.0
    current_schedule: Optional[Tuple[Tuple[float, float, float, float], ...]] = None

    def __post_init__(self) -> None:
        """Validate and normalise every field; ``ValueError`` naming the first bad one."""
        _require('VehicleSetup', 'params', self.params, VehicleParameters,
                 ' (e.g. vehicle.remus100())')
        _set(self, 'gains', _validated_copy('VehicleSetup', 'gains', self.gains, AutopilotGains))
        _set(self, 'current_ned',
             finite_vector(self.current_ned, 3, 'VehicleSetup.current_ned (NED m/s)'))
        if self.current_schedule is not None:
            _set(self, 'current_schedule', checked_breakpoints(
                self.current_schedule, 'VehicleSetup.current_schedule'))
        if self.initial_state is not None:
            _set(self, 'initial_state', checked_initial_state(
                self.initial_state, self.params, 'VehicleSetup.initial_state'))
        _set(self, 'physics_rate', checked_rate(self.physics_rate, 'VehicleSetup.physics_rate'))


@dataclass(frozen=True)
class RunSettings:
    """
    How the closed loop is run.

    Attributes
    ----------
    surge_speed
        surge set-point for the autopilot, m/s (finite).
    guidance_rate
        guidance (and sampling) rate, Hz.
    max_duration
        s of simulated time; None: ``60 + 3 * path length / max(|surge_speed|, 0.1)``.
    stop_on_complete
        end the run at the last waypoint (else run to ``max_duration``).
    convergence_threshold
        m: the metrics count from the first sample with ``sqrt(y_e² + z_e²)`` below it
        (:class:`quatlos_ros.sim.missions.MissionResult`).
    velocity_feedback
        the body velocity the guidance sees (MATH.md §8.6): ``'ground'`` (over ground,
        what the simulator publishes), ``'water'`` (relative to the water, ν − ν_c: the
        current is unseen) or ``'none'`` (no velocity: no sideslip or angle of attack).

    """

    surge_speed: float = 1.5
    guidance_rate: float = 10.0
    max_duration: Optional[float] = None
    stop_on_complete: bool = True
    convergence_threshold: float = CONVERGENCE_THRESHOLD
    velocity_feedback: str = 'ground'

    def __post_init__(self) -> None:
        """Validate and normalise every field; ``ValueError`` naming the first bad one."""
        _set(self, 'surge_speed',
             _finite(self.surge_speed, 'RunSettings.surge_speed', 'speed (m/s)',
                     positive=False))
        _set(self, 'guidance_rate', checked_rate(self.guidance_rate, 'RunSettings.guidance_rate'))
        if self.max_duration is not None:
            _set(self, 'max_duration',
                 _finite(self.max_duration, 'RunSettings.max_duration', 'time (s)',
                         positive=True))
        if not isinstance(self.stop_on_complete, bool):
            raise ValueError('RunSettings.stop_on_complete must be a bool, '
                             f'got {self.stop_on_complete!r}')
        _set(self, 'convergence_threshold',
             _finite(self.convergence_threshold, 'RunSettings.convergence_threshold',
                     'distance (m)', positive=True))
        if self.velocity_feedback not in VELOCITY_FEEDBACKS:
            raise ValueError('RunSettings.velocity_feedback must be one of '
                             f'{", ".join(VELOCITY_FEEDBACKS)}, got {self.velocity_feedback!r}')


def physics_substeps(vehicle_setup: VehicleSetup, run: RunSettings) -> int:
    """Return the physics steps per guidance step; ``ValueError`` unless a whole number."""
    ratio = vehicle_setup.physics_rate / run.guidance_rate
    substeps = int(round(ratio))
    if substeps < 1 or abs(ratio - substeps) > 1e-9 * ratio:
        raise ValueError(f'VehicleSetup.physics_rate ({vehicle_setup.physics_rate} Hz) must '
                         'be a whole multiple of RunSettings.guidance_rate '
                         f'({run.guidance_rate} Hz)')
    return substeps


def default_initial_state(waypoints: Sequence[Sequence[float]],
                          surge_speed: float) -> Tuple[float, ...]:
    """
    Return the state at the first waypoint, heading along the first segment, level.

    At the origin, heading north, for waypoints that are no path (the path check then
    names what is wrong with them).
    """
    try:
        wp = np.asarray(waypoints, dtype=float)
    except (TypeError, ValueError):
        wp = np.zeros(0)
    if (wp.ndim != 2 or wp.shape[0] < 2 or wp.shape[1] != 3
            or not np.all(np.isfinite(wp[:2]))):
        return tuple(vehicle.initial_state(u=surge_speed).tolist())
    d = wp[1] - wp[0]
    psi = math.atan2(d[1], d[0]) if math.hypot(d[0], d[1]) > 0.0 else 0.0
    return tuple(vehicle.initial_state(wp[0], psi=psi, u=surge_speed).tolist())


@dataclass(frozen=True)
class MissionSpec:
    """
    One closed-loop mission: waypoints (N, 3) NED m and the three groups of settings.

    Validated on construction: ``ValueError`` for the settings, and
    ``quatlos_ros.guidance.path.PathRejected`` for a path the guidance would refuse from
    the initial position (MATH.md §6: shape, merging, acceptance radius, the position
    when prepended). ``waypoints`` is then stored as a tuple of ``(x, y, z)`` float
    tuples and ``guidance`` as a copy. Build sweeps with :func:`dataclasses.replace`::

        base = MissionSpec(waypoints)
        specs = [replace(base, guidance=replace(base.guidance, lookahead_horizontal=d))
                 for d in (4.0, 8.0, 16.0)]
    """

    waypoints: Tuple[Tuple[float, float, float], ...]
    guidance: GuidanceConfig = field(default_factory=GuidanceConfig)
    vehicle: VehicleSetup = field(default_factory=VehicleSetup)
    run: RunSettings = field(default_factory=RunSettings)

    def __post_init__(self) -> None:
        """Validate the settings and the path, normalise the waypoints."""
        _set(self, 'guidance',
             _validated_copy('MissionSpec', 'guidance', self.guidance, GuidanceConfig))
        _require('MissionSpec', 'vehicle', self.vehicle, VehicleSetup)
        _require('MissionSpec', 'run', self.run, RunSettings)
        physics_substeps(self.vehicle, self.run)
        # The path as the flight will set it: PathRejected here, not in a worker.
        Guidance(self.guidance).set_path(self.waypoints, position=self.initial_state[:3])
        points = np.array(self.waypoints, dtype=float).reshape(-1, 3)
        _set(self, 'waypoints', tuple(tuple(row) for row in points.tolist()))

    @property
    def initial_state(self) -> Tuple[float, ...]:
        """Return the initial state: the vehicle's, else :func:`default_initial_state`."""
        if self.vehicle.initial_state is not None:
            return self.vehicle.initial_state
        return default_initial_state(self.waypoints, self.run.surge_speed)

    @property
    def substeps(self) -> int:
        """Return the physics steps per guidance step (``physics_rate / guidance_rate``)."""
        return physics_substeps(self.vehicle, self.run)
