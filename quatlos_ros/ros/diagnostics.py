"""
The ``/diagnostics`` statuses of the two nodes: key names, levels, messages.

Every key a node publishes is a constant here; the demo, the tests and any tool read the
values through these names, never through repeated strings. The strings themselves are
part of the interface (recorded bags, dashboards) and do not change: the guidance keys
are words with spaces, the simulator's are snake_case, as they always were.

The nodes collect their state into a :class:`GuidanceReport` / :class:`SimulatorReport`
(plain values) and :func:`guidance_status` / :func:`simulator_status` turn it into a
``diagnostic_msgs/DiagnosticStatus``: level, message and the key/value pairs.
"""

from dataclasses import dataclass, field
from typing import Dict, Mapping, Optional, Sequence

from diagnostic_msgs.msg import DiagnosticStatus
from diagnostic_msgs.msg import KeyValue

from ..guidance.estimators import DriftEstimate
from ..guidance.estimators import NO_ESTIMATE
from ..guidance.guidance import GuidanceOutput
from ..guidance.path import PathProgress

# ----------------------------------------------------------------- guidance node

#: Status name of the guidance node (one per process; hardware_id is the node's name).
GUIDANCE_STATUS_NAME = 'quatlos_ros: guidance'

#: State values beyond the path states (idle, following, complete).
STATE_STALE = 'odometry stale'
STATE_REJECTED = 'rejected path'

#: How long (s, wall) a path rejection keeps the guidance level at WARN.
REJECTION_WARN_DURATION = 10.0

GUIDANCE_STATE = 'state'
GUIDANCE_PATH_STATE = 'path state'
GUIDANCE_OUTPUT = 'output'
GUIDANCE_ACTIVE_SEGMENT = 'active segment'
GUIDANCE_NUM_SEGMENTS = 'num segments'
GUIDANCE_DISTANCE_TO_GO = 'distance to go'
GUIDANCE_LAST_REJECTION_REASON = 'last rejection reason'
GUIDANCE_ACCEPTED_PATHS = 'accepted paths'
GUIDANCE_REJECTED_PATHS = 'rejected paths'
GUIDANCE_REJECTED_ODOMETRY = 'rejected odometry'
GUIDANCE_LAST_ODOMETRY_REJECTION_REASON = 'last odometry rejection reason'
GUIDANCE_OUT_OF_ORDER_ODOMETRY = 'out-of-order odometry'
GUIDANCE_CALLBACK_ERRORS = 'callback errors'
GUIDANCE_LAST_PARAMETER_REFUSAL = 'last parameter refusal'
GUIDANCE_ODOMETRY_AGE = 'odometry age'
GUIDANCE_CROSS_TRACK_ERROR = 'cross-track error'
GUIDANCE_VERTICAL_TRACK_ERROR = 'vertical-track error'
#: The law in force (los, ilos, alos) and its estimator states (MATH.md §8.5), always
#: present: zeros for the states a law does not have.
GUIDANCE_LAW = 'law'
GUIDANCE_CRAB_ANGLE_ESTIMATE = 'crab angle estimate'            # ALOS beta_hat, rad
GUIDANCE_VERTICAL_DRIFT_ESTIMATE = 'vertical drift estimate'    # ALOS alpha_hat, rad
GUIDANCE_CROSS_TRACK_INTEGRAL = 'cross-track integral'          # ILOS y_int, s
GUIDANCE_VERTICAL_TRACK_INTEGRAL = 'vertical-track integral'    # ILOS z_int, s
#: Whether the last output was on a corner fillet (MATH.md §9.3), with the track errors.
GUIDANCE_ON_FILLET = 'on fillet'

# ---------------------------------------------------------------- simulator node

#: Status name of the simulator: '<node fqn>: simulator'.
SIMULATOR_STATUS_SUFFIX = ': simulator'

SIMULATOR_SIM_TIME = 'sim_time'
SIMULATOR_REAL_TIME_FACTOR = 'real_time_factor'
SIMULATOR_LOCKSTEP = 'lockstep'
SIMULATOR_HOLDING = 'holding'
SIMULATOR_LOCKSTEP_TIMEOUTS = 'lockstep_timeouts'
SIMULATOR_REJECTED_ATTITUDES = 'rejected_attitudes'
SIMULATOR_REJECTED_SURGES = 'rejected_surges'
SIMULATOR_DROPPED_ANSWERS = 'dropped_answers'
SIMULATOR_ODOMETRY_PUBLISHED = 'odometry_published'
SIMULATOR_CALLBACK_ERRORS = 'callback_errors'
SIMULATOR_PITCH_LIMITED = 'pitch_limited'
SIMULATOR_LAST_REJECTION = 'last_rejection'

