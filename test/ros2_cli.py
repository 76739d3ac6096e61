"""
The real ``ros2`` command line in the tests: the README's commands, a colcon workspace.

Used by the system tests that run ``colcon build``, ``ros2 run``, ``ros2 topic``,
``ros2 param``, ``ros2 service`` and ``ros2 launch`` for real:

- :func:`readme_ros_commands` reads the commands of the README's "On a ROS 2 Jazzy system"
  section (every ``bash`` block in it), so the tests run exactly what a user types;
- :func:`build_workspace` does what the README's set-up lines do: the package sources in
  ``<ws>/src/quatlos_ros`` (a copy of this working tree instead of the ``git clone``, so
  uncommitted changes are tested), the README's ``colcon build`` line run in ``<ws>``, and
  the environment ``source install/setup.bash`` leaves;
- :func:`run` runs one command to its end, with ``--no-daemon`` added where the verb has it
  and bounded retries while discovery catches up; :func:`start` starts a long-running
  one in its own session (stopped by PID, also on failure, through the ``procs`` fixture);
- :func:`stop_daemon` stops a daemon should one have started after all.

Tests that need ``ros2`` skip with the reason where it is not installed
(:func:`require_ros2`); on a ROS 2 Jazzy system with ``ros2`` on PATH they run unchanged.
"""

import os
import re
import shlex
import shutil
import subprocess
import sys
import tempfile
import time
from typing import Dict, List, Optional, Sequence

import paths
import pytest
from ros_testing import ros_env

REPO = paths.REPO
README_FILE = os.path.join(REPO, 'README.md')
SECTION = 'On a ROS 2 Jazzy system'
#: What the README's clone puts in ``src/quatlos_ros`` (the package, not venvs or trees).
PACKAGE_FILES = ('package.xml', 'setup.py', 'setup.cfg', 'README.md', 'LICENSE')
PACKAGE_DIRS = ('resource', 'quatlos_ros', 'config', 'launch', 'foxglove')
BUILD_TIMEOUT = 240.0
#: Verbs that talk to the graph through the daemon unless told not to.
NO_DAEMON_VERBS = {('topic', 'echo'), ('topic', 'list'), ('topic', 'info'),
                   ('topic', 'hz'), ('topic', 'type'), ('node', 'list'), ('node', 'info'),
                   ('param', 'set'), ('param', 'get'), ('param', 'describe'),
                   ('param', 'list'), ('param', 'dump'), ('service', 'list'),
                   ('service', 'type')}
#: The verbs with ``--timeout N`` (wait for the node), and how long they wait, s.
PARAMETER_VERBS = {('param', 'set'), ('param', 'get'), ('param', 'describe')}
NODE_DISCOVERY_TIMEOUT = 10
#: What a command prints when discovery has not caught up yet (then it is retried).
DISCOVERY_MISSES = ('Node not found', 'Could not determine the type',
                    'does not appear to be published yet')


def ros2_executable() -> Optional[str]:
    """Return the ``ros2`` command: next to this interpreter first, else on PATH."""
    here = os.path.join(os.path.dirname(sys.executable), 'ros2')
    if os.path.isfile(here) and os.access(here, os.X_OK):
        return here
    return shutil.which('ros2')


def require_ros2() -> str:
    """Return the ``ros2`` command or skip the test, saying how to get it."""
    found = ros2_executable()
    if found is None:
        pytest.skip('the ros2 command line (ros2cli, launch, launch_ros) is not installed '
                    'here: source a ROS 2 Jazzy installation, or install ros2cli and '
                    'launch_ros into this environment')
    return found


# ------------------------------------------------------------------- README commands

def readme_section(text: str, title: str = SECTION) -> str:
    """Return the text of the ``## title`` section of a Markdown document."""
    match = re.search(r'^## ' + re.escape(title) + r'\s*$(.*?)(?=^## |\Z)', text,
                      re.MULTILINE | re.DOTALL)
    assert match, f'no section {title!r} in the README'
    return match.group(1)


def readme_ros_commands(text: Optional[str] = None) -> List[List[str]]:
    """Return every command of the README section's bash blocks, split like a shell would."""
    if text is None:
        with open(README_FILE, encoding='utf-8') as f:
            text = f.read()
    commands = []
    for block in re.findall(r'```bash\n(.*?)```', readme_section(text), re.DOTALL):
        for line in block.replace('\\\n', ' ').splitlines():
            argv = shlex.split(line, comments=True)
            if argv:
                commands.append(argv)
    return commands


def commands_starting(commands: Sequence[List[str]], *prefix: str) -> List[List[str]]:
    """Return the commands whose first words are ``prefix``."""
    return [c for c in commands if tuple(c[:len(prefix)]) == prefix]


def one_command(commands: Sequence[List[str]], *prefix: str) -> List[str]:
    """Return the one command starting with ``prefix`` (fail if there are none or several)."""
    found = commands_starting(commands, *prefix)
    assert len(found) == 1, f'expected one README command starting {prefix}, got {found}'
    return found[0]


# ------------------------------------------------------------------- the workspace

