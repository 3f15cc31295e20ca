"""Benchmarks: run with `pytest tests/benchmarks --benchmark-only` to time them (`--benchmark-autosave` keeps JSON).

In the ordinary test run (benchmarks disabled) each benchmarked function runs once, as a smoke test.
Pairs measured in one run (ours against a baseline) share a group; the session prints their ratio of medians.
"""
import pytest


def pytest_terminal_summary(terminalreporter, config):
    session = getattr(config, "_benchmarksession", None)
    if session is None or session.disabled:
        return
    groups = {}
    for bench in session.benchmarks:
        if bench.stats is not None and bench.group:
            groups.setdefault(bench.group, []).append(bench)
    lines = []
    for group, members in sorted(groups.items()):
        ours = [b for b in members if "_ours" in b.name]
        others = [b for b in members if b not in ours]
        for a in ours:
            # Pair by parameter where both are parametrized: test_x_ours[fragment] with test_x_raw[fragment].
            param = a.name[a.name.find("["):] if "[" in a.name else ""
            for b in (o for o in others if not param or o.name.endswith(param)):
                lines.append(f"{group}: {b.name} / {a.name} = {b.stats.median / a.stats.median:.2f}x "
                             f"(medians {b.stats.median * 1e3:.2f} ms / {a.stats.median * 1e3:.2f} ms)")
    if lines:
        terminalreporter.section("ratios measured in this run")
        for line in lines:
            terminalreporter.write_line(line)


@pytest.fixture(scope="session")
def nissan_arrays(nissan):
    return nissan.merged()
