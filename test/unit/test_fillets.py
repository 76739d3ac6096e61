"""
Tests of the corner fillets (MATH.md §9.2–9.4).

Their geometry against numpy trigonometry, the projection on an arc, and the path manager
switching, measuring and completing on them.
"""

import math

from hypothesis import example, given, settings, strategies as st
import numpy as np
import pytest

from quatlos_ros.guidance import fillets, Guidance, GuidanceConfig, los
from quatlos_ros.guidance.path import PathManager, PathState

COL = {name: i for i, name in enumerate(fillets.ARC_COLUMNS)}
# A zig-zag at 10 m depth: 90° corners to port and to starboard.
ZIGZAG = [[0.0, 0.0, 10.0], [60.0, 0.0, 10.0], [60.0, 60.0, 10.0], [120.0, 60.0, 10.0]]


def _corner(turn, leg_in=50.0, leg_out=50.0, dz=(0.0, 0.0)):
    """Three waypoints: north, then a turn by ``turn`` rad (positive to starboard)."""
    p1 = np.array([leg_in, 0.0, 10.0 + dz[0]])
    return np.array([[0.0, 0.0, 10.0], p1,
                     p1 + [leg_out * math.cos(turn), leg_out * math.sin(turn), dz[1]]])


def _row(f, j, name):
    return f.rows[j, COL[name]]


@settings(max_examples=300, deadline=None)
@given(st.floats(-2.094, 2.094).filter(lambda t: abs(t) > 1e-3), st.floats(0.5, 40.0),
       st.floats(5.0, 200.0), st.floats(5.0, 200.0), st.floats(-20.0, 20.0),
       st.floats(-20.0, 20.0))
def test_a_fillet_is_tangent_to_both_legs_at_r_tan_half_the_course_change(
        turn, radius, leg_in, leg_out, dz_in, dz_out):
    points = _corner(turn, leg_in, leg_out, (dz_in, dz_out))
    f = fillets.build(points, radius)
    assert list(f.has) == [False, True, False]
    s_full = radius * math.tan(abs(turn) / 2.0)                    # numpy-free oracle
    s_max = 0.5 * min(leg_in, leg_out)
    assert f.tangent_distance[1] == pytest.approx(min(s_full, s_max), rel=1e-9)
    r = f.radius[1]
    assert r == pytest.approx(radius if s_full <= s_max else s_max / math.tan(abs(turn) / 2),
                              rel=1e-9)
    assert (1 in f.capped) == (s_full > s_max)
    centre = np.array([_row(f, 1, 'cx'), _row(f, 1, 'cy')])
    t_in = f.rows[1, COL['tix']:COL['tiz'] + 1]
    t_out = f.rows[1, COL['tox']:COL['toz'] + 1]
    a = (points[1] - points[0])[:2] / leg_in
    b = (points[2] - points[1])[:2] / leg_out
    # The tangent points are on the legs, s from the corner (horizontally) ...
    assert np.linalg.norm(points[1, :2] - t_in[:2]) == pytest.approx(f.tangent_distance[1])
    assert np.linalg.norm(t_out[:2] - points[1, :2]) == pytest.approx(f.tangent_distance[1])
    # ... both at the radius from the centre, the radii perpendicular to the legs.
    for point, leg in ((t_in, a), (t_out, b)):
        assert np.linalg.norm(point[:2] - centre) == pytest.approx(r, rel=1e-9, abs=1e-9)
        assert abs(np.dot(point[:2] - centre, leg)) <= 1e-9 * (1.0 + r)
    # The centre is on the side of the turn (to starboard of a for a starboard turn).
    side = a[0] * (centre[1] - t_in[1]) - a[1] * (centre[0] - t_in[0])
    assert math.copysign(1.0, side) == math.copysign(1.0, turn) == _row(f, 1, 'sign')
    assert _row(f, 1, 'sweep') == pytest.approx(abs(turn), abs=1e-12)
    rise = t_out[2] - t_in[2]
    assert f.length[1] == pytest.approx(math.hypot(r * abs(turn), rise), rel=1e-12)


