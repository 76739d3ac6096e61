"""Tests of sweep grids: setting names, typed values, the product of specs, the sweep file."""

from dataclasses import fields, replace
import itertools
import logging
import os
import typing

from hypothesis import given, settings, strategies as st
import pytest

from quatlos_ros.guidance import GuidanceConfig
from quatlos_ros.sim import grid
from quatlos_ros.sim import mission_file
from quatlos_ros.sim import MissionSpec, RunSettings, VehicleSetup
from quatlos_ros.sim import sweep
from quatlos_ros.sim.autopilot import AutopilotGains
from quatlos_ros.sim.grid import SweepError
from quatlos_ros.sim.vehicle import VehicleParameters

SHORT = [[0.0, 0.0, 0.0], [40.0, 0.0, 5.0], [40.0, 30.0, 5.0]]


@pytest.fixture(scope='module')
def base():
    return MissionSpec(SHORT, run=RunSettings(max_duration=80.0))


# ---------------------------------------------------------------------------------------
# names


@pytest.mark.parametrize('prefix, cls', [
    ('guidance.', GuidanceConfig), ('vehicle.', VehicleSetup), ('run.', RunSettings),
    ('vehicle.gains.', AutopilotGains), ('vehicle.params.', VehicleParameters)])
def test_every_field_of_every_settings_group_is_a_setting(prefix, cls):
    names = grid.setting_names()
    groups = {'params', 'gains'} if cls is VehicleSetup else set()
    for f in fields(cls):
        if f.name not in groups:
            assert prefix + f.name in names
            assert grid.resolve(prefix + f.name)[0] == tuple((prefix + f.name).split('.'))


def test_the_waypoints_and_the_groups_themselves_are_not_settings():
    names = grid.setting_names()
    assert 'waypoints' not in names
    assert not {'guidance', 'vehicle', 'run', 'vehicle.gains', 'vehicle.params'} & set(names)


@pytest.mark.parametrize('name, match', [
    ('guidance.lookahead_horizonal', "did you mean 'guidance.lookahead_horizontal'"),
    ('lookahead_horizontal', "did you mean 'guidance.lookahead_horizontal'"),
    ('run.surge', "did you mean 'run.surge_speed'"),
    ('vehicle.current', "did you mean 'vehicle.current_ned'"),
    ('guidance.mode.x', "did you mean 'guidance.mode'"),
    ('vehicle.gains.kp_yw', "did you mean 'vehicle.gains.kp_yaw'"),
    ('colour', 'group one of guidance, vehicle, run'),
    ('waypoints', 'unknown setting'),
    ('', 'unknown setting'),
])
def test_an_unknown_setting_is_refused_naming_the_closest_valid_one(name, match):
    with pytest.raises(SweepError, match=match):
        grid.resolve(name)


def test_a_group_of_settings_is_refused_naming_one_of_its_fields():
    with pytest.raises(SweepError, match='vehicle.gains is a group of settings, not one: '
                                         'name one of its fields, e.g. vehicle.gains.kp_'):
        grid.resolve('vehicle.gains')


# ---------------------------------------------------------------------------------------
# values


@pytest.mark.parametrize('name, value, expected', [
    ('guidance.lookahead_horizontal', 8, 8.0),
    ('guidance.compensate_sideslip', False, False),
    ('guidance.mode', 'horizontal', 'horizontal'),
    ('vehicle.current_ned', [0, 0.2, 0], (0.0, 0.2, 0.0)),
    ('vehicle.initial_state', None, None),
    ('vehicle.initial_state', [0, 0, 0, 0, 0, 1, 0, 0, 0, 0], (0.0,) * 5 + (1.0,) + (0.0,) * 4),
    ('run.max_duration', None, None),
    ('run.max_duration', 100, 100.0),
])
def test_values_take_the_type_of_their_field(name, value, expected):
    coerced = grid.coerce(value, grid.resolve(name)[1], name)
    assert coerced == expected
    assert type(coerced) is type(expected)
    if isinstance(expected, tuple):
        assert all(type(c) is float for c in coerced)


