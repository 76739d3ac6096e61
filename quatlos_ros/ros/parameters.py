"""
ROS parameter and QoS glue shared by the quatlos_ros nodes.

Each node describes its parameters as a list of :class:`ParameterSpec` (name, default,
description, unit, range or choices). :class:`ValidatedParameters` declares them with
proper ``ParameterDescriptor`` objects (so ``ros2 param describe`` shows ranges and
choices), checks the start values, and warns about every override the node does not
declare (a typo such as ``lookahead_horizantal``), naming the closest declared name.

Updates follow rclpy's contract: the on-set callback only validates (it builds the
candidate set of values, checks every value: finite, in range, a valid choice, and runs
the node's whole-configuration check), with no side effect; the post-set callback, which
rclpy calls only once every on-set callback accepted, makes the values live. A refused
update keeps the old values and returns the reason to the caller (``ros2 param set``
prints it).

QoS profiles are built here from the plain data in :mod:`quatlos_ros.ros.names`.
"""

from dataclasses import dataclass
import difflib
import math
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple

from rcl_interfaces.msg import FloatingPointRange
from rcl_interfaces.msg import IntegerRange
from rcl_interfaces.msg import ParameterDescriptor
from rcl_interfaces.msg import SetParametersResult
from rclpy.exceptions import InvalidParameterTypeException
from rclpy.exceptions import InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy
from rclpy.qos import QoSProfile
from rclpy.qos import ReliabilityPolicy

from . import names

__all__ = [
    'ParameterError', 'ParameterSpec', 'ROS_OWN_PARAMETERS', 'ValidatedParameters',
    'check_value', 'closest_name', 'descriptor', 'qos_default', 'qos_from_dict', 'qos_odom',
    'qos_waypoints', 'start_override', 'unknown_overrides',
]


# --------------------------------------------------------------------------- QoS

_RELIABILITY = {'reliable': ReliabilityPolicy.RELIABLE,
                'best_effort': ReliabilityPolicy.BEST_EFFORT}
_DURABILITY = {'volatile': DurabilityPolicy.VOLATILE,
               'transient_local': DurabilityPolicy.TRANSIENT_LOCAL}


def qos_from_dict(spec: Mapping[str, Any]) -> QoSProfile:
    """Build a keep-last ``QoSProfile`` from ``{'reliability', 'durability', 'depth'}``."""
    return QoSProfile(depth=int(spec['depth']),     # history: keep last, rclpy's default
                      reliability=_RELIABILITY[spec['reliability']],
                      durability=_DURABILITY[spec['durability']])


def qos_odom() -> QoSProfile:
    """Return the odometry subscription QoS: best effort, volatile, depth 10."""
    return qos_from_dict(names.QOS_ODOM)


def qos_waypoints() -> QoSProfile:
    """Return the waypoint QoS: reliable, volatile, depth 1 (``ros2 topic pub``'s default)."""
    return qos_from_dict(names.QOS_WAYPOINTS)


def qos_default() -> QoSProfile:
    """Return the default QoS for every other topic: reliable, volatile, depth 10."""
    return qos_from_dict(names.QOS_DEFAULT)


# --------------------------------------------------------------------- parameters

class ParameterError(ValueError):
    """A parameter value (at start or in an update) is invalid; ``str(e)`` says why."""


@dataclass(frozen=True)
class ParameterSpec:
    """
    One declared parameter: its default, documentation and constraints.

    ``from_value`` / ``to_value`` give an inclusive range (doubles: ``FloatingPointRange``,
    integers: ``IntegerRange``); ``choices`` restricts a string to an enumeration (listed in
    ``additional_constraints``). ``param_type`` is needed only when the default does not
    tell the type (an empty list).
    """

    name: str
    default: Any
    description: str
    unit: str = ''
    from_value: Optional[float] = None
    to_value: Optional[float] = None
    choices: Tuple[str, ...] = ()
    read_only: bool = False
    constraints: str = ''
    param_type: Optional[Parameter.Type] = None

    @property
    def ros_type(self) -> Parameter.Type:
        """Return the declared ROS type: ``param_type``, else inferred from the default."""
        if self.param_type is not None:
            return self.param_type
        return Parameter.Type.from_parameter_value(self.default)


def descriptor(spec: ParameterSpec) -> ParameterDescriptor:
    """Build the ``ParameterDescriptor`` for ``spec`` (description, range, choices)."""
    text = spec.description
    if spec.unit:
        text = f'{text} [{spec.unit}]'
    constraints = []
    if spec.choices:
        constraints.append('one of: ' + ', '.join(spec.choices))
    if spec.constraints:
        constraints.append(spec.constraints)
    desc = ParameterDescriptor(
        name=spec.name, type=spec.ros_type.value, description=text,
        additional_constraints='; '.join(constraints), read_only=spec.read_only)
    if spec.from_value is not None or spec.to_value is not None:
        lo = spec.from_value
        hi = spec.to_value
        if spec.ros_type == Parameter.Type.DOUBLE:
            desc.floating_point_range = [FloatingPointRange(
                from_value=float(-1e300 if lo is None else lo),
                to_value=float(1e300 if hi is None else hi))]
        elif spec.ros_type == Parameter.Type.INTEGER:
            desc.integer_range = [IntegerRange(
                from_value=int(-2 ** 62 if lo is None else lo),
                to_value=int(2 ** 62 if hi is None else hi))]
    return desc


