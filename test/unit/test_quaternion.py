"""
Tests of quatlos_ros.guidance.quaternion against scipy's Rotation and the half-angle identities.

scipy stores quaternions scalar-last ``(x, y, z, w)``; the package is scalar-first
``(w, x, y, z)`` (MATH.md §1). Both use the Hamilton product and the active,
body-to-world convention, so ``multiply(p, q)`` is the rotation ``R(p) R(q)``.
"""

import math

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest
from quatlos_ros.guidance import quaternion as quat
from scipy.spatial.transform import Rotation

EPS = np.finfo(float).eps


def _to_scipy(q):
    w, x, y, z = q
    return Rotation.from_quat([x, y, z, w])


def _from_scipy(rotation):
    x, y, z, w = rotation.as_quat()
    return np.array([w, x, y, z])


def _same_rotation(p, q):
    """Return the distance between two quaternions up to sign."""
    p, q = np.asarray(p, dtype=float), np.asarray(q, dtype=float)
    return min(np.abs(p - q).max(), np.abs(p + q).max())


def _random_unit(rng, n):
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1)[:, None]


finite = st.floats(-1e3, 1e3, allow_nan=False)
quaternions = st.tuples(finite, finite, finite, finite).filter(
    lambda q: math.sqrt(sum(c * c for c in q)) > 1e-3).map(
    lambda q: tuple(c / math.sqrt(sum(d * d for d in q)) for c in q))
angles = st.floats(-math.pi, math.pi)


# ---------------------------------------------------------------------------------------
# product, conjugate, rotate


def test_hamilton_product_matches_scipy_composition():
    rng = np.random.default_rng(11)
    for p, q in zip(_random_unit(rng, 2000), _random_unit(rng, 2000)):
        expected = _from_scipy(_to_scipy(p) * _to_scipy(q))
        assert _same_rotation(quat.multiply(p, q), expected) <= 1e-15


def test_hamilton_product_basis_rules():
    i, j, k = (0.0, 1.0, 0.0, 0.0), (0.0, 0.0, 1.0, 0.0), (0.0, 0.0, 0.0, 1.0)
    assert quat.multiply(i, j) == k  # ij = k (Hamilton, not JPL)
    assert quat.multiply(j, i) == (0.0, 0.0, 0.0, -1.0)
    assert quat.multiply(i, i) == (-1.0, 0.0, 0.0, 0.0)
    assert quat.multiply(k, i) == j


@settings(max_examples=300)
@given(quaternions, quaternions)
def test_product_of_unit_quaternions_is_unit_and_conjugate_inverts(p, q):
    pq = quat.multiply(p, q)
    assert abs(quat.norm(pq) - 1.0) <= 1e-14
    back = quat.multiply(pq, quat.conjugate(q))
    assert _same_rotation(back, p) <= 1e-14


def test_rotate_matches_scipy_apply():
    rng = np.random.default_rng(12)
    qs = _random_unit(rng, 2000)
    vs = rng.normal(0.0, 10.0, (2000, 3))
    for q, v in zip(qs, vs):
        expected = _to_scipy(q).apply(v)
        assert np.abs(np.array(quat.rotate(q, v)) - expected).max() <= 1e-13


def test_rotate_by_yaw_maps_body_forward_to_heading():
    psi = math.radians(30.0)
    q = quat.from_yaw_pitch(psi, 0.0)
    np.testing.assert_allclose(quat.rotate(q, (1.0, 0.0, 0.0)),
                               (math.cos(psi), math.sin(psi), 0.0), atol=1e-15)
    # Nose up (theta > 0) in NED: forward axis gets a negative (upward) z.
    q = quat.from_yaw_pitch(0.0, math.radians(20.0))
    assert quat.rotate(q, (1.0, 0.0, 0.0))[2] < 0.0


def test_multiply_batch_matches_scalar():
    rng = np.random.default_rng(13)
    p, q = _random_unit(rng, 500), _random_unit(rng, 500)
    batch = quat.multiply_batch(p, q)
    scalar = np.array([quat.multiply(a, b) for a, b in zip(p, q)])
    assert np.abs(batch - scalar).max() <= 1e-15


def test_normalize_rejects_zero_and_non_finite():
    for bad in [(0.0, 0.0, 0.0, 0.0), (float('nan'), 0.0, 0.0, 1.0),
                (float('inf'), 0.0, 0.0, 0.0)]:
        with pytest.raises(ValueError):
            quat.normalize(bad)
    assert quat.normalize((2.0, 0.0, 0.0, 0.0)) == (1.0, 0.0, 0.0, 0.0)


