"""
``simulator_node`` (node name ``auv_simulator``): the 5-DOF REMUS 100 + autopilot on ROS 2.

A thin wrapper around :class:`quatlos_ros.sim.simulator.AUVSimulator` (MATH.md §7): the
vehicle model, the RK4 integration and the attitude / surge autopilot all live in the
core; this node owns time, parameters, QoS and messages.

Interface (docs/DESIGN.md, "ROS interface"; names relative, so ``__ns:=/auv1`` moves it):

- sub ``desired_attitude`` (geometry_msgs/QuaternionStamped, reliable, depth 10): the
  autopilot's attitude set-point. Zero, non-finite or non-unit quaternions (|‖q‖ − 1| >
  1e-3) and quaternions in a frame other than ``world_frame`` (an empty frame is
  accepted) are rejected: logged (throttled), counted, the last command kept.
- sub ``desired_surge`` (std_msgs/Float64, optional): surge set-point, m/s; replaces the
  ``surge_speed`` parameter until that is set again. Non-finite or out-of-range values are
  rejected.
- pub ``odom`` (nav_msgs/Odometry, reliable, depth 10): pose in ``world_frame`` (NED),
  twist in ``body_frame`` (FRD: u, v, w; p = 0, q, r); covariances all zeros (unknown,
  see :mod:`quatlos_ros.ros.conversions`); stamped as described under Time. Its depth,
  history and reliability take rclpy's QoS overrides at start
  (``qos_overrides./<ns>/odom.publisher.depth`` …). The linear
  twist is what ``odometry_velocity`` says (MATH.md §8.6): ``ground``, the body velocity
  over ground (a DVL in bottom lock); ``water``, relative to the water, ν − R(θ, ψ)ᵀ v_c
  (a DVL in water track: the current is unseen); ``none``, zeros (no velocity sensor: the
  guidance reads a zero speed as no velocity and compensates neither sideslip nor
  current). The angular rates are published in every case (a gyro is always there).
- pub ``/clock`` (rosgraph_msgs/Clock) when ``publish_clock``: the simulation time, so other
  nodes run with ``use_sim_time:=true``. Published just before each odometry message.
- pub ``sim/trajectory`` (nav_msgs/Path): the trail, one pose per ``trajectory_period`` s
  of simulation time, at most ``trajectory_length`` poses, published at 1 Hz wall time.
- pub ``/diagnostics``: status ``<node fqn>: simulator`` at 1 Hz (sim time, measured
  real-time factor, lockstep state and timeouts, rejected commands, the plant, and per
  actuator whether it is at its stop and for how many physics steps it was; the keys are
  the ``SIMULATOR_*`` constants of :mod:`quatlos_ros.ros.diagnostics`).
- srv ``sim/reset`` (std_srvs/Trigger): back to ``initial_state``, commands cleared, the
  trail cleared. Simulation time keeps running forward (a clock that jumps back breaks
  ``use_sim_time`` consumers).

Time. Simulation time starts at ``start_time`` and advances only by physics steps
(``physics_rate`` Hz, ``physics_rate / odom_rate`` steps per odometry message, which must
be an integer), computed from the integer step count in exact rational arithmetic
(:class:`~quatlos_ros.ros.step_clock.StepClock`), so it never drifts. The stamps of
odometry, trail and diagnostics (:attr:`SimulatorNode.stamp_ns`) are on one of two time
bases:

- with ``publish_clock`` (and in lockstep): simulation time itself, which ``/clock``
  carries; the other nodes run with ``use_sim_time:=true``. Lockstep runs are
  deterministic, stamps included;
- free running without ``/clock``: the node's ROS clock at start plus the simulated time
  since, so odometry shares the time base of every other node (RViz, bags, tf). At
  ``real_time_factor`` 1 the stamps follow the wall clock (within the timer's jitter,
  without drifting from the step count); at other factors they run ahead or behind it.

Modes.

- Free running (``lockstep`` false): a wall-clock (steady) timer at
  ``odom_rate * real_time_factor`` Hz advances one odometry period per tick;
  ``real_time_factor`` 0 runs as fast as possible. Any valid desired attitude
  becomes the command.
- Lockstep (``lockstep`` true): publish odometry stamped t_k, wait for the
  ``desired_attitude`` stamped exactly t_k (answers with other stamps are dropped), use it,
  advance one odometry period, publish t_k+1 — driven entirely by the subscription
  callback, no polling. The run is deterministic and as fast as the round trip allows.
  *Before the first answer* (no guidance yet, or guidance idle without a path, which
  publishes nothing) the simulator **holds**: it does not advance, and republishes the same
  odometry every ``lockstep_timeout`` s, so the vehicle does not move before the mission
  starts and an idle system costs no CPU. *After the first answer* a missing answer for
  ``lockstep_timeout`` s falls back to the last command, advances, logs (throttled)
  ``lockstep timeout at t=…, using last command`` and counts it. A timeout is noticed
  within a quarter of ``lockstep_timeout`` of its deadline (the steady answer timer ticks
  four times per timeout and is never restarted). ``sim/reset`` re-arms the
  hold. The handshake itself is :class:`~quatlos_ros.ros.lockstep.Lockstep` (ROS-free);
  this node only wires it to the subscription, the publishers and a steady-clock timer.

Before the first valid command the vehicle is idle: surge set-point 0 and attitude
set-point = its current attitude.

The plant (``plant``, read-only: a name of :data:`quatlos_ros.sim.vehicle.PLANTS`) is read
before anything is declared: its physical actuator limits are the defaults of the
``actuators.*`` parameters, so ``ros2 param get`` shows the limits in force. New limits,
autopilot gains or a new current make a new core simulator with the vehicle state kept
(the actuators restart at its trim, the autopilot's integrators at zero).
"""

