"""
The parameter glue of the nodes (``ros/parameters.py``), in process: no DDS traffic.

Every refusal is checked by its exact reason (what ``ros2 param set`` prints), every
descriptor field by its value (what ``ros2 param describe`` shows), and an update goes
through ``node.set_parameters`` / ``set_parameters_atomically`` the way the parameter
services call them.
"""

import math

import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy')

from log_recorder import LogRecorder  # noqa: E402, I100 (after the importorskip)
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import DurabilityPolicy  # noqa: E402
from rclpy.qos import HistoryPolicy  # noqa: E402
from rclpy.qos import ReliabilityPolicy  # noqa: E402

from quatlos_ros.ros import names  # noqa: E402, I100
from quatlos_ros.ros import parameters as params  # noqa: E402

pytestmark = pytest.mark.ros

DISTANCE = params.ParameterSpec('lookahead', 8.0, 'lookahead distance', unit='m',
                                from_value=0.5, to_value=100.0)
COUNT = params.ParameterSpec('count', 3, 'a count', from_value=1, to_value=10)
MODE = params.ParameterSpec('mode', 'coupled', 'the mode', choices=('coupled', 'horizontal'))
OFFSETS = params.ParameterSpec('offsets', [0.0, 0.0], 'offsets', unit='m')
SPECS = (DISTANCE, COUNT, MODE, OFFSETS)
TINY = math.nextafter(0.5, 0.0)


# ------------------------------------------------------------------------ check_value

@pytest.mark.parametrize('spec, value, reason', [
    (DISTANCE, 8.0, None),
    (DISTANCE, 0.5, None),                                   # the range is inclusive
    (DISTANCE, 100.0, None),
    (DISTANCE, TINY, f"parameter 'lookahead': {TINY} is below the minimum 0.5"),
    (DISTANCE, 100.5, "parameter 'lookahead': 100.5 is above the maximum 100.0"),
    (DISTANCE, math.nan, "parameter 'lookahead': nan is not a finite number"),
    (DISTANCE, -math.inf, "parameter 'lookahead': -inf is not a finite number"),
    (COUNT, 1, None),
    (COUNT, 10, None),
    (COUNT, 0, "parameter 'count': 0 is below the minimum 1"),
    (COUNT, 11, "parameter 'count': 11 is above the maximum 10"),
    (MODE, 'horizontal', None),
    (MODE, 'vertical', "parameter 'mode': 'vertical' is not one of 'coupled', 'horizontal'"),
    (OFFSETS, [1.0, 2.0], None),
    (OFFSETS, (1.0, math.nan), "parameter 'offsets': element nan is not a finite number"),
    (OFFSETS, np.array([math.inf, 1.0]),
     "parameter 'offsets': element inf is not a finite number"),
    (params.ParameterSpec('name', 'x', 'any text'), 'anything at all', None),
    (params.ParameterSpec('low', 1.0, 'above 0', from_value=0.0), 1e300, None),
    (params.ParameterSpec('high', 1.0, 'below 2', to_value=2.0), -1e300, None),
    (params.ParameterSpec('low_int', 1, 'above 0', from_value=0), 2 ** 40, None),
    (params.ParameterSpec('high_int', 1, 'below 2', to_value=2), -2 ** 40, None),
])
def test_each_value_is_checked_with_its_reason(spec, value, reason):
    assert params.check_value(spec, value) == reason


def test_a_bool_is_never_range_checked():
    # True is the int 1; a flag declared with a range of ints is not refused for it.
    flag = params.ParameterSpec('flag', True, 'a flag', from_value=5, to_value=6)
    assert params.check_value(flag, True) is None
    assert params.check_value(flag, False) is None


# ------------------------------------------------------------------------- descriptor

def test_a_double_descriptor_carries_unit_range_and_no_dynamic_typing():
    d = params.descriptor(DISTANCE)
    assert (d.name, d.type, d.description) == (
        'lookahead', Parameter.Type.DOUBLE.value, 'lookahead distance [m]')
    assert [(r.from_value, r.to_value, r.step) for r in d.floating_point_range] == [
        (0.5, 100.0, 0.0)]
    assert list(d.integer_range) == []
    assert (d.additional_constraints, d.read_only, d.dynamic_typing) == ('', False, False)


