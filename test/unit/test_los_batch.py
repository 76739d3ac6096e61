"""
Each batch law equals its scalar law row by row (quatlos_ros.guidance.batch, MATH.md §2–§5).

Random inputs with one segment per row (some of them vertical, some steep), single
segments shared by every row, velocities below ``min_speed`` and at rest, attitudes that
are level, pitched, rolled or not unit, each compensation on and off; evaluated in
chunks so that the row counts fall on, just past and between chunk boundaries. The batch
forms use ``np.hypot`` where the scalar laws use ``sqrt`` of a sum of squares, so the two
agree to a few ulp, not bitwise: 1e-13 on the unit quaternion, 1e-13 of the distance
from the segment start on the track errors and the LOS point.
"""

import math

import numpy as np
import pytest

from quatlos_ros.guidance import batch
from quatlos_ros.guidance import los
from quatlos_ros.guidance import quaternion as quat

CHUNK = 16
ROW_COUNTS = [CHUNK, CHUNK + 1, 3 * CHUNK + 5]   # one pass; one row past; several chunks
SEEDS = [1, 2, 3]


def _inputs(n, seed):
    rng = np.random.default_rng(seed)
    wp_from = rng.uniform(-200.0, 200.0, (n, 3))
    d = rng.normal(0.0, 50.0, (n, 3))
    d[rng.random(n) < 0.25, :2] = 0.0                 # vertical segments
    steep = rng.random(n) < 0.15
    d[steep, :2] *= 0.01                               # nearly vertical
    wp_to = wp_from + d
    positions = wp_from + rng.uniform(-0.5, 1.5, n)[:, None] * d + rng.normal(0, 20, (n, 3))
    velocities = np.column_stack((rng.uniform(-0.5, 2.5, n), rng.normal(0.0, 0.4, n),
                                  rng.normal(0.0, 0.4, n)))
    velocities[rng.random(n) < 0.1] *= 0.01            # below min_speed
    velocities[rng.random(n) < 0.1] = 0.0              # at rest
    attitudes = quat.from_yaw_pitch_batch(rng.uniform(-math.pi, math.pi, n),
                                          rng.uniform(-1.5, 1.5, n))
    odd = rng.random(n) < 0.1
    attitudes[odd] = rng.uniform(-1.3, 1.3, (int(odd.sum()), 4))   # rolled, not unit
    return positions, wp_from, wp_to, velocities, attitudes


def _scalar_rows(law, n, positions, wp_from, wp_to, velocities, attitudes):
    """Evaluate the scalar law on every row (segments may be shared: shape (3,))."""
    def row(a, i):
        if a is None:
            return None
        return (a[i] if a.ndim == 2 else a).tolist()
    return [law(row(positions, i), row(wp_from, i), row(wp_to, i), row(velocities, i),
                row(attitudes, i)) for i in range(n)]


def _assert_rows_equal(out, commands, positions, wp_from):
    assert isinstance(out, los.LOSBatch)
    q = np.array([c.quaternion for c in commands])
    sign_free = np.minimum(np.abs(out.quaternion - q).max(axis=1),
                           np.abs(out.quaternion + q).max(axis=1))
    assert sign_free.max() <= 1e-13
    scale = 1.0 + np.linalg.norm(positions - wp_from, axis=-1)
    track = np.array([(c.along_track_error, c.cross_track_error, c.vertical_track_error)
                      for c in commands])
    got = np.column_stack((out.along_track_error, out.cross_track_error,
                           out.vertical_track_error))
    assert (np.abs(got - track).max(axis=1) / scale).max() <= 1e-13
    los_point = np.array([c.los_point for c in commands])
    assert (np.abs(out.los_point - los_point).max(axis=1) / scale).max() <= 1e-13


LAWS = {
    'coupled': (
        lambda p, a, b, v, q, **kw: los.coupled_batch(p, a, b, 7.0, 5.0, v, q, **kw),
        lambda p, a, b, v, q, **kw: los.coupled(p, a, b, 7.0, 5.0, v, q, **kw),
        [{}, {'compensate_sideslip': False}, {'compensate_angle_of_attack': False}]),
    'horizontal': (
        lambda p, a, b, v, q, **kw: los.horizontal_batch(p, a, b, 7.0, v, attitudes=q, **kw),
        lambda p, a, b, v, q, **kw: los.horizontal(p, a, b, 7.0, v, attitude=q, **kw),
        [{}, {'compensate': False}]),
    'vertical': (
        lambda p, a, b, v, q, **kw: los.vertical_batch(p, a, b, 5.0, v, attitudes=q, **kw),
        lambda p, a, b, v, q, **kw: los.vertical(p, a, b, 5.0, v, attitude=q, **kw),
        [{}, {'compensate': False}]),
}


