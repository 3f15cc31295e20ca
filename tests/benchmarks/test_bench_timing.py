"""The sweep's timing against a plain A B A B loop of raw frames on builtin:car: which interval narrows faster.

Seconds of frames each way: SHADEBENCH_STUDY_SECONDS where set, else 10 when timed (--benchmark-only) and 1 in the
ordinary test run (the benchmark fixture disabled).
"""
import math
import os

from bench.studies import abab_against_sweep, text
from bench.sweep import CaseSpec


def test_abab_against_sweep(benchmark, ctx_gl, capsys):
    seconds = float(os.environ.get("SHADEBENCH_STUDY_SECONDS", 1.0 if benchmark.disabled else 10.0))
    result = benchmark.pedantic(abab_against_sweep, args=(CaseSpec("builtin:car"),),
                                kwargs={"seconds": seconds, "gl": ctx_gl},
                                rounds=1, iterations=1)
    line = (f"builtin:car {result['lod']} {result['width']}x{result['height']}, {seconds:g} s each way: half-width a "
            f"second raw A B {100 * result['raw']['halfwidth_a_second']:.2f}%, sweep "
            f"{100 * result['sweep']['halfwidth_a_second']:.2f}%")
    print(text(result) + "\n" + line)
    with capsys.disabled():
        print("\n" + line)
    for way in ("raw", "sweep"):
        s = result[way]
        assert s["ci_low"] <= s["ratio"] <= s["ci_high"], (way, s)
        assert s["seconds"] > 0 and s["n"] >= 2 and math.isfinite(s["halfwidth_a_second"]), (way, s)
    # Both ways draw the same pictures, so they measure the same frames.
    assert result["raw_matches_sweep"] == {"vertex": True, "fragment": True}
