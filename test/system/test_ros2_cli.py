"""
The README's "On a ROS 2 Jazzy system" section, run for real with the ros2 command line.

Issue 12, item 1. The commands are read from the README (:mod:`ros2_cli`), not copied: the
workspace is built by its ``colcon build`` line (the session's ``workspace`` fixture), the
two ``ros2 run`` lines start the vehicle, and then the README's own lines run one by one:
the ``ros2 topic pub`` mission, ``send_mission``, ``ros2 topic echo``, ``ros2 param set``
of an accepted and of a refused value, ``ros2 param get`` / ``describe`` and the two
``ros2 service call`` lines. ``--no-daemon`` is added where a verb has it, discovery misses
are retried (bounded), and an in-process probe checks each effect on the guidance's
diagnostics. The launch lines run in ``test_ros2_launch.py``.

Skipped, with the reason, where the ``ros2`` command line is not installed.
"""

import re
import time

import pytest

rclpy = pytest.importorskip('rclpy')
psutil = pytest.importorskip('psutil')

from geometry_msgs.msg import QuaternionStamped  # noqa: E402, I100 (after importorskip)

from quatlos_ros.ros import diagnostics as diag  # noqa: E402, I100
import ros2_cli  # noqa: E402
from ros_testing import ProcessSet, read_log  # noqa: E402

pytestmark = pytest.mark.multiprocess

COMMANDS = ros2_cli.readme_ros_commands()
GUIDANCE = '/guidance'
#: The README commands this module and test_ros2_launch.py run, by their first words.
HANDLED = [('mkdir',), ('cd',), ('ros2', 'run', 'quatlos_ros', 'simulator_node'),
           ('ros2', 'run', 'quatlos_ros', 'guidance_node'), ('ros2', 'topic', 'pub'),
           ('ros2', 'run', 'quatlos_ros', 'send_mission'), ('ros2', 'topic', 'echo'),
           ('ros2', 'param', 'set'), ('ros2', 'param', 'get'), ('ros2', 'param', 'describe'),
           ('ros2', 'service', 'call'), ('ros2', 'launch', 'quatlos_ros')]
START_TIMEOUT = 30.0


def test_every_command_of_the_readme_section_is_run_by_the_tests():
    assert len(COMMANDS) >= 15, COMMANDS
    unknown = [c for c in COMMANDS if not any(tuple(c[:len(h)]) == h for h in HANDLED)]
    assert not unknown, f'README commands no test runs: {unknown}'


class Vehicle:
    """The README's two ``ros2 run`` processes and a probe watching the guidance."""

    def __init__(self, workspace):
        self.ws = workspace
        self.procs = ProcessSet()
        self.probe = ros2_cli.Probe()
        self.attitudes = self.probe.watch(QuaternionStamped, '/desired_attitude')
        for exe in ('simulator_node', 'guidance_node'):
            ros2_cli.start(ros2_cli.one_command(COMMANDS, 'ros2', 'run', 'quatlos_ros', exe),
                           workspace, self.procs)
        assert self.probe.wait(lambda: self.value(diag.GUIDANCE_STATE) is not None,
                               START_TIMEOUT), self.procs.logs()

    def value(self, key):
        return self.probe.value(GUIDANCE, key)

    def accepted_paths(self):
        return int(self.value(diag.GUIDANCE_ACCEPTED_PATHS) or 0)

    def ensure_mission(self):
        """
        Give the guidance the README's mission if it follows none.

        Each test sets up what it needs, so it also passes run alone (``-k``) or in
        another order; in file order the earlier lines have already sent a mission.
        """
        if self.value(diag.GUIDANCE_STATE) != 'following':
            _ok(self.run('ros2', 'run', 'quatlos_ros', 'send_mission'))
        assert self.probe.wait(lambda: self.value(diag.GUIDANCE_STATE) == 'following',
                               10.0), self.probe.status

    def run(self, *prefix, timeout=30.0):
        """Run the one README command starting with ``prefix``; return its result."""
        return ros2_cli.run(ros2_cli.one_command(COMMANDS, *prefix), self.ws, timeout=timeout)

    def close(self):
        try:
            self.procs.stop_all()
        finally:
            self.probe.close()


@pytest.fixture(scope='module')
def vehicle(workspace):
    ros2_cli.require_ros2()
    v = Vehicle(workspace)
    try:
        yield v
    finally:
        v.close()


def _ok(result):
    assert result.returncode == 0, f'{result.args}: exit {result.returncode}\n{result.stdout}'
    assert 'Traceback' not in result.stdout, result.stdout
    return result.stdout


def test_readme_ros2_run_lines_start_both_nodes(vehicle):
    def both():
        return {('guidance', '/'), ('auv_simulator', '/')} <= set(
            vehicle.probe.node.get_node_names_and_namespaces())
    assert vehicle.probe.wait(both, 10.0), vehicle.procs.logs()
    for proc in vehicle.procs.procs:
        assert proc.poll() is None, read_log(proc)
        # ros2 run started the workspace's executable (lib/quatlos_ros), not the venv's.
        assert vehicle.ws.prefix in ' '.join(psutil.Process(proc.pid).children()[0].cmdline())


