"""The yardstick: the comparisons a run's answer decided, timed again outside the harness's rounds, two ways.

- loop: both configurations set up as the sweep sets them up (bench.sweep.cases.open_case) in one process and
  one GL context, frames drawn A B A B with the order turned every pair (A B, B A, A B ...), `pairs` pairs a
  view; a view's ratio is the median of the per-pair ratios B / A, and the pair's ratio the geometric mean over
  its views (as the run's own ratio is over views).
- alone: each configuration drawn by a process of its own (`python -m bench.yardstick draw ...`: the way a user
  renders one configuration), the two alternated A B B A ..., each drawing the same number of frames a view; a
  view's ratio is the median over the repetitions of median(B) / median(A), then the geometric mean over views.

Per pair the run's ratio and interval (answer.json), the loop's and the alone ratio, and whether the run's
interval holds each. `python -m bench.studies yardstick RUN` is the command; the pure parts (which pairs, the
loop's order, the summaries) run on a fake clock in tests/test_yardstick.py.
"""
from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from .errors import BenchError
from .timing.interleaved import gc_off

#: Pairs a view of the A B A B loop (the issue's yardstick drew 100-150).
PAIRS = 120
#: Untimed pairs before the loop's timed ones, and frames before an alone process's timed ones (a mesh's first
#: draw in a mode costs more: bench.sweep.cases.probe).
WARMUP = 3
#: Processes of each configuration in the alone design (A B B A ...).
REPEATS = 2
#: The run's ratio counts as agreeing with the loop's when within this share of it (issue 33's target).
AGREE = 0.05
DECIDED = ("slower", "faster")


@dataclass(frozen=True)
class YardstickSide:
    """One configuration of a pair, as the run named it: mode, level (label and fraction), sampling, size."""

    mode: str
    lod: str
    fraction: float
    sampling: str
    width: int
    height: int

    @property
    def label(self) -> str:
        return f"{self.mode} {self.lod} {self.sampling}"


@dataclass(frozen=True)
class Pair:
    """A decided comparison of the run: b's time over a's (a: the pick, or per-fragment in the seed question),
    the run's ratio and interval, the views both were timed at, and where the answer drew it."""

    a: YardstickSide
    b: YardstickSide
    ratio: float
    ci_low: float
    ci_high: float
    views: tuple
    where: str


def _side(entry: dict, fractions: dict, where: str) -> YardstickSide:
    lod = entry.get("lod")
    if lod not in fractions:
        raise BenchError(f"answer.json: {where} names level {lod!r}, which results.json's rows do not have: "
                         "pass the folder of one run (its answer.json and results.json together)")
    return YardstickSide(entry["mode"], lod, float(fractions[lod]), str(entry["sampling"]), int(entry["width"]),
                int(entry["height"]))


def _views(*entries: dict) -> tuple:
    """The views every entry's cases hold (a case key's view is its fifth field: bench.results.schema.CASE)."""
    sets = [{int(c[4]) for c in e.get("cases") or ()} for e in entries]
    return tuple(sorted(set.intersection(*sets))) if sets else ()


def _pair(a: dict, b: dict, fractions: dict, where: str) -> Pair | None:
    if b.get("decision") not in DECIDED or not b.get("ratio_ci"):
        return None
    low, high = b["ratio_ci"]
    return Pair(_side(a, fractions, where), _side(b, fractions, where), float(b["ratio"]), float(low),
                float(high), _views(a, b), where)


def decided_pairs(answer: dict, fractions: dict, *, regions: bool = False) -> list[Pair]:
    """The decided comparisons of an answer (answer.json as a dict): each target's pick against each decided
    comparison, the seed question's per-vertex against per-fragment where decided, and with `regions` the
    regions' targets too; a pair the answer draws more than once is kept once (its first). `fractions`: level
    label -> fraction (results.json's rows)."""
    out: dict = {}

    def targets(block: list, prefix: str) -> None:
        for t in block or ():
            for c in t.get("comparisons") or ():
                if t.get("configuration"):
                    found = _pair(t["configuration"], c, fractions, f"{prefix}target {t['target']:g}")
                    if found is not None:
                        out.setdefault((found.a, found.b), found)

    for size in answer.get("sizes") or ():
        targets(size.get("targets"), "")
        for q in size.get("per_sampling") or ():
            if q.get("fragment") and q.get("vertex"):
                found = _pair(q["fragment"], q["vertex"], fractions, f"seed question {q['sampling']}")
                if found is not None:
                    out.setdefault((found.a, found.b), found)
        for region in (size.get("regions") or ()) if regions else ():
            targets(region.get("targets"), f"{region['region']} ")
    return list(out.values())


