"""
The diagnostics and marker builders of the nodes, as messages (no DDS, no node).

The published key strings are an interface (bags, dashboards, the demo): they are pinned
here once, literally; everything else reads them through the constants.
"""

import math

import numpy as np
import pytest

pytest.importorskip('rclpy')

from builtin_interfaces.msg import Time  # noqa: E402, I100 (after the importorskip)
from diagnostic_msgs.msg import DiagnosticStatus  # noqa: E402
from visualization_msgs.msg import Marker  # noqa: E402

from quatlos_ros.guidance import Guidance  # noqa: E402, I100
from quatlos_ros.guidance import GuidanceConfig  # noqa: E402
from quatlos_ros.guidance.estimators import DriftEstimate  # noqa: E402
from quatlos_ros.ros import diagnostics as diag  # noqa: E402
from quatlos_ros.ros import markers  # noqa: E402

pytestmark = pytest.mark.ros

GUIDANCE_KEYS = ['state', 'path state', 'output', 'active segment', 'num segments',
                 'distance to go', 'last rejection reason', 'accepted paths',
                 'rejected paths', 'rejected odometry', 'last odometry rejection reason',
                 'out-of-order odometry', 'callback errors', 'last parameter refusal',
                 'odometry age', 'law', 'crab angle estimate', 'vertical drift estimate',
                 'cross-track integral', 'vertical-track integral']
SIMULATOR_KEYS = ['sim_time', 'real_time_factor', 'lockstep', 'holding', 'lockstep_timeouts',
                  'rejected_attitudes', 'rejected_surges', 'dropped_answers',
                  'odometry_published', 'callback_errors', 'pitch_limited', 'last_rejection',
                  'plant', 'odometry_velocity']
SATURATION_KEYS = ['thrust_saturated', 'rudder_saturated', 'stern_plane_saturated',
                   'thrust_saturated_steps', 'rudder_saturated_steps',
                   'stern_plane_saturated_steps']


def _values(status):
    return {kv.key: kv.value for kv in status.values}


def _following():
    g = Guidance(GuidanceConfig(turn_radius=0.0))
    g.set_path([[0.0, 0.0, 0.0], [60.0, 0.0, 0.0], [60.0, 60.0, 0.0]])
    out = g.step((5.0, 2.0, 1.0), (1.5, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0))
    return g, out


def test_guidance_status_publishes_the_same_keys_in_the_same_order():
    g, out = _following()
    report = diag.GuidanceReport(state='following', path_state='following', enabled=True,
                                 progress=g.progress, odometry_age=0.25, last_output=out)
    status = diag.guidance_status(report, '/auv1/guidance')
    keys = GUIDANCE_KEYS + ['cross-track error', 'vertical-track error', 'on fillet']
    assert [kv.key for kv in status.values] == keys
    assert (status.name, status.hardware_id) == ('quatlos_ros: guidance', '/auv1/guidance')
    values = _values(status)
    assert (values[diag.GUIDANCE_ACTIVE_SEGMENT], values[diag.GUIDANCE_NUM_SEGMENTS]) == (
        '0', '2')
    assert values[diag.GUIDANCE_ODOMETRY_AGE] == '0.250'
    assert values[diag.GUIDANCE_CROSS_TRACK_ERROR] == f'{out.cross_track_error:.3f}'
    assert values[diag.GUIDANCE_ON_FILLET] == 'false'
    assert status.level == DiagnosticStatus.OK and status.message == 'following'


def test_guidance_status_carries_the_law_and_its_estimator_states():
    estimate = DriftEstimate(beta_hat=0.125, alpha_hat=-0.0625, y_int=3.5, z_int=-1.25)
    report = diag.GuidanceReport('following', 'following', True, law='alos',
                                 drift_estimate=estimate)
    values = _values(diag.guidance_status(report, '/guidance'))
    assert values[diag.GUIDANCE_LAW] == 'alos'
    assert [float(values[k]) for k in (
        diag.GUIDANCE_CRAB_ANGLE_ESTIMATE, diag.GUIDANCE_VERTICAL_DRIFT_ESTIMATE,
        diag.GUIDANCE_CROSS_TRACK_INTEGRAL, diag.GUIDANCE_VERTICAL_TRACK_INTEGRAL)] == list(
        estimate)


