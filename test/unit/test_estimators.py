"""
Tests of the estimator states of ILOS and ALOS (MATH.md §8.1–8.5).

Also of the trig-free rotation that carries the ALOS estimates (MATH.md §8.4).
"""

import math

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

from quatlos_ros.guidance.estimators import (
    alos_rate, DriftEstimate, DriftEstimator, EstimatorGains, ilos_rate, smooth_projection)
from quatlos_ros.guidance.geometry import rotate_cos_sin, SERIES_ANGLE

BOUND, MARGIN = 0.35, 0.02
ALOS = EstimatorGains('alos', gamma_h=0.004, gamma_v=0.004, bound=BOUND, margin=MARGIN)
ILOS = EstimatorGains('ilos', kappa_h=0.25, kappa_v=0.25)


# ---------------------------------------------------------------- rotation (MATH.md §8.4)


@settings(max_examples=500, deadline=None)
@given(st.floats(-math.pi, math.pi), st.floats(-2.0 * math.pi, 2.0 * math.pi))
def test_rotating_a_pair_equals_the_rotated_angle_to_rounding(angle, delta):
    """Up to 2 pi (7 halvings, each doubling the rounding): within 1e-14."""
    c, s = rotate_cos_sin(math.cos(angle), math.sin(angle), delta)
    assert c == pytest.approx(math.cos(angle + delta), abs=1e-14)
    assert s == pytest.approx(math.sin(angle + delta), abs=1e-14)
    assert math.hypot(c, s) == pytest.approx(1.0, abs=4.5e-16)


def test_the_series_alone_serve_up_to_the_series_angle():
    for delta in np.linspace(-SERIES_ANGLE, SERIES_ANGLE, 1001):
        c, s = rotate_cos_sin(1.0, 0.0, float(delta))
        # to the ulp of each (the sine's is small near 0, so its delta^9 term counts)
        assert abs(c - math.cos(delta)) <= math.ulp(math.cos(delta))
        assert abs(s - math.sin(delta)) <= 2.0 * math.ulp(math.sin(delta))


def test_a_zero_rotation_is_the_identity_and_a_non_finite_one_is_refused():
    assert rotate_cos_sin(0.6, -0.8, 0.0) == (0.6, -0.8)
    for bad in (math.inf, -math.inf, math.nan):
        with pytest.raises(ValueError, match='non-finite'):
            rotate_cos_sin(1.0, 0.0, bad)


# ---------------------------------------------------------------- projection (MATH.md §8.3)


@settings(max_examples=500, deadline=None)
@given(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0))
def test_projection_keeps_inward_updates_and_scales_outward_ones_down_to_zero(
        estimate, update):
    projected = smooth_projection(estimate, update, BOUND, MARGIN)
    if abs(estimate) <= BOUND or estimate * update <= 0.0:
        assert projected == update
    else:
        assert abs(projected) <= abs(update) and projected * update >= 0.0
        if abs(estimate) >= BOUND + MARGIN:
            assert projected == 0.0


@settings(max_examples=500, deadline=None)
@given(st.floats(-0.4, 0.4), st.floats(-0.4, 0.4), st.floats(-1.0, 1.0))
def test_projection_is_lipschitz_in_the_estimate(a, b, update):
    """Smooth: no jump where MSS's freeze switches the update off at |estimate| = M."""
    outer = BOUND + MARGIN
    lipschitz = 2.0 * outer / (outer * outer - BOUND * BOUND)
    difference = abs(smooth_projection(a, update, BOUND, MARGIN)
                     - smooth_projection(b, update, BOUND, MARGIN))
    assert difference <= lipschitz * abs(a - b) * abs(update) + 1e-15


