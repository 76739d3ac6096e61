"""
The benchmark plots (matplotlib, Agg): written next to the JSON by ``run_all.py``.

- ``latency.png`` from ``node.json``: the round-trip distributions of the guidance node
  and the bare echo node (histogram and CDF), p50 and p99 marked.
- ``fleet_speedup.png`` from ``fleet.json``, once the fleet benchmark writes one: the
  vectorised fleet's speed-up over serial runs against the fleet size, the target
  (8x, issue 13) drawn. The fleet JSON must hold ``speedup_vs_fleet_size``, a list of
  ``{"missions": int, "speedup": float}`` (extra keys are ignored; an optional
  ``"memory_bytes"`` per entry is plotted on a second axis).

Each plot is written only when its results exist; :func:`write_plots` returns the paths.
"""

import json
import os
from typing import Any, Dict, List, Optional, Sequence

import matplotlib

matplotlib.use('Agg')

import matplotlib.pyplot as plt  # noqa: E402, I100 (after the backend is chosen)
import matplotlib.ticker  # noqa: E402
import numpy as np  # noqa: E402

#: The fleet's speed-up target over serial runs (issue 13, item 2).
FLEET_TARGET = 8.0
COLOURS = {'guidance': '#1f77b4', 'echo': '#7f7f7f'}


def _load(path: str) -> Optional[Dict[str, Any]]:
    try:
        with open(path, encoding='utf-8') as f:
            return json.load(f)
    except (OSError, ValueError):
        return None


def plot_latency(doc: Dict[str, Any], path: str) -> str:
    """Plot ``latency_samples_us`` of a node.json (guidance vs echo) to ``path``."""
    samples = {name: np.asarray(v, dtype=float)
               for name, v in doc['latency_samples_us'].items() if len(v)}
    if not samples:
        raise ValueError('no latency samples')
    fig, (hist, cdf) = plt.subplots(1, 2, figsize=(11, 4.2))
    top = max(np.percentile(v, 99.5) for v in samples.values())
    bins = np.linspace(0.0, top, 80)
    for name, values in samples.items():
        colour = COLOURS.get(name)
        p50, p99 = np.percentile(values, [50, 99])
        hist.hist(values, bins=bins, alpha=0.55, color=colour,
                  label=f'{name} (n={len(values):,})')
        xs = np.sort(values)
        cdf.plot(xs, np.arange(1, len(xs) + 1) / len(xs), color=colour,
                 label=f'{name}: p50 {p50:.0f} µs, p99 {p99:.0f} µs')
        for ax in (hist, cdf):
            ax.axvline(p50, color=colour, linestyle='--', linewidth=1)
            ax.axvline(p99, color=colour, linestyle=':', linewidth=1)
    hist.set_xlabel('round trip, µs')
    hist.set_ylabel('messages')
    hist.set_title('odometry → desired_attitude round trip')
    hist.legend()
    cdf.set_xscale('log')
    cdf.xaxis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
    cdf.set_xlabel('round trip, µs (log)')
    cdf.set_ylabel('fraction ≤ x')
    cdf.set_title('CDF (dashed p50, dotted p99)')
    cdf.grid(True, which='both', alpha=0.3)
    cdf.legend(loc='lower right')
    ratio = doc.get('latency_ratio_guidance_over_echo', {})
    if ratio.get('p50') is not None:
        fig.suptitle(f'guidance_node vs bare echo node: p50 {ratio["p50"]:.2f}x, '
                     f'p99 {ratio.get("p99") or float("nan"):.2f}x '
                     f'({doc.get("machine", {}).get("timestamp_utc", "")})')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_fleet_speedup(doc: Dict[str, Any], path: str) -> str:
    """Plot ``speedup_vs_fleet_size`` of a fleet.json to ``path``."""
    points = sorted(doc['speedup_vs_fleet_size'], key=lambda p: p['missions'])
    if not points:
        raise ValueError('no fleet results')
    sizes = np.array([p['missions'] for p in points], dtype=float)
    speedup = np.array([p['speedup'] for p in points], dtype=float)
    fig, ax = plt.subplots(figsize=(7, 4.2))
    ax.plot(sizes, speedup, 'o-', color=COLOURS['guidance'], label='vectorised / serial')
    ax.axhline(FLEET_TARGET, color='#d62728', linestyle='--',
               label=f'target {FLEET_TARGET:g}x')
    ax.axhline(1.0, color='#7f7f7f', linewidth=0.8)
    ax.set_xscale('log')
    ax.xaxis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
    ax.set_xlabel('fleet size (missions)')
    ax.set_ylabel('speed-up over serial')
    ax.grid(True, which='both', alpha=0.3)
    memory = [p.get('memory_bytes') for p in points]
    if all(m is not None for m in memory):
        mem_ax = ax.twinx()
        mem_ax.plot(sizes, np.array(memory, dtype=float) / 2 ** 20, 's:', color='#2ca02c',
                    label='memory')
        mem_ax.set_ylabel('memory, MiB')
        mem_ax.legend(loc='lower right')
    ax.legend(loc='upper left')
    ax.set_title('vectorised fleet speed-up against fleet size')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


#: (results file, plot file, plotting function, key that must be in the results)
PLOTS = [
    ('node.json', 'latency.png', plot_latency, 'latency_samples_us'),
    ('fleet.json', 'fleet_speedup.png', plot_fleet_speedup, 'speedup_vs_fleet_size'),
]


def write_plots(results_dir: str, names: Sequence[str] = ()) -> List[str]:
    """Write every plot whose results exist in ``results_dir``; return the paths."""
    written = []
    for source, target, plot, key in PLOTS:
        if names and os.path.splitext(source)[0] not in names:
            continue
        doc = _load(os.path.join(results_dir, source))
        if doc is None or not doc.get(key):
            continue
        written.append(plot(doc, os.path.join(results_dir, target)))
    return written