@pytest.mark.parametrize('name, value, match', [
    ('guidance.compensate_sideslip', 'yes', r'must be a bool \(true or false\), got .yes.'),
    ('guidance.compensate_sideslip', 1, 'must be a bool'),
    ('guidance.lookahead_horizontal', 'eight', "must be a number, got 'eight'"),
    ('guidance.lookahead_horizontal', True, 'must be a number, got True'),
    ('guidance.lookahead_horizontal', None, 'must be a number, got None'),
    ('guidance.mode', 3, 'must be a string, got 3'),
    ('vehicle.current_ned', [0, 0.2], 'must be a list of 3 values'),
    ('vehicle.current_ned', 0.2, 'must be a list of 3 values'),
    ('vehicle.current_ned', [0, 'x', 0], r'vehicle.current_ned\[1\] must be a number'),
    ('run.max_duration', 'long', 'must be a number or null'),
])
def test_a_value_of_the_wrong_type_is_refused_naming_the_setting(name, value, match):
    with pytest.raises(SweepError, match=match):
        grid.coerce(value, grid.resolve(name)[1], name)


def test_with_settings_is_dataclasses_replace_on_each_group(base):
    spec = grid.with_settings(base, {'guidance.lookahead_horizontal': 12,
                                     'vehicle.current_ned': [0, 0.3, 0],
                                     'vehicle.gains.kp_yaw': 30,
                                     'run.surge_speed': 1.2})
    expected = replace(
        base, guidance=replace(base.guidance, lookahead_horizontal=12.0),
        vehicle=replace(base.vehicle, current_ned=(0.0, 0.3, 0.0),
                        gains=replace(base.vehicle.gains, kp_yaw=30.0)),
        run=replace(base.run, surge_speed=1.2))
    assert spec == expected
    assert base.guidance.lookahead_horizontal == GuidanceConfig().lookahead_horizontal  # as was


def test_settings_that_only_go_together_are_checked_together():
    with pytest.raises(SweepError, match='whole multiple'):
        grid.base_spec(SHORT, {'run.guidance_rate': 20.0})        # 50 Hz / 20 Hz
    spec = grid.base_spec(SHORT, {'run.guidance_rate': 20, 'vehicle.physics_rate': 100})
    assert (spec.run.guidance_rate, spec.vehicle.physics_rate, spec.substeps) == (20.0,
                                                                                  100.0, 5)


def test_a_value_the_settings_refuse_is_reported_with_their_reason(base):
    with pytest.raises(SweepError, match='lookahead_horizontal must be a finite distance '
                                         '> 0 m; got -4.0'):
        grid.with_settings(base, {'guidance.lookahead_horizontal': -4})
    with pytest.raises(SweepError, match='acceptance'):     # the path check (MATH.md §6)
        grid.with_settings(base, {'guidance.acceptance_radius': 60.0})


def test_nested_and_dotted_settings_flatten_alike():
    nested = grid.flatten({'guidance': {'lookahead_horizontal': 4.0},
                           'vehicle': {'gains': {'kp_yaw': 30.0}}, 'run.surge_speed': 1.0},
                          'base')
    assert nested == {'guidance.lookahead_horizontal': 4.0, 'vehicle.gains.kp_yaw': 30.0,
                      'run.surge_speed': 1.0}
    with pytest.raises(SweepError, match='base: run.surge_speed is given twice'):
        grid.flatten({'run': {'surge_speed': 1.0}, 'run.surge_speed': 2.0}, 'base')
    with pytest.raises(SweepError, match='base must be a mapping of settings'):
        grid.flatten([1, 2], 'base')


# ---------------------------------------------------------------------------------------
# the grid and its product


def test_the_grid_is_the_cartesian_product_first_axis_slowest(base):
    g = grid.parse_grid({'guidance.lookahead_horizontal': [4, 8, 16],
                         'vehicle': {'current_ned': [[0, 0.2, 0], [0, 0.4, 0]]}})
    assert g.names == ('guidance.lookahead_horizontal', 'vehicle.current_ned')
    assert g.values == ((4.0, 8.0, 16.0), ((0.0, 0.2, 0.0), (0.0, 0.4, 0.0)))
    points = grid.expand(base, g)
    assert len(points) == len(g) == 6
    assert [p.coords for p in points] == list(itertools.product(range(3), range(2)))
    assert [p.index for p in points] == list(range(6))
    for p in points:
        d, c = g.values[0][p.coords[0]], g.values[1][p.coords[1]]
        assert p.settings == {'guidance.lookahead_horizontal': d, 'vehicle.current_ned': c}
        assert p.spec == replace(base, guidance=replace(base.guidance, lookahead_horizontal=d),
                                 vehicle=replace(base.vehicle, current_ned=c))


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(1.0, 50.0), min_size=1, max_size=4, unique=True),
       st.lists(st.floats(0.5, 2.5), min_size=1, max_size=3, unique=True),
       st.lists(st.booleans(), min_size=1, max_size=2, unique=True))
