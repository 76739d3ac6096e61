"""
Property tests of the quaternion LOS laws (quatlos_ros.guidance.los, MATH.md §2–§5).

Conventions checked here (MATH.md §1–§2): NED, y_e > 0 with the vehicle to starboard of
the path, z_e > 0 with the vehicle below it, pitch positive nose up.
"""

import math

from hypothesis import assume, given, settings, strategies as st
import numpy as np
import pytest

from quatlos_ros.guidance import los
from quatlos_ros.guidance import quaternion as quat

SETTINGS = settings(max_examples=300, deadline=None)

coordinate = st.floats(-1e6, 1e6, allow_nan=False)
small = st.floats(-1e4, 1e4, allow_nan=False)
huge_offset = st.sampled_from([0.0, 1e-9, 1.0, 1e6, -1e6, 1e12, -1e12])
lookahead = st.one_of(st.floats(1e-9, 1e4), st.sampled_from([1e-9, 1e-6, 1e-3]))
unit_quaternion = st.tuples(*[st.floats(-1.0, 1.0)] * 4).filter(
    lambda q: sum(c * c for c in q) > 1e-6).map(lambda q: quat.normalize(q))
velocity = st.one_of(st.none(), st.tuples(*[st.floats(-5.0, 5.0)] * 3),
                     st.just((0.0, 0.0, 0.0)), st.just((1e-3, 0.0, 1e-3)))
attitude = st.one_of(st.none(), unit_quaternion)


@st.composite
def segments(draw, coordinates=coordinate, vertical=None):
    """Draw (wp_from, wp_to) with a non-zero length; sometimes exactly vertical."""
    wp_from = draw(st.tuples(coordinates, coordinates, coordinates))
    if vertical is None:
        vertical = draw(st.booleans()) and draw(st.booleans())
    if vertical:
        dz = draw(st.floats(1e-3, 1e4)) * draw(st.sampled_from([-1.0, 1.0]))
        d = (0.0, 0.0, dz)
    else:
        d = draw(st.tuples(*[st.floats(-1e4, 1e4)] * 3))
        assume(math.hypot(d[0], d[1]) > 1e-3)
    return wp_from, tuple(a + b for a, b in zip(wp_from, d))


def _assert_valid(cmd):
    q = cmd.quaternion
    assert all(math.isfinite(c) for c in q)
    assert abs(quat.norm(q) - 1.0) <= 1e-12
    assert q[0] >= 0.0
    for value in (cmd.along_track_error, cmd.cross_track_error, cmd.vertical_track_error,
                  *cmd.los_point):
        assert math.isfinite(value)


def _all_laws(position, wp_from, wp_to, delta_h, delta_v, vel, att):
    return {
        'horizontal': los.horizontal(position, wp_from, wp_to, delta_h, vel),
        'vertical': los.vertical(position, wp_from, wp_to, delta_v, vel),
        'coupled': los.coupled(position, wp_from, wp_to, delta_h, delta_v, vel, att),
    }


def _azimuth_elevation(wp_from, wp_to):
    d = np.subtract(wp_to, wp_from)
    return math.atan2(d[1], d[0]), math.atan2(-d[2], math.hypot(d[0], d[1]))


def _wrap(angle):
    return math.atan2(math.sin(angle), math.cos(angle))


# ---------------------------------------------------------------------------------------
# always a valid attitude


@SETTINGS
@given(segments(), st.tuples(coordinate, coordinate, coordinate), lookahead, lookahead,
       velocity, attitude)
def test_every_law_gives_a_finite_unit_quaternion(segment, offset, delta_h, delta_v, vel,
                                                  att):
    wp_from, wp_to = segment
    position = tuple(a + b for a, b in zip(wp_from, offset))
    for cmd in _all_laws(position, wp_from, wp_to, delta_h, delta_v, vel, att).values():
        _assert_valid(cmd)