@pytest.mark.parametrize('points, why', [
    ([[0, 0, 5], [50, 0, 5], [100, 0, 5]], 'collinear legs'),
    ([[0, 0, 5], [50, 0, 5], [0, 0, 5]], 'reversed legs'),
    ([[0, 0, 5], [50, 0, 5], [0, 0.1, 5]], 'nearly reversed legs'),
    ([[0, 0, 5], [50, 0, 5], [50 - 50 * math.cos(0.3), 50 * math.sin(0.3), 5]],
     'a course change beyond 120 degrees'),
    ([[0, 0, 5], [50, 0, 5], [50, 0, 25], [50, 50, 25]], 'a vertical leg'),
])
def test_no_fillet_where_no_circle_is_tangent_to_both_legs(points, why):
    f = fillets.build(np.array(points, dtype=float), 10.0)
    assert not f.has.any(), why


def test_no_fillet_with_a_zero_turn_radius_or_at_the_ends():
    points = np.array(ZIGZAG)
    assert not fillets.build(points, 0.0).has.any()
    assert list(fillets.build(points, 10.0).has) == [False, True, True, False]


@settings(max_examples=300, deadline=None)
@given(st.floats(-100.0, 160.0), st.floats(-100.0, 160.0), st.sampled_from([1.0, -1.0]))
@example(40.0, -11.0, -1.0)       # past the exit radius: the foot is the exit point
def test_the_foot_is_the_closest_arc_point_and_the_tangent_is_the_arcs(px, py, side):
    points = _corner(side * math.pi / 2.0)
    f = fillets.build(points, 10.0)
    row = f.rows[1].tolist()
    foot, ahead, to_go = fillets.arc_track(px, py, row)
    centre = np.array(row[:2])
    tangent = np.subtract(ahead, foot)
    assert np.linalg.norm(tangent) == pytest.approx(1.0)
    assert np.linalg.norm(np.subtract(foot[:2], centre)) == pytest.approx(10.0)
    assert abs(np.dot(tangent[:2], np.subtract(foot[:2], centre))) <= 1e-9
    assert 0.0 <= to_go <= 10.0 * math.pi / 2.0 + 1e-9
    sigma = np.linspace(0.0, math.pi / 2.0, 721)
    e0 = row[COL['e0x']] + 1j * row[COL['e0y']]
    arc = (row[0] + 1j * row[1]) + 10.0 * e0 * np.exp(1j * side * sigma)
    radial = (px - row[0]) * row[COL['ax']] + (py - row[1]) * row[COL['ay']]
    if radial >= 0.0:
        # Within the arc's sweep (past the entry radius): no arc point is closer.
        assert math.hypot(px - foot[0], py - foot[1]) <= np.min(
            np.abs(arc - (px + 1j * py))) + 1e-9
    else:
        # Behind the entry radius the foot stays the entry point (MATH.md §9.3).
        assert foot == pytest.approx(tuple(row[COL['tix']:COL['tiz'] + 1]))


def test_entry_and_exit_tangents_are_the_legs():
    points = _corner(math.pi / 2.0)
    row = fillets.build(points, 10.0).rows[1].tolist()
    t_in, t_out = row[COL['tix']:COL['tiz'] + 1], row[COL['tox']:COL['toz'] + 1]
    foot, ahead, to_go = fillets.arc_track(t_in[0], t_in[1], row)
    assert np.allclose(np.subtract(ahead, foot), (1.0, 0.0, 0.0)) and foot == pytest.approx(t_in)
    assert to_go == pytest.approx(10.0 * math.pi / 2.0)
    foot, ahead, to_go = fillets.arc_track(t_out[0], t_out[1], row)
    assert np.allclose(np.subtract(ahead, foot), (0.0, 1.0, 0.0), atol=1e-12)
    assert to_go == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize('turn', [math.pi / 3.0, -math.pi / 3.0, 2.0, -2.0])
@pytest.mark.parametrize('dz', [(0.0, 0.0), (6.0, 6.0), (-4.0, 8.0)],
                         ids=['level', 'dive', 'mixed'])
