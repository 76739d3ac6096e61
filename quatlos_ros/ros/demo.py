"""
``demo``: run a mission end to end on real ROS 2 processes and write its results.

Starts ``guidance_node`` and ``simulator_node`` as processes (the console scripts next to
this interpreter; no launch files) in lockstep (the simulator waits for the attitude
answering each odometry stamp, publishes ``/clock``; the guidance runs on
``use_sim_time``), waits until they discover each other, sends the mission on
``waypoints`` (reliable, volatile — what ``ros2 topic pub`` sends), prints a progress line
(waypoint k of N, simulation time, real-time factor), detects completion from the
guidance diagnostics (state ``complete``) and writes to ``--out`` (default ``out``):

- ``summary.json``: completed, waypoints, RMS / max cross-track and vertical-track error
  after convergence (and on the straight parts of the legs), simulation and wall time,
  real-time factor, lockstep timeouts, message counts;
- ``mission.png``: the run (``quatlos_ros.sim.plotting``);
- ``recording.mcap``: odom, desired_attitude, guidance/track_errors, guidance/markers,
  sim/trajectory, waypoints and /diagnostics (``ros2 bag`` / Foxglove readable, see
  :mod:`quatlos_ros.ros.recording`; the package's Foxglove layout shows it);
- ``logs/``: the two nodes' output.

Exit code 0 iff the mission completed, or when Ctrl-C / SIGTERM stopped the run
(summary.json then says ``interrupted``; :mod:`quatlos_ros.ros.signals`); 1 for a failed
mission, 2 for an unreadable mission file. The child processes are always stopped by PID
(SIGINT, then SIGKILL after a timeout), also on error or Ctrl-C.

``--mission`` takes a path or the name of a mission of the package (``mission_square``);
the file format is :mod:`quatlos_ros.sim.mission_file`'s. ``--current N E D`` (m/s) and
``--odometry-velocity ground|water|none`` set the simulator's ``current_ned`` and
``odometry_velocity``.

``--compare-laws`` flies the mission once per guidance law (``los``, ``ilos``, ``alos``:
three lockstep runs of the same two nodes, each in its own namespace, every other setting
at its default) in a cross current (default 0.35 m/s from the west, across the survey's
north-south lines) that the odometry does not show (default ``water``), and writes
``<law>/`` (each run's summary.json, mission.png, recording.mcap, logs) and
``compare_laws.png`` (tracks and track errors side by side), ``compare_laws.md`` and
``compare_laws.json`` (RMS / max cross-track and vertical-track error per law) to
``--out``; exit 0 iff every run completed.
"""

import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import time
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from . import loopback
from . import names
from . import processes
from . import signals
from ..guidance.estimators import LAWS
from ..guidance.guidance import Guidance
from ..guidance.guidance import GuidanceConfig
from ..guidance.path import PathRejected
from ..sim.config import VELOCITY_FEEDBACKS
from ..sim.mission_file import find_mission
from ..sim.mission_file import load_mission
from ..sim.mission_file import MissionFileError

#: Wall time the demo waits for the two nodes to discover each other, s.
DISCOVERY_TIMEOUT = 30.0
#: Re-publication period of the mission until the guidance reports following, s.
REPUBLISH_PERIOD = 1.0
MAX_PUBLISH_ATTEMPTS = 20
DEFAULT_MISSION = 'mission_default'
#: summary.json's reason when Ctrl-C / SIGTERM stopped the run.
INTERRUPTED = 'interrupted'
#: --compare-laws: the laws, and the default current (NED m/s) and odometry velocity.
COMPARE_CURRENT = (0.0, 0.35, 0.0)
COMPARE_ODOMETRY_VELOCITY = 'water'
COMPARE_FILES = ('compare_laws.png', 'compare_laws.md', 'compare_laws.json')


def default_mission_path() -> str:
    """Return config/mission_default.yaml from the installed share folder or the source."""
    return find_mission(DEFAULT_MISSION)


def _executable(name: str) -> str:
    """Return the console script ``name`` next to this interpreter (else on PATH)."""
    here = os.path.join(os.path.dirname(sys.executable), name)
    if os.path.isfile(here) and os.access(here, os.X_OK):
        return here
    found = shutil.which(name)
    if found is None:
        raise FileNotFoundError(f'console script {name!r} not found next to '
                                f'{sys.executable} nor on PATH (pip install the package)')
    return found


def _loopback_environment() -> Dict[str, str]:
    """Keep DDS on 127.0.0.1 for this process and its children (:mod:`.loopback`)."""
    loopback.add_ament_prefix(loopback.apply_loopback(os.environ))
    env = dict(os.environ)
    env['PYTHONUNBUFFERED'] = '1'
    return env


def start_process(argv: List[str], log_path: str, env: Dict[str, str]) -> subprocess.Popen:
    """Start a child in its own session, output to ``log_path``."""
    with open(log_path, 'wb') as log:
        return subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=log,
                                stderr=subprocess.STDOUT, env=env, start_new_session=True)


