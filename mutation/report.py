"""
Mutation-testing report: score per module and every surviving mutant (make mutation).

Reads mutmut's results (``out/mutation/mutants/**.meta``, written by ``mutmut run``) and
the committed list of equivalent mutants (``mutation/equivalent.toml``), and writes
``out/mutation/report.json`` and ``out/mutation/report.md``.

Per module: mutants generated, killed, timeouts, equivalent, survived (a surviving mutant
includes one in a function no test reaches), and the score
``(killed + timeouts) / (generated - equivalent)``. Every survivor is listed with its
file, line, function and diff. An equivalent mutant is recognised by its content (the
source line and the mutated line, in a named function), never by mutmut's numbering, so an
entry survives edits elsewhere in the file; an entry that matches no survivor is listed
with the reason (killed after all, not run, or no such mutant any more).

Run from the repository root with the mutation venv's Python (it imports mutmut, whose
configuration is ``[mutmut]`` in setup.cfg)::

    .venv-mutation/bin/python mutation/report.py [--modules quatlos_ros/guidance/path.py ...]
"""

import argparse
import json
import os
import sys
import tomllib

from mutmut.configuration import get_mutants_dir
from mutmut.mutation.data import SourceFileMutationData
from mutmut.mutation.diff_apply import get_diff_for_mutant
from mutmut.stats import status_by_exit_code
from mutmut.utils.file_utils import walk_mutatable_files
from mutmut.utils.format_utils import orig_function_and_class_names_from_key

EQUIVALENT = os.path.join('mutation', 'equivalent.toml')
OUT = os.path.join('out', 'mutation')
#: The bar for every module except those listed in equivalent.toml's ``[baseline_only]``.
TARGET = 95.0

#: mutmut's statuses, grouped into the report's columns.
KILLED = {'killed', 'segfault', 'caught by type check'}
TIMEOUT = {'timeout'}
SURVIVED = {'survived', 'no tests'}


def load_equivalents(path: str) -> dict:
    """Return the parsed equivalent list: ``{'mutant': [...], 'baseline_only': {...}}``."""
    if not os.path.exists(path):
        return {'mutant': [], 'baseline_only': {}}
    with open(path, 'rb') as f:
        data = tomllib.load(f)
    for i, entry in enumerate(data.get('mutant', [])):
        missing = {'file', 'function', 'line', 'mutated', 'reason'} - set(entry)
        if missing:
            sys.exit(f'{path}: entry {i} lacks {sorted(missing)}')
        if not entry['reason'].strip():
            sys.exit(f'{path}: entry {i} ({entry["file"]} {entry["line"]!r}) has no reason')
    data.setdefault('mutant', [])
    data.setdefault('baseline_only', {})
    return data


def _changed_lines(diff: str):
    """Return the removed and added lines of a unified diff, stripped, one string each."""
    removed, added = [], []
    for line in diff.splitlines():
        if line.startswith(('---', '+++')):
            continue
        if line.startswith('-'):
            removed.append(line[1:].strip())
        elif line.startswith('+'):
            added.append(line[1:].strip())
    return '\n'.join(removed), '\n'.join(added)


def _function(key: str) -> str:
    name, cls = orig_function_and_class_names_from_key(key)
    return f'{cls}.{name}' if cls else name


def _hunk(diff: str) -> str:
    """Return the diff without its file header lines."""
    return '\n'.join(line for line in diff.splitlines()
                     if not line.startswith(('---', '+++')))


def _match(entries, path: str, key: str):
    """Return the index of the equivalent entry describing mutant ``key``, or None."""
    removed, added = _changed_lines(get_diff_for_mutant(key, path=path))
    function = _function(key)
    return next((i for i, e in enumerate(entries)
                 if e['file'] == path and e['function'] == function
                 and ' '.join(e['line'].split()) == ' '.join(removed.split())
                 and ' '.join(e['mutated'].split()) == ' '.join(added.split())),
                None)


