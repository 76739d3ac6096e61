"""
What the batch forms of the LOS laws accept, and that it gives the scalar laws row by row.

Per-row segments that mix vertical and sloped ones, with per-row or single attitudes
(including one whose heading is undefined), without a floating-point warning; integer and
float32 input; and the errors for arrays of the wrong shape, which name the argument.
"""

import math
import warnings

import numpy as np
import pytest
from quatlos_ros.guidance import los
from quatlos_ros.guidance import quaternion as quat


def _sign_free(p, q):
    p, q = np.asarray(p, dtype=float), np.asarray(q, dtype=float)
    return min(np.abs(p - q).max(), np.abs(p + q).max())


def _mixed(n=9, seed=31):
    """Positions and per-row segments; every third segment is exactly vertical."""
    rng = np.random.default_rng(seed)
    positions = rng.normal(0.0, 30.0, (n, 3))
    wp_from = rng.normal(0.0, 30.0, (n, 3))
    wp_to = wp_from + rng.normal(0.0, 30.0, (n, 3))
    wp_to[::3, :2] = wp_from[::3, :2]
    velocities = rng.normal(0.0, 1.0, (n, 3)) + [1.5, 0.0, 0.0]
    attitudes = quat.from_yaw_pitch_batch(rng.uniform(-3, 3, n), rng.uniform(-1.2, 1.2, n))
    attitudes[3] = (0.5, -0.5, 0.5, 0.5)          # nose vertical: heading undefined, north
    return positions, wp_from, wp_to, velocities, attitudes


def _assert_rows_equal_scalar(batch, scalar_law, n):
    for i in range(n):
        cmd = scalar_law(i)
        assert _sign_free(batch.quaternion[i], cmd.quaternion) <= 1e-12, i
        assert batch.cross_track_error[i] == pytest.approx(cmd.cross_track_error,
                                                           abs=1e-9), i
        assert batch.along_track_error[i] == pytest.approx(cmd.along_track_error,
                                                           abs=1e-9), i
        np.testing.assert_allclose(batch.los_point[i], cmd.los_point, atol=1e-9)


@pytest.mark.parametrize('single_attitude', [False, True], ids=['per-row', 'one-for-all'])
def test_batch_forms_on_mixed_vertical_and_sloped_segments_equal_the_scalar_laws(
        single_attitude):
    positions, wp_from, wp_to, velocities, attitudes = _mixed()
    if single_attitude:
        attitudes = np.array(quat.from_yaw_pitch(2.2, 0.3))

    def attitude(i):
        return attitudes if single_attitude else attitudes[i]
    with warnings.catch_warnings():
        warnings.simplefilter('error')     # valid input: no 0/0 along the way either
        coupled = los.coupled_batch(positions, wp_from, wp_to, 7.0, 9.0, velocities,
                                    attitudes)
    _assert_rows_equal_scalar(coupled, lambda i: los.coupled(
        positions[i], wp_from[i], wp_to[i], 7.0, 9.0, velocities[i], attitude(i)),
        len(positions))
    vertical = los.vertical_batch(positions, wp_from, wp_to, 9.0, velocities,
                                  attitudes=attitudes)
    _assert_rows_equal_scalar(vertical, lambda i: los.vertical(
        positions[i], wp_from[i], wp_to[i], 9.0, velocities[i], attitude=attitude(i)),
        len(positions))
    horizontal = los.horizontal_batch(positions, wp_from, wp_to, 7.0, velocities,
                                      attitudes=attitudes)
    _assert_rows_equal_scalar(horizontal, lambda i: los.horizontal(
        positions[i], wp_from[i], wp_to[i], 7.0, velocities[i], attitude=attitude(i)),
        len(positions))