def test_every_combination_appears_once_with_its_values(lookaheads, radii, sideslip):
    base = MissionSpec(SHORT)
    g = grid.parse_grid({'guidance.lookahead_horizontal': lookaheads,
                         'guidance.acceptance_radius': radii,
                         'guidance.compensate_sideslip': sideslip})
    points = grid.expand(base, g)
    assert len(points) == len(lookaheads) * len(radii) * len(sideslip)
    seen = {(p.spec.guidance.lookahead_horizontal, p.spec.guidance.acceptance_radius,
             p.spec.guidance.compensate_sideslip) for p in points}
    assert seen == set(itertools.product(lookaheads, radii, sideslip))
    assert all(p.spec.run == base.run and p.spec.vehicle == base.vehicle for p in points)


@pytest.mark.parametrize('data, match', [
    ({}, 'grid is empty: give at least one setting with a list of values'),
    (None, 'grid is empty'),
    ({'guidance': {}}, 'grid is empty'),
    ({'guidance.lookahead_horizontal': []}, 'grid guidance.lookahead_horizontal has no values'),
    ({'guidance.lookahead_horizontal': 8.0}, 'must be a list of values, got 8.0'),
    ({'guidance.lookahead_horizontal': [4, 8, 4.0]}, 'repeats the value 4'),
    ({'guidance.lookahed_horizontal': [4, 8]}, "did you mean 'guidance.lookahead_horizontal'"),
    ({'guidance.compensate_sideslip': [True, 'no']},
     r'grid guidance.compensate_sideslip\[1\] must be a bool'),
    ({'vehicle.current_ned': [[0, 0.2, 0], [0, 0.4]]},
     r'grid vehicle.current_ned\[1\] must be a list of 3 values'),
    ('lookahead', 'grid must be a mapping of settings'),
])
def test_an_invalid_grid_is_refused_with_the_reason(data, match):
    with pytest.raises(SweepError, match=match):
        grid.parse_grid(data)


def test_an_invalid_grid_point_is_named_with_its_settings(base):
    g = grid.parse_grid({'run.guidance_rate': [10, 20], 'vehicle.physics_rate': [50, 100]})
    with pytest.raises(SweepError, match=r'grid point run.guidance_rate=20, '
                                         r'vehicle.physics_rate=50: .*whole multiple'):
        grid.expand(base, g)


@pytest.mark.parametrize('value, text', [
    (8.0, '8'), (0.25, '0.25'), (True, 'true'), (None, 'null'), ('los', 'los'),
    ((0.0, 0.2, 0.0), '[0, 0.2, 0]'), (3, '3')])
def test_values_are_written_as_in_yaml(value, text):
    assert grid.format_value(value) == text


# ---------------------------------------------------------------------------------------
# the sweep file (as parsed YAML) and the executor options


INLINE = {'waypoints': SHORT, 'max_sim_time': 90.0, 'name': 'short'}


def test_a_sweep_mapping_gives_the_mission_base_grid_and_axes():
    s = sweep.sweep_from_mapping({'sweep': {
        'mission': INLINE, 'base': {'run': {'surge_speed': 1.2}},
        'grid': {'guidance.lookahead_horizontal': [4, 8],
                 'guidance.acceptance_radius': [2, 3],
                 'run.surge_speed': [1.0, 1.5]},
        'axes': ['run.surge_speed', 'guidance.lookahead_horizontal']}}, 'lookahead.yaml')
    assert s.name == 'lookahead'
    assert s.mission['name'] == 'short'
    assert s.axes == ('run.surge_speed', 'guidance.lookahead_horizontal')
    spec = s.base_spec()
    assert (spec.run.surge_speed, spec.run.max_duration) == (1.2, 90.0)
    points = s.points()
    assert len(points) == 8
    assert {p.spec.run.surge_speed for p in points} == {1.0, 1.5}   # the grid wins