def test_canonical_makes_w_non_negative_and_keeps_the_rotation():
    rng = np.random.default_rng(14)
    qs = _random_unit(rng, 200)
    for q in qs:
        c = quat.canonical(q)
        assert c[0] >= 0.0
        assert _same_rotation(c, q) == 0.0
    batch = quat.canonical_batch(qs)
    assert np.all(batch[:, 0] >= 0.0)
    np.testing.assert_array_equal(batch, [quat.canonical(q) for q in qs])


# ---------------------------------------------------------------------------------------
# half angles (MATH.md §5.3)


def _half_angle_error(a):
    hc, hs = quat.half_angle(math.cos(a), math.sin(a))
    return hc - math.cos(0.5 * a), hs - math.sin(0.5 * a)


@settings(max_examples=2000)
@given(angles)
def test_half_angle_matches_cos_sin_of_half(a):
    hc, hs = quat.half_angle(math.cos(a), math.sin(a))
    assert abs(hc - math.cos(0.5 * a)) <= 2 * EPS
    assert abs(hs - math.sin(0.5 * a)) <= 2 * EPS
    assert hc >= 0.0  # a/2 in [-pi/2, pi/2]
    assert abs(hc * hc + hs * hs - 1.0) <= 4 * EPS


@settings(max_examples=500)
@given(st.floats(1e-300, 1e-4), st.booleans())
def test_half_angle_tiny_angles_keep_relative_accuracy(magnitude, negative):
    a = -magnitude if negative else magnitude
    hc, hs = quat.half_angle(math.cos(a), math.sin(a))
    assert hc == pytest.approx(math.cos(0.5 * a), rel=2 * EPS)
    assert hs == pytest.approx(math.sin(0.5 * a), rel=4 * EPS)


@settings(max_examples=500)
@given(st.floats(1e-300, 1e-4), st.booleans())
def test_half_angle_near_pi_keeps_relative_accuracy(gap, negative):
    a = (math.pi - gap) * (-1.0 if negative else 1.0)  # c < 0 branch, |a| close to pi
    hc, hs = quat.half_angle(math.cos(a), math.sin(a))
    assert hc == pytest.approx(math.cos(0.5 * a), rel=1e-12, abs=1e-300)
    assert hs == pytest.approx(math.sin(0.5 * a), rel=2 * EPS)


@pytest.mark.parametrize('a', [0.0, -0.0, math.pi, -math.pi, 0.5 * math.pi, -0.5 * math.pi,
                               0.75 * math.pi, -0.75 * math.pi, 1e-300, -1e-300,
                               math.nextafter(math.pi, 0.0), math.nextafter(-math.pi, 0.0)])
def test_half_angle_branch_points(a):
    d_c, d_s = _half_angle_error(a)
    assert abs(d_c) <= 2 * EPS and abs(d_s) <= 2 * EPS


def test_half_angle_exact_pi_pair_is_a_quarter_turn():
    # (cos a, sin a) = (-1, +0) is a = pi: sign(0) = +1 gives (0, 1).
    assert quat.half_angle(-1.0, 0.0) == (0.0, 1.0)
    hc, hs = quat.half_angle(-1.0, -0.0)
    assert hc == 0.0 and hs == 1.0
    assert quat.half_angle(1.0, 0.0) == (1.0, 0.0)


def test_half_angle_batch_matches_scalar_on_every_branch():
    rng = np.random.default_rng(15)
    a = np.concatenate((rng.uniform(-math.pi, math.pi, 5000),
                        [0.0, math.pi, -math.pi, 0.5 * math.pi, -0.5 * math.pi, 1e-300]))
    c, s = np.cos(a), np.sin(a)
    hc, hs = quat.half_angle_batch(c, s)
    scalar = np.array([quat.half_angle(ci, si) for ci, si in zip(c, s)])
    assert np.abs(hc - scalar[:, 0]).max() <= 1e-16
    assert np.abs(hs - scalar[:, 1]).max() <= 1e-16
    assert np.abs(hc - np.cos(0.5 * a)).max() <= 2 * EPS
    assert np.abs(hs - np.sin(0.5 * a)).max() <= 2 * EPS