def test_batch_forms_compute_in_double_precision_for_float32_and_integer_input():
    positions, wp_from, wp_to, velocities, _ = _mixed(n=12, seed=32)
    args32 = [a.astype(np.float32) for a in (positions, wp_from, wp_to, velocities)]
    args64 = [a.astype(float) for a in args32]
    for law, extra in ((los.coupled_batch, (7.0, 9.0)), (los.horizontal_batch, (7.0,)),
                       (los.vertical_batch, (9.0,))):
        for i in range(4):
            # one argument at a time in float32, the others already in double precision
            mixed = list(args64)
            mixed[i] = args32[i]
            got = law(mixed[0], mixed[1], mixed[2], *extra, mixed[3])
            want = law(args64[0], args64[1], args64[2], *extra, args64[3])
            for g, w in zip(got, want):
                assert g.dtype == np.float64
                np.testing.assert_array_equal(g, w)
    # Attitudes in float32 on vertical segments (where the heading comes from them).
    attitudes = quat.from_yaw_pitch_batch(np.linspace(-3.0, 3.0, 12), np.linspace(-1, 1, 12))
    vertical_to = wp_from.copy()
    vertical_to[:, 2] += 20.0
    attitudes32 = attitudes.astype(np.float32)
    for to, vel in ((vertical_to, None), (wp_to, velocities)):   # heading; sideslip's pitch
        got = los.coupled_batch(positions, wp_from, to, 7.0, 9.0, vel, attitudes32)
        want = los.coupled_batch(positions, wp_from, to, 7.0, 9.0, vel,
                                 attitudes32.astype(float))
        for g, w in zip(got, want):
            np.testing.assert_array_equal(g, w)
    ints = los.coupled_batch([[3, 4, 5]], [0, 0, 0], [10, 0, 0], 8.0, 8.0)
    floats = los.coupled_batch([[3.0, 4.0, 5.0]], [0.0, 0.0, 0.0], [10.0, 0.0, 0.0], 8.0, 8.0)
    for g, w in zip(ints, floats):
        np.testing.assert_array_equal(g, w)


@pytest.mark.parametrize('argument', ['positions', 'wp_from', 'wp_to', 'velocities'])
def test_batch_shape_errors_name_the_argument(argument):
    good = {'positions': np.zeros((4, 3)), 'wp_from': (0.0, 0.0, 0.0),
            'wp_to': (10.0, 0.0, 0.0), 'velocities': np.ones((4, 3))}
    good[argument] = np.zeros((4, 2))
    with pytest.raises(ValueError) as error:
        los.coupled_batch(good['positions'], good['wp_from'], good['wp_to'], 8.0, 8.0,
                          good['velocities'])
    assert str(error.value) == f'{argument} must have shape (3,) or (N, 3), got (4, 2)'


def test_batch_attitude_shape_errors_name_the_argument():
    with pytest.raises(ValueError) as error:
        los.coupled_batch(np.zeros((4, 3)), (0.0, 0.0, 0.0), (10.0, 0.0, 0.0), 8.0, 8.0,
                          np.ones((4, 3)), np.ones((4, 3)))
    assert str(error.value) == 'attitudes must have shape (4,) or (N, 4), got (4, 3)'


def test_a_degenerate_segment_in_a_batch_is_an_error():
    with pytest.raises(ValueError) as error:
        los.coupled_batch(np.zeros((2, 3)), [[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]],
                          [[5.0, 0.0, 0.0], [1.0, 1.0, 1.0]], 8.0, 8.0)
    assert str(error.value) == 'wp_from and wp_to coincide in at least one segment'


@pytest.mark.parametrize('law', ['horizontal', 'vertical', 'coupled'])
def test_euler_laws_name_the_bad_lookahead(law):
    p, a, b = (1.0, 2.0, 3.0), (0.0, 0.0, 0.0), (10.0, 0.0, 0.0)
    if law == 'coupled':
        with pytest.raises(ValueError, match=r'^lookahead_h must be a finite distance'):
            los.euler_coupled(p, a, b, -1.0, 5.0)
        with pytest.raises(ValueError, match=r'^lookahead_v must be a finite distance'):
            los.euler_coupled(p, a, b, 5.0, math.inf)
    else:
        euler = getattr(los, f'euler_{law}')
        with pytest.raises(ValueError, match=r'^lookahead must be a finite distance'):
            euler(p, a, b, 0.0)


def test_the_batch_laws_name_a_bad_shared_lookahead():
    p, a, b = np.ones((2, 3)), (0.0, 0.0, 0.0), (10.0, 0.0, 0.0)
    with pytest.raises(ValueError, match=r'^lookahead_h must be a finite distance'):
        los.coupled_batch(p, a, b, 0.0, 5.0)
    with pytest.raises(ValueError, match=r'^lookahead_v must be a finite distance'):
        los.coupled_batch(p, a, b, 5.0, -1.0)
    for law in (los.horizontal_batch, los.vertical_batch):
        with pytest.raises(ValueError, match=r'^lookahead must be a finite distance'):
            law(p, a, b, math.inf)
