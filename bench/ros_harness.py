"""
Process and measurement harness of the ROS benchmarks (3 and 5).

- :func:`spawn_guidance`, :func:`spawn_echo`: start the node under test and the bare echo
  baseline as separate processes, DDS on loopback, output to a log file; :func:`stop` ends
  one by PID (SIGINT, then SIGKILL of its own process group).
- :class:`Measurer`: one rclpy node in this process with, per target namespace, an
  Odometry publisher (reliable, depth 10: the simulator's QoS) and a desired_attitude
  subscription. Every odometry carries a unique, increasing stamp; the answer carries the
  same stamp, which matches it to its send time (``time.perf_counter_ns``). One
  ``SingleThreadedExecutor`` spun with ``spin_once``.
"""

import math
import os
import random
import subprocess
import sys
import tempfile
import time
from typing import Any, Callable, Dict, List, Optional, Sequence

import common

from quatlos_ros.ros import processes  # noqa: I100 (after the local common)

common.loopback_env()
# A private DDS domain for this benchmark run (tests use 1–100).
os.environ.setdefault('ROS_DOMAIN_ID', str(random.Random(os.getpid()).randint(120, 160)))

WORLD_FRAME = 'world_ned'
BODY_FRAME = 'base_link_frd'
START_TIMEOUT = 20.0


def _log_file(prefix: str) -> Any:
    return tempfile.NamedTemporaryFile(prefix=f'bench-{prefix}-', suffix='.log',
                                       delete=False)


def _start(argv: List[str], name: str, cwd: Optional[str] = None,
           domain: Optional[int] = None,
           extra_env: Optional[Dict[str, str]] = None) -> subprocess.Popen:
    env = dict(common.loopback_env())
    env.update(extra_env or {})
    if domain is not None:
        env['ROS_DOMAIN_ID'] = str(domain)
    env['PYTHONPATH'] = os.pathsep.join(
        p for p in (common.REPO_DIR, env.get('PYTHONPATH', '')) if p)
    log = _log_file(name)
    try:
        proc = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=log,
                                stderr=subprocess.STDOUT, env=env, cwd=cwd,
                                start_new_session=True)
    finally:
        log.close()
    proc.log_path = log.name
    proc.argv = argv
    return proc


def node_command(name: str, source: bool = False) -> List[str]:
    """
    Return the argv start of package executable ``name`` (e.g. 'guidance_node').

    The installed console script when it exists (what users run; ``make bench`` installs
    the current tree first), else, or with ``source``, ``quatlos_ros.<name>.main`` run
    from the source tree.
    """
    script = os.path.join(sys.prefix, 'bin', name)
    if not source and os.path.exists(script):
        return [script]
    return [sys.executable, '-c',
            f'from quatlos_ros.ros.{name} import main; raise SystemExit(main())']


def guidance_command(source: bool = False) -> List[str]:
    """Return the argv start of the guidance node (see :func:`node_command`)."""
    return node_command('guidance_node', source)


def ros_args(namespace: str, params: Optional[Dict[str, Any]] = None) -> List[str]:
    """Return ``--ros-args -r __ns:=... -p name:=value ...``."""
    args = ['--ros-args', '-r', f'__ns:={namespace}']
    for key, value in (params or {}).items():
        if isinstance(value, bool):
            value = 'true' if value else 'false'
        args += ['-p', f'{key}:={value}']
    return args


def spawn_node(name: str, namespace: str, params: Optional[Dict[str, Any]] = None,
               source: bool = False, domain: Optional[int] = None,
               extra_env: Optional[Dict[str, str]] = None) -> subprocess.Popen:
    """Start package executable ``name`` in ``namespace`` (cwd = the repository)."""
    return _start(node_command(name, source) + ros_args(namespace, params), name,
                  cwd=common.REPO_DIR, domain=domain, extra_env=extra_env)


def spawn_guidance(namespace: str, params: Optional[Dict[str, Any]] = None,
                   source: bool = False) -> subprocess.Popen:
    """Start ``guidance_node`` in ``namespace``."""
    return spawn_node('guidance_node', namespace, params, source)


def spawn_script(script: str, namespace: str, flags: Sequence[str] = (),
                 domain: Optional[int] = None) -> subprocess.Popen:
    """Start a baseline node of ``bench/`` (``echo_node.py``, ``pinger_node.py``)."""
    argv = [sys.executable, os.path.join(common.BENCH_DIR, script), *flags]
    return _start(argv + ros_args(namespace), os.path.splitext(script)[0],
                  cwd=common.REPO_DIR, domain=domain)


def spawn_echo(namespace: str, variant: str = '') -> subprocess.Popen:
    """Start the echo baseline node in ``namespace``; variant '', 'bare' or 'interface'."""
    return spawn_script('echo_node.py', namespace, [f'--{variant}'] if variant else [])


