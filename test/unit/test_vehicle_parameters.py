"""
VehicleParameters' validation: every rule at its boundary, on both plants (vehicle.py).

Each rule of ``VehicleParameters.__post_init__`` is tried just outside its bound (refused,
naming the field) and on it (accepted where the rule alone decides), so a rule that is
dropped, loosened or tightened shows.
"""

from dataclasses import fields
import math

from hypothesis import assume, example, given, settings, strategies as st
import numpy as np
import pytest

from quatlos_ros.sim import vehicle

PLANTS = sorted(vehicle.PLANTS)
POSITIVE = ('weight', 'buoyancy', 'length', 'diameter', 'rho', 'gravity', 'I_yy', 'I_zz',
            'max_fin_angle', 'fin_rate', 'max_thrust', 'rpm_reference', 'thrust_reference')
NON_NEGATIVE = ('max_reverse_thrust', 'thrust_time_constant', 'crossflow_coefficient',
                'crossflow_half_length')
#: Added mass, drag and fin drag: <= 0 in the marine sign convention.
NON_POSITIVE = ('X_udot', 'Y_vdot', 'Z_wdot', 'M_qdot', 'N_rdot', 'X_uu', 'Y_vv', 'Z_ww',
                'M_qq', 'N_rr', 'X_u', 'Y_v', 'Z_w', 'M_q', 'N_r', 'X_uudrdr', 'X_uudsds')
NUMBERS = tuple(f.name for f in fields(vehicle.VehicleParameters)
                if f.name not in ('name', 'source', 'added_mass_coriolis'))


CROSS_FLOW = [
    ('sway-yaw cross-flow (Y_vv, Y_rr, N_vv, N_rr)', ('Y_vv', 'Y_rr', 'N_vv', 'N_rr')),
    ('heave-pitch cross-flow (Z_ww, Z_qq, M_ww, M_qq)', ('Z_ww', 'Z_qq', 'M_ww', 'M_qq'))]


def _refused(name, **change):
    with pytest.raises(ValueError) as refused:
        vehicle.plant(name, **change)
    message = str(refused.value)
    assert message.startswith('invalid vehicle parameters: ')
    return message


@pytest.mark.parametrize('name', PLANTS)
def test_every_number_must_be_finite_and_only_the_fin_rate_may_be_infinite(name):
    for key in NUMBERS:
        assert f'{key} must be a finite number (got nan)' in _refused(name, **{key: math.nan})
        if key != 'fin_rate':
            assert f'{key} must be a finite number (got inf)' in _refused(
                name, **{key: math.inf})
    assert vehicle.plant(name, fin_rate=math.inf).fin_rate == math.inf   # ideal fins
    assert 'weight must be a finite number (got None)' in _refused(name, weight=None)


@pytest.mark.parametrize('name', PLANTS)
@pytest.mark.parametrize('key', POSITIVE)
def test_sizes_masses_and_limits_must_be_positive(name, key):
    assert f'{key} must be > 0 (got 0.0)' in _refused(name, **{key: 0.0})
    assert f'{key} must be > 0 (got -1.0)' in _refused(name, **{key: -1.0})


@pytest.mark.parametrize('name', PLANTS)
@pytest.mark.parametrize('key', NON_NEGATIVE)
def test_reverse_thrust_lag_and_strip_drag_may_be_zero_but_not_negative(name, key):
    assert getattr(vehicle.plant(name, **{key: 0.0}), key) == 0.0
    assert f'{key} must be >= 0 (got -0.001)' in _refused(name, **{key: -0.001})


@pytest.mark.parametrize('key', NON_POSITIVE)
def test_added_mass_and_drag_may_be_zero_but_not_positive(key):
    # the MSS plant: no split cross-flow drag, so a zero there is still dissipative
    assert getattr(vehicle.plant('mss_remus100', **{key: 0.0}), key) == 0.0
    message = _refused('remus100', **{key: 0.001})
    assert f'{key} must be <= 0 (marine sign convention; got 0.001)' in message


def test_added_mass_must_be_symmetric_in_both_planes():
    assert 'Y_rdot (2.5) != N_vdot (1.93)' in _refused('remus100', Y_rdot=2.5)
    assert 'Z_qdot (-1.93) != M_wdot (-2.5)' in _refused('remus100', M_wdot=-2.5)
    p = vehicle.remus100(Y_rdot=2.5, N_vdot=2.5, Z_qdot=-2.5, M_wdot=-2.5)
    assert (p.Y_rdot, p.M_wdot) == (2.5, -2.5)


@pytest.mark.parametrize('key', ['max_pitch', 'max_fin_angle'])
def test_pitch_bound_and_fin_limit_lie_strictly_between_zero_and_a_right_angle(key):
    half_pi = 0.5 * math.pi
    assert f'{key} must be in (0, pi/2) rad' in _refused('remus100', **{key: half_pi})
    assert f'{key} must be in (0, pi/2) rad' in _refused('remus100', **{key: -0.1})
    assert f'{key} must be in (0, pi/2) rad' in _refused('remus100', **{key: 0.0})
    inside = math.nextafter(half_pi, 0.0)
    assert getattr(vehicle.remus100(**{key: inside}), key) == inside
    assert getattr(vehicle.remus100(**{key: 1e-6}), key) == 1e-6


