"""
Invalid parameter sets through the real parameter services (issue 6, part 2).

For each node, at least 100 invalid updates (seeded: non-positive / NaN / infinite
distances, rates and timeouts, unknown enumeration values, wrong types, undeclared names,
atomic mixtures of one valid and one invalid value) go through ``set_parameters`` and
``set_parameters_atomically`` from a separate client node. Each must be refused with a
reason; ``get_parameters`` must show every old value unchanged afterwards; and the node must
still do its job (guidance: valid odometry answered with the LOS law of the old settings;
simulator: odometry keeps coming, finite).
"""

import json
import math

import pytest

rclpy = pytest.importorskip('rclpy')

from geometry_msgs.msg import QuaternionStamped  # noqa: E402, I100 (after importorskip)
import hostile  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from nav_msgs.msg import Path  # noqa: E402
from rcl_interfaces.msg import Parameter as ParameterMsg  # noqa: E402
from rcl_interfaces.msg import ParameterType  # noqa: E402
from rcl_interfaces.msg import ParameterValue  # noqa: E402
from rcl_interfaces.srv import GetParameters  # noqa: E402
from rcl_interfaces.srv import ListParameters  # noqa: E402
from rcl_interfaces.srv import SetParameters  # noqa: E402
from rcl_interfaces.srv import SetParametersAtomically  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.parameter import parameter_value_to_python  # noqa: E402
import ros_testing  # noqa: E402

from quatlos_ros.guidance import GuidanceConfig  # noqa: E402, I100
from quatlos_ros.guidance import los  # noqa: E402
from quatlos_ros.ros import diagnostics as diag  # noqa: E402
from quatlos_ros.ros import guidance_node  # noqa: E402
from quatlos_ros.ros.simulator_node import SimulatorNode  # noqa: E402

pytestmark = pytest.mark.ros

SEED = 4242
N_CASES = hostile.sized(120, 1_000)
RESULTS = '/tmp/quatlos_hostile_params.json'


def parameter_msg(name, value) -> ParameterMsg:
    """Build an ``rcl_interfaces/Parameter`` for any Python value (type inferred)."""
    v = ParameterValue()
    if isinstance(value, bool):
        v.type, v.bool_value = ParameterType.PARAMETER_BOOL, value
    elif isinstance(value, int):
        v.type, v.integer_value = ParameterType.PARAMETER_INTEGER, value
    elif isinstance(value, float):
        v.type, v.double_value = ParameterType.PARAMETER_DOUBLE, value
    elif isinstance(value, str):
        v.type, v.string_value = ParameterType.PARAMETER_STRING, value
    else:
        return Parameter(name, value=value).to_parameter_msg()
    return ParameterMsg(name=name, value=v)


class ParamClient:
    """Calls a node's parameter services from the harness's driver node."""

    def __init__(self, h: hostile.Harness, node_name: str):
        self.h = h
        d = h.driver
        self.set = d.create_client(SetParameters, f'/{node_name}/set_parameters')
        self.atomic = d.create_client(SetParametersAtomically,
                                      f'/{node_name}/set_parameters_atomically')
        self.get = d.create_client(GetParameters, f'/{node_name}/get_parameters')
        self.list = d.create_client(ListParameters, f'/{node_name}/list_parameters')
        for client in (self.set, self.atomic, self.get, self.list):
            assert h.spin_until(client.service_is_ready, 10.0), client.srv_name

    def call(self, client, request, timeout=5.0):
        future = client.call_async(request)
        assert self.h.spin_until(future.done, timeout), f'{client.srv_name} did not answer'
        return future.result()

    def names(self):
        return list(self.call(self.list, ListParameters.Request()).result.names)

    def values(self, names):
        response = self.call(self.get, GetParameters.Request(names=names))
        return {n: parameter_value_to_python(v) for n, v in zip(names, response.values)}

    def try_case(self, case: hostile.ParameterCase, atomic: bool):
        """Send one case; return a list of (successful, reason)."""
        params = [parameter_msg(n, v) for n, v in case.values]
        if atomic or len(params) > 1:
            result = self.call(self.atomic,
                               SetParametersAtomically.Request(parameters=params)).result
            return [(result.successful, result.reason)]
        results = self.call(self.set, SetParameters.Request(parameters=params)).results
        return [(r.successful, r.reason) for r in results]


def _same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (math.isnan(a) and math.isnan(b))
    if isinstance(a, (list, tuple)) or hasattr(a, 'tolist'):
        a, b = list(a), list(b)
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return a == b


