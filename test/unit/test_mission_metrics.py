"""
Tests of the track-error metrics of MissionResult (the one copy the demo uses too).

A synthetic result with errors chosen so every figure is known in closed form.
"""

from dataclasses import replace
import math

import numpy as np
import pytest

from quatlos_ros.sim import MissionResult
from quatlos_ros.sim.missions import error_statistics, STEADY_ALONG_TRACK

# Samples 0, 1 outside 1 m; converged from sample 2 (|(y_e, z_e)| = 0.6 m) on, the
# turn transient of sample 6 included; steady from 30 m along the (new) segment:
# samples 7..10 (sample 5 at 29.9 m is not).
CROSS = [4.0, 2.0, 0.6, -0.6, 0.6, -0.6, 3.0, 0.3, -0.3, 0.3, -0.3]
VERTICAL = [1.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.4, -0.4, 0.4, -0.4]
ALONG = [0.0, 5.0, 10.0, 20.0, 25.0, 29.9, 2.0, 30.0, 40.0, 50.0, 60.0]
SEGMENT = [0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 1]


def synthetic(cross=CROSS, vertical=VERTICAL, along=ALONG, **changes) -> MissionResult:
    """Return a MissionResult with the given errors (m), 10 Hz, other signals neutral."""
    n = len(cross)
    zeros3 = np.zeros((n, 3))
    identity = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    result = MissionResult(
        t=np.arange(n) * 0.1, position=zeros3, attitude=identity, velocity=np.zeros((n, 5)),
        desired_attitude=identity, cross_track_error=np.array(cross, dtype=float),
        vertical_track_error=np.array(vertical, dtype=float),
        along_track_error=np.array(along, dtype=float),
        active_segment=np.array(SEGMENT[:n]), los_point=zeros3,
        distance_to_go=np.zeros(n), tau=zeros3,
        waypoints=np.array([[0.0, 0.0, 0.0], [100.0, 0.0, 0.0], [100.0, 100.0, 0.0]]),
        completed=True, completion_time=(n - 1) * 0.1, duration=(n - 1) * 0.1,
        wall_time=0.01, pitch_limit_count=0)
    return replace(result, **changes)


def test_convergence_is_the_first_sample_inside_the_threshold():
    r = synthetic()
    assert r.convergence_time == pytest.approx(0.2)
    np.testing.assert_array_equal(r.converged, [False, False] + [True] * 9)
    m = r.track_error_metrics()
    assert m['convergence']['time_s'] == r.convergence_time
    assert '1 m' in m['convergence']['definition']


def test_errors_after_convergence_include_later_transients():
    m = synthetic().track_error_metrics()
    # converged cross-track: four of 0.6, the 3.0 transient, four of 0.3
    assert m['cross_track_error'] == {
        'rms': pytest.approx(math.sqrt((4 * 0.36 + 9.0 + 4 * 0.09) / 9)), 'max': 3.0,
        'samples': 9}
    assert m['vertical_track_error'] == {
        'rms': pytest.approx(math.sqrt(4 * 0.16 / 9)), 'max': 0.4, 'samples': 9}


def test_steady_errors_are_the_converged_samples_far_enough_along_their_segment():
    r = synthetic()
    assert STEADY_ALONG_TRACK == 30.0 and r.steady_along_track == STEADY_ALONG_TRACK
    np.testing.assert_array_equal(np.flatnonzero(r.steady), [7, 8, 9, 10])
    m = r.track_error_metrics()
    assert m['steady_cross_track_error'] == {'rms': pytest.approx(0.3), 'max': 0.3,
                                             'samples': 4}
    assert m['steady_vertical_track_error'] == {'rms': pytest.approx(0.4), 'max': 0.4,
                                                'samples': 4}


def test_summary_gives_the_same_figures_flat():
    r = synthetic()
    m, s = r.track_error_metrics(), r.summary()
    for key in ('cross_track_error', 'vertical_track_error', 'steady_cross_track_error',
                'steady_vertical_track_error'):
        assert s[f'rms_{key}'] == m[key]['rms']
        assert s[f'max_{key}'] == m[key]['max']
    assert s['convergence_time'] == r.convergence_time
    assert r.rms_cross_track_error == s['rms_cross_track_error']
    assert r.max_vertical_track_error == 0.4


def test_threshold_and_steady_distance_change_the_figures():
    wide = synthetic(convergence_threshold=5.0)
    assert wide.convergence_time == 0.0
    assert wide.track_error_metrics()['cross_track_error']['max'] == 4.0
    near = synthetic(steady_along_track=20.0)     # now samples 3, 4, 5 too
    assert near.track_error_metrics()['steady_cross_track_error']['samples'] == 7


def test_a_run_that_never_converges_has_no_error_figures():
    r = synthetic(cross=[5.0] * 11)
    m = r.track_error_metrics()
    assert r.convergence_time is None and m['convergence']['time_s'] is None
    for key in ('cross_track_error', 'vertical_track_error', 'steady_cross_track_error'):
        assert m[key] == {'rms': None, 'max': None, 'samples': 0}
    s = r.summary()
    assert math.isnan(s['rms_cross_track_error']) and math.isnan(s['max_steady_cross_track_error'])


def test_nan_errors_of_a_recorded_run_do_not_count_as_converged():
    cross = [math.nan, math.nan] + CROSS[2:]
    r = synthetic(cross=cross)
    assert r.convergence_time == pytest.approx(0.2)


def test_error_statistics_take_absolute_values():
    assert error_statistics([-3.0, 4.0]) == {'rms': pytest.approx(math.sqrt(12.5)),
                                             'max': 4.0, 'samples': 2}
    assert error_statistics([]) == {'rms': None, 'max': None, 'samples': 0}


def test_the_convergence_definition_states_the_threshold_and_the_steady_distance():
    m = synthetic(convergence_threshold=2.5, steady_along_track=40.0).track_error_metrics()
    assert m['convergence']['definition'] == (
        'from the first sample with sqrt(y_e^2 + z_e^2) < 2.5 m; steady = converged samples '
        'at least 40 m along the active segment')


def test_error_statistics_of_single_precision_errors_are_computed_in_double_precision():
    values = np.array([0.1, -0.2, 0.3, 1e-4, -7.7], dtype=np.float32)
    wide = values.astype(float)                 # the same numbers, exactly
    expected = math.sqrt(math.fsum(v * v for v in wide) / len(wide))
    stats = error_statistics(values)
    assert stats['rms'] == pytest.approx(expected, rel=1e-15)
    assert stats['max'] == float(np.float32(7.7)) and stats['samples'] == 5


def test_error_statistics_take_every_element_of_any_shape():
    grid = [[3.0, -4.0], [0.0, 0.0]]
    assert error_statistics(grid) == {'rms': 2.5, 'max': 4.0, 'samples': 4}
    assert error_statistics(-2.0) == {'rms': 2.0, 'max': 2.0, 'samples': 1}
