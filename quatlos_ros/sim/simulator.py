"""
The simulated AUV: on-board autopilot + 5-DOF vehicle model, fixed-step RK4 (MATH.md §7).

:class:`AUVSimulator` is the vehicle behind the same small interface the ROS
``simulator_node`` uses: ``set_command(q_d, u_d)``, ``step()``, ``advance(duration)``.
A closed-loop runner drives it through the fast path: :attr:`AUVSimulator.state_tuple`,
:attr:`AUVSimulator.attitude`, :attr:`AUVSimulator.last_tau_tuple` (no copies),
:meth:`AUVSimulator.set_command_unchecked` and ``step(n)``.
"""

import math
import operator
from typing import Optional, Sequence, Tuple

import numpy as np

from quatlos_ros.guidance import quaternion
from quatlos_ros.sim import vehicle
from quatlos_ros.sim.autopilot import Autopilot, AutopilotGains, Saturation
from quatlos_ros.sim.current import CurrentSchedule
from quatlos_ros.sim.vehicle import finite_vector, VehicleParameters


def checked_rate(rate: float, what: str) -> float:
    """Return ``rate`` (Hz) as a float; ``ValueError`` naming ``what`` unless finite, > 0."""
    try:
        value = float(rate)
    except (TypeError, ValueError):
        value = math.nan
    if isinstance(rate, bool) or not (math.isfinite(value) and value > 0.0):
        raise ValueError(f'{what} must be a finite rate > 0 Hz, got {rate!r}')
    return value


def checked_initial_state(state: Sequence[float], params: VehicleParameters,
                          what: str = 'initial_state') -> Tuple[float, ...]:
    """Return a state ``[x, y, z, theta, psi, u, v, w, q, r]`` as floats, pitch in bounds."""
    s0 = finite_vector(state, vehicle.STATE_SIZE,
                       f'{what} [x, y, z, theta, psi, u, v, w, q, r]')
    if abs(s0[3]) >= params.max_pitch:
        raise ValueError(f'{what}: pitch {s0[3]!r} rad is beyond the pitch bound '
                         f'{params.max_pitch!r} rad')
    return s0


