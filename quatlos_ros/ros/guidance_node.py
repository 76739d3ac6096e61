"""
ROS 2 node ``guidance``: quaternion LOS path following on odometry (docs/DESIGN.md).

Event driven: every accepted ``odom`` message (nav_msgs/Odometry, pose in the world NED
frame, twist in the body FRD frame) gives one ``desired_attitude``
(geometry_msgs/QuaternionStamped) with the same stamp, plus ``guidance/track_errors``
(x along-track, y cross-track, z vertical-track, m), ``guidance/los_point`` and
``guidance/drift_estimate`` (x, y: the crab and vertical drift angles the law compensates,
rad, :func:`drift_angles`; z: 0), each only while someone listens. The odometry stamp
(sec + 1e-9 nanosec) is the time the laws with memory (``law`` ilos, alos) and the
command filter integrate on (MATH.md §8.5). A path
arrives on ``waypoints`` (nav_msgs/Path, reliable/volatile/depth 1, what ``ros2 topic pub``
sends); a valid one replaces the current path, an invalid one is rejected with a logged
reason and the current path is kept.

No guidance maths here: :class:`quatlos_ros.guidance.Guidance` does it. The node is the
wiring: parameters (:mod:`~quatlos_ros.ros.parameters`), QoS, messages
(:mod:`~quatlos_ros.ros.conversions`), clocks, logs; the staleness and stamp-order logic
is :class:`~quatlos_ros.ros.staleness.StalenessMonitor`, the statuses
:mod:`~quatlos_ros.ros.diagnostics`, the markers :mod:`~quatlos_ros.ros.markers`.

Output is withheld (no ``desired_attitude``) while idle (no path), while paused through
``guidance/enable`` and while odometry is stale: none valid for ``odom_timeout`` s of node
time (so ``use_sim_time`` works), or a node clock that has not moved for ``odom_timeout``
s of wall time since the last odometry (the simulator and its ``/clock`` are gone).
Diagnostics (``/diagnostics``, 1 Hz wall clock and on every state change) report the
state, the active segment (0-based), the law and its estimator states, and the counters.
Every ``GuidanceConfig`` field is a parameter of the same name, validated by the core and
live: a new ``law`` resets the estimates, new gains keep them (MATH.md §8.5), a new
``turn_radius`` rounds the current path anew.
"""

import math
import time
from typing import Any, Dict, List, Optional, Sequence, Tuple

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PointStamped
from geometry_msgs.msg import QuaternionStamped
from geometry_msgs.msg import Vector3Stamped
from nav_msgs.msg import Odometry
from nav_msgs.msg import Path
from rclpy.clock import Clock
from rclpy.clock import ClockType
from rclpy.node import Node
from std_srvs.srv import SetBool
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

from . import conversions
from . import diagnostics
from . import markers
from . import names
from . import parameters
from . import runtime
from . import wire
from .diagnostics import STATE_STALE
from .log_limiter import LogLimiter
from .staleness import OdometryVerdict
from .staleness import StalenessMonitor
from ..guidance.estimators import LAWS
from ..guidance.guidance import END_BEHAVIORS
from ..guidance.guidance import Guidance
from ..guidance.guidance import GuidanceConfig
from ..guidance.guidance import GuidanceOutput
from ..guidance.guidance import MODES
from ..guidance.guidance import REPRESENTATIONS
from ..guidance.path import PathRejected
from ..guidance.path import PathState

#: The guidance status name (moved to :mod:`quatlos_ros.ros.diagnostics`).
DIAGNOSTIC_NAME = diagnostics.GUIDANCE_STATUS_NAME

#: Stale check period (steady clock), s.
STALE_CHECK_PERIOD = 0.1
#: Diagnostics (and the path markers for late viewers) every this many timer ticks: 1 Hz.
DIAGNOSTICS_TICKS = 10
#: Log throttling for per-message problems, s.
LOG_THROTTLE = 5.0

_DEFAULTS = GuidanceConfig()
_CONFIG_FIELDS = GuidanceConfig.field_names()