class _Run:
    """The demo's own node: discovery, mission publication, recording, progress."""

    def __init__(self, mission: Dict[str, Any], out: str, recorder: Any,
                 namespace: str = '') -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import QuaternionStamped, Vector3Stamped
        from nav_msgs.msg import Odometry, Path
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

        from . import diagnostics
        from . import parameters
        from .runtime import PrivateNode

        self._private = PrivateNode('quatlos_demo', namespace or None)
        self.node = self._private.node
        self.mission = mission
        self.recorder = recorder
        self.topics = names
        self.keys = diagnostics
        # Deep queues: the recorder must not lose a burst while it writes the MCAP file.
        deep = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
        self.waypoint_qos = parameters.qos_waypoints()
        self.path_type = Path
        self.waypoint_pub = self.node.create_publisher(Path, names.WAYPOINTS,
                                                       self.waypoint_qos)
        self.odom_sub = self.node.create_subscription(Odometry, names.ODOM, self._on_odom,
                                                      deep)
        self.node.create_subscription(QuaternionStamped, names.DESIRED_ATTITUDE,
                                      self._on_attitude, deep)
        self.node.create_subscription(Vector3Stamped, names.TRACK_ERRORS,
                                      self._on_errors, deep)
        self.node.create_subscription(DiagnosticArray, names.DIAGNOSTICS,
                                      self._on_diagnostics, deep)
        # Recorded only: the 3-D view of the Foxglove layout, the drift estimate.
        from visualization_msgs.msg import MarkerArray
        for msg_type, topic in ((MarkerArray, names.MARKERS), (Path, names.TRAJECTORY),
                                (Vector3Stamped, names.DRIFT_ESTIMATE)):
            self.node.create_subscription(
                msg_type, topic,
                lambda msg, topic=topic: self._record(topic, msg, _first_stamp(msg)), deep)
        # Recorded streams (sim time s, values).
        # Recorded streams keyed by stamp (ns; the lockstep hold republishes stamp 0):
        self.odom: Dict[int, List[float]] = {}      # x, y, z, qw, qx, qy, qz, u, v, w, p, q, r
        self.attitude: Dict[int, List[float]] = {}  # qw, qx, qy, qz
        self.errors: Dict[int, List[float]] = {}    # x_e, y_e, z_e
        self.segments: List[List[int]] = []         # [stamp ns, active segment] from diagnostics
        self.guidance_settings: Dict[str, Any] = {}
        self.state = ''
        self.segment = -1
        self.num_segments = 0
        self.complete_time: Optional[float] = None
        self.complete_wall: Optional[float] = None
        self.sim_values_ns = -1
        self.following_seen = False
        self.sim_values: Dict[str, str] = {}
        self.last_sim_ns = 0
        # Diagnostics are told apart by the reporting node (hardware_id = its full name).
        ns = self.node.get_namespace().rstrip('/')
        self.guidance_fqn = f'{ns}/{names.GUIDANCE_NODE}'
        self.simulator_fqn = f'{ns}/{names.SIMULATOR_NODE}'

    # -------------------------------------------------------------- callbacks

    def _record(self, name: str, msg: Any, stamp: Any) -> int:
        # Log time = the message's simulation-time stamp (playback at the run's pace);
        # unstamped messages get the latest odometry time. Only odometry moves the clock.
        ns = stamp.sec * 1_000_000_000 + stamp.nanosec
        if name == self.topics.ODOM:
            self.last_sim_ns = max(self.last_sim_ns, ns)
        elif ns <= 0:
            ns = self.last_sim_ns
        if self.recorder is not None:
            self.recorder.write(self.node.resolve_topic_name(name), msg, ns)
        return ns

    def _on_odom(self, msg: Any) -> None:
        ns = self._record(self.topics.ODOM, msg, msg.header.stamp)
        p = msg.pose.pose.position
        o = msg.pose.pose.orientation
        v = msg.twist.twist.linear
        w = msg.twist.twist.angular
        self.odom[ns] = [p.x, p.y, p.z, o.w, o.x, o.y, o.z, v.x, v.y, v.z, w.x, w.y, w.z]

    def _on_attitude(self, msg: Any) -> None:
        ns = self._record(self.topics.DESIRED_ATTITUDE, msg, msg.header.stamp)
        q = msg.quaternion
        self.attitude[ns] = [q.w, q.x, q.y, q.z]

    def _on_errors(self, msg: Any) -> None:
        ns = self._record(self.topics.TRACK_ERRORS, msg, msg.header.stamp)
        e = msg.vector
        self.errors[ns] = [e.x, e.y, e.z]

    def _on_diagnostics(self, msg: Any) -> None:
        ns = self._record(self.topics.DIAGNOSTICS, msg, msg.header.stamp)
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            if status.hardware_id == self.simulator_fqn:
                self.sim_values = values
                self.sim_values_ns = ns
            elif status.hardware_id == self.guidance_fqn and self.keys.GUIDANCE_STATE in values:
                self.state = values[self.keys.GUIDANCE_STATE]
                try:
                    self.segment = int(values.get(self.keys.GUIDANCE_ACTIVE_SEGMENT) or -1)
                    self.num_segments = int(values.get(self.keys.GUIDANCE_NUM_SEGMENTS) or 0)
                except ValueError:
                    pass
                if self.segment >= 0:
                    self.segments.append([ns, self.segment])
                if self.state == 'following':
                    self.following_seen = True
                if self.state == 'complete' and self.complete_time is None:
                    self.complete_time = ns * 1e-9      # the guidance's (simulation) clock
                    self.complete_wall = time.monotonic()

    # -------------------------------------------------------------- steps

    def spin(self, seconds: float) -> None:
        """Spin the demo node for about ``seconds`` s."""
        self._private.spin_once(seconds)

    def publish_mission(self) -> None:
        """Publish the mission path once (and record it)."""
        from . import conversions
        msg = conversions.waypoints_to_path(self.mission['waypoints'],
                                            self.mission['frame_id'])
        self.waypoint_pub.publish(msg)
        if self.recorder is not None:
            self.recorder.write(self.node.resolve_topic_name(self.topics.WAYPOINTS), msg,
                                self.last_sim_ns)

    def discovered(self) -> bool:
        """Return whether guidance and simulator are up and connected to each other."""
        t = self.topics
        n = self.node
        return (self.waypoint_pub.get_subscription_count() >= 1
                and self.odom_sub.get_publisher_count() >= 1
                and n.count_subscribers(t.ODOM) >= 2
                and n.count_publishers(t.DESIRED_ATTITUDE) >= 1
                and n.count_subscribers(t.DESIRED_ATTITUDE) >= 2)

    def fetch_guidance_settings(self, timeout: float = 3.0) -> None:
        """Read the guidance node's settings (every GuidanceConfig field), bounded wait."""
        from rcl_interfaces.srv import GetParameters
        wanted = list(GuidanceConfig.field_names())
        client = self.node.create_client(GetParameters,
                                         f'{self.guidance_fqn}/get_parameters')
        try:
            if not client.wait_for_service(timeout_sec=timeout):
                return
            future = client.call_async(GetParameters.Request(names=wanted))
            deadline = time.monotonic() + timeout
            while not future.done() and time.monotonic() < deadline:
                self.spin(0.05)
            if future.done() and future.result() is not None:
                from rclpy.parameter import parameter_value_to_python
                for name, value in zip(wanted, future.result().values):
                    self.guidance_settings[name] = parameter_value_to_python(value)
        finally:
            self.node.destroy_client(client)

    def close(self) -> None:
        """Destroy the node and shut the private context down."""
        self._private.close()