def test_guidance_status_without_path_or_odometry_leaves_the_values_empty():
    status = diag.guidance_status(diag.GuidanceReport('idle', 'idle', True), '/guidance')
    values = _values(status)
    assert [kv.key for kv in status.values] == GUIDANCE_KEYS
    assert values[diag.GUIDANCE_ACTIVE_SEGMENT] == '' and values[
        diag.GUIDANCE_NUM_SEGMENTS] == '0'
    assert values[diag.GUIDANCE_ODOMETRY_AGE] == ''


@pytest.mark.parametrize('state, enabled, since, level, message', [
    ('following', True, math.inf, DiagnosticStatus.OK, 'following'),
    ('following', False, math.inf, DiagnosticStatus.OK, 'following, output paused'),
    (diag.STATE_STALE, True, math.inf, DiagnosticStatus.WARN, 'odometry stale: no output'),
    ('idle', True, 3.0, DiagnosticStatus.WARN, 'idle; rejected path: too_few: one pose'),
    ('idle', True, diag.REJECTION_WARN_DURATION, DiagnosticStatus.OK, 'idle'),
])
def test_guidance_level_and_message(state, enabled, since, level, message):
    report = diag.GuidanceReport(state, 'idle', enabled, last_rejection='too_few: one pose',
                                 seconds_since_rejection=since)
    status = diag.guidance_status(report, '/guidance')
    assert (status.level, status.message) == (level, message)


def test_simulator_status_publishes_the_same_keys_and_warns_on_timeouts_or_rejections():
    report = diag.SimulatorReport(12.5, 3.0, lockstep=True, holding=False,
                                  counters={diag.SIMULATOR_DROPPED_ANSWERS: 4})
    status = diag.simulator_status(report, '/auv1/auv_simulator')
    assert [kv.key for kv in status.values] == SIMULATOR_KEYS
    assert status.name == '/auv1/auv_simulator: simulator'
    assert status.name == diag.simulator_status_name('/auv1/auv_simulator')
    values = _values(status)
    assert values[diag.SIMULATOR_SIM_TIME] == '12.500'
    assert values[diag.SIMULATOR_DROPPED_ANSWERS] == '4'
    assert values[diag.SIMULATOR_LOCKSTEP_TIMEOUTS] == '0'
    assert (status.level, status.message) == (DiagnosticStatus.OK, 'lockstep: running')
    for counter in (diag.SIMULATOR_LOCKSTEP_TIMEOUTS, diag.SIMULATOR_REJECTED_ATTITUDES):
        warned = diag.simulator_status(diag.SimulatorReport(
            0.0, 0.0, lockstep=False, holding=True, counters={counter: 1}), '/s')
        assert warned.level == DiagnosticStatus.WARN and warned.message == 'running'
        assert _values(warned)[diag.SIMULATOR_HOLDING] == 'false'


def test_simulator_status_reports_the_plant_and_each_actuator_at_its_stop():
    report = diag.SimulatorReport(1.0, 1.0, False, False, plant='mss_remus100',
                                  odometry_velocity='water',
                                  saturated=(False, True, False),
                                  saturation_steps=(0, 17, 3))
    status = diag.simulator_status(report, '/s')
    assert [kv.key for kv in status.values] == SIMULATOR_KEYS + SATURATION_KEYS
    values = _values(status)
    assert (values[diag.SIMULATOR_PLANT], values[diag.SIMULATOR_ODOMETRY_VELOCITY]) == (
        'mss_remus100', 'water')
    assert [values[k] for k in diag.SIMULATOR_SATURATED] == ['false', 'true', 'false']
    assert [values[k] for k in diag.SIMULATOR_SATURATED_STEPS] == ['0', '17', '3']
    assert status.level == DiagnosticStatus.OK      # a fin at its stop is no fault


