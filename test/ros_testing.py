"""
Process and graph helpers for the quatlos_ros tests that use real ROS 2 processes.

Used by the node, multi-process, ros2-run and demo tests and by later suites
(hardening, benchmarks). Every process is started in its own session with its output
going to a temporary log file (pipes never fill up and block it), and every process is
stopped by PID: SIGINT first (a clean rclpy shutdown), SIGKILL of its process group after
a timeout. Every wait is bounded.

DDS stays on loopback: ``ros_env()`` refuses to hand out an environment that lacks
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and ``ROS_STATIC_PEERS=127.0.0.1`` (set by
``test/conftest.py`` from :mod:`quatlos_ros.ros.loopback`).
"""

import importlib
import os
import shutil
import subprocess
import sys
import tempfile
import time
from typing import Any, Callable, Dict, Iterable, List, Optional, Sequence

import pytest
from quatlos_ros.ros import loopback
from quatlos_ros.ros import processes
import yaml

# The one `ros2 topic pub` line of the README (the lead pastes the same text there):
#   ros2 topic pub --once /waypoints nav_msgs/msg/Path "<README_PATH_YAML>"
# Three waypoints (NED metres, z down): a 60 m leg north descending from 2 m to 5 m, then
# a 50 m leg east at 5 m depth.
README_PATH_YAML = (
    '{header: {frame_id: world_ned}, poses: ['
    '{pose: {position: {x: 0.0, y: 0.0, z: 2.0}}}, '
    '{pose: {position: {x: 60.0, y: 0.0, z: 5.0}}}, '
    '{pose: {position: {x: 60.0, y: 50.0, z: 5.0}}}]}'
)

LOOPBACK_ENV = loopback.LOOPBACK_ENV


def ros_env(extra: Optional[Dict[str, str]] = None) -> Dict[str, str]:
    """
    Return a copy of ``os.environ`` for a child process, checked to keep DDS on loopback.

    Raises ``AssertionError`` if either loopback variable is missing or different.
    """
    env = dict(os.environ)
    for key, value in LOOPBACK_ENV.items():
        assert env.get(key) == value, (
            f'{key} must be {value!r} before starting a ROS process (got {env.get(key)!r})')
    env.setdefault('PYTHONUNBUFFERED', '1')
    if extra:
        env.update(extra)
    return env


def venv_bin() -> str:
    """Return the bin directory of the running interpreter's environment."""
    return os.path.join(sys.prefix, 'bin')


def console_script(name: str) -> Optional[str]:
    """Return the path of console script ``name``, the venv's bin directory first."""
    search = os.pathsep.join([venv_bin(), os.environ.get('PATH', '')])
    return shutil.which(name, path=search)


def require_console_script(name: str) -> str:
    """Return the path of console script ``name`` or skip the test with the reason."""
    path = console_script(name)
    if path is None:
        pytest.skip(f'console script {name!r} not installed; run '
                    f'`python -m pip install --no-deps --force-reinstall .`')
    return path