def read_pairs(folder: Path, *, regions: bool = False) -> tuple[list[Pair], dict]:
    """The decided pairs of the run in `folder` and what sets its cases up again (model source, scene)."""
    from bench.results.files import ShadebenchError
    from bench.results.document import read_results
    folder = Path(folder)
    try:
        answer = json.loads((folder / "answer.json").read_text())
    except (OSError, ValueError) as e:
        raise BenchError(f"{folder}: cannot read answer.json ({e}): pass a finished run's folder") from e
    results = read_results(folder, required=("lod", "fraction"))
    if not isinstance(answer, dict):
        raise BenchError(f"{folder / 'answer.json'}: not an answer (an object): pass a finished run's folder")
    fractions = {r.lod: r.level.fraction for r in results.rows}
    try:
        pairs = decided_pairs(answer, fractions, regions=regions)
    except (KeyError, TypeError, ValueError) as e:
        if isinstance(e, ShadebenchError):
            raise
        raise BenchError(f"{folder / 'answer.json'}: a comparison lacks a field ({e!r}): write it again with "
                         "`shadebench report`") from e
    scene = results.scene.source if results.scene is not None else None
    return pairs, {"model": results.source or results.model,
                   "scene": None if scene in (None, "", "defaults") else scene}


# The loop: pure (frames in, ratios out) ---------------------------------------------------------------------------
def loop_ratios(frame_a: Callable, frame_b: Callable, pairs: int = PAIRS, *, warmup: int = WARMUP,
                clock: Callable[[], float] = time.perf_counter) -> list[float]:
    """`warmup` untimed pairs, then `pairs` pairs, A B then B A then A B ..., each frame timed alone (GC off);
    per pair B's seconds over A's."""
    for _ in range(warmup):
        frame_a()
        frame_b()
    out = []
    with gc_off():
        for k in range(pairs):
            seconds = {}
            for name, frame in (("a", frame_a), ("b", frame_b))[::1 if k % 2 == 0 else -1]:
                start = clock()
                frame()
                seconds[name] = clock() - start
            out.append(seconds["b"] / max(seconds["a"], 1e-12))
    return out


def geometric_mean(values: Sequence[float]) -> float:
    x = np.asarray([v for v in values if v > 0 and math.isfinite(v)], dtype=np.float64)
    return float(np.exp(np.mean(np.log(x)))) if x.size else math.nan


def alone_ratio(draws_a: list[dict], draws_b: list[dict], views: Sequence[int]) -> tuple[float, dict]:
    """From the alone processes' medians ({view: seconds} each, A's and B's repetitions in order): per view the
    median over repetitions of B's over A's, and their geometric mean over views."""
    per_view = {}
    for v in views:
        ratios = [b[v] / a[v] for a, b in zip(draws_a, draws_b) if v in a and v in b and a[v] > 0]
        per_view[v] = float(np.median(ratios)) if ratios else math.nan
    return geometric_mean(list(per_view.values())), per_view


def verdict(pair: Pair, loop: float, alone: float) -> dict:
    """What the yardstick says of one pair: the run's ratio against the loop's (relative), and whether the run's
    interval holds the loop's and the alone ratio."""
    def holds(x):
        return bool(math.isfinite(x) and pair.ci_low <= x <= pair.ci_high) if math.isfinite(x) else None
    off = pair.ratio / loop - 1 if math.isfinite(loop) and loop > 0 else math.nan
    return {"run_over_loop": off, "within": bool(abs(off) <= AGREE) if math.isfinite(off) else None,
            "holds_loop": holds(loop), "holds_alone": holds(alone)}