def test_the_base_can_override_the_missions_time_budget_and_axes_default_to_the_first_two():
    s = sweep.sweep_from_mapping({'mission': INLINE, 'base': {'run.max_duration': 40},
                                  'grid': {'guidance.mode': ['coupled', 'horizontal'],
                                           'run.surge_speed': [1.0], 'guidance.min_speed':
                                           [0.1]}})
    assert s.base_spec().run.max_duration == 40.0
    assert s.axes == ('guidance.mode', 'run.surge_speed')


@pytest.mark.parametrize('data, match', [
    ({'mission': INLINE, 'gird': {}}, "unknown key 'gird'; did you mean 'grid'"),
    ({'grid': {'run.surge_speed': [1.0]}}, 'no mission'),
    ({'mission': INLINE}, 'no grid'),
    ({'mission': {'name': 'x'}, 'grid': {'run.surge_speed': [1.0]}},
     "missing key 'mission.waypoints'"),
    ({'mission': {'waypoints': [[0, 0, 0]]}, 'grid': {'run.surge_speed': [1.0]}},
     'at least two'),
    ({'mission': 3, 'grid': {'run.surge_speed': [1.0]}}, 'a mission file name or a mapping'),
    ({'mission': 'no_such_mission.yaml', 'grid': {'run.surge_speed': [1.0]}},
     "mission file 'no_such_mission.yaml' not found"),
    ({'mission': INLINE, 'grid': {'run.surge_speed': [1.0]}, 'axes': ['run.guidance_rate']},
     "axes: 'run.guidance_rate' is not a grid setting"),
    ({'mission': INLINE, 'grid': {'run.surge_speed': [1.0]}, 'axes': 'run.surge_speed'},
     'axes must be a list of one or two grid settings'),
    ({'mission': INLINE, 'grid': {'run.surge_speed': [1.0]},
      'base': {'guidance.lookahead': 4.0}}, "did you mean 'guidance.lookahead_"),
    ({'mission': INLINE, 'grid': {'run.surge_speed': [1.0]},
      'base': {'run.stop_on_complete': 'yes'}}, 'base run.stop_on_complete must be a bool'),
    ({'mission': INLINE, 'grid': {'run.surge_speed': [1.0]}, 'name': '../up'},
     r'name must be a file name \(letters, digits, _ . -\), got .\.\./up.'),
    ({'mission': INLINE, 'grid': {'run.surge_speed': [1.0]}, 'name': 7}, 'name must be'),
    ([1, 2], 'a sweep must be a mapping'),
])
def test_an_invalid_sweep_is_refused_naming_the_file_and_the_reason(data, match):
    with pytest.raises(SweepError, match=match) as error:
        sweep.sweep_from_mapping(data, 'bad.yaml')
    assert 'bad.yaml' in str(error.value)


@pytest.mark.parametrize('kind, workers, scheduler, match', [
    ('cluster', None, None, 'executor must be one of serial, processes, dask'),
    ('serial', 2, None, 'workers apply to the processes executor'),
    ('processes', 0, None, 'workers must be a whole number >= 1'),
    ('processes', None, 'tcp://127.0.0.1:8786', 'a scheduler address needs the dask'),
    ('dask', 2, 'tcp://127.0.0.1:8786', 'workers apply to the processes executor and to '
                                        'a local Dask cluster only'),
])
def test_inconsistent_executor_options_are_refused(kind, workers, scheduler, match):
    with pytest.raises(SweepError, match=match):
        sweep.check_executor(kind, workers, scheduler)


def test_the_local_dask_cluster_listens_on_loopback_without_a_dashboard():
    options = sweep.local_cluster_options(3)
    assert options['host'] == '127.0.0.1'
    assert options['dashboard_address'] is None and options['worker_dashboard_address'] is None
    assert options['scheduler_kwargs'] == {'dashboard_address': '127.0.0.1:0'}
    assert options['death_timeout'] == sweep.DASK_TIMEOUT
    assert (options['n_workers'], options['threads_per_worker'], options['processes']) == (
        3, 1, True)


# ---------------------------------------------------------------------------------------
# every kind of field coerce knows (the settings have no int or Literal field yet: the
# hints are given directly, as a new field would declare them)