@pytest.mark.parametrize('lo, hi, expected', [
    (0.5, None, (0.5, 1e300)), (None, 100.0, (-1e300, 100.0))])
def test_an_open_double_range_ends_at_1e300(lo, hi, expected):
    spec = params.ParameterSpec('x', 1.0, 'x', from_value=lo, to_value=hi)
    (r,) = params.descriptor(spec).floating_point_range
    assert (r.from_value, r.to_value) == expected


@pytest.mark.parametrize('lo, hi, expected', [
    (1, 10, (1, 10)), (1, None, (1, 2 ** 62)), (None, 10, (-2 ** 62, 10))])
def test_an_integer_descriptor_carries_its_range(lo, hi, expected):
    spec = params.ParameterSpec('n', 3, 'n', from_value=lo, to_value=hi)
    d = params.descriptor(spec)
    assert d.type == Parameter.Type.INTEGER.value and list(d.floating_point_range) == []
    assert [(r.from_value, r.to_value, r.step) for r in d.integer_range] == [
        expected + (0,)]


def test_choices_and_constraints_are_listed_and_read_only_kept():
    spec = params.ParameterSpec('mode', 'a', 'the mode', choices=('a', 'b'),
                                constraints='b needs a path', read_only=True)
    d = params.descriptor(spec)
    assert d.description == 'the mode'                      # no unit, no brackets
    assert d.additional_constraints == 'one of: a, b; b needs a path'
    assert d.read_only is True
    assert params.descriptor(params.ParameterSpec('k', 'a', 'k', constraints='only this')
                             ).additional_constraints == 'only this'


def test_a_range_on_a_string_is_no_descriptor_range():
    d = params.descriptor(params.ParameterSpec('s', 'a', 's', from_value=0.0, to_value=1.0))
    assert list(d.floating_point_range) == [] and list(d.integer_range) == []


def test_the_ros_type_is_the_given_one_or_the_defaults():
    assert DISTANCE.ros_type == Parameter.Type.DOUBLE
    assert COUNT.ros_type == Parameter.Type.INTEGER
    names_spec = params.ParameterSpec('names', [], 'n', param_type=Parameter.Type.STRING_ARRAY)
    assert names_spec.ros_type == Parameter.Type.STRING_ARRAY


# --------------------------------------------------------------- names and overrides

def test_the_closest_name_is_the_most_similar_declared_one():
    declared = ['mode', 'lookahead_vertical', 'lookahead_horizontal']
    assert params.closest_name('lookahead_horizantal', declared) == 'lookahead_horizontal'
    assert params.closest_name('anything', []) is None
    assert params.closest_name('b', ['c', 'a']) == 'a'      # a tie: the first by name


def test_unknown_overrides_skip_rclpys_own_and_are_sorted_with_a_hint():
    overrides = ['zmode', 'use_sim_time', 'start_type_description_service',
                 'qos_overrides./odom.subscription.depth', 'mode', 'lookahaed']
    assert params.unknown_overrides(overrides, ['mode', 'lookahead']) == [
        ('lookahaed', 'lookahead'), ('zmode', 'mode')]
    assert params.unknown_overrides(['x'], []) == [('x', None)]


# ------------------------------------------------------------------------------- QoS

def test_a_qos_profile_is_keep_last_with_the_given_depth_and_policies():
    qos = params.qos_from_dict({'reliability': 'best_effort',
                                'durability': 'transient_local', 'depth': '7'})
    assert (qos.history, qos.depth, qos.reliability, qos.durability) == (
        HistoryPolicy.KEEP_LAST, 7, ReliabilityPolicy.BEST_EFFORT,
        DurabilityPolicy.TRANSIENT_LOCAL)
    qos = params.qos_from_dict({'reliability': 'reliable', 'durability': 'volatile',
                                'depth': 2})
    assert (qos.reliability, qos.durability) == (ReliabilityPolicy.RELIABLE,
                                                 DurabilityPolicy.VOLATILE)


