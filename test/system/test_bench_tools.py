"""
The benchmark tools on synthetic results, without running a benchmark.

The plots (``bench/plots.py``) are written when their results exist and only then; the
ranges over several runs (``bench/summarize.py``) are the minimum and maximum of each
figure, and a target's verdict counts the runs that met it.
"""

import json
import os
import sys

import paths
import pytest

sys.path.insert(0, os.path.join(paths.REPO, 'bench'))

import common  # noqa: E402, I100 (bench/ on the path first)
import summarize  # noqa: E402

PNG_SIGNATURE = b'\x89PNG\r\n\x1a\n'


@pytest.fixture(scope='module')
def plots():
    """Return ``bench/plots.py`` (skipped where matplotlib is missing)."""
    pytest.importorskip('matplotlib')
    import plots as module
    return module


def _write(folder, name, doc):
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f'{name}.json').write_text(json.dumps({'benchmark': name, **doc}))


def _node_doc():
    return {'latency_samples_us': {'guidance': [500.0 + 3 * i for i in range(300)],
                                   'echo': [450.0 + 2 * i for i in range(300)]},
            'latency_ratio_guidance_over_echo': {'p50': 1.1, 'p99': 1.2}}


def _fleet_doc():
    return {'speedup_vs_fleet_size': [
        {'missions': n, 'speedup': s, 'memory_bytes': 2e5 * n}
        for n, s in ((1, 0.8), (10, 3.5), (100, 9.1), (1000, 12.0))]}


def test_fleet_plot_is_written_from_fleet_results(plots, tmp_path):
    _write(tmp_path, 'fleet', _fleet_doc())
    written = plots.write_plots(str(tmp_path))
    assert written == [str(tmp_path / 'fleet_speedup.png')]
    assert (tmp_path / 'fleet_speedup.png').read_bytes()[:8] == PNG_SIGNATURE


def test_latency_plot_is_written_from_node_results_and_no_fleet_plot_without_them(
        plots, tmp_path):
    _write(tmp_path, 'node', _node_doc())
    assert plots.write_plots(str(tmp_path)) == [str(tmp_path / 'latency.png')]
    assert (tmp_path / 'latency.png').read_bytes()[:8] == PNG_SIGNATURE
    assert not (tmp_path / 'fleet_speedup.png').exists()


def test_fleet_results_without_points_write_no_plot(plots, tmp_path):
    _write(tmp_path, 'fleet', {'speedup_vs_fleet_size': []})
    assert plots.write_plots(str(tmp_path)) == []


def _run(value, baseline):
    """One run's node.json: a rate figure against its baseline and the target on it."""
    return {'figures': [common.figure('rate_over_echo', 'node: rate', value, 'Hz',
                                      baseline, 'echo')],
            'targets': [common.target('node: rate ratio', value / baseline, 0.9, '>=',
                                      'rate_over_echo')]}


def test_summary_gives_each_figures_range_over_the_runs_and_the_targets_verdict(tmp_path):
    folders = []
    for k, (value, baseline) in enumerate(((900.0, 1000.0), (1400.0, 1400.0),
                                           (700.0, 1000.0))):
        folder = tmp_path / f'run-{k + 1}'
        _write(folder, 'node', _run(value, baseline))
        folders.append(str(folder))
    summary = summarize.summarize(summarize.load_runs(folders))
    (figure,) = summary['figures']
    assert figure['runs'] == 3
    assert figure['value_range'] == (700.0, 1400.0)
    assert figure['baseline_range'] == (1000.0, 1400.0)
    assert figure['ratio_range'] == pytest.approx((0.7, 1.0))
    (target,) = summary['targets']
    assert (target['runs'], target['met_runs']) == (3, 2)
    assert summarize.verdict(target) == 'met in 2 of 3 runs'


def test_summary_command_prints_the_markdown_table(tmp_path, capsys):
    folders = []
    for k in range(3):
        folder = tmp_path / f'run-{k + 1}'
        _write(folder, 'node', _run(1000.0 + 100.0 * k, 1000.0))
        folders.append(str(folder))
    assert summarize.main(['--markdown', *folders]) == 0
    out = capsys.readouterr().out
    assert 'range over 3 runs' in out
    assert '| node: rate ratio | 1–1.2 (1,000–1,200 against 1,000 Hz) | >= 0.9 | met |' in out


def test_summary_command_fails_without_results(tmp_path, capsys):
    assert summarize.main([str(tmp_path)]) == 1
    assert 'no benchmark results' in capsys.readouterr().err