import collections
import dataclasses
import math
import sys
import time
from typing import Any, Dict, List, Optional, Sequence, Tuple

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, QuaternionStamped
from nav_msgs.msg import Odometry, Path
import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos_overriding_options import QoSOverridingOptions
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

from . import conversions
from . import diagnostics
from . import names
from . import parameters
from . import runtime
from . import wire
from .diagnostics import SIMULATOR_CALLBACK_ERRORS
from .diagnostics import SIMULATOR_DROPPED_ANSWERS
from .diagnostics import SIMULATOR_LOCKSTEP_TIMEOUTS
from .diagnostics import SIMULATOR_ODOMETRY_PUBLISHED
from .diagnostics import SIMULATOR_REJECTED_ATTITUDES
from .diagnostics import SIMULATOR_REJECTED_SURGES
from .lockstep import Action
from .lockstep import Lockstep
from .log_limiter import LogLimiter
from .parameters import ParameterSpec
from .step_clock import StepClock
from ..sim import vehicle
from ..sim.autopilot import AutopilotGains
from ..sim.config import VELOCITY_FEEDBACKS
# The runner's rule for the velocity the guidance is given (MATH.md §8.6): one rule, so
# the node's odometry_velocity and RunSettings.velocity_feedback can never disagree.
from ..sim.missions import _velocity_feedback
from ..sim.simulator import AUVSimulator
from ..sim.vehicle import ACTUATOR_NAMES
from ..sim.vehicle import STATE_NAMES
from ..sim.vehicle import STATE_SIZE

#: Maximum allowed deviation of a commanded quaternion's norm from 1.
UNIT_TOLERANCE = 1e-3
#: Largest accepted surge set-point, m/s (REMUS 100 tops out near 2.5 m/s).
MAX_SURGE = 5.0
#: Throttle period of repeated warnings, s.
THROTTLE_S = 5.0
#: Lockstep answer-timer ticks per ``lockstep_timeout``: the timer runs freely and a
#: timeout is noticed within 1 / LOCKSTEP_CHECKS of it. Restarting it on every
#: publication instead wakes the executor once more per cycle (``Timer.reset`` triggers
#: a guard condition), a whole extra wait-set build in the lockstep cycle.
LOCKSTEP_CHECKS = 4

_STATE_TEXT = '[' + ', '.join(STATE_NAMES) + ']'


#: Unit and range of the numeric ``AutopilotGains`` fields (MATH.md §7.10–7.12). A field
#: missing here is declared >= 0 without a unit; the core's validation applies to all.
AUTOPILOT_RANGES: Dict[str, Tuple[str, float, float]] = {
    'kp_pitch': ('N m/rad', 0.0, 1.0e4),
    'kd_pitch': ('N m s/rad', 0.0, 1.0e4),
    'ki_pitch': ('N m/(rad s)', 0.0, 1.0e4),
    'kp_yaw': ('N m/rad', 0.0, 1.0e4),
    'kd_yaw': ('N m s/rad', 0.0, 1.0e4),
    'kp_surge': ('N/(m/s)', 0.0, 1.0e4),
    'ki_surge': ('N/m', 0.0, 1.0e4),
    'max_pitch_command': ('rad', 0.001, 0.5 * math.pi),
    'max_surge_force': ('N', 0.01, 1.0e4),
    'max_reverse_force': ('N', 0.0, 1.0e4),
    'min_schedule_speed': ('m/s', 0.01, MAX_SURGE),
    'schedule_speed': ('m/s', 0.01, MAX_SURGE),
    'max_reference_rate': ('rad/s', 0.001, 100.0),
    'max_reference_interval': ('s', 0.001, 3600.0),
}