@pytest.mark.parametrize('build, spec', [
    (params.qos_odom, names.QOS_ODOM), (params.qos_waypoints, names.QOS_WAYPOINTS),
    (params.qos_default, names.QOS_DEFAULT)])
def test_the_named_profiles_are_the_contracts(build, spec):
    assert build() == params.qos_from_dict(spec)


def test_the_contract_profiles_are_those_of_the_design():
    assert (names.QOS_ODOM['reliability'], names.QOS_ODOM['depth']) == ('best_effort', 10)
    assert (names.QOS_WAYPOINTS['reliability'], names.QOS_WAYPOINTS['depth']) == (
        'reliable', 1)
    assert (names.QOS_DEFAULT['reliability'], names.QOS_DEFAULT['depth']) == ('reliable', 10)


# ------------------------------------------------------------------ ValidatedParameters

@pytest.fixture
def make_node():
    """Return ``make(overrides)``: an in-process node with start overrides, logs recorded."""
    context = rclpy.Context()
    rclpy.init(context=context)
    nodes = []

    def make(**overrides):
        node = Node('params_test', context=context,
                    parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()])
        log = LogRecorder()
        node.get_logger = lambda: log
        nodes.append(node)
        return node, log
    try:
        yield make
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.shutdown(context=context)


def _no_problem(values):
    return []


def test_start_values_are_declared_with_their_descriptors(make_node):
    node, log = make_node(lookahead=12.0)
    vp = params.ValidatedParameters(node, SPECS, _no_problem)
    assert vp.values == {'lookahead': 12.0, 'count': 3, 'mode': 'coupled',
                         'offsets': [0.0, 0.0]}
    assert vp['lookahead'] == 12.0
    (r,) = node.describe_parameter('lookahead').floating_point_range
    assert (r.from_value, r.to_value) == (0.5, 100.0)
    assert (vp.unknown, log.lines, vp.refusal_count, vp.last_refusal) == ([], [], 0, '')
    values = vp.values
    values['lookahead'] = 1.0
    assert vp['lookahead'] == 12.0                        # a copy, not the live mapping


@pytest.mark.parametrize('override, reason', [
    ({'offsets': [0.0, math.nan]}, "parameter 'offsets': element nan is not a finite number"),
    ({'mode': 'vertical'}, "parameter 'mode': 'vertical' is not one of 'coupled', "
                           "'horizontal'"),
])
def test_an_invalid_start_value_is_refused_with_its_reason(make_node, override, reason):
    node, _ = make_node(**override)
    with pytest.raises(params.ParameterError) as info:
        params.ValidatedParameters(node, SPECS, _no_problem)
    assert str(info.value) == reason


def test_a_start_value_of_the_wrong_type_or_out_of_range_is_refused_by_name(make_node):
    node, _ = make_node(lookahead='far')
    with pytest.raises(params.ParameterError) as info:
        params.ValidatedParameters(node, SPECS, _no_problem)
    assert str(info.value).startswith("parameter 'lookahead': wrong type, expected double (")
    for override in ({'count': 99}, {'lookahead': math.nan}):     # rclpy's range check
        node, _ = make_node(**override)
        with pytest.raises(params.ParameterError) as info:
            params.ValidatedParameters(node, SPECS, _no_problem)
        (name,) = override
        assert str(info.value).startswith(f"parameter '{name}': ")
        assert 'wrong type' not in str(info.value) and 'range' in str(info.value)


def test_the_whole_configuration_check_runs_on_valid_start_values_only(make_node):
    seen = []

    def two_problems(values):
        seen.append(dict(values))
        return ['first problem', 'second problem']
    node, _ = make_node()
    with pytest.raises(params.ParameterError) as info:
        params.ValidatedParameters(node, SPECS, two_problems)
    assert str(info.value) == 'first problem; second problem'
    assert seen == [{'lookahead': 8.0, 'count': 3, 'mode': 'coupled', 'offsets': [0.0, 0.0]}]
    seen.clear()
    node, _ = make_node(lookahead=math.inf)
    with pytest.raises(params.ParameterError):
        params.ValidatedParameters(node, SPECS, two_problems)
    assert seen == []