@pytest.mark.parametrize('value, hint, expected', [
    (3, int, 3), (3.0, int, 3), (-2, int, -2),
    ('los', typing.Literal['los', 'ilos'], 'los'),
    (2, typing.Literal[1, 2], 2),
    ([1], typing.Tuple[float], (1.0,)),
    ([1, 2, 3], typing.Tuple[float, ...], (1.0, 2.0, 3.0)),
    ([], typing.Tuple[float, ...], ()),
    ([1, 'a'], typing.Tuple, (1, 'a')),
    ([1, 'a'], tuple, (1, 'a')),                # a bare tuple: a list becomes a tuple
    ((4, 5), tuple[float, ...], (4.0, 5.0)),
    (3j, complex, 3j),                          # a type coerce does not know: passed on
    ('anything', 'ForwardReference', 'anything'),
])
def test_every_kind_of_field_takes_its_values(value, hint, expected):
    coerced = grid.coerce(value, hint, 'x')
    assert coerced == expected
    assert type(coerced) is type(expected)
    if isinstance(expected, tuple):
        assert [type(c) for c in coerced] == [type(c) for c in expected]


@pytest.mark.parametrize('value, hint, message', [
    (3.5, int, 'x must be a whole number, got 3.5'),
    (True, int, 'x must be a whole number, got True'),
    ('3', int, "x must be a whole number, got '3'"),
    (None, typing.Optional[int], None),
    (2.5, typing.Optional[int], 'x must be a whole number or null, got 2.5'),
    ('lost', typing.Literal['los', 'ilos'], "x must be one of 'los', 'ilos', got 'lost'"),
    (True, typing.Literal[1, 2], 'x must be one of 1, 2, got True'),
    (1.0, typing.Literal[1, 2], 'x must be one of 1, 2, got 1.0'),
    ('2', typing.Literal[1, 2], "x must be one of 1, 2, got '2'"),
    ([1, 2], typing.Tuple[float], 'x must be a list of 1 values, got [1, 2]'),
    (1.0, typing.Tuple[float, ...], 'x must be a list, got 1.0'),
    ([1.0, 'a'], typing.Tuple[float, ...], "x[1] must be a number, got 'a'"),
    ('ab', typing.Tuple, "x must be a list, got 'ab'"),
    (5, typing.Optional[typing.Tuple[float, ...]], 'x must be a list or null, got 5'),
])
def test_a_value_of_the_wrong_kind_is_refused_with_what_the_field_takes(value, hint, message):
    if message is None:
        assert grid.coerce(value, hint, 'x') is None
        return
    with pytest.raises(SweepError) as error:
        grid.coerce(value, hint, 'x')
    assert str(error.value) == message


@pytest.mark.parametrize('hint, text', [
    (bool, 'a bool (true or false)'), (float, 'a number'), (int, 'a whole number'),
    (str, 'a string'), (typing.Optional[float], 'a number or null'),
    (typing.Literal['a', 'b'], "one of 'a', 'b'"),
    (typing.Tuple[float, float], 'a list of 2 values'),
    (typing.Tuple[float], 'a list of 1 values'),
    (typing.Tuple[float, ...], 'a list'), (typing.Tuple, 'a list'),
    (typing.Optional[typing.Tuple[float, ...]], 'a list or null'),
    (complex, 'complex'), ('ForwardReference', 'ForwardReference'),
])
def test_what_a_field_takes_is_described_in_words(hint, text):
    assert grid._describe(hint) == text


def test_the_element_of_a_list_setting_is_named_by_its_index():
    with pytest.raises(SweepError) as error:
        grid.coerce([0, 0, 0, 0, 0, 1, 0, 'x', 0, 0], grid.resolve('vehicle.initial_state')[1],
                    'vehicle.initial_state')
    assert str(error.value) == "vehicle.initial_state[7] must be a number, got 'x'"


def test_a_bad_setting_of_a_spec_is_named_in_the_message(base):
    for build in (lambda s: grid.base_spec(SHORT, s), lambda s: grid.with_settings(base, s)):
        with pytest.raises(SweepError) as error:
            build({'run.surge_speed': 'fast'})
        assert str(error.value) == "run.surge_speed must be a number, got 'fast'"


@pytest.mark.parametrize('name, message', [
    ('speed', "unknown setting 'speed'; a setting is <group>.<field> with group one of "
              'guidance, vehicle, run'),
    ('autopilot.kp_yw', "unknown setting 'autopilot.kp_yw'; did you mean "
                        "'vehicle.gains.kp_yaw'?"),
    ('foo.bar.kp_yw', "unknown setting 'foo.bar.kp_yw'; did you mean 'vehicle.gains.kp_yaw'?"),
    ('guidance.lookahead_horizonal', "unknown setting 'guidance.lookahead_horizonal'; did you "
                                     "mean 'guidance.lookahead_horizontal'?"),
])
def test_an_unknown_setting_is_matched_by_its_whole_name_then_by_its_last_part(name, message):
    with pytest.raises(SweepError) as error:
        grid.resolve(name)
    assert str(error.value) == message