def test_just_past_the_bound_the_update_is_nearly_whole_not_frozen():
    just_past = BOUND + 1e-6
    assert smooth_projection(just_past, 1.0, BOUND, MARGIN) == pytest.approx(1.0, abs=1e-4)
    half = math.sqrt(BOUND ** 2 + 0.5 * ((BOUND + MARGIN) ** 2 - BOUND ** 2))
    assert smooth_projection(half, 1.0, BOUND, MARGIN) == pytest.approx(0.5)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.floats(0.0, 5.0), st.floats(-1e3, 1e3), st.floats(-1e3, 1e3)),
                min_size=1, max_size=200),
       st.floats(0.0, 10.0))
def test_alos_estimates_never_leave_the_bound_plus_margin(steps, gamma):
    estimator = DriftEstimator(ALOS._replace(gamma_h=gamma, gamma_v=gamma))
    for h, y_e, z_e in steps:
        estimator.integrate(h, y_e, z_e, 8.0, 8.0)
        e = estimator.estimate
        assert abs(e.beta_hat) <= BOUND + MARGIN and abs(e.alpha_hat) <= BOUND + MARGIN


# ---------------------------------------------------------------- the estimator


def test_alos_pairs_follow_the_scalar_estimates_to_rounding_over_many_steps():
    rng = np.random.default_rng(5)
    estimator = DriftEstimator(ALOS)
    worst = 0.0
    for h, y_e, z_e in zip(rng.uniform(0.0, 1.0, 100_000), rng.normal(0.0, 8.0, 100_000),
                           rng.normal(0.0, 4.0, 100_000)):
        estimator.integrate(float(h), float(y_e), float(z_e), 8.0, 6.0)
        if estimator.estimate.beta_hat == BOUND + MARGIN:
            break
    e = estimator.estimate
    for angle, (c, s) in ((e.beta_hat, estimator.beta_hat_cos_sin),
                          (e.alpha_hat, estimator.alpha_hat_cos_sin)):
        worst = max(worst, abs(c - math.cos(angle)), abs(s - math.sin(angle)))
    assert worst <= 1e-12
    assert e.y_int == e.z_int == 0.0


def test_alos_integrates_its_rate_by_forward_euler():
    estimator = DriftEstimator(ALOS)
    estimator.integrate(0.1, 3.0, -2.0, 8.0, 6.0)
    assert estimator.estimate.beta_hat == pytest.approx(0.1 * alos_rate(3.0, 8.0, 0.004))
    assert estimator.estimate.alpha_hat == pytest.approx(0.1 * alos_rate(-2.0, 6.0, 0.004))
    assert alos_rate(3.0, 8.0, 0.004) == pytest.approx(0.004 * 8.0 * 3.0 / math.hypot(8, 3))


def test_ilos_integrates_with_the_anti_windup_rate():
    estimator = DriftEstimator(ILOS)
    estimator.integrate(0.5, 2.0, 1.0, 8.0, 6.0)
    y_int = 0.5 * 8.0 * 2.0 / (64.0 + 4.0)
    assert estimator.estimate == DriftEstimate(0.0, 0.0, pytest.approx(y_int),
                                               pytest.approx(0.5 * 6.0 / 37.0))
    # The larger the corrected error, the slower the integrator (MATH.md §8.1).
    rates = [ilos_rate(2.0, 8.0, 0.25, integral) for integral in (0.0, 20.0, 80.0, 320.0)]
    assert all(a > b for a, b in zip(rates, rates[1:])) and rates[-1] > 0.0


def test_only_the_planes_asked_for_integrate():
    for gains in (ILOS, ALOS):
        estimator = DriftEstimator(gains)
        estimator.integrate(1.0, 3.0, 3.0, 8.0, 8.0, horizontal=True, vertical=False)
        e = estimator.estimate
        assert e.alpha_hat == e.z_int == 0.0 and (e.beta_hat or e.y_int)
        estimator.reset()
        estimator.integrate(1.0, 3.0, 3.0, 8.0, 8.0, horizontal=False, vertical=True)
        e = estimator.estimate
        assert e.beta_hat == e.y_int == 0.0 and (e.alpha_hat or e.z_int)


