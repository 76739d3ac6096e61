"""
Set-up for mutation testing (docs/mutation-testing.md); inert in normal runs.

Imported by the conftest of each test folder mutmut runs (``test/unit`` for
``make mutation``, ``test/node`` for ``make mutation-ros``):

- ``--hypothesis-profile=mutation`` (given by ``make mutation`` and the mutant sample in
  ``test/mutation``) makes every property test draw the same examples on every run, with
  no example database and no deadline: a mutant's verdict then depends on the code alone,
  never on luck or on the slower mutated code tripping a time limit.
- Under mutmut (``MUTANT_UNDER_TEST`` set), the package's memoised functions (``lru_cache``,
  e.g. the compiled vehicle model) are cleared before every test. mutmut forks each mutant
  from a process that has already run the suite, so a cached object built by the original
  code would otherwise stand in for the mutated one, and only the first test that built it
  would count as reaching it.
- Under mutmut, a mutant's tests run fastest first (by the durations in mutmut's stats
  file, in the directory mutmut runs them from). mutmut stops at the first failure, and
  most mutants are caught by a quick unit test: run after a 7 s closed-loop test, each
  such kill would cost the whole closed loop.
"""

import json
import os
import sys

from hypothesis import HealthCheck, settings
import pytest

settings.register_profile(
    'mutation', derandomize=True, database=None, deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.differing_executors])


#: mutmut's statistics (per-test durations), relative to the directory it runs tests in.
MUTMUT_STATS = 'mutmut-stats.json'


def pytest_collection_modifyitems(config, items):
    """Under mutmut, with a mutant active, order the tests by their measured duration."""
    if '__mutmut_' not in os.environ.get('MUTANT_UNDER_TEST', ''):
        return
    try:
        with open(MUTMUT_STATS, encoding='utf-8') as f:
            duration = json.load(f)['duration_by_test']
    except (OSError, ValueError, KeyError):
        return                            # no stats: keep pytest's order
    order = {id(item): i for i, item in enumerate(items)}
    items.sort(key=lambda item: (duration.get(item.nodeid, float('inf')), order[id(item)]))


@pytest.fixture(autouse=True)
def _no_cached_results_under_mutmut():
    if 'MUTANT_UNDER_TEST' in os.environ:
        for name, module in list(sys.modules.items()):
            if name == 'quatlos_ros' or name.startswith('quatlos_ros.'):
                for value in list(vars(module).values()):
                    if callable(getattr(value, 'cache_clear', None)) and \
                            hasattr(value, 'cache_info'):
                        value.cache_clear()
    yield