@pytest.mark.parametrize('name', [3, None, ('guidance', 'mode')])
def test_a_setting_name_that_is_not_a_string_is_refused_with_an_example(name):
    with pytest.raises(SweepError) as error:
        grid.resolve(name)
    assert str(error.value) == ('a setting name must be a string such as '
                                f'guidance.lookahead_horizontal, got {name!r}')


def test_a_setting_name_in_a_mapping_must_be_a_string():
    with pytest.raises(SweepError) as error:
        grid.flatten({'guidance': {1: 4.0}}, 'base')
    assert str(error.value) == 'base: a setting name must be a string, got 1'


# ---------------------------------------------------------------------------------------
# the sweep file's errors, word for word


GRID = {'run.surge_speed': [1.0]}


@pytest.mark.parametrize('data, message', [
    ([1, 2], 'a sweep must be a mapping with mission and grid'),
    ({'mission': INLINE, 'grid': GRID, 'zzz': 1},
     "unknown key 'zzz' (a sweep has name, mission, base, grid, axes)"),
    ({'mission': INLINE, 'grid': GRID, 'axis': 1},
     "unknown key 'axis'; did you mean 'axes'? (a sweep has name, mission, base, grid, axes)"),
    ({'mission': 3, 'grid': GRID},
     'mission must be a mission file name or a mapping with waypoints, got 3'),
    ({'mission': {'waypoints': [[0, 0, 0]]}, 'grid': GRID},
     "mission: 'mission.waypoints' needs at least two [x, y, z] points; got 1"),
    ({'mission': INLINE, 'grid': GRID, 'base': [1]},
     'base must be a mapping of settings, got [1]'),
    ({'mission': INLINE, 'grid': GRID, 'base': {'run': {'surge_speed': 1}, 'run.surge_speed': 2}},
     'base: run.surge_speed is given twice'),
    ({'mission': INLINE, 'grid': GRID, 'name': '..'},
     "name must be a file name (letters, digits, _ . -), got '..'"),
    ({'mission': INLINE, 'grid': GRID, 'name': '.'},
     "name must be a file name (letters, digits, _ . -), got '.'"),
])
def test_an_invalid_sweep_is_refused_in_these_words(data, message):
    with pytest.raises(SweepError) as error:
        sweep.sweep_from_mapping(data, 'bad.yaml')
    assert str(error.value) == f'bad.yaml: {message}'


@pytest.mark.parametrize('name', ['X', 'sweep-1.v2', '_'])
def test_a_sweep_name_may_be_any_file_name(name):
    s = sweep.sweep_from_mapping({'mission': INLINE, 'grid': GRID, 'name': name}, 'x.yaml')
    assert s.name == name


def test_an_inline_mission_is_named_mission_and_a_sweep_without_a_file_is_named_sweep():
    s = sweep.sweep_from_mapping({'mission': {'waypoints': SHORT}, 'grid': GRID})
    assert (s.name, s.mission['name']) == ('sweep', 'mission')
    assert s.mission['max_sim_time'] == 1800.0
    with pytest.raises(SweepError) as error:
        sweep.sweep_from_mapping({'grid': GRID})
    assert str(error.value) == 'sweep: no mission'


def test_a_mission_file_is_looked_for_in_the_folder_given_then_in_the_package(
        tmp_path, monkeypatch):
    pytest.importorskip('yaml')
    (tmp_path / 'mission_here.yaml').write_text('waypoints: [[0, 0, 0], [9, 0, 0]]\n')
    monkeypatch.chdir(tmp_path)
    s = sweep.sweep_from_mapping({'mission': 'mission_here.yaml', 'grid': GRID})   # folder '.'
    assert s.mission['file'] == str(tmp_path / 'mission_here.yaml')
    elsewhere = tmp_path / 'elsewhere'
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    s = sweep.sweep_from_mapping({'mission': 'mission_here.yaml', 'grid': GRID}, 'x.yaml',
                                 str(tmp_path))
    assert s.mission['name'] == 'mission_here'
    s = sweep.sweep_from_mapping({'mission': 'mission_square.yaml', 'grid': GRID}, 'x.yaml',
                                 str(tmp_path))
    assert os.path.basename(s.mission['file']) == 'mission_square.yaml'
    with pytest.raises(SweepError) as error:
        sweep.sweep_from_mapping({'mission': 'mission_none.yaml', 'grid': GRID}, 'x.yaml',
                                 str(tmp_path))
    assert str(error.value) == (
        "x.yaml: mission file 'mission_none.yaml' not found (looked for "
        f"{tmp_path / 'mission_none.yaml'}, "
        f"{mission_file.package_config_file('mission_none.yaml')})")


