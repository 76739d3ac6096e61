"""
MissionResult's derived signals and summary, on hand-made signals (quatlos_ros.sim.missions).

The result is built here field by field, with signals whose RMS, peak, convergence time
and along-path distance are known in closed form, so these tests hold whatever runs the
mission; ``default_initial_state`` is checked on the geometry of the first segment.
"""

import math

import numpy as np
import pytest

from quatlos_ros.guidance import quaternion
from quatlos_ros.sim import vehicle
from quatlos_ros.sim.config import default_initial_state
from quatlos_ros.sim.missions import MissionResult

WAYPOINTS = np.array([[0.0, 0.0, 0.0], [30.0, 0.0, 40.0], [30.0, 20.0, 40.0]])  # 50 + 20 m


def _result(y_e, z_e, **fields):
    n = len(y_e)
    t = np.arange(n) * 0.5
    psi = np.linspace(-3.0, 3.0, n)
    theta = np.linspace(-1.2, 1.2, n)
    values = {
        't': t, 'position': np.zeros((n, 3)),
        'attitude': quaternion.from_yaw_pitch_batch(psi, theta),
        'velocity': np.zeros((n, 5)),
        'desired_attitude': quaternion.from_yaw_pitch_batch(-psi, -theta),
        'cross_track_error': np.asarray(y_e, dtype=float),
        'vertical_track_error': np.asarray(z_e, dtype=float),
        'along_track_error': np.linspace(0.0, 10.0, n),
        'active_segment': np.zeros(n, dtype=int), 'los_point': np.zeros((n, 3)),
        'distance_to_go': np.zeros(n), 'tau': np.zeros((n, 3)), 'waypoints': WAYPOINTS,
        'completed': True, 'completion_time': float(t[-1]), 'duration': float(t[-1]),
        'wall_time': 0.25, 'pitch_limit_count': 3}
    values.update(fields)
    return MissionResult(**values)


def test_attitude_signals_are_the_yaw_and_pitch_of_the_quaternions():
    r = _result(np.zeros(7), np.zeros(7))
    psi, theta = np.linspace(-3.0, 3.0, 7), np.linspace(-1.2, 1.2, 7)
    np.testing.assert_allclose(r.psi, psi, atol=1e-12)
    np.testing.assert_allclose(r.theta, theta, atol=1e-12)
    np.testing.assert_allclose(r.psi_d, -psi, atol=1e-12)
    np.testing.assert_allclose(r.theta_d, -theta, atol=1e-12)


def test_errors_count_from_the_first_sample_inside_the_threshold():
    # Track error sqrt(y_e^2 + z_e^2): 5, 5, 0.5 (converged at t = 1.0), then 3, 4, 0.
    y_e = np.array([3.0, -4.0, 0.3, 3.0, 0.0, 0.0])
    z_e = np.array([-4.0, 3.0, -0.4, 0.0, -4.0, 0.0])
    r = _result(y_e, z_e, convergence_threshold=1.0)
    np.testing.assert_allclose(r.track_error, [5.0, 5.0, 0.5, 3.0, 4.0, 0.0])
    assert r.convergence_time == 1.0
    s = r.summary()
    after_y, after_z = y_e[2:], z_e[2:]
    assert s['convergence_time'] == 1.0
    assert s['rms_cross_track_error'] == pytest.approx(math.sqrt(np.mean(after_y ** 2)))
    assert s['max_cross_track_error'] == 3.0
    assert s['rms_vertical_track_error'] == pytest.approx(math.sqrt(np.mean(after_z ** 2)))
    assert s['max_vertical_track_error'] == 4.0
    assert r.rms_cross_track_error == s['rms_cross_track_error']
    assert r.max_cross_track_error == s['max_cross_track_error']
    assert r.rms_vertical_track_error == s['rms_vertical_track_error']
    assert r.max_vertical_track_error == s['max_vertical_track_error']
    # A sample exactly on the threshold has not converged: 0.5 < 0.5 is false.
    on_threshold = _result(y_e, z_e, convergence_threshold=0.5)
    assert on_threshold.convergence_time == 2.5
    assert on_threshold.summary()['max_cross_track_error'] == 0.0


def test_a_mission_that_never_converges_has_no_error_figures():
    r = _result([2.0, -2.0, 2.0], [0.0, 0.0, 0.0], convergence_threshold=1.0)
    assert r.convergence_time is None
    s = r.summary()
    for key in ('rms_cross_track_error', 'max_cross_track_error',
                'rms_vertical_track_error', 'max_vertical_track_error'):
        assert math.isnan(s[key]), key