def _first_stamp(msg: Any) -> Any:
    """Return a Path's header stamp, or a MarkerArray's first marker's (zero if empty)."""
    if hasattr(msg, 'markers'):
        from builtin_interfaces.msg import Time
        return msg.markers[0].header.stamp if msg.markers else Time()
    return msg.header.stamp


def _progress(run: _Run, wall0: float, n_waypoints: int) -> str:
    t_sim = run.last_sim_ns * 1e-9
    wall = max(time.monotonic() - wall0, 1e-9)
    if run.state == 'complete':
        k = n_waypoints
    elif run.segment >= 0:
        k = min(run.segment + 2, n_waypoints)
    else:
        k = 1
    return (f'waypoint {k} of {n_waypoints} | {run.state or "starting":>9} | '
            f'sim {t_sim:7.1f} s | real-time factor {t_sim / wall:6.1f}x')


def _series(streams: Dict[int, List[float]], width: int,
            t_end_ns: Optional[int] = None) -> np.ndarray:
    """Return a stamp-keyed stream as an array [t (s), values...] sorted by time."""
    rows = [[ns * 1e-9] + values for ns, values in sorted(streams.items())
            if t_end_ns is None or ns <= t_end_ns]
    return np.asarray(rows, dtype=float).reshape(-1, width + 1)


