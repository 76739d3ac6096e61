"""
End-to-end test of the ``demo`` executable (what ``make demo`` runs).

Runs the installed console script as a process (it starts guidance_node and
simulator_node itself), bounded in time and stopped by PID, then checks what it wrote:
summary.json against the guidance-quality thresholds, the PNG, and the MCAP recording
read back and decoded with its embedded schemas. The track is judged against the path
flown (the library's ``Guidance.flown_path()`` on the settings the guidance node reported,
fillets included), so the checks hold whatever the default turn radius. ``--compare-laws``
runs on a one-leg mission in an unseen cross current.
"""

import json
import math
import os
import signal
import subprocess
import time

import pytest

rclpy = pytest.importorskip('rclpy')
pytest.importorskip('mcap')
pytest.importorskip('mcap_ros2')

import flown_path  # noqa: E402, I100
from foxglove_layout import load_layout, referenced_topics  # noqa: E402, I100
import numpy as np  # noqa: E402, I100
from quatlos_ros.guidance import GuidanceConfig  # noqa: E402, I100
from quatlos_ros.guidance.estimators import LAWS  # noqa: E402
from quatlos_ros.guidance.lookahead import time_varying_lookahead  # noqa: E402
from quatlos_ros.ros import recording  # noqa: E402 (after the importorskips)
from quatlos_ros.ros import simulator_node  # noqa: E402
from quatlos_ros.sim.mission_file import find_mission, load_mission  # noqa: E402
from ros_testing import require_console_script, ros_env  # noqa: E402, I100

DEMO_TIMEOUT = 180.0
RECORDED_TOPICS = {'/odom', '/desired_attitude', '/guidance/track_errors', '/waypoints',
                   '/diagnostics', '/guidance/markers', '/sim/trajectory',
                   '/guidance/drift_estimate'}
STEADY_LIMIT = 0.5          # m, steady |y_e| / |z_e| on straight legs (vehicle issue)
#: --compare-laws: one northbound leg across the default current (0.35 m/s east).
CROSSING = ('mission:\n  name: crossing\n  max_sim_time: 200.0\n'
            '  waypoints: [[0.0, 0.0, 2.0], [120.0, 0.0, 2.0]]\n')
COMPARE_TIMEOUT = 240.0


def run_demo(*args, timeout=DEMO_TIMEOUT):
    """Run ``demo`` with ``args``; return (exit code, output). Killed by PID on timeout."""
    exe = require_console_script('demo')
    proc = subprocess.Popen([exe, *args], stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, env=ros_env(), text=True,
                            start_new_session=True)
    try:
        output, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.kill(proc.pid, signal.SIGINT)
        try:
            output, _ = proc.communicate(timeout=15.0)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            output, _ = proc.communicate(timeout=5.0)
        pytest.fail(f'demo did not finish in {timeout} s:\n{output[-4000:]}')
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=5.0)
    return proc.returncode, output


@pytest.fixture(scope='module')
def demo_run(tmp_path_factory):
    """Run the default demo once for the module; return (exit code, output, out dir)."""
    out = tmp_path_factory.mktemp('demo_out')
    code, output = run_demo('--out', str(out))
    return code, output, out


def test_demo_completes_the_default_mission(demo_run):
    code, output, out = demo_run
    assert code == 0, output[-4000:]
    assert 'waypoint 5 of 5' in output      # the progress line
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['completed'] is True
    assert summary['waypoints'] == 5
    assert summary['waypoints_reached'] == 5
    assert summary['guidance_state'] == 'complete'
    assert summary['sim_time_s'] > 100.0          # ~240 m of path at 1.5 m/s
    assert summary['wall_time_s'] > 0.0
    assert summary['real_time_factor'] > 1.0      # lockstep runs faster than real time
    assert isinstance(summary['lockstep_timeouts'], int)
    assert summary['lockstep_timeouts'] <= 2


def _guidance_config(summary):
    """Return the GuidanceConfig the guidance node ran with (summary.json reports it)."""
    settings = summary['guidance_settings']
    assert set(settings) == set(GuidanceConfig.field_names()), settings
    return GuidanceConfig(**settings)