def test_summary_passes_the_run_figures_through():
    r = _result([0.0, 0.0], [0.0, 0.0], completed=False, completion_time=None,
                duration=120.0, wall_time=0.5, pitch_limit_count=7)
    s = r.summary()
    assert s['completed'] is False and s['time_to_complete'] is None
    assert s['duration'] == 120.0 and s['real_time_factor'] == 240.0
    assert s['pitch_limit_count'] == 7
    assert set(s) == {'completed', 'time_to_complete', 'convergence_time',
                      'rms_cross_track_error', 'max_cross_track_error',
                      'rms_vertical_track_error', 'max_vertical_track_error',
                      'rms_steady_cross_track_error', 'max_steady_cross_track_error',
                      'rms_steady_vertical_track_error', 'max_steady_vertical_track_error',
                      'duration', 'real_time_factor', 'pitch_limit_count'}
    assert _result([0.0], [0.0], wall_time=0.0).real_time_factor == math.inf


def test_along_path_distance_adds_the_finished_segments_in_3d():
    # Segment 0 is 50 m long (30 m north, 40 m down); segment 1 is 20 m.
    r = _result(np.zeros(4), np.zeros(4), active_segment=np.array([0, 0, 1, 1]),
                along_track_error=np.array([0.0, 12.5, 0.0, 7.0]))
    np.testing.assert_allclose(r.along_path_distance, [0.0, 12.5, 50.0, 57.0])


def test_default_initial_state_starts_on_the_first_waypoint_heading_along_it():
    s = default_initial_state([[5.0, -3.0, 2.0], [5.0, 7.0, 9.0], [0.0, 0.0, 0.0]], 1.2)
    np.testing.assert_array_equal(
        s, vehicle.initial_state((5.0, -3.0, 2.0), psi=math.pi / 2, u=1.2))
    s = default_initial_state([[1.0, 1.0, 0.0], [-2.0, -2.0, 0.0]], 0.5)
    assert s[4] == pytest.approx(-3.0 * math.pi / 4)
    assert s[3] == 0.0 and s[5] == 0.5
    # A vertical first segment has no azimuth: north.
    s = default_initial_state([[1.0, 2.0, 0.0], [1.0, 2.0, 10.0]], 1.0)
    np.testing.assert_array_equal(s, vehicle.initial_state((1.0, 2.0, 0.0), psi=0.0, u=1.0))


def test_default_initial_state_heads_north_on_a_vertical_first_segment_of_any_zero_sign():
    # -0.0 - 0.0 is -0.0, and atan2(0.0, -0.0) is pi: the azimuth of no horizontal run
    # must not come from the signs of zeros.
    for start, end in (([0.0, 0.0, 0.0], [-0.0, 0.0, 10.0]),
                       ([0.0, 0.0, 0.0], [-0.0, -0.0, 10.0])):
        assert default_initial_state([start, end], 1.0)[4] == 0.0


def test_default_initial_state_depends_on_the_first_segment_only():
    later = [[1.0, 2.0, 0.0], [4.0, 6.0, 0.0], [math.nan, 0.0, math.inf]]
    np.testing.assert_array_equal(
        default_initial_state(later, 1.0),
        vehicle.initial_state((1.0, 2.0, 0.0), psi=math.atan2(4.0, 3.0), u=1.0))


@pytest.mark.parametrize('waypoints', [[['a', 'b', 'c'], ['d', 'e', 'f']],
                                       [[0.0, None, 0.0], [1.0, 0.0, 0.0]],
                                       [[0.0, 0.0, 0.0], [1.0, 0.0]]])
def test_default_initial_state_of_waypoints_that_are_no_numbers_is_the_origin_at_rest(
        waypoints):
    np.testing.assert_array_equal(default_initial_state(waypoints, 1.5),
                                  vehicle.initial_state(u=1.5))


@pytest.mark.parametrize('waypoints', [[[1.0, 2.0, 3.0]], [[1.0, 2.0], [3.0, 4.0]],
                                       [1.0, 2.0, 3.0]])
def test_default_initial_state_of_a_malformed_path_is_at_rest_heading_north_at_the_origin(
        waypoints):
    # The path itself is rejected later, with its reason; the state must just be valid.
    np.testing.assert_array_equal(default_initial_state(waypoints, 1.5),
                                  vehicle.initial_state(u=1.5))