def test_an_unknown_override_is_named_with_the_closest_declared_name(make_node):
    node, log = make_node(lookahed=3.0, use_sim_time=False)
    vp = params.ValidatedParameters(node, SPECS, _no_problem)
    assert vp.unknown == [('lookahed', 'lookahead')]
    assert log.lines == [('W', "unknown parameter 'lookahed' ignored: this node does not "
                               "declare it; did you mean 'lookahead'?")]


def test_the_hint_may_name_one_of_rclpys_own_parameters(make_node):
    node, log = make_node(use_sim_tme=True)
    vp = params.ValidatedParameters(node, (), _no_problem)
    assert vp.unknown == [('use_sim_tme', 'use_sim_time')]
    assert log.lines == [('W', "unknown parameter 'use_sim_tme' ignored: this node does not "
                               "declare it; did you mean 'use_sim_time'?")]


def _guarded(make_node, validate=None):
    node, log = make_node()
    vp = params.ValidatedParameters(node, SPECS, _no_problem)
    applied = []
    vp.guard(lambda values, changed: applied.append((values, list(changed))), validate)
    return node, log, vp, applied


def test_an_accepted_update_is_stored_then_applied_with_the_changed_names(make_node):
    node, log, vp, applied = _guarded(make_node)
    (result,) = node.set_parameters([Parameter('lookahead', value=20.0)])
    assert result.successful
    assert vp['lookahead'] == 20.0
    assert applied == [({'lookahead': 20.0, 'count': 3, 'mode': 'coupled',
                         'offsets': [0.0, 0.0]}, ['lookahead'])]
    assert (vp.refusal_count, log.lines) == (0, [])
    # A parameter that is not ours (rclpy's own) changes nothing of ours.
    assert node.set_parameters([Parameter('use_sim_time', value=True)])[0].successful
    assert len(applied) == 1


@pytest.mark.parametrize('update, reason', [
    (Parameter('mode', value='vertical'),
     "parameter 'mode': 'vertical' is not one of 'coupled', 'horizontal'"),
    (Parameter('offsets', value=[1.0, math.inf]),
     "parameter 'offsets': element inf is not a finite number"),
])
def test_a_refused_update_keeps_the_old_value_and_says_why(make_node, update, reason):
    node, log, vp, applied = _guarded(make_node)
    (result,) = node.set_parameters([update])
    assert (result.successful, result.reason) == (False, reason)
    assert (vp.last_refusal, vp.refusal_count) == (reason, 1)
    assert log.lines == [('W', f'refused parameter update: {reason}')]
    assert vp.values == {'lookahead': 8.0, 'count': 3, 'mode': 'coupled',
                         'offsets': [0.0, 0.0]}
    assert applied == []


@pytest.mark.parametrize('update, reason', [
    (Parameter('lookahead', value='far'),
     "parameter 'lookahead': wrong type, expected double, got string"),
    (Parameter('lookahead', value=math.nan),
     "parameter 'lookahead': nan is not a finite number"),
    (Parameter('count', value=0), "parameter 'count': 0 is below the minimum 1"),
])
def test_the_on_set_callback_itself_refuses_what_rclpys_checks_also_catch(
        make_node, update, reason):
    # rclpy's descriptor checks (type, range) refuse these first through the services;
    # the callback refuses them too, for a caller that reaches it another way.
    node, _, vp, applied = _guarded(make_node)
    result = vp.on_set([Parameter('use_sim_time', value=True), update])
    assert (result.successful, result.reason) == (False, reason)
    assert vp.on_set([Parameter('lookahead', value=9.0)]).successful
    assert applied == [] and vp['lookahead'] == 8.0        # on_set has no side effect


@pytest.mark.parametrize('update', [Parameter('lookahead', value='far'),
                                    Parameter('lookahead', value=math.nan),
                                    Parameter('count', value=99)])
