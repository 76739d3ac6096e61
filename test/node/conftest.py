"""
Fixtures of the in-process node tests: ``procs`` (processes stopped by PID at teardown).

With the mutation-testing hooks (``test/mutation_hooks.py``) for ``make mutation-ros``.
"""

from mutation_hooks import _no_cached_results_under_mutmut  # noqa: F401
from mutation_hooks import pytest_collection_modifyitems  # noqa: F401
from ros_testing import procs  # noqa: F401