# ---------------------------------------------------------------------------------------
# zero-roll attitudes from angles or cosines


@settings(max_examples=2000)
@given(angles, st.floats(-math.pi / 2, math.pi / 2))
def test_from_cos_sin_equals_from_yaw_pitch(psi, theta):
    trig_free = quat.from_cos_sin(math.cos(psi), math.sin(psi),
                                  math.cos(theta), math.sin(theta))
    reference = quat.from_yaw_pitch(psi, theta)
    assert _same_rotation(trig_free, reference) <= 4 * EPS
    assert trig_free[0] >= 0.0
    assert abs(quat.norm(trig_free) - 1.0) <= 2 * EPS


def test_from_yaw_pitch_matches_scipy_zyx_euler():
    rng = np.random.default_rng(16)
    psi = rng.uniform(-math.pi, math.pi, 3000)
    theta = rng.uniform(-math.pi / 2, math.pi / 2, 3000)
    expected = Rotation.from_euler('ZYX', np.column_stack((psi, theta, 0.0 * psi)))
    expected = np.roll(expected.as_quat(), 1, axis=1)  # (x, y, z, w) -> (w, x, y, z)
    for q_ref, p, t in zip(expected, psi, theta):
        assert _same_rotation(quat.from_yaw_pitch(p, t), q_ref) <= 4 * EPS
    batch = quat.from_yaw_pitch_batch(psi, theta)
    worst = max(_same_rotation(b, e) for b, e in zip(batch, expected))
    assert worst <= 4 * EPS
    assert np.all(batch[:, 0] >= 0.0)


def test_from_cos_sin_batch_matches_scalar():
    rng = np.random.default_rng(17)
    psi = rng.uniform(-math.pi, math.pi, 3000)
    theta = rng.uniform(-math.pi / 2, math.pi / 2, 3000)
    batch = quat.from_cos_sin_batch(np.cos(psi), np.sin(psi), np.cos(theta), np.sin(theta))
    scalar = np.array([quat.from_cos_sin(math.cos(p), math.sin(p), math.cos(t), math.sin(t))
                       for p, t in zip(psi, theta)])
    assert np.abs(batch - scalar).max() <= 2 * EPS
    assert np.all(batch[:, 0] >= 0.0)


def test_from_cos_sin_tolerates_rounding_in_the_pairs():
    psi, theta = 2.5, -0.7
    scale = 1.0 + 8 * EPS
    q = quat.from_cos_sin(math.cos(psi) * scale, math.sin(psi) * scale,
                          math.cos(theta) / scale, math.sin(theta) / scale)
    assert abs(quat.norm(q) - 1.0) <= 2 * EPS
    assert _same_rotation(q, quat.from_yaw_pitch(psi, theta)) <= 1e-14


# ---------------------------------------------------------------------------------------
# extraction


@settings(max_examples=2000)
@given(angles, st.floats(-1.5, 1.5))
def test_yaw_pitch_extraction_round_trip(psi, theta):
    q = quat.from_yaw_pitch(psi, theta)
    yaw, pitch = quat.to_yaw_pitch(q)
    assert math.isclose(math.cos(yaw), math.cos(psi), abs_tol=1e-14)
    assert math.isclose(math.sin(yaw), math.sin(psi), abs_tol=1e-14)
    assert pitch == pytest.approx(theta, abs=1e-13)
    assert abs(quat.roll(q)) <= 1e-14
    c_t, s_t = quat.pitch_cos_sin(q)
    assert c_t == pytest.approx(math.cos(theta), abs=1e-14)
    assert s_t == pytest.approx(math.sin(theta), abs=1e-14)
    c_p, s_p = quat.yaw_cos_sin(q)
    assert c_p == pytest.approx(math.cos(psi), abs=1e-14)
    assert s_p == pytest.approx(math.sin(psi), abs=1e-14)


def test_extraction_matches_scipy_zyx_euler():
    rng = np.random.default_rng(18)
    qs = _random_unit(rng, 2000)
    for q in qs:
        yaw, pitch, roll = _to_scipy(q).as_euler('ZYX')
        assert quat.pitch(q) == pytest.approx(pitch, abs=1e-12)
        if abs(pitch) < 1.5:  # away from gimbal lock the yaw and roll are defined
            assert quat.yaw(q) == pytest.approx(yaw, abs=1e-12)
            assert quat.roll(q) == pytest.approx(roll, abs=1e-12)
    psi, theta = quat.to_yaw_pitch_batch(qs)
    np.testing.assert_allclose(psi, [quat.yaw(q) for q in qs], atol=1e-15)
    np.testing.assert_allclose(theta, [quat.pitch(q) for q in qs], atol=1e-15)