def tally(rows: list[dict]) -> dict:
    """The shares the issue's targets name: the run within AGREE of the loop, and its interval holding it."""
    n = len(rows)
    within = sum(bool(r["within"]) for r in rows)
    holds = sum(bool(r["holds_loop"]) for r in rows)
    alone = [r for r in rows if r["holds_alone"] is not None]
    return {"pairs": n, "within": within, "holds_loop": holds,
            "holds_alone": sum(bool(r["holds_alone"]) for r in alone), "alone_pairs": len(alone)}


# The GL side ------------------------------------------------------------------------------------------------------
def _spec(source: dict, side: YardstickSide, view: int = 0):
    from .sweep import CaseSpec
    return CaseSpec(source["model"], (side.width, side.height), side.fraction, view, side.sampling, source["scene"])


def _frame(opened, mode: str, view: int):
    from .sweep.cases import timed_frame
    return timed_frame(opened.renderer, opened.renderer.prepare(opened.mesh, mode, view))


def time_loop(pair: Pair, source: dict, pairs: int = PAIRS) -> dict:
    """The A B A B loop of one pair in this process, one GL context: per view the median per-pair ratio."""
    from shading import GLContext

    from .environment import steady_software_rasterizer
    from .sweep import open_case
    steady_software_rasterizer()
    per_view = {}
    with GLContext() as gl, open_case(_spec(source, pair.a), gl) as a, open_case(_spec(source, pair.b), gl) as b:
        for v in pair.views:
            per_view[v] = float(np.median(loop_ratios(_frame(a, pair.a.mode, v), _frame(b, pair.b.mode, v), pairs)))
    return {"ratio": geometric_mean(list(per_view.values())), "views": per_view}


def draw_alone(source: dict, side: YardstickSide, views: Sequence[int], frames: int) -> dict:
    """This process's part of the alone design: one configuration set up, per view WARMUP frames then `frames`
    timed ones; {view: median seconds}."""
    from .sweep import open_case
    out = {}
    with open_case(_spec(source, side)) as opened:
        for v in views:
            frame = _frame(opened, side.mode, v)
            for _ in range(WARMUP):
                frame()
            seconds = []
            with gc_off():
                for _ in range(frames):
                    start = time.perf_counter()
                    frame()
                    seconds.append(time.perf_counter() - start)
            out[v] = float(np.median(seconds))
    return out


def _run_alone(source: dict, side: YardstickSide, views: Sequence[int], frames: int) -> dict:
    """One process of the alone design (`python -m bench.yardstick draw`), its medians read from its stdout."""
    command = [sys.executable, "-m", "bench.yardstick", "draw", "--source", json.dumps(source), "--side",
               json.dumps(asdict(side)), "--views", ",".join(str(v) for v in views), "--frames", str(frames)]
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode != 0:
        raise BenchError(f"the alone process of {side.label} failed ({done.returncode}): "
                         f"{done.stderr.strip().splitlines()[-1:] or ''}")
    return {int(k): v for k, v in json.loads(done.stdout.strip().splitlines()[-1]).items()}


def time_alone(pair: Pair, source: dict, frames: int, repeats: int = REPEATS) -> dict:
    """The alone design of one pair: processes A B, B A, ... (`repeats` of each), each drawing `frames` frames
    a view; the pair's ratio and its per-view values (alone_ratio)."""
    draws = {"a": [], "b": []}
    for k in range(repeats):
        for name in ("a", "b")[::1 if k % 2 == 0 else -1]:
            draws[name].append(_run_alone(source, getattr(pair, name), pair.views, frames))
    ratio, per_view = alone_ratio(draws["a"], draws["b"], pair.views)
    return {"ratio": ratio, "views": per_view}


