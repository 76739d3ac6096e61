"""
Smoke run of every benchmark (``bench/run_all.py --quick``): it runs, writes its JSON.

Tiny sizes, no timing thresholds (these machines are noisy): each benchmark must finish,
write ``<name>.json`` with the machine description, its figures as finite numbers (each
with its baseline where it has one) and its targets as records, and the run must write
the latency plot. The nodes run from the source tree (``--source``), DDS on loopback.
"""

import json
import math
import os
import subprocess
import sys

import paths
import pytest

REPO = paths.REPO
RUN_ALL = os.path.join(REPO, 'bench', 'run_all.py')

# Per benchmark: key paths (dot-separated) that must hold finite numbers.
EXPECTED = {
    'law': ['ns_per_eval.quaternion.median', 'ns_per_eval.euler_convert.median',
            'ns_per_eval.euler_full.median', 'ns_per_eval.noop.median',
            'ratios.quaternion_over_euler_convert.median',
            'ratios.quaternion_over_euler_full.median',
            'ratios.quaternion_over_euler_convert.iqr',
            'agreement_max_abs_diff.quaternion_vs_euler_convert', 'primitive_ns.math_sqrt'],
    'batch': ['evals_per_s.quaternion_one_call.median',
              'evals_per_s.euler_convert_one_call.median',
              'quaternion_over_euler_speed.median', 'peak_bytes.quaternion_one_call',
              'peak_bytes_per_sample.quaternion_one_call', 'scalar_evals_per_s',
              'chunk_sweep.10000.evals_per_s.4096.median', 'chunk_sweep.10000.best_chunk'],
    'node': ['latency_us.guidance.p50', 'latency_us.guidance.p99', 'latency_us.guidance.max',
             'latency_us.echo.p50', 'latency_us.echo.p99',
             'latency_ratio_guidance_over_echo.p50', 'latency_ratio_guidance_over_echo.p99',
             'latency_samples_us.guidance.0', 'latency_samples_us.echo.0',
             'memory.rss_bytes.0', 'memory.rss_bytes.1',
             'node_cpu_us_per_msg.guidance', 'node_cpu_us_per_msg.echo'],
    'sim': ['single_vehicle.speed_whole_call.median', 'single_vehicle.speed_loop_only.median',
            'batch.0.speed_aggregate', 'batch.1.speed_aggregate',
            'profile_ros_free.0.share_own_time'],
    'fleet': ['speedup_vs_fleet_size.0.speedup', 'speedup_vs_fleet_size.1.speedup',
              'speedup_vs_fleet_size.1.memory_bytes'],
    'lockstep': ['cycles_per_s.nodes_with_clock', 'cycles_per_s.bare_with_clock',
                 'ratio_nodes_over_bare.median', 'real_time_factor',
                 'cpu_us_per_cycle.nodes_with_clock.guidance.main',
                 'cpu_us_per_cycle.bare_with_clock.simulator.main',
                 'cycle_budget_us.cycle', 'in_process_us.physics_one_cycle'],
    'scaling': ['core.10.step_ns', 'core.1000.step_ns',
                'node_in_process.10.callback_us.p50', 'node_in_process.1000.callback_us.p50',
                'node_over_dds.10.rtt_us.p50', 'node_over_dds.1000.rtt_us.p50',
                'growth_last_over_first.rtt_p50', 'growth_last_over_first.node_cpu_per_msg'],
}


def _get(doc, dotted):
    """Follow a dotted key path through dicts and lists."""
    value = doc
    for part in dotted.split('.'):
        if isinstance(value, list):
            value = value[int(part)]
        else:
            assert part in value, f'missing key {part!r} of {dotted!r}'
            value = value[part]
    return value


def _reject_constant(name):
    raise ValueError(f'non-finite number {name} in the JSON')


@pytest.fixture(scope='module')
def quick_results(tmp_path_factory):
    """Run all benchmarks at tiny sizes once; return (exit code, output, results dir)."""
    pytest.importorskip('rclpy')
    out = tmp_path_factory.mktemp('bench')
    env = dict(os.environ)
    proc = subprocess.run([sys.executable, RUN_ALL, '--quick', '--source', '--results',
                           str(out)], cwd=REPO, env=env, capture_output=True, text=True,
                          timeout=240)
    return proc.returncode, proc.stdout + proc.stderr, out


def test_run_all_quick_exits_cleanly_and_prints_the_summary(quick_results):
    code, output, _ = quick_results
    assert code == 0, output[-4000:]
    assert 'Summary: figures against their baselines' in output
    assert 'targets met' in output


@pytest.mark.parametrize('name', sorted(EXPECTED))
def test_benchmark_json_has_machine_figures_and_targets(quick_results, name):
    _, output, out = quick_results
    path = out / f'{name}.json'
    assert path.exists(), f'{name}.json not written:\n{output[-3000:]}'
    doc = json.loads(path.read_text(), parse_constant=_reject_constant)
    assert doc['benchmark'] == name
    machine = doc['machine']
    for key in ('cpu_model', 'cores', 'python', 'rclpy', 'numpy'):
        assert machine.get(key), f'machine.{key} missing'
    assert machine['ros_automatic_discovery_range'] == 'LOCALHOST'
    assert machine['ros_static_peers'] == '127.0.0.1'
    assert doc['params']['quick'] is True
    for dotted in EXPECTED[name]:
        value = _get(doc, dotted)
        assert isinstance(value, (int, float)) and not isinstance(value, bool), \
            f'{name}: {dotted} = {value!r} is not a number'
        assert math.isfinite(value), f'{name}: {dotted} = {value!r}'
    assert doc['targets'], f'{name}: no targets'
    for target in doc['targets']:
        assert set(target) >= {'description', 'value', 'limit', 'op', 'met', 'figure'}
        assert isinstance(target['met'], bool)
    keys = {f['key'] for f in doc['figures']}
    assert keys, f'{name}: no figures'
    for target in doc['targets']:
        assert target['figure'] is None or target['figure'] in keys, target
    for f in doc['figures']:
        assert set(f) >= {'key', 'description', 'value', 'unit', 'baseline', 'ratio'}
        if f['baseline'] is not None and f['value'] is not None:
            assert isinstance(f['ratio'], (int, float)) and math.isfinite(f['ratio']), f


def test_run_all_quick_writes_the_latency_and_fleet_plots(quick_results):
    _, output, out = quick_results
    for name in ('latency.png', 'fleet_speedup.png'):
        png = out / name
        assert png.exists(), f'{name}:\n{output[-3000:]}'
        assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
