"""
Sweep grids over a mission's settings: setting names, typed values, the product of specs.

A setting is named ``<group>.<field>``: ``guidance``
(:class:`quatlos_ros.guidance.GuidanceConfig`), ``vehicle``
(:class:`quatlos_ros.sim.config.VehicleSetup`), ``run``
(:class:`quatlos_ros.sim.config.RunSettings`), and deeper for the groups inside them
(``vehicle.gains.kp_yaw``, ``vehicle.params.mass``). The names are read from the
dataclasses themselves (:func:`setting_names`), so a field added to any of them can be swept
at once; values are checked against the field's type hint (:func:`coerce`: an int for a
float is taken, a string for a bool is not), then by the settings' own validation when the
:class:`quatlos_ros.sim.config.MissionSpec` is built with :func:`dataclasses.replace`
(:func:`with_settings`). :func:`parse_grid` + :func:`expand` turn
``{setting: [value, ...]}`` into the cartesian product, one :class:`SweepPoint` each.
Errors are :class:`SweepError` (a ``ValueError``) naming the setting, the closest valid name
for an unknown one (difflib), the index of a bad value.
"""

from dataclasses import dataclass, fields, is_dataclass, replace
import difflib
import functools
import itertools
import math
import types
import typing
from typing import Any, Dict, List, Mapping, Optional, Tuple

from quatlos_ros.sim.config import MissionSpec

#: Fields of :class:`MissionSpec` that are the mission's, not settings to sweep.
NOT_SETTINGS = frozenset({'waypoints'})


class SweepError(ValueError):
    """An invalid sweep: unknown setting, wrong value type, empty grid, bad file."""


# ---------------------------------------------------------------------------------------
# setting names, found from the dataclasses


@functools.lru_cache(maxsize=None)
def _hints(cls: type) -> Dict[str, Any]:
    """Return the type hints of ``cls``'s fields (unresolvable ones as written)."""
    try:
        return typing.get_type_hints(cls)
    except (NameError, TypeError):      # a forward reference only a type checker sees
        return {f.name: f.type for f in fields(cls)}


def _optional_inner(hint: Any) -> Any:
    """Return ``X`` for ``Optional[X]``, else ``hint``."""
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        if len(args) == 1:
            return args[0]
    return hint


def _group(hint: Any) -> Optional[type]:
    """Return the dataclass a field of this hint holds (a group of settings), or None."""
    inner = _optional_inner(hint)
    return inner if isinstance(inner, type) and is_dataclass(inner) else None


def _fields_of(cls: type, top: bool) -> List[str]:
    return [f.name for f in fields(cls) if not (top and f.name in NOT_SETTINGS)]


@functools.lru_cache(maxsize=None)
def setting_names() -> Tuple[str, ...]:
    """Return every setting a sweep can set, dotted (``guidance.lookahead_horizontal``)."""
    names = []

    def walk(cls: type, prefix: str) -> None:
        for name in _fields_of(cls, top=not prefix):
            sub = _group(_hints(cls)[name])
            if sub is None:
                names.append(prefix + name)
            else:
                walk(sub, f'{prefix}{name}.')

    walk(MissionSpec, '')
    return tuple(names)


def _unknown(name: str) -> SweepError:
    """Return the error for an unknown setting, naming the closest valid one."""
    names = setting_names()
    close = difflib.get_close_matches(name, names, n=1, cutoff=0.6)
    if not close:       # a bare or misplaced field name: match the last part
        tail = name.rsplit('.', 1)[-1]
        tails = {n.rsplit('.', 1)[-1]: n for n in reversed(names)}
        close = [tails[t] for t in difflib.get_close_matches(tail, tails, n=1, cutoff=0.75)]
    groups = ', '.join(_fields_of(MissionSpec, top=True))
    hint = (f"; did you mean '{close[0]}'?" if close else
            f'; a setting is <group>.<field> with group one of {groups}')
    return SweepError(f'unknown setting {name!r}{hint}')


