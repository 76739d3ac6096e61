"""
A mistyped key in a parameter file, given to the real node processes (issue 12, item 6).

Each console script gets ``--params-file`` with one correct and one mistyped key. The
process must start, log a warning naming the unknown key and the closest declared name,
and run with the correct key applied and the default for the mistyped one.
"""

import time

import pytest

rclpy = pytest.importorskip('rclpy')

from quatlos_ros.guidance import GuidanceConfig  # noqa: E402, I100 (after importorskip)
import ros_testing  # noqa: E402, I100

pytestmark = pytest.mark.multiprocess

START_TIMEOUT = 20.0


def _wait_for_log(proc, *needles, timeout=START_TIMEOUT):
    """Return the process log once it holds every needle (bounded), else fail with it."""
    deadline = time.monotonic() + timeout
    while True:
        log = ros_testing.read_log(proc)
        if all(n in log for n in needles):
            return log
        assert proc.poll() is None, f'exited with {proc.returncode}:\n{log}'
        assert time.monotonic() < deadline, f'no {needles} within {timeout} s:\n{log}'
        time.sleep(0.1)


def _start(procs, tmp_path, exe, params_yaml, *needles):
    """Start ``exe`` with a parameter file; return its log and its one warning line."""
    params = tmp_path / f'{exe}.yaml'
    params.write_text(params_yaml)
    proc = procs.spawn(exe, '--params-file', str(params))
    log = _wait_for_log(proc, 'unknown parameter', *needles)
    (warning,) = [ln for ln in log.splitlines() if 'unknown parameter' in ln]
    assert 'WARN' in warning and proc.poll() is None, log
    return log, warning


def test_guidance_warns_about_a_mistyped_key_and_applies_the_others(procs, tmp_path):
    log, warning = _start(procs, tmp_path, 'guidance_node',
                          '/**:\n  guidance:\n    ros__parameters:\n'
                          '      lookahead_horizantal: 5.0\n'
                          '      acceptance_radius: 2.0\n', 'guidance ready')
    assert "'lookahead_horizantal'" in warning
    assert "did you mean 'lookahead_horizontal'" in warning
    ready = next(ln for ln in log.splitlines() if 'guidance ready' in ln)
    d = GuidanceConfig()      # the defaults, for the keys the file does not set
    assert f'lookahead {d.lookahead_horizontal:g}/{d.lookahead_vertical:g} m' in ready, ready
    assert 'acceptance radius 2 m' in ready, ready


def test_simulator_warns_about_the_old_current_name_and_runs(procs, tmp_path):
    _, warning = _start(procs, tmp_path, 'simulator_node',
                        '/**/auv_simulator:\n  ros__parameters:\n'
                        '    current_velocity: [0.3, 0.0, 0.0]\n'
                        '    lockstep: true\n', 'lockstep: holding')
    assert "'current_velocity'" in warning and "did you mean 'current_ned'" in warning