def _spec_default(name: str) -> Any:
    value = getattr(_DEFAULTS, name)
    return float(value) if isinstance(value, (int, float)) and not isinstance(
        value, bool) else value


PARAMETERS: List[parameters.ParameterSpec] = [
    parameters.ParameterSpec(
        'mode', _spec_default('mode'),
        'LOS law: coupled (3-D heading and pitch), horizontal (heading only, level) or '
        'vertical (pitch only, heading on the segment azimuth)', choices=MODES),
    parameters.ParameterSpec(
        'lookahead_horizontal', _spec_default('lookahead_horizontal'),
        'Horizontal lookahead distance Delta_h of the LOS law', 'm', 0.01, 1.0e4),
    parameters.ParameterSpec(
        'lookahead_vertical', _spec_default('lookahead_vertical'),
        'Vertical lookahead distance Delta_v of the LOS law', 'm', 0.01, 1.0e4),
    parameters.ParameterSpec(
        'acceptance_radius', _spec_default('acceptance_radius'),
        'Radius of the sphere of acceptance around each waypoint', 'm', 0.01, 1.0e4,
        constraints='must stay below the shortest segment of the active path'),
    parameters.ParameterSpec(
        'compensate_sideslip', _spec_default('compensate_sideslip'),
        'Subtract the sideslip angle beta = atan2(v, u cos(theta) + w sin(theta)) from the '
        'desired heading'),
    parameters.ParameterSpec(
        'compensate_angle_of_attack', _spec_default('compensate_angle_of_attack'),
        'Add the angle of attack alpha = atan2(w, u) to the desired pitch'),
    parameters.ParameterSpec(
        'end_behavior', _spec_default('end_behavior'),
        'After the last waypoint: stop (hold the last course, level) or extrapolate (keep '
        'following the last segment)', choices=END_BEHAVIORS),
    parameters.ParameterSpec(
        'start_from_current_position', _spec_default('start_from_current_position'),
        "Prepend the vehicle's position to every new path"),
    parameters.ParameterSpec(
        'select_segment_by_projection', _spec_default('select_segment_by_projection'),
        'Start a new path on the segment the vehicle projects onto (a restarted node '
        'resumes where the vehicle is) instead of the first segment'),
    parameters.ParameterSpec(
        'representation', _spec_default('representation'),
        'quaternion (the trig-free law) or euler (the Euler law converted to a '
        'quaternion, for comparison)', choices=REPRESENTATIONS),
    parameters.ParameterSpec(
        'min_speed', _spec_default('min_speed'),
        'Below this speed sideslip and angle of attack are taken as zero', 'm/s',
        0.0, 100.0),
    parameters.ParameterSpec(
        'law', _spec_default('law'),
        "Guidance law: los (the paper's), ilos (integral LOS, MATH.md §8.1) or alos (adaptive "
        'LOS, MATH.md §8.2); switchable at run time: a change of law resets the estimates',
        choices=LAWS),
    parameters.ParameterSpec(
        'ilos_kappa_horizontal', _spec_default('ilos_kappa_horizontal'),
        'ILOS integral gain kappa_h of the cross-track integral (0: no integral action; '
        'kappa ~ gamma Delta^2 matches ALOS, MATH.md §8.6)', 'm/s', 0.0, 100.0),
    parameters.ParameterSpec(
        'ilos_kappa_vertical', _spec_default('ilos_kappa_vertical'),
        'ILOS integral gain kappa_v of the vertical-track integral (0: none)', 'm/s',
        0.0, 100.0),
    parameters.ParameterSpec(
        'alos_gamma_horizontal', _spec_default('alos_gamma_horizontal'),
        'ALOS adaptation gain gamma_h of the crab-angle estimate beta_hat (0: no '
        'adaptation)', '1/(m s)', 0.0, 10.0),
    parameters.ParameterSpec(
        'alos_gamma_vertical', _spec_default('alos_gamma_vertical'),
        'ALOS adaptation gain gamma_v of the vertical drift-angle estimate alpha_hat '
        '(0: none)', '1/(m s)', 0.0, 10.0),
    parameters.ParameterSpec(
        'alos_max_estimate', _spec_default('alos_max_estimate'),
        "Bound M of the ALOS estimates' smooth projection (MATH.md §8.3)", 'rad',
        0.001, 1.5, constraints='alos_max_estimate + alos_projection_margin < pi/2'),
    parameters.ParameterSpec(
        'alos_projection_margin', _spec_default('alos_projection_margin'),
        'Margin epsilon of the projection: |beta_hat|, |alpha_hat| <= M + epsilon', 'rad',
        1.0e-6, 1.5, constraints='alos_max_estimate + alos_projection_margin < pi/2'),
    parameters.ParameterSpec(
        'max_integration_step', _spec_default('max_integration_step'),
        'Longest step the estimators and the command filter integrate over between two '
        'odometry stamps, whatever the gap (MATH.md §8.5)', 's', 0.001, 60.0),
    parameters.ParameterSpec(
        'lookahead_horizontal_min', _spec_default('lookahead_horizontal_min'),
        'Delta_h,min of the time-varying lookahead (MATH.md §9.1)', 'm', 0.01, 1.0e4,
        constraints='at most lookahead_horizontal when lookahead_horizontal_decay > 0'),
    parameters.ParameterSpec(
        'lookahead_vertical_min', _spec_default('lookahead_vertical_min'),
        'Delta_v,min of the time-varying lookahead', 'm', 0.01, 1.0e4,
        constraints='at most lookahead_vertical when lookahead_vertical_decay > 0'),
    parameters.ParameterSpec(
        'lookahead_horizontal_decay', _spec_default('lookahead_horizontal_decay'),
        'gamma_Delta of the horizontal lookahead Delta_h(y_e) = (Delta_h - Delta_h,min) '
        'exp(-gamma_Delta y_e^2) + Delta_h,min; 0: constant lookahead_horizontal',
        '1/m^2', 0.0, 100.0),
    parameters.ParameterSpec(
        'lookahead_vertical_decay', _spec_default('lookahead_vertical_decay'),
        'gamma_Delta of the vertical lookahead, of z_e; 0: constant lookahead_vertical',
        '1/m^2', 0.0, 100.0),
    parameters.ParameterSpec(
        'turn_radius', _spec_default('turn_radius'),
        'Radius of the circular fillets that round the corners (MATH.md §9.2); 0: sharp '
        'corners', 'm', 0.0, 1.0e4,
        constraints='a fillet is capped at half the shorter adjacent leg'),
    parameters.ParameterSpec(
        'command_filter_bandwidth', _spec_default('command_filter_bandwidth'),
        'Bandwidth omega of the low-pass filter on the desired attitude (MATH.md §9.5); '
        '0: off', 'rad/s', 0.0, 100.0),
    parameters.ParameterSpec(
        'odom_timeout', 1.0,
        'Odometry older than this (node clock) stops the output: state odometry stale', 's',
        0.01, 3600.0),
    parameters.ParameterSpec(
        'world_frame', names.WORLD_FRAME,
        'Expected frame_id of odometry and paths (NED); empty accepts any frame and '
        'stamps the output in the odometry frame', read_only=True),
]