def resolve(name: Any) -> Tuple[Tuple[str, ...], Any]:
    """Return the field path and type hint of setting ``name``; ``SweepError`` if unknown."""
    if not isinstance(name, str):
        raise SweepError(f'a setting name must be a string such as '
                         f'guidance.lookahead_horizontal, got {name!r}')
    parts = tuple(name.split('.'))
    cls = MissionSpec
    for depth, part in enumerate(parts):
        if cls is None or part not in _fields_of(cls, top=depth == 0):
            raise _unknown(name)
        hint = _hints(cls)[part]
        cls = _group(hint)
    if cls is not None:
        raise SweepError(f'{name} is a group of settings, not one: name one of its fields, '
                         f'e.g. {name}.{fields(cls)[0].name}')
    return parts, hint


def _describe(hint: Any) -> str:
    inner = _optional_inner(hint)
    text = {bool: 'a bool (true or false)', float: 'a number', int: 'a whole number',
            str: 'a string'}.get(inner)
    if text is None:
        origin, args = typing.get_origin(inner), typing.get_args(inner)
        if origin is typing.Literal:
            text = 'one of ' + ', '.join(map(repr, args))
        elif origin is tuple and args and args[-1] is not Ellipsis:
            text = f'a list of {len(args)} values'
        else:
            text = 'a list' if origin is tuple else getattr(inner, '__name__', str(inner))
    return text + (' or null' if inner is not hint else '')


def coerce(value: Any, hint: Any, name: str) -> Any:
    """
    Return ``value`` as the type ``hint`` asks for; ``SweepError`` naming ``name`` if not.

    A float field takes an int (YAML ``8`` for ``8.0``), a tuple field a list; bool, str,
    whole numbers and ``Literal`` choices must be given as such. Types it does not know
    are passed on for the settings' own validation.
    """
    inner = _optional_inner(hint)
    if value is None and inner is not hint:
        return None
    origin, args = typing.get_origin(inner), typing.get_args(inner)
    ok = True
    if inner is bool:
        ok = isinstance(value, bool)
    elif inner in (float, int):
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
        if ok and inner is int:
            ok = float(value).is_integer()
        if ok:
            value = inner(value)
    elif inner is str:
        ok = isinstance(value, str)
    elif origin is typing.Literal:
        ok = value in args and type(value) in {type(a) for a in args}
    elif origin is tuple or inner is tuple:      # Tuple[...], tuple[...] or a bare tuple
        ok = isinstance(value, (list, tuple))
        if ok and args and args[-1] is Ellipsis:
            value = tuple(coerce(v, args[0], f'{name}[{i}]') for i, v in enumerate(value))
        elif ok and args:
            ok = len(value) == len(args)
            if ok:
                value = tuple(coerce(v, a, f'{name}[{i}]')
                              for i, (v, a) in enumerate(zip(value, args)))
        elif ok:
            value = tuple(value)
    if not ok:
        raise SweepError(f'{name} must be {_describe(hint)}, got {value!r}')
    return value


class _Tree(dict):
    """Settings below one group (``{field: value or _Tree}``)."""


def _tree(settings: Mapping[str, Any]) -> _Tree:
    tree = _Tree()
    for name, value in settings.items():
        parts, hint = resolve(name)
        node = tree
        for part in parts[:-1]:
            node = node.setdefault(part, _Tree())
        node[parts[-1]] = coerce(value, hint, name)
    return tree


def _replaced(obj: Any, tree: _Tree) -> Any:
    changes = {k: _replaced(getattr(obj, k), v) if isinstance(v, _Tree) else v
               for k, v in tree.items()}
    return replace(obj, **changes)


def with_settings(spec: MissionSpec, settings: Mapping[str, Any]) -> MissionSpec:
    """
    Return ``spec`` with every setting (``{'guidance.lookahead_horizontal': 8.0, ...}``) set.

    All at once, with :func:`dataclasses.replace` on each group touched, so settings that
    only make sense together (``run.guidance_rate`` and ``vehicle.physics_rate``) are
    checked together. ``SweepError`` for an unknown name, a wrong type or a combination
    the settings' own validation refuses (its reason in the message).
    """
    tree = _tree(settings)
    try:
        return _replaced(spec, tree)
    except (ValueError, TypeError) as error:
        raise SweepError(str(error)) from None


