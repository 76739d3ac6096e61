"""
Unit-test set-up for mutation testing (docs/mutation-testing.md); inert in normal runs.

- ``--hypothesis-profile=mutation`` (given by ``make mutation`` and the mutant sample in
  ``test/mutation``) makes every property test draw the same examples on every run, with
  no example database and no deadline: a mutant's verdict then depends on the code alone,
  never on luck or on the slower mutated code tripping a time limit.
- Under mutmut (``MUTANT_UNDER_TEST`` set), the package's memoised functions (``lru_cache``,
  e.g. the compiled vehicle model) are cleared before every test. mutmut forks each mutant
  from a process that has already run the suite, so a cached object built by the original
  code would otherwise stand in for the mutated one, and only the first test that built it
  would count as reaching it.
"""

import os
import sys

from hypothesis import HealthCheck, settings
import pytest

settings.register_profile(
    'mutation', derandomize=True, database=None, deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.differing_executors])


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
