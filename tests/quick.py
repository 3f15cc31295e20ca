"""How much of a property test's search a run does, and whether it is random: every example where the slow tests
run too (CI's full command, `-m "slow or not slow"`), a tenth where they are left out (the quick command,
`-m 'not slow'` in pyproject's addopts). The quick run is derandomised: it draws the same examples on every machine
and every run, so a newcomer's `pytest` gives the same result as CI's last one. The full run explores (a random seed
each run: .ci/run passes --hypothesis-seed and prints it; a failure also prints the @reproduce_failure blob), and
a failure it finds becomes an explicit @example of its test. The property and its assertions are the same either
way. tests/conftest.py sets FULL from the run's -m, and loads the profile, before any test module is imported."""
from __future__ import annotations

FULL = True
#: Hypothesis profiles: "quick" derandomised, no example database (nothing carried from one run to the next);
#: "full" random, printing the blob that reproduces a failure.
PROFILES = {"quick": dict(derandomize=True, database=None), "full": dict(derandomize=False, print_blob=True)}


def load_profile(full: bool) -> None:
    """Register both profiles and load the full or the quick one."""
    from hypothesis import settings
    for name, options in PROFILES.items():
        settings.register_profile(name, **options)
    settings.load_profile("full" if full else "quick")


def examples(full: int) -> int:
    """Hypothesis's max_examples for a property test that tries `full` examples in the full run."""
    return full if FULL else max(10, full // 10)
