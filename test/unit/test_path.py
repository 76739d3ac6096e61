"""
Tests of the waypoint path manager (quatlos_ros.guidance.path, MATH.md §6).

Oracles are independent: brute-force point-to-segment distances, straight-line arc
lengths, and the switching geometry written out by hand for simple paths.
"""

import math
import warnings

from hypothesis import assume, given, settings, strategies as st
import numpy as np
import pytest

from quatlos_ros.guidance import path as path_module
from quatlos_ros.guidance.path import PathManager, PathProgress, PathRejected, PathState
from quatlos_ros.guidance.path import validate_waypoints

L_PATH = [[0.0, 0.0, 5.0], [20.0, 0.0, 5.0], [20.0, 20.0, 5.0]]

# Lawnmower at 10 m depth: a 10 m approach heading east, then legs of 50 m north/south
# joined by 10 m steps east. Segment 3 is the southbound leg (50, 10) -> (0, 10).
LAWNMOWER = [[0.0, -10.0, 10.0], [0.0, 0.0, 10.0], [50.0, 0.0, 10.0], [50.0, 10.0, 10.0],
             [0.0, 10.0, 10.0], [0.0, 20.0, 10.0], [50.0, 20.0, 10.0], [50.0, 30.0, 10.0]]


def _manager(waypoints=L_PATH, radius=2.0, **kwargs) -> PathManager:
    manager = PathManager(radius, **kwargs)
    manager.set_path(waypoints)
    return manager


# ---------------------------------------------------------------------------------------
# switching rules


def test_no_switch_before_the_sphere_of_acceptance():
    manager = _manager()
    progress = manager.update((17.9, 0.0, 5.0))  # 2.1 m from p_1, R = 2 m
    assert progress.segment == 0
    assert not progress.switched
    assert progress.state is PathState.FOLLOWING


def test_switch_on_entering_the_sphere_of_acceptance():
    manager = _manager()
    manager.update((17.0, 0.0, 5.0))
    progress = manager.update((19.0, 0.5, 5.5))  # |p_1 - p| = 1.22 m <= 2 m
    assert progress.switched
    assert progress.segment == 1
    assert progress.wp_from == (20.0, 0.0, 5.0)
    assert progress.wp_to == (20.0, 20.0, 5.0)
    assert manager.segment == 1


def test_switch_when_sphere_missed_but_along_track_passed():
    manager = _manager()
    # 8 m to starboard of p_1: far outside the sphere, but x_e = 19 >= l - R = 18.
    position = (19.0, -8.0, 5.0)
    assert math.dist(position, L_PATH[1]) > 2.0
    progress = manager.update(position)
    assert progress.switched and progress.segment == 1


def test_no_switch_when_wide_of_path_but_short_of_the_segment_end():
    manager = _manager()
    progress = manager.update((17.5, -30.0, 40.0))  # x_e = 17.5 < 18
    assert progress.segment == 0 and not progress.switched


def test_several_switches_in_one_update():
    waypoints = [[10.0 * i, 0.0, 0.0] for i in range(8)]
    manager = _manager(waypoints, radius=1.0)
    progress = manager.update((55.5, 0.0, 0.0))  # past the end of segments 0 ... 4
    assert progress.switched
    assert progress.segment == 5
    assert progress.wp_from == (50.0, 0.0, 0.0)


def test_switched_flag_only_on_the_update_that_switches():
    manager = _manager()
    assert manager.update((19.0, 0.0, 5.0)).switched
    assert not manager.update((19.5, 1.0, 5.0)).switched


def test_segment_never_goes_back_when_vehicle_reverses():
    manager = _manager()
    manager.update((19.0, 0.0, 5.0))
    progress = manager.update((0.0, 0.0, 5.0))
    assert progress.segment == 1


# ---------------------------------------------------------------------------------------
# end of path


@pytest.mark.parametrize('end_behavior', ['stop', 'extrapolate'])
def test_end_of_path_completes_and_keeps_last_segment(end_behavior):
    manager = _manager(end_behavior=end_behavior)
    manager.update((19.5, 0.0, 5.0))
    progress = manager.update((20.0, 18.5, 5.0))
    assert progress.state is PathState.COMPLETE
    assert manager.state is PathState.COMPLETE
    assert progress.switched
    assert progress.segment == 1 == progress.num_segments - 1
    assert progress.wp_from == tuple(L_PATH[1]) and progress.wp_to == tuple(L_PATH[2])
    assert progress.distance_to_go == 0.0
    # Further updates, even far away or back at the start, stay complete on that segment.
    for position in [(20.0, 40.0, 5.0), (0.0, 0.0, 5.0), (-1e6, 3e5, 1e4)]:
        later = manager.update(position)
        assert later.state is PathState.COMPLETE
        assert later.segment == 1 and not later.switched
        assert later.wp_to == tuple(L_PATH[2])
        assert later.distance_to_go == 0.0


def test_end_behavior_is_validated():
    with pytest.raises(ValueError):
        PathManager(2.0, end_behavior='loop')
    manager = _manager()
    with pytest.raises(ValueError):
        manager.end_behavior = 'hover'
    assert manager.end_behavior == 'stop'
    manager.end_behavior = 'extrapolate'
    assert manager.end_behavior == 'extrapolate'


# ---------------------------------------------------------------------------------------
# validation and rejection


def _advanced_manager():
    manager = _manager(LAWNMOWER, radius=3.0)
    manager.update((25.0, 0.0, 10.0))
    assert manager.segment == 1
    return manager


def _assert_unchanged(manager, before_points, before_progress):
    np.testing.assert_array_equal(manager.waypoints, before_points)
    assert manager.segment == 1
    assert manager.state is PathState.FOLLOWING
    assert manager.progress == before_progress


