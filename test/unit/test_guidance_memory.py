"""
Tests of the Guidance object with the laws with memory (MATH.md §8.5).

Also the time-varying lookahead (MATH.md §9.1) and the settings: stamps, resets, run-time
changes, outputs.
"""

from dataclasses import fields, replace
import math

import numpy as np
import pytest

from quatlos_ros.guidance import Guidance, GuidanceConfig, los, quaternion as quat
from quatlos_ros.guidance.command_filter import CommandFilter
from quatlos_ros.guidance.estimators import DriftEstimate
from quatlos_ros.guidance.lookahead import time_varying_lookahead

LINE = [[0.0, 0.0, 10.0], [400.0, 0.0, 10.0]]
L_PATH = [[0.0, 0.0, 10.0], [100.0, 0.0, 10.0], [100.0, 100.0, 10.0]]
OFF = (20.0, 3.0, 12.0)          # 3 m to starboard, 2 m below the line
ALOS = GuidanceConfig(law='alos', alos_gamma_horizontal=0.01, alos_gamma_vertical=0.01)
ILOS = GuidanceConfig(law='ilos')


def _guidance(config, path=LINE):
    g = Guidance(config)
    g.set_path(path, position=path[0])
    return g


def _hold(g, position, stamps):
    return [g.step(position, None, None, t) for t in stamps]


def test_the_first_stamp_starts_the_clock_and_each_later_one_integrates_its_step():
    g = _guidance(ALOS)
    first = g.step(OFF, None, None, 5.0)
    assert first.drift_estimate == DriftEstimate()
    g.step(OFF, None, None, 5.1)
    d_h, d_v = ALOS.lookahead_horizontal, ALOS.lookahead_vertical
    rate = ALOS.alos_gamma_horizontal * d_h * 3.0 / math.hypot(d_h, 3.0)
    assert g.drift_estimate.beta_hat == pytest.approx(0.1 * rate)
    assert g.drift_estimate.alpha_hat == pytest.approx(
        0.1 * ALOS.alos_gamma_vertical * d_v * 2.0 / math.hypot(d_v, 2.0))


def test_duplicate_and_out_of_order_stamps_are_ignored_and_none_integrates_nothing():
    g = _guidance(ILOS)
    _hold(g, OFF, [1.0, 2.0])
    after = g.drift_estimate
    _hold(g, OFF, [2.0, 1.5, 0.0])
    g.step(OFF)                       # no stamp
    assert g.drift_estimate == after
    g.step(OFF, None, None, 2.5)      # the newest is still 2.0: a 0.5 s step
    d, kappa = ILOS.lookahead_horizontal, ILOS.ilos_kappa_horizontal
    assert g.drift_estimate.y_int == pytest.approx(
        after.y_int + 0.5 * d * 3.0 / (d * d + (3.0 + kappa * after.y_int) ** 2))


def test_a_gap_in_the_stamps_integrates_at_most_max_integration_step():
    capped = _guidance(replace(ALOS, max_integration_step=0.5))
    _hold(capped, OFF, [0.0, 100.0])
    single = _guidance(ALOS)
    _hold(single, OFF, [0.0, 0.5])
    assert capped.drift_estimate == single.drift_estimate


def test_a_non_finite_stamp_is_refused():
    g = _guidance(ALOS)
    with pytest.raises(ValueError, match='stamp'):
        g.step(OFF, None, None, math.nan)


def test_estimates_persist_across_a_switch_and_reset_on_a_new_path_and_on_reset():
    g = _guidance(replace(ALOS, turn_radius=0.0), L_PATH)
    _hold(g, (50.0, 3.0, 12.0), np.arange(0.0, 10.0, 0.1))
    before = g.drift_estimate
    out = g.step((98.5, 3.0, 12.0), None, None, 10.0)           # switches
    assert out.switched and out.segment == 1
    assert out.drift_estimate.beta_hat == pytest.approx(before.beta_hat, rel=0.05)
    g.set_path(L_PATH, position=L_PATH[0])
    assert g.drift_estimate == DriftEstimate()
    _hold(g, OFF, [0.0, 1.0])
    assert g.drift_estimate != DriftEstimate()
    g.reset()
    assert g.drift_estimate == DriftEstimate()


def test_estimates_hold_on_a_fillet():
    g = _guidance(replace(ALOS, turn_radius=10.0), L_PATH)
    _hold(g, (50.0, 3.0, 12.0), [0.0, 1.0])
    before = g.drift_estimate
    outs = _hold(g, (95.0, 3.0, 12.0), [2.0, 3.0, 4.0])
    assert all(out.turning for out in outs)
    # The step onto the fillet integrates the line's last error; on the fillet nothing.
    assert outs[1].drift_estimate == outs[2].drift_estimate != before