def test_yaw_cos_sin_stays_unit_at_gimbal_lock():
    nose_down = quat.from_yaw_pitch(0.7, -math.pi / 2)
    for q in (nose_down, (0.5 ** 0.5, 0.0, -(0.5 ** 0.5), 0.0), (1.0, 0.0, 0.0, 0.0)):
        c, s = quat.yaw_cos_sin(q)
        assert math.isfinite(c) and math.isfinite(s)
        assert abs(math.hypot(c, s) - 1.0) <= 1e-15
    assert quat.pitch(nose_down) == pytest.approx(-math.pi / 2)
    assert quat.pitch_cos_sin(nose_down)[1] == pytest.approx(-1.0)


# ---------------------------------------------------------------------------------------
# normalisation, canonical sign, clamping and the batch forms' types and shapes


nonzero = st.floats(0.05, 20.0).flatmap(
    lambda m: st.sampled_from((m, -m)))


@settings(max_examples=200)
@given(st.tuples(nonzero, nonzero, nonzero, nonzero))
def test_normalize_returns_the_unit_quaternion_along_q(q):
    unit = quat.normalize(q)
    n = math.sqrt(sum(c * c for c in q))
    assert abs(quat.norm(unit) - 1.0) <= 4 * EPS
    for u, c in zip(unit, q):
        assert u * n == pytest.approx(c, rel=4 * EPS)


def test_normalize_error_names_the_quaternion_and_its_norm():
    with pytest.raises(ValueError, match=r'\(0\.0, 0\.0, 0\.0, 0\.0\).*norm 0\.0'):
        quat.normalize((0.0, 0.0, 0.0, 0.0))


def test_canonical_leaves_a_half_turn_with_the_sign_it_was_given():
    # w = 0 (a rotation by pi): q and -q both have w >= 0, so q is already canonical.
    for q in [(0.0, 0.0, 0.0, 1.0), (0.0, 0.0, 0.0, -1.0), (0.0, -0.6, 0.0, 0.8),
              (-0.0, 0.0, -1.0, 0.0)]:
        assert quat.canonical(q) == q
        np.testing.assert_array_equal(quat.canonical_batch([q]), [q])


def test_heading_pi_gives_the_exact_half_turn_about_down():
    # a = pi is in (-pi, pi]: its half angle is +pi/2, so q_z(pi) = (0, 0, 0, 1) exactly.
    assert quat.from_cos_sin(-1.0, 0.0, 1.0, 0.0) == (0.0, 0.0, 0.0, 1.0)
    np.testing.assert_array_equal(quat.half_angle_batch([-1.0, -1.0], [0.0, -0.0]),
                                  [[0.0, 0.0], [1.0, 1.0]])
    np.testing.assert_array_equal(quat.from_cos_sin_batch([-1.0], [0.0], [1.0], [0.0]),
                                  [[0.0, 0.0, 0.0, 1.0]])


@settings(max_examples=300)
@given(angles, st.floats(-1.5, 1.5),
       st.sampled_from((1.0 - 1e-7, 1.0 + 1e-7, 1.0 + 3e-8)),
       st.sampled_from((1.0 - 1e-7, 1.0 + 1e-7, 1.0 - 3e-8)))
def test_from_cos_sin_is_unit_even_when_each_pair_is_off_the_unit_circle(
        psi, theta, scale_psi, scale_theta):
    pairs = (math.cos(psi) * scale_psi, math.sin(psi) * scale_psi,
             math.cos(theta) * scale_theta, math.sin(theta) * scale_theta)
    q = quat.from_cos_sin(*pairs)
    assert abs(quat.norm(q) - 1.0) <= 4 * EPS
    assert _same_rotation(q, quat.from_yaw_pitch(psi, theta)) <= 1e-6
    batch = quat.from_cos_sin_batch(*([p] for p in pairs))
    assert abs(np.linalg.norm(batch[0]) - 1.0) <= 4 * EPS
    assert np.abs(batch[0] - q).max() <= 4 * EPS