def test_an_update_rclpy_refuses_is_counted_and_changes_nothing(make_node, update):
    node, log, vp, applied = _guarded(make_node)
    (result,) = node.set_parameters([update])
    assert not result.successful and result.reason
    assert (vp.last_refusal, vp.refusal_count) == (result.reason, 1)
    assert log.lines == [('W', f'refused parameter update: {result.reason}')]
    assert (vp['lookahead'], vp['count'], applied) == (8.0, 3, [])


def test_an_atomic_update_with_one_bad_value_changes_nothing(make_node):
    node, _, vp, applied = _guarded(make_node)
    result = node.set_parameters_atomically([Parameter('lookahead', value=20.0),
                                             Parameter('mode', value='vertical')])
    assert (result.successful, result.reason) == (
        False, "parameter 'mode': 'vertical' is not one of 'coupled', 'horizontal'")
    assert (vp['lookahead'], vp['count'], applied, vp.refusal_count) == (8.0, 3, [], 1)
    result = node.set_parameters_atomically([Parameter('lookahead', value=20.0),
                                             Parameter('count', value=4)])
    assert result.successful and (vp['lookahead'], vp['count']) == (20.0, 4)
    assert vp['mode'] == 'coupled'
    assert applied[-1][1] == ['lookahead', 'count']


def test_the_update_validator_sees_the_candidate_and_its_reasons_are_joined(make_node):
    seen = []

    def validate(values):
        seen.append(dict(values))
        return ['too far', 'too fast'] if values['lookahead'] > 50.0 else []
    node, _, vp, applied = _guarded(make_node, validate)
    (result,) = node.set_parameters([Parameter('lookahead', value=60.0)])
    assert (result.successful, result.reason) == (False, 'too far; too fast')
    assert seen[-1]['lookahead'] == 60.0 and vp['lookahead'] == 8.0
    assert node.set_parameters([Parameter('lookahead', value=40.0)])[0].successful
    assert vp['lookahead'] == 40.0 and applied[-1][1] == ['lookahead']
    seen.clear()
    node.set_parameters([Parameter('use_sim_time', value=True)])
    assert seen == []                               # nothing of ours changed: not asked


def test_an_apply_that_fails_is_logged_as_an_error_and_the_values_kept(make_node):
    node, log = make_node()
    vp = params.ValidatedParameters(node, SPECS, _no_problem)

    def broken(values, changed):
        raise RuntimeError('cannot')
    vp.guard(broken)
    (result,) = node.set_parameters([Parameter('count', value=5)])
    assert result.successful and vp['count'] == 5
    assert log.lines == [('E', "accepted parameters ['count'] could not be applied: "
                               "RuntimeError('cannot')")]


def test_a_start_override_is_read_before_its_declaration(make_node):
    node, _ = make_node(plant='mss_remus100')
    assert params.start_override(node, 'plant', 'remus100') == 'mss_remus100'
    assert params.start_override(node, 'other', 'fallback') == 'fallback'


def test_a_wrong_type_names_both_types_in_words(make_node):
    node, _, vp, _ = _guarded(make_node)
    result = vp.on_set([Parameter('offsets', value='far')])
    assert result.reason == ("parameter 'offsets': wrong type, expected double array, "
                             'got string')


def test_a_declared_name_with_dots_is_no_unknown_override(make_node):
    node, log = make_node(**{'gains.kp': 2.0, 'gains.kq': 1.0})
    spec = params.ParameterSpec('gains.kp', 1.0, 'a nested gain')
    vp = params.ValidatedParameters(node, (spec,), _no_problem)
    assert vp['gains.kp'] == 2.0
    assert vp.unknown == [('gains.kq', 'gains.kp')]


def test_every_refusal_is_counted(make_node):
    node, log, vp, _ = _guarded(make_node)
    for value in ('vertical', 'sideways', 'up'):
        assert not node.set_parameters([Parameter('mode', value=value)])[0].successful
    assert vp.refusal_count == 3
    assert vp.last_refusal == "parameter 'mode': 'up' is not one of 'coupled', 'horizontal'"