def check_value(spec: ParameterSpec, value: Any) -> Optional[str]:
    """
    Check one value against ``spec``; return the human reason it is invalid, or None.

    Catches what rclpy's descriptor checks do not: NaN and infinities (also inside double
    arrays), unknown enumeration values, and (defensively) the declared range.
    """
    name = spec.name
    if isinstance(value, bool):
        return None
    if isinstance(value, float):
        if not math.isfinite(value):
            return f"parameter '{name}': {value} is not a finite number"
        if spec.from_value is not None and value < spec.from_value:
            return f"parameter '{name}': {value} is below the minimum {spec.from_value}"
        if spec.to_value is not None and value > spec.to_value:
            return f"parameter '{name}': {value} is above the maximum {spec.to_value}"
        return None
    if isinstance(value, int):
        if spec.from_value is not None and value < spec.from_value:
            return f"parameter '{name}': {value} is below the minimum {spec.from_value}"
        if spec.to_value is not None and value > spec.to_value:
            return f"parameter '{name}': {value} is above the maximum {spec.to_value}"
        return None
    if isinstance(value, str):
        if spec.choices and value not in spec.choices:
            return (f"parameter '{name}': '{value}' is not one of "
                    + ', '.join(repr(c) for c in spec.choices))
        return None
    if isinstance(value, (list, tuple)) or hasattr(value, 'tolist'):
        for item in list(value):
            if isinstance(item, float) and not math.isfinite(item):
                return f"parameter '{name}': element {item} is not a finite number"
    return None


#: Parameters rclpy itself declares or reads on every node (never "unknown").
ROS_OWN_PARAMETERS = ('use_sim_time', 'start_type_description_service')
#: Prefixes of rclpy's own parameter families (QoS overrides of any topic).
ROS_OWN_PREFIXES = ('qos_overrides.',)


def closest_name(name: str, declared: Sequence[str]) -> Optional[str]:
    """Return the declared name most like ``name`` (difflib ratio), None if none declared."""
    candidates = sorted(declared)
    if not candidates:
        return None
    return max(candidates,
               key=lambda c: difflib.SequenceMatcher(None, name, c).ratio())


def unknown_overrides(overrides: Sequence[str],
                      declared: Sequence[str]) -> List[Tuple[str, Optional[str]]]:
    """
    Return ``(name, closest declared name)`` for every override the node does not declare.

    rclpy's own parameters (:data:`ROS_OWN_PARAMETERS`, ``qos_overrides.*``) are never
    unknown. Sorted by name.
    """
    own = set(ROS_OWN_PARAMETERS) | set(declared)
    return [(name, closest_name(name, declared)) for name in sorted(overrides)
            if name not in own and not name.startswith(ROS_OWN_PREFIXES)]


def start_override(node: Node, name: str, default: Any) -> Any:
    """
    Return the start value given for ``name`` (parameter file, ``-p``, overrides), or default.

    Read before ``name`` is declared, for a parameter whose value decides the defaults of
    others (the simulator's ``plant``); the declaration itself validates it later.
    """
    param = _overrides(node).get(name)
    return default if param is None else param.value


def _overrides(node: Node) -> Dict[str, Parameter]:
    # rclpy keeps the start overrides only in this attribute (no public accessor in 7.1);
    # read without a default, so that a renamed attribute fails loudly.
    return node._parameter_overrides


def _type_name(ptype: Parameter.Type) -> str:
    return ptype.name.lower().replace('_', ' ')


Validator = Callable[[Dict[str, Any]], List[str]]
Applier = Callable[[Dict[str, Any], Sequence[str]], None]