def _recorded_track(out, until):
    """Return the recording's odometry positions (N, 3) up to ``until`` s, by stamp."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    track = []
    with open(out / 'recording.mcap', 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _schema, _channel, message, odom in reader.iter_decoded_messages(
                topics=['/odom']):
            p = odom.pose.pose.position
            track.append((message.log_time, p.x, p.y, p.z))
    track = np.asarray(sorted(track), dtype=float)
    return track[track[:, 0] <= until * 1e9 + 0.5, 1:]


def test_demo_summary_meets_guidance_thresholds(demo_run):
    code, output, out = demo_run
    assert code == 0, output[-4000:]
    s = json.loads((out / 'summary.json').read_text())
    config = _guidance_config(s)
    for key in ('cross_track_error', 'vertical_track_error', 'steady_cross_track_error',
                'steady_vertical_track_error'):
        assert s[key]['samples'] > 100, key
        assert 0.0 <= s[key]['rms'] <= s[key]['max'], key
    assert s['steady_cross_track_error']['max'] < STEADY_LIMIT
    assert s['steady_vertical_track_error']['max'] < STEADY_LIMIT
    # Turn transients included, the vehicle never leaves the lookahead tube.
    assert s['cross_track_error']['max'] < config.lookahead_horizontal
    assert s['vertical_track_error']['max'] < config.lookahead_vertical
    assert s['convergence']['time_s'] is not None


def test_demo_vehicle_passes_every_corner_of_the_path_flown(demo_run):
    """Within the acceptance radius of each corner's point of the path flown (fillets)."""
    code, output, out = demo_run
    assert code == 0, output[-4000:]
    s = json.loads((out / 'summary.json').read_text())
    config = _guidance_config(s)
    waypoints = load_mission(find_mission('mission_default'))['waypoints']
    points = flown_path.pass_points(waypoints, flown_path.flown_path(waypoints, config))
    # Up to completion, as summary.json's figures (the recording runs on a little).
    closest = flown_path.closest_approaches(_recorded_track(out, s['sim_time_s']), points)
    assert np.all(closest <= config.acceptance_radius), closest
    # With sharp corners those points are the waypoints: summary.json's own figures.
    if config.turn_radius == 0.0:
        np.testing.assert_allclose(closest, s['closest_approach_m'][1:], atol=1e-9)


def test_demo_writes_png_and_readable_mcap(demo_run):
    code, output, out = demo_run
    assert code == 0, output[-4000:]
    png = out / 'mission.png'
    assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert png.stat().st_size > 20_000
    summary = json.loads((out / 'summary.json').read_text())
    counts = recording.read_counts(str(out / 'recording.mcap'), decode=True)
    assert set(counts) == RECORDED_TOPICS
    assert counts == summary['recorded_messages']
    # One odometry per 0.1 s of simulation time at least up to completion.
    assert counts['/odom'] >= 10 * summary['sim_time_s'] * 0.95
    assert counts['/desired_attitude'] >= 10 * summary['sim_time_s'] * 0.95
    assert counts['/waypoints'] >= 1


def test_demo_recording_holds_every_topic_of_the_foxglove_layout(demo_run):
    code, output, out = demo_run
    assert code == 0, output[-4000:]
    counts = recording.read_counts(str(out / 'recording.mcap'), decode=False)
    shown = referenced_topics(load_layout())
    assert shown <= {topic for topic, n in counts.items() if n > 0}, (shown, counts)


def test_demo_recording_decodes_to_the_published_messages(demo_run):
    code, output, out = demo_run
    assert code == 0, output[-4000:]
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    with open(out / 'recording.mcap', 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == 'ros2'
        schemas = {}
        odom = None
        path = None
        for schema, channel, _message, decoded in reader.iter_decoded_messages():
            schemas[channel.topic] = (schema.name, schema.encoding)
            if channel.topic == '/odom' and odom is None:
                odom = decoded
            if channel.topic == '/waypoints' and path is None:
                path = decoded
    assert schemas['/odom'] == ('nav_msgs/msg/Odometry', 'ros2msg')
    assert schemas['/diagnostics'] == ('diagnostic_msgs/msg/DiagnosticArray', 'ros2msg')
    assert odom.header.frame_id == 'world_ned'
    assert odom.child_frame_id == 'base_link_frd'
    assert len(path.poses) == 5
    assert (path.poses[1].pose.position.x, path.poses[1].pose.position.z) == (80.0, 6.0)


def test_demo_exits_nonzero_when_the_mission_cannot_complete(tmp_path):
    mission = tmp_path / 'short.yaml'
    mission.write_text('mission:\n  name: too_short\n  max_sim_time: 5.0\n'
                       '  waypoints: [[0.0, 0.0, 2.0], [100.0, 0.0, 2.0]]\n')
    code, output = run_demo('--out', str(tmp_path / 'out'), '--mission', str(mission),
                            '--quiet')
    assert code == 1, output[-4000:]
    summary = json.loads((tmp_path / 'out' / 'summary.json').read_text())
    assert summary['completed'] is False
    assert 'simulation-time limit' in summary['reason']


def test_demo_interrupted_stops_its_node_processes(tmp_path):
    psutil = pytest.importorskip('psutil')
    exe = require_console_script('demo')
    log_path = tmp_path / 'demo.log'
    with open(log_path, 'wb') as log:
        proc = subprocess.Popen([exe, '--out', str(tmp_path / 'out')],
                                stdin=subprocess.DEVNULL, stdout=log,
                                stderr=subprocess.STDOUT, env=ros_env(),
                                start_new_session=True)
    children = []
    try:
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline and 'waypoint' not in log_path.read_text():
            time.sleep(0.1)
        assert 'waypoint' in log_path.read_text(), log_path.read_text()
        children = psutil.Process(proc.pid).children(recursive=True)
        names = sorted(os.path.basename(c.cmdline()[1]) for c in children)
        assert names == ['guidance_node', 'simulator_node'], names
        os.kill(proc.pid, signal.SIGINT)
        # Stopped by Ctrl-C: a clean exit (0), the summary says why.
        assert proc.wait(timeout=30.0) == 0, log_path.read_text()
        assert 'Traceback' not in log_path.read_text()
        gone, alive = psutil.wait_procs(children, timeout=10.0)
        assert not alive, f'left running: {alive}'
        summary = json.loads((tmp_path / 'out' / 'summary.json').read_text())
        assert summary['completed'] is False
        assert summary['reason'] == 'interrupted'
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=5.0)
        for child in children:
            if child.is_running():
                child.kill()


