"""Unit-test set-up: the mutation-testing hooks (``test/mutation_hooks.py``)."""

from mutation_hooks import _no_cached_results_under_mutmut  # noqa: F401
from mutation_hooks import pytest_collection_modifyitems  # noqa: F401
