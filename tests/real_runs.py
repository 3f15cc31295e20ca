"""Six real quick sweeps, made once a session on first use and shared by the slow tests of `compare` (runs 1, 2
and 3: the same code twice, then a slower fragment shader) and `history` (all six: the slowdown in runs 3 and 4,
gone from run 5). builtin:car at the original level (the one the slowdown is asserted at; the vertex rows are the
cases that must not move), one sampling, 640x360, each case timed twice as long as .ci/run's gate sweeps time
theirs (BUDGET)."""
from __future__ import annotations

from tests import hooks

#: More lighting evaluations a fragment (tests/hooks.py) in runs 3 and 4, as issue 30 asks: the test-only slowdown
#: of about 20%. At the original level of builtin:car (640x360, one sample, one llvmpipe thread) the fragment frame
#: over the calibration draw was, per view, 1.13-1.20x with 5 more, 1.17-1.25x with 6 and 1.23-1.46x with 8 (four
#: runs of 8; measured 2026-12-15); tests/test_compare prints the figures of its runs.
SLOW = 8
LEVELS = (1.0,)
#: Seconds of timed frames a case: twice the gate sweeps' 3.5 s (docs/MEASUREMENTS.md, Gate budget and tolerance).
#: A step between two segments of two runs each needs each run's median to +-3% or so; at 3.5 s a case on this
#: shared machine one view of the original level (the front, slowed least: +13-22%) was once left undecided by
#: `history`, and once "same within noise" for `compare` on CI's slower machine (its interval reached below the
#: 10% tolerance).
BUDGET = 7.0
#: The runs (1-based) drawn with the slower fragment shader.
SLOWED = (3, 4)
#: The runs' numbers (1-based): run1 .. run6.
RUNS = range(1, 7)


def sweep(out, report: bool = False):
    """One quick sweep of builtin:car at LEVELS, timed BUDGET seconds a case, and its report where asked (compare
    and history read results.json and answer.json; the first run's report is the one opened in Chromium)."""
    import os
    from dataclasses import replace

    from bench.sweep import QUICK, RunConfig, run_sweep
    from reports.html import build_report
    os.environ.setdefault("LP_NUM_THREADS", "1")  # as the CLI times (bench.environment.steady_software_rasterizer)
    config = RunConfig.quick(model="builtin:car", levels=LEVELS, sizes=[QUICK.size], out=out, samplings=("1",),
                             check_factor=0, plan=replace(QUICK.plan, budget=BUDGET))
    folder = run_sweep(config, log=lambda *a: None)
    if report:
        build_report(folder)
    return folder


def six_runs(root) -> list:
    """The six run folders under `root`, runs SLOWED with hooks.slow_fragment(SLOW)."""
    runs = []
    for i in RUNS:
        if i in SLOWED:
            with hooks.slow_fragment(SLOW):
                runs.append(sweep(root / f"run{i}"))
        else:
            runs.append(sweep(root / f"run{i}", report=i == 1))
    return runs