@SETTINGS
@given(segments(), huge_offset, huge_offset, huge_offset, lookahead, velocity, attitude)
def test_huge_offsets_stay_finite_and_unit(segment, ox, oy, oz, delta, vel, att):
    wp_from, wp_to = segment
    position = (wp_from[0] + ox, wp_from[1] + oy, wp_from[2] + oz)
    for cmd in _all_laws(position, wp_from, wp_to, delta, delta, vel, att).values():
        _assert_valid(cmd)


@SETTINGS
@given(segments(vertical=True), st.tuples(small, small, small), lookahead, velocity,
       attitude)
def test_vertical_segments_stay_finite_and_unit(segment, offset, delta, vel, att):
    wp_from, wp_to = segment
    position = tuple(a + b for a, b in zip(wp_from, offset))
    for cmd in _all_laws(position, wp_from, wp_to, delta, delta, vel, att).values():
        _assert_valid(cmd)


@SETTINGS
@given(segments(), st.sampled_from([0.0, 1.0]), lookahead, velocity, attitude)
def test_vehicle_at_a_waypoint_gives_zero_track_errors(segment, t, delta, vel, att):
    wp_from, wp_to = segment
    position = wp_from if t == 0.0 else wp_to
    length = math.dist(wp_from, wp_to)
    scale = 1e-12 * (1.0 + max(abs(c) for c in wp_from + wp_to))
    cmd = los.coupled(position, wp_from, wp_to, delta, delta, vel, att)
    _assert_valid(cmd)
    assert cmd.along_track_error == pytest.approx(t * length, abs=scale)
    assert abs(cmd.cross_track_error) <= scale
    assert abs(cmd.vertical_track_error) <= scale
    if t == 0.0:
        assert cmd.along_track_error == 0.0 and cmd.cross_track_error == 0.0
        assert cmd.vertical_track_error == 0.0


# ---------------------------------------------------------------------------------------
# on-path equilibrium


@SETTINGS
@given(segments(coordinates=small, vertical=False), st.floats(-2.0, 3.0),
       st.floats(1.0, 100.0), st.floats(1.0, 100.0), st.floats(0.0, 3.0), attitude)
def test_on_path_with_zero_sideslip_points_along_the_path(segment, t, delta_h, delta_v,
                                                          surge, att):
    wp_from, wp_to = segment
    position = tuple(a + t * (b - a) for a, b in zip(wp_from, wp_to))
    azimuth, elevation = _azimuth_elevation(wp_from, wp_to)
    vel = (surge, 0.0, 0.0) if surge > 0.0 else None  # beta = alpha = 0
    expected = quat.from_yaw_pitch(azimuth, elevation)

    coupled = los.coupled(position, wp_from, wp_to, delta_h, delta_v, vel, att)
    assert _sign_free(coupled.quaternion, expected) <= 1e-9
    if abs(elevation) < 1.5:  # away from gimbal lock the extracted angles are defined
        assert abs(_wrap(coupled.psi_d - azimuth)) <= 1e-9
    assert coupled.theta_d == pytest.approx(elevation, abs=1e-9)
    assert coupled.path_azimuth == pytest.approx(azimuth, abs=1e-12)
    assert coupled.path_elevation == pytest.approx(elevation, abs=1e-12)

    horizontal = los.horizontal(position, wp_from, wp_to, delta_h, vel)
    assert abs(_wrap(horizontal.psi_d - azimuth)) <= 1e-9
    assert horizontal.theta_d == 0.0

    vertical = los.vertical(position, wp_from, wp_to, delta_v, vel)
    assert _sign_free(vertical.quaternion, expected) <= 1e-9
    assert vertical.theta_d == pytest.approx(elevation, abs=1e-9)


def _sign_free(p, q):
    return min(max(abs(a - b) for a, b in zip(p, q)), max(abs(a + b) for a, b in zip(p, q)))