class Workspace:
    """A colcon workspace built as the README says; ``env`` as ``setup.bash`` leaves it."""

    def __init__(self, root: str, env: Dict[str, str], build_log: str) -> None:
        """Hold the workspace root, its environment and the build output."""
        self.root = root
        self.env = env
        self.build_log = build_log

    @property
    def install(self) -> str:
        """Return the install base (``<ws>/install``)."""
        return os.path.join(self.root, 'install')

    @property
    def prefix(self) -> str:
        """Return the install prefix of the package, as ``ros2 pkg prefix`` prints it."""
        return os.path.join(self.install, 'quatlos_ros')


def copy_package(dest: str) -> None:
    """Copy the package sources (not the venv, build or git data) to ``dest``."""
    os.makedirs(dest)
    for name in PACKAGE_FILES:
        if os.path.isfile(os.path.join(REPO, name)):
            shutil.copy2(os.path.join(REPO, name), dest)
    for name in PACKAGE_DIRS:
        if os.path.isdir(os.path.join(REPO, name)):
            shutil.copytree(os.path.join(REPO, name), os.path.join(dest, name),
                            ignore=shutil.ignore_patterns('__pycache__', '*.pyc'))


def _sourced_environment(setup: str, env: Dict[str, str]) -> Dict[str, str]:
    """Return the environment after ``source setup`` in bash."""
    out = subprocess.run(['bash', '-c', f'source {shlex.quote(setup)} && env -0'],
                         env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         timeout=60, check=True)
    pairs = (item.split('=', 1) for item in out.stdout.decode().split('\0') if '=' in item)
    return dict(pairs)


def build_workspace(root: str, commands: Sequence[List[str]]) -> Workspace:
    """
    Build the workspace at ``root`` with the README's ``colcon build`` command.

    The README's set-up line is ``cd ~/ws && colcon build ... && source
    install/setup.bash``: the colcon part runs as written (the colcon next to this
    interpreter, else on PATH), in ``root``, after the sources are copied to
    ``root/src/quatlos_ros``.
    """
    build = next((c for c in commands if 'colcon' in c), None)
    assert build is not None, 'no colcon build line in the README section'
    start = build.index('colcon')
    end = build.index('&&', start) if '&&' in build[start:] else len(build)
    argv = build[start:end]
    assert argv[1] == 'build', argv
    colcon = os.path.join(os.path.dirname(sys.executable), 'colcon')
    if not os.path.isfile(colcon):
        colcon = shutil.which('colcon')
    if colcon is None:
        pytest.skip('colcon is not installed (pip install colcon-common-extensions)')
    copy_package(os.path.join(root, 'src', 'quatlos_ros'))
    result = subprocess.run([colcon] + argv[1:], cwd=root, env=ros_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            timeout=BUILD_TIMEOUT)
    assert result.returncode == 0, result.stdout[-4000:]
    assert 'source' in build[end:] and 'install/setup.bash' in build[end:], build
    env = _sourced_environment(os.path.join(root, 'install', 'setup.bash'), ros_env())
    # The sourced environment keeps DDS on loopback and this run's domain (ros_env's).
    env = ros_env({k: v for k, v in env.items()
                   if k in ('AMENT_PREFIX_PATH', 'PYTHONPATH', 'PATH', 'COLCON_PREFIX_PATH',
                            'CMAKE_PREFIX_PATH', 'LD_LIBRARY_PATH')})
    return Workspace(root, env, result.stdout)


# ------------------------------------------------------------------- commands

def with_no_daemon(argv: Sequence[str]) -> List[str]:
    """
    Return ``argv`` with ``--no-daemon`` after the verb when the verb has the option.

    The parameter verbs also get ``--timeout`` (wait that long for the node to be
    discovered, instead of failing at once with 'Node not found').
    """
    argv = list(argv)
    verb = tuple(argv[1:3])
    if argv[0] == 'ros2' and verb in NO_DAEMON_VERBS and '--no-daemon' not in argv:
        argv.insert(3, '--no-daemon')
        if verb in PARAMETER_VERBS and '--timeout' not in argv:
            argv[4:4] = ['--timeout', str(NODE_DISCOVERY_TIMEOUT)]
    return argv


def _resolve(argv: Sequence[str]) -> List[str]:
    argv = list(argv)
    if argv and argv[0] == 'ros2':
        argv[0] = require_ros2()
    return argv


def run(argv: Sequence[str], ws: Workspace, timeout: float = 30.0, attempts: int = 4,
        retry_on: Sequence[str] = DISCOVERY_MISSES) -> subprocess.CompletedProcess:
    """
    Run one command to its end in the workspace; retry (bounded) on a discovery miss.

    Output (stdout and stderr together) is in ``.stdout``. A command that does not end
    within ``timeout`` s is killed with its process group and the test fails.
    """
    argv = with_no_daemon(argv)
    result = None
    for attempt in range(attempts):
        proc = subprocess.Popen(_resolve(argv), cwd=ws.root, env=ws.env,
                                stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True, start_new_session=True)
        try:
            out, _ = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, 9)
            out, _ = proc.communicate(timeout=10.0)
            pytest.fail(f'{shlex.join(argv)} did not end within {timeout} s:\n{out}')
        result = subprocess.CompletedProcess(argv, proc.returncode, out)
        if not any(miss in out for miss in retry_on):
            return result
        time.sleep(0.5 * (attempt + 1))
    return result


