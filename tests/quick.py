"""How much of a property test's search a run does: every example where the slow tests run too (CI's full
command, `-m "slow or not slow"`), a tenth where they are left out (the quick command, `-m 'not slow'` in
pyproject's addopts). The property and its assertions are the same either way; only the number of random
inputs tried differs. tests/conftest.py sets FULL from the run's -m before any test module is imported."""
from __future__ import annotations

FULL = True


def examples(full: int) -> int:
    """Hypothesis's max_examples for a property test that tries `full` examples in the full run."""
    return full if FULL else max(10, full // 10)