@pytest.mark.parametrize('direction', [-1.0, 1.0], ids=['segment-up', 'segment-down'])
@pytest.mark.parametrize('t', [0.0, 0.3, 1.0, 2.5])
@pytest.mark.parametrize('att', [None, quat.from_yaw_pitch(2.0, 0.1)], ids=['level', 'yawed'])
def test_vertical_segment_on_the_line_points_the_nose_along_it(direction, t, att):
    wp_from = (12.0, -7.0, 30.0)
    wp_to = (12.0, -7.0, 30.0 + direction * 25.0)
    position = (12.0, -7.0, 30.0 + t * direction * 25.0)
    cmd = los.coupled(position, wp_from, wp_to, 5.0, 5.0, None, att)
    _assert_valid(cmd)
    nose = quat.rotate(cmd.quaternion, (1.0, 0.0, 0.0))
    np.testing.assert_allclose(nose, (0.0, 0.0, direction), atol=1e-12)  # NED: +z is down
    assert quat.pitch(cmd.quaternion) == pytest.approx(-direction * math.pi / 2, abs=1e-6)
    vertical = los.vertical(position, wp_from, wp_to, 5.0, None, attitude=att)
    np.testing.assert_allclose(quat.rotate(vertical.quaternion, (1.0, 0.0, 0.0)),
                               (0.0, 0.0, direction), atol=1e-12)


# ---------------------------------------------------------------------------------------
# signs: turn and pitch toward the path


@SETTINGS
@given(st.floats(-1e3, 1e3), st.floats(1e-3, 1e3), st.floats(0.5, 50.0),
       st.floats(-50.0, 50.0))
def test_starboard_of_a_north_going_segment_turns_to_port(x, offset, delta, depth):
    wp_from, wp_to = (0.0, 0.0, 10.0), (100.0, 0.0, 10.0)
    starboard = los.coupled((x, offset, depth), wp_from, wp_to, delta, delta)
    assert starboard.cross_track_error == pytest.approx(offset)
    assert starboard.cross_track_error > 0.0
    assert starboard.psi_d < 0.0
    port = los.coupled((x, -offset, depth), wp_from, wp_to, delta, delta)
    assert port.cross_track_error < 0.0 and port.psi_d > 0.0
    assert port.psi_d == pytest.approx(-starboard.psi_d, abs=1e-12)
    horizontal = los.horizontal((x, offset, depth), wp_from, wp_to, delta)
    assert horizontal.cross_track_error > 0.0 and horizontal.psi_d < 0.0
    assert horizontal.psi_d == pytest.approx(math.atan(-offset / delta), abs=1e-12)


@SETTINGS
@given(st.floats(-math.pi, math.pi), st.floats(-1e3, 1e3), st.floats(1e-3, 1e3),
       st.floats(0.5, 50.0))
def test_any_azimuth_vehicle_to_starboard_turns_toward_the_path(azimuth, along, offset,
                                                                delta):
    c, s = math.cos(azimuth), math.sin(azimuth)
    wp_from, wp_to = (5.0, -3.0, 0.0), (5.0 + 100.0 * c, -3.0 + 100.0 * s, 0.0)
    position = (5.0 + along * c - offset * s, -3.0 + along * s + offset * c, 0.0)
    cmd = los.horizontal(position, wp_from, wp_to, delta)
    assert cmd.cross_track_error > 0.0
    turn = _wrap(cmd.psi_d - azimuth)
    assert -math.pi / 2 < turn < 0.0
    assert turn == pytest.approx(math.atan(-offset / delta), abs=1e-9)


@SETTINGS
@given(st.floats(-1e3, 1e3), st.floats(1e-3, 1e3), st.floats(0.5, 50.0),
       st.floats(-50.0, 50.0), st.floats(-math.pi, math.pi))
def test_below_a_level_segment_pitches_nose_up(x, below, delta, y, azimuth):
    c, s = math.cos(azimuth), math.sin(azimuth)
    wp_from, wp_to = (0.0, 0.0, 20.0), (100.0 * c, 100.0 * s, 20.0)
    position = (x * c, x * s, 20.0 + below)
    for cmd in (los.coupled(position, wp_from, wp_to, 10.0, delta),
                los.vertical(position, wp_from, wp_to, delta)):
        assert cmd.vertical_track_error == pytest.approx(below)
        assert cmd.vertical_track_error > 0.0
        assert cmd.theta_d > 0.0
        assert cmd.theta_d == pytest.approx(math.atan(below / delta), abs=1e-9)
    above = (x * c, x * s, 20.0 - below)
    for cmd in (los.coupled(above, wp_from, wp_to, 10.0, delta),
                los.vertical(above, wp_from, wp_to, delta)):
        assert cmd.vertical_track_error < 0.0 and cmd.theta_d < 0.0