def columns(equivalents, modules=()):
    """
    Yield ``(file, mutant, column)`` for every mutant of the mutated files.

    column: 'detected' (killed or timed out), 'equivalent', 'survived' (or any other
    verdict that is not a kill), or None (not run yet).
    """
    entries = equivalents['mutant']
    for path in sorted(str(p) for p in walk_mutatable_files()):
        if modules and path not in modules:
            continue
        data = SourceFileMutationData(path=path)
        data.load()
        for key, code in sorted(data.exit_code_by_key.items()):
            status = status_by_exit_code[code]
            if status in KILLED or status in TIMEOUT:
                yield path, key, 'detected'
            elif status == 'not checked':
                yield path, key, None
            elif _match(entries, path, key) is not None:
                yield path, key, 'equivalent'
            else:
                yield path, key, 'survived'


def collect(modules, equivalents):
    """Return ``(per-module rows, survivors, stale equivalents)``."""
    entries = equivalents['mutant']
    used = [False] * len(entries)
    rows, survivors = [], []
    mutatable = sorted(str(p) for p in walk_mutatable_files())
    for path in mutatable:
        if modules and path not in modules:
            continue
        data = SourceFileMutationData(path=path)
        data.load()
        if not data.exit_code_by_key:
            continue                      # nothing to mutate (an __init__.py) or not run
        counts = {'generated': 0, 'killed': 0, 'timeout': 0, 'equivalent': 0,
                  'survived': 0, 'not_checked': 0, 'other': 0}
        for key, code in sorted(data.exit_code_by_key.items()):
            counts['generated'] += 1
            status = status_by_exit_code[code]
            if status in KILLED:
                counts['killed'] += 1
                continue
            if status in TIMEOUT:
                counts['timeout'] += 1
                continue
            if status == 'not checked':
                counts['not_checked'] += 1
                continue
            match = _match(entries, path, key)
            if match is not None:
                used[match] = True
                counts['equivalent'] += 1
                continue
            if status in SURVIVED:
                counts['survived'] += 1
            else:
                counts['other'] += 1
            span = data.source_span_by_key.get(key)
            survivors.append({'file': path, 'line': span.start_line if span else None,
                              'function': _function(key), 'status': status, 'mutant': key,
                              'diff': _hunk(get_diff_for_mutant(key, path=path))})
        detected = counts['killed'] + counts['timeout']
        judged = counts['generated'] - counts['equivalent'] - counts['not_checked']
        counts['score'] = round(100.0 * detected / judged, 1) if judged else None
        counts['module'] = path
        counts['target'] = (None if path in equivalents['baseline_only'] else TARGET)
        rows.append(counts)
    stale = []
    for entry, matched in zip(entries, used):
        # an entry of a file this run does not mutate (make mutation-ros's, in make
        # mutation) is not stale
        if matched or entry['file'] not in (modules or mutatable):
            continue
        stale.append(dict(entry, why=_why_unmatched(entry)))
    return rows, survivors, stale


def _why_unmatched(entry) -> str:
    """Tell why an equivalent entry matched no survivor: killed, not run, or gone."""
    data = SourceFileMutationData(path=entry['file'])
    data.load()
    for key, code in data.exit_code_by_key.items():
        if _function(key) != entry['function']:
            continue
        removed, added = _changed_lines(get_diff_for_mutant(key, path=entry['file']))
        if (' '.join(entry['line'].split()) == ' '.join(removed.split())
                and ' '.join(entry['mutated'].split()) == ' '.join(added.split())):
            status = status_by_exit_code[code]
            if status == 'not checked':
                return 'not run in this report'
            return f'{status}: not equivalent after all, remove the entry'
    return 'no such mutant any more: the code changed, update or remove the entry'


def _total(rows):
    total = {k: sum(r[k] for r in rows) for k in
             ('generated', 'killed', 'timeout', 'equivalent', 'survived', 'not_checked',
              'other')}
    judged = total['generated'] - total['equivalent'] - total['not_checked']
    total['score'] = (round(100.0 * (total['killed'] + total['timeout']) / judged, 1)
                      if judged else None)
    return total