class ValidatedParameters:
    """
    Declare ``specs`` on ``node``, check the start values, and guard every later update.

    The constructor declares every spec, refuses invalid start values (defaults or
    overrides from a parameter file / the command line) with :class:`ParameterError`, and
    logs a warning for every override the node does not declare. ``validate(values)``
    gets the full ``{name: value}`` mapping and returns a list of human reasons (empty:
    valid). The node then builds its core objects from :attr:`values` and calls
    :meth:`guard` to take updates.

    ``last_refusal`` / ``refusal_count`` record every refused update, including those
    rclpy's descriptor checks refuse before the callbacks run.
    """

    def __init__(self, node: Node, specs: Sequence[ParameterSpec],
                 validate: Validator) -> None:
        """Declare, check the start values (``ParameterError``), warn about unknown names."""
        self._node = node
        self._specs = {spec.name: spec for spec in specs}
        self._validate = validate
        self._apply: Optional[Applier] = None
        self.last_refusal = ''
        self.refusal_count = 0
        values: Dict[str, Any] = {}
        for spec in specs:
            try:
                param = node.declare_parameter(spec.name, spec.default, descriptor(spec))
            except InvalidParameterTypeException as exc:
                raise ParameterError(
                    f"parameter '{spec.name}': wrong type, expected "
                    f'{_type_name(spec.ros_type)} ({exc})') from None
            except InvalidParameterValueException as exc:
                raise ParameterError(f"parameter '{spec.name}': {exc}") from None
            values[spec.name] = param.value
        reasons = [r for r in (check_value(self._specs[n], v) for n, v in values.items()) if r]
        if not reasons:
            reasons = list(validate(dict(values)))
        if reasons:
            raise ParameterError('; '.join(reasons))
        self._values = values
        self.unknown = unknown_overrides(
            list(_overrides(node)),
            list(node.list_parameters([], 0).names))
        for name, closest in self.unknown:
            # closest is never None: every rclpy node declares use_sim_time
            node.get_logger().warning(f"unknown parameter '{name}' ignored: this node does "
                                      f"not declare it; did you mean '{closest}'?")

    def guard(self, apply: Applier, validate: Optional[Validator] = None) -> None:
        """
        Take updates from now on: validate in the on-set callback, ``apply`` after it.

        ``apply(values, changed)`` gets the full accepted mapping and the changed names;
        it runs in rclpy's post-set callback, after the values are stored. ``validate``
        replaces the start validator for updates (e.g. one that asks the node's core
        object whether it can take the candidate); it must have no side effect.
        """
        if validate is not None:
            self._validate = validate
        self._apply = apply
        self._node.add_on_set_parameters_callback(self.on_set)
        self._node.add_post_set_parameters_callback(self.post_set)
        # rclpy's own descriptor checks (type, range, read-only) refuse before any callback
        # runs; wrapping the two entry points (the parameter services call
        # set_parameters_atomically) records every refusal, whoever made it.
        node = self._node
        atomic = node.set_parameters_atomically
        each = node.set_parameters

        def set_parameters_atomically(parameter_list):
            return self._note(atomic(parameter_list))

        def set_parameters(parameter_list):
            return [self._note(result) for result in each(parameter_list)]

        node.set_parameters_atomically = set_parameters_atomically
        node.set_parameters = set_parameters

    @property
    def values(self) -> Dict[str, Any]:
        """Return a copy of the current (accepted) values."""
        return dict(self._values)

    def __getitem__(self, name: str) -> Any:
        """Return the current value of parameter ``name``."""
        return self._values[name]

    def _note(self, result: SetParametersResult) -> SetParametersResult:
        if not result.successful:
            self.last_refusal = result.reason
            self.refusal_count += 1
            self._node.get_logger().warning(f'refused parameter update: {result.reason}')
        return result

    @staticmethod
    def _refuse(reason: str) -> SetParametersResult:
        return SetParametersResult(reason=reason)       # successful: False, the default

    def _candidate(self, parameters: List[Parameter]) -> Tuple[Dict[str, Any], List[str]]:
        """Return the values after ``parameters`` and the names of ours among them."""
        candidate = dict(self._values)
        changed = []
        for param in parameters:
            if param.name in self._specs:   # else someone else's (use_sim_time, ...)
                candidate[param.name] = param.value
                changed.append(param.name)
        return candidate, changed

    def on_set(self, parameters: List[Parameter]) -> SetParametersResult:
        """Validate ``parameters`` (the on-set callback): no side effect, rclpy may refuse on."""
        for param in parameters:
            spec = self._specs.get(param.name)
            if spec is None:
                continue
            if param.type_ != spec.ros_type:
                return self._refuse(f"parameter '{param.name}': wrong type, expected "
                                    f'{_type_name(spec.ros_type)}, got {_type_name(param.type_)}')
            reason = check_value(spec, param.value)
            if reason:
                return self._refuse(reason)
        candidate, changed = self._candidate(parameters)
        if changed:
            reasons = list(self._validate(candidate))
            if reasons:
                return self._refuse('; '.join(reasons))
        return SetParametersResult(successful=True)

    def post_set(self, parameters: List[Parameter]) -> None:
        """Apply ``parameters`` (the post-set callback): all accepted, stored by rclpy."""
        candidate, changed = self._candidate(parameters)
        if not changed:
            return
        self._values = candidate
        try:
            self._apply(dict(candidate), changed)
        except Exception as exc:  # noqa: B902 - rclpy would raise it into the service call
            # The on-set validation is meant to make this impossible; say so loudly.
            self._node.get_logger().error(
                f'accepted parameters {changed} could not be applied: {exc!r}')