def drift_angles(out: GuidanceOutput, config: GuidanceConfig) -> Tuple[float, float]:
    """
    Return the drift angles the law compensates, (horizontal, vertical), rad.

    What ``guidance/drift_estimate`` carries (x, y): ALOS's estimates beta_hat and
    alpha_hat themselves; for ILOS the angles its integrals correct by on the path,
    atan(kappa_h y_int / Delta_h) and atan(kappa_v z_int / Delta_v) with the lookaheads in
    force, which settle on the same crab and drift angles (MATH.md §8.6); zeros for LOS.
    """
    e = out.drift_estimate
    if config.law == 'ilos':
        return (math.atan(config.ilos_kappa_horizontal * e.y_int / out.lookahead_horizontal),
                math.atan(config.ilos_kappa_vertical * e.z_int / out.lookahead_vertical))
    return (e.beta_hat, e.alpha_hat)


def _config_from(values: Dict[str, Any]) -> GuidanceConfig:
    return GuidanceConfig(**{name: values[name] for name in _CONFIG_FIELDS})


def _timeout_ns(values: Dict[str, Any]) -> int:
    return int(values['odom_timeout'] * 1e9)


def _timeout_reasons(values: Dict[str, Any]) -> List[str]:
    timeout = values['odom_timeout']
    if math.isfinite(timeout) and timeout > 0.0:
        return []
    return [f'odom_timeout must be a finite time > 0 s; got {timeout!r}']


