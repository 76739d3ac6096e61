"""Smoke run of the fleet benchmark (``bench/bench_fleet.py --quick``): it runs, writes JSON."""

import json
import math
import os
import subprocess
import sys

import paths

SCRIPT = os.path.join(paths.REPO, 'bench', 'bench_fleet.py')


def test_the_quick_fleet_benchmark_writes_its_speed_up_memory_figures_and_target(tmp_path):
    proc = subprocess.run([sys.executable, SCRIPT, '--quick', '--results', str(tmp_path)],
                          capture_output=True, text=True, timeout=300, check=False)
    assert proc.returncode == 0, proc.stderr[-2000:]
    doc = json.loads((tmp_path / 'fleet.json').read_text(encoding='utf-8'))
    assert doc['benchmark'] == 'fleet' and 'machine' in doc
    points = doc['speedup_vs_fleet_size']
    assert [p['missions'] for p in points] == [1, 4]
    for p in points:
        assert isinstance(p['missions'], int) and isinstance(p['memory_bytes'], int)
        assert math.isfinite(p['speedup']) and p['speedup'] > 0.0
        assert p['memory_bytes'] > 0
        assert p['same_completions'] and p['max_final_position_difference_m'] < 1e-6
    keys = {f['key'] for f in doc['figures']}
    assert keys >= {'speedup_at_target_size', 'memory_per_mission_largest'}
    for f in doc['figures']:
        assert math.isfinite(f['value']) and math.isfinite(f['baseline'])
    (t,) = doc['targets']
    assert t['op'] == '>=' and t['limit'] == 8.0 and isinstance(t['met'], bool)
    assert ('MET' if t['met'] else 'MISSED') in proc.stdout