def mission_result(run: _Run, mission: Dict[str, Any], wall_time: float = 0.0) -> Any:
    """
    Build a :class:`quatlos_ros.sim.missions.MissionResult` from the recorded streams.

    Samples are the odometry stamps answered by the guidance (odometry, desired attitude
    and track errors share their stamp), up to completion. The active segment comes from
    the guidance diagnostics (the last report at or before each sample); signals that do
    not travel over ROS (actuator forces, LOS point, distance to go) are NaN. Its
    ``track_error_metrics()`` are summary.json's error figures, computed as for a
    ROS-free run.
    """
    from ..sim.missions import MissionResult
    t_end_ns = (int(round(run.complete_time * 1e9)) if run.complete_time is not None
                else None)
    stamps = sorted(ns for ns in run.odom.keys() & run.attitude.keys() & run.errors.keys()
                    if t_end_ns is None or ns <= t_end_ns)
    odom = np.asarray([run.odom[ns] for ns in stamps], dtype=float).reshape(-1, 13)
    att = np.asarray([run.attitude[ns] for ns in stamps], dtype=float).reshape(-1, 4)
    err = np.asarray([run.errors[ns] for ns in stamps], dtype=float).reshape(-1, 3)
    t = np.asarray(stamps, dtype=float) * 1e-9
    segments = np.zeros(len(stamps), dtype=int)
    if run.segments:
        seg = np.asarray(run.segments, dtype=np.int64)
        order = np.argsort(seg[:, 0], kind='stable')
        seg = seg[order]
        idx = np.searchsorted(seg[:, 0], np.asarray(stamps, dtype=np.int64), side='right')
        segments = np.where(idx > 0, seg[np.maximum(idx - 1, 0), 1], 0)
    nan = np.full(len(stamps), np.nan)
    duration = float(t[-1] - t[0]) if len(t) else 0.0
    waypoints = np.asarray(mission['waypoints'], dtype=float)
    return MissionResult(
        t=t, position=odom[:, 0:3], attitude=odom[:, 3:7],
        velocity=np.column_stack([odom[:, 7:10], odom[:, 11:13]]),
        desired_attitude=att, cross_track_error=err[:, 1],
        vertical_track_error=err[:, 2], along_track_error=err[:, 0],
        active_segment=segments, los_point=np.full((len(stamps), 3), np.nan),
        distance_to_go=nan, tau=np.full((len(stamps), 3), np.nan),
        waypoints=waypoints,
        completed=run.complete_time is not None, completion_time=run.complete_time,
        duration=duration, wall_time=float(wall_time), pitch_limit_count=0,
        settings=dict(run.guidance_settings, source='ROS demo (guidance_node + '
                      'simulator_node, lockstep)', mission=mission['name']),
        flown_path=flown_path(run.guidance_settings, waypoints,
                              odom[0, 0:3] if len(odom) else None))


def flown_path(settings: Dict[str, Any], waypoints: np.ndarray,
               position: Optional[Sequence[float]]) -> Optional[np.ndarray]:
    """
    Return the path the guidance flew, (M, 3) NED m (fillets drawn), or None.

    The library's (``Guidance.flown_path()``) on the guidance node's settings as read
    from it (``settings``: GuidanceConfig fields), with the path set from ``position``.
    """
    fields = GuidanceConfig.field_names()
    try:
        guidance = Guidance(GuidanceConfig(**{k: settings[k] for k in fields
                                              if k in settings}))
        guidance.set_path(waypoints, position)
    except (ValueError, PathRejected):
        return None
    return guidance.flown_path()


def write_plot(run: _Run, mission: Dict[str, Any], path: str,
               wall_time: float = 0.0) -> Optional[str]:
    """Write the mission PNG; return None on success, else the reason it failed."""
    try:
        import matplotlib
        matplotlib.use('Agg')
        from ..sim import plotting
        result = mission_result(run, mission, wall_time)
        plotting.plot_mission(result, path, title=f"quatlos_ros demo: {mission['name']} "
                              '(guidance_node + simulator_node, lockstep)')
        return None
    except Exception as exc:  # noqa: B902 - the plot must not lose the run's results
        try:
            _fallback_plot(run, mission, path)
            return f'plotting.plot_mission failed ({exc!r}); wrote a basic plot'
        except Exception as exc2:  # noqa: B902
            return f'no plot: {exc!r}; {exc2!r}'