def _check_start_values(values: Dict[str, Any]) -> List[str]:
    """Return why the start values are invalid (no path yet: the settings alone)."""
    return _config_from(values).validate() + _timeout_reasons(values)


class GuidanceNode(Node):
    """The ``guidance`` node; raises :class:`parameters.ParameterError` on invalid start values."""

    def __init__(self, **kwargs: Any) -> None:
        """Check the start parameters, build the guidance from them, wire the interface."""
        super().__init__(names.GUIDANCE_NODE, **kwargs)
        try:
            self._params = parameters.ValidatedParameters(self, PARAMETERS, _check_start_values)
        except parameters.ParameterError:
            self.destroy_node()
            raise
        values = self._params.values
        self._world_frame = values['world_frame']      # read-only
        # The core objects, from the accepted start values.
        self._guidance = Guidance(_config_from(values))
        self._staleness = StalenessMonitor(_timeout_ns(values), self._now_ns(),
                                           time.monotonic_ns())
        self._logger = self.get_logger()
        self._limited = LogLimiter(self._logger, LOG_THROTTLE)

        # State and counters (diagnostics).
        self._enabled = True
        self._last_position: Optional[Sequence[float]] = None
        self._last_output = None
        self._path_frame = ''
        self._odom_frame = ''
        self._reported = None              # (state, segment, enabled) last published
        self._last_rejection = ''
        self._last_rejection_wall = -math.inf
        self._last_odometry_rejection = ''
        self._rejected_odometry = 0
        self._rejected_paths = 0
        self._accepted_paths = 0
        self._callback_errors = 0
        self._last_marker_wall = -math.inf
        self._has_path = False
        self._path_markers: Optional[MarkerArray] = None   # cached per path

        # Pre-built output messages (reused: publish() serialises immediately).
        self._errors_msg = Vector3Stamped()
        self._los_msg = PointStamped()
        self._drift_msg = Vector3Stamped()

        # Interface.
        self._params.guard(self._apply_parameters, self._check_update)
        # No QoS event handlers on the publishers (runtime.no_publisher_events): each is
        # one more waitable in every wait-set build of the odometry path.
        qos, events = parameters.qos_default(), runtime.no_publisher_events()
        self._attitude_pub = self.create_publisher(
            QuaternionStamped, names.DESIRED_ATTITUDE, qos, event_callbacks=events)
        self._errors_pub = self.create_publisher(
            Vector3Stamped, names.TRACK_ERRORS, qos, event_callbacks=events)
        self._los_pub = self.create_publisher(
            PointStamped, names.LOS_POINT, qos, event_callbacks=events)
        self._drift_pub = self.create_publisher(
            Vector3Stamped, names.DRIFT_ESTIMATE, qos, event_callbacks=events)
        self._markers_pub = self.create_publisher(
            MarkerArray, names.MARKERS, qos, event_callbacks=events)
        self._diag_pub = self.create_publisher(
            DiagnosticArray, names.DIAGNOSTICS, qos, event_callbacks=events)
        # Odometry raw (wire.py): the fields are read straight from the serialised bytes.
        odom_sub = self.create_subscription(Odometry, names.ODOM, self._on_odometry,
                                            parameters.qos_odom(), raw=True)
        self._odom_topic = odom_sub.topic_name
        self.create_subscription(Path, names.WAYPOINTS, self._on_path, parameters.qos_waypoints())
        self.create_service(Trigger, names.RESET, self._on_reset)
        self.create_service(SetBool, names.ENABLE, self._on_enable)
        # One timer on the steady clock (with use_sim_time a dead simulator takes /clock
        # with it, and a node-clock timer would never fire to notice): the stale check
        # every tick, diagnostics every DIAGNOSTICS_TICKS. One timer, not two: every
        # entity in the wait set costs the executor time on every odometry message.
        self._ticks = 0
        self.create_timer(STALE_CHECK_PERIOD, self._on_timer,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))

        self._publish_diagnostics()
        cfg = self._guidance.config
        self._logger.info(
            f'guidance ready: law {cfg.law}, mode {cfg.mode}, representation '
            f'{cfg.representation}, lookahead {cfg.lookahead_horizontal:g}/'
            f'{cfg.lookahead_vertical:g} m, acceptance radius {cfg.acceptance_radius:g} m, '
            f'turn radius {cfg.turn_radius:g} m, world frame '
            f"'{self._world_frame or '(any)'}'")

    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    # ------------------------------------------------------------- parameters

    def _check_update(self, values: Dict[str, Any]) -> List[str]:
        """On-set: return why the guidance would refuse these values (no side effect)."""
        return self._guidance.check(_config_from(values)) + _timeout_reasons(values)

    def _apply_parameters(self, values: Dict[str, Any], changed: Sequence[str]) -> None:
        """Post-set: make the accepted values live."""
        self._guidance.configure(_config_from(values))
        self._staleness.timeout_ns = _timeout_ns(values)
        self._path_markers = None          # the spheres show the acceptance radius
        self._logger.info('parameters updated: ' + ', '.join(
            f'{name}={values[name]!r}' for name in changed))

    # --------------------------------------------------------------- odometry

    def _on_odometry(self, msg: bytes) -> None:
        try:
            self._handle_odometry(msg)
        except Exception as exc:  # a message must never kill the node
            self._callback_errors += 1
            self._limited.error('error:odometry', f'unexpected error on odometry: {exc!r}')

    def _reject_odometry(self, reason: str, key: str = 'odometry:invalid') -> None:
        self._rejected_odometry += 1
        self._last_odometry_rejection = reason
        self._limited.warning(key, f'rejected odometry: {reason}')

    def _handle_odometry(self, msg: bytes) -> None:
        # The latency-critical path: read once, check, step, publish desired_attitude first.
        # The subscription is raw: serialised bytes (wire.py).
        try:
            sec, nanosec, frame, _, pose, twist = wire.read_odometry(msg)
            position, velocity, attitude = conversions.check_odometry(pose, twist)
        except (wire.WireError, conversions.OdometryRejected) as exc:
            self._reject_odometry(str(exc))
            return
        world = self._world_frame
        if world and frame != world:
            self._reject_odometry(f"frame '{frame}' is not the world frame '{world}'",
                                  'odometry:frame')
            return
        # No clock read here: the stale check takes the arrival time at its next tick.
        verdict = self._staleness.on_odometry(sec * 1_000_000_000 + nanosec)
        if verdict is OdometryVerdict.OUT_OF_ORDER:
            self._limited.warning('odometry:out_of_order',
                                  'dropped odometry older than the last accepted one')
            return
        if verdict is OdometryVerdict.RESUMED:
            self._logger.info('odometry back: output resumed')
        self._last_position = position
        self._odom_frame = frame
        if not self._enabled:
            self._report_if_changed()
            return
        # The estimators and the command filter integrate on the odometry stamps.
        out = self._guidance.step(position, velocity, attitude, sec + 1e-9 * nanosec)
        if out is None:
            self._report_if_changed()
            return
        out_frame = world or frame
        # desired_attitude as bytes (wire.py), like the odometry it answers
        self._attitude_pub.publish(wire.quaternion_stamped_message(sec, nanosec, out_frame,
                                                                   out.quaternion))
        # The rest only when someone listens (a publish costs about 10 us).
        if self._errors_pub.get_subscription_count():
            err = self._errors_msg
            err.header.stamp.sec, err.header.stamp.nanosec = sec, nanosec
            err.header.frame_id = out_frame
            conversions.set_vector3(err.vector, (out.along_track_error,
                                                 out.cross_track_error,
                                                 out.vertical_track_error))
            self._errors_pub.publish(err)
        if self._los_pub.get_subscription_count():
            los_msg = self._los_msg
            los_msg.header.stamp.sec, los_msg.header.stamp.nanosec = sec, nanosec
            los_msg.header.frame_id = out_frame
            conversions.set_point(los_msg.point, out.los_point)
            self._los_pub.publish(los_msg)
        if self._drift_pub.get_subscription_count():
            drift = self._drift_msg
            drift.header.stamp.sec, drift.header.stamp.nanosec = sec, nanosec
            drift.header.frame_id = out_frame
            conversions.set_vector3(drift.vector, drift_angles(
                out, self._guidance.config) + (0.0,))
            self._drift_pub.publish(drift)
        self._last_output = out
        if out.switched:
            if out.state is PathState.COMPLETE:
                self._logger.info('path complete')
            else:
                self._logger.info(f'segment {out.segment + 1} of {out.num_segments}')
        self._report_if_changed()
        now = time.monotonic()
        if now - self._last_marker_wall >= markers.MARKER_PERIOD:
            self._last_marker_wall = now
            if self._markers_pub.get_subscription_count():
                self._markers_pub.publish(markers.dynamic_markers(
                    Time(sec=sec, nanosec=nanosec), out_frame, position,
                    *markers.active_track(out), out.los_point))

    # ------------------------------------------------------------------ paths

    def _on_path(self, msg: Path) -> None:
        try:
            self._handle_path(msg)
        except Exception as exc:  # a message must never kill the node
            self._callback_errors += 1
            self._limited.error('error:waypoints', f'unexpected error on waypoints: {exc!r}')

    def _reject_path(self, reason: str) -> None:
        self._rejected_paths += 1
        self._last_rejection = reason
        self._last_rejection_wall = time.monotonic()
        # Rate-limited (a flood of bad paths must not flood the log); every reason is in
        # the diagnostics, published at once.
        self._limited.warning('path:' + reason.split(':', 1)[0],
                              f'rejected path: {reason}; keeping the current path '
                              f'({self._rejected_paths} rejected so far)')
        self._publish_diagnostics()

    def _handle_path(self, msg: Path) -> None:
        try:
            waypoints, frame = conversions.path_to_waypoints(msg)
        except ValueError as exc:
            self._reject_path(f'wrong frame: {exc}')
            return
        world = self._world_frame
        if world and frame != world:
            shown = frame or '(empty)'
            self._reject_path(f"wrong frame: path frame_id '{shown}' is not the world "
                              f"frame '{world}'")
            return
        try:
            warnings = self._guidance.set_path(waypoints, self._last_position)
        except PathRejected as exc:
            self._reject_path(f'{exc.reason}: {exc}')
            return
        for warning in warnings:
            self._logger.warning(f'path: {warning}')
        self._accepted_paths += 1
        self._path_frame = frame
        self._last_output = None
        self._has_path = True
        self._path_markers = None
        num_waypoints = len(self._guidance.waypoints)
        self._logger.info(f'accepted path with {num_waypoints} waypoints '
                          f'({num_waypoints - 1} segments)')
        self._publish_path_markers()
        self._publish_diagnostics()

    # --------------------------------------------------------------- services

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        try:
            self._guidance.reset()
            self._staleness.reset()
            self._last_output = None
            self._has_path = False
            self._markers_pub.publish(markers.delete_all())
            self._logger.info('reset: path dropped, idle')
            self._publish_diagnostics()
            response.success = True
            response.message = 'path dropped, idle'
        except Exception as exc:  # a request must never kill the node
            self._callback_errors += 1
            response.success = False
            response.message = f'reset failed: {exc!r}'
        return response

    def _on_enable(self, request: SetBool.Request, response: SetBool.Response) -> SetBool.Response:
        try:
            self._enabled = bool(request.data)
            text = 'output enabled' if self._enabled else 'output paused'
            self._logger.info(text)
            self._publish_diagnostics()
            response.success = True
            response.message = text
        except Exception as exc:  # a request must never kill the node
            self._callback_errors += 1
            response.success = False
            response.message = f'enable failed: {exc!r}'
        return response

    # ------------------------------------------------------------- timer

    def _on_timer(self) -> None:
        self._check_stale()
        self._ticks += 1
        if self._ticks >= DIAGNOSTICS_TICKS:
            self._ticks = 0
            self._on_diagnostics_timer()

    def _check_stale(self) -> None:
        try:
            now_ns = self._now_ns()
            if not self._staleness.check(now_ns, time.monotonic_ns()):
                return
            if self._staleness.received:
                age = self._staleness.age_ns(now_ns) * 1e-9
                self._logger.warning(f'no valid odometry for {age:.2f} s: output stopped '
                                     '(odometry stale)')
            else:
                self._logger.warning(f"no odometry on '{self._odom_topic}' yet "
                                     '(state: odometry stale)')
            self._publish_diagnostics()
        except Exception as exc:  # never let a timer kill the node
            self._callback_errors += 1
            self._limited.error('error:stale', f'unexpected error in the stale check: {exc!r}')

    def _on_diagnostics_timer(self) -> None:
        try:
            self._publish_diagnostics()
            self._publish_path_markers()   # late-joining viewers get the path too
        except Exception as exc:  # never let a timer kill the node
            self._callback_errors += 1
            self._limited.error('error:diagnostics',
                                f'unexpected error publishing diagnostics: {exc!r}')

    # ------------------------------------------------------------ diagnostics

    @property
    def state(self) -> str:
        """Return the reported state: idle, following, complete or odometry stale."""
        if self._staleness.stale:
            return STATE_STALE
        return self._guidance.state.value

    def _report_key(self) -> tuple:
        progress = self._guidance.progress
        return (self.state, progress.segment if progress else -1, self._enabled)

    def _report_if_changed(self) -> None:
        if self._report_key() != self._reported:
            self._publish_diagnostics()

    def diagnostic_status(self) -> DiagnosticStatus:
        """Build the current ``DiagnosticStatus`` (name 'quatlos_ros: guidance')."""
        staleness = self._staleness
        age_ns = staleness.age_ns(self._now_ns()) if staleness.received else None
        report = diagnostics.GuidanceReport(
            state=self.state, path_state=self._guidance.state.value, enabled=self._enabled,
            progress=self._guidance.progress, accepted_paths=self._accepted_paths,
            rejected_paths=self._rejected_paths, last_rejection=self._last_rejection,
            seconds_since_rejection=time.monotonic() - self._last_rejection_wall,
            rejected_odometry=self._rejected_odometry,
            last_odometry_rejection=self._last_odometry_rejection,
            out_of_order_odometry=staleness.out_of_order,
            callback_errors=self._callback_errors,
            last_parameter_refusal=self._params.last_refusal,
            odometry_age=None if age_ns is None else age_ns * 1e-9,
            last_output=self._last_output, law=self._guidance.config.law,
            drift_estimate=self._guidance.drift_estimate)
        return diagnostics.guidance_status(report, self.get_fully_qualified_name())

    def _publish_diagnostics(self) -> None:
        status = self.diagnostic_status()
        self._reported = self._report_key()
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [status]
        self._diag_pub.publish(msg)

    # ---------------------------------------------------------------- markers

    def _marker_frame(self) -> str:
        return self._world_frame or self._path_frame or self._odom_frame or names.WORLD_FRAME

    def _publish_path_markers(self) -> None:
        """Publish the path and waypoint markers (built once per path, only if watched)."""
        if not self._has_path or not self._markers_pub.get_subscription_count():
            return
        if self._path_markers is None:
            self._path_markers = markers.path_markers(
                self._guidance.waypoints, self._marker_frame(),
                self._guidance.config.acceptance_radius, self._guidance.flown_path())
        self._markers_pub.publish(self._path_markers)


def main(args: Optional[List[str]] = None) -> int:
    """Run the guidance node until Ctrl-C / SIGTERM; return the process exit code."""
    return runtime.run_node(GuidanceNode, names.GUIDANCE_NODE, args)


if __name__ == '__main__':
    raise SystemExit(main())