def _run_cases(client: ParamClient, cases, names):
    before = client.values(names)
    refused = {}
    for i, case in enumerate(cases):
        results = client.try_case(case, atomic=i % 2 == 1)
        for ok, reason in results:
            assert not ok, f'invalid update accepted: {case}'
            assert reason.strip(), f'refused without a reason: {case}'
        refused[case.kind] = refused.get(case.kind, 0) + 1
    after = client.values(names)
    changed = {n: (before[n], after[n]) for n in names if not _same(before[n], after[n])}
    assert not changed, f'refused updates changed values: {changed}'
    return refused


def _record(key, value):
    try:
        with open(RESULTS, encoding='utf-8') as f:
            data = json.load(f)
    except (OSError, ValueError):
        data = {}
    data[key] = value
    with open(RESULTS, 'w', encoding='utf-8') as f:
        json.dump(data, f, indent=2, sort_keys=True)


def test_invalid_guidance_parameters_are_refused_and_old_values_kept():
    """>= 100 invalid updates to guidance: each refused with a reason; law unchanged."""
    d = GuidanceConfig()           # the node's settings: the defaults, but a memoryless law

    def make(context):
        return guidance_node.GuidanceNode(context=context, parameter_overrides=[
            Parameter('odom_timeout', value=600.0), Parameter('law', value='los'),
            Parameter('command_filter_bandwidth', value=0.0)])
    h = hostile.Harness(make, QuaternionStamped, 'desired_attitude')
    try:
        client = ParamClient(h, 'guidance')
        names = [n for n in client.names() if n != 'use_sim_time']
        cases = hostile.guidance_parameter_cases(SEED, N_CASES)
        refused = _run_cases(client, cases, names)
        _record('guidance', {'cases': len(cases), 'refused_per_kind': refused, 'crashes': 0})
        assert sum(refused.values()) >= 100
        status = h.status(diag.GUIDANCE_STATUS_NAME)
        assert h.spin_until(lambda: bool((h.status(diag.GUIDANCE_STATUS_NAME) or {})
                                         .get(diag.GUIDANCE_LAST_PARAMETER_REFUSAL)), 3.0), status
        # Still guiding with the old lookahead: the coupled law on segment 0.
        path = hostile.valid_path(hostile.rng_for(SEED + 1), 3, min_length=60.0)
        pub = h.publisher(Path, 'waypoints', depth=1)
        pub.publish(ros_testing.path_message(path))
        assert h.spin_until(lambda: (h.status(diag.GUIDANCE_STATUS_NAME) or {})
                            .get(diag.GUIDANCE_ACCEPTED_PATHS) == '1', 5.0)
        odom = h.publisher(Odometry, 'odom')
        stream = hostile.OdometryStream(SEED + 2, path[0], path[1])
        for k in range(5):
            sample = stream.valid()
            stream.accepted(sample)
            odom.publish(hostile.odometry_message(sample))
            assert h.spin_until(lambda: len(h.answers) == k + 1, 5.0)
            q = h.answers[-1].quaternion
            want = los.coupled(sample.position, path[0], path[1], d.lookahead_horizontal,
                               d.lookahead_vertical, sample.linear,
                               hostile.normalized(sample.orientation), min_speed=d.min_speed,
                               compensate_sideslip=d.compensate_sideslip,
                               compensate_angle_of_attack=d.compensate_angle_of_attack)
            assert max(abs(a - b) for a, b in zip((q.w, q.x, q.y, q.z),
                                                  want.quaternion)) < 1e-9
    finally:
        h.close()


def test_invalid_simulator_parameters_are_refused_and_old_values_kept():
    """>= 100 invalid updates to the simulator: each refused with a reason; it runs on."""
    def make(context):
        return SimulatorNode(context=context, parameter_overrides=[
            Parameter('real_time_factor', value=5.0)])
    h = hostile.Harness(make, Odometry, 'odom')
    try:
        client = ParamClient(h, 'auv_simulator')
        names = [n for n in client.names() if n != 'use_sim_time']
        cases = hostile.simulator_parameter_cases(SEED + 3, N_CASES,
                                                  declared=client.values(names))
        refused = _run_cases(client, cases, names)
        _record('simulator', {'cases': len(cases), 'refused_per_kind': refused, 'crashes': 0})
        assert sum(refused.values()) >= 100
        del h.answers[:]
        assert h.spin_until(lambda: len(h.answers) >= 10, 5.0), 'odometry stopped'
        for m in h.answers:
            p = m.pose.pose.position
            assert all(math.isfinite(c) for c in (p.x, p.y, p.z))
        stamps = [m.header.stamp.sec * 10 ** 9 + m.header.stamp.nanosec for m in h.answers]
        assert stamps == sorted(stamps) and len(set(stamps)) == len(stamps)
    finally:
        h.close()