def _fallback_plot(run: _Run, mission: Dict[str, Any], path: str) -> None:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    result = mission_result(run, mission)
    result.time = result.t
    result.error_time = result.t
    wp = result.waypoints
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.5))
    axes[0].plot(wp[:, 1], wp[:, 0], 'o--', color='0.5', label='path')
    axes[0].plot(result.position[:, 1], result.position[:, 0], label='vehicle')
    axes[0].set_xlabel('east [m]')
    axes[0].set_ylabel('north [m]')
    axes[0].set_aspect('equal', adjustable='datalim')
    axes[0].legend()
    axes[1].plot(result.time, result.position[:, 2], label='depth')
    axes[1].invert_yaxis()
    axes[1].set_xlabel('time [s]')
    axes[1].set_ylabel('depth z [m]')
    axes[2].plot(result.error_time, result.cross_track_error, label='cross-track y_e')
    axes[2].plot(result.error_time, result.vertical_track_error, label='vertical z_e')
    axes[2].set_xlabel('time [s]')
    axes[2].set_ylabel('error [m]')
    axes[2].legend()
    fig.suptitle(f"quatlos_ros demo: {mission['name']}")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def parse_args(argv: Optional[Sequence[str]]) -> argparse.Namespace:
    """Parse the command line."""
    parser = argparse.ArgumentParser(
        prog='demo', description='Run a quatlos_ros mission on guidance_node + '
        'simulator_node (lockstep) and write summary.json, mission.png, recording.mcap.')
    parser.add_argument('--out', default='out', help='output folder (default: out)')
    parser.add_argument('--mission', default=None,
                        help='mission file, or the name of a package mission such as '
                        'mission_square (default: mission_default)')
    parser.add_argument('--timeout', type=float, default=300.0,
                        help='wall-time limit of the whole run, s (default: 300)')
    parser.add_argument('--quiet', action='store_true', help='no progress line')
    parser.add_argument('--namespace', default='',
                        help='run the two nodes (and their /clock) in this namespace, so '
                        'that several demos can share a ROS domain (default: the root)')
    parser.add_argument('--current', type=float, nargs=3, metavar=('N', 'E', 'D'),
                        default=None, help="ocean current, NED m/s (the simulator's "
                        'current_ned; default: none, with --compare-laws '
                        f'{" ".join(f"{c:g}" for c in COMPARE_CURRENT)})')
    parser.add_argument('--odometry-velocity', choices=VELOCITY_FEEDBACKS, default=None,
                        help="the velocity odometry carries (the simulator's "
                        'odometry_velocity; default: ground, with --compare-laws '
                        f'{COMPARE_ODOMETRY_VELOCITY}: the current is unseen)')
    parser.add_argument('--compare-laws', action='store_true',
                        help='fly the mission with each law (' + ', '.join(LAWS) + ') in '
                        'a cross current and write compare_laws.png, .md and .json')
    return parser.parse_args(argv)


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Run the demo; return 0 iff the mission completed or the run was stopped by a signal."""
    stop = signals.StopSignals()
    try:
        return _main(parse_args(_without_ros_args(sys.argv[1:] if argv is None else argv)),
                     stop)
    finally:
        stop.release()


def _namespace_args(namespace: str) -> List[str]:
    """Return the ROS arguments that move a node and its /clock into ``namespace``."""
    if not namespace:
        return []
    ns = '/' + namespace.strip('/')
    return ['-r', f'__ns:={ns}', '-r', f'{names.CLOCK}:={ns}{names.CLOCK}']


def _without_ros_args(argv: Sequence[str]) -> List[str]:
    """Drop ``--ros-args ...`` (``ros2 launch`` adds them to every process it runs)."""
    from rclpy.utilities import remove_ros_args
    return remove_ros_args(['demo'] + list(argv))[1:]


def _main(args: argparse.Namespace, stop: signals.StopSignals) -> int:
    try:
        mission = load_mission(find_mission(args.mission or DEFAULT_MISSION))
    except MissionFileError as exc:
        print(f'demo: cannot use the mission: {exc}', file=sys.stderr)
        return 2
    for warning in mission['warnings']:
        print(f'demo: {warning}', file=sys.stderr)
    out = os.path.abspath(args.out)
    if args.compare_laws:
        return compare_laws(mission, out, args, stop)
    simulator = {}
    if args.current is not None:
        simulator['current_ned'] = list(args.current)
    if args.odometry_velocity is not None:
        simulator['odometry_velocity'] = args.odometry_velocity
    summary, _ = fly(mission, out, args, stop, simulator_params=simulator)
    _print_summary(summary, out)
    # Stopped by Ctrl-C / SIGTERM: a clean exit, like the nodes (summary.json says so).
    return 0 if summary['completed'] or stop.requested else 1


def _parameter_args(params: Dict[str, Any]) -> List[str]:
    """Return ``-p name:=value`` for each of ``params`` (bools, numbers, lists, strings)."""
    def text(value: Any) -> str:
        if isinstance(value, bool):
            return 'true' if value else 'false'
        if isinstance(value, (list, tuple)):
            return '[' + ', '.join(text(v) for v in value) + ']'
        return repr(float(value)) if isinstance(value, (int, float)) else str(value)
    args: List[str] = []
    for name, value in params.items():
        args += ['-p', f'{name}:={text(value)}']
    return args


def fly(mission: Dict[str, Any], out: str, args: argparse.Namespace,
        stop: signals.StopSignals, *, guidance_params: Optional[Dict[str, Any]] = None,
        simulator_params: Optional[Dict[str, Any]] = None,
        namespace: Optional[str] = None) -> Tuple[Dict[str, Any], Any]:
    """
    Fly ``mission`` once on the two node processes; write its results to ``out``.

    ``guidance_params`` / ``simulator_params`` are given to the nodes on top of the demo's
    own (lockstep, ``/clock``, ``use_sim_time``); ``namespace`` (default ``--namespace``)
    moves both and their ``/clock``. Writes summary.json, mission.png, recording.mcap and
    logs/; returns the summary and the run as a
    :class:`~quatlos_ros.sim.missions.MissionResult` (None if the nodes never ran).
    """
    namespace = args.namespace if namespace is None else namespace
    os.makedirs(os.path.join(out, 'logs'), exist_ok=True)
    env = _loopback_environment()
    from .recording import McapRecorder
    recorder = McapRecorder(os.path.join(out, 'recording.mcap'))
    children: List[subprocess.Popen] = []
    run: Optional[_Run] = None
    wall_start = time.monotonic()
    outcome = {'completed': False, 'reason': 'not started'}
    run_wall0 = wall_start
    try:
        guidance = ([_executable('guidance_node'), '--ros-args', '-p', 'use_sim_time:=true']
                    + _parameter_args(guidance_params or {}) + _namespace_args(namespace))
        simulator = ([_executable('simulator_node'), '--ros-args', '-p', 'lockstep:=true',
                      '-p', 'publish_clock:=true'] + _parameter_args(simulator_params or {})
                     + _namespace_args(namespace))
        children.append(start_process(guidance, os.path.join(out, 'logs', 'guidance.log'),
                                      env))
        children.append(start_process(simulator,
                                      os.path.join(out, 'logs', 'simulator.log'), env))
        run = _Run(mission, out, recorder, namespace)
        outcome = _execute(run, mission, children, args, wall_start, stop)
        run_wall0 = outcome.pop('_run_wall0', wall_start)
    except Exception as exc:  # noqa: B902 - report, clean up, exit non-zero
        outcome = {'completed': False, 'reason': f'error: {exc!r}'}
    finally:
        for proc in reversed(children):     # the simulator first: no lockstep timeouts
            processes.stop_process(proc)
        if run is not None:
            try:
                run.close()
            except Exception:  # noqa: B902
                pass
        recorder.close()
    if stop.requested:
        outcome = {'completed': False, 'reason': INTERRUPTED}
    wall_end = time.monotonic()
    if not args.quiet:
        print(flush=True)
    summary = _summary(run, mission, outcome, out, wall_start, run_wall0, wall_end, recorder)
    summary['simulator_parameters'] = dict(simulator_params or {})
    result = None
    if run is not None:
        wall = summary.get('mission_wall_time_s') or 0.0
        plot_problem = write_plot(run, mission, os.path.join(out, 'mission.png'), wall)
        summary['plot'] = 'mission.png' if os.path.isfile(
            os.path.join(out, 'mission.png')) else None
        if plot_problem:
            summary['plot_note'] = plot_problem
        result = mission_result(run, mission, wall)
    with open(os.path.join(out, 'summary.json'), 'w', encoding='utf-8') as f:
        json.dump(summary, f, indent=2)
        f.write('\n')
    return summary, result


def compare_laws(mission: Dict[str, Any], out: str, args: argparse.Namespace,
                 stop: signals.StopSignals) -> int:
    """
    Fly ``mission`` with each law in a cross current; write the comparison to ``out``.

    One :func:`fly` per law of :data:`~quatlos_ros.guidance.estimators.LAWS`, in
    ``out/<law>/`` and the namespace ``<--namespace>/<law>``; then compare_laws.png
    (:func:`quatlos_ros.sim.plotting.plot_compare_laws`), compare_laws.md and
    compare_laws.json. Return the exit code: 0 iff every run completed (or a signal
    stopped them), else 1.
    """
    current = list(args.current if args.current is not None else COMPARE_CURRENT)
    velocity = args.odometry_velocity or COMPARE_ODOMETRY_VELOCITY
    simulator = {'current_ned': current, 'odometry_velocity': velocity}
    base = args.namespace.strip('/')
    summaries: Dict[str, Dict[str, Any]] = {}
    results: Dict[str, Any] = {}
    for law in LAWS:
        if stop.requested:
            break
        if not args.quiet:
            print(f'demo --compare-laws: {law}', flush=True)
        summary, result = fly(mission, os.path.join(out, law), args, stop,
                              guidance_params={'law': law}, simulator_params=simulator,
                              namespace=f'{base}/{law}' if base else law)
        _print_summary(summary, os.path.join(out, law))
        summaries[law] = summary
        if result is not None:
            results[law] = result
    table = compare_table(mission, summaries, results, current, velocity)
    with open(os.path.join(out, 'compare_laws.json'), 'w', encoding='utf-8') as f:
        json.dump(table, f, indent=2)
        f.write('\n')
    with open(os.path.join(out, 'compare_laws.md'), 'w', encoding='utf-8') as f:
        f.write(compare_markdown(table))
    title = (f"quatlos_ros demo --compare-laws: {mission['name']}, current "
             f'{_vector_text(current)} m/s (NED), odometry velocity {velocity}')
    plot_problem = None
    try:
        from ..sim import plotting
        plotting.plot_compare_laws(list(results.values()), list(results),
                                   os.path.join(out, 'compare_laws.png'), title=title)
    except Exception as exc:  # noqa: B902 - the table must not be lost with the plot
        plot_problem = f'no compare_laws.png: {exc!r}'
        print(f'demo: {plot_problem}', file=sys.stderr)
    print(compare_markdown(table), end='', flush=True)
    completed = len(summaries) == len(LAWS) and all(
        s['completed'] for s in summaries.values())
    return 0 if (completed and plot_problem is None) or stop.requested else 1


def _vector_text(values: Sequence[float]) -> str:
    return '(' + ', '.join(f'{v:g}' for v in values) + ')'


#: The figures of the comparison table: key, column title. Over the whole run (every
#: sample to completion: a law that never converges, as plain LOS in an unseen current,
#: is measured like the others), and on the samples at least STEADY_ALONG_TRACK m along
#: the active segment (the straight part of each leg, once the turn has settled).
COMPARE_FIGURES = (('cross_track_error', 'cross-track'),
                   ('vertical_track_error', 'vertical-track'),
                   ('steady_cross_track_error', 'steady cross-track'),
                   ('steady_vertical_track_error', 'steady vertical-track'))


def compare_figures(result: Any) -> Dict[str, Dict[str, Any]]:
    """Return the :data:`COMPARE_FIGURES` of one run, each ``{'rms', 'max', 'samples'}`` (m)."""
    from ..sim.missions import error_statistics
    steady = np.asarray(result.along_track_error) >= result.steady_along_track
    y_e = np.asarray(result.cross_track_error)
    z_e = np.asarray(result.vertical_track_error)
    return {'cross_track_error': error_statistics(y_e),
            'vertical_track_error': error_statistics(z_e),
            'steady_cross_track_error': error_statistics(y_e[steady]),
            'steady_vertical_track_error': error_statistics(z_e[steady])}


def compare_table(mission: Dict[str, Any], summaries: Dict[str, Dict[str, Any]],
                  results: Dict[str, Any], current: Sequence[float],
                  velocity: str) -> Dict[str, Any]:
    """Return compare_laws.json: the setting and, per law, its run's track-error figures."""
    from ..sim.missions import STEADY_ALONG_TRACK
    laws = {}
    for law, s in summaries.items():
        empty = {'rms': None, 'max': None, 'samples': 0}
        figures = (compare_figures(results[law]) if law in results else
                   {key: empty for key, _ in COMPARE_FIGURES})
        laws[law] = {'completed': s['completed'], 'reason': s.get('reason', ''),
                     'sim_time_s': s.get('sim_time_s'), **figures}
    return {'mission': mission['name'], 'waypoints': int(len(mission['waypoints'])),
            'current_ned': [float(c) for c in current], 'odometry_velocity': velocity,
            'definition': 'over the whole run (every sample to completion); steady: the '
                          f'samples at least {STEADY_ALONG_TRACK:g} m along the active '
                          'segment',
            'laws': laws}


