"""
The README's ``ros2 launch`` lines, run for real (issue 12, items 1 and 2).

Each launch line of the README's "On a ROS 2 Jazzy system" section runs as written, in the
session's colcon workspace: the simulated vehicle with a mission, the two-vehicle fleet in
lockstep, and the real-vehicle guidance on ENU odometry remapped from
``/odometry/filtered`` (fed here by a probe node). Each is checked for what it promises
(mission accepted by the right guidance, odometry and answers flowing, frames), then
stopped as Ctrl-C stops it (SIGINT to its process group): ``ros2 launch`` must exit 0 and
report every process it started as finished cleanly.

Skipped, with the reason, where the ``ros2`` command line is not installed.
"""

import re
import time

import pytest

rclpy = pytest.importorskip('rclpy')

from geometry_msgs.msg import QuaternionStamped  # noqa: E402, I100 (after importorskip)
from nav_msgs.msg import Odometry  # noqa: E402

from enu import attitude_to_enu  # noqa: E402, I100
from quatlos_ros.guidance import quaternion as quat  # noqa: E402
from quatlos_ros.ros import conversions as conv  # noqa: E402
from quatlos_ros.ros import diagnostics as diag  # noqa: E402
import ros2_cli  # noqa: E402
from ros_testing import read_log, stop  # noqa: E402

pytestmark = pytest.mark.multiprocess

COMMANDS = ros2_cli.readme_ros_commands()
START_TIMEOUT = 40.0


def _launch_line(launch_file):
    return ros2_cli.one_command(COMMANDS, 'ros2', 'launch', 'quatlos_ros', launch_file)


@pytest.fixture
def probe():
    p = ros2_cli.Probe('launch_probe')
    try:
        yield p
    finally:
        p.close()


def _start(workspace, procs, launch_file):
    ros2_cli.require_ros2()
    return ros2_cli.start(_launch_line(launch_file), workspace, procs)


def _wait_log(probe, proc, *needles, timeout=START_TIMEOUT):
    ok = probe.wait(lambda: all(n in read_log(proc) for n in needles)
                    or proc.poll() is not None, timeout)
    assert ok and proc.poll() is None, read_log(proc)


def _stop_cleanly(procs, proc, expected):
    """Ctrl-C the launch; check it exits 0 and every process finished cleanly."""
    started = re.findall(r'\[INFO\] \[([\w-]+)\]: process started with pid', read_log(proc))
    assert len(started) == expected, read_log(proc)
    code = stop(proc, timeout=20.0)
    log = read_log(proc)
    assert code == 0, log
    for name in started:
        assert f'[INFO] [{name}]: process has finished cleanly' in log, log
    assert 'Traceback' not in log and 'process has died' not in log, log


def test_simulated_vehicle_launch_sends_the_mission_and_finishes_cleanly(
        workspace, procs, probe):
    odometry = probe.watch(Odometry, '/odom')
    proc = _start(workspace, procs, 'simulated_vehicle.launch.py')
    _wait_log(probe, proc, "/guidance accepted mission 'square'",
              '[send_mission-3]: process has finished cleanly')
    assert probe.wait(lambda: probe.value('/guidance', diag.GUIDANCE_STATE) == 'following'
                      and len(odometry) >= 10, 15.0), read_log(proc)
    # Real time without /clock: odometry stamped on the ROS (wall) clock.
    stamp = conv.stamp_to_nanoseconds(odometry[-1].header.stamp) * 1e-9
    assert abs(stamp - time.time()) < 5.0, stamp
    _stop_cleanly(procs, proc, expected=3)


def test_fleet_launch_brings_up_two_namespaced_vehicles_from_one_command(
        workspace, procs, probe):
    odometry = {ns: probe.watch(Odometry, f'/{ns}/odom') for ns in ('auv1', 'auv2')}
    proc = _start(workspace, procs, 'fleet.launch.py')
    _wait_log(probe, proc, "/auv1/guidance accepted mission 'dive'",
              "/auv2/guidance accepted mission 'dive'")

    # Both flew: past the first leg (x = 60 m) from the start at x = 0. Lockstep flies the
    # 180 m mission in well under a second of wall time, often before the probe is
    # matched, so the probe may only see the held end position (republished every second).
    def both_flew():
        return all(o and o[-1].pose.pose.position.x > 60.0 for o in odometry.values())
    assert probe.wait(both_flew, 20.0), read_log(proc)
    for ns, msgs in odometry.items():
        # Lockstep without /clock: each vehicle's own simulation time, from 0, not the wall
        # clock's 1.8e9 s. In lockstep it runs 100+ times faster than the wall clock once
        # the guidance answers (a completed mission too), so the bound is generous: 1e6 s
        # of simulation time is hours of this test's wall time away.
        assert 0 < msgs[-1].header.stamp.sec < 1_000_000, msgs[-1].header.stamp
        # In lockstep a vehicle flies as fast as the round trip allows: on a quick machine
        # the 180 m mission may already be flown (complete) by the time this looks.
        assert probe.wait(lambda: probe.value(f'/{ns}/guidance', diag.GUIDANCE_STATE)
                          in ('following', 'complete'), 5.0), probe.status
        assert probe.wait(lambda: probe.value(f'/{ns}/auv_simulator',
                                              diag.SIMULATOR_LOCKSTEP) == 'true', 5.0)
    _stop_cleanly(procs, proc, expected=6)


def test_real_vehicle_launch_guides_enu_odometry_remapped_from_its_topic(
        workspace, procs, probe):
    line = _launch_line('real_vehicle.launch.py')
    topic = next(a.split(':=', 1)[1] for a in line if a.startswith('odom_topic:='))
    frame = next(a.split(':=', 1)[1] for a in line if a.startswith('world_frame:='))
    answers = probe.watch(QuaternionStamped, '/desired_attitude')
    publisher = probe.node.create_publisher(Odometry, topic, 10)
    proc = _start(workspace, procs, 'real_vehicle.launch.py')
    _wait_log(probe, proc, "/guidance accepted mission 'square_enu'",
              '[send_mission-2]: process has finished cleanly')
    attitude = attitude_to_enu(quat.from_yaw_pitch(0.2, 0.0))     # ENU / FLU odometry
    k = 0

    def answered():
        nonlocal k
        k += 1
        publisher.publish(conv.make_odometry(
            conv.nanoseconds_to_stamp(k * 100_000_000), frame, 'base_link',
            [1.0, 10.0, -5.5], attitude, [1.5, 0.0, 0.0]))
        return len(answers) >= 3
    assert probe.wait(answered, 20.0), read_log(proc)
    assert {a.header.frame_id for a in answers} == {frame}
    assert probe.wait(lambda: probe.value('/guidance', diag.GUIDANCE_STATE) == 'following',
                      5.0), probe.status
    _stop_cleanly(procs, proc, expected=2)
