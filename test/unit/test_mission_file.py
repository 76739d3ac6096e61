"""
Mission files (``quatlos_ros.sim.mission_file``): the format, its errors, finding by name.

ROS-free and YAML-free: :func:`parse_mission` is given the data ``yaml.safe_load`` would
return. Every malformed mission is refused with a message naming the key and the value.
"""

import math
import os

import numpy as np
import paths
import pytest
from quatlos_ros.sim import mission_file
from quatlos_ros.sim.mission_file import find_mission, MissionFileError, parse_mission

GOOD = {'mission': {'name': 'box', 'frame_id': 'odom', 'max_sim_time': 120.0,
                    'waypoints': [[0.0, 0.0, 2.0], [10, 0, 2], [10.0, 5.0, -1.5]]}}


def test_a_good_mission_is_read_with_its_values():
    m = parse_mission(GOOD, 'box.yaml')
    assert (m['name'], m['frame_id'], m['max_sim_time']) == ('box', 'odom', 120.0)
    assert m['waypoints'].dtype == float and m['waypoints'].shape == (3, 3)
    assert np.array_equal(m['waypoints'][1], [10.0, 0.0, 2.0])
    assert m['warnings'] == []


def test_optional_keys_default_and_the_mission_level_may_be_left_out():
    m = parse_mission({'waypoints': [[0, 0, 0], [1, 0, 0]]}, 'config/mission_line.yaml')
    assert (m['name'], m['frame_id'], m['max_sim_time']) == ('mission_line', 'world_ned',
                                                             1800.0)


@pytest.mark.parametrize('data, needle', [
    ([1, 2], "expected a mapping with the key 'mission'; got list [1, 2]"),
    ({'mission': 'square'}, "'mission' must be a mapping"),
    ({'mission': {'waypoint': [[0, 0, 0], [1, 1, 1]]}},
     "missing key 'mission.waypoints'"),
    ({'mission': {'waypoints': 'north'}},
     "'mission.waypoints' must be a list of [x, y, z] points; got 'north'"),
    ({'mission': {'waypoints': [[0, 0, 0], [1, 1]]}},
     'mission.waypoints[1] must be [x, y, z] (3 numbers); got [1, 1]'),
    ({'mission': {'waypoints': [[0, 0, 0], 5]}},
     'mission.waypoints[1] must be [x, y, z] (3 numbers); got 5'),
    ({'mission': {'waypoints': [[0, 0, 0], [1, 'a', 1]]}},
     "mission.waypoints[1][1] must be a number; got 'a'"),
    ({'mission': {'waypoints': [[0, 0, True], [1, 1, 1]]}},
     'mission.waypoints[0][2] must be a number; got True'),
    ({'mission': {'waypoints': [[0, 0, 0], [1, math.nan, 1]]}},
     'mission.waypoints[1][1] must be finite; got nan'),
    ({'mission': {'waypoints': [[0, 0, 0]]}},
     "'mission.waypoints' needs at least two [x, y, z] points; got 1"),
    ({'mission': {'waypoints': [[0, 0, 0], [1, 1, 1]], 'frame_id': 7}},
     "'mission.frame_id' must be a string; got 7"),
    ({'mission': {'waypoints': [[0, 0, 0], [1, 1, 1]], 'name': ['a']}},
     "'mission.name' must be a string; got ['a']"),
    ({'mission': {'waypoints': [[0, 0, 0], [1, 1, 1]], 'max_sim_time': -5.0}},
     "'mission.max_sim_time' must be a number of seconds > 0; got -5.0"),
    ({'mission': {'waypoints': [[0, 0, 0], [1, 1, 1]], 'max_sim_time': '10 min'}},
     "'mission.max_sim_time' must be a number of seconds > 0; got '10 min'"),
])
def test_a_malformed_mission_names_the_file_the_key_and_the_value(data, needle):
    with pytest.raises(MissionFileError) as error:
        parse_mission(data, 'bad.yaml')
    assert str(error.value).startswith('bad.yaml: ')
    assert needle in str(error.value)