def stop(proc: Optional[subprocess.Popen], timeout: float = 5.0) -> Optional[int]:
    """Stop one spawned process by PID (SIGINT, then SIGKILL) and remove its log."""
    if proc is None:
        return None
    code = processes.stop_process(proc, timeout)
    try:
        os.unlink(proc.log_path)
    except (AttributeError, OSError):
        pass
    return code


def read_log(proc: subprocess.Popen, tail: int = 3000) -> str:
    """Return the end of a spawned process's log."""
    try:
        with open(proc.log_path, encoding='utf-8', errors='replace') as f:
            return f.read()[-tail:]
    except (AttributeError, OSError):
        return ''


def rss_bytes(proc: subprocess.Popen) -> Optional[int]:
    """Return the resident set size of a process (psutil; None if unavailable)."""
    try:
        import psutil
        return psutil.Process(proc.pid).memory_info().rss
    except Exception:  # noqa: B902 - psutil missing or process gone
        return None


def path_waypoints(n: int, segment: float = 20.0) -> List[List[float]]:
    """
    Return ``n`` waypoints of a lawnmower path (NED m) at 10–10.5 m depth.

    North ``segment`` m, east ``segment`` m, south, east, ...: every segment is about
    ``segment`` m long, so the same acceptance radius is valid for every path length.
    """
    return [[segment if i % 4 in (1, 2) else 0.0, segment * (i // 2), 10.0 + 0.5 * (i % 2)]
            for i in range(n)]


def segment_track(wp_from: Sequence[float], wp_to: Sequence[float],
                  step: float = 0.0015) -> Callable[[int], Sequence[float]]:
    """
    Return i -> a position creeping along the segment from 25 % to 62 % of its length.

    ``step`` m per message, wrapping around, with a small cross-track and vertical weave:
    the vehicle stays on this segment (well before the acceptance sphere) for ever.
    """
    d = [b - a for a, b in zip(wp_from, wp_to)]
    length = math.sqrt(sum(c * c for c in d))
    u = [c / length for c in d]
    span = int(0.37 * length / step)

    def position(i: int) -> Sequence[float]:
        s = 0.25 * length + step * (i % span)
        weave = 0.3 * math.sin(i * 0.01)
        return (wp_from[0] + s * u[0] - weave * u[1], wp_from[1] + s * u[1] + weave * u[0],
                wp_from[2] + s * u[2] + 0.2 * math.cos(i * 0.013))
    return position


class Measurer:
    """The measuring node: publishes odometry to targets, times the answers."""

    def __init__(self, namespaces: Dict[str, str]) -> None:
        """Create one node with an odometry publisher and answer subscription per target."""
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
        from geometry_msgs.msg import QuaternionStamped
        from nav_msgs.msg import Odometry
        self._rclpy = rclpy
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node('bench_measurer', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        odom_qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                              reliability=ReliabilityPolicy.RELIABLE,
                              durability=DurabilityPolicy.VOLATILE)
        reply_qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                               reliability=ReliabilityPolicy.RELIABLE,
                               durability=DurabilityPolicy.VOLATILE)
        self.namespaces = dict(namespaces)
        self.pubs: Dict[str, Any] = {}
        self.subs: Dict[str, Any] = {}
        self.sent: Dict[str, Dict[int, int]] = {}
        self.received: Dict[str, Dict[int, int]] = {}
        self.answers: Dict[str, int] = {}
        for name, ns in namespaces.items():
            self.sent[name] = {}
            self.received[name] = {}
            self.answers[name] = 0
            self.pubs[name] = self.node.create_publisher(Odometry, f'{ns}/odom', odom_qos)
            self.subs[name] = self.node.create_subscription(
                QuaternionStamped, f'{ns}/desired_attitude', self._callback(name),
                reply_qos)
        self._last_stamp = 0
        self._msg = Odometry()
        self._msg.header.frame_id = WORLD_FRAME
        self._msg.child_frame_id = BODY_FRAME
        self._msg.pose.pose.orientation.w = 1.0
        self._msg.twist.twist.linear.x = 1.5
        self._msg.twist.twist.linear.y = 0.05
        self._msg.twist.twist.linear.z = 0.02
        self.position = (5.0, 1.0, 10.0)
        self.track: Optional[Callable[[int], Sequence[float]]] = None
        # Per-target tracks (name -> i -> position); a target without one uses ``track``.
        self.tracks: Dict[str, Callable[[int], Sequence[float]]] = {}
        self._count = 0

    def _callback(self, name: str) -> Callable[[Any], None]:
        received = self.received[name]
        clock = time.perf_counter_ns

        def on_answer(msg: Any) -> None:
            received[msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec] = clock()
            self.answers[name] += 1
        return on_answer

    def drain(self, name: str) -> int:
        """
        Take every answer waiting for target ``name`` without the executor; return count.

        ``take_message`` straight from the subscription costs a fraction of an executor
        ``spin_once`` (no wait set), so a paced sender keeps its rate.
        """
        sub = self.subs[name]
        received = self.received[name]
        clock = time.perf_counter_ns
        n = 0
        with sub.handle:
            while True:
                taken = sub.handle.take_message(sub.msg_type, False)
                if taken is None:
                    break
                stamp = taken[0].header.stamp
                received[stamp.sec * 1_000_000_000 + stamp.nanosec] = clock()
                n += 1
        self.answers[name] += n
        return n

    def spin_once(self, timeout: float) -> None:
        """Process at most one callback, waiting at most ``timeout`` s."""
        self.executor.spin_once(timeout_sec=timeout)

    def spin_for(self, seconds: float) -> None:
        """Spin for ``seconds`` s."""
        end = time.monotonic() + seconds
        while True:
            left = end - time.monotonic()
            if left <= 0:
                return
            self.executor.spin_once(timeout_sec=min(left, 0.05))

    def wait_for(self, predicate: Callable[[], bool], timeout: float) -> bool:
        """Spin until ``predicate()`` or ``timeout`` s; return whether it became true."""
        end = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > end:
                return False
            self.executor.spin_once(timeout_sec=0.02)
        return True

    def wait_matched(self, timeout: float = START_TIMEOUT) -> bool:
        """Wait until every odometry publisher and answer subscription has a peer."""
        return self.wait_for(lambda: all(
            self.pubs[n].get_subscription_count() > 0
            and self.subs[n].get_publisher_count() > 0 for n in self.namespaces), timeout)

    def send(self, name: str) -> int:
        """Publish one odometry to target ``name``; return its stamp (ns)."""
        stamp = max(time.time_ns(), self._last_stamp + 1)
        self._last_stamp = stamp
        msg = self._msg
        msg.header.stamp.sec = stamp // 1_000_000_000
        msg.header.stamp.nanosec = stamp % 1_000_000_000
        self._count += 1
        track = self.tracks.get(name, self.track)
        if track is not None:
            x, y, z = track(self._count)
        else:
            x, y, z = self.position
        p = msg.pose.pose.position
        p.x, p.y, p.z = float(x), float(y), float(z)
        self.sent[name][stamp] = time.perf_counter_ns()
        self.pubs[name].publish(msg)
        return stamp

    def ping(self, name: str, timeout: float = 0.5) -> Optional[float]:
        """Send one odometry and wait for its answer; return the round trip (µs) or None."""
        stamp = self.send(name)
        received = self.received[name]
        end = time.perf_counter_ns() + int(timeout * 1e9)
        while stamp not in received:
            left = end - time.perf_counter_ns()
            if left <= 0:
                return None
            self.executor.spin_once(timeout_sec=left * 1e-9)
        return (received[stamp] - self.sent[name][stamp]) / 1e3

    def clear(self) -> None:
        """Forget the sent and received bookkeeping (keeps memory flat on long runs)."""
        for name in self.namespaces:
            self.sent[name].clear()
            self.received[name].clear()

    def publish_path(self, namespace: str, waypoints: Sequence[Sequence[float]],
                     timeout: float = START_TIMEOUT) -> bool:
        """Publish a nav_msgs/Path once the way ``ros2 topic pub --once`` does."""
        return publish_path(self.node, self.spin_for, namespace, waypoints, timeout)

    def close(self) -> None:
        """Destroy the node and shut the private context down."""
        try:
            self.executor.shutdown(timeout_sec=1.0)
            self.node.destroy_node()
        finally:
            self._rclpy.try_shutdown(context=self.context)


def path_message(waypoints: Sequence[Sequence[float]]) -> Any:
    """Return a nav_msgs/Path through NED waypoints in the world frame (the package's)."""
    from quatlos_ros.ros import conversions
    return conversions.waypoints_to_path(waypoints, WORLD_FRAME)


def publish_path(node: Any, spin_for: Callable[[float], None], namespace: str,
                 waypoints: Sequence[Sequence[float]], timeout: float = START_TIMEOUT,
                 linger: float = 0.3) -> bool:
    """
    Publish a path once the way ``ros2 topic pub --once`` does (reliable, depth 1).

    Waits (bounded) for the subscriber, publishes, keeps the publisher ``linger`` s while
    ``spin_for`` spins. Returns whether a subscriber matched.
    """
    from nav_msgs.msg import Path
    from quatlos_ros.ros import parameters
    msg = path_message(waypoints)
    pub = node.create_publisher(Path, f'{namespace}/waypoints', parameters.qos_waypoints())
    try:
        end = time.monotonic() + timeout
        while pub.get_subscription_count() == 0 and time.monotonic() < end:
            spin_for(0.02)
        matched = pub.get_subscription_count() > 0
        pub.publish(msg)
        spin_for(linger)
        return matched
    finally:
        node.destroy_publisher(pub)


class OdometrySampler:
    """
    Light observer of a lockstep run: odometry stamps against the wall clock, and state.

    Odometry is sampled, not followed: a depth-1 best-effort subscription on a node that
    no executor spins (so no wake-up and no Python callback per message), polled every
    few ms with ``take_message``; the wall time of a sample is the poll time (at most one
    poll period late). The guidance's diagnostics (a few per run) go through an executor;
    ``state`` is the last guidance state reported for ``guidance_fqn``.
    """

    def __init__(self, namespace: str, guidance_fqn: Optional[str] = None,
                 domain: Optional[int] = None) -> None:
        """Create the sampling node and the diagnostics node in a private context."""
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from diagnostic_msgs.msg import DiagnosticArray
        from nav_msgs.msg import Odometry
        self._rclpy = rclpy
        self.context = Context()
        kwargs = {} if domain is None else {'domain_id': int(domain)}
        rclpy.init(context=self.context, **kwargs)
        suffix = '' if domain is None else f'_{domain}'     # one name per node in a process
        self.node = rclpy.create_node(f'bench_watcher{suffix}', context=self.context)
        self.odom_node = rclpy.create_node(f'bench_odom_sampler{suffix}',
                                           context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.samples: List[tuple] = []       # (wall s, stamp s)
        self.state = ''
        self.complete_wall: Optional[float] = None
        self._fqn = guidance_fqn
        latest = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
        self.odom_sub = self.odom_node.create_subscription(Odometry, f'{namespace}/odom',
                                                           lambda msg: None, latest)
        if guidance_fqn:
            self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 100)

    def poll(self) -> None:
        """Take the newest odometry, if any, and record (wall, stamp) for it."""
        sub = self.odom_sub
        newest = None
        with sub.handle:
            while True:
                taken = sub.handle.take_message(sub.msg_type, False)
                if taken is None:
                    break
                newest = taken[0]
        if newest is not None:
            s = newest.header.stamp
            self.samples.append((time.perf_counter(), s.sec + s.nanosec * 1e-9))

    def spin_once(self, timeout: float) -> None:
        """Serve the diagnostics for up to ``timeout`` s, then sample odometry."""
        self.executor.spin_once(timeout_sec=timeout)
        self.poll()

    def _on_diag(self, msg: Any) -> None:
        for status in msg.status:
            if status.hardware_id != self._fqn:
                continue
            for kv in status.values:
                if kv.key == 'state':
                    self.state = kv.value
                    if kv.value == 'complete' and self.complete_wall is None:
                        self.complete_wall = time.perf_counter()

    def spin_for(self, seconds: float) -> None:
        """Sample for ``seconds`` s."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.spin_once(0.005)

    def spin_until(self, predicate: Callable[[], bool], timeout: float) -> bool:
        """Sample until ``predicate()`` or ``timeout`` s; return whether it became true."""
        end = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > end:
                return False
            self.spin_once(0.005)
        return True

    def moving(self) -> bool:
        """Return whether the stamps have left t = 0 (the exchange is running)."""
        return any(s > 0.0 for _, s in self.samples[-5:])

    def close(self) -> None:
        """Destroy the nodes and shut the private context down."""
        try:
            self.executor.shutdown(timeout_sec=1.0)
            self.odom_node.destroy_node()
            self.node.destroy_node()
        finally:
            self._rclpy.try_shutdown(context=self.context)


def thread_cpu_seconds(proc: subprocess.Popen) -> Dict[str, float]:
    """
    Return a process's CPU time (user + system, s) per thread group, by thread name.

    The main thread is ``main``; the others are grouped by their name with trailing
    digits dropped (Fast DDS names its threads, e.g. ``dds.udp.7411`` -> ``dds.udp.``).
    Empty when the process is gone or psutil is missing.
    """
    try:
        import psutil
        threads = psutil.Process(proc.pid).threads()
    except Exception:  # noqa: B902 - psutil missing or process gone
        return {}
    out: Dict[str, float] = {}
    for t in threads:
        if t.id == proc.pid:
            name = 'main'
        else:
            try:
                with open(f'/proc/{proc.pid}/task/{t.id}/comm', encoding='utf-8') as f:
                    name = f.read().strip().rstrip('0123456789') or 'thread'
            except OSError:
                name = 'thread'
        out[name] = out.get(name, 0.0) + t.user_time + t.system_time
    return out