SIMULATOR_PLANT = 'plant'
SIMULATOR_ODOMETRY_VELOCITY = 'odometry_velocity'
#: Per actuator (``quatlos_ros.sim.vehicle.ACTUATOR_NAMES``): whether the autopilot's
#: last command was clipped at the actuator's limit, and the physics steps it was since
#: the start or the last sim/reset.
SIMULATOR_THRUST_SATURATED = 'thrust_saturated'
SIMULATOR_RUDDER_SATURATED = 'rudder_saturated'
SIMULATOR_STERN_PLANE_SATURATED = 'stern_plane_saturated'
SIMULATOR_THRUST_SATURATED_STEPS = 'thrust_saturated_steps'
SIMULATOR_RUDDER_SATURATED_STEPS = 'rudder_saturated_steps'
SIMULATOR_STERN_PLANE_SATURATED_STEPS = 'stern_plane_saturated_steps'
#: The saturation keys in ``ACTUATOR_NAMES`` order.
SIMULATOR_SATURATED = (SIMULATOR_THRUST_SATURATED, SIMULATOR_RUDDER_SATURATED,
                       SIMULATOR_STERN_PLANE_SATURATED)
SIMULATOR_SATURATED_STEPS = (SIMULATOR_THRUST_SATURATED_STEPS,
                             SIMULATOR_RUDDER_SATURATED_STEPS,
                             SIMULATOR_STERN_PLANE_SATURATED_STEPS)

#: The simulator's event counters published as they are (key = counter name).
SIMULATOR_COUNTERS = (SIMULATOR_LOCKSTEP_TIMEOUTS, SIMULATOR_REJECTED_ATTITUDES,
                      SIMULATOR_REJECTED_SURGES, SIMULATOR_DROPPED_ANSWERS,
                      SIMULATOR_ODOMETRY_PUBLISHED, SIMULATOR_CALLBACK_ERRORS)


def _status(level: bytes, name: str, message: str, hardware_id: str,
            values: Mapping[str, str]) -> DiagnosticStatus:
    return DiagnosticStatus(level=level, name=name, message=message, hardware_id=hardware_id,
                            values=[KeyValue(key=k, value=v) for k, v in values.items()])


def _flag(value: bool) -> str:
    return 'true' if value else 'false'


@dataclass(frozen=True)
class GuidanceReport:
    """
    What the guidance node reports, as plain values.

    ``state``: idle, following, complete or :data:`STATE_STALE`; ``path_state``: the
    path manager's own; ``seconds_since_rejection``: wall time since the last refused
    path (inf: none); ``odometry_age``: node-clock s since the last odometry (None
    before the first); ``law`` and ``drift_estimate``: the law in force and its
    estimator states (MATH.md §8).
    """

    state: str
    path_state: str
    enabled: bool
    progress: Optional[PathProgress] = None
    accepted_paths: int = 0
    rejected_paths: int = 0
    last_rejection: str = ''
    seconds_since_rejection: float = float('inf')
    rejected_odometry: int = 0
    last_odometry_rejection: str = ''
    out_of_order_odometry: int = 0
    callback_errors: int = 0
    last_parameter_refusal: str = ''
    odometry_age: Optional[float] = None
    last_output: Optional[GuidanceOutput] = None
    law: str = ''
    drift_estimate: DriftEstimate = NO_ESTIMATE


def guidance_status(report: GuidanceReport, hardware_id: str) -> DiagnosticStatus:
    """
    Build the guidance status (name :data:`GUIDANCE_STATUS_NAME`).

    WARN while odometry is stale and for :data:`REJECTION_WARN_DURATION` s after a
    refused path (the message then names the reason), else OK.
    """
    r = report
    level = DiagnosticStatus.OK
    message = r.state
    if r.state == STATE_STALE:
        level = DiagnosticStatus.WARN
        message = 'odometry stale: no output'
    elif not r.enabled:
        message = f'{r.state}, output paused'
    if r.seconds_since_rejection < REJECTION_WARN_DURATION:
        level = DiagnosticStatus.WARN
        message = f'{message}; {STATE_REJECTED}: {r.last_rejection}'
    progress = r.progress
    values = {
        GUIDANCE_STATE: r.state,
        GUIDANCE_PATH_STATE: r.path_state,
        GUIDANCE_OUTPUT: 'enabled' if r.enabled else 'paused',
        GUIDANCE_ACTIVE_SEGMENT: str(progress.segment) if progress else '',
        GUIDANCE_NUM_SEGMENTS: str(progress.num_segments) if progress else '0',
        GUIDANCE_DISTANCE_TO_GO: f'{progress.distance_to_go:.3f}' if progress else '',
        GUIDANCE_LAST_REJECTION_REASON: r.last_rejection,
        GUIDANCE_ACCEPTED_PATHS: str(r.accepted_paths),
        GUIDANCE_REJECTED_PATHS: str(r.rejected_paths),
        GUIDANCE_REJECTED_ODOMETRY: str(r.rejected_odometry),
        GUIDANCE_LAST_ODOMETRY_REJECTION_REASON: r.last_odometry_rejection,
        GUIDANCE_OUT_OF_ORDER_ODOMETRY: str(r.out_of_order_odometry),
        GUIDANCE_CALLBACK_ERRORS: str(r.callback_errors),
        GUIDANCE_LAST_PARAMETER_REFUSAL: r.last_parameter_refusal,
        GUIDANCE_ODOMETRY_AGE: f'{r.odometry_age:.3f}' if r.odometry_age is not None else '',
        GUIDANCE_LAW: r.law,
        GUIDANCE_CRAB_ANGLE_ESTIMATE: f'{r.drift_estimate.beta_hat:.6f}',
        GUIDANCE_VERTICAL_DRIFT_ESTIMATE: f'{r.drift_estimate.alpha_hat:.6f}',
        GUIDANCE_CROSS_TRACK_INTEGRAL: f'{r.drift_estimate.y_int:.6f}',
        GUIDANCE_VERTICAL_TRACK_INTEGRAL: f'{r.drift_estimate.z_int:.6f}',
    }
    if r.last_output is not None:
        values[GUIDANCE_CROSS_TRACK_ERROR] = f'{r.last_output.cross_track_error:.3f}'
        values[GUIDANCE_VERTICAL_TRACK_ERROR] = f'{r.last_output.vertical_track_error:.3f}'
        values[GUIDANCE_ON_FILLET] = _flag(r.last_output.turning)
    return _status(level, GUIDANCE_STATUS_NAME, message, hardware_id, values)


