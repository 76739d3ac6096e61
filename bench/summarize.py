"""
Ranges of the benchmark figures over several runs (for the README's table).

Each run is a folder of ``<benchmark>.json`` files (``run_all.py --results DIR``, or
``run_all.py --repeat N``, which writes ``bench/results/run-1`` ... ``run-N``). For every
figure (:func:`common.figure`) the minimum and maximum over the runs of its value, its
baseline and their ratio; for every target, its value range and in how many runs it was
met::

    python bench/summarize.py bench/results/run-*/
    python bench/summarize.py --markdown bench/results/run-*/
"""

import argparse
import glob
import json
import os
import sys
from typing import Any, Dict, List, Optional, Sequence, Tuple

import common


def load_runs(folders: Sequence[str]) -> List[Dict[str, Dict[str, Any]]]:
    """Return per folder {benchmark name: its JSON document}."""
    runs = []
    for folder in folders:
        docs = {}
        for path in sorted(glob.glob(os.path.join(folder, '*.json'))):
            try:
                with open(path, encoding='utf-8') as f:
                    doc = json.load(f)
            except (OSError, ValueError):
                continue
            if isinstance(doc, dict) and 'benchmark' in doc:
                docs[doc['benchmark']] = doc
        if docs:
            runs.append(docs)
    return runs


def _range(values: Sequence[Optional[float]]) -> Optional[Tuple[float, float]]:
    values = [v for v in values if isinstance(v, (int, float)) and not isinstance(v, bool)]
    return (min(values), max(values)) if values else None


def summarize(runs: List[Dict[str, Dict[str, Any]]]) -> Dict[str, List[Dict[str, Any]]]:
    """
    Collect the figures and targets of ``runs``, in the order they first appear.

    Figures are matched by (benchmark, key), targets by their description; each carries
    the number of runs it appears in and the ranges.
    """
    figures: Dict[Tuple[str, str], Dict[str, Any]] = {}
    targets: Dict[str, Dict[str, Any]] = {}
    for docs in runs:
        for name, doc in docs.items():
            for f in doc.get('figures', []):
                entry = figures.setdefault((name, f['key']), {
                    'benchmark': name, 'key': f['key'], 'description': f['description'],
                    'unit': f.get('unit', ''),
                    'baseline_description': f.get('baseline_description', ''),
                    'value': [], 'baseline': [], 'ratio': []})
                for k in ('value', 'baseline', 'ratio'):
                    entry[k].append(f.get(k))
            for t in doc.get('targets', []):
                entry = targets.setdefault(t['description'], {
                    'benchmark': name, 'description': t['description'],
                    'limit': t['limit'], 'op': t['op'], 'figure': t.get('figure'),
                    'value': [], 'met': []})
                entry['value'].append(t.get('value'))
                entry['met'].append(bool(t.get('met')))
    out_figures = []
    for entry in figures.values():
        out_figures.append({**{k: v for k, v in entry.items()
                               if k not in ('value', 'baseline', 'ratio')},
                            'runs': len(entry['value']),
                            'value_range': _range(entry['value']),
                            'baseline_range': _range(entry['baseline']),
                            'ratio_range': _range(entry['ratio'])})
    out_targets = []
    for entry in targets.values():
        out_targets.append({**{k: v for k, v in entry.items() if k not in ('value', 'met')},
                            'runs': len(entry['met']), 'met_runs': sum(entry['met']),
                            'value_range': _range(entry['value'])})
    return {'figures': out_figures, 'targets': out_targets}


def format_range(r: Optional[Tuple[float, float]]) -> str:
    """Format a (min, max) pair as 'a–b' (one number when they are equal)."""
    if r is None:
        return '-'
    lo, hi = (common.format_number(float(x)) for x in r)
    return lo if lo == hi else f'{lo}–{hi}'


def verdict(target: Dict[str, Any]) -> str:
    """Return 'met', 'missed' or 'met in k of n runs'."""
    if target['met_runs'] == target['runs']:
        return 'met'
    if target['met_runs'] == 0:
        return 'missed'
    return f'met in {target["met_runs"]} of {target["runs"]} runs'


def print_text(summary: Dict[str, List[Dict[str, Any]]], n_runs: int) -> None:
    """Print the figure and target ranges as plain tables."""
    common.print_table(f'Figures over {n_runs} run(s): min–max', [
        (f['description'], f['runs'], format_range(f['value_range']), f['unit'],
         format_range(f['baseline_range']), format_range(f['ratio_range']))
        for f in summary['figures']],
        ('figure', 'runs', 'value', 'unit', 'baseline', 'ratio'))
    common.print_table(f'Targets over {n_runs} run(s)', [
        (t['description'], format_range(t['value_range']),
         f'{t["op"]} {common.format_number(t["limit"])}', verdict(t))
        for t in summary['targets']], ('target', 'value', 'limit', 'verdict'))


def print_markdown(summary: Dict[str, List[Dict[str, Any]]], n_runs: int) -> None:
    """Print the targets as the README's table: what, range over the runs, target, verdict."""
    figures = {(f['benchmark'], f['key']): f for f in summary['figures']}
    print(f'| what | range over {n_runs} runs | target | |')
    print('|---|---|---|---|')
    for t in summary['targets']:
        f = figures.get((t['benchmark'], t['figure'])) if t.get('figure') else None
        detail = ''
        if f is not None and f['baseline_range'] is not None:
            detail = (f' ({format_range(f["value_range"])} against '
                      f'{format_range(f["baseline_range"])} {f["unit"]})')
        print(f'| {t["description"]} | {format_range(t["value_range"])}{detail} | '
              f'{t["op"]} {common.format_number(t["limit"])} | {verdict(t)} |')


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Command line: ``python bench/summarize.py [--markdown] [--json PATH] DIR ...``."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('folders', nargs='+', help='one folder of JSON results per run')
    parser.add_argument('--markdown', action='store_true', help="the README's table")
    parser.add_argument('--json', default=None, help='also write the summary here')
    args = parser.parse_args(argv)
    runs = load_runs(args.folders)
    if not runs:
        print('no benchmark results in ' + ', '.join(args.folders), file=sys.stderr)
        return 1
    summary = summarize(runs)
    if args.markdown:
        print_markdown(summary, len(runs))
    else:
        print_text(summary, len(runs))
    if args.json:
        with open(args.json, 'w', encoding='utf-8') as f:
            json.dump(common.json_safe({'runs': len(runs), **summary}), f, indent=2)
            f.write('\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())
