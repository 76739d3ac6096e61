"""
A random sample of the mutants not yet run, and the package scores it estimates.

A full mutmut run of the core takes hours on a small machine. Where it has not finished,
a uniform random sample of the mutants that have no verdict yet, run by mutmut like any
other, estimates how the rest would score (random mutant sampling: the sample's kill rate
is an unbiased estimate of the unrun mutants' one). Per package the estimate combines the
verdicts of the mutants that had one when the sample was drawn with the sample's rate for
the pool it was drawn from (the mutants without a verdict then; what ran of the pool
since, in mutmut's cheapest-first order, is no random part of it and is not used)::

    score = (detected + N_pool * d / n) / (judged + N_pool * j / n)

``detected`` / ``judged``: killed + timeouts and generated − equivalent outside the pool;
``N_pool``: the pool's size; ``n``, ``e``, ``d``, ``j = n − e``: the sample's size,
equivalents, detected and judged. The interval is the Wilson 95 % interval of ``d / j``
carried through the same formula. The sample must be fully run before it estimates
anything, unless ``--unrun-as-survived`` counts the mutants outside the pool that have
no verdict as survivors (the estimate is then a lower bound).

From the repository root, with the mutation venv's Python (``make mutation-sample``)::

    .venv-mutation/bin/python mutation/sample.py draw --per-package 150 --seed 1
    .venv-mutation/bin/mutmut run $(cat out/mutation/sample.txt)
    .venv-mutation/bin/python mutation/sample.py estimate
"""

import argparse
import json
import math
import os
import random
import sys
from typing import Dict, List, Sequence, Tuple

SAMPLE = os.path.join('out', 'mutation', 'sample.json')
#: z of the two-sided 95 % interval.
Z95 = 1.959963984540054


def wilson(successes: int, trials: int, z: float = Z95) -> Tuple[float, float]:
    """Return the Wilson score interval (low, high) of a binomial proportion."""
    if trials <= 0:
        raise ValueError('the interval of no trials is undefined')
    if not 0 <= successes <= trials:
        raise ValueError(f'{successes} successes in {trials} trials')
    p = successes / trials
    denominator = 1.0 + z * z / trials
    centre = (p + z * z / (2 * trials)) / denominator
    half = z * math.sqrt(p * (1.0 - p) / trials + z * z / (4 * trials * trials)) / denominator
    # The ends are exact at p = 0 and p = 1 (the formula gives them up to rounding).
    low = 0.0 if successes == 0 else max(0.0, centre - half)
    high = 1.0 if successes == trials else min(1.0, centre + half)
    return low, high


def estimate(detected: int, judged: int, pool: int,
             sample: Dict[str, int]) -> Dict[str, float]:
    """
    Return the estimated score of a package (%, with its 95 % interval).

    ``sample``: counts of the fully run sample, keys ``size``, ``equivalent``, ``detected``.
    """
    n, e, d = sample['size'], sample['equivalent'], sample['detected']
    j = n - e
    if n <= 0 or j <= 0:
        raise ValueError('a sample with no judged mutant estimates nothing')
    if not 0 <= d <= j:
        raise ValueError(f'{d} detected of {j} judged in the sample')

    def score(rate: float) -> float:
        return 100.0 * (detected + pool * rate * j / n) / (judged + pool * j / n)
    low, high = wilson(d, j)
    return {'score': score(d / j), 'low': score(low), 'high': score(high),
            'sample_rate': 100.0 * d / j}


def draw(unrun: Dict[str, Sequence[str]], per_package: int, seed: int) -> List[str]:
    """Return a seeded uniform sample of ``per_package`` mutants of each package."""
    rng = random.Random(seed)
    names: List[str] = []
    for package in sorted(unrun):
        pool = sorted(unrun[package])
        names += rng.sample(pool, min(per_package, len(pool)))
    return names


def _package(path: str) -> str:
    return os.path.dirname(path)