class AUVSimulator:
    """
    One simulated AUV: on-board autopilot + 5-DOF model, fixed-step RK4.

    Parameters
    ----------
    params
        vehicle parameters (default REMUS 100, :func:`quatlos_ros.sim.vehicle.remus100`;
        another plant by name: ``vehicle.plant(name)``).
    gains
        autopilot gains and command limits (default :class:`AutopilotGains`).
    current_ned
        ocean current, NED m/s (constant, or at t = 0 with ``current_schedule``).
    current_schedule
        optional breakpoints ``(t s, north, east, down m/s)`` of a current changing in
        time (:class:`quatlos_ros.sim.current.CurrentSchedule`: linear from
        ``current_ned`` at 0 s, held after the last); None: constant.
    initial_state
        state vector ``[x, y, z, theta, psi, u, v, w, q, r]`` (default: at rest at the
        origin, level, heading north).
    physics_rate
        Hz; autopilot and RK4 both run once per physics step.

    Until :meth:`set_command` is called the autopilot holds the initial attitude with a
    surge set-point of 0 m/s.

    """

    def __init__(self, params: Optional[VehicleParameters] = None,
                 gains: Optional[AutopilotGains] = None,
                 current_ned: Sequence[float] = (0.0, 0.0, 0.0),
                 initial_state: Optional[Sequence[float]] = None,
                 physics_rate: float = 50.0,
                 current_schedule: Optional[Sequence[Sequence[float]]] = None) -> None:
        """Create the simulator; ``ValueError`` on any invalid argument."""
        self.params = params if params is not None else vehicle.remus100()
        self.gains = gains if gains is not None else AutopilotGains()
        rate = checked_rate(physics_rate, 'physics_rate')
        self.physics_rate = rate
        self.dt = 1.0 / rate
        self.current_ned = finite_vector(current_ned, 3, 'current_ned')
        self._current = CurrentSchedule(self.current_ned, current_schedule)
        if initial_state is None:
            initial_state = np.zeros(vehicle.STATE_SIZE)
        s0 = checked_initial_state(initial_state, self.params)
        s0 = s0[:4] + (vehicle.wrap_angle(s0[4]),) + s0[5:]
        self._initial = s0
        self._model = vehicle.model(self.params)
        self._autopilot = Autopilot(self.gains, self.params)
        self.reset()

    # ------------------------------------------------------------------ control

    def reset(self) -> None:
        """Return to the initial state, time 0, default command, counters cleared."""
        self._state = self._initial
        self._steps = 0
        # actuator positions (thrust N, rudder rad, stern_plane rad): a straight run's trim
        self._tau = tuple(vehicle.trim_actuators(self.params, self._initial))
        self._actuator_command = self._tau
        self._limit_count = 0
        self._autopilot.reset()
        self._attitude = vehicle.attitude_quaternion(self._state)
        self._q_desired = self._attitude
        self._surge_setpoint = 0.0

    def set_command(self, q_desired: Sequence[float], surge_setpoint: float) -> None:
        """
        Set the autopilot's desired attitude (w, x, y, z) and surge set-point (m/s).

        ``q_desired`` is normalised. ``ValueError`` (and the previous command kept) for a
        zero or non-finite quaternion or a non-finite surge set-point.
        """
        try:
            q = tuple(float(c) for c in q_desired)
        except (TypeError, ValueError):
            raise ValueError(f'q_desired must be 4 numbers (w, x, y, z), got {q_desired!r}'
                             ) from None
        if len(q) != 4:
            raise ValueError(f'q_desired must have 4 components (w, x, y, z), got {len(q)}')
        q = quaternion.normalize(q)   # ValueError on zero / non-finite
        u_d = float(surge_setpoint)
        if not math.isfinite(u_d):
            raise ValueError(f'surge_setpoint must be finite, got {surge_setpoint!r}')
        self._q_desired = q
        self._surge_setpoint = u_d
        self._autopilot.set_reference(q)

    def set_command_unchecked(self, q_desired: quaternion.Quaternion,
                              surge_setpoint: float) -> None:
        """
        Set the command as given, without checks or normalisation (the hot-loop path).

        For callers that already hold a unit quaternion ``(w, x, y, z)`` as a tuple of 4
        floats and a finite surge set-point (m/s), e.g. the closed-loop runner, which
        normalises the guidance output once per guidance step. Anything else corrupts
        the run silently: use :meth:`set_command` otherwise.
        """
        self._q_desired = q_desired
        self._surge_setpoint = surge_setpoint
        self._autopilot.set_reference(q_desired)

    def step(self, n: int = 1) -> None:
        """Advance ``n`` (>= 0) physics steps: each the autopilot, actuators, then RK4."""
        n = operator.index(n)
        if n < 0:
            raise ValueError(f'n must be >= 0 physics steps, got {n}')
        self._run(n)

    def advance(self, duration: float) -> int:
        """Advance ``duration`` seconds (rounded to whole physics steps); return the steps."""
        d = float(duration)
        if not (math.isfinite(d) and d >= 0.0):
            raise ValueError(f'duration must be finite and >= 0 s, got {duration!r}')
        n = int(round(d * self.physics_rate))
        self._run(n)
        return n

    def _run(self, n: int) -> None:
        """Advance ``n`` physics steps (the hot loop: plain floats, locals only)."""
        if n <= 0:
            return
        current = self._current
        if current.constant:
            step = self._model.stepper(self.current_ned)   # still-water step if no current
            current_at = None
        else:
            step = self._model.step
            current_at = current.at
        control = self._autopilot.update_fast
        from_yaw_pitch = quaternion.from_yaw_pitch
        cn, ce, cd = self.current_ned
        dt = self.dt
        k = self._steps
        qd = self._q_desired
        ud = self._surge_setpoint
        s = self._state
        att = self._attitude
        act = self._tau
        cmd = self._actuator_command
        limits = 0
        for i in range(k, k + n):
            if current_at is not None:
                cn, ce, cd = current_at(i * dt)     # held over the step (MATH.md §7.8)
            cmd = control(att, s[5], s[8], s[9], qd, ud, dt)
            s, act, limited = step(s, act, cmd, cn, ce, cd, dt)
            if limited:
                limits += 1
            att = from_yaw_pitch(s[4], s[3])
        self._state = s
        self._attitude = att
        self._tau = act
        self._actuator_command = cmd
        self._steps += n
        self._limit_count += limits

    # ------------------------------------------------------------------ read-out

    @property
    def time(self) -> float:
        """Return the simulation time since the last reset, s."""
        return self._steps * self.dt

    @property
    def current(self) -> Tuple[float, float, float]:
        """Return the ocean current at the present time, NED m/s."""
        return self._current.at(self.time)

    @property
    def steps(self) -> int:
        """Return the number of physics steps since the last reset."""
        return self._steps

    @property
    def state(self) -> np.ndarray:
        """Return a copy of the state ``[x, y, z, theta, psi, u, v, w, q, r]``."""
        return np.array(self._state)

    def set_state(self, state: Sequence[float]) -> None:
        """Overwrite the vehicle state (the autopilot integrator is kept)."""
        s = finite_vector(state, vehicle.STATE_SIZE, 'state')
        self._state = s[:4] + (vehicle.wrap_angle(s[4]),) + s[5:]
        self._attitude = vehicle.attitude_quaternion(self._state)

    @property
    def state_tuple(self) -> Tuple[float, ...]:
        """Return the state ``(x, y, z, theta, psi, u, v, w, q, r)`` itself (immutable)."""
        return self._state

    @property
    def position(self) -> np.ndarray:
        """Return the NED position, m, shape (3,)."""
        return np.array(self._state[:3])

    @property
    def attitude(self) -> quaternion.Quaternion:
        """Return the attitude quaternion ``q_z(psi) ⊗ q_y(theta)``, (w, x, y, z), w >= 0."""
        return self._attitude

    @property
    def body_velocity(self) -> np.ndarray:
        """Return the body linear velocity (u, v, w) over ground (m/s), shape (3,)."""
        return np.array(self._state[5:8])

    @property
    def nu(self) -> np.ndarray:
        """Return ``nu = (u, v, w, q, r)`` (m/s, rad/s), shape (5,)."""
        return np.array(self._state[5:])

    @property
    def ned_velocity(self) -> np.ndarray:
        """Return the NED velocity over ground (m/s), shape (3,)."""
        return vehicle.ned_velocity(self._state)

    @property
    def last_tau(self) -> np.ndarray:
        """Return the actuator positions ``(thrust N, rudder rad, stern_plane rad)``."""
        return np.array(self._tau)

    @property
    def last_tau_tuple(self) -> Tuple[float, float, float]:
        """Return the actuator positions (thrust N, rudder rad, stern plane rad) as a tuple."""
        return self._tau

    @property
    def actuators(self) -> vehicle.Controls:
        """Return the actuator positions after the last step (thrust N, fins rad)."""
        return vehicle.Controls(*self._tau)

    @property
    def actuator_command(self) -> vehicle.Controls:
        """Return the autopilot's last command (thrust N, fins rad), before the lag."""
        return vehicle.Controls(*self._actuator_command)

    @property
    def saturation(self) -> Saturation:
        """Return which actuators the autopilot's last command saturated."""
        return self._autopilot.saturated

    @property
    def saturation_counts(self) -> Tuple[int, int, int]:
        """Return per actuator (thrust, rudder, stern_plane) the saturated steps since reset."""
        return tuple(self._autopilot.saturation_counts)

    @property
    def command(self) -> Tuple[quaternion.Quaternion, float]:
        """Return the command in force: ``(q_desired, surge_setpoint)``."""
        return self._q_desired, self._surge_setpoint

    @property
    def pitch_limited(self) -> bool:
        """Return True if the pitch bound was hit since the last reset."""
        return self._limit_count > 0

    @property
    def pitch_limit_count(self) -> int:
        """Return how many physics steps ended on the pitch bound since the last reset."""
        return self._limit_count

    @property
    def autopilot(self) -> Autopilot:
        """Return the on-board autopilot; read it, the simulator drives it."""
        return self._autopilot