@dataclass(frozen=True)
class SimulatorReport:
    """
    What the simulator node reports, as plain values.

    ``sim_time`` s, ``real_time_factor`` measured; ``counters`` keyed by the names in
    :data:`SIMULATOR_COUNTERS` (missing: 0); ``saturated`` and ``saturation_steps`` per
    actuator in ``ACTUATOR_NAMES`` order (empty: not reported).
    """

    sim_time: float
    real_time_factor: float
    lockstep: bool
    holding: bool
    pitch_limited: bool = False
    last_rejection: str = ''
    counters: Mapping[str, int] = field(default_factory=dict)
    plant: str = ''
    odometry_velocity: str = ''
    saturated: Sequence[bool] = ()
    saturation_steps: Sequence[int] = ()


def simulator_status_name(node_fqn: str) -> str:
    """Return the simulator status name for the node's fully qualified name."""
    return node_fqn + SIMULATOR_STATUS_SUFFIX


def simulator_status(report: SimulatorReport, node_fqn: str) -> DiagnosticStatus:
    """
    Build the simulator status (name ``<node_fqn>: simulator``).

    WARN once any lockstep timeout or rejected attitude was counted, else OK.
    """
    r = report
    counts = {name: int(r.counters.get(name, 0)) for name in SIMULATOR_COUNTERS}
    warn = counts[SIMULATOR_LOCKSTEP_TIMEOUTS] or counts[SIMULATOR_REJECTED_ATTITUDES]
    if r.lockstep and r.holding:
        message = 'lockstep: holding, waiting for the first desired_attitude'
    elif r.lockstep:
        message = 'lockstep: running'
    else:
        message = 'running'
    values: Dict[str, str] = {
        SIMULATOR_SIM_TIME: f'{r.sim_time:.3f}',
        SIMULATOR_REAL_TIME_FACTOR: f'{r.real_time_factor:.3f}',
        SIMULATOR_LOCKSTEP: _flag(r.lockstep),
        SIMULATOR_HOLDING: _flag(r.lockstep and r.holding),
        SIMULATOR_LOCKSTEP_TIMEOUTS: str(counts[SIMULATOR_LOCKSTEP_TIMEOUTS]),
        SIMULATOR_REJECTED_ATTITUDES: str(counts[SIMULATOR_REJECTED_ATTITUDES]),
        SIMULATOR_REJECTED_SURGES: str(counts[SIMULATOR_REJECTED_SURGES]),
        SIMULATOR_DROPPED_ANSWERS: str(counts[SIMULATOR_DROPPED_ANSWERS]),
        SIMULATOR_ODOMETRY_PUBLISHED: str(counts[SIMULATOR_ODOMETRY_PUBLISHED]),
        SIMULATOR_CALLBACK_ERRORS: str(counts[SIMULATOR_CALLBACK_ERRORS]),
        SIMULATOR_PITCH_LIMITED: _flag(r.pitch_limited),
        SIMULATOR_LAST_REJECTION: r.last_rejection,
        SIMULATOR_PLANT: r.plant,
        SIMULATOR_ODOMETRY_VELOCITY: r.odometry_velocity,
    }
    for key, flag in zip(SIMULATOR_SATURATED, r.saturated):
        values[key] = _flag(flag)
    for key, steps in zip(SIMULATOR_SATURATED_STEPS, r.saturation_steps):
        values[key] = str(int(steps))
    level = DiagnosticStatus.WARN if warn else DiagnosticStatus.OK
    return _status(level, simulator_status_name(node_fqn), message, node_fqn, values)