def _fake_node_ladder(monkeypatch, limits, sender_limit=float('inf'), fine_steps=4):
    """Run bench_node.rate_ladder on fake nodes that drop answers above their limit, Hz."""
    import bench_node
    calls = []

    def rate_run(m, name, rate, duration):
        calls.append((name, rate))
        return {'rate_hz': rate, 'dropped': int(rate > limits[name]),
                'sender_kept_up': rate <= sender_limit}
    monkeypatch.setattr(bench_node, 'rate_run', rate_run)
    ladder = bench_node.rate_ladder(None, tuple(limits), bench_node.RATE_LADDER, 2.0,
                                    attempts=2, fine_steps=fine_steps)
    return ladder, calls


def test_rate_ladder_refines_between_the_last_passed_and_the_failed_rung(monkeypatch):
    import bench_node
    ladder, calls = _fake_node_ladder(monkeypatch, {'echo': 2300.0, 'guidance': 2200.0})
    best = ladder['max_sustained_rate_hz']
    rungs = bench_node.RATE_LADDER
    k = rungs.index(2000)               # both pass 2000 and fail the next rung, 2378
    assert rungs[k + 1] == 2378
    step = (rungs[k + 1] / rungs[k]) ** 0.25
    fine = [round(2000 * step ** j) for j in (1, 2, 3)]
    assert fine == [2088, 2181, 2277]
    assert best == {'echo': 2277, 'guidance': 2181}
    assert ladder['stopped_by'] == {'echo': 'dropped', 'guidance': 'dropped'}
    # a failed rate is tried twice, a passed one once; nobody runs above its failure
    assert calls.count(('guidance', 2378)) == 2
    assert calls.count(('guidance', 2277)) == 2
    assert calls.count(('guidance', 2181)) == 1
    assert not [c for c in calls if c[1] > 2378]
    # the two climbs alternate the order of the targets at each step
    assert calls.index(('echo', 2088)) < calls.index(('guidance', 2088))
    assert calls.index(('guidance', 2181)) < calls.index(('echo', 2181))
    # a 19 % ladder alone would call these two nodes equal
    coarse, _ = _fake_node_ladder(monkeypatch, {'echo': 2300.0, 'guidance': 2200.0},
                                  fine_steps=0)
    assert coarse['max_sustained_rate_hz'] == {'echo': 2000, 'guidance': 2000}


def test_rate_ladder_does_not_refine_a_sender_limit_or_the_top(monkeypatch):
    import bench_node
    ladder, calls = _fake_node_ladder(monkeypatch, {'echo': 1e9, 'guidance': 1500.0},
                                      sender_limit=3000.0)
    assert ladder['stopped_by'] == {'echo': 'sender', 'guidance': 'dropped'}
    assert ladder['max_sustained_rate_hz'] == {'echo': 2828, 'guidance': 1477}
    assert [c for c in calls if c[0] == 'echo'][-1] == ('echo', 3364)
    assert calls.count(('echo', 3364)) == 1
    top, _ = _fake_node_ladder(monkeypatch, {'echo': 1e9, 'guidance': 1e9})
    assert top['stopped_by'] == {'echo': 'top of the ladder', 'guidance': 'top of the ladder'}
    assert top['max_sustained_rate_hz']['echo'] == bench_node.RATE_LADDER[-1]


def test_fleet_cost_model_recovers_a_fixed_and_a_per_vehicle_cost():
    import bench_fleet
    steps = 3000
    points = [{'missions': n, 'vectorized_s': (220.0 + 0.7 * n) * 1e-6 * steps}
              for n in (1, 10, 30, 100, 300)]
    points[0]['vectorized_s'] = 0.0             # the 1-mission fleet is left out
    cost = bench_fleet.cost_model(points, steps)
    assert cost['fixed_us'] == pytest.approx(220.0) and cost['per_vehicle_us'] == \
        pytest.approx(0.7)
    assert cost['from_missions'] == [10, 30, 100, 300]
    assert bench_fleet.cost_model(points[:2], steps) is None


def test_fleet_size_for_a_speed_up_interpolates_in_log_log():
    import bench_fleet
    points = [{'missions': 300, 'speedup': 8.0 * 3 ** 0.5}, {'missions': 30, 'speedup': 1.4},
              {'missions': 100, 'speedup': 8.0 / 3 ** 0.5}]
    # half way in log speed-up between 100 and 300: half way in log size
    assert bench_fleet.size_for_speedup(points, 8.0) == pytest.approx((100 * 300) ** 0.5)
    assert bench_fleet.size_for_speedup(points, 1.4) == 30.0
    assert bench_fleet.size_for_speedup(points, 100.0) is None
    assert bench_fleet.size_for_speedup([{'missions': 4, 'speedup': 9.0}], 8.0) == 4.0