#: The plant's physical actuator limits, ``actuators.<field>`` parameters (fields of
#: ``VehicleParameters``, docs/vehicle-model.md): unit, range, meaning. Their defaults are
#: the chosen plant's own, so they are not in config/simulator.yaml.
ACTUATOR_LIMITS: Dict[str, Tuple[str, float, float, str]] = {
    'max_fin_angle': ('rad', 0.001, 1.5, 'largest rudder and stern-plane deflection'),
    'fin_rate': ('rad/s', 0.001, 100.0, 'fin slew rate'),
    'max_thrust': ('N', 0.01, 1.0e4, 'largest propeller thrust ahead'),
    'max_reverse_thrust': ('N', 0.0, 1.0e4, 'largest propeller thrust astern'),
    'thrust_time_constant': ('s', 0.0, 60.0, 'first-order lag of the thrust (0: none)'),
}
ACTUATOR_PREFIX = 'actuators.'
#: The default plant: the one VehicleParameters() describes (Prestero's REMUS 100).
DEFAULT_PLANT = vehicle.VehicleParameters().name


def _gain_specs() -> List[ParameterSpec]:
    """Return one ``autopilot.<field>`` parameter per field of ``AutopilotGains``."""
    defaults = AutopilotGains()
    specs = []
    for field in dataclasses.fields(AutopilotGains):
        value = getattr(defaults, field.name)
        text = f'autopilot gain / limit AutopilotGains.{field.name} (quatlos_ros.sim.autopilot)'
        if isinstance(value, bool):
            specs.append(ParameterSpec(f'autopilot.{field.name}', value, text))
        elif isinstance(value, (int, float)):
            unit, low, high = AUTOPILOT_RANGES.get(field.name, ('', 0.0, None))
            specs.append(ParameterSpec(f'autopilot.{field.name}', float(value), text, unit,
                                       from_value=low, to_value=high))
    return specs


def _actuator_specs(plant: str) -> List[ParameterSpec]:
    """Return the ``actuators.<field>`` parameters, their defaults from ``plant``."""
    known = isinstance(plant, str) and plant in vehicle.PLANTS
    params = vehicle.plant(plant if known else DEFAULT_PLANT)
    return [ParameterSpec(ACTUATOR_PREFIX + name, float(getattr(params, name)),
                          f"{text} (VehicleParameters.{name}); default: the plant's own",
                          unit, from_value=low, to_value=high)
            for name, (unit, low, high, text) in ACTUATOR_LIMITS.items()]