def compare_markdown(table: Dict[str, Any]) -> str:
    """Return compare_laws.md: one row per law, RMS / max of each error (m)."""
    head = ['law', 'completed'] + [f'{title} RMS / max (m)' for _, title in COMPARE_FIGURES]
    lines = [f"Mission `{table['mission']}`, current {_vector_text(table['current_ned'])} "
             f"m/s (NED), odometry velocity `{table['odometry_velocity']}`; errors "
             f"{table['definition']}.", '',
             '| ' + ' | '.join(head) + ' |', '|' + '---|' * len(head)]
    for law, row in table['laws'].items():
        cells = [f'`{law}`', 'yes' if row['completed'] else f"no ({row['reason']})"]
        for key, _ in COMPARE_FIGURES:
            stats = row.get(key) or {}
            cells.append('n/a' if stats.get('rms') is None else
                         f"{stats['rms']:.2f} / {stats['max']:.2f}")
        lines.append('| ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines) + '\n'


def _execute(run: _Run, mission: Dict[str, Any], children: List[subprocess.Popen],
             args: argparse.Namespace, wall_start: float,
             stop: signals.StopSignals) -> Dict[str, Any]:
    """Discovery, mission publication, the run to completion; return the outcome."""
    deadline = wall_start + args.timeout

    def check_children() -> Optional[str]:
        if stop.requested:
            return INTERRUPTED
        for proc in children:
            if proc.poll() is not None:
                return f'{os.path.basename(proc.args[0])} exited with code {proc.returncode}'
        return None

    discovery_deadline = min(deadline, time.monotonic() + DISCOVERY_TIMEOUT)
    while not run.discovered():
        problem = check_children()
        if problem:
            return {'completed': False, 'reason': problem}
        if time.monotonic() > discovery_deadline:
            return {'completed': False, 'reason': 'nodes did not discover each other '
                    f'within {DISCOVERY_TIMEOUT:.0f} s'}
        run.spin(0.05)

    run.fetch_guidance_settings()
    attempts = 0
    next_publish = 0.0
    while not (run.following_seen or run.complete_time is not None):
        now = time.monotonic()
        problem = check_children()
        if problem:
            return {'completed': False, 'reason': problem}
        if now > deadline or attempts >= MAX_PUBLISH_ATTEMPTS and now > next_publish:
            return {'completed': False, 'reason': 'the guidance never reported following '
                    f'after {attempts} publications of the mission'}
        if now >= next_publish:
            run.publish_mission()
            attempts += 1
            next_publish = now + REPUBLISH_PERIOD
        run.spin(0.05)

    run_wall0 = time.monotonic()
    n = len(mission['waypoints'])
    tty = sys.stdout.isatty() and not args.quiet
    next_print = 0.0
    while run.complete_time is None:
        problem = check_children()
        if problem:
            return {'completed': False, 'reason': problem, '_run_wall0': run_wall0}
        now = time.monotonic()
        if now > deadline:
            return {'completed': False, 'reason': f'wall-time limit {args.timeout:g} s',
                    '_run_wall0': run_wall0}
        if run.last_sim_ns * 1e-9 > mission['max_sim_time']:
            return {'completed': False, 'reason': 'simulation-time limit '
                    f"{mission['max_sim_time']:g} s", '_run_wall0': run_wall0}
        if not args.quiet and now >= next_print:
            line = _progress(run, run_wall0, n)
            print('\r' + line if tty else line, end='' if tty else '\n', flush=True)
            next_print = now + (0.25 if tty else 2.0)
        run.spin(0.05)
    if not args.quiet:
        line = _progress(run, run_wall0, n)
        print('\r' + line if tty else line, end='', flush=True)
    # Drain (bounded): the completion report can overtake queued odometry, and a
    # simulator status from after completion carries the final lockstep counts.
    settle = time.monotonic() + 10.0
    complete_ns = run.complete_time * 1e9 - 1
    while ((run.sim_values_ns < complete_ns or run.last_sim_ns < complete_ns)
           and time.monotonic() < settle and not stop.requested):
        run.spin(0.05)
    return {'completed': True, 'reason': 'complete', '_run_wall0': run_wall0}


def _summary(run: Optional[_Run], mission: Dict[str, Any], outcome: Dict[str, Any],
             out: str, wall_start: float, run_wall0: float, wall_end: float,
             recorder: Any) -> Dict[str, Any]:
    waypoints = np.asarray(mission['waypoints'], dtype=float)
    summary: Dict[str, Any] = {
        'mission': mission['name'],
        'mission_file': mission['file'],
        'completed': bool(outcome.get('completed')),
        'reason': outcome.get('reason', ''),
        'waypoints': int(len(waypoints)),
        'wall_time_s': wall_end - wall_start,
    }
    if run is None:
        return summary
    t_complete = run.complete_time
    sim_end = t_complete if t_complete is not None else run.last_sim_ns * 1e-9
    run_wall = None
    if t_complete is not None:
        run_wall = max(run.complete_wall - run_wall0, 1e-9)
    # The figures of a ROS-free run, from the same code (MissionResult).
    metrics = mission_result(run, mission).track_error_metrics()
    odom = _series(run.odom, 13)
    reached = 0
    if t_complete is not None:
        odom = odom[odom[:, 0] <= t_complete + 1e-9]
    if len(odom):
        dist = np.linalg.norm(odom[None, :, 1:4] - waypoints[:, None, :], axis=2).min(axis=1)
        summary['closest_approach_m'] = [float(d) for d in dist]
        summary['final_position'] = odom[-1, 1:4].tolist()
    if run.complete_time is not None:
        reached = len(waypoints)
    elif run.segment >= 0:
        reached = run.segment + 1
    summary.update({
        'waypoints_reached': int(reached),
        'sim_time_s': float(sim_end),
        'mission_wall_time_s': run_wall,
        'real_time_factor': (float(sim_end / run_wall) if run_wall else None),
        'lockstep_timeouts': _int_or_none(
            run.sim_values.get(run.keys.SIMULATOR_LOCKSTEP_TIMEOUTS)),
        'rejected_attitudes': _int_or_none(
            run.sim_values.get(run.keys.SIMULATOR_REJECTED_ATTITUDES)),
        'pitch_limited': run.sim_values.get(run.keys.SIMULATOR_PITCH_LIMITED) == 'true',
        'guidance_state': run.state,
        'guidance_settings': dict(run.guidance_settings),
        'recording': 'recording.mcap',
        'recorded_messages': dict(recorder.counts),
    })
    summary.update(metrics)
    return summary


def _int_or_none(text: Optional[str]) -> Optional[int]:
    try:
        return int(text)
    except (TypeError, ValueError):
        return None


def _print_summary(summary: Dict[str, Any], out: str) -> None:
    def fmt(stats: Optional[Dict[str, Any]]) -> str:
        if not stats or stats.get('rms') is None:
            return 'n/a'
        return f"RMS {stats['rms']:.3f} m, max {stats['max']:.3f} m"
    status = 'COMPLETED' if summary['completed'] else f"FAILED ({summary['reason']})"
    lines = [
        f"mission '{summary['mission']}': {status}",
        f"  waypoints {summary.get('waypoints_reached', 0)} of {summary['waypoints']}, "
        f"sim time {summary.get('sim_time_s', math.nan):.1f} s, wall time "
        f"{summary['wall_time_s']:.1f} s, real-time factor "
        f"{summary.get('real_time_factor') or math.nan:.1f}x, lockstep timeouts "
        f"{summary.get('lockstep_timeouts')}",
        f"  cross-track error after convergence: {fmt(summary.get('cross_track_error'))}",
        '  vertical-track error after convergence: '
        f"{fmt(summary.get('vertical_track_error'))}",
        f'  results in {out}',
    ]
    print('\n'.join(lines), flush=True)


if __name__ == '__main__':
    sys.exit(main())
