"""
Run every quatlos_ros benchmark (``make bench``), print the tables and a summary.

Each benchmark runs in its own process (a crash or hang of one does not take the others
down; each gets a clean rclpy and DDS state), prints its table and writes
``bench/results/<name>.json``: its figures, each with the baseline measured in the same
run, and its targets. Then every figure and target is listed, targets MET or MISSED, and
the plots are written beside the JSON (``plots.py``: ``latency.png``, and
``fleet_speedup.png`` once there are fleet results). Every process started here, and
every process they start, has DDS on loopback.

    python bench/run_all.py              # full sizes (about 10–15 min on 2 cores)
    python bench/run_all.py --quick      # tiny sizes (the smoke test), about a minute
    python bench/run_all.py --only law,batch
    python bench/run_all.py --repeat 3   # bench/results/run-1..3, then the ranges
"""

import argparse
import json
import os
import subprocess
import sys
import time
from typing import List, Optional, Sequence

import common
import plots
import summarize

# name -> (script, accepts --source, timeout s at full size)
BENCHMARKS = {
    'law': ('bench_law.py', False, 300),
    'batch': ('bench_batch.py', False, 300),
    'node': ('bench_node.py', True, 480),
    'sim': ('bench_sim.py', False, 480),
    'scaling': ('bench_scaling.py', True, 480),
    'lockstep': ('bench_lockstep.py', True, 480),
    'fleet': ('bench_fleet.py', False, 900),
}


def run_one(name: str, quick: bool, results_dir: str, source: bool) -> int:
    """Run benchmark ``name`` in a child process; return its exit code (124 on timeout)."""
    script, takes_source, timeout = BENCHMARKS[name]
    argv = [sys.executable, os.path.join(common.BENCH_DIR, script), '--results', results_dir]
    if quick:
        argv.append('--quick')
        timeout = 120
    if source and takes_source:
        argv.append('--source')
    env = dict(common.loopback_env())
    proc = subprocess.Popen(argv, cwd=common.REPO_DIR, env=env, start_new_session=True)
    try:
        return proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        print(f'\n{name}: timed out after {timeout} s', flush=True)
        _stop_tree(proc)
        return 124
    except KeyboardInterrupt:
        _stop_tree(proc)
        raise


def _stop_tree(proc: subprocess.Popen) -> None:
    """
    Stop a benchmark and every node it started, by PID.

    The nodes run in sessions of their own (so a signal to the benchmark's group misses
    them): SIGTERM first, so the benchmark's own clean-up runs, then SIGKILL whatever of
    the process tree is left.
    """
    import psutil
    try:
        tree = [psutil.Process(proc.pid)] + psutil.Process(proc.pid).children(recursive=True)
    except psutil.NoSuchProcess:
        tree = []
    proc.terminate()
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        pass
    for p in tree:
        try:
            p.kill()
        except psutil.NoSuchProcess:
            pass
    proc.wait()


def summarise(names: Sequence[str], results_dir: str, codes: dict) -> List[dict]:
    """Print every figure and target of the benchmarks that wrote a result; return them."""
    all_targets = []
    print('\n' + '=' * 78)
    print('Summary: figures against their baselines measured in the same run, and targets')
    for name in names:
        path = os.path.join(results_dir, f'{name}.json')
        if codes.get(name) != 0 or not os.path.exists(path):
            print(f'  [FAILED] {name}: exit code {codes.get(name)}, no result')
            continue
        with open(path, encoding='utf-8') as f:
            doc = json.load(f)
        common.print_figures(doc.get('figures', []))
        common.print_targets(doc.get('targets', []))
        all_targets += doc.get('targets', [])
    met = sum(1 for t in all_targets if t['met'])
    print(f'{met} of {len(all_targets)} targets met; results in {results_dir}')
    return all_targets


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Run the benchmarks; exit 1 if any of them failed to run (not for a missed target)."""
    parser = argparse.ArgumentParser(description='Run the quatlos_ros benchmarks.')
    parser.add_argument('--quick', action='store_true', help='tiny sizes (smoke test)')
    parser.add_argument('--only', default='', help='comma-separated subset: '
                        + ','.join(BENCHMARKS))
    parser.add_argument('--source', action='store_true',
                        help='run the nodes from the source tree, not the console scripts')
    parser.add_argument('--results', default=common.RESULTS_DIR, help='folder for the JSON')
    parser.add_argument('--repeat', type=int, default=1,
                        help='run everything N times into <results>/run-1..N and print '
                             'the ranges (bench/summarize.py)')
    args = parser.parse_args(argv)
    names = [n.strip() for n in args.only.split(',') if n.strip()] or list(BENCHMARKS)
    unknown = [n for n in names if n not in BENCHMARKS]
    if unknown:
        parser.error(f'unknown benchmark(s): {", ".join(unknown)}')
    if args.repeat < 1:
        parser.error('--repeat must be at least 1')
    if args.repeat == 1:
        return run_set(names, args.quick, args.results, args.source)
    folders = [os.path.join(args.results, f'run-{k}') for k in range(1, args.repeat + 1)]
    code = 0
    for k, folder in enumerate(folders, 1):
        print(f'\n##### run {k} of {args.repeat} -> {folder}', flush=True)
        code = max(code, run_set(names, args.quick, folder, args.source))
    summarize.main(folders)
    return code


def run_set(names: Sequence[str], quick: bool, results_dir: str, source: bool) -> int:
    """Run ``names`` once into ``results_dir``; summary and plots; 1 if one failed to run."""
    os.makedirs(results_dir, exist_ok=True)
    machine = common.machine_info()
    print(f'quatlos_ros benchmarks on {machine["cpu_model"]}, {machine["cores"]} cores, '
          f'Python {machine["python"]}, numpy {machine["numpy"]}, rclpy {machine["rclpy"]}; '
          f'DDS on loopback ({machine["ros_automatic_discovery_range"]}, '
          f'peers {machine["ros_static_peers"]})', flush=True)
    codes = {}
    t0 = time.monotonic()
    for name in names:
        t = time.monotonic()
        codes[name] = run_one(name, quick, results_dir, source)
        print(f'  ({name}: {time.monotonic() - t:.0f} s)', flush=True)
    summarise(names, results_dir, codes)
    for path in plots.write_plots(results_dir, names):
        print(f'  plot -> {path}')
    print(f'total {time.monotonic() - t0:.0f} s')
    return 0 if all(code == 0 for code in codes.values()) else 1


if __name__ == '__main__':
    sys.exit(main())