def test_every_problem_is_listed_at_once():
    message = _refused('remus100', weight=-1.0, rho=0.0, X_uu=1.0, max_reverse_thrust=-1.0)
    assert message == ('invalid vehicle parameters: weight must be > 0 (got -1.0); rho must '
                       'be > 0 (got 0.0); max_reverse_thrust must be >= 0 (got -1.0); X_uu '
                       'must be <= 0 (marine sign convention; got 1.0)')


def test_every_number_that_is_no_finite_number_is_listed_at_once():
    assert _refused('remus100', weight=math.nan, rho=math.inf) == (
        'invalid vehicle parameters: weight must be a finite number (got nan); rho must be a '
        'finite number (got inf)')


def test_a_mass_matrix_that_is_not_positive_definite_is_refused():
    # the CG 1 m below the CB couples surge and pitch more than their inertias allow
    assert 'mass matrix not positive definite' in _refused('remus100', z_g=1.0)
    assert vehicle.remus100(z_g=0.5).z_g == 0.5


def test_cross_flow_drag_that_pumps_energy_is_refused_in_either_plane():
    # with no sway drag, the positive Y_rr of Prestero's split puts power in near r = 0
    assert 'sway-yaw cross-flow (Y_vv, Y_rr, N_vv, N_rr) drag is not dissipative' in _refused(
        'remus100', Y_vv=0.0)
    assert 'heave-pitch cross-flow (Z_ww, Z_qq, M_ww, M_qq) drag is not dissipative' in \
        _refused('remus100', Z_ww=0.0)
    assert 'horizontal (Y_uv, Y_ur, N_uv, N_ur) lift is not dissipative' in _refused(
        'remus100', Y_uv=0.1)
    assert 'vertical (Z_uw, Z_uq, M_uw, M_uq) lift is not dissipative' in _refused(
        'remus100', Z_uw=0.1)


def test_an_unknown_plant_is_refused_listing_the_known_ones():
    with pytest.raises(ValueError) as refused:
        vehicle.plant('remus600')
    assert str(refused.value) == ("unknown plant 'remus600'; known plants: mss_remus100, "
                                  'remus100')


def test_lift_is_judged_by_the_symmetric_part_of_its_block():
    # N_uv = -15 kg: the block's off-diagonal terms 6.15 and 19.57 add up to a symmetric
    # part [[-28.6, 12.86], [12.86, -3.93]] with a positive eigenvalue (their difference
    # alone would be dissipative); -22 kg is still dissipative
    message = _refused('remus100', N_uv=-15.0)
    assert 'horizontal (Y_uv, Y_ur, N_uv, N_ur) lift is not dissipative' in message
    assert vehicle.remus100(N_uv=-22.0).N_uv == -22.0


@pytest.mark.parametrize('name', PLANTS)
def test_as_dict_gives_every_field_and_rebuilds_the_same_plant(name):
    p = vehicle.plant(name)
    values = p.as_dict()
    assert list(values) == [f.name for f in fields(p)]
    assert vehicle.VehicleParameters(**values) == p


def test_energy_put_in_beyond_rounding_is_refused_and_up_to_it_accepted():
    # the MSS plant: no Munk terms in its lift and no split cross-flow drag, so one
    # coefficient alone sets the largest eigenvalue (lift) or the peak power (drag)
    mss = 'mss_remus100'
    assert vehicle.plant(mss, Y_uv=1e-12).Y_uv == 1e-12          # eigenvalue 1e-12: rounding
    assert 'horizontal (Y_uv, Y_ur, N_uv, N_ur) lift is not dissipative' in _refused(
        mss, Y_uv=2e-12)
    assert 'horizontal (Y_uv, Y_ur, N_uv, N_ur) lift is not dissipative' in _refused(
        mss, Y_uv=0.5)
    assert vehicle.plant(mss, Y_rr=1e-13).Y_rr == 1e-13           # peak power 4e-14
    assert 'sway-yaw cross-flow (Y_vv, Y_rr, N_vv, N_rr) drag is not dissipative' in \
        _refused(mss, Y_rr=1.0)                                  # peak power 0.38
    assert 'heave-pitch cross-flow (Z_ww, Z_qq, M_ww, M_qq) drag is not dissipative' in \
        _refused(mss, M_ww=1.0)


@pytest.mark.parametrize('plane, keys', [
    ('sway-yaw cross-flow (Y_vv, Y_rr, N_vv, N_rr)', ('Y_vv', 'Y_rr', 'N_vv', 'N_rr')),
    ('heave-pitch cross-flow (Z_ww, Z_qq, M_ww, M_qq)', ('Z_ww', 'Z_qq', 'M_ww', 'M_qq'))])