def test_simulator_status_while_holding():
    status = diag.simulator_status(diag.SimulatorReport(0.0, 0.0, True, True), '/s')
    assert _values(status)[diag.SIMULATOR_HOLDING] == 'true'
    assert status.message.startswith('lockstep: holding')


def test_every_guidance_value_is_its_report_field():
    """Each counter its own number, each flag both ways: no value stands in for another."""
    g, out = _following()
    report = diag.GuidanceReport(
        state='following', path_state='following', enabled=False, progress=g.progress,
        accepted_paths=3, rejected_paths=5, last_rejection='too_few: one pose',
        rejected_odometry=7, last_odometry_rejection='speed', out_of_order_odometry=11,
        callback_errors=13, last_parameter_refusal='lookahead', odometry_age=0.5,
        last_output=out._replace(turning=True), law='los')
    values = _values(diag.guidance_status(report, '/guidance'))
    assert {k: values[k] for k in (
        diag.GUIDANCE_OUTPUT, diag.GUIDANCE_ACCEPTED_PATHS, diag.GUIDANCE_REJECTED_PATHS,
        diag.GUIDANCE_LAST_REJECTION_REASON, diag.GUIDANCE_REJECTED_ODOMETRY,
        diag.GUIDANCE_LAST_ODOMETRY_REJECTION_REASON, diag.GUIDANCE_OUT_OF_ORDER_ODOMETRY,
        diag.GUIDANCE_CALLBACK_ERRORS, diag.GUIDANCE_LAST_PARAMETER_REFUSAL,
        diag.GUIDANCE_ON_FILLET, diag.GUIDANCE_DISTANCE_TO_GO)} == {
        diag.GUIDANCE_OUTPUT: 'paused', diag.GUIDANCE_ACCEPTED_PATHS: '3',
        diag.GUIDANCE_REJECTED_PATHS: '5',
        diag.GUIDANCE_LAST_REJECTION_REASON: 'too_few: one pose',
        diag.GUIDANCE_REJECTED_ODOMETRY: '7',
        diag.GUIDANCE_LAST_ODOMETRY_REJECTION_REASON: 'speed',
        diag.GUIDANCE_OUT_OF_ORDER_ODOMETRY: '11', diag.GUIDANCE_CALLBACK_ERRORS: '13',
        diag.GUIDANCE_LAST_PARAMETER_REFUSAL: 'lookahead', diag.GUIDANCE_ON_FILLET: 'true',
        diag.GUIDANCE_DISTANCE_TO_GO: f'{g.progress.distance_to_go:.3f}'}
    enabled = diag.guidance_status(diag.GuidanceReport('idle', 'idle', True), '/guidance')
    assert _values(enabled)[diag.GUIDANCE_OUTPUT] == 'enabled'
    assert _values(enabled)[diag.GUIDANCE_DISTANCE_TO_GO] == ''


def test_every_simulator_value_is_its_report_field():
    counters = {name: 2 + i for i, name in enumerate(diag.SIMULATOR_COUNTERS)}
    report = diag.SimulatorReport(1.0, 2.0, lockstep=True, holding=False, pitch_limited=True,
                                  last_rejection='not unit', counters=counters)
    values = _values(diag.simulator_status(report, '/s'))
    assert {name: values[name] for name in diag.SIMULATOR_COUNTERS} == {
        name: str(n) for name, n in counters.items()}
    assert (values[diag.SIMULATOR_LOCKSTEP], values[diag.SIMULATOR_PITCH_LIMITED],
            values[diag.SIMULATOR_LAST_REJECTION]) == ('true', 'true', 'not unit')
    free = _values(diag.simulator_status(diag.SimulatorReport(1.0, 2.0, False, False), '/s'))
    assert (free[diag.SIMULATOR_LOCKSTEP], free[diag.SIMULATOR_PITCH_LIMITED]) == (
        'false', 'false')