def test_configure_keeps_the_estimates_for_new_gains_and_resets_them_for_a_new_law():
    g = _guidance(ILOS)
    _hold(g, OFF, np.arange(0.0, 5.0, 0.1))
    before = g.drift_estimate
    g.configure(replace(ILOS, ilos_kappa_horizontal=0.5, lookahead_horizontal=5.0))
    assert 0.5 * g.drift_estimate.y_int == pytest.approx(
        ILOS.ilos_kappa_horizontal * before.y_int)
    g.configure(replace(ILOS, law='alos'))
    assert g.drift_estimate == DriftEstimate()


@pytest.mark.parametrize('mode', ['coupled', 'horizontal', 'vertical'])
@pytest.mark.parametrize('law', ['ilos', 'alos'])
def test_the_euler_representation_flies_the_same_commands(mode, law):
    rng = np.random.default_rng(7)
    cfg = GuidanceConfig(mode=mode, law=law, alos_gamma_horizontal=0.05,
                         alos_gamma_vertical=0.05)
    quaternion_form = _guidance(cfg, L_PATH)
    euler_form = _guidance(replace(cfg, representation='euler'), L_PATH)
    worst = 0.0
    for k in range(600):
        p = (k * 0.2 + rng.normal(0.0, 0.5), rng.normal(4.0, 3.0), rng.normal(11.0, 2.0))
        v = (1.5, rng.normal(0.0, 0.1), rng.normal(0.0, 0.1))
        a = quat.from_yaw_pitch(rng.uniform(-0.3, 0.3), rng.uniform(-0.2, 0.2))
        q1 = quaternion_form.step(p, v, a, 0.1 * k).quaternion
        q2 = euler_form.step(p, v, a, 0.1 * k).quaternion
        worst = max(worst, min(max(abs(x - y) for x, y in zip(q1, q2)),
                               max(abs(x + y) for x, y in zip(q1, q2))))
    assert quaternion_form.drift_estimate == euler_form.drift_estimate != DriftEstimate()
    assert worst <= 1e-12


def test_plain_los_steps_as_the_library_law_and_reports_no_estimate():
    g = _guidance(GuidanceConfig(lookahead_horizontal=7.0, lookahead_vertical=9.0))
    out = g.step(OFF, (1.5, 0.1, 0.0), None, 0.0)
    ref = los.coupled(OFF, LINE[0], LINE[1], 7.0, 9.0, (1.5, 0.1, 0.0))
    assert out.quaternion == out.law_quaternion == ref.quaternion
    assert (out.lookahead_horizontal, out.lookahead_vertical) == (7.0, 9.0)
    assert out.drift_estimate == DriftEstimate() and not out.turning
    assert (out.track_from, out.track_to) == (tuple(LINE[0]), tuple(LINE[1]))


def test_the_time_varying_lookahead_follows_the_errors_and_is_constant_without_decay():
    cfg = GuidanceConfig(lookahead_horizontal=8.0, lookahead_horizontal_min=2.0,
                         lookahead_horizontal_decay=0.1, lookahead_vertical=6.0,
                         lookahead_vertical_min=3.0, lookahead_vertical_decay=0.5)
    g = _guidance(cfg)
    out = g.step(OFF)
    assert out.lookahead_horizontal == pytest.approx(6.0 * math.exp(-0.9) + 2.0)
    assert out.lookahead_vertical == pytest.approx(3.0 * math.exp(-2.0) + 3.0)
    ref = los.coupled(OFF, LINE[0], LINE[1], out.lookahead_horizontal,
                      out.lookahead_vertical)
    assert out.quaternion == ref.quaternion
    assert time_varying_lookahead(5.0, 8.0, 2.0, 0.0) == 8.0
    assert time_varying_lookahead(0.0, 8.0, 2.0, 0.3) == 8.0
    assert time_varying_lookahead(1e3, 8.0, 2.0, 0.3) == 2.0


@pytest.mark.parametrize('decay', [0.05, 1.0, 3.0])
def test_the_time_varying_lookahead_decays_as_a_gaussian_of_the_error(decay):
    """(Delta - Delta_min) / (Delta_max - Delta_min) = exp(-gamma e^2), both signs of e."""
    assert time_varying_lookahead(0.0, 8.0, 2.0, decay) == 8.0
    for error in (0.3, -0.7, 1.0, 1.6):
        fraction = (time_varying_lookahead(error, 8.0, 2.0, decay) - 2.0) / 6.0
        assert math.log(fraction) == pytest.approx(-decay * error * error, rel=1e-12)


