"""
Each batch law equals its scalar law row by row (quatlos_ros.guidance.batch, MATH.md §2–§5).

Random inputs with one segment per row (some of them vertical, some steep), single
segments shared by every row, velocities below ``min_speed`` and at rest, attitudes that
are level, pitched, rolled or not unit, each compensation on and off; evaluated in
chunks so that the row counts fall on, just past and between chunk boundaries. The batch
forms carry the angles as unnormalised vectors and normalise once, in the quaternion,
where the scalar laws normalise every pair, so the two agree to a few ulp, not bitwise:
1e-13 on the unit quaternion, 1e-13 of the distance from the segment start on the track
errors and the LOS point. What must be exact is: the minimum-speed decision (the same
for every row as the scalar law's), the half-angle branch at a heading of exactly pi,
and a row's result, which never depends on the rows beside it.
"""

import math

from hypothesis import given, settings, strategies as st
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


# ---------------------------------------------------------------------------------------
# The batch forms' own arithmetic: unnormalised vectors, one normalisation (batch.py)


@settings(max_examples=300, deadline=None)
@given(st.floats(1e-12, 1e6), st.integers(-64, 64))
def test_squared_speed_threshold_decides_exactly_like_sqrt(min_speed, steps):
    threshold = batch._speed_threshold(min_speed)
    sq = min_speed * min_speed
    for _ in range(abs(steps)):
        sq = math.nextafter(sq, math.inf if steps > 0 else 0.0)
    assert (sq >= threshold) == (math.sqrt(sq) >= min_speed and sq > 0.0)


def test_squared_speed_threshold_without_a_minimum_only_rejects_rest():
    for min_speed in (0.0, -1.0):
        threshold = batch._speed_threshold(min_speed)
        assert 0.0 < threshold and not 0.0 >= threshold and 5e-324 >= threshold


def _speeds_straddling(min_speed, n, rng):
    """Velocities whose plane speeds lie within a few ulp of ``min_speed``, any direction."""
    radius = np.full(n, min_speed)
    for i in range(n):
        for _ in range(int(rng.integers(0, 6))):
            radius[i] = math.nextafter(radius[i], math.inf if i % 2 else 0.0)
    angle = rng.uniform(-math.pi, math.pi, n)
    return radius * np.cos(angle), radius * np.sin(angle)


@pytest.mark.parametrize('min_speed', [0.05, 1e-3, 0.7])
def test_compensations_switch_at_exactly_the_scalar_laws_minimum_speed(min_speed):
    rng = np.random.default_rng(21)
    n = 200
    positions, _, _, _, _ = _inputs(n, 22)
    wp_from, wp_to = np.array([0.0, 0.0, 5.0]), np.array([80.0, -40.0, 20.0])
    a, b = _speeds_straddling(min_speed, n, rng)
    for law, velocities in (
            ('horizontal', np.column_stack((a, b, np.zeros(n)))),
            ('vertical', np.column_stack((a, np.zeros(n), b))),
            ('coupled', np.column_stack((a, b, np.zeros(n)))),
            ('coupled', np.column_stack((a, np.zeros(n), b)))):
        batch_law, scalar_law, _ = LAWS[law]
        out = batch_law(positions, wp_from, wp_to, velocities, None, min_speed=min_speed)
        commands = _scalar_rows(lambda *row: scalar_law(*row, min_speed=min_speed), n,
                                positions, wp_from, wp_to, velocities, None)
        _assert_rows_equal(out, commands, positions, wp_from)


# Both kinds of speed in one call, then only tiny, only huge or both beside a row at rest
# (no angle from it): every row is normalised, or not, on its own.
@pytest.mark.parametrize('scales', [(1e-150, 1e-120, 1e-100, 1e100, 1e130, 1e150),
                                    (1e-150, 1e-120, 0.0, 1.0), (1e130, 1e150, 0.0, 1.0),
                                    (1e-150, 1e150, 0.0, 1.0)],
                         ids=['both', 'tiny-at-rest', 'huge-at-rest', 'both-at-rest'])
@pytest.mark.parametrize('law', list(LAWS))
def test_tiny_and_huge_speeds_equal_the_scalar_law(law, scales):
    batch_law, scalar_law, _ = LAWS[law]
    n = 2 * len(scales)
    positions, _, _, _, attitudes = _inputs(n, 23)
    wp_from, wp_to = np.array([10.0, 5.0, 5.0]), np.array([-60.0, 30.0, 25.0])
    scale = np.array(scales * 2)[:, None]
    velocities = scale * np.random.default_rng(24).normal(0.0, 1.0, (n, 3))
    out = batch_law(positions, wp_from, wp_to, velocities, attitudes, min_speed=0.0)
    commands = _scalar_rows(lambda *row: scalar_law(*row, min_speed=0.0), n, positions,
                            wp_from, wp_to, velocities, attitudes)
    _assert_rows_equal(out, commands, positions, wp_from)


@pytest.mark.parametrize('law', list(LAWS))
def test_a_rows_result_does_not_depend_on_the_rows_beside_it(law):
    batch_law, _, _ = LAWS[law]
    positions, wp_from, wp_to, velocities, attitudes = _inputs(3 * CHUNK, 25)
    velocities[::5] *= 1e-140                    # rows normalised on their own
    whole = batch_law(positions, wp_from, wp_to, velocities, attitudes)
    for i in range(len(positions)):
        row = batch_law(positions[i:i + 1], wp_from[i:i + 1], wp_to[i:i + 1],
                        velocities[i:i + 1], attitudes[i:i + 1])
        for got, ref in zip(row, whole):
            np.testing.assert_array_equal(got[0], ref[i])


