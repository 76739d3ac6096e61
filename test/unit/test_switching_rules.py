"""
The segment-switching rule of the path manager, in 3-D and in the plane (MATH.md §6).

The rule is ``x_e >= l_k - R``; the sphere of acceptance ``|p_{k+1} - p| <= R`` is implied
by it (quatlos_ros.guidance.path's docstring proves it). These tests pin the boundary
itself (``>=``, not ``>``), the depth term on climbing, diving and vertical segments, the
sphere as a consequence, several switches in one update, and the distance to go on paths
whose later segments are not level, so that the horizontal and 3-D lengths differ.
"""

import math

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

from quatlos_ros.guidance.path import PathManager, PathState


def _manager(waypoints, radius=2.0, **kwargs) -> PathManager:
    manager = PathManager(radius, **kwargs)
    manager.set_path(waypoints)
    return manager


# ---------------------------------------------------------------------------------------
# the boundary x_e = l - R, with geometry whose arithmetic is exact


@pytest.mark.parametrize('planar', [False, True], ids=['3d', 'planar'])
@pytest.mark.parametrize('axis', [0, 1], ids=['north', 'east'])
def test_switches_exactly_on_the_along_track_boundary(planar, axis):
    end = [0.0, 0.0, 4.0]
    end[axis] = 20.0
    manager = _manager([[0.0, 0.0, 4.0], end, [30.0, 30.0, 4.0]], planar=planar)
    short = [3.0, 3.0, 4.0]
    short[axis] = math.nextafter(18.0, 0.0)
    progress = manager.update(short)
    assert progress.segment == 0 and progress.switched is False
    on = [3.0, 3.0, 4.0]
    on[axis] = 18.0                                   # x_e = 20 - 2 exactly
    progress = manager.update(on)
    assert progress.switched is True and progress.segment == 1


@pytest.mark.parametrize('direction', [1.0, -1.0], ids=['dive', 'climb'])
def test_a_vertical_segment_switches_on_depth_alone_at_its_boundary(direction):
    # 3-D mode: x_e on a vertical segment is the depth travelled, nothing else.
    manager = _manager([[5.0, 5.0, 0.0], [5.0, 5.0, direction * 20.0],
                        [40.0, 5.0, 0.0]])
    assert manager.update((9.0, 1.0, direction * math.nextafter(18.0, 0.0))).segment == 0
    progress = manager.update((9.0, 1.0, direction * 18.0))
    assert progress.switched and progress.segment == 1


@pytest.mark.parametrize('direction', [1.0, -1.0], ids=['dive', 'climb'])
def test_depth_counts_in_3d_switching_on_a_sloped_segment(direction):
    # Segment 45 deg down (or up), 28.3 m long, R = 2. Abreast of the end in 3-D but 10 m
    # short of it horizontally: switches only because of the depth travelled.
    a, b = np.array([0.0, 0.0, 50.0]), np.array([20.0, 0.0, 50.0 + direction * 20.0])
    u = (b - a) / np.linalg.norm(b - a)
    manager = _manager([a, b, [40.0, 0.0, 50.0]])
    deep = np.array([10.0, 0.0, 50.0 + direction * 30.0])  # x_e = 40 / sqrt 2 = 28.3
    assert float(np.dot(deep - a, u)) >= np.linalg.norm(b - a) - 2.0
    assert np.hypot(*(deep - b)[:2]) > 2.0 and np.linalg.norm(deep - b) > 2.0
    assert manager.update(deep).segment == 1
    # The mirror position (same x, y; depth on the other side) is far short of the end.
    manager = _manager([a, b, [40.0, 0.0, 50.0]])
    assert manager.update((10.0, 0.0, 50.0 - direction * 30.0)).segment == 0


def test_planar_mode_ignores_depth_on_a_sloped_segment():
    waypoints = [[0.0, 0.0, 0.0], [20.0, 0.0, 20.0], [40.0, 0.0, 20.0]]
    planar = _manager(waypoints, planar=True)
    assert planar.update((10.0, 0.0, 50.0)).segment == 0      # 10 m < 20 - 2 horizontally
    assert planar.update((18.0, 0.0, -50.0)).segment == 1     # 18 = l_h - R, any depth


# ---------------------------------------------------------------------------------------
# the sphere of acceptance is implied by the along-track rule