def _verdicts():
    """Yield ``(package, mutant, column)`` for every mutant (column None: not run)."""
    import report                         # mutation/report.py: needs mutmut
    equivalents = report.load_equivalents(report.EQUIVALENT)
    for path, key, column in report.columns(equivalents):
        yield _package(path), key, column


def _draw(args) -> int:
    unrun: Dict[str, List[str]] = {}
    for package, key, column in _verdicts():
        unrun.setdefault(package, [])
        if column is None:
            unrun[package].append(key)
    names = draw(unrun, args.per_package, args.seed)
    os.makedirs(os.path.dirname(SAMPLE), exist_ok=True)
    with open(SAMPLE, 'w') as f:
        json.dump({'seed': args.seed, 'pool': unrun, 'sample': names}, f)
    with open(os.path.splitext(SAMPLE)[0] + '.txt', 'w') as f:
        f.write('\n'.join(names) + '\n')
    for package, pool in sorted(unrun.items()):
        print(f'{package}/: {len(pool)} mutants without a verdict')
    print(f'{len(names)} drawn (seed {args.seed}): {SAMPLE}')
    return 0


def _estimate(args) -> int:
    with open(SAMPLE) as f:
        drawn = json.load(f)
    sample = set(drawn['sample'])
    pool = {key for keys in drawn['pool'].values() for key in keys}
    counts: Dict[str, Dict[str, int]] = {}
    for package, key, column in _verdicts():
        c = counts.setdefault(package, {'detected': 0, 'judged': 0, 'size': 0,
                                        'equivalent': 0, 's_detected': 0, 'unrun': 0,
                                        'counted_survived': 0})
        if key in sample:
            if column is None:
                c['unrun'] += 1
                continue
            c['size'] += 1
            c['equivalent'] += column == 'equivalent'
            c['s_detected'] += column == 'detected'
        elif key in pool:
            continue
        elif column is None:
            if args.unrun_as_survived:    # a lower bound: as if it survived
                c['judged'] += 1
                c['counted_survived'] += 1
            else:
                c['unrun'] += 1           # not run (or new since the draw)
        elif column != 'equivalent':
            c['judged'] += 1
            c['detected'] += column == 'detected'
    status = 0
    for package, c in sorted(counts.items()):
        if c['unrun']:
            print(f'{package}/: {c["unrun"]} mutants of the sample or outside the pool not '
                  f'run: nothing estimated')
            status = 1
            continue
        if not c['size']:
            continue
        r = estimate(c['detected'], c['judged'], len(drawn['pool'][package]),
                     {'size': c['size'], 'equivalent': c['equivalent'],
                      'detected': c['s_detected']})
        print(f'{package}/: sample {c["s_detected"]} detected of {c["size"] - c["equivalent"]} '
              f'judged ({c["equivalent"]} equivalent, {r["sample_rate"]:.1f} %); with the '
              f'{c["judged"]} judged outside its pool ({c["detected"]} detected) and '
              f'{len(drawn["pool"][package])} in the pool: score {r["score"]:.1f} % '
              f'(95 % interval {r["low"]:.1f}–{r["high"]:.1f} %)'
              + (f'; {c["counted_survived"]} unrun outside the pool counted as survivors'
                 if c['counted_survived'] else ''))
    return status


def main(argv=None) -> int:
    """Draw a sample (``draw``) or estimate from a run one (``estimate``)."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    sub = parser.add_subparsers(dest='command', required=True)
    d = sub.add_parser('draw', help='draw a random sample of the mutants without a verdict')
    d.add_argument('--per-package', type=int, default=150)
    d.add_argument('--seed', type=int, default=1)
    e = sub.add_parser('estimate', help='estimate the package scores from the run sample')
    e.add_argument('--unrun-as-survived', action='store_true',
                   help='count mutants outside the pool without a verdict as survivors '
                        '(a lower bound) instead of estimating nothing')
    args = parser.parse_args(argv)
    return _draw(args) if args.command == 'draw' else _estimate(args)


if __name__ == '__main__':
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    sys.exit(main())