def base_spec(waypoints: Any, settings: Mapping[str, Any]) -> MissionSpec:
    """Return the :class:`MissionSpec` of ``waypoints`` with ``settings`` on the defaults."""
    tree = _tree(settings)
    groups = {}
    for f in fields(MissionSpec):
        if f.name in tree:
            groups[f.name] = _replaced(f.default_factory(), tree[f.name])
    try:
        return MissionSpec(waypoints, **groups)
    except (ValueError, TypeError) as error:
        raise SweepError(str(error)) from None


def flatten(data: Any, where: str) -> Dict[str, Any]:
    """Return a nested / dotted mapping of settings as ``{dotted name: value}``."""
    if data is None:
        return {}
    if not isinstance(data, Mapping):
        raise SweepError(f'{where} must be a mapping of settings, got {data!r}')
    flat: Dict[str, Any] = {}

    def walk(mapping: Mapping, prefix: str) -> None:
        for key, value in mapping.items():
            if not isinstance(key, str):
                raise SweepError(f'{where}: a setting name must be a string, got {key!r}')
            name = prefix + key
            if isinstance(value, Mapping):
                walk(value, name + '.')
            elif name in flat:
                raise SweepError(f'{where}: {name} is given twice')
            else:
                flat[name] = value

    walk(data, '')
    return flat


def format_value(value: Any) -> str:
    """Return a setting's value as written in tables and labels (YAML-like)."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return f'{value:g}'
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(format_value(v) for v in value) + ']'
    return 'null' if value is None else str(value)


def describe_settings(settings: Mapping[str, Any]) -> str:
    """Return ``name=value, ...``."""
    return ', '.join(f'{k}={format_value(v)}' for k, v in settings.items())


# ---------------------------------------------------------------------------------------
# the grid


@dataclass(frozen=True)
class Grid:
    """Axes of a sweep: setting names and their values (typed), product in this order."""

    names: Tuple[str, ...]
    values: Tuple[Tuple[Any, ...], ...]

    def __len__(self) -> int:
        """Return the number of grid points."""
        return math.prod(len(v) for v in self.values)


@dataclass(frozen=True)
class SweepPoint:
    """One point of the grid: its index, its index on each axis, its settings and spec."""

    index: int
    coords: Tuple[int, ...]
    settings: Dict[str, Any]
    spec: MissionSpec


def parse_grid(data: Any, where: str = 'grid') -> Grid:
    """
    Return the :class:`Grid` of ``{setting: [value, ...]}`` (nested or dotted).

    ``SweepError`` for an empty grid, an axis that is not a non-empty list, an unknown
    setting, a value of the wrong type (naming its index) or a repeated value.
    """
    flat = flatten(data, where)
    if not flat:
        raise SweepError(f'{where} is empty: give at least one setting with a list of '
                         'values, e.g. guidance.lookahead_horizontal: [4.0, 8.0, 16.0]')
    values = []
    for name, given in flat.items():
        _, hint = resolve(name)
        if not isinstance(given, (list, tuple)):
            raise SweepError(f'{where} {name} must be a list of values, got {given!r}')
        if not given:
            raise SweepError(f'{where} {name} has no values')
        typed = tuple(coerce(v, hint, f'{where} {name}[{i}]') for i, v in enumerate(given))
        for i, v in enumerate(typed):
            if v in typed[:i]:
                raise SweepError(f'{where} {name} repeats the value {format_value(v)}')
        values.append(typed)
    return Grid(tuple(flat), tuple(values))


def expand(base: MissionSpec, grid: Grid) -> List[SweepPoint]:
    """Return every point of the product, first axis slowest; ``SweepError`` naming a bad one."""
    points = []
    for index, coords in enumerate(itertools.product(*(range(len(v)) for v in grid.values))):
        settings = {name: grid.values[axis][c]
                    for axis, (name, c) in enumerate(zip(grid.names, coords))}
        try:
            spec = with_settings(base, settings)
        except SweepError as error:
            raise SweepError(f'grid point {describe_settings(settings)}: {error}') from None
        points.append(SweepPoint(index, coords, settings, spec))
    return points