def test_the_projection_holds_the_ends_and_follows_the_helix_of_any_arc(turn, dz):
    """Entry point behind the arc or at its centre, exit point past it, the helix between."""
    row = fillets.build(_corner(turn, dz=dz), 10.0).rows[1].tolist()
    centre, radius, sweep = np.array(row[:2]), row[COL['radius']], abs(turn)
    t_in = np.array(row[COL['tix']:COL['tiz'] + 1])
    t_out = np.array(row[COL['tox']:COL['toz'] + 1])
    a, b = np.array(row[COL['ax']:COL['ay'] + 1]), np.array(row[COL['bx']:COL['by'] + 1])
    full = math.hypot(radius * sweep, t_out[2] - t_in[2])     # 3-D length of the helix
    for where, expected_foot, expected_to_go in (
            (centre, t_in, full),                              # the centre: no direction
            (t_in[:2] - 5.0 * a, t_in, full),                  # on the leg, before the arc
            (t_out[:2] + 5.0 * b, t_out, 0.0)):                # on the next leg, past it
        foot, _, to_go = fillets.arc_track(where[0], where[1], row)
        np.testing.assert_allclose(foot, expected_foot, atol=1e-9)
        assert to_go == pytest.approx(expected_to_go, abs=1e-9)

    def helix_foot(sigma):
        """Project the point 2 m outside the arc at sigma from the entry radius."""
        e0 = complex(row[COL['e0x']], row[COL['e0y']]) * np.exp(1j * row[COL['sign']] * sigma)
        p = complex(*centre) + (radius + 2.0) * e0
        return fillets.arc_track(p.real, p.imag, row)

    for fraction in (0.25, 0.5, 0.9):
        sigma = fraction * sweep
        foot, ahead, to_go = helix_foot(sigma)
        assert to_go == pytest.approx((1.0 - fraction) * full, rel=1e-12)
        chord = np.subtract(helix_foot(sigma + 1e-5)[0], helix_foot(sigma - 1e-5)[0])
        np.testing.assert_allclose(np.subtract(ahead, foot), chord / np.linalg.norm(chord),
                                   atol=1e-8)


def test_outside_a_starboard_turn_the_law_sees_a_port_cross_track_error():
    """MATH.md §9.3: y_e = lambda (R - |p - C|), positive to starboard of the arc."""
    manager = PathManager(3.0, turn_radius=10.0)
    manager.set_path(_corner(math.pi / 2.0))               # north, then east: starboard
    centre = manager._geometry.fillets.rows[1, :2]
    outside = (centre[0] + 12.0 * math.cos(-0.7), centre[1] + 12.0 * math.sin(-0.7), 10.0)
    progress = manager.update(outside)
    assert progress.turning and progress.segment == 1
    cmd = los.coupled(outside, progress.track_from, progress.track_to, 8.0, 8.0)
    assert cmd.cross_track_error == pytest.approx(-2.0)
    assert cmd.along_track_error == pytest.approx(0.0, abs=1e-12)


# ---------------------------------------------------------------- the path manager


def _fly_the_flown_path(manager, points, spacing=0.05):
    """Step the manager along its own flown path; return the progress at every point."""
    manager.set_path(points, position=points[0])
    polyline = manager.flown_path(spacing)
    dense = [polyline[0]]
    for a, b in zip(polyline[:-1], polyline[1:]):
        # Points between the arc's own (exact) ones only on the straight pieces.
        n = max(1, int(math.ceil(np.linalg.norm(b[:2] - a[:2]) / spacing - 1e-9)))
        dense.extend(a + (b - a) * (i / n) for i in range(1, n + 1))
    return dense, [manager.update(p) for p in dense]


@pytest.mark.parametrize('planar', [False, True])
def test_on_the_flown_path_the_errors_vanish_and_the_distance_to_go_runs_down(planar):
    points = [[0.0, 0.0, 5.0], [60.0, 0.0, 5.0], [60.0, 60.0, 15.0], [0.0, 60.0, 15.0],
              [0.0, 100.0, 15.0]]
    manager = PathManager(3.0, planar=planar, turn_radius=10.0)
    dense, progress = _fly_the_flown_path(manager, points)
    previous = progress[0].distance_to_go
    assert previous == pytest.approx(
        float(np.sum(np.linalg.norm(np.diff(manager.flown_path(0.01), axis=0), axis=1))),
        rel=1e-4) if not planar else True
    for p, pr in zip(dense, progress):
        if pr.state is PathState.COMPLETE:
            break
        cmd = los.coupled(p, pr.track_from, pr.track_to, 8.0, 8.0)
        assert abs(cmd.cross_track_error) <= 1e-6
        assert planar or abs(cmd.vertical_track_error) <= 1e-6
        assert pr.distance_to_go <= previous + 1e-9
        assert previous - pr.distance_to_go <= 0.06     # continuous: <= one step
        previous = pr.distance_to_go
    assert progress[-1].state is PathState.COMPLETE
    turning = [pr.turning for pr in progress]
    assert sum(a != b for a, b in zip(turning, turning[1:])) == 6   # three arcs in and out


