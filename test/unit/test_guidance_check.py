"""
``Guidance.check``: the side-effect-free twin of ``Guidance.configure`` (no ROS).

The guidance node validates a parameter update with ``check`` in rclpy's on-set callback
(which must not change anything) and applies it with ``configure`` in the post-set
callback, so the two must agree on every configuration, with and without a path.
"""

import dataclasses

from hypothesis import given
from hypothesis import strategies as st

from quatlos_ros.guidance import Guidance, GuidanceConfig

PATH = [[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [10.0, 5.0, 0.0]]   # shortest segment 5 m


def test_check_refuses_a_radius_not_below_the_shortest_segment_and_changes_nothing():
    g = Guidance(GuidanceConfig(acceptance_radius=2.0))
    g.set_path(PATH)
    before = g.config
    (reason,) = g.check(GuidanceConfig(acceptance_radius=5.0))
    assert 'acceptance radius 5 m' in reason and '(5 m)' in reason
    assert g.config == before
    assert g.check(GuidanceConfig(acceptance_radius=4.999)) == []
    assert g.config == before


def test_check_measures_a_one_segment_path_too_and_says_which_limit_it_broke():
    g = Guidance(GuidanceConfig(acceptance_radius=2.0))
    g.set_path([[0.0, 0.0, 0.0], [0.0, 6.0, 8.0]])                   # one 10 m segment
    (reason,) = g.check(GuidanceConfig(acceptance_radius=10.0))
    assert reason == ('acceptance radius 10 m must be smaller than the shortest segment '
                      'of the current path (10 m)')
    assert g.check(GuidanceConfig(acceptance_radius=9.5)) == []


def test_check_without_a_path_is_the_config_validation():
    g = Guidance()
    assert g.check(GuidanceConfig(acceptance_radius=500.0)) == []
    bad = GuidanceConfig(lookahead_horizontal=-1.0, mode='spiral')
    assert g.check(bad) == bad.validate() and len(bad.validate()) == 2


configs = st.builds(
    GuidanceConfig,
    mode=st.sampled_from(['coupled', 'horizontal', 'vertical', 'spiral']),
    lookahead_horizontal=st.sampled_from([8.0, 0.0, -1.0, float('nan')]),
    acceptance_radius=st.floats(-1.0, 12.0, allow_nan=False),
    end_behavior=st.sampled_from(['stop', 'extrapolate', 'loop']))


@given(configs, st.booleans())
def test_check_is_empty_exactly_when_configure_accepts(config, with_path):
    g = Guidance(GuidanceConfig(acceptance_radius=1.0))
    if with_path:
        g.set_path(PATH)
    before = g.config
    reasons = g.check(config)
    assert g.config == before
    try:
        g.configure(config)
        accepted = True
    except ValueError:
        accepted = False
    assert accepted == (reasons == [])
    assert g.config == (dataclasses.replace(config) if accepted else before)