def test_cross_flow_drag_is_judged_by_its_power_in_every_direction(plane, keys):
    # power on the unit circle: k_ss |c|^3 + k_sr c s |s| + k_rs s c |c| + k_rr |s|^3, at
    # 45 deg (2 b - 2) / 2^1.5: b = 1.001 puts 7e-4 W in over a window 3 deg wide
    # (a coarse sampling of the circle misses it), b = 0.95 is dissipative everywhere
    def coefficients(b):
        return dict(zip(keys, (-1.0, b, b, -1.0)))

    assert f'{plane} drag is not dissipative' in _refused('mss_remus100', **coefficients(1.001))
    p = vehicle.plant('mss_remus100', **coefficients(0.95))
    assert [getattr(p, k) for k in keys] == [-1.0, 0.95, 0.95, -1.0]


def _dense_peak(k_ss, k_sr, k_rs, k_rr, samples=400_001):
    """Return the cross-flow power's largest value on a fine grid of the unit circle."""
    angle = np.linspace(0.0, 2.0 * math.pi, samples)
    s, c = np.sin(angle), np.cos(angle)
    return float(np.max(k_ss * np.abs(c) ** 3 + k_sr * c * s * np.abs(s)
                        + k_rs * s * c * np.abs(c) + k_rr * np.abs(s) ** 3))


@settings(max_examples=150, deadline=None)
# a subnormal coefficient (found by Hypothesis): the root finder must not overflow
@example(coefficients=(0.0, 2.225073858507e-311, 0.001953125, 0.0), plane=CROSS_FLOW[0])
@example(coefficients=(-1.0, 2.225073858507e-311, 0.0, -1.0), plane=CROSS_FLOW[1])
@given(coefficients=st.tuples(st.floats(-2.0, 0.0), st.floats(-2.0, 2.0),
                              st.floats(-2.0, 2.0), st.floats(-2.0, 0.0)),
       plane=st.sampled_from(CROSS_FLOW))
def test_cross_flow_drag_is_refused_exactly_when_it_puts_power_in_somewhere(
        coefficients, plane):
    # (k_ss, k_rr <= 0: the sign convention.) The grid's peak is at most ~1e-9 below the
    # true one (the power is smooth between the axes, its grid step 1.6e-5 rad): only a
    # band around the tolerance is left undecided
    peak = _dense_peak(*coefficients)
    assume(abs(peak - 1e-12) > 1e-9)
    name, keys = plane
    change = dict(zip(keys, coefficients))
    if peak > 1e-12:
        assert f'{name} drag is not dissipative' in _refused('mss_remus100', **change)
    else:
        p = vehicle.plant('mss_remus100', **change)
        assert tuple(getattr(p, k) for k in keys) == coefficients


@pytest.mark.parametrize('name, keys', CROSS_FLOW)
def test_cross_flow_power_up_to_the_tolerance_is_accepted_and_beyond_it_refused(name, keys):
    # power b s c^2 on the half circle c >= 0, s >= 0, peak 2 b / 3^1.5 at tan(phi) =
    # 1 / sqrt(2); the b whose peak comes out as the tolerance itself, and the next b
    def change(b):
        return dict(zip(keys, (0.0, 0.0, b, 0.0)))

    b = 1e-12 * 3.0 ** 1.5 / 2.0
    for _ in range(64):     # a few ulps away at most
        if vehicle._peak_crossflow_power(0.0, 0.0, b, 0.0) <= 1e-12:
            break
        b = math.nextafter(b, 0.0)
    for _ in range(64):
        if vehicle._peak_crossflow_power(0.0, 0.0, b, 0.0) >= 1e-12:
            break
        b = math.nextafter(b, 1.0)
    assert vehicle._peak_crossflow_power(0.0, 0.0, b, 0.0) == 1e-12
    assert getattr(vehicle.plant('mss_remus100', **change(b)), keys[2]) == b
    above = math.nextafter(b, 1.0)
    assert vehicle._peak_crossflow_power(0.0, 0.0, above, 0.0) > 1e-12
    assert f'{name} drag is not dissipative' in _refused('mss_remus100', **change(above))


@pytest.mark.parametrize('name, keys', CROSS_FLOW)
@pytest.mark.parametrize('sign', [1.0, -1.0])
def test_cross_flow_power_that_peaks_off_the_axes_is_found_in_either_quarter(
        name, keys, sign):
    # k_sr = k_rs = b: in the quarter where c s > 0 (sign +1) or c s < 0 (sign -1) the
    # power at 45 deg is (2 b - 2) / 2^1.5; a peak 1e-9 W high, only in that quarter
    b = sign * (1.0 + 1e-9 * 2.0 ** 1.5 / 2.0)
    assert f'{name} drag is not dissipative' in _refused(
        'mss_remus100', **dict(zip(keys, (-1.0, b, b, -1.0))))
    b = sign * (1.0 - 1e-9 * 2.0 ** 1.5 / 2.0)
    p = vehicle.plant('mss_remus100', **dict(zip(keys, (-1.0, b, b, -1.0))))
    assert getattr(p, keys[1]) == b