def test_the_segment_switches_where_the_fillet_starts_and_x_e_is_continuous_on_it():
    manager = PathManager(3.0, turn_radius=10.0)
    dense, progress = _fly_the_flown_path(manager, ZIGZAG)
    first = next(i for i, pr in enumerate(progress) if pr.segment == 1)
    assert progress[first].switched and progress[first].turning
    assert dense[first][0] == pytest.approx(50.0, abs=0.06)          # T_in: 10 m early
    # Along the fillet x_e grows from s - L to s = 10 m, then carries on along the leg.
    along = [pr.along_track_error for pr in progress if pr.segment == 1]
    assert along[0] == pytest.approx(10.0 - 10.0 * math.pi / 2.0, abs=0.06)
    assert np.all(np.diff(along) > 0.0) and np.max(np.diff(along)) <= 0.06


def test_a_vehicle_that_misses_the_corner_still_switches():
    """Far inside the corner, never near the waypoint or the arc: the half-planes decide."""
    manager = PathManager(3.0, turn_radius=10.0)
    manager.set_path(ZIGZAG, position=ZIGZAG[0])
    segments = [manager.update((x, 30.0, 10.0)).segment for x in np.arange(0.0, 60.0, 0.5)]
    segments += [manager.update((45.0, y, 10.0)).segment for y in np.arange(30.0, 90.0, 0.5)]
    assert segments[0] == 0 and segments[-1] == 2


@pytest.mark.parametrize('turn_deg', [5.0, 10.0, 30.0])
def test_the_distance_to_go_is_the_legs_less_the_tangent_lengths_plus_the_arc(turn_deg):
    """MATH.md §9.2: s = R tan(dchi / 2) off each leg, R dchi on; below 1 m (shallow) too."""
    turn = math.radians(turn_deg)
    manager = PathManager(3.0, turn_radius=10.0)
    points = _corner(turn)
    manager.set_path(points, position=points[0])
    s = 10.0 * math.tan(turn / 2.0)
    expected = 100.0 - 2.0 * s + 10.0 * turn
    assert manager.update(points[0]).distance_to_go == pytest.approx(expected, abs=1e-9)


@pytest.mark.parametrize('corners', [10, 11, 13])
def test_each_reduced_fillet_is_reported_up_to_ten_and_the_rest_counted(corners):
    """A zigzag of 4 m legs under a 10 m turn radius: every corner's fillet is reduced."""
    points = [[4.0 * i, 2.0 * (i % 2), 5.0] for i in range(corners + 2)]
    manager = PathManager(1.0, turn_radius=10.0)
    warnings = manager.set_path(points, position=points[0])
    reduced = [w for w in warnings if 'fillet radius reduced' in w]
    assert len(reduced) == min(corners, 10)
    rest = [w for w in warnings if w.endswith('more fillet(s) with a reduced radius')]
    assert rest == ([f'{corners - 10} more fillet(s) with a reduced radius']
                    if corners > 10 else [])


@pytest.mark.parametrize('corner', [math.pi / 2.0, -math.pi / 3.0, 0.4])
def test_the_fillet_begins_on_its_entry_point_itself(corner):
    """MATH.md §9.4: the arc starts where (p - T_in) . u_h >= 0; its boundary belongs to it."""
    manager = PathManager(3.0, turn_radius=10.0)
    manager.set_path(_corner(corner))
    row = manager._geometry.fillets.rows[1]
    entry = (row[COL['tix']], row[COL['tiy']], row[COL['tiz']])
    before = np.subtract(entry, (1e-3 * row[COL['ax']], 1e-3 * row[COL['ay']], 0.0))
    assert not manager.update(before).turning
    progress = manager.update(entry)
    assert progress.turning and progress.segment == 1 and progress.switched


