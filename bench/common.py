"""
Shared benchmark plumbing: machine description, statistics, JSON results, the table.

Every benchmark reports ratios against a baseline measured in the same run (these
machines are noisy; absolute times drift), records the machine it ran on, and writes one
``bench/results/<name>.json``. Any process that may import rclpy runs with DDS on loopback:
importing this module sets the two variables in ``os.environ`` (and so in every child).
"""

import argparse
import datetime
import importlib.metadata
import json
import math
import os
import platform
import statistics
import subprocess
import sys
from typing import Any, Callable, Dict, Iterable, List, Optional, Sequence

BENCH_DIR = os.path.dirname(os.path.abspath(__file__))
REPO_DIR = os.path.dirname(BENCH_DIR)
RESULTS_DIR = os.path.join(BENCH_DIR, 'results')

# The source tree is what is measured when run from a checkout (``make bench`` installs
# the same code into the venv first).
if REPO_DIR not in sys.path:
    sys.path.insert(0, REPO_DIR)

from quatlos_ros.ros import loopback  # noqa: E402, I100 (needs the source tree on the path)

LOOPBACK_ENV = loopback.LOOPBACK_ENV


def loopback_env() -> Dict[str, str]:
    """
    Put DDS on loopback for this process and its children; return ``os.environ``.

    Also puts the venv on ``AMENT_PREFIX_PATH`` (the ament index of the installed package).
    """
    loopback.add_ament_prefix(loopback.apply_loopback(os.environ))
    os.environ.setdefault('PYTHONUNBUFFERED', '1')
    return os.environ


# Every benchmark process (and every process it starts) has DDS on loopback.
loopback_env()