@pytest.mark.parametrize('seed', SEEDS)
@pytest.mark.parametrize('n', ROW_COUNTS)
@pytest.mark.parametrize('law', list(LAWS))
def test_batch_law_equals_scalar_law_row_by_row_across_chunks(monkeypatch, law, n, seed):
    monkeypatch.setattr(batch, 'BATCH_CHUNK', CHUNK)
    batch_law, scalar_law, options = LAWS[law]
    positions, wp_from, wp_to, velocities, attitudes = _inputs(n, seed)
    for kwargs in options:
        for vel, att in ((velocities, attitudes), (None, attitudes), (velocities, None),
                         (None, None)):
            out = batch_law(positions, wp_from, wp_to, vel, att, **kwargs)
            commands = _scalar_rows(lambda *row: scalar_law(*row, **kwargs), n,
                                    positions, wp_from, wp_to, vel, att)
            _assert_rows_equal(out, commands, positions, wp_from)


@pytest.mark.parametrize('vertical', [False, True], ids=['sloped', 'vertical'])
@pytest.mark.parametrize('law', list(LAWS))
def test_batch_law_with_one_shared_segment_equals_scalar_law(monkeypatch, law, vertical):
    monkeypatch.setattr(batch, 'BATCH_CHUNK', CHUNK)
    batch_law, scalar_law, _ = LAWS[law]
    n = 3 * CHUNK + 5
    positions, _, _, velocities, attitudes = _inputs(n, 7)
    wp_from = np.array([10.0, -20.0, 5.0])
    wp_to = wp_from + ([0.0, 0.0, 40.0] if vertical else [60.0, -30.0, 12.0])
    for att in (attitudes, None):
        out = batch_law(positions, wp_from, wp_to, velocities, att)
        commands = _scalar_rows(scalar_law, n, positions, wp_from, wp_to, velocities, att)
        _assert_rows_equal(out, commands, positions, wp_from)


@pytest.mark.parametrize('law', list(LAWS))
def test_batch_law_rejects_coincident_waypoints_like_the_scalar_law(law):
    batch_law, scalar_law, _ = LAWS[law]
    p, a = np.array([[1.0, 2.0, 3.0]]), np.array([4.0, 5.0, 6.0])
    with pytest.raises(ValueError):
        scalar_law(p[0].tolist(), a.tolist(), a.tolist(), None, None)
    with pytest.raises(ValueError):
        batch_law(p, a, a, None, None)


@pytest.mark.parametrize('n', ROW_COUNTS)
def test_coupled_batch_takes_a_lookahead_per_row_as_the_scalar_law_row_by_row(monkeypatch, n):
    monkeypatch.setattr(batch, 'BATCH_CHUNK', CHUNK)
    positions, wp_from, wp_to, velocities, attitudes = _inputs(n, 5)
    rng = np.random.default_rng(n)
    d_h, d_v = rng.uniform(2.0, 20.0, n), rng.uniform(2.0, 20.0, n)
    out = batch.coupled_batch(positions, wp_from, wp_to, d_h, d_v, velocities, attitudes)
    commands = [los.coupled(positions[i], wp_from[i], wp_to[i], d_h[i], d_v[i],
                            velocities[i], attitudes[i]) for i in range(n)]
    _assert_rows_equal(out, commands, positions, wp_from)


@pytest.mark.parametrize('bad', [[5.0, 0.0], [5.0, math.nan], [[5.0, 5.0]], [5.0, -1.0]])
def test_coupled_batch_refuses_a_per_row_lookahead_that_is_no_distance(bad):
    p = np.zeros((2, 3))
    b = np.array([[10.0, 0.0, 0.0], [0.0, 10.0, 0.0]])
    with pytest.raises(ValueError, match='lookahead_v must be finite distances > 0 m, one '
                                         'per row'):
        batch.coupled_batch(p, p, b, 5.0, bad)
