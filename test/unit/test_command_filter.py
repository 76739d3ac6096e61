"""Tests of the command filter on the desired attitude (MATH.md §9.5), alone and in Guidance."""

import math

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

from quatlos_ros.guidance import Guidance, GuidanceConfig, quaternion as quat
from quatlos_ros.guidance.command_filter import CommandFilter, filter_step

_angle = st.floats(-math.pi, math.pi)


def _pair(angle):
    return (math.cos(angle), math.sin(angle))


def _angle_of(pair):
    return math.atan2(pair[1], pair[0])


def _wrapped(angle):
    return math.atan2(math.sin(angle), math.cos(angle))


@settings(max_examples=500, deadline=None)
@given(_angle, _angle, st.floats(0.0, 50.0), st.floats(0.0, 2.0))
def test_a_filter_step_turns_towards_the_target_by_at_most_2_omega_h(filtered, target,
                                                                     bandwidth, h):
    gain = bandwidth * h / (1.0 + bandwidth * h)
    new = _angle_of(filter_step(_pair(filtered), _pair(target), gain))
    error = _wrapped(target - filtered)
    moved = _wrapped(new - filtered)
    assert abs(moved) <= 2.0 * gain + 1e-12 and abs(moved) <= 2.0 * bandwidth * h + 1e-12
    assert abs(moved) <= abs(error) + 1e-12                   # never past the target
    assert moved * error >= 0.0 or abs(moved) <= 1e-12        # towards it


def test_small_errors_decay_as_backward_euler_of_the_bandwidth():
    """e_{k+1} = e_k / (1 + omega h) for small errors: a first-order filter of bandwidth omega."""
    omega, h = 0.5, 0.1
    gain = omega * h / (1.0 + omega * h)
    state = _pair(0.0)
    for k in range(1, 200):
        state = filter_step(state, _pair(1e-3), gain)
        expected = 1e-3 * (1.0 - (1.0 + omega * h) ** -k)
        assert _angle_of(state) == pytest.approx(expected, rel=2e-7, abs=1e-15)


@pytest.mark.parametrize('omega, h', [(0.5, 0.1), (2.0, 0.25), (0.2, 1.0)])
def test_the_filter_object_decays_small_errors_at_its_bandwidth_in_both_planes(omega, h):
    """Heading and pitch errors shrink by 1 / (1 + omega h) per step (MATH.md §9.5)."""
    f = CommandFilter(omega)
    f.step(quat.from_yaw_pitch(0.4, -0.1), h)
    for k in range(1, 40):
        q = f.step(quat.from_yaw_pitch(0.4 + 1e-3, -0.1 - 1e-3), h)
        remaining = (1.0 + omega * h) ** -k
        psi, theta = quat.to_yaw_pitch(q)
        assert psi - 0.4 == pytest.approx(1e-3 * (1.0 - remaining), rel=1e-6)
        assert theta + 0.1 == pytest.approx(-1e-3 * (1.0 - remaining), rel=1e-6)


def test_the_filter_starts_on_the_command_holds_without_time_and_keeps_zero_roll():
    f = CommandFilter(1.0)
    first = quat.from_yaw_pitch(0.3, -0.2)
    assert f.step(first, 0.1) == pytest.approx(first, abs=1e-15)
    target = quat.from_yaw_pitch(2.5, 0.6)
    held = f.step(target, 0.0)
    assert held == f.output and held == pytest.approx(first, abs=1e-15)
    q = first
    for _ in range(400):
        q = f.step(target, 0.1)
        assert abs(quat.roll(q)) <= 1e-12 and abs(quat.norm(q) - 1.0) <= 1e-15 and q[0] >= 0
    assert quat.to_yaw_pitch(q) == pytest.approx((2.5, 0.6), abs=1e-6)
    f.reset()
    assert f.output is None and f.step(first, 0.1) == pytest.approx(first, abs=1e-15)


SQUARE = [[0.0, 0.0, 5.0], [60.0, 0.0, 5.0], [60.0, 60.0, 5.0]]


def _fly_straight_through_the_corner(config):
    """Step Guidance along the first leg and on, past a sharp 90° switch; return outputs."""
    g = Guidance(config)
    g.set_path(SQUARE, position=SQUARE[0])
    outs = []
    for k, x in enumerate(np.arange(0.0, 70.0, 0.15)):
        outs.append(g.step((min(x, 60.0), max(0.0, x - 60.0), 5.0), (1.5, 0.0, 0.0),
                           None, 0.1 * k))
    return outs


def test_the_filtered_command_is_continuous_across_a_switch():
    raw = _fly_straight_through_the_corner(GuidanceConfig(turn_radius=0.0))
    filtered = _fly_straight_through_the_corner(
        GuidanceConfig(turn_radius=0.0, command_filter_bandwidth=0.5))
    switch = next(i for i, out in enumerate(raw) if out.switched)
    yaw = [quat.yaw(out.quaternion) for out in raw]
    assert abs(_wrapped(yaw[switch] - yaw[switch - 1])) > 0.5       # the law jumps
    yaw_f = [quat.yaw(out.quaternion) for out in filtered]
    jumps = [abs(_wrapped(b - a)) for a, b in zip(yaw_f, yaw_f[1:])]
    assert max(jumps) <= 2.0 * 0.5 * 0.1 + 1e-12
    # The law's own command is still there, unfiltered.
    assert filtered[switch].law_quaternion == raw[switch].quaternion


def test_without_stamps_the_filter_is_bypassed():
    g = Guidance(GuidanceConfig(command_filter_bandwidth=0.5))
    g.set_path(SQUARE, position=SQUARE[0])
    for p in ((0.0, 5.0, 5.0), (1.0, -5.0, 5.0)):
        out = g.step(p, (1.5, 0.0, 0.0))
        assert out.quaternion == out.law_quaternion


def test_a_new_path_restarts_the_filter_on_the_new_command():
    g = Guidance(GuidanceConfig(command_filter_bandwidth=0.1))
    g.set_path(SQUARE, position=SQUARE[0])
    g.step((0.0, 0.0, 5.0), None, None, 0.0)
    g.set_path([[0.0, 0.0, 5.0], [0.0, -60.0, 5.0]], position=(0.0, 0.0, 5.0))
    out = g.step((0.0, 0.0, 5.0), None, None, 0.1)
    assert out.quaternion == out.law_quaternion
    assert quat.yaw(out.quaternion) == pytest.approx(-math.pi / 2.0)