@pytest.mark.parametrize('law', list(LAWS))
def test_heading_exactly_opposite_north_takes_the_scalar_laws_branch(law):
    # pi_h = pi on the track: cos psi_d < 0 with sin psi_d a signed zero (MATH.md §5.3).
    batch_law, scalar_law, _ = LAWS[law]
    wp_from, wp_to = np.array([50.0, 0.0, 5.0]), np.array([0.0, 0.0, 5.0])
    positions = np.array([[30.0, 0.0, 5.0], [30.0, -0.0, 5.0], [30.0, 1e-300, 5.0],
                          [30.0, -1e-300, 5.0]])
    for velocities in (None, np.array([1.5, 0.0, 0.0])):
        out = batch_law(positions, wp_from, wp_to, velocities, None)
        commands = _scalar_rows(scalar_law, len(positions), positions, wp_from, wp_to,
                                velocities, None)
        _assert_rows_equal(out, commands, positions, wp_from)
        assert np.all(out.quaternion[:, 0] >= 0.0)


@pytest.mark.parametrize('law', list(LAWS))
def test_one_position_gives_one_command_like_the_scalar_law(law):
    batch_law, scalar_law, _ = LAWS[law]
    p, a, b = np.array([3.0, 4.0, 6.0]), np.array([0.0, 0.0, 5.0]), np.array([20.0, 9.0, 8.0])
    v, q = np.array([1.4, 0.1, 0.05]), np.array(quat.from_yaw_pitch(0.3, 0.1))
    out = batch_law(p, a, b, v, q)
    ref = scalar_law(p.tolist(), a.tolist(), b.tolist(), v.tolist(), q.tolist())
    assert out.quaternion.shape == (4,) and out.los_point.shape == (3,)
    one_row = los.LOSBatch(*(np.asarray(f)[None, ...] for f in out))
    _assert_rows_equal(one_row, [ref], p[None, :], a[None, :])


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


@pytest.mark.parametrize('law', list(LAWS))
def test_a_shared_vertical_segment_takes_the_shared_attitudes_heading(law):
    # one vertical segment and one attitude for every row: the heading is the vehicle's
    batch_law, scalar_law, _ = LAWS[law]
    positions, _, _, velocities, _ = _inputs(5, 37)
    wp_from, wp_to = np.array([3.0, -4.0, 0.0]), np.array([3.0, -4.0, 40.0])
    attitude = np.array(quat.from_yaw_pitch(2.0, -0.4))
    for vel in (None, velocities):
        out = batch_law(positions, wp_from, wp_to, vel, attitude)
        commands = _scalar_rows(scalar_law, 5, positions, wp_from, wp_to, vel, attitude)
        _assert_rows_equal(out, commands, positions, wp_from)


@pytest.mark.parametrize('argument', ['wp_from', 'wp_to', 'velocities', 'attitudes'])
def test_one_row_of_an_input_is_shared_by_every_position_and_other_counts_are_refused(
        argument):
    positions, wp_from, wp_to, velocities, attitudes = _inputs(4, 35)
    shared = {'wp_from': wp_from[0], 'wp_to': wp_to[0], 'velocities': velocities[0],
              'attitudes': attitudes[0]}

    def law(a):
        return batch.coupled_batch(positions, a['wp_from'], a['wp_to'], 7.0, 5.0,
                                   a['velocities'], a['attitudes'])
    expected = law(shared)
    got = law({**shared, argument: shared[argument][None, :]})          # (1, k): one row
    for g, e in zip(got, expected):
        np.testing.assert_array_equal(g, e)
    with pytest.raises(ValueError) as error:                            # 2 rows for 4
        law({**shared, argument: np.repeat(shared[argument][None, :], 2, axis=0)})
    assert str(error.value) == f'{argument} has 2 rows, positions 4'


def test_coupled_batch_takes_per_row_lookaheads_below_a_metre():
    positions, wp_from, wp_to, velocities, attitudes = _inputs(5, 33)
    d_h, d_v = np.array([0.5, 0.01, 1e-3, 0.9, 2.0]), np.array([0.2, 0.75, 3.0, 1e-2, 0.5])
    out = batch.coupled_batch(positions, wp_from, wp_to, d_h, d_v, velocities, attitudes)
    commands = [los.coupled(positions[i], wp_from[i], wp_to[i], d_h[i], d_v[i],
                            velocities[i], attitudes[i]) for i in range(5)]
    _assert_rows_equal(out, commands, positions, wp_from)


@pytest.mark.parametrize('rows', [1, 3])
def test_coupled_batch_refuses_per_row_lookaheads_for_another_number_of_rows(rows):
    p = np.zeros((2, 3))
    b = np.array([[10.0, 0.0, 0.0], [0.0, 10.0, 0.0]])
    with pytest.raises(ValueError) as error:
        batch.coupled_batch(p, p, b, [5.0] * rows, 5.0)
    assert str(error.value) == f'a per-row argument has {rows} rows, positions 2'


def test_coupled_batch_refuses_per_row_lookaheads_that_are_no_numbers():
    p = np.zeros((2, 3))
    b = np.array([[10.0, 0.0, 0.0], [0.0, 10.0, 0.0]])
    with pytest.raises(ValueError, match=r'^lookahead_h must be finite distances > 0 m, one '
                                         r'per row, got \[5\.0, None\]$'):
        batch.coupled_batch(p, p, b, [5.0, None], 5.0)