def test_plain_los_has_no_state():
    estimator = DriftEstimator(EstimatorGains('los'))
    estimator.integrate(1.0, 5.0, 5.0, 8.0, 8.0)
    assert estimator.estimate == DriftEstimate()


def test_new_ilos_gain_keeps_the_correction_it_makes():
    """Bumpless: kappa y_int is the same before and after (MATH.md §8.5)."""
    estimator = DriftEstimator(ILOS)
    for _ in range(50):
        estimator.integrate(0.1, 2.0, -1.0, 8.0, 8.0)
    before = estimator.estimate
    estimator.configure(ILOS._replace(kappa_h=0.5, kappa_v=0.1))
    after = estimator.estimate
    assert 0.5 * after.y_int == pytest.approx(0.25 * before.y_int)
    assert 0.1 * after.z_int == pytest.approx(0.25 * before.z_int)


def test_an_ilos_gain_set_to_or_from_zero_keeps_the_integral():
    """A zero kappa makes no correction to keep: the integral stays as it is (MATH.md §8.5)."""
    estimator = DriftEstimator(ILOS)
    for _ in range(50):
        estimator.integrate(0.1, 2.0, -1.0, 8.0, 8.0)
    before = estimator.estimate
    estimator.configure(ILOS._replace(kappa_h=0.0, kappa_v=0.0))
    assert estimator.estimate == before
    estimator.configure(ILOS)
    assert estimator.estimate == before


@pytest.mark.parametrize('old, new, side', [
    ((BOUND, MARGIN), (0.1, MARGIN), 1.0),
    ((1.0, 0.25), (0.125, 0.125), -1.0),    # a clamp by exactly +1 rad: -1.25 -> -0.25
], ids=['small', 'one-radian'])
def test_a_smaller_alos_bound_clamps_the_estimates_and_their_pairs(old, new, side):
    estimator = DriftEstimator(ALOS._replace(gamma_h=1.0, bound=old[0], margin=old[1]))
    for _ in range(20):
        estimator.integrate(1.0, side * 50.0, 0.0, 8.0, 8.0)
    assert estimator.estimate.beta_hat == pytest.approx(side * sum(old))
    estimator.configure(ALOS._replace(bound=new[0], margin=new[1]))
    assert estimator.estimate.beta_hat == pytest.approx(side * sum(new))
    c, s = estimator.beta_hat_cos_sin
    assert math.atan2(s, c) == pytest.approx(side * sum(new), abs=1e-14)


def test_a_smaller_alos_bound_clamps_both_signs_and_keeps_estimates_within_it():
    estimator = DriftEstimator(ALOS._replace(gamma_h=1.0, gamma_v=0.0005))
    for _ in range(20):
        estimator.integrate(1.0, -50.0, 10.0, 8.0, 8.0)
    before = estimator.estimate
    alpha_pair = estimator.alpha_hat_cos_sin
    assert before.beta_hat == pytest.approx(-(BOUND + MARGIN))
    assert 0.0 < before.alpha_hat < 0.1
    estimator.configure(ALOS._replace(bound=0.1))
    after = estimator.estimate
    assert after.beta_hat == pytest.approx(-(0.1 + MARGIN))
    c, s = estimator.beta_hat_cos_sin
    assert math.atan2(s, c) == pytest.approx(-(0.1 + MARGIN), abs=1e-14)
    # Within the new bound plus margin: untouched, scalar and pair (bumpless, MATH.md §8.5).
    assert after.alpha_hat == before.alpha_hat
    assert estimator.alpha_hat_cos_sin == alpha_pair


def test_a_change_of_law_resets_the_states():
    estimator = DriftEstimator(ALOS)
    estimator.integrate(1.0, 5.0, 5.0, 8.0, 8.0)
    estimator.configure(ILOS)
    assert estimator.estimate == DriftEstimate()
    assert estimator.beta_hat_cos_sin == (1.0, 0.0)