def test_positive_pitch_points_the_nose_up_in_ned():
    cmd = los.vertical((0.0, 0.0, 30.0), (0.0, 0.0, 20.0), (100.0, 0.0, 20.0), 10.0)
    nose = quat.rotate(cmd.quaternion, (1.0, 0.0, 0.0))
    assert nose[2] < 0.0  # below the path: the nose points up, toward smaller depth


# ---------------------------------------------------------------------------------------
# the horizontal law is horizontal


@SETTINGS
@given(segments(), st.tuples(coordinate, coordinate, coordinate), lookahead, velocity)
def test_horizontal_law_has_zero_vertical_error_and_zero_pitch(segment, offset, delta,
                                                               vel):
    wp_from, wp_to = segment
    position = tuple(a + b for a, b in zip(wp_from, offset))
    cmd = los.horizontal(position, wp_from, wp_to, delta, vel)
    _assert_valid(cmd)
    assert cmd.vertical_track_error == 0.0
    assert cmd.quaternion[1] == 0.0 and cmd.quaternion[2] == 0.0
    assert quat.pitch(cmd.quaternion) == 0.0
    assert quat.roll(cmd.quaternion) == 0.0
    assert cmd.angle_of_attack == 0.0


@SETTINGS
@given(segments(vertical=False), st.tuples(small, small, small), st.floats(1.0, 100.0),
       st.floats(-1e3, 1e3))
def test_horizontal_law_ignores_depth(segment, offset, delta, dz):
    wp_from, wp_to = segment
    position = tuple(a + b for a, b in zip(wp_from, offset))
    shifted = (position[0], position[1], position[2] + dz)
    a = los.horizontal(position, wp_from, wp_to, delta)
    b = los.horizontal(shifted, wp_from, wp_to, delta)
    assert a.quaternion == b.quaternion
    assert a.cross_track_error == b.cross_track_error


# ---------------------------------------------------------------------------------------
# compensation


@SETTINGS
@given(st.floats(0.2, 3.0), st.floats(-1.0, 1.0), st.floats(-1.0, 1.0))
def test_sideslip_compensation_turns_the_nose_against_the_drift(u, v, w):
    """On the path, with sway v, heading psi_d = pi_h - beta keeps the course on the path."""
    wp_from, wp_to = (0.0, 0.0, 10.0), (100.0, 0.0, 10.0)
    cmd = los.coupled((30.0, 0.0, 10.0), wp_from, wp_to, 8.0, 8.0, (u, v, w))
    beta = math.atan2(v, u)
    alpha = math.atan2(w, u)
    assert cmd.sideslip == pytest.approx(beta, abs=1e-12)
    assert cmd.angle_of_attack == pytest.approx(alpha, abs=1e-12)
    assert cmd.psi_d == pytest.approx(-beta, abs=1e-9)
    assert cmd.theta_d == pytest.approx(alpha, abs=1e-9)


def test_below_min_speed_no_compensation():
    args = ((30.0, 2.0, 12.0), (0.0, 0.0, 10.0), (100.0, 0.0, 10.0), 8.0, 8.0)
    slow = los.coupled(*args, (0.01, 0.03, 0.02))
    still = los.coupled(*args, (0.0, 0.0, 0.0))
    plain = los.coupled(*args)
    assert slow.quaternion == plain.quaternion == still.quaternion
    assert slow.sideslip == 0.0 and slow.angle_of_attack == 0.0