def _param_value(value: Any) -> str:
    """Format a Python value as a ``-p name:=value`` YAML literal."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(_param_value(v) for v in value) + ']'
    return str(value)


def ros_arguments(namespace: Optional[str] = None,
                  params: Optional[Dict[str, Any]] = None,
                  extra: Sequence[str] = ()) -> List[str]:
    """Build the ``--ros-args ...`` list for a namespace, parameters and extra arguments."""
    args = ['--ros-args']
    if namespace:
        args += ['-r', f'__ns:={namespace}']
    for name, value in (params or {}).items():
        args += ['-p', f'{name}:={_param_value(value)}']
    args += list(extra)
    return args


def spawn(exe: str, *ros_args: str, namespace: Optional[str] = None,
          params: Optional[Dict[str, Any]] = None,
          env: Optional[Dict[str, str]] = None, niceness: int = 0) -> subprocess.Popen:
    """
    Start console script (or executable path) ``exe`` with ROS arguments.

    The process gets its own session (so its group can be killed), the loopback DDS
    environment, and stdout + stderr in a temporary log file (``proc.log_path``).
    ``niceness`` > 0 runs it at that lower priority (vehicles running flat out in lockstep
    below the test's own probe, which must see every sample).
    """
    path = exe if os.sep in exe else require_console_script(exe)
    argv = [path] + ros_arguments(namespace, params, ros_args)
    log = tempfile.NamedTemporaryFile(
        prefix=f'{os.path.basename(exe)}-', suffix='.log', delete=False)
    try:
        proc = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=log,
                                stderr=subprocess.STDOUT, env=env or ros_env(),
                                start_new_session=True,
                                preexec_fn=(lambda: os.nice(niceness)) if niceness else None)
    finally:
        log.close()
    proc.log_path = log.name
    proc.argv = argv
    return proc


def read_log(proc: subprocess.Popen) -> str:
    """Return what a spawned process has written so far."""
    try:
        with open(proc.log_path, encoding='utf-8', errors='replace') as f:
            return f.read()
    except (AttributeError, OSError):
        return ''


def stop(proc: subprocess.Popen, timeout: float = 5.0) -> Optional[int]:
    """
    Stop a spawned process by PID (SIGINT, then SIGKILL); return its exit code.

    A process marked ``proc.ctrl_c = True`` (``ros2 run``, ``ros2 launch``) gets its
    SIGINT on the whole process group, as from a terminal's Ctrl-C.
    """
    return processes.stop_process(proc, timeout, group=getattr(proc, 'ctrl_c', False))


class ProcessSet:
    """The processes one test started; ``stop_all`` stops each by PID."""

    def __init__(self) -> None:
        """Start with no processes."""
        self.procs: List[subprocess.Popen] = []

    def spawn(self, exe: str, *ros_args: str, **kwargs: Any) -> subprocess.Popen:
        """Start a process like the module-level spawn and remember it for teardown."""
        proc = spawn(exe, *ros_args, **kwargs)
        self.procs.append(proc)
        return proc

    def add(self, proc: subprocess.Popen) -> subprocess.Popen:
        """Remember a process started elsewhere."""
        self.procs.append(proc)
        return proc

    def stop_all(self, timeout: float = 5.0) -> Dict[int, Optional[int]]:
        """Stop every process (SIGINT then SIGKILL); return pid -> exit code."""
        codes = {}
        for proc in self.procs:
            codes[proc.pid] = stop(proc, timeout)
        return codes

    def logs(self) -> str:
        """Return every process's log, for an assertion message."""
        return '\n'.join(f'--- {" ".join(p.argv) if hasattr(p, "argv") else p.pid}\n'
                         f'{read_log(p)[-3000:]}' for p in self.procs)


@pytest.fixture
def procs():
    """Yield a ``ProcessSet``; every process in it is stopped at teardown."""
    group = ProcessSet()
    try:
        yield group
    finally:
        group.stop_all()
        for proc in group.procs:
            try:
                os.unlink(proc.log_path)
            except (AttributeError, OSError):
                pass


def spin_once(spin: Any, timeout_sec: float) -> None:
    """Spin a node or executor once, or sleep when there is nothing to spin."""
    if spin is None:
        time.sleep(timeout_sec)
        return
    if hasattr(spin, 'spin_once'):
        spin.spin_once(timeout_sec=timeout_sec)
        return
    import rclpy
    rclpy.spin_once(spin, timeout_sec=timeout_sec)


def wait_for(predicate: Callable[[], bool], timeout: float, spin: Any = None,
             period: float = 0.02) -> bool:
    """
    Wait until ``predicate()`` is true, at most ``timeout`` s; return whether it became so.

    ``spin``: a node or an executor to spin meanwhile (or None to sleep).
    """
    deadline = time.monotonic() + timeout
    while True:
        if predicate():
            return True
        if time.monotonic() >= deadline:
            return False
        spin_once(spin, period)


# --- messages from YAML, the way `ros2 topic pub` fills them -----------------------------

_FLOAT_TYPES = ('double', 'float')
_INT_TYPES = ('int8', 'uint8', 'int16', 'uint16', 'int32', 'uint32', 'int64', 'uint64',
              'octet', 'byte')


def _message_class(type_string: str) -> Any:
    """Import the class of a field type string like 'geometry_msgs/PoseStamped'."""
    package, name = type_string.split('/')[0], type_string.split('/')[-1]
    return getattr(importlib.import_module(f'{package}.msg'), name)


def fill_message(msg: Any, values: Dict[str, Any]) -> Any:
    """
    Set fields of ``msg`` from a dict, recursively (like rosidl_runtime_py does).

    Numbers are converted to the field's type (int -> float for float64 fields), nested
    messages and sequences of messages are built from dicts and lists of dicts.
    """
    fields = msg.get_fields_and_field_types()
    for key, value in values.items():
        if key not in fields:
            raise ValueError(f'{type(msg).__name__} has no field {key!r}')
        field_type = fields[key]
        if isinstance(value, dict):
            fill_message(getattr(msg, key), value)
        elif field_type.startswith('sequence<') and '/' in field_type:
            element = _message_class(field_type[len('sequence<'):].rstrip('>'))
            setattr(msg, key, [fill_message(element(), v) for v in value])
        elif field_type in _FLOAT_TYPES:
            setattr(msg, key, float(value))
        elif field_type in _INT_TYPES:
            setattr(msg, key, int(value))
        else:
            setattr(msg, key, value)
    return msg


def message_from_yaml(msg_class: Any, text: str) -> Any:
    """Build a message from the YAML text ``ros2 topic pub`` would be given."""
    return fill_message(msg_class(), yaml.safe_load(text) or {})


def readme_path_message() -> Any:
    """Return the nav_msgs/Path of the README's ``ros2 topic pub`` line."""
    from nav_msgs.msg import Path
    return message_from_yaml(Path, README_PATH_YAML)


def readme_waypoints() -> List[List[float]]:
    """Return the README line's waypoints as [[x, y, z], ...] (NED m)."""
    data = yaml.safe_load(README_PATH_YAML)
    return [[float(p['pose']['position'][k]) for k in 'xyz'] for p in data['poses']]


def path_message(waypoints: Iterable[Sequence[float]], frame_id: str = 'world_ned') -> Any:
    """Return a nav_msgs/Path through NED waypoints (``conversions.waypoints_to_path``)."""
    from quatlos_ros.ros import conversions
    return conversions.waypoints_to_path(list(waypoints), frame_id)


def publish_once(node: Any, topic: str, msg: Any, match_timeout: float = 10.0,
                 linger: float = 0.5, spin: Any = None) -> bool:
    """
    Publish ``msg`` once the way ``ros2 topic pub --once`` does.

    A reliable, volatile, depth-1 publisher, wait (bounded) for a subscription to match,
    publish once, keep the publisher alive ``linger`` s so the message is delivered.
    Returns whether a subscriber matched. ``spin``: the executor holding ``node`` (else
    the node is spun with the global executor).
    """
    from quatlos_ros.ros import parameters
    pub = node.create_publisher(type(msg), topic, parameters.qos_waypoints())
    try:
        spinner = node if spin is None else spin
        matched = wait_for(lambda: pub.get_subscription_count() > 0, match_timeout,
                           spin=spinner)
        pub.publish(msg)
        wait_for(lambda: False, linger, spin=spinner)
        return matched
    finally:
        node.destroy_publisher(pub)


def wait_for_node(node: Any, name: str, namespace: str = '/', timeout: float = 10.0,
                  spin: Any = None) -> bool:
    """Wait until a node called ``name`` in ``namespace`` is on the graph."""
    def present() -> bool:
        return (name, namespace) in node.get_node_names_and_namespaces()
    return wait_for(present, timeout, spin=node if spin is None else spin)