# ------------------------------------------------------------------ --compare-laws

def _los_offset(config, crab):
    """Return plain LOS's steady offset y = Delta(y) tan(crab), MATH.md (8.17) and (9.1)."""
    y = config.lookahead_horizontal * math.tan(crab)
    for _ in range(50):       # the fixed point, should the lookahead vary with y
        y = time_varying_lookahead(y, config.lookahead_horizontal,
                                   config.lookahead_horizontal_min,
                                   config.lookahead_horizontal_decay) * math.tan(crab)
    return y


@pytest.fixture(scope='module')
def compare_run(tmp_path_factory):
    """Run ``demo --compare-laws`` once on the one-leg crossing; return (code, output, out)."""
    tmp = tmp_path_factory.mktemp('compare')
    mission = tmp / 'crossing.yaml'
    mission.write_text(CROSSING)
    out = tmp / 'out'
    code, output = run_demo('--compare-laws', '--mission', str(mission), '--out', str(out),
                            '--quiet', timeout=COMPARE_TIMEOUT)
    return code, output, out


def test_compare_laws_flies_each_law_over_the_nodes_in_the_unseen_current(compare_run):
    code, output, out = compare_run
    assert code == 0, output[-4000:]
    table = json.loads((out / 'compare_laws.json').read_text())
    assert list(table['laws']) == list(LAWS)
    assert table['current_ned'] == [0.0, 0.35, 0.0]
    assert table['odometry_velocity'] == 'water'
    for law in LAWS:
        summary = json.loads((out / law / 'summary.json').read_text())
        assert summary['completed'] and table['laws'][law]['completed'], law
        assert summary['guidance_settings']['law'] == law
        assert summary['simulator_parameters'] == {'current_ned': [0.0, 0.35, 0.0],
                                                   'odometry_velocity': 'water'}
        assert (out / law / 'recording.mcap').stat().st_size > 10_000
        for key in ('cross_track_error', 'steady_cross_track_error',
                    'vertical_track_error', 'steady_vertical_track_error'):
            stats = table['laws'][law][key]
            assert stats['samples'] > 100 and 0.0 <= stats['rms'] <= stats['max'], (law, key)


def test_compare_laws_shows_the_offset_of_plain_los_and_the_laws_that_remove_it(
        compare_run):
    """LOS settles at Delta tan(beta_c) (MATH.md 8.17); ILOS and ALOS take it out."""
    code, output, out = compare_run
    assert code == 0, output[-4000:]
    laws = json.loads((out / 'compare_laws.json').read_text())['laws']
    steady = {law: laws[law]['steady_cross_track_error']['rms'] for law in LAWS}
    config = _guidance_config(json.loads((out / 'los' / 'summary.json').read_text()))
    speed = next(s.default for s in simulator_node.parameter_specs()
                 if s.name == 'surge_speed')
    expected = _los_offset(config, math.asin(0.35 / speed))
    assert steady['los'] == pytest.approx(expected, rel=0.15), (steady, expected)
    assert steady['ilos'] < 0.5 * steady['los'], steady
    assert steady['alos'] < 0.5 * steady['los'], steady


def test_compare_laws_writes_the_figure_and_the_markdown_table(compare_run):
    code, output, out = compare_run
    assert code == 0, output[-4000:]
    png = out / 'compare_laws.png'
    assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert png.stat().st_size > 50_000
    table = json.loads((out / 'compare_laws.json').read_text())
    markdown = (out / 'compare_laws.md').read_text()
    assert markdown in output                  # printed too
    rows = [ln for ln in markdown.splitlines() if ln.startswith('| `')]
    assert [row.split('|')[1].strip() for row in rows] == [f'`{law}`' for law in LAWS]
    for row, law in zip(rows, LAWS):
        stats = table['laws'][law]['cross_track_error']
        assert f"{stats['rms']:.2f} / {stats['max']:.2f}" in row, row