@pytest.mark.parametrize('sign', [1.0, -1.0])
def test_pitch_extraction_clamps_a_slightly_non_unit_quaternion_past_vertical(sign):
    # 2 (w y - x z) = 1.0002 sign: rounding past +-90 deg must give +-90 deg, never NaN.
    q = (0.7072, 0.0, sign * 0.7072, 0.0)
    assert quat.pitch_cos_sin(q) == (0.0, sign)
    assert quat.pitch(q) == sign * math.pi / 2
    psi, theta = quat.to_yaw_pitch_batch([q, q])
    np.testing.assert_array_equal(theta, [sign * math.pi / 2] * 2)


def test_yaw_cos_sin_falls_back_to_north_when_the_yaw_is_undefined():
    # Nose exactly vertical with roll: both yaw terms vanish exactly.
    q = (0.5, -0.5, 0.5, 0.5)
    assert quat.pitch(q) == math.pi / 2
    assert quat.yaw_cos_sin(q) == (1.0, 0.0)


def test_batch_forms_compute_in_double_precision_for_integer_and_float32_input():
    rng = np.random.default_rng(19)
    p32 = _random_unit(rng, 50).astype(np.float32)
    q32 = _random_unit(rng, 50).astype(np.float32)
    a32 = rng.uniform(-3.0, 3.0, 50).astype(np.float32)
    b32 = rng.uniform(-1.5, 1.5, 50).astype(np.float32)
    cases = [
        (quat.multiply_batch, (p32, q32)),
        (quat.canonical_batch, (-p32,)),
        (quat.half_angle_batch, (np.cos(a32), np.sin(a32))),
        (quat.from_cos_sin_batch, (np.cos(a32), np.sin(a32), np.cos(b32), np.sin(b32))),
        (quat.from_yaw_pitch_batch, (a32, b32)),
        (quat.to_yaw_pitch_batch, (p32,)),
    ]
    for function, args in cases:
        for mixed in range(len(args)):
            # one argument at a time in float32, the others already in double precision
            given_args = [a if i == mixed else a.astype(float) for i, a in enumerate(args)]
            got = function(*given_args)
            want = function(*(a.astype(float) for a in args))
            for g, w in zip(got if isinstance(got, tuple) else (got,),
                            want if isinstance(want, tuple) else (want,)):
                assert g.dtype == np.float64, function.__name__
                np.testing.assert_array_equal(g, w, err_msg=function.__name__)
    ints = [[1, 0, 0, 0], [0, 0, -1, 0]]
    assert quat.multiply_batch(ints, ints).dtype == np.float64
    np.testing.assert_array_equal(quat.canonical_batch([[-1, 0, 0, 0]]), [[1.0, 0.0, 0.0, 0.0]])


def test_batch_forms_work_on_any_leading_shape():
    rng = np.random.default_rng(20)
    p = _random_unit(rng, 6).reshape(2, 3, 4)
    q = _random_unit(rng, 6).reshape(2, 3, 4)
    psi = rng.uniform(-3.0, 3.0, (2, 3))
    theta = rng.uniform(-1.5, 1.5, (2, 3))
    product = quat.multiply_batch(p, q)
    from_angles = quat.from_yaw_pitch_batch(psi, theta)
    trig_free = quat.from_cos_sin_batch(np.cos(psi), np.sin(psi),
                                        np.cos(theta), np.sin(theta))
    yaw, pitch = quat.to_yaw_pitch_batch(from_angles)
    canonical = quat.canonical_batch(-p)
    assert product.shape == from_angles.shape == trig_free.shape == (2, 3, 4)
    assert yaw.shape == pitch.shape == (2, 3)
    for i in range(2):
        for j in range(3):
            assert np.abs(product[i, j] - quat.multiply(p[i, j], q[i, j])).max() <= 1e-15
            expected = quat.from_yaw_pitch(psi[i, j], theta[i, j])
            assert np.abs(from_angles[i, j] - expected).max() <= 1e-15
            assert np.abs(trig_free[i, j] - expected).max() <= 4 * EPS
            assert yaw[i, j] == pytest.approx(psi[i, j], abs=1e-14)
            assert pitch[i, j] == pytest.approx(theta[i, j], abs=1e-14)
            np.testing.assert_array_equal(canonical[i, j], quat.canonical(-p[i, j]))
    # one quaternion broadcast against many
    np.testing.assert_allclose(quat.multiply_batch(p[0, 0], q),
                               [[quat.multiply(p[0, 0], b) for b in row] for row in q],
                               atol=1e-15)