coordinate = st.floats(-500.0, 500.0)
direction = st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0),
                      st.floats(-1.0, 1.0)).filter(lambda v: math.hypot(*v) > 0.1)


@settings(max_examples=300)
@given(st.tuples(coordinate, coordinate, coordinate), direction, st.floats(5.0, 300.0),
       st.floats(0.1, 4.0), direction, st.floats(0.0, 0.999), st.booleans())
def test_inside_the_sphere_of_acceptance_always_switches(start, heading, length, radius,
                                                         offset, fraction, planar):
    a = np.array(start)
    u = np.array(heading) / np.linalg.norm(heading)
    b = a + length * u
    if planar and math.hypot(*(b - a)[:2]) <= 2.0 * radius:
        b[:2] += 3.0 * radius                      # keep the segment long in the plane too
    # A point strictly inside the sphere (3-D) or the disc (planar, any depth) around b.
    v = np.array(offset) / np.linalg.norm(offset)
    if planar:
        v[2] = 0.0
        v = v / np.linalg.norm(v) if np.linalg.norm(v) > 0.0 else np.array([1.0, 0.0, 0.0])
    p = b + fraction * radius * v
    if planar:
        p[2] = a[2] + 1e3 * offset[2]
    manager = _manager([a, b, b + [50.0, 50.0, 50.0]], radius=radius, planar=planar)
    progress = manager.update(p)
    assert progress.switched and progress.segment >= 1


# ---------------------------------------------------------------------------------------
# several switches in one update


def test_one_update_passes_every_segment_end_already_behind_the_vehicle():
    # Square corner path; the vehicle is reported beyond the ends of segments 0 and 1 at
    # once (e.g. after a jump in the position fix), but not abreast of segment 2's end.
    waypoints = [[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [10.0, 10.0, 0.0], [0.0, 10.0, 0.0],
                 [0.0, 30.0, 0.0]]
    manager = _manager(waypoints)
    progress = manager.update((10.0, 10.5, 0.0))
    assert progress.switched
    assert progress.segment == 2
    assert progress.wp_from == (10.0, 10.0, 0.0)
    # One more jump, past every remaining end: complete in that single update.
    progress = manager.update((0.0, 40.0, 0.0))
    assert progress.state is PathState.COMPLETE and progress.segment == 3


# ---------------------------------------------------------------------------------------
# distance to go on paths whose later segments climb and dive


RAMPS = [[0.0, 0.0, 0.0], [20.0, 0.0, 0.0], [20.0, 20.0, 20.0], [20.0, 40.0, 0.0]]
RAMP = 20.0 * math.sqrt(2.0)


def test_distance_to_go_adds_horizontal_lengths_in_planar_mode_and_3d_lengths_otherwise():
    planar = _manager(RAMPS, planar=True)
    full = _manager(RAMPS)
    assert planar.progress.distance_to_go == pytest.approx(60.0)    # before any position
    assert full.progress.distance_to_go == pytest.approx(20.0 + 2 * RAMP)
    assert planar.update((5.0, 0.0, 7.0)).distance_to_go == pytest.approx(15.0 + 40.0)
    assert full.update((5.0, 0.0, 0.0)).distance_to_go == pytest.approx(15.0 + 2 * RAMP)
    # On the first ramp: its remaining part plus the second ramp.
    assert planar.update((20.0, 5.0, 0.0)).distance_to_go == pytest.approx(15.0 + 20.0)
    assert full.update((20.0, 5.0, 5.0)).distance_to_go == pytest.approx(
        RAMP - 5.0 * math.sqrt(2.0) + RAMP)


@pytest.mark.parametrize('planar', [False, True], ids=['3d', 'planar'])
def test_distance_to_go_is_zero_not_negative_for_a_vehicle_past_the_last_waypoint(planar):
    # A path set while the vehicle is already beyond its end starts on the last segment,
    # by projection; before the first update the distance to go is 0, not -10 m.
    manager = PathManager(2.0, planar=planar)
    manager.set_path([[0.0, 0.0, 5.0], [20.0, 0.0, 5.0], [20.0, 20.0, 5.0]],
                     position=(20.0, 30.0, 5.0))
    assert manager.segment == 1
    assert manager.progress.state is PathState.FOLLOWING
    assert manager.progress.distance_to_go == 0.0