@pytest.mark.parametrize('yaw', [0.0, 0.6, math.pi / 2.0, -2.5])
def test_on_a_vertical_segment_the_lookahead_follows_the_errors_seen_from_the_heading(yaw):
    """A vertical segment takes its azimuth from the heading (MATH.md §2), so do the lookaheads."""
    cfg = GuidanceConfig(lookahead_horizontal=8.0, lookahead_horizontal_min=2.0,
                         lookahead_horizontal_decay=0.1, lookahead_vertical=6.0,
                         lookahead_vertical_min=3.0, lookahead_vertical_decay=0.5)
    g = _guidance(cfg, path=[[0.0, 0.0, 0.0], [0.0, 0.0, 60.0]])
    out = g.step((3.0, 4.0, 10.0), None, quat.from_yaw_pitch(yaw, -1.2))
    assert out.lookahead_horizontal == time_varying_lookahead(out.cross_track_error, 8.0,
                                                              2.0, 0.1)
    assert out.lookahead_vertical == time_varying_lookahead(out.vertical_track_error, 6.0,
                                                            3.0, 0.5)
    # The cross-track error is the offset to starboard of the heading (MATH.md §1.5).
    assert out.cross_track_error == pytest.approx(-3.0 * math.sin(yaw) + 4.0 * math.cos(yaw))


@pytest.mark.parametrize('changes, field', [
    ({'alos_max_estimate': 1.5, 'alos_projection_margin': 0.1}, 'alos_max_estimate'),
    ({'lookahead_horizontal_min': 9.0, 'lookahead_horizontal_decay': 0.1},
     'lookahead_horizontal_min'),
    ({'lookahead_vertical_min': 9.0, 'lookahead_vertical_decay': 0.1},
     'lookahead_vertical_min'),
])
def test_settings_that_only_fail_together_are_refused_with_both_names(changes, field):
    reasons = GuidanceConfig(**changes).validate()
    assert len(reasons) == 1 and field in reasons[0]
    other = [name for name in changes if name != field][0]
    assert other in reasons[0]


def test_a_minimum_above_the_lookahead_is_fine_while_the_lookahead_is_constant():
    assert GuidanceConfig(lookahead_horizontal=3.0).validate() == []


def test_field_names_lists_every_setting_in_order():
    """guidance_node builds its config from field_names(): every setting is a parameter."""
    assert GuidanceConfig.field_names() == tuple(f.name for f in fields(GuidanceConfig))


@pytest.mark.parametrize('law', ['ilos', 'alos'])
@pytest.mark.parametrize('mode', ['horizontal', 'vertical'])
def test_the_estimators_integrate_only_the_plane_the_mode_steers(mode, law):
    # off the line in both planes: the plane the mode ignores keeps its estimates at zero
    g = _guidance(replace(ALOS if law == 'alos' else ILOS, mode=mode))
    for k in range(6):
        out = g.step(OFF, stamp=0.5 * k)
    e = out.drift_estimate
    horizontal, vertical = (e.y_int, e.beta_hat), (e.z_int, e.alpha_hat)
    steered, ignored = ((horizontal, vertical) if mode == 'horizontal' else
                        (vertical, horizontal))
    assert any(value != 0.0 for value in steered)
    assert ignored == (0.0, 0.0)


def test_the_first_stamp_integrates_nothing_also_after_steps_without_stamps():
    g = _guidance(ILOS)
    g.step(OFF)                                  # no stamp: nothing to integrate over
    out = g.step(OFF, stamp=100.0)               # the first stamp: no step yet
    assert (out.drift_estimate.y_int, out.drift_estimate.z_int) == (0.0, 0.0)
    assert g.step(OFF, stamp=100.5).drift_estimate.y_int != 0.0


def test_a_new_command_filter_bandwidth_takes_effect_on_the_running_filter():
    g = _guidance(GuidanceConfig(command_filter_bandwidth=1.0))
    reference = CommandFilter(1.0)
    for k in range(8):
        if k == 4:
            g.configure(GuidanceConfig(command_filter_bandwidth=0.25))
            reference.bandwidth = 0.25
        out = g.step((2.0 * k, 8.0 - k, 11.0), stamp=0.5 * k)
        expected = reference.step(out.law_quaternion, 0.0 if k == 0 else 0.5)
        assert out.quaternion == pytest.approx(expected, abs=1e-15)