# ----------------------------------------------------------------------------- markers

def test_path_markers_show_the_line_and_the_acceptance_spheres():
    waypoints = np.array([[0.0, 0.0, 0.0], [60.0, 0.0, 6.0], [60.0, 60.0, 6.0]])
    line, spheres = markers.path_markers(waypoints, 'world_ned', 3.0).markers
    assert (line.ns, line.type, spheres.ns, spheres.type) == (
        'path', Marker.LINE_STRIP, 'waypoints', Marker.SPHERE_LIST)
    assert [(p.x, p.y, p.z) for p in line.points] == [tuple(w) for w in waypoints]
    assert spheres.scale.x == spheres.scale.y == spheres.scale.z == 6.0
    assert line.header.frame_id == spheres.header.frame_id == 'world_ned'
    assert line.header.stamp == Time()


def test_path_markers_draw_the_flown_path_and_keep_the_spheres_on_the_waypoints():
    waypoints = np.array([[0.0, 0.0, 0.0], [60.0, 0.0, 6.0], [60.0, 60.0, 6.0]])
    g = Guidance(GuidanceConfig(turn_radius=10.0))
    g.set_path(waypoints, position=waypoints[0])
    flown = g.flown_path()
    line, spheres = markers.path_markers(waypoints, 'world_ned', 3.0, flown).markers
    assert [(p.x, p.y, p.z) for p in line.points] == [tuple(p) for p in flown]
    assert len(line.points) > len(waypoints)
    assert [(p.x, p.y, p.z) for p in spheres.points] == [tuple(w) for w in waypoints]
    # The fillet cuts the corner: the line passes inside the waypoint (MATH.md §9.2).
    corner = np.min(np.linalg.norm(flown - waypoints[1], axis=1))
    assert corner > 3.0


def test_active_track_is_the_segment_on_a_leg_and_the_tangent_on_a_fillet():
    path = [[0.0, 0.0, 0.0], [60.0, 0.0, 0.0], [60.0, 60.0, 0.0]]
    g = Guidance(GuidanceConfig(turn_radius=10.0))
    g.set_path(path, position=path[0])
    leg = g.step((20.0, 1.0, 0.0), (1.5, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0))
    assert not leg.turning
    assert markers.active_track(leg) == (leg.track_from, leg.track_to)
    arc = g.step((57.0, 3.0, 0.0), (1.5, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0))
    assert arc.turning
    start, end = (np.asarray(p) for p in markers.active_track(arc))
    tangent = np.asarray(arc.track_to) - np.asarray(arc.track_from)
    np.testing.assert_allclose(start, arc.track_from, atol=1e-12)
    np.testing.assert_allclose(end - start, arc.lookahead_horizontal * tangent, atol=1e-12)
    # The tangent of a starboard turn from north to east points between the two legs.
    assert tangent[0] > 0.0 and tangent[1] > 0.0


@pytest.mark.parametrize('n', [2, markers.MAX_MARKER_POINTS, markers.MAX_MARKER_POINTS + 1,
                               100_000, 100_003])
def test_long_paths_are_decimated_keeping_the_first_and_last_waypoint(n):
    waypoints = np.column_stack([np.arange(n, dtype=float), np.zeros(n), np.zeros(n)])
    shown = markers.decimate(waypoints)
    assert len(shown) <= markers.MAX_MARKER_POINTS + 1
    assert (shown[0] == waypoints[0]).all() and (shown[-1] == waypoints[-1]).all()
    assert np.all(np.diff(shown[:, 0]) > 0)
    if n <= markers.MAX_MARKER_POINTS:
        assert shown is waypoints