def _cpu_model() -> str:
    try:
        with open('/proc/cpuinfo', encoding='utf-8') as f:
            for line in f:
                if line.startswith('model name'):
                    return line.split(':', 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _version(dist: str) -> Optional[str]:
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return None


def _git_commit() -> Optional[str]:
    try:
        out = subprocess.run(['git', 'rev-parse', '--short', 'HEAD'], cwd=REPO_DIR,
                             capture_output=True, text=True, timeout=5, check=False)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None


def machine_info() -> Dict[str, Any]:
    """Describe the machine and software: CPU, cores, Python, numpy, rclpy versions."""
    try:
        affinity = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        affinity = None
    try:
        with open('/proc/meminfo', encoding='utf-8') as f:
            mem_kb = int(f.readline().split()[1])
    except (OSError, ValueError, IndexError):
        mem_kb = None
    return {
        'cpu_model': _cpu_model(),
        'cores': os.cpu_count(),
        'cores_usable': affinity,
        'memory_gib': None if mem_kb is None else round(mem_kb / 2 ** 20, 1),
        'platform': platform.platform(),
        'python': platform.python_version(),
        'python_implementation': platform.python_implementation(),
        'numpy': _version('numpy'),
        'rclpy': _version('ros-jazzy-rclpy') or _version('rclpy'),
        'rmw_implementation': os.environ.get('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp'),
        'ros_automatic_discovery_range': os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE'),
        'ros_static_peers': os.environ.get('ROS_STATIC_PEERS'),
        'git_commit': _git_commit(),
        'timestamp_utc': datetime.datetime.now(datetime.timezone.utc).isoformat(
            timespec='seconds'),
    }


# --------------------------------------------------------------------- statistics

def percentile(values: Sequence[float], q: float) -> float:
    """Return the value below which q % (0–100) of the values lie, linear interpolation."""
    data = sorted(values)
    if not data:
        return math.nan
    pos = (len(data) - 1) * q / 100.0
    lo = math.floor(pos)
    hi = min(lo + 1, len(data) - 1)
    return data[lo] + (data[hi] - data[lo]) * (pos - lo)


def summary(values: Sequence[float]) -> Dict[str, float]:
    """Return median, IQR (p25, p75, width), min, max and count of ``values``."""
    values = list(values)
    p25, p75 = percentile(values, 25.0), percentile(values, 75.0)
    return {
        'median': statistics.median(values) if values else math.nan,
        'p25': p25,
        'p75': p75,
        'iqr': p75 - p25,
        'min': min(values) if values else math.nan,
        'max': max(values) if values else math.nan,
        'n': len(values),
    }


def latency_summary(values: Sequence[float]) -> Dict[str, float]:
    """Return p50, p90, p99, max, mean and count of latencies (same unit as given)."""
    values = list(values)
    return {
        'p50': percentile(values, 50.0),
        'p90': percentile(values, 90.0),
        'p99': percentile(values, 99.0),
        'max': max(values) if values else math.nan,
        'mean': statistics.fmean(values) if values else math.nan,
        'n': len(values),
    }


def ratio(a: float, b: float) -> float:
    """Return ``a / b`` (nan when either is missing or ``b`` is 0 or not finite)."""
    if a is None or b is None or not (b and math.isfinite(b)):
        return math.nan
    return a / b


# ------------------------------------------------------------------------ results

def json_safe(value: Any) -> Any:
    """Make ``value`` JSON-safe: numpy scalars to Python, non-finite floats to None."""
    if isinstance(value, dict):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if hasattr(value, 'item') and not isinstance(value, (str, bytes)):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def write_result(name: str, result: Dict[str, Any],
                 results_dir: Optional[str] = None) -> str:
    """
    Write ``result`` with the machine description to ``<results_dir>/<name>.json``.

    Returns the path written. Non-finite numbers become ``null`` (strict JSON).
    """
    results_dir = results_dir or RESULTS_DIR
    os.makedirs(results_dir, exist_ok=True)
    doc = {'benchmark': name, 'machine': machine_info()}
    doc.update(result)
    path = os.path.join(results_dir, f'{name}.json')
    with open(path, 'w', encoding='utf-8') as f:
        json.dump(json_safe(doc), f, indent=2, allow_nan=False)
        f.write('\n')
    return path


def figure(key: str, description: str, value: Optional[float], unit: str = '',
           baseline: Optional[float] = None, baseline_description: str = '',
           ratio_value: Optional[float] = None) -> Dict[str, Any]:
    """
    Return a headline figure: its value, the baseline measured in the same run, the ratio.

    ``ratio_value`` defaults to ``value / baseline``; pass the median of paired ratios
    when the benchmark took them (the figure's ratio is then not a ratio of medians).
    ``bench/summarize.py`` gives the range of each figure over several runs.
    """
    if ratio_value is None and baseline is not None and value is not None:
        ratio_value = ratio(value, baseline)
    return {'key': key, 'description': description, 'value': value, 'unit': unit,
            'baseline': baseline, 'baseline_description': baseline_description,
            'ratio': ratio_value}


def target(description: str, value: Optional[float], limit: float, op: str,
           figure_key: Optional[str] = None) -> Dict[str, Any]:
    """
    Return a target record: ``value op limit`` (op '<=' or '>='), and whether it is met.

    ``figure_key``: the key of the figure (:func:`figure`) the target is set on.
    """
    if value is None or not math.isfinite(value):
        met = False
    elif op == '<=':
        met = value <= limit
    elif op == '>=':
        met = value >= limit
    else:
        raise ValueError(f'op must be <= or >=, got {op!r}')
    return {'description': description, 'value': value, 'limit': limit, 'op': op,
            'met': bool(met), 'figure': figure_key}


# -------------------------------------------------------------------------- table

def format_number(value: Any) -> str:
    """Format a number compactly for the table (3 significant digits, thousands)."""
    if value is None:
        return '-'
    if isinstance(value, bool):
        return 'yes' if value else 'no'
    if isinstance(value, int):
        return f'{value:,}'
    if isinstance(value, float):
        if not math.isfinite(value):
            return str(value)
        if value != 0.0 and (abs(value) >= 1e5 or abs(value) < 1e-3):
            return f'{value:.3g}'
        if abs(value) >= 100:
            return f'{value:,.0f}'
        return f'{value:.3g}'
    return str(value)


def print_table(title: str, rows: Iterable[Sequence[Any]],
                header: Sequence[str] = ('measure', 'value', 'unit')) -> None:
    """Print a plain-text table with a title."""
    rows = [[format_number(c) for c in row] for row in rows]
    header = list(header)
    widths = [max(len(str(h)), *(len(r[i]) for r in rows)) if rows else len(str(h))
              for i, h in enumerate(header)]
    line = '  '.join('-' * w for w in widths)
    print(f'\n{title}')
    print('  '.join(str(h).ljust(w) for h, w in zip(header, widths)))
    print(line)
    for r in rows:
        print('  '.join(c.ljust(w) for c, w in zip(r, widths)))


def print_figures(figures: List[Dict[str, Any]]) -> None:
    """Print each figure with its baseline and their ratio."""
    for f in figures:
        base = ''
        if f.get('baseline') is not None:
            base = (f' against {format_number(f["baseline"])} {f["unit"]}'
                    f' ({f["baseline_description"]})')
        ratio_text = '' if f.get('ratio') is None else f', ratio {format_number(f["ratio"])}'
        print(f'  {f["description"]}: {format_number(f["value"])} {f["unit"]}{base}'
              f'{ratio_text}')


def print_targets(targets: List[Dict[str, Any]]) -> None:
    """Print each target with its value and MET / MISSED."""
    for t in targets:
        flag = 'MET   ' if t['met'] else 'MISSED'
        print(f'  [{flag}] {t["description"]}: {format_number(t["value"])} '
              f'(target {t["op"]} {format_number(t["limit"])})')


def cli(run: Callable[..., Any], doc: str, argv: Optional[Sequence[str]] = None,
        nodes: bool = False) -> int:
    """
    Parse a benchmark's command line and call ``run(quick, results[, source])``.

    ``--quick`` (tiny sizes, the smoke test), ``--results DIR`` (folder for the JSON) and,
    for benchmarks that start nodes, ``--source`` (run them from the source tree).
    """
    parser = argparse.ArgumentParser(description=doc.strip().splitlines()[0])
    parser.add_argument('--quick', action='store_true', help='tiny sizes (smoke test)')
    parser.add_argument('--results', default=None, help='folder for the JSON')
    if nodes:
        parser.add_argument('--source', action='store_true',
                            help='run the nodes from the source tree, not the console '
                                 'scripts')
    args = parser.parse_args(argv)
    if nodes:
        run(args.quick, args.results, args.source)
    else:
        run(args.quick, args.results)
    return 0
