"""
The arithmetic of ``mutation/sample.py``: a sample of unrun mutants estimating a score.

Pure functions (the tool's mutmut parts are not imported): the Wilson interval against
scipy's binomial distribution and textbook values, the estimate against exhaustive
counting on synthetic packages, and a seeded draw.
"""

import importlib.util
import os
import random

from hypothesis import given, settings
from hypothesis import strategies as st
import paths
import pytest

_SPEC = importlib.util.spec_from_file_location(
    'mutation_sample', os.path.join(paths.REPO, 'mutation', 'sample.py'))
sample = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(sample)


def test_wilson_interval_matches_the_textbook_values():
    # Wilson (1927) / Newcombe (1998), example: 81 of 263, 95 %: 0.2553–0.3662.
    low, high = sample.wilson(81, 263)
    assert low == pytest.approx(0.2553, abs=5e-5)
    assert high == pytest.approx(0.3662, abs=5e-5)
    # All successes: the upper bound is 1, the lower one z²-shrunk (n / (n + z²)).
    low, high = sample.wilson(150, 150)
    assert high == 1.0
    assert low == pytest.approx(150 / (150 + sample.Z95 ** 2))


@given(st.integers(1, 400).flatmap(lambda n: st.tuples(st.integers(0, n), st.just(n))))
@settings(max_examples=200)
def test_wilson_interval_holds_the_proportion_and_narrows_with_more_trials(case):
    successes, trials = case
    low, high = sample.wilson(successes, trials)
    assert 0.0 <= low <= successes / trials <= high <= 1.0
    low_2, high_2 = sample.wilson(2 * successes, 2 * trials)     # same rate, twice the data
    assert high_2 - low_2 < high - low


def test_wilson_interval_covers_the_true_rate_about_95_percent_of_the_time():
    scipy_stats = pytest.importorskip('scipy.stats')
    trials, rate = 150, 0.96
    coverage = sum(scipy_stats.binom.pmf(k, trials, rate)
                   for k in range(trials + 1)
                   if sample.wilson(k, trials)[0] <= rate <= sample.wilson(k, trials)[1])
    assert 0.92 <= coverage <= 0.99, coverage


def test_the_estimate_is_exact_when_the_sample_is_the_whole_pool():
    # 1,000 judged outside, 900 detected; a pool of 200, all sampled: 190 detected, 4 eq.
    r = sample.estimate(900, 1000, 200, {'size': 200, 'equivalent': 4, 'detected': 190})
    assert r['score'] == pytest.approx(100.0 * (900 + 190) / (1000 + 196))
    assert r['low'] <= r['score'] <= r['high']
    assert r['sample_rate'] == pytest.approx(100.0 * 190 / 196)


def test_the_estimate_of_a_random_sample_is_unbiased():
    # A synthetic package: the pool's verdicts known, many seeded samples drawn from it.
    rng = random.Random(7)
    pool = ['detected'] * 930 + ['survived'] * 40 + ['equivalent'] * 30
    truth = 100.0 * (5000 + 930) / (5200 + 970)
    scores, covered = [], 0
    for _ in range(400):
        drawn = rng.sample(pool, 100)
        r = sample.estimate(5000, 5200, len(pool),
                            {'size': 100, 'equivalent': drawn.count('equivalent'),
                             'detected': drawn.count('detected')})
        scores.append(r['score'])
        covered += r['low'] <= truth <= r['high']
    assert sum(scores) / len(scores) == pytest.approx(truth, abs=0.05)
    assert covered / 400 >= 0.9


def test_the_estimate_refuses_samples_that_estimate_nothing():
    with pytest.raises(ValueError):
        sample.estimate(10, 10, 5, {'size': 3, 'equivalent': 3, 'detected': 0})
    with pytest.raises(ValueError):
        sample.estimate(10, 10, 5, {'size': 3, 'equivalent': 0, 'detected': 4})
    with pytest.raises(ValueError):
        sample.wilson(1, 0)


def test_a_draw_is_seeded_uniform_and_per_package():
    unrun = {'a': [f'a{i}' for i in range(50)], 'b': [f'b{i}' for i in range(5)]}
    first = sample.draw(unrun, 10, seed=3)
    assert first == sample.draw({'b': unrun['b'][::-1], 'a': unrun['a'][::-1]}, 10, seed=3)
    assert first != sample.draw(unrun, 10, seed=4)
    assert sum(n.startswith('a') for n in first) == 10
    assert sorted(n for n in first if n.startswith('b')) == sorted(unrun['b'])
    assert len(set(first)) == len(first)