def test_dynamic_markers_show_the_active_segment_and_the_los_arrow():
    stamp = Time(sec=12, nanosec=5)
    segment, arrow = markers.dynamic_markers(stamp, 'world_ned', (1.0, 2.0, 3.0),
                                             (0.0, 0.0, 0.0), (60.0, 0.0, 6.0),
                                             (9.0, 0.0, 1.0)).markers
    assert (segment.ns, segment.type, arrow.ns, arrow.type) == (
        'active_segment', Marker.LINE_LIST, 'los', Marker.ARROW)
    assert [(p.x, p.y, p.z) for p in arrow.points] == [(1.0, 2.0, 3.0), (9.0, 0.0, 1.0)]
    assert [(p.x, p.y, p.z) for p in segment.points] == [(0.0, 0.0, 0.0), (60.0, 0.0, 6.0)]
    assert segment.header.stamp == arrow.header.stamp == stamp
    assert markers.delete_all().markers[0].action == Marker.DELETEALL


def _all_markers():
    waypoints = np.array([[0.0, 0.0, 0.0], [60.0, 0.0, 6.0], [60.0, 60.0, 6.0]])
    return (list(markers.path_markers(waypoints, 'world_ned', 3.0).markers)
            + list(markers.dynamic_markers(Time(sec=1), 'world_ned', (1.0, 2.0, 3.0),
                                           (0.0, 0.0, 0.0), (60.0, 0.0, 6.0),
                                           (9.0, 0.0, 1.0)).markers))


def test_every_marker_is_id_0_of_its_namespace_added_in_its_frame_with_its_style():
    shown = _all_markers()
    assert [(m.ns, m.id, m.action) for m in shown] == [
        (ns, 0, Marker.ADD) for ns in ('path', 'waypoints', 'active_segment', 'los')]
    for m in shown:
        o = m.pose.orientation
        assert (o.x, o.y, o.z, o.w) == (0.0, 0.0, 0.0, 1.0), m.ns    # a unit quaternion
        assert m.header.frame_id == 'world_ned'
        colour, sizes = markers._STYLE[m.ns]
        assert (m.color.r, m.color.g, m.color.b, m.color.a) == pytest.approx(colour)
        assert all(0.0 <= c <= 1.0 for c in colour) and colour[3] > 0.0, m.ns
        assert (m.scale.x, m.scale.y, m.scale.z)[:len(sizes)] == pytest.approx(sizes)
        assert all(size > 0.0 for size in sizes)
    arrow = shown[-1]
    assert (arrow.scale.x, arrow.scale.y, arrow.scale.z) == pytest.approx((0.15, 0.4, 0.6))


def test_decimation_keeps_every_kth_point_and_the_last():
    waypoints = np.column_stack([np.arange(11.0), np.zeros(11), np.zeros(11)])
    shown = markers.decimate(waypoints, max_points=5)            # k = ceil(11 / 5) = 3
    assert shown[:, 0].tolist() == [0.0, 3.0, 6.0, 9.0, 10.0]


def test_a_flown_path_of_two_points_is_drawn_as_given():
    waypoints = np.array([[0.0, 0.0, 0.0], [60.0, 0.0, 6.0], [60.0, 60.0, 6.0]])
    flown = np.array([[1.0, 1.0, 1.0], [2.0, 2.0, 2.0]])
    line, _ = markers.path_markers(waypoints, 'world_ned', 3.0, flown).markers
    assert [(p.x, p.y, p.z) for p in line.points] == [(1.0, 1.0, 1.0), (2.0, 2.0, 2.0)]


@pytest.mark.parametrize('missing', ['track_from', 'track_to'])
def test_without_either_end_of_a_track_the_active_segment_is_drawn(missing):
    _, out = _following()
    out = out._replace(**{missing: None})
    assert markers.active_track(out) == (out.wp_from, out.wp_to)