def parameter_specs(plant: str = DEFAULT_PLANT) -> List[ParameterSpec]:
    """
    Return the simulator's parameter declarations (docs/DESIGN.md, ``simulator_node``).

    ``plant``: the plant whose actuator limits are the ``actuators.*`` defaults.
    """
    double_array = Parameter.Type.DOUBLE_ARRAY
    return [
        ParameterSpec('plant', DEFAULT_PLANT, 'the vehicle model, by name '
                      '(quatlos_ros.sim.vehicle.PLANTS; docs/vehicle-model.md)',
                      choices=tuple(vehicle.PLANTS), read_only=True),
        ParameterSpec('physics_rate', 50.0, 'RK4 integration rate', 'Hz',
                      from_value=1.0, to_value=10000.0, read_only=True),
        ParameterSpec('odom_rate', 10.0, 'odometry rate in simulation time; '
                      'physics_rate / odom_rate must be an integer', 'Hz',
                      from_value=0.1, to_value=1000.0, read_only=True),
        ParameterSpec('real_time_factor', 1.0, 'simulation speed when not in lockstep; '
                      '0 runs as fast as possible', '',
                      from_value=0.0, to_value=1000.0),
        ParameterSpec('lockstep', False, 'wait for the desired_attitude answering each '
                      'odometry stamp before advancing', read_only=True),
        ParameterSpec('lockstep_timeout', 1.0, 'wall time to wait for an answer in '
                      'lockstep (then hold before the first answer, else use the last '
                      'command)', 's', from_value=0.001, to_value=3600.0),
        ParameterSpec('start_time', 0.0, 'simulation time of the first odometry', 's',
                      from_value=0.0, to_value=1e9, read_only=True),
        ParameterSpec('initial_state', [0.0, 0.0, 0.0],
                      f'initial {_STATE_TEXT} (NED m, rad, m/s, rad/s); shorter = the rest '
                      'zero; used at start and by sim/reset', param_type=double_array),
        ParameterSpec('surge_speed', 1.5, 'surge speed set-point unless desired_surge '
                      'is published', 'm/s', from_value=0.0, to_value=MAX_SURGE),
        ParameterSpec('current_ned', [0.0, 0.0, 0.0],
                      'constant ocean current (north, east, down)', 'NED m/s',
                      param_type=double_array),
        ParameterSpec('odometry_velocity', 'ground', 'the linear twist odometry carries '
                      '(MATH.md §8.6): ground (body velocity over ground, a DVL in bottom '
                      'lock), water (relative to the water, a DVL in water track: the '
                      'current is unseen) or none (zero: no velocity sensor; the guidance '
                      'then compensates nothing)', choices=VELOCITY_FEEDBACKS),
        ParameterSpec('world_frame', names.WORLD_FRAME, 'odometry frame_id (NED)'),
        ParameterSpec('body_frame', names.BODY_FRAME, 'odometry child_frame_id (FRD)'),
        ParameterSpec('publish_clock', False, 'publish simulation time on /clock',
                      read_only=True),
        ParameterSpec('trajectory_length', 1000, 'maximum poses kept in sim/trajectory',
                      from_value=1, to_value=1000000),
        ParameterSpec('trajectory_period', 1.0, 'simulation time between trail poses', 's',
                      from_value=0.001, to_value=3600.0),
    ] + _actuator_specs(plant) + _gain_specs()


def validate_parameters(values: Dict[str, Any]) -> List[str]:
    """Return the reasons the whole parameter set is inconsistent (empty when valid)."""
    reasons = []
    ratio = values['physics_rate'] / values['odom_rate']
    if ratio < 1.0 - 1e-9 or abs(ratio - round(ratio)) > 1e-6:
        reasons.append(f'physics_rate / odom_rate must be a whole number >= 1; got '
                       f"{values['physics_rate']} / {values['odom_rate']} = {ratio:g}")
    state = list(values['initial_state'])
    if len(state) > STATE_SIZE:
        reasons.append(f'initial_state has {len(state)} elements, at most {STATE_SIZE} '
                       f'({_STATE_TEXT})')
    if len(values['current_ned']) != 3:
        reasons.append('current_ned must have 3 elements (north, east, down m/s); '
                       f"got {len(values['current_ned'])}")
    for name in ('world_frame', 'body_frame'):
        if not values[name]:
            reasons.append(f'{name} must not be empty')
    try:
        reasons += [f'autopilot.{r}' for r in gains_from_parameters(values).validate()]
    except (TypeError, ValueError) as exc:
        reasons.append(f'autopilot gains: {exc}')
    if not reasons:
        # The core checks the rest (pitch bound of the initial state, finiteness).
        try:
            make_simulator(values)
        except ValueError as exc:
            reasons.append(str(exc))
    return reasons


def initial_state_vector(values: Sequence[float]) -> np.ndarray:
    """Pad ``initial_state`` with zeros to the full state vector (``STATE_NAMES``)."""
    state = np.zeros(STATE_SIZE)
    state[:len(values)] = np.asarray(values, dtype=float)
    return state


def gains_from_parameters(values: Dict[str, Any]) -> AutopilotGains:
    """Build ``AutopilotGains`` from the ``autopilot.<field>`` parameter values."""
    defaults = AutopilotGains()
    kwargs = {}
    for field in dataclasses.fields(AutopilotGains):
        key = f'autopilot.{field.name}'
        if key in values:
            kwargs[field.name] = type(getattr(defaults, field.name))(values[key])
    return AutopilotGains(**kwargs)


def plant_from_parameters(values: Dict[str, Any]) -> vehicle.VehicleParameters:
    """Build the plant's ``VehicleParameters`` with the ``actuators.<field>`` values."""
    return vehicle.plant(values['plant'], **{
        name: float(values[ACTUATOR_PREFIX + name]) for name in ACTUATOR_LIMITS
        if ACTUATOR_PREFIX + name in values})