@pytest.mark.parametrize('waypoints, reason, fragments', [
    ([[0.0, 0.0], [1.0, 1.0]], 'bad_shape', ['(2, 2)']),
    ([[[0.0, 0.0, 0.0]]], 'bad_shape', ['(1, 1, 3)']),
    ([[0.0, 0.0, 0.0], [1.0, 2.0]], 'bad_shape', []),
    ('not a path', 'bad_shape', []),
    ([[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [10.0, float('nan'), 0.0]], 'non_finite',
     ['waypoint 2', 'y']),
    ([[0.0, 0.0, 0.0], [10.0, 0.0, float('inf')]], 'non_finite', ['waypoint 1', 'z']),
    ([[float('-inf'), 0.0, 0.0], [10.0, 0.0, 0.0]], 'non_finite', ['waypoint 0', 'x']),
    ([[0.0, 0.0, 0.0]], 'too_few_waypoints', []),
    ([], 'too_few_waypoints', []),
    ([[1.0, 2.0, 3.0]] * 5, 'too_few_waypoints', ['coincide']),
    ([[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [10.0, 2.5, 0.0], [30.0, 2.5, 0.0]],
     'acceptance_radius_too_large', ['segment 1', '2.5 m']),
    ([[0.0, 0.0, 0.0], [3.0, 0.0, 0.0], [30.0, 0.0, 0.0]],
     'acceptance_radius_too_large', ['segment 0', '3 m']),
])
def test_rejected_path_keeps_the_old_path(waypoints, reason, fragments):
    manager = _advanced_manager()
    before_points, before_progress = manager.waypoints, manager.progress
    with pytest.raises(PathRejected) as info:
        manager.set_path(waypoints, position=(49.0, 1.0, 10.0))
    assert info.value.reason == reason
    assert isinstance(info.value, ValueError)
    for fragment in fragments:
        assert fragment in str(info.value)
    _assert_unchanged(manager, before_points, before_progress)
    # The same verdict from the stand-alone validator.
    with pytest.raises(PathRejected) as again:
        validate_waypoints(waypoints, 3.0)
    assert again.value.reason == reason


def test_non_finite_vehicle_position_rejects_the_path_and_keeps_the_old():
    manager = _advanced_manager()
    before_points, before_progress = manager.waypoints, manager.progress
    for start in (False, True):
        with pytest.raises(PathRejected) as info:
            manager.set_path(L_PATH, position=(0.0, float('nan'), 0.0),
                             start_from_current_position=start)
        assert info.value.reason == 'non_finite'
    _assert_unchanged(manager, before_points, before_progress)


def test_acceptance_radius_equal_to_shortest_segment_is_rejected():
    with pytest.raises(PathRejected) as info:
        validate_waypoints([[0.0, 0.0, 0.0], [0.0, 0.0, 4.0], [9.0, 0.0, 4.0]], 4.0)
    assert info.value.reason == 'acceptance_radius_too_large'
    points, warnings = validate_waypoints([[0.0, 0.0, 0.0], [0.0, 0.0, 4.0]], 3.999)
    assert points.shape == (2, 3) and warnings == []


@pytest.mark.parametrize('radius', [0.0, -1.0, float('nan'), float('inf'), 'big'])
def test_acceptance_radius_must_be_finite_and_positive(radius):
    with pytest.raises(ValueError):
        PathManager(radius)
    with pytest.raises(ValueError):
        validate_waypoints(L_PATH, radius)


def test_acceptance_radius_setter_checks_the_current_path():
    manager = _manager()  # shortest segment 20 m
    with pytest.raises(ValueError):
        manager.acceptance_radius = 20.0
    assert manager.acceptance_radius == 2.0
    with pytest.raises(ValueError):
        manager.acceptance_radius = float('nan')
    manager.acceptance_radius = 19.0
    assert manager.acceptance_radius == 19.0
    assert manager.update((1.5, 0.0, 5.0)).segment == 1  # x_e = 1.5 >= 20 - 19


def test_validate_returns_float_array_from_any_array_like():
    points, warnings = validate_waypoints(((0, 0, 0), (10, 0, 0)), 1.0)
    assert points.dtype == np.float64 and points.shape == (2, 3)
    assert warnings == []
    points, _ = validate_waypoints(np.array([[0, 0, 0], [0, 0, 7]], dtype=np.int32), 1.0)
    assert points.dtype == np.float64


def test_consecutive_duplicates_are_merged_with_warnings_naming_them():
    waypoints = [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [10.0, 0.0, 1e-7],
                 [10.0, 0.0, 0.0], [10.0, 10.0, 0.0], [0.0, 0.0, 0.0]]
    points, warnings = validate_waypoints(waypoints, 2.0)
    np.testing.assert_array_equal(points, [[0.0, 0.0, 0.0], [10.0, 0.0, 0.0],
                                           [10.0, 10.0, 0.0], [0.0, 0.0, 0.0]])
    assert len(warnings) == 2
    assert 'waypoint 1 ' in warnings[0] and 'waypoint 0' in warnings[0]
    assert 'waypoint 3 to waypoint 4' in warnings[1] and 'waypoint 2' in warnings[1]
    manager = PathManager(2.0)
    assert manager.set_path(waypoints) == warnings
    assert manager.num_segments == 3  # the non-consecutive return to p_0 is kept


def test_many_duplicate_groups_give_a_bounded_number_of_warnings():
    base = np.arange(200, dtype=float)[:, None] * np.array([[5.0, 0.0, 0.0]])
    doubled = np.repeat(base, 2, axis=0)
    points, warnings = validate_waypoints(doubled, 1.0)
    np.testing.assert_array_equal(points, base)
    assert 1 < len(warnings) <= 20
    assert '190 more' in warnings[-1]


def test_merge_tolerance_is_a_parameter():
    waypoints = [[0.0, 0.0, 0.0], [0.01, 0.0, 0.0], [10.0, 0.0, 0.0]]
    assert len(validate_waypoints(waypoints, 0.001)[0]) == 3
    points, warnings = validate_waypoints(waypoints, 1.0, merge_tolerance=0.05)
    assert len(points) == 2 and len(warnings) == 1


# ---------------------------------------------------------------------------------------
# set_path start segment, restart by projection


def test_restart_picks_segment_by_projection_on_a_lawnmower():
    manager = PathManager(3.0)
    halfway_down_segment_3 = (25.0, 10.4, 10.2)  # segment 3 runs (50,10) -> (0,10)
    manager.set_path(LAWNMOWER, position=halfway_down_segment_3)
    assert manager.segment == 3
    assert manager.state is PathState.FOLLOWING
    assert manager.select_segment(halfway_down_segment_3) == 3
    assert manager.update(halfway_down_segment_3).segment == 3


def test_restart_without_projection_starts_at_segment_zero():
    manager = PathManager(3.0)
    manager.set_path(LAWNMOWER, position=(25.0, 10.4, 10.2), select_by_projection=False)
    assert manager.segment == 0
    manager.set_path(LAWNMOWER)
    assert manager.segment == 0


def test_select_segment_ties_go_to_the_earliest_segment():
    manager = _manager(LAWNMOWER, radius=3.0)
    assert manager.select_segment((50.0, 0.0, 10.0)) == 1  # corner of segments 1 and 2
    assert manager.select_segment((50.0, 10.0, 10.0)) == 2  # corner of segments 2 and 3
    assert manager.select_segment((25.0, 15.0, 10.0)) == 3  # midway between legs 3 and 5


def test_select_segment_matches_brute_force_on_random_paths():
    rng = np.random.default_rng(7)
    for _ in range(20):
        points = np.cumsum(rng.normal(0.0, 20.0, (30, 3)), axis=0)
        manager = PathManager(0.01)
        manager.set_path(points)
        for position in rng.normal(0.0, 60.0, (25, 3)):
            distances = [_point_segment_distance(position, points[i], points[i + 1])
                         for i in range(len(points) - 1)]
            best = manager.select_segment(position)
            assert distances[best] == pytest.approx(min(distances), abs=1e-9)
            assert best == int(np.argmin(distances))


def _point_segment_distance(p, a, b):
    ab = b - a
    t = min(max(float(np.dot(p - a, ab) / np.dot(ab, ab)), 0.0), 1.0)
    return float(np.linalg.norm(p - (a + t * ab)))


def test_start_from_current_position_prepends_the_vehicle():
    manager = PathManager(3.0)
    position = (-20.0, 5.0, 0.0)
    warnings = manager.set_path(LAWNMOWER, position=position,
                                start_from_current_position=True)
    assert warnings == []
    assert manager.num_segments == len(LAWNMOWER)
    np.testing.assert_array_equal(manager.waypoints[0], position)
    np.testing.assert_array_equal(manager.waypoints[1:], LAWNMOWER)
    assert manager.segment == 0
    assert manager.progress.wp_from == position


def test_start_from_current_position_at_the_first_waypoint_merges():
    manager = PathManager(3.0)
    warnings = manager.set_path(LAWNMOWER, position=LAWNMOWER[0],
                                start_from_current_position=True)
    assert len(warnings) == 1 and 'current position' in warnings[0]
    np.testing.assert_array_equal(manager.waypoints, LAWNMOWER)


def test_start_from_current_position_validates_the_final_list():
    manager = _advanced_manager()
    before_points, before_progress = manager.waypoints, manager.progress
    # A single waypoint plus the position is a valid one-segment path ...
    fresh = PathManager(3.0)
    fresh.set_path([[10.0, 0.0, 0.0]], position=(0.0, 0.0, 0.0),
                   start_from_current_position=True)
    assert fresh.num_segments == 1
    # ... but not when the position is 1 m from it with R = 3 m.
    with pytest.raises(PathRejected) as info:
        manager.set_path([[1.0, 0.0, 0.0], [50.0, 0.0, 0.0]], position=(0.0, 0.0, 0.0),
                         start_from_current_position=True)
    assert info.value.reason == 'acceptance_radius_too_large'
    assert 'segment 0' in str(info.value)
    _assert_unchanged(manager, before_points, before_progress)


def test_start_from_current_position_without_position_uses_the_path():
    manager = PathManager(3.0)
    manager.set_path(LAWNMOWER, start_from_current_position=True)
    np.testing.assert_array_equal(manager.waypoints, LAWNMOWER)


# ---------------------------------------------------------------------------------------
# planar mode


DIVE = [[0.0, 0.0, 0.0], [20.0, 0.0, 20.0], [20.0, 20.0, 20.0]]


def test_planar_mode_switches_on_horizontal_geometry_only():
    planar = _manager(DIVE, planar=True)
    full = _manager(DIVE, planar=False)
    surface_position = (18.5, 0.0, 0.0)  # 1.5 m short in x, y; 20 m above p_1
    assert planar.update(surface_position).segment == 1
    assert full.update(surface_position).segment == 0


def test_planar_along_track_uses_the_horizontal_segment_length():
    planar = _manager(DIVE, planar=True)
    assert planar.update((17.9, 5.0, 0.0)).segment == 0  # 17.9 < 20 - 2
    assert planar.update((18.1, 5.0, 0.0)).segment == 1


def test_planar_mode_skips_a_purely_vertical_segment_at_once():
    waypoints = [[0.0, 0.0, 0.0], [0.0, 0.0, 30.0], [40.0, 0.0, 30.0]]
    planar = _manager(waypoints, planar=True)
    progress = planar.update((0.0, 0.0, 0.0))
    assert progress.segment == 1 and progress.switched
    full = _manager(waypoints)
    assert full.update((0.0, 0.0, 0.0)).segment == 0


def test_planar_distance_to_go_uses_horizontal_lengths():
    planar = _manager(DIVE, planar=True)
    assert planar.update((5.0, 0.0, 0.0)).distance_to_go == pytest.approx(15.0 + 20.0)
    full = _manager(DIVE)
    start = full.update((0.0, 0.0, 0.0)).distance_to_go
    assert start == pytest.approx(20.0 * math.sqrt(2.0) + 20.0)


def test_planar_flag_can_change_on_a_loaded_path():
    manager = _manager(DIVE)
    assert manager.update((18.5, 0.0, 0.0)).segment == 0
    manager.planar = True
    assert manager.update((18.5, 0.0, 0.0)).segment == 1


# ---------------------------------------------------------------------------------------
# distance to go


def test_distance_to_go_on_a_straight_traverse():
    # Collinear waypoints (unequal spacing) along a 3-D line.
    direction = np.array([2.0, -1.0, 0.5]) / np.linalg.norm([2.0, -1.0, 0.5])
    stations = np.array([0.0, 7.0, 19.0, 24.0, 60.0])
    waypoints = stations[:, None] * direction + np.array([3.0, 4.0, 5.0])
    total = stations[-1]
    manager = PathManager(2.0)
    manager.set_path(waypoints, position=waypoints[0])
    assert manager.progress.distance_to_go == pytest.approx(total, abs=1e-12)
    previous = math.inf
    for s in np.linspace(0.0, total, 601):
        progress = manager.update(waypoints[0] + s * direction)
        if progress.state is PathState.COMPLETE:
            assert s >= total - 2.0 - 1e-9
            assert progress.distance_to_go == 0.0
        else:
            assert progress.distance_to_go == pytest.approx(total - s, abs=1e-9)
        assert progress.distance_to_go <= previous
        previous = progress.distance_to_go
    assert manager.state is PathState.COMPLETE


def test_distance_to_go_at_the_start_is_the_total_length():
    manager = _manager(LAWNMOWER, radius=3.0)
    total = sum(math.dist(a, b) for a, b in zip(LAWNMOWER, LAWNMOWER[1:]))
    assert manager.update(LAWNMOWER[0]).distance_to_go == pytest.approx(total)
    assert manager.progress.distance_to_go == pytest.approx(total)


def test_distance_to_go_behind_the_start_counts_the_full_first_segment_plus_the_gap():
    manager = _manager()
    assert manager.update((-5.0, 0.0, 5.0)).distance_to_go == pytest.approx(45.0)


# ---------------------------------------------------------------------------------------
# idle, reset, accessors


def test_idle_manager_reports_nothing():
    manager = PathManager(2.0)
    assert manager.state is PathState.IDLE
    assert manager.update((0.0, 0.0, 0.0)) is None
    assert manager.progress is None
    assert manager.num_segments == 0
    assert manager.waypoints.shape == (0, 3)
    with pytest.raises(RuntimeError):
        manager.select_segment((0.0, 0.0, 0.0))


def test_reset_drops_the_path():
    manager = _advanced_manager()
    manager.reset()
    assert manager.state is PathState.IDLE
    assert manager.progress is None and manager.num_segments == 0
    assert manager.update((1.0, 2.0, 3.0)) is None
    manager.set_path(L_PATH)
    assert manager.state is PathState.FOLLOWING and manager.segment == 0


def test_waypoints_property_is_a_copy():
    manager = _manager()
    points = manager.waypoints
    points[:] = 0.0
    np.testing.assert_array_equal(manager.waypoints, L_PATH)


def test_progress_is_immutable():
    progress = _manager().update((1.0, 0.0, 5.0))
    assert isinstance(progress, PathProgress)
    with pytest.raises(AttributeError):
        progress.segment = 3


@pytest.mark.parametrize('position', [(float('nan'), 0.0, 0.0), (0.0, float('inf'), 0.0),
                                      (1.0, 2.0), 'abc'])
def test_update_rejects_a_non_finite_or_malformed_position(position):
    manager = _manager()
    with pytest.raises(ValueError):
        manager.update(position)
    assert manager.segment == 0 and manager.state is PathState.FOLLOWING


# ---------------------------------------------------------------------------------------
# property tests


coordinate = st.floats(-1e3, 1e3, allow_nan=False)
unit_vector = st.tuples(coordinate, coordinate, coordinate).filter(
    lambda v: math.sqrt(v[0] ** 2 + v[1] ** 2 + v[2] ** 2) > 1e-3)


@st.composite
def valid_paths(draw):
    """Draw (waypoints, radius) with every segment at least 2.5 R long."""
    radius = draw(st.floats(0.1, 5.0))
    count = draw(st.integers(2, 8))
    start = draw(st.tuples(coordinate, coordinate, coordinate))
    points = [np.array(start)]
    for _ in range(count - 1):
        v = np.array(draw(unit_vector))
        length = draw(st.floats(2.5 * radius, 200.0))
        points.append(points[-1] + v / np.linalg.norm(v) * length)
    waypoints = np.array(points)
    lengths = np.linalg.norm(np.diff(waypoints, axis=0), axis=1)
    assume(lengths.min() > 2.5 * radius)
    return waypoints, radius


@settings(max_examples=150, deadline=None)
@given(valid_paths(), st.booleans(), st.sampled_from(['stop', 'extrapolate']))
def test_forward_traverse_visits_segments_in_order(path_and_radius, planar, end_behavior):
    waypoints, radius = path_and_radius
    manager = PathManager(radius, end_behavior=end_behavior, planar=planar)
    manager.set_path(waypoints)
    n = manager.num_segments
    previous = 0
    for k in range(n):
        a, b = waypoints[k], waypoints[k + 1]
        for t in np.linspace(0.0, 1.0, 41):
            progress = manager.update(a + t * (b - a))
            assert 0 <= progress.segment < n
            assert progress.segment >= previous
            previous = progress.segment
            assert progress.distance_to_go >= 0.0
            if not planar:
                remaining = (1.0 - t) * np.linalg.norm(b - a)
                if remaining > radius + 1e-6:
                    # Still short of the sphere: on segment k, never beyond.
                    assert progress.segment == k
                    assert progress.state is PathState.FOLLOWING
    assert manager.state is PathState.COMPLETE
    assert manager.segment == n - 1


@settings(max_examples=150, deadline=None)
@given(valid_paths(), st.booleans(),
       st.lists(st.tuples(*[st.floats(-1e12, 1e12, allow_nan=False)] * 3), min_size=1,
                max_size=20))
def test_update_never_raises_for_finite_positions(path_and_radius, planar, positions):
    waypoints, radius = path_and_radius
    manager = PathManager(radius, planar=planar)
    manager.set_path(waypoints, position=positions[0])
    n = manager.num_segments
    previous = manager.segment
    for position in positions:
        progress = manager.update(position)
        assert 0 <= progress.segment < n
        assert progress.segment >= previous
        previous = progress.segment
        assert math.isfinite(progress.distance_to_go) and progress.distance_to_go >= 0.0
        if progress.state is PathState.COMPLETE:
            assert progress.segment == n - 1


@settings(max_examples=100, deadline=None)
@given(valid_paths(), st.tuples(coordinate, coordinate, coordinate))
def test_distance_to_go_never_exceeds_the_remaining_path_plus_the_gap(path_and_radius, p):
    waypoints, radius = path_and_radius
    manager = PathManager(radius)
    manager.set_path(waypoints, position=p)
    progress = manager.update(p)
    if progress.state is PathState.FOLLOWING:
        k = progress.segment
        rest = np.linalg.norm(np.diff(waypoints[k:], axis=0), axis=1).sum()
        behind = max(0.0, -float(np.dot(np.asarray(p) - waypoints[k],
                                        (waypoints[k + 1] - waypoints[k])
                                        / np.linalg.norm(waypoints[k + 1] - waypoints[k]))))
        assert progress.distance_to_go <= rest + behind + 1e-6 * (1.0 + rest + behind)


# ---------------------------------------------------------------------------------------
# long paths


def _long_path(n=100_000):
    rng = np.random.default_rng(3)
    steps = rng.uniform(-1.0, 1.0, (n - 1, 3))
    steps /= np.linalg.norm(steps, axis=1)[:, None]
    steps *= rng.uniform(5.0, 15.0, (n - 1, 1))
    return np.vstack(([0.0, 0.0, 0.0], np.cumsum(steps, axis=0)))


def test_hundred_thousand_waypoints_are_accepted():
    waypoints = _long_path()
    points, warnings = validate_waypoints(waypoints, 2.0)
    assert points.shape == (100_000, 3) and warnings == []
    manager = PathManager(2.0)
    manager.set_path(waypoints, position=waypoints[0])
    assert manager.num_segments == 99_999
    total = np.linalg.norm(np.diff(waypoints, axis=0), axis=1).sum()
    assert manager.progress.distance_to_go == pytest.approx(total, rel=1e-12)
    # Restart in the middle of the path by projection.
    middle = 0.5 * (waypoints[60_000] + waypoints[60_001])
    assert manager.select_segment(middle) == 60_000


def test_update_work_is_independent_of_path_length(monkeypatch):
    long_path = _long_path()
    short_path = long_path[:60]
    fetched = []
    original_row = path_module._Geometry.row

    def counting_row(self, k):
        fetched.append(k)
        return original_row(self, k)

    monkeypatch.setattr(path_module._Geometry, 'row', counting_row)
    segments = {}
    for name, waypoints in (('long', long_path), ('short', short_path)):
        manager = PathManager(2.0)
        manager.set_path(waypoints)
        fetched.clear()
        visited = []
        for k in range(50):
            a, b = waypoints[k], waypoints[k + 1]
            for t in np.linspace(0.0, 1.0, 11):
                visited.append(manager.update(a + t * (b - a)).segment)
        segments[name] = visited
        # One segment fetch per switch: nothing per update scales with the path length.
        assert len(fetched) == visited[-1]
        assert fetched == list(range(1, visited[-1] + 1))
    assert segments['long'] == segments['short']
    assert segments['long'][-1] == 50


@pytest.mark.parametrize('bad', [math.nextafter(path_module.MAX_COORDINATE, math.inf),
                                 -2.0e9, 1.0e13, -1.0e155, 1.0e300])
def test_coordinates_beyond_plausible_range_are_rejected_and_old_path_kept(bad):
    manager = _advanced_manager()
    before_points, before_progress = manager.waypoints, manager.progress
    with pytest.raises(PathRejected) as info:
        manager.set_path([[0.0, 0.0, 0.0], [10.0, bad, 0.0], [20.0, 0.0, 0.0]])
    assert info.value.reason == 'out_of_range'
    assert 'waypoint 1' in str(info.value) and 'y' in str(info.value)
    _assert_unchanged(manager, before_points, before_progress)


def test_the_coordinate_limit_is_a_million_kilometres_and_itself_accepted():
    limit = path_module.MAX_COORDINATE
    assert limit == 1.0e9
    manager = PathManager(2.0)
    manager.set_path([[0.0, 0.0, 0.0], [10.0, limit, -limit], [20.0, 0.0, 0.0]])
    assert manager.num_segments == 2


# ---------------------------------------------------------------------------------------
# messages name the points as the sender numbered them; segment selection in detail


def test_messages_of_a_path_behind_the_current_position_count_the_waypoints_from_zero():
    manager = PathManager(3.0)
    merged = manager.set_path([[0.0, 0.0, 0.0], [50.0, 0.0, 0.0]], position=(0.0, 0.0, 0.0),
                              start_from_current_position=True)
    assert merged == ['waypoint 0 coincides with the current position (within 1e-06 m): '
                      'merged into the current position']
    with pytest.raises(PathRejected) as info:
        manager.set_path([[10.0, 0.0, 0.0], [20.0, 0.0, 0.0], [20.0, math.nan, 0.0]],
                         position=(0.0, 0.0, 0.0), start_from_current_position=True)
    assert str(info.value).startswith('waypoint 2 has a non-finite coordinate y = nan')
    with pytest.raises(PathRejected) as info:
        manager.set_path([[math.inf, 0.0, 0.0], [20.0, 0.0, 0.0]],
                         position=(0.0, 0.0, 0.0), start_from_current_position=True)
    assert str(info.value).startswith('waypoint 0 has a non-finite coordinate x = inf')


def test_select_segment_needs_a_path_and_says_so():
    with pytest.raises(RuntimeError) as error:
        PathManager(2.0).select_segment((0.0, 0.0, 0.0))
    assert str(error.value) == 'no path: call set_path first'


def test_reset_leaves_segment_zero_and_no_progress():
    manager = _manager(LAWNMOWER, radius=3.0)
    manager.update((50.0, 5.0, 10.0))
    assert manager.segment == 2
    manager.reset()
    assert manager.segment == 0 and manager.num_segments == 0
    assert manager.progress is None and manager.state is PathState.IDLE


# Deep first leg, a vertical climb to the surface, then a leg at the surface.
STEP_UP = [[0.0, 0.0, 100.0], [100.0, 0.0, 100.0], [100.0, 0.0, 0.0], [100.0, 100.0, 0.0]]


def test_planar_segment_selection_measures_horizontal_distance_only():
    deep_position = (95.0, 50.0, 100.0)    # 5 m from leg 2 in x, y; 50 m from leg 0 in 3-D
    full = PathManager(2.0)
    full.set_path(STEP_UP, position=deep_position)
    assert full.segment == 0
    planar = PathManager(2.0, planar=True)
    with warnings.catch_warnings():
        warnings.simplefilter('error')     # the vertical leg's zero horizontal length: 0/0
        planar.set_path(STEP_UP, position=deep_position)
        assert planar.segment == 2
        assert planar.select_segment((100.0, 0.0, 50.0)) == 0  # ties: the earliest
        assert planar.select_segment((101.0, -1.0, 50.0)) == 0


def test_select_segment_projects_onto_segments_shorter_than_a_metre():
    waypoints = [[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [1.0, 0.0, 0.0], [1.5, 0.0, 0.0]]
    manager = PathManager(0.1)
    manager.set_path(waypoints)
    assert manager.select_segment((0.95, 0.3, 0.0)) == 1   # 0.300 m, vs 0.304 m to the next
    assert manager.select_segment((0.55, 0.3, 0.0)) == 1
    assert manager.select_segment((0.45, 0.3, 0.0)) == 0


def test_select_segment_tie_far_away_goes_to_the_earliest_segment():
    # Two segments meeting at v, the vehicle 100 km from v on their bisector: both
    # distances are |p - v|, which the manager computes with different rounding (1.5e-11 m
    # apart here), which must not decide the tie.
    v = np.array([3.1, 7.3, 11.7])
    a, b = v + [-7.31, -2.93, 0.17], v + [2.93, -7.31, 0.17]
    bisector = (v - a) / np.linalg.norm(v - a) + (v - b) / np.linalg.norm(v - b)
    p = v + 1e5 * bisector / np.linalg.norm(bisector)
    manager = PathManager(1.0)
    manager.set_path([a, v, b])
    d0 = _point_segment_distance(p, a, v)
    d1 = _point_segment_distance(p, v, b)
    assert abs(d0 - d1) <= 1e-6
    assert manager.select_segment(p) == 0
    manager.set_path([b, v, a])
    assert manager.select_segment(p) == 0


# ---------------------------------------------------------------------------------------
# validation at its boundaries, and every message


def test_points_exactly_merge_tolerance_apart_are_merged_and_exact_duplicates_at_zero():
    points, merged = validate_waypoints([[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [10.0, 0.0, 0.0]],
                                        1.0, merge_tolerance=0.5)
    assert len(points) == 2 and len(merged) == 1
    points, merged = validate_waypoints([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [10.0, 0.0, 0.0]],
                                        1.0, merge_tolerance=0.0)
    np.testing.assert_array_equal(points, [[0.0, 0.0, 0.0], [10.0, 0.0, 0.0]])
    assert merged == ['waypoint 1 coincides with waypoint 0 (within 0 m): merged into '
                      'waypoint 0']
    for bad in (-0.1, math.inf):
        with pytest.raises(ValueError) as error:
            validate_waypoints([[0.0, 0.0, 0.0], [10.0, 0.0, 0.0]], 1.0, merge_tolerance=bad)
        assert str(error.value) == f'merge tolerance must be finite and >= 0 m, got {bad!r}'


def test_ten_merge_warnings_are_listed_one_by_one_and_the_eleventh_group_summarised():
    base = np.arange(11, dtype=float)[:, None] * np.array([[5.0, 0.0, 0.0]])
    ten = validate_waypoints(np.repeat(base[:10], 2, axis=0), 1.0)[1]
    assert len(ten) == 10 and all('coincides with' in w for w in ten)
    eleven = validate_waypoints(np.repeat(base, 2, axis=0), 1.0)[1]
    assert len(eleven) == 11
    assert eleven[-1] == ('1 more group(s) of consecutive duplicate waypoints merged '
                          '(11 waypoints dropped in all)')


@pytest.mark.parametrize('waypoints, message', [
    ([], 'the path is empty: at least 2 waypoints (one segment) needed'),
    ([[1.0, 2.0, 3.0]], 'only 1 waypoint: at least 2 waypoints (one segment) needed'),
    ([[1.0, 2.0, 3.0], [1.0, 2.0, 3.0]],
     'all waypoints coincide (within 1e-06 m): at least 2 distinct waypoints needed'),
    ([['a', 'b', 'c'], [1.0, 2.0, 3.0]], 'waypoints must be an N x 3 array of numbers (NED m)'),
    ([[0.0, 0.0, 0.0], [1e9, 5.0, 0.0], [5.0, 2e9, 0.0]],
     'waypoint 2 has coordinate y = 2e+09 m, beyond the plausible 1e+09 m'),
])
def test_rejections_say_why(waypoints, message):
    with pytest.raises(PathRejected) as error:
        validate_waypoints(waypoints, 1.0)
    assert str(error.value).startswith(message)


def test_a_coordinate_of_exactly_the_plausible_maximum_is_accepted():
    points, _ = validate_waypoints([[0.0, 0.0, 0.0], [path_module.MAX_COORDINATE, 0.0, 0.0]],
                                   1.0)
    assert points[1, 0] == path_module.MAX_COORDINATE


@pytest.mark.parametrize('waypoints, reason, message', [
    ([], 'too_few_waypoints', 'only 1 waypoint'),
    ([1.0, 2.0, 3.0], 'bad_shape',
     'waypoints must be an N x 3 array (x, y, z NED m), got shape (3,)'),
    ([[0.0, 0.0], [1.0, 1.0]], 'bad_shape',
     'waypoints must be an N x 3 array (x, y, z NED m), got shape (2, 2)'),
    ('north', 'bad_shape', 'waypoints must be an N x 3 array of numbers (NED m)'),
    ([[0.0, 0.0, 0.0], [5.0, 0.0, 0.0], [5.0, 0.0, 0.0], [5.0, 0.0, 0.0], [20.0, 0.0, 0.0]],
     None, None),
    ([[10.0, 0.0, 0.0], [20.0, 3e12, 0.0]], 'out_of_range',
     'waypoint 1 has coordinate y = 3e+12 m'),
])
def test_a_path_behind_the_current_position_is_checked_as_sent(waypoints, reason, message):
    manager = PathManager(1.0)
    if reason is None:
        merged = manager.set_path(waypoints, position=(0.0, 0.0, 0.0),
                                  start_from_current_position=True)
        assert merged == ['waypoint 0 coincides with the current position (within 1e-06 m): '
                          'merged into the current position',
                          'waypoint 2 to waypoint 3 coincide with waypoint 1 (within 1e-06 '
                          'm): merged into waypoint 1']
        return
    with pytest.raises(PathRejected) as error:
        manager.set_path(waypoints, position=(0.0, 0.0, 0.0),
                         start_from_current_position=True)
    assert error.value.reason == reason
    assert str(error.value).startswith(message)


def test_position_errors_name_the_position():
    manager = PathManager(2.0)
    with pytest.raises(PathRejected) as error:
        manager.set_path(L_PATH, position=(0.0, math.inf, 0.0))
    assert str(error.value) == 'vehicle position must be finite, got (0.0, inf, 0.0)'
    manager.set_path(L_PATH)
    with pytest.raises(ValueError) as error:
        manager.update((0.0, 0.0))
    assert str(error.value) == 'position must be 3 numbers (x, y, z NED m), got (0.0, 0.0)'
    with pytest.raises(ValueError) as error:
        manager.update((math.nan, 0.0, 0.0))
    assert str(error.value) == 'position must be finite, got (nan, 0.0, 0.0)'
    with pytest.raises(ValueError) as error:
        PathManager(2.0, end_behavior='loop')
    assert str(error.value) == ("end behavior must be one of ('stop', 'extrapolate'), "
                                "got 'loop'")


def test_a_new_manager_is_on_segment_zero_and_a_new_path_has_not_switched():
    manager = PathManager(2.0)
    assert manager.segment == 0
    manager.set_path(LAWNMOWER, position=(25.0, 10.4, 10.2))
    assert manager.progress.switched is False and manager.segment == 3


# ---------------------------------------------------------------------------------------
# planar geometry off the axes


def test_planar_distance_to_go_projects_on_diagonal_segments_of_unequal_lengths():
    # Horizontal lengths 25, 10 and 5 m (climbing and diving), away from the origin.
    waypoints = [[10.0, 5.0, 0.0], [25.0, 25.0, 9.0], [31.0, 33.0, 2.0], [28.0, 37.0, 40.0]]
    horizontal = [25.0, 10.0, 5.0]
    planar = PathManager(0.5, planar=True)
    planar.set_path(waypoints)
    for k, along in ((0, 3.0), (1, 2.0), (2, 4.3)):
        a, b = np.array(waypoints[k]), np.array(waypoints[k + 1])
        u = (b - a)[:2] / np.linalg.norm((b - a)[:2])
        normal = np.array([-u[1], u[0]])
        position = (*(a[:2] + along * u - 4.0 * normal), -20.0)
        progress = planar.update(position)
        assert progress.segment == k
        assert progress.distance_to_go == pytest.approx(
            horizontal[k] - along + sum(horizontal[k + 1:]), abs=1e-9)


def test_planar_mode_passes_a_vertical_segment_from_any_horizontal_offset_quietly():
    waypoints = [[0.0, 0.0, 0.0], [0.0, 0.0, 30.0], [40.0, 0.0, 30.0]]
    planar = PathManager(2.0, planar=True)
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        planar.set_path(waypoints)
        progress = planar.update((-1.5, -1.5, 10.0))
    assert progress.segment == 1 and progress.switched


def test_planar_mode_follows_a_sub_metre_horizontal_segment():
    waypoints = [[0.0, 0.0, 0.0], [0.8, 0.0, 0.0], [0.8, 10.0, 0.0]]
    planar = PathManager(0.2, planar=True)
    planar.set_path(waypoints)
    assert planar.update((0.1, 0.0, 0.0)).segment == 0
    assert planar.update((0.1, 0.0, 0.0)).distance_to_go == pytest.approx(0.7 + 10.0)
    assert planar.update((0.65, 0.0, 0.0)).segment == 1


def test_distance_to_go_inside_the_last_metre_before_switching():
    manager = PathManager(0.5)
    manager.set_path([[0.0, 0.0, 0.0], [10.0, 0.0, 0.0]])
    assert manager.update((9.3, 0.0, 0.0)).distance_to_go == pytest.approx(0.7)
    planar = PathManager(0.5, planar=True)
    planar.set_path([[0.0, 0.0, 0.0], [10.0, 0.0, 0.0]])
    assert planar.update((9.3, 0.0, 5.0)).distance_to_go == pytest.approx(0.7)


def test_radius_errors_and_the_too_short_segment_are_spelled_out():
    with pytest.raises(ValueError) as error:
        PathManager('big')
    assert str(error.value) == "acceptance radius must be a number of metres, got 'big'"
    with pytest.raises(ValueError) as error:
        PathManager(-1.0)
    assert str(error.value) == 'acceptance radius must be finite and > 0 m, got -1.0'
    with pytest.raises(PathRejected) as error:
        validate_waypoints([[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [10.0, 2.5, 0.0],
                            [30.0, 2.5, 0.0]], 3.0)
    assert str(error.value) == ('acceptance radius 3 m must be smaller than every segment; '
                                'segment 1 ([10.0, 0.0, 0.0] -> [10.0, 2.5, 0.0]) is 2.5 m long')


@pytest.mark.parametrize('turn_radius', [0.0, 10.0])
@pytest.mark.parametrize('planar', [False, True])
@given(x=st.floats(-20.0, 120.0), y=st.floats(-20.0, 120.0), z=st.floats(-5.0, 25.0))
@settings(max_examples=40)
def test_start_at_is_the_path_given_again_with_the_position(turn_radius, planar, x, y, z):
    waypoints = [[0.0, 0.0, 0.0], [100.0, 0.0, 10.0], [100.0, 100.0, 10.0],
                 [0.0, 100.0, 20.0]]
    again = PathManager(3.0, planar=planar, turn_radius=turn_radius)
    again.set_path(waypoints, (x, y, z))
    started = PathManager(3.0, planar=planar, turn_radius=turn_radius)
    started.set_path(waypoints)
    started.update((50.0, 0.0, 5.0))              # anywhere first: start_at starts over
    started.start_at((x, y, z))
    assert started.segment == again.segment
    assert started.state is again.state is PathState.FOLLOWING
    assert started.progress == again.progress
    assert started.update((x, y, z + 0.5)) == again.update((x, y, z + 0.5))


def test_start_at_refuses_an_idle_manager_and_a_non_finite_position():
    manager = PathManager(3.0)
    with pytest.raises(RuntimeError, match=r'^no path: call set_path first$'):
        manager.start_at((0.0, 0.0, 0.0))
    manager.set_path([[0.0, 0.0, 0.0], [100.0, 0.0, 0.0], [100.0, 100.0, 0.0]])
    with pytest.raises(ValueError, match=r'^vehicle position must be finite, got '):
        manager.start_at((math.nan, 0.0, 0.0))
    with pytest.raises(ValueError, match=r'^vehicle position must be 3 numbers '):
        manager.start_at((0.0, 0.0))
    assert manager.segment == 0 and manager.state is PathState.FOLLOWING


def test_the_flown_path_draws_fillets_by_points_a_metre_apart_by_default():
    corner = [[0.0, 0.0, 0.0], [50.0, 0.0, 0.0], [50.0, 50.0, 0.0]]
    manager = PathManager(3.0, turn_radius=10.0)
    manager.set_path(corner)
    path = manager.flown_path()
    np.testing.assert_array_equal(path, manager.flown_path(1.0))
    arc = np.linalg.norm(np.diff(path, axis=0), axis=1)[1:-1]   # the quarter turn's chords
    assert arc.max() <= 1.0 and len(arc) == math.ceil(0.5 * math.pi * 10.0)


def test_the_segment_table_holds_each_segment_and_is_a_copy():
    pm = PathManager(2.0)
    assert pm.segment_table.shape == (0, 22)
    points = [[0.0, 0.0, 0.0], [30.0, 0.0, 0.0], [30.0, 40.0, 10.0]]
    pm.set_path(points, points[0])
    table = pm.segment_table
    assert table.shape == (2, 22)
    np.testing.assert_array_equal(table[:, 0:3], points[:2])
    np.testing.assert_array_equal(table[:, 3:6], points[1:])
    lengths = [30.0, math.sqrt(40.0 ** 2 + 10.0 ** 2)]
    np.testing.assert_allclose(table[:, 9], lengths)
    np.testing.assert_allclose(table[:, 6:9], np.diff(points, axis=0) / np.c_[lengths])
    np.testing.assert_allclose(table[:, 13], [lengths[1], 0.0])     # flown after it
    np.testing.assert_allclose(table[:, 16], lengths)               # straight part's end
    table[:] = 0.0
    assert pm.segment_table[0, 9] == 30.0


def test_a_rejection_crosses_a_process_boundary_with_its_reason_and_message():
    # Sweeps run missions in worker processes (run_missions(executor=...)): an error
    # raised there reaches the caller pickled, and must arrive as the same rejection.
    import pickle
    manager = PathManager(acceptance_radius=3.0)
    with pytest.raises(PathRejected) as raised:
        manager.set_path([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [30.0, 0.0, 0.0]])
    copy = pickle.loads(pickle.dumps(raised.value))
    assert type(copy) is PathRejected
    assert copy.reason == raised.value.reason == 'acceptance_radius_too_large'
    assert str(copy) == str(raised.value)
    assert 'segment 0' in str(copy)


@pytest.mark.parametrize('depth', [5.0, 9.0, -3.0])
def test_past_the_end_a_planar_path_measures_along_its_last_leg_horizontally(depth):
    """Complete, planar: the along-track distance is the horizontal one, whatever the depth."""
    manager = PathManager(3.0, planar=True)
    manager.set_path([[0.0, 0.0, 5.0], [30.0, 40.0, 5.0]], position=[0.0, 0.0, 5.0])
    assert manager.update([30.0, 40.0, 5.0]).state is PathState.COMPLETE
    progress = manager.update([36.0, 48.0, depth])          # 10 m past the end, 3-4-5
    assert progress.state is PathState.COMPLETE
    assert progress.along_track_error == pytest.approx(60.0, abs=1e-12)