def test_a_missing_waypoints_key_points_at_the_misspelt_one():
    with pytest.raises(MissionFileError, match="did you mean 'mission.waypoints'"):
        parse_mission({'mission': {'waypoint': [[0, 0, 0], [1, 1, 1]]}}, 'bad.yaml')


def test_an_unknown_key_is_a_warning_with_the_closest_known_key():
    data = {'mission': dict(GOOD['mission'], max_sim_tme=5.0)}
    m = parse_mission(data, 'box.yaml')
    assert m['warnings'] == ["box.yaml: unknown key 'mission.max_sim_tme' ignored; did you "
                             "mean 'mission.max_sim_time'?"]
    assert m['max_sim_time'] == 120.0


@pytest.mark.parametrize('name', ['mission_square', 'square', 'mission_square.yaml'])
def test_a_package_mission_is_found_by_its_name(name):
    path = find_mission(name)
    assert os.path.basename(path) == 'mission_square.yaml'
    with open(path, encoding='utf-8') as found, \
            open(os.path.join(paths.REPO, 'config', 'mission_square.yaml'),
                 encoding='utf-8') as source:
        assert found.read() == source.read()


def test_an_existing_path_is_taken_as_it_is(tmp_path):
    path = tmp_path / 'square'
    path.write_text('mission: {}\n')
    assert find_mission(str(path)) == str(path)


def test_an_unknown_name_lists_the_package_missions():
    with pytest.raises(MissionFileError) as error:
        find_mission('mission_squar')
    text = str(error.value)
    assert text.startswith('mission_squar: no such mission file')
    for known in ('mission_default', 'mission_dive', 'mission_square'):
        assert known in text


def test_the_source_tree_config_is_one_of_the_places_searched():
    assert os.path.join(paths.REPO, 'config') in [
        os.path.normpath(f) for f in mission_file.config_folders()]


def test_whole_number_waypoints_are_read_as_floats():
    m = parse_mission({'waypoints': [[0, 0, 0], [10, 0, 2]]}, 'ints.yaml')
    assert m['waypoints'].dtype == float
    assert m['waypoints'].tolist() == [[0.0, 0.0, 0.0], [10.0, 0.0, 2.0]]


@pytest.mark.parametrize('seconds, ok', [(0, False), (0.0, False), (0.5, True), (1, True)])
def test_the_time_budget_must_be_above_zero_seconds(seconds, ok):
    data = {'waypoints': [[0, 0, 0], [1, 0, 0]], 'max_sim_time': seconds}
    if ok:
        assert parse_mission(data, 'm.yaml')['max_sim_time'] == float(seconds)
    else:
        with pytest.raises(MissionFileError, match="'mission.max_sim_time' must be a number of "
                                                   f'seconds > 0; got {seconds!r}'):
            parse_mission(data, 'm.yaml')


def test_a_mission_that_is_not_a_mapping_lists_the_keys_it_may_have():
    with pytest.raises(MissionFileError) as error:
        parse_mission({'mission': 'square'}, 'bad.yaml')
    assert str(error.value) == ("bad.yaml: 'mission' must be a mapping of name, frame_id, "
                                "max_sim_time, waypoints; got 'square'")


@pytest.mark.parametrize('data', [list(range(200)), {'mission': list(range(200))}])
def test_a_huge_malformed_value_is_cut_to_300_characters(data):
    with pytest.raises(MissionFileError) as error:
        parse_mission(data, 'bad.yaml')
    assert len(str(error.value)) == 300
    assert str(error.value).startswith('bad.yaml: ')


def test_an_unknown_key_with_no_close_match_is_a_warning_without_a_guess():
    m = parse_mission({'waypoints': [[0, 0, 0], [1, 0, 0]], 'colour': 'red'}, 'm.yaml')
    assert m['warnings'] == ["m.yaml: unknown key 'mission.colour' ignored"]