def start(argv: Sequence[str], ws: Optional[Workspace], procs, cwd: Optional[str] = None):
    """
    Start a long-running command in its own session; output in ``proc.log_path``.

    In the workspace ``ws`` (its root and environment), or, with ``ws`` None, in this
    process's environment (the venv's console scripts). ``procs`` (the fixture, or a
    ``ProcessSet``) stops it at the end of the test, also on failure: SIGINT to its
    process group, as Ctrl-C in its terminal would, then SIGKILL.
    """
    argv = with_no_daemon(argv)
    name = os.path.basename(argv[1] if argv[0] == 'ros2' else argv[0])
    log = tempfile.NamedTemporaryFile(prefix=f'{name}-', suffix='.log', delete=False)
    try:
        proc = subprocess.Popen(_resolve(argv), cwd=cwd or (ws.root if ws else None),
                                env=ws.env if ws else ros_env(), stdin=subprocess.DEVNULL,
                                stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    finally:
        log.close()
    proc.log_path = log.name
    proc.argv = list(argv)
    proc.ctrl_c = True      # stopped like a terminal's Ctrl-C: SIGINT to the group
    return procs.add(proc)


def start_listening(argv: Sequence[str], ws: Optional[Workspace], procs, wait,
                    ready, timeout: float = 30.0, attempts: int = 3):
    """
    :func:`start` a listening command (``ros2 topic echo``) until ``ready(proc)`` holds.

    Without the daemon, ``ros2 topic echo`` gives up at once when discovery has not yet
    found the topic's type ("Could not determine the type"); a user types it again, and so
    does this, at most ``attempts`` times. ``wait(predicate, timeout)`` spins the test's
    graph while it waits. Returns the process whose output satisfied ``ready`` (or the
    last one tried, for the test's assertion message).
    """
    proc = None
    for _ in range(attempts):
        proc = start(argv, ws, procs)
        if wait(lambda: ready(proc) or proc.poll() is not None, timeout) and ready(proc):
            return proc
        if proc.poll() is None or not any(m in _log(proc) for m in DISCOVERY_MISSES):
            return proc            # still running, or failed for another reason
    return proc


def _log(proc) -> str:
    try:
        with open(proc.log_path, encoding='utf-8', errors='replace') as f:
            return f.read()
    except OSError:
        return ''


def stop_daemon(env: Dict[str, str]) -> None:
    """Stop the ros2 daemon of this domain, should anything have started one."""
    ros2 = ros2_executable()
    if ros2 is None:
        return
    status = subprocess.run([ros2, 'daemon', 'status'], env=env, stdin=subprocess.DEVNULL,
                            capture_output=True, text=True, timeout=30)
    if 'is running' in status.stdout:
        subprocess.run([ros2, 'daemon', 'stop'], env=env, stdin=subprocess.DEVNULL,
                       capture_output=True, text=True, timeout=30)


# ------------------------------------------------------------------- observing

class Probe:
    """
    An in-process node that watches what the CLI commands do (private context).

    Keeps the latest status of every ``/diagnostics`` hardware id and counts the messages
    of the topics it is asked to watch; :meth:`wait` spins it until a predicate holds.
    """

    def __init__(self, name: str = 'ros2_cli_probe') -> None:
        """Create the node in its own context and subscribe to ``/diagnostics``."""
        from diagnostic_msgs.msg import DiagnosticArray
        from quatlos_ros.ros.runtime import PrivateNode
        self._private = PrivateNode(name)
        self.node = self._private.node
        self.status: Dict[str, Dict[str, str]] = {}
        self.messages: Dict[str, list] = {}
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics,
                                      100)

    def _on_diagnostics(self, msg) -> None:
        for status in msg.status:
            self.status[status.hardware_id] = {kv.key: kv.value for kv in status.values}

    def watch(self, msg_type, topic: str, qos=None) -> list:
        """Keep every message of ``topic``; return the list they are appended to."""
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        received = self.messages.setdefault(topic, [])
        if qos is None:     # best effort matches reliable and best-effort publishers
            qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)
        self.node.create_subscription(msg_type, topic, received.append, qos)
        return received

    def value(self, hardware_id: str, key: str) -> Optional[str]:
        """Return the latest diagnostics value ``key`` of ``hardware_id`` (None if unseen)."""
        return self.status.get(hardware_id, {}).get(key)

    def wait(self, predicate, timeout: float) -> bool:
        """Spin until ``predicate()`` is true, at most ``timeout`` s; return whether it is."""
        deadline = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > deadline:
                return False
            self._private.spin_once(0.05)
        return True

    def close(self) -> None:
        """Destroy the node and its context."""
        self._private.close()