def markdown(rows, survivors, stale, equivalents, wall_time=None) -> str:
    """Return the report as Markdown."""
    lines = ['# Mutation testing report', '']
    if wall_time is not None:
        lines += [f'mutmut run: {wall_time / 60.0:.1f} min wall time.', '']
    lines += ['Score = (killed + timeouts) / (generated - equivalent); a survivor includes '
              'a mutant no test reaches. Target: '
              f'{TARGET:g} % for every module not marked baseline-only.', '',
              '| module | generated | killed | timeouts | equivalent | survived | '
              'not run | score | target |',
              '|---|---:|---:|---:|---:|---:|---:|---:|---|']

    def row(name, r, target):
        score = '–' if r['score'] is None else f'{r["score"]:.1f} %'
        return (f'| {name} | {r["generated"]} | {r["killed"]} | {r["timeout"]} | '
                f'{r["equivalent"]} | {r["survived"] + r["other"]} | {r["not_checked"]} | '
                f'{score} | {target} |')

    for r in rows:
        if r['target'] is None:
            target = 'baseline only: ' + equivalents['baseline_only'][r['module']]
        elif r['score'] is not None and r['score'] >= r['target']:
            target = f'≥ {r["target"]:g} % met'
        else:
            target = f'≥ {r["target"]:g} % **not met**'
        lines.append(row(f'`{r["module"]}`', r, target))
    for package in sorted({os.path.dirname(r['module']) for r in rows}):
        members = [r for r in rows if os.path.dirname(r['module']) == package]
        held = [r for r in members if r['target'] is not None]
        lines.append(row(f'**{package}/**', _total(members), ''))
        if held and len(held) < len(members):
            lines.append(row(f'**{package}/** held to the target', _total(held), ''))
    lines.append(row('**all**', _total(rows), ''))
    lines += ['', f'## Surviving mutants ({len(survivors)})', '']
    if not survivors:
        lines.append('None.')
    for s in survivors:
        lines += [f'### `{s["file"]}:{s["line"]}` in `{s["function"]}` ({s["status"]})', '',
                  f'mutmut name: `{s["mutant"]}`', '', '```diff', s['diff'], '```', '']
    if stale:
        lines += ['', f'## Equivalent entries that matched no survivor ({len(stale)})', '']
        for e in stale:
            lines.append(f'- `{e["file"]}` `{e["function"]}`: `{e["line"]}` → '
                         f'`{e["mutated"]}`: {e["why"]}')
    return '\n'.join(lines) + '\n'


def main(argv=None) -> int:
    """Write the report; return 0 (the report informs, it does not gate)."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--modules', nargs='*', default=[],
                        help='source files to report on (default: every mutated file)')
    parser.add_argument('--equivalent', default=EQUIVALENT)
    parser.add_argument('--out', default=OUT)
    parser.add_argument('--wall-time', type=float, default=None,
                        help='wall time of the mutmut run, s, to state in the report')
    args = parser.parse_args(argv)
    if not os.path.isdir(get_mutants_dir()):
        sys.exit(f'no mutmut results in {get_mutants_dir()}: run `make mutation` first')
    equivalents = load_equivalents(args.equivalent)
    rows, survivors, stale = collect(set(args.modules), equivalents)
    os.makedirs(args.out, exist_ok=True)
    with open(os.path.join(args.out, 'report.json'), 'w') as f:
        packages = {package: _total([r for r in rows if os.path.dirname(r['module']) == package])
                    for package in sorted({os.path.dirname(r['module']) for r in rows})}
        json.dump({'modules': rows, 'packages': packages, 'total': _total(rows),
                   'survivors': survivors,
                   'stale_equivalents': stale, 'wall_time_s': args.wall_time}, f, indent=2)
    text = markdown(rows, survivors, stale, equivalents, args.wall_time)
    with open(os.path.join(args.out, 'report.md'), 'w') as f:
        f.write(text)
    print(text.split('\n## Surviving')[0].rstrip())
    print(f'\n{len(survivors)} surviving mutant(s); details in '
          f'{os.path.join(args.out, "report.md")}')
    gone = [e for e in stale if e['why'] != 'not run in this report']
    if gone:
        print(f'{len(gone)} entr(y/ies) of {args.equivalent} to update: see the report')
    return 0


if __name__ == '__main__':
    sys.exit(main())