@pytest.mark.parametrize('bad', [0.0, -1.0, float('nan'), float('inf')])
def test_lookahead_must_be_finite_and_positive(bad):
    args = ((1.0, 2.0, 3.0), (0.0, 0.0, 0.0), (10.0, 0.0, 0.0))
    with pytest.raises(ValueError):
        los.horizontal(*args, bad)
    with pytest.raises(ValueError):
        los.vertical(*args, bad)
    with pytest.raises(ValueError):
        los.coupled(*args, bad, 5.0)
    with pytest.raises(ValueError):
        los.coupled(*args, 5.0, bad)


def test_degenerate_segment_is_an_error():
    with pytest.raises(ValueError):
        los.coupled((1.0, 2.0, 3.0), (4.0, 4.0, 4.0), (4.0, 4.0, 4.0), 5.0, 5.0)


def test_heading_south_on_the_line_is_the_exact_half_turn_in_every_form():
    # psi_d = pi is in (-pi, pi]: its half angle is +pi/2, so q_d = (0, 0, 0, 1), the same
    # sign in every law and form (MATH.md §5.3).
    position, wp_from, wp_to = (50.0, 0.0, 5.0), (100.0, 0.0, 5.0), (0.0, 0.0, 5.0)
    rows = np.array([position])
    for q in (los.coupled(position, wp_from, wp_to, 8.0, 8.0).quaternion,
              los.horizontal(position, wp_from, wp_to, 8.0).quaternion,
              los.vertical(position, wp_from, wp_to, 8.0).quaternion,
              los.coupled_batch(rows, wp_from, wp_to, 8.0, 8.0).quaternion[0],
              los.horizontal_batch(rows, wp_from, wp_to, 8.0).quaternion[0],
              los.vertical_batch(rows, wp_from, wp_to, 8.0).quaternion[0]):
        assert tuple(q) == pytest.approx((0.0, 0.0, 0.0, 1.0), abs=1e-15)


def test_every_law_returns_a_quaternion_unit_to_within_rounding():
    # The final normalisation leaves |q|^2 = 1 to 2.5 eps (the squares summed exactly);
    # a normalisation that only nearly divides by the norm leaves up to 4.5 eps.
    rng = np.random.default_rng(23)
    eps = np.finfo(float).eps
    for _ in range(10_000):
        p, a = rng.normal(0.0, 50.0, 3), rng.normal(0.0, 50.0, 3)
        b = a + rng.normal(0.0, 50.0, 3)
        v = rng.normal(0.0, 1.0, 3)
        att = quat.normalize(rng.normal(0.0, 1.0, 4))
        d_h, d_v = rng.uniform(1.0, 20.0, 2)
        for cmd in (los.coupled(p, a, b, d_h, d_v, v, att),
                    los.horizontal(p, a, b, d_h, v), los.vertical(p, a, b, d_v, v)):
            assert abs(math.fsum(c * c for c in cmd.quaternion) - 1.0) <= 2.5 * eps


def test_pitch_pi_is_the_exact_half_turn_about_starboard():
    # On a climbing vertical line with pure heave: theta_d = pi_v + alpha = 90 + 90 deg,
    # whose half angle is +pi/2 (a in (-pi, pi]): q_d = q_y(pi) = (0, 0, 1, 0) facing north.
    cmd = los.coupled((0.0, 0.0, 5.0), (0.0, 0.0, 10.0), (0.0, 0.0, 0.0), 8.0, 8.0,
                      (0.0, 0.0, 1.0))
    assert cmd.quaternion == pytest.approx((0.0, 0.0, 1.0, 0.0), abs=1e-15)


@pytest.mark.parametrize('azimuth', [0.3, -2.4])
def test_the_horizontal_law_reports_a_level_path_direction(azimuth):
    end = (40.0 * math.cos(azimuth), 40.0 * math.sin(azimuth), 25.0)   # a diving segment
    cmd = los.horizontal((3.0, 4.0, 5.0), (0.0, 0.0, 0.0), end, 8.0)
    assert cmd.path_direction == pytest.approx((math.cos(azimuth), math.sin(azimuth), 0.0),
                                               abs=1e-15)
    assert cmd.path_elevation == 0.0