def yardstick(folder: Path, *, pairs: int = PAIRS, alone: bool = True, regions: bool = False,
              log: Callable[[str], None] = lambda message: print(message, file=sys.stderr)) -> dict:
    """Every decided pair of the run in `folder` timed by the loop (and alone): {"run", "pairs": [...],
    "tally"}; progress through `log`."""
    found, source = read_pairs(folder, regions=regions)
    if not found:
        raise BenchError(f"{folder}: its answer decided no comparison: nothing to check against the yardstick")
    rows = []
    for i, pair in enumerate(found, 1):
        log(f"yardstick {i}/{len(found)}: {pair.b.label} / {pair.a.label} at {pair.a.width}x{pair.a.height}, "
            f"views {', '.join(map(str, pair.views))}: loop")
        loop = time_loop(pair, source, pairs)
        if alone:
            log(f"yardstick {i}/{len(found)}: alone, {REPEATS} process(es) each")
        lone = time_alone(pair, source, pairs) if alone else {"ratio": math.nan, "views": {}}
        rows.append({**asdict(pair), "loop": loop["ratio"], "loop_views": loop["views"], "alone": lone["ratio"],
                     "alone_views": lone["views"], **verdict(pair, loop["ratio"], lone["ratio"])})
    return {"run": str(folder), "pairs_a_view": pairs, "pairs": rows, "tally": tally(rows)}


def _yes(x) -> str:
    return "-" if x is None else "yes" if x else "NO"


def text(result: dict) -> str:
    """The yardstick's table (markdown) and its tally."""
    lines = [f"yardstick of {result['run']}: {result['pairs_a_view']} A B pairs a view",
             "| pair (B over A) | where | run's ratio [interval] | loop (per view) | loop | alone | run/loop | "
             "holds loop | holds alone |", "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in result["pairs"]:
        a, b = r["a"], r["b"]
        views = ", ".join(f"{v:.3f}" for v in r["loop_views"].values())
        off = f"{100 * r['run_over_loop']:+.1f}%" if math.isfinite(r["run_over_loop"]) else "-"
        lone = f"{r['alone']:.3f}" if math.isfinite(r["alone"]) else "-"
        lines.append(f"| {b['mode']} {b['lod']} {b['sampling']} / {a['mode']} {a['lod']} {a['sampling']} "
                     f"({a['width']}x{a['height']}) | {r['where']} | {r['ratio']:.3f} [{r['ci_low']:.3f}, "
                     f"{r['ci_high']:.3f}] | {views} | {r['loop']:.3f} | {lone} | {off} | {_yes(r['holds_loop'])} "
                     f"| {_yes(r['holds_alone'])} |")
    t = result["tally"]
    lines.append(f"run within {100 * AGREE:.0f}% of the loop: {t['within']} of {t['pairs']}; its interval holds the "
                 f"loop's ratio: {t['holds_loop']} of {t['pairs']}; the alone ratio: {t['holds_alone']} of "
                 f"{t['alone_pairs']}")
    return "\n".join(lines)


def _draw_main(argv: list[str]) -> int:
    """The alone process: `python -m bench.yardstick draw --source JSON --side JSON --views 0,1 --frames N`
    prints {view: median seconds} as one JSON line."""
    p = argparse.ArgumentParser(prog="python -m bench.yardstick draw",
                                description="one configuration's frames, for the yardstick's alone design")
    p.add_argument("--source", required=True, help="JSON: model and scene, as read_pairs gives them")
    p.add_argument("--side", required=True, help="JSON: the configuration (a YardstickSide's fields)")
    p.add_argument("--views", required=True, help="views, comma-separated")
    p.add_argument("--frames", type=int, required=True, help="timed frames a view")
    args = p.parse_args(argv)
    from .environment import steady_software_rasterizer
    steady_software_rasterizer()
    views = [int(v) for v in args.views.split(",")]
    print(json.dumps(draw_alone(json.loads(args.source), YardstickSide(**json.loads(args.side)), views, args.frames)))
    return 0


if __name__ == "__main__":
    if sys.argv[1:2] != ["draw"]:
        print("usage: python -m bench.yardstick draw ... (the alone process); the yardstick itself is "
              "`python -m bench.studies yardstick RUN`", file=sys.stderr)
        raise SystemExit(2)
    raise SystemExit(_draw_main(sys.argv[2:]))