def test_missing_waypoints_are_reported_with_every_unknown_key_and_without_one():
    with pytest.raises(MissionFileError) as error:
        parse_mission({'waypoint': [], 'colour': 'red'}, 'm.yaml')
    assert str(error.value) == (
        "m.yaml: missing key 'mission.waypoints' (a list of at least two [x, y, z]) "
        "(unknown key 'mission.waypoint' ignored; did you mean 'mission.waypoints'?; "
        "unknown key 'mission.colour' ignored)")
    with pytest.raises(MissionFileError) as error:
        parse_mission({'name': 'empty'}, 'm.yaml')
    assert str(error.value) == ("m.yaml: missing key 'mission.waypoints' (a list of at least "
                                'two [x, y, z])')


# ---------------------------------------------------------------------------------------
# reading files (PyYAML)


def test_a_mission_file_is_read_with_its_absolute_path(tmp_path, monkeypatch):
    pytest.importorskip('yaml')
    path = tmp_path / 'mission_box.yaml'
    path.write_text('# a box\nmission:\n  name: box\n  waypoints:\n    - [0, 0, 2]\n'
                    '    - [10.0, 0.0, 2.0]\n', encoding='utf-8')
    monkeypatch.chdir(tmp_path)
    m = mission_file.load_mission('mission_box.yaml')
    assert m['file'] == str(path)
    assert (m['name'], m['frame_id'], m['max_sim_time']) == ('box', 'world_ned', 1800.0)
    assert m['waypoints'].tolist() == [[0.0, 0.0, 2.0], [10.0, 0.0, 2.0]]
    assert m['warnings'] == []


def test_a_mission_file_names_itself_in_its_errors_and_by_default(tmp_path):
    pytest.importorskip('yaml')
    path = tmp_path / 'mission_short.yaml'
    path.write_text('waypoints: [[0, 0, 0], [5, 0, 0]]\nspeed: 3\n', encoding='utf-8')
    m = mission_file.load_mission(str(path))
    assert m['name'] == 'mission_short'
    assert m['warnings'] == [f"{path}: unknown key 'mission.speed' ignored"]
    path.write_text('waypoints: [[0, 0, 0]]\n', encoding='utf-8')
    with pytest.raises(MissionFileError) as error:
        mission_file.load_mission(str(path))
    assert str(error.value) == (f"{path}: 'mission.waypoints' needs at least two [x, y, z] "
                                'points; got 1')


def test_a_mission_file_in_utf_8_is_read_as_such(tmp_path):
    pytest.importorskip('yaml')
    path = tmp_path / 'm.yaml'
    path.write_bytes('name: Überfahrt\nwaypoints: [[0, 0, 0], [5, 0, 0]]\n'.encode('utf-8'))
    assert mission_file.load_mission(str(path))['name'] == 'Überfahrt'


def test_a_missing_mission_file_is_refused_with_the_reason(tmp_path):
    pytest.importorskip('yaml')
    path = tmp_path / 'none.yaml'
    with pytest.raises(MissionFileError) as error:
        mission_file.load_mission(str(path))
    assert str(error.value) == f'{path}: cannot read the mission file: No such file or directory'


def test_a_file_that_is_not_yaml_is_refused_naming_the_file(tmp_path):
    pytest.importorskip('yaml')
    path = tmp_path / 'broken.yaml'
    path.write_text('mission: [unclosed\n', encoding='utf-8')
    with pytest.raises(MissionFileError) as error:
        mission_file.load_yaml(str(path))
    assert str(error.value).startswith(f'{path}: not valid YAML: ')
    assert 'line 2' in str(error.value)                 # the parser's own words follow
    path.write_text('a: [1, 2]\n', encoding='utf-8')
    assert mission_file.load_yaml(str(path)) == {'a': [1, 2]}


# ---------------------------------------------------------------------------------------
# where the package's missions are looked for


def _share(prefix):
    return os.path.join(str(prefix), 'share', 'quatlos_ros', 'config')