def make_simulator(values: Dict[str, Any],
                   state: Optional[Sequence[float]] = None) -> AUVSimulator:
    """Build the core simulator from parameter values, at ``state`` or ``initial_state``."""
    params = plant_from_parameters(values)
    if state is None:
        state = initial_state_vector(values['initial_state'])
    return AUVSimulator(params=params, gains=gains_from_parameters(values),
                        current_ned=tuple(float(c) for c in values['current_ned']),
                        initial_state=state, physics_rate=float(values['physics_rate']))


def _steps_per_odom(values: Dict[str, Any]) -> int:
    return max(1, int(round(values['physics_rate'] / values['odom_rate'])))


def _ns(seconds: float) -> int:
    return int(round(float(seconds) * 1e9))


class SimulatorNode(Node):
    """The ``auv_simulator`` node: a 5-DOF AUV answering attitude set-points with odometry."""

    def __init__(self, node_name: str = names.SIMULATOR_NODE, **kwargs: Any) -> None:
        """Check the start parameters, build the simulator from them, start publishing."""
        super().__init__(node_name, **kwargs)
        # The plant first: its actuator limits are the defaults of actuators.*.
        plant = parameters.start_override(self, 'plant', DEFAULT_PLANT)
        try:
            self._params = parameters.ValidatedParameters(self, parameter_specs(plant),
                                                          validate_parameters)
        except parameters.ParameterError:
            self.destroy_node()
            raise
        p = self._p = self._params.values
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._counters = collections.Counter()
        self._last_reject = ''
        self._limited = LogLimiter(self.get_logger(), THROTTLE_S)

        # The core objects, from the accepted start values.
        self._step_clock = StepClock(p['start_time'], p['physics_rate'])
        self._stamp_offset_ns = self._stamp_offset(p)
        self._steps_per_odom = _steps_per_odom(p)
        self._reset_vehicle()
        self._lockstep = Lockstep(_ns(p['lockstep_timeout'])) if p['lockstep'] else None
        self._trail = collections.deque(maxlen=int(p['trajectory_length']))
        self._trail_changed = False
        self._next_trail_ns = self._step_clock.start_ns
        self._params.guard(self._apply_parameters)

        # Odometry and /clock go out as bytes (wire.py): filling and converting an Odometry
        # object costs about a physics step.
        # No QoS event handlers on the publishers (runtime.no_publisher_events): each is
        # one more waitable in every wait-set build of the lockstep cycle.
        qos, events = parameters.qos_default(), runtime.no_publisher_events()
        # Odometry takes rclpy's QoS overrides (read-only parameters): a consumer that must
        # see every sample of a flat-out lockstep run raises the depth (DESIGN.md, QoS).
        # Its own profile: rclpy writes the overrides into the object it is given.
        self._odom_pub = self.create_publisher(
            Odometry, names.ODOM, parameters.qos_default(), event_callbacks=events,
            qos_overriding_options=QoSOverridingOptions.with_default_policies())
        self._clock_pub = (self.create_publisher(ClockMsg, names.CLOCK, qos,
                                                 event_callbacks=events)
                           if p['publish_clock'] else None)
        self._trail_pub = self.create_publisher(Path, names.TRAJECTORY, qos,
                                                event_callbacks=events)
        self._diag_pub = self.create_publisher(DiagnosticArray, names.DIAGNOSTICS, qos,
                                               event_callbacks=events)
        self.create_subscription(QuaternionStamped, names.DESIRED_ATTITUDE,
                                 self._on_desired_attitude, qos, raw=True)
        self.create_subscription(Float64, names.DESIRED_SURGE, self._on_desired_surge, qos)
        self.create_service(Trigger, names.SIM_RESET, self._on_reset)

        self._rtf_mark = (time.monotonic(), self.sim_time)
        self._measured_rtf = 0.0
        self.create_timer(1.0, self._on_slow_timer, clock=self._steady)
        # Lockstep: the answer timer, free running (LOCKSTEP_CHECKS); the handshake keeps
        # the deadline. Free running: the stepping timer.
        if self._lockstep is not None:
            self._step_timer = self.create_timer(
                float(p['lockstep_timeout']) / LOCKSTEP_CHECKS, self._on_lockstep_timeout,
                clock=self._steady)
            self.get_logger().info(
                f'lockstep: holding at t={self.sim_time:.3f} s until a desired_attitude '
                f"answers (republishing odometry every {p['lockstep_timeout']} s)")
        else:
            self._step_timer = self.create_timer(
                self._free_period(), self._on_free_timer, clock=self._steady)
            self.get_logger().info(
                f"free running: odometry at {p['odom_rate']:g} Hz of simulation time, "
                f"real-time factor {p['real_time_factor']:g}, stamps on "
                + ('/clock (simulation time)' if p['publish_clock'] else 'the ROS clock'))
        self._publish_state()

    # ------------------------------------------------------------------ simulator

    def _reset_vehicle(self) -> None:
        """Put the vehicle at ``initial_state`` with no command (start and sim/reset)."""
        self._sim = make_simulator(self._p)
        self._sensed = _velocity_feedback(self._p['odometry_velocity'],
                                          self._sim.current_ned)
        # Saturated steps counted by simulators replaced since (new gains or limits).
        self._saturation_before = (0,) * len(ACTUATOR_NAMES)
        self._command: Optional[tuple] = None
        self._surge_override: Optional[float] = None
        self._apply_command()

    def _surge_setpoint(self) -> float:
        if self._command is None:
            return 0.0
        if self._surge_override is not None:
            return self._surge_override
        return float(self._p['surge_speed'])

    def _apply_command(self) -> None:
        q = self._command if self._command is not None else tuple(self._sim.attitude)
        self._sim.set_command(q, self._surge_setpoint())

    @property
    def sim_time_ns(self) -> int:
        """Return the simulation time in integer nanoseconds."""
        return self._step_clock.now_ns

    @property
    def sim_time(self) -> float:
        """Return the simulation time in seconds."""
        return self._step_clock.now_ns * 1e-9

    def _stamp_offset(self, p: Dict[str, Any]) -> int:
        """Return stamp minus simulation time, ns (module docstring, Time)."""
        if p['publish_clock'] or p['lockstep']:
            return 0
        start_ns = self._step_clock.start_ns
        # Never a negative stamp (a node clock at 0: use_sim_time without any /clock).
        return max(self.get_clock().now().nanoseconds - start_ns, -start_ns)

    @property
    def stamp_ns(self) -> int:
        """Return the stamp of the current state (odometry, trail, diagnostics), ns."""
        return self._step_clock.now_ns + self._stamp_offset_ns

    @property
    def counters(self) -> Dict[str, int]:
        """Return event counts (lockstep_timeouts, rejected_attitudes, ...)."""
        return dict(self._counters)

    @property
    def simulator(self) -> AUVSimulator:
        """Return the core ``AUVSimulator`` (read it, do not step it)."""
        return self._sim

    def _advance(self) -> None:
        """Advance one odometry period (physics_rate / odom_rate RK4 steps)."""
        for _ in range(self._steps_per_odom):
            self._sim.step()
        self._step_clock.advance(self._steps_per_odom)
        self._sample_trail()

    # ------------------------------------------------------------------ publishing

    @property
    def saturation_steps(self) -> Tuple[int, ...]:
        """Return per actuator (``ACTUATOR_NAMES``) the physics steps at the stop since reset."""
        return tuple(a + b for a, b in zip(self._saturation_before,
                                           self._sim.saturation_counts))

    def _odometry(self, stamp_ns: int) -> bytes:
        """Return the serialised odometry of the state, stamped ``stamp_ns``."""
        p = self._p
        sim = self._sim
        state = sim.state_tuple                # (x, y, z, theta, psi, u, v, w, q, r)
        attitude = sim.attitude
        # odometry_velocity: over ground, relative to the water, or none (zeros).
        linear = self._sensed(state[5:8], attitude) or (0.0, 0.0, 0.0)
        return wire.odometry_message(stamp_ns, p['world_frame'], p['body_frame'], state[:3],
                                     attitude, linear, (0.0, state[8], state[9]))

    def _publish_state(self) -> None:
        """Publish /clock then odometry for the current simulation time."""
        t_ns = self.stamp_ns
        if self._clock_pub is not None:
            self._clock_pub.publish(wire.clock_message(t_ns))
        self._odom_pub.publish(self._odometry(t_ns))
        self._counters[SIMULATOR_ODOMETRY_PUBLISHED] += 1
        if self._lockstep is not None:
            # The steady clock of the answer timer (CLOCK_MONOTONIC), read without
            # building an rclpy Time.
            self._lockstep.published(t_ns, time.monotonic_ns())

    def _sample_trail(self) -> None:
        if self.sim_time_ns < self._next_trail_ns:
            return
        self._next_trail_ns = self.sim_time_ns + _ns(self._p['trajectory_period'])
        pose = PoseStamped()
        pose.header.stamp = conversions.nanoseconds_to_stamp(self.stamp_ns)
        pose.header.frame_id = self._p['world_frame']
        conversions.set_point(pose.pose.position, np.asarray(self._sim.position).tolist())
        conversions.set_quaternion(pose.pose.orientation,
                                   [float(c) for c in self._sim.attitude])
        self._trail.append(pose)
        self._trail_changed = True

    def _on_slow_timer(self) -> None:
        """1 Hz wall: trail, measured real-time factor, diagnostics."""
        try:
            self._slow_tick()
        except Exception as exc:  # noqa: B902 - a timer must never kill the node
            self._callback_error(exc)

    def _callback_error(self, exc: Exception) -> None:
        self._counters[SIMULATOR_CALLBACK_ERRORS] += 1
        self._limited.error('error', f'unexpected error: {exc!r}')

    def _slow_tick(self) -> None:
        now = time.monotonic()
        wall0, sim0 = self._rtf_mark
        if now > wall0:
            self._measured_rtf = (self.sim_time - sim0) / (now - wall0)
        self._rtf_mark = (now, self.sim_time)
        if self._trail_changed:
            self._trail_changed = False
            msg = Path()
            msg.header.stamp = conversions.nanoseconds_to_stamp(self.stamp_ns)
            msg.header.frame_id = self._p['world_frame']
            msg.poses = list(self._trail)
            self._trail_pub.publish(msg)
        self._publish_diagnostics()

    def _publish_diagnostics(self) -> None:
        lockstep = self._lockstep
        report = diagnostics.SimulatorReport(
            sim_time=self.sim_time, real_time_factor=self._measured_rtf,
            lockstep=lockstep is not None, holding=lockstep is not None and lockstep.holding,
            pitch_limited=bool(getattr(self._sim, 'pitch_limited', False)),
            last_rejection=self._last_reject, counters=self._counters,
            plant=self._p['plant'], odometry_velocity=self._p['odometry_velocity'],
            saturated=tuple(self._sim.saturation), saturation_steps=self.saturation_steps)
        msg = DiagnosticArray()
        msg.header.stamp = conversions.nanoseconds_to_stamp(self.stamp_ns)
        msg.status = [diagnostics.simulator_status(report, self.get_fully_qualified_name())]
        self._diag_pub.publish(msg)

    # ------------------------------------------------------------------ stepping

    def _free_period(self) -> float:
        rtf = float(self._p['real_time_factor'])
        if rtf <= 0.0 or not math.isfinite(rtf):
            return 0.0
        return 1.0 / (float(self._p['odom_rate']) * rtf)

    def _on_free_timer(self) -> None:
        try:
            self._advance()
            self._publish_state()
        except Exception as exc:  # noqa: B902 - a timer must never kill the node
            self._callback_error(exc)

    def _on_lockstep_timeout(self) -> None:
        try:
            self._lockstep_timeout()
        except Exception as exc:  # noqa: B902 - a timer must never kill the node
            self._callback_error(exc)

    def _lockstep_timeout(self) -> None:
        action = self._lockstep.timeout(time.monotonic_ns())
        if action is Action.REPUBLISH:
            # Hold: no guidance yet (or idle guidance); do not move the vehicle.
            self._counters['hold_republish'] += 1
            self._publish_state()
        elif action is Action.ADVANCE_ON_TIMEOUT:
            self._counters[SIMULATOR_LOCKSTEP_TIMEOUTS] += 1
            self._limited.warning(
                'lockstep_timeout',
                f'lockstep timeout at t={self.sim_time:.3f} s, using last command '
                f'({self._counters[SIMULATOR_LOCKSTEP_TIMEOUTS]} so far)')
            self._advance()
            self._publish_state()

    # ------------------------------------------------------------------ commands

    def _reject(self, counter: str, reason: str) -> None:
        self._counters[counter] += 1
        self._last_reject = reason
        self._limited.warning(
            counter, f'{reason}; keeping the last command ({self._counters[counter]} rejected)')

    def _check_attitude(self, frame: str, q: Tuple[float, ...]) -> Optional[str]:
        if frame and frame != self._p['world_frame']:
            return (f"desired_attitude in frame '{frame}', expected "
                    f"'{self._p['world_frame']}'")
        if not all(math.isfinite(c) for c in q):
            return 'desired_attitude quaternion is not finite'
        n = math.sqrt(sum(c * c for c in q))
        if abs(n - 1.0) > UNIT_TOLERANCE:
            return f'desired_attitude quaternion norm {n:.6g} is not 1'
        return None

    def _on_desired_attitude(self, msg: bytes) -> None:
        # The subscription is raw: serialised bytes (wire.py).
        try:
            try:
                sec, nanosec, frame, (x, y, z, w) = wire.read_quaternion_stamped(msg)
            except wire.WireError as exc:
                self._reject(SIMULATOR_REJECTED_ATTITUDES, f'desired_attitude: {exc}')
                return
            q = (w, x, y, z)
            reason = self._check_attitude(frame, q)
            if reason:
                self._reject(SIMULATOR_REJECTED_ATTITUDES, reason)
                return
            n = math.sqrt(w * w + x * x + y * y + z * z)
            q = (w / n, x / n, y / n, z / n)
            lockstep = self._lockstep
            if lockstep is None:
                self._command = q
                self._apply_command()
                return
            first = lockstep.holding
            if lockstep.answer(sec * 1_000_000_000 + nanosec) is Action.DROP:
                self._counters[SIMULATOR_DROPPED_ANSWERS] += 1
                return
            if first:
                self.get_logger().info(
                    f'lockstep: first answer at t={self.sim_time:.3f} s, running')
            self._command = q
            self._apply_command()
            self._advance()
            self._publish_state()
        except Exception as exc:  # noqa: B902 - a message must never kill the node
            self._reject(SIMULATOR_REJECTED_ATTITUDES, f'desired_attitude failed: {exc!r}')

    def _on_desired_surge(self, msg: Float64) -> None:
        u = float(msg.data)
        if not math.isfinite(u) or u < 0.0 or u > MAX_SURGE:
            self._reject(SIMULATOR_REJECTED_SURGES,
                         f'desired_surge {u} m/s outside [0, {MAX_SURGE}] or not finite')
            return
        self._surge_override = float(u)
        self._apply_command()

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response
                  ) -> Trigger.Response:
        try:
            return self._reset(response)
        except Exception as exc:  # noqa: B902 - a request must never kill the node
            self._callback_error(exc)
            response.success = False
            response.message = f'reset failed: {exc!r}'
            return response

    def _reset(self, response: Trigger.Response) -> Trigger.Response:
        self._reset_vehicle()
        self._trail.clear()
        self._trail_changed = True
        self._next_trail_ns = self.sim_time_ns
        self._counters['resets'] += 1
        if self._lockstep is not None:
            self._lockstep.rearm()
            self.get_logger().info(f'reset at t={self.sim_time:.3f} s; lockstep holding')
        self._publish_state()
        response.success = True
        response.message = f'reset to the initial state at t={self.sim_time:.3f} s'
        return response

    # ------------------------------------------------------------------ parameters

    def _apply_parameters(self, values: Dict[str, Any], changed: Sequence[str]) -> None:
        """Post-set: make accepted values live (validated by ``validate_parameters``)."""
        self._p = dict(values)
        if 'surge_speed' in changed:
            self._surge_override = None
        if any(name.startswith(('autopilot.', ACTUATOR_PREFIX)) or name == 'current_ned'
               for name in changed):
            # New gains / limits / current: a new core simulator, the vehicle state kept
            # (the actuators restart at its trim, the autopilot's integrators at zero).
            self._saturation_before = self.saturation_steps
            self._sim = make_simulator(values, np.asarray(self._sim.state, dtype=float))
            self._apply_command()
        elif 'surge_speed' in changed:
            self._apply_command()
        if 'odometry_velocity' in changed or 'current_ned' in changed:
            self._sensed = _velocity_feedback(values['odometry_velocity'],
                                              self._sim.current_ned)
        if 'trajectory_length' in changed:
            self._trail = collections.deque(self._trail,
                                            maxlen=int(values['trajectory_length']))
        if 'lockstep_timeout' in changed and self._lockstep is not None:
            self._lockstep.timeout_ns = _ns(values['lockstep_timeout'])
            self._step_timer.timer_period_ns = _ns(values['lockstep_timeout'])
        if 'real_time_factor' in changed and self._lockstep is None:
            self._step_timer.timer_period_ns = int(self._free_period() * 1e9)


def main(args: Optional[List[str]] = None) -> int:
    """Run the simulator node until Ctrl-C / SIGTERM; exit 2 on invalid parameters."""
    return runtime.run_node(SimulatorNode, names.SIMULATOR_NODE, args)


if __name__ == '__main__':
    sys.exit(main())