def test_readme_topic_pub_line_gives_the_guidance_its_path(vehicle):
    before = vehicle.accepted_paths()
    out = _ok(vehicle.run('ros2', 'topic', 'pub'))
    assert 'publishing #1' in out, out
    assert vehicle.probe.wait(lambda: vehicle.accepted_paths() == before + 1,
                              10.0), vehicle.probe.status
    assert vehicle.value(diag.GUIDANCE_NUM_SEGMENTS) == '2'
    # Odometry flows, so the guidance answers it.
    assert vehicle.probe.wait(lambda: len(vehicle.attitudes) >= 5, 10.0), \
        vehicle.procs.logs()


def test_readme_send_mission_line_reports_the_accepted_mission(vehicle):
    before = vehicle.accepted_paths()
    out = _ok(vehicle.run('ros2', 'run', 'quatlos_ros', 'send_mission'))
    assert "/guidance accepted mission 'square'" in out, out
    assert '5 waypoints, 4 segments in use' in out, out
    assert vehicle.probe.wait(lambda: vehicle.accepted_paths() == before + 1,
                              10.0), vehicle.probe.status
    assert vehicle.value(diag.GUIDANCE_NUM_SEGMENTS) == '4'


def test_readme_topic_echo_line_prints_the_desired_attitude(vehicle):
    vehicle.ensure_mission()        # the guidance answers odometry only with a path
    procs = ProcessSet()
    try:
        echo = ros2_cli.start_listening(
            ros2_cli.one_command(COMMANDS, 'ros2', 'topic', 'echo'), vehicle.ws, procs,
            vehicle.probe.wait, lambda proc: read_log(proc).count('---') >= 2)
        assert read_log(echo).count('---') >= 2, read_log(echo)
        text = read_log(echo)
        first = text.split('---')[0]
        for field in ('header:', 'stamp:', 'frame_id: world_ned', 'quaternion:', 'w:'):
            assert field in first, text
        # One clock: the answer carries the simulator's stamp, on the wall clock's base.
        sec = int(re.search(r'sec: (\d+)', first).group(1))
        assert abs(sec - time.time()) < 60.0, first
    finally:
        codes = procs.stop_all()
    # ros2cli turns Ctrl-C into exit code 2 (the signal's number), without a traceback;
    # when rclpy's own SIGINT handler shuts the context down first, the executor raises
    # ExternalShutdownException instead, which ros2cli exits with as 15 (its cli.py maps
    # it to SIGTERM's number). When the context goes down while the executor is inside a
    # wait or a take, rclpy raises its RCLError '!rclpy.ok()' (a RuntimeError), which
    # ros2cli prints as that one line and exits with 1. Which one wins is a race; all three
    # are a clean stop. Earlier tries that gave up before discovery found the type exited
    # 1 by themselves (with no such line).
    log = read_log(echo)
    shutdown_race = codes[echo.pid] == 1 and log.rstrip().endswith('---\n!rclpy.ok()')
    assert codes[echo.pid] in (0, 2, 15) or shutdown_race, (codes, log)
    assert all(code == 1 for pid, code in codes.items() if pid != echo.pid), codes
    assert 'Traceback' not in read_log(echo)


def test_readme_param_set_lines_accept_a_good_value_and_refuse_a_bad_one(vehicle):
    vehicle.ensure_mission()        # the refusal names the path's shortest segment
    good, bad = ros2_cli.commands_starting(COMMANDS, 'ros2', 'param', 'set')
    assert 'Set parameter successful' in _ok(ros2_cli.run(good, vehicle.ws))
    applied = f'parameters updated: {good[4]}={float(good[5])!r}'
    guidance = vehicle.procs.procs[1]
    assert vehicle.probe.wait(lambda: applied in read_log(guidance), 5.0), read_log(guidance)
    refused = _ok(ros2_cli.run(bad, vehicle.ws))
    # ros2cli prints the node's reason (and exits 0 all the same).
    assert 'Setting parameter failed' in refused, refused
    assert 'acceptance radius' in refused and 'segment' in refused, refused
    assert vehicle.probe.wait(
        lambda: 'acceptance' in (vehicle.value(diag.GUIDANCE_LAST_PARAMETER_REFUSAL) or ''),
        5.0), vehicle.probe.status
    # The README's get line: the old value kept.
    kept = _ok(vehicle.run('ros2', 'param', 'get'))
    assert 'Double value is: 3.0' in kept, kept


def test_readme_param_describe_line_shows_the_description_unit_and_range(vehicle):
    out = _ok(vehicle.run('ros2', 'param', 'describe'))
    for text in ('Parameter name: lookahead_horizontal', 'Type: double', '[m]',
                 'Min value: 0.01', 'Max value: 10000.0'):
        assert text in out, out


def test_readme_service_call_lines_pause_the_output_and_drop_the_path(vehicle):
    enable, reset = ros2_cli.commands_starting(COMMANDS, 'ros2', 'service', 'call')
    assert enable[3] == '/guidance/enable' and reset[3] == '/guidance/reset'
    out = _ok(ros2_cli.run(enable, vehicle.ws))
    assert "success=True, message='output paused'" in out, out
    assert vehicle.probe.wait(lambda: vehicle.value(diag.GUIDANCE_OUTPUT) == 'paused', 5.0)
    out = _ok(ros2_cli.run(reset, vehicle.ws))
    assert "success=True, message='path dropped, idle'" in out, out
    assert vehicle.probe.wait(lambda: vehicle.value(diag.GUIDANCE_STATE) == 'idle', 5.0), \
        vehicle.probe.status