def test_the_config_folders_are_the_ament_prefixes_then_this_interpreters_then_the_source(
        tmp_path, monkeypatch):
    a, b = tmp_path / 'a', tmp_path / 'b'
    monkeypatch.setenv('AMENT_PREFIX_PATH', f'{a}{os.pathsep}{os.pathsep}{b}{os.pathsep}')
    monkeypatch.setattr(mission_file, '__file__', '/src/repo/quatlos_ros/sim/mission_file.py')
    assert mission_file.config_folders() == [
        _share(a), _share(b), os.path.normpath(_share(mission_file.sys.prefix)),
        '/src/repo/config']


def test_without_ament_this_interpreters_share_is_searched_first(monkeypatch):
    monkeypatch.delenv('AMENT_PREFIX_PATH', raising=False)
    monkeypatch.setattr(mission_file, '__file__', '/src/repo/quatlos_ros/sim/mission_file.py')
    assert mission_file.config_folders() == [
        os.path.normpath(_share(mission_file.sys.prefix)), '/src/repo/config']


@pytest.mark.parametrize('packages', ['site-packages', 'dist-packages'])
def test_an_installed_package_also_searches_the_prefix_it_is_installed_in(monkeypatch,
                                                                          packages):
    monkeypatch.setenv('AMENT_PREFIX_PATH', '/ament')
    monkeypatch.setattr(mission_file, '__file__',
                        f'/opt/env/lib/python3.11/{packages}/quatlos_ros/sim/mission_file.py')
    assert mission_file.config_folders() == [
        _share('/ament'), os.path.normpath(_share(mission_file.sys.prefix)), _share('/opt/env'),
        f'/opt/env/lib/python3.11/{packages}/config']


def test_a_package_config_file_is_the_first_found_else_the_source_trees(
        tmp_path, monkeypatch):
    a, b = tmp_path / 'a', tmp_path / 'b'
    for prefix in (a, b):
        os.makedirs(_share(prefix))
    (tmp_path / 'b' / 'share' / 'quatlos_ros' / 'config' / 'mission_x.yaml').write_text('')
    monkeypatch.setenv('AMENT_PREFIX_PATH', f'{a}{os.pathsep}{b}')
    monkeypatch.chdir(_share(b))            # a bare file name would be found here: it is not
    assert mission_file.package_config_file('mission_x.yaml') == os.path.join(
        _share(b), 'mission_x.yaml')
    folders = mission_file.config_folders()
    assert len(folders) > 2
    assert mission_file.package_config_file('mission_y.yaml') == os.path.join(
        folders[-1], 'mission_y.yaml')


@pytest.mark.parametrize('name, names', [
    ('mission_square', ['mission_square.yaml']),
    ('mission_square.yaml', ['mission_square.yaml']),
    ('square', ['square.yaml', 'mission_square.yaml']),
    ('square.yaml', ['square.yaml', 'mission_square.yaml']),
])
def test_a_mission_name_is_tried_as_it_is_then_with_the_mission_prefix(name, names):
    assert list(mission_file._candidates(name)) == names


def test_an_unknown_name_lists_only_the_mission_files_comma_separated(tmp_path, monkeypatch):
    config = _share(tmp_path)
    os.makedirs(config)
    for name in ('mission_b.yaml', 'mission_a.yaml', 'sweep_c.yaml', 'mission_d.txt'):
        open(os.path.join(config, name), 'w').close()
    monkeypatch.setattr(mission_file, 'config_folders', lambda: [config])
    with pytest.raises(MissionFileError) as error:
        find_mission('mission_e')
    assert str(error.value) == ('mission_e: no such mission file, nor a mission of the package '
                                '(known: mission_a, mission_b)')
    monkeypatch.setattr(mission_file, 'config_folders', lambda: [str(tmp_path / 'none')])
    with pytest.raises(MissionFileError) as error:
        find_mission('mission_e')
    assert str(error.value).endswith('(known: none)')