def test_an_absolute_mission_path_is_the_only_place_looked_for(tmp_path):
    path = str(tmp_path / 'mission_none.yaml')
    with pytest.raises(SweepError) as error:
        sweep.sweep_from_mapping({'mission': path, 'grid': GRID}, 'x.yaml', str(tmp_path))
    assert str(error.value) == f"x.yaml: mission file '{path}' not found (looked for {path})"


def test_a_malformed_mission_file_is_refused_with_its_own_reason(tmp_path):
    pytest.importorskip('yaml')
    (tmp_path / 'mission_bad.yaml').write_text('waypoints: [[0, 0, 0]]\n')
    with pytest.raises(SweepError) as error:
        sweep.sweep_from_mapping({'mission': 'mission_bad.yaml', 'grid': GRID}, 'x.yaml',
                                 str(tmp_path))
    assert str(error.value) == (f"x.yaml: {tmp_path / 'mission_bad.yaml'}: 'mission.waypoints' "
                                'needs at least two [x, y, z] points; got 1')


THREE = grid.Grid(('a', 'b', 'c'), ((1.0,), (2.0,), (3.0,)))


@pytest.mark.parametrize('axes, message', [
    (['a', 'b', 'c'], "axes must be a list of one or two grid settings, got ['a', 'b', 'c']"),
    ([], 'axes must be a list of one or two grid settings, got []'),
    ('ab', "axes must be a list of one or two grid settings, got 'ab'"),
    (5, 'axes must be a list of one or two grid settings, got 5'),
    (['a', 'a'], "axes must be two different settings, got ['a', 'a']"),
    (('b', 'b'), "axes must be two different settings, got ['b', 'b']"),
    (['a', 'd'], "axes: 'd' is not a grid setting (the grid has a, b, c)"),
])
def test_heat_map_axes_are_one_or_two_different_grid_settings(axes, message):
    with pytest.raises(SweepError) as error:
        sweep.choose_axes(THREE, axes)
    assert str(error.value) == message


def test_heat_map_axes_are_taken_as_given_or_the_first_two():
    assert sweep.choose_axes(THREE, ['c']) == ('c',)
    assert sweep.choose_axes(THREE, ('c', 'a')) == ('c', 'a')
    assert sweep.choose_axes(THREE, None) == ('a', 'b')


@pytest.mark.parametrize('kind, workers, scheduler', [
    ('serial', None, None), ('processes', None, None), ('processes', 1, None),
    ('dask', None, None), ('dask', 1, None), ('dask', None, 'tcp://127.0.0.1:8786')])
def test_consistent_executor_options_are_taken(kind, workers, scheduler):
    assert sweep.check_executor(kind, workers, scheduler) is None


@pytest.mark.parametrize('workers', [True, 2.5, '2', -1])
def test_workers_must_be_a_whole_number_of_at_least_one(workers):
    with pytest.raises(SweepError) as error:
        sweep.check_executor('processes', workers)
    assert str(error.value) == f'workers must be a whole number >= 1, got {workers!r}'


def test_a_scheduler_without_the_dask_executor_is_refused_in_these_words():
    with pytest.raises(SweepError) as error:
        sweep.check_executor('processes', None, 'tcp://127.0.0.1:8786')
    assert str(error.value) == 'a scheduler address needs the dask executor'


@pytest.mark.parametrize('cpus, workers', [(6, 6), (None, 1)])
def test_the_local_dask_cluster_has_one_worker_per_cpu_by_default(monkeypatch, cpus, workers):
    monkeypatch.setattr(sweep.os, 'cpu_count', lambda: cpus)
    options = sweep.local_cluster_options()
    assert options['n_workers'] == workers
    assert options['silence_logs'] == logging.ERROR