@pytest.mark.parametrize('end', [(0.0, 0.0, 5.0), (0.0, 0.1, 5.0), (0.0, -1e-9, 5.0)])
def test_reversed_legs_keep_a_sharp_corner_that_switches_along_the_track(end):
    manager = PathManager(3.0, turn_radius=10.0)
    manager.set_path([[0.0, 0.0, 5.0], [50.0, 0.0, 5.0], end])
    assert manager.update((46.0, 0.0, 5.0)).segment == 0
    progress = manager.update((47.5, 1.0, 5.0))         # x_e >= l - R
    assert progress.segment == 1 and progress.switched and not progress.turning
    # Heading back along the reversed leg, on it or beside it: a finite command.
    for y in (0.0, 1.0, -1.0):
        cmd = los.coupled((47.5, y, 5.0), progress.track_from, progress.track_to, 8.0, 8.0,
                          (1.5, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0))
        assert all(math.isfinite(c) for c in cmd.quaternion)
        assert abs(abs(cmd.psi_d) - math.pi) < 0.2


def test_a_new_turn_radius_rounds_the_current_path_and_keeps_the_segment():
    manager = PathManager(3.0)
    manager.set_path(ZIGZAG, position=ZIGZAG[0])
    manager.update((52.0, 0.5, 10.0))
    assert manager.segment == 0 and not manager.progress.turning
    manager.turn_radius = 10.0
    progress = manager.update((52.0, 0.5, 10.0))
    assert progress.segment == 1 and progress.turning
    with pytest.raises(ValueError, match='turn radius'):
        manager.turn_radius = -1.0


def test_a_start_inside_a_fillet_follows_the_fillet():
    manager = PathManager(3.0, turn_radius=10.0)
    manager.set_path(ZIGZAG, position=(58.0, 4.0, 10.0))
    assert manager.segment == 1 and manager.progress.turning


def test_reduced_fillets_are_named_in_a_warning():
    manager = PathManager(3.0, turn_radius=40.0)
    warnings = manager.set_path(ZIGZAG)
    assert len(warnings) == 2 and 'fillet radius reduced to' in warnings[0]
    assert '[60.0, 0.0, 10.0]' in warnings[0]


def test_the_flown_path_polyline_is_fine_on_the_arcs_and_ends_on_the_waypoints():
    manager = PathManager(3.0, turn_radius=10.0)
    manager.set_path(ZIGZAG)
    line = manager.flown_path(0.5)
    assert np.array_equal(line[0], ZIGZAG[0]) and np.array_equal(line[-1], ZIGZAG[-1])
    steps = np.linalg.norm(np.diff(line, axis=0), axis=1)
    # Two straight pieces per leg at most, the rest arc points at most 0.5 m apart.
    assert np.sum(steps > 0.5 + 1e-9) == 3
    assert PathManager(3.0).flown_path().shape == (0, 3)
    with pytest.raises(ValueError, match='spacing'):
        manager.flown_path(0.0)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.floats(-200, 200), st.floats(-200, 200), st.floats(0, 50)),
                min_size=3, max_size=6),
       st.floats(0.0, 40.0),
       st.lists(st.tuples(st.floats(-300, 300), st.floats(-300, 300), st.floats(-20, 70)),
                min_size=1, max_size=30))
def test_any_path_and_any_positions_give_finite_progress_and_commands(
        points, radius, positions):
    guidance = Guidance(GuidanceConfig(turn_radius=radius, acceptance_radius=0.5))
    try:
        guidance.set_path(points)
    except ValueError:
        return                                        # segments shorter than R
    for t, p in enumerate(positions):
        out = guidance.step(p, (1.5, 0.1, 0.0), None, float(t))
        assert all(math.isfinite(c) for c in out.quaternion)
        assert math.isfinite(out.cross_track_error) and math.isfinite(out.along_track_error)
        assert out.distance_to_go >= 0.0
        assert math.dist(out.track_from, out.track_to) > 0.0
