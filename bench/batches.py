"""The batch benchmark: one case's cost ratio measured at several batch sizes in one run. Steady-state frames
give the same ratio at every batch; intervals that do not overlap mean the batch changes what is measured
(docs/METHOD.md, The yardstick and the batch benchmark)."""
from __future__ import annotations

import time
from dataclasses import asdict, dataclass, replace

import numpy as np

from .timing.stats import ratio_summary
from .sweep import CaseSpec, open_case
from .timing import TimingPlan, measure_interleaved

BATCHES = (1, 2, 4, 8)
#: Rounds a batch size gets each time it is measured (REPEATS times, in alternating order: 1 2 4 8 8 4 2 1 ...).
ROUNDS = 12
REPEATS = 4


@dataclass(frozen=True)
class BatchRow:
    """One batch size's cost ratio with its 95% interval over all its rounds, whether the two modes' batches had
    lead-in frames (yes, no, some), and each mode's median frame time."""

    batch: int
    ratio: float
    ci_low: float
    ci_high: float
    rounds: int
    lead_in: str
    vertex_ms: float
    fragment_ms: float


def measure_batches(frames, batches=BATCHES, plan: TimingPlan | None = None, *, repeats: int = REPEATS,
                    clock=time.perf_counter) -> list[BatchRow]:
    """The cost ratio frames[1] / frames[0] (frames[2:] drawn in each round too, as the sweep's calibration) at
    each batch size, measured in turn, `repeats` times over in alternating order (1 2 4 8 8 4 2 1) so that drift
    does not favour one; per batch the ratio and 95% interval over all its rounds."""
    plan = plan or TimingPlan(min_rounds=ROUNDS, max_rounds=ROUNDS, budget=1e9)
    ratios: dict[int, list[float]] = {b: [] for b in batches}
    timings: dict[int, list] = {b: [] for b in batches}
    order = list(batches)
    for i in range(repeats):
        for b in (order if i % 2 == 0 else order[::-1]):
            t = measure_interleaved(frames, replace(plan, batch=b), clock=clock)
            ratios[b] += t.ratios(1, 0)
            timings[b].append(t)
    out = []
    for b in batches:
        s = ratio_summary(ratios[b])
        out.append(BatchRow(b, s["ratio"], s["ci_low"], s["ci_high"], s["n"], _lead_in(timings[b]),
                            float(np.median([x for t in timings[b] for x in t.samples[0]]) * 1e3),
                            float(np.median([x for t in timings[b] for x in t.samples[1]]) * 1e3)))
    return out


def _lead_in(timings) -> str:
    """Whether the two modes' batches had lead-in frames: yes, no, or some (of the measurements)."""
    flags = [flag for t in timings for flag in t.lead_in[:2]]
    return "yes" if all(flags) else "no" if not any(flags) else "some"


def overlap(rows: list[BatchRow]) -> bool:
    """Whether every interval overlaps every other (the largest low end is below the smallest high end)."""
    return max(r.ci_low for r in rows) <= min(r.ci_high for r in rows)


@dataclass(frozen=True)
class BatchResult:
    """A batch benchmark: what it timed (model, lod, triangles, view, sampling, width, height, renderer) and
    one BatchRow per batch size."""

    case: dict
    rows: tuple

    @property
    def overlap(self) -> bool:
        return overlap(list(self.rows))

    def to_dict(self) -> dict:
        """JSON-able: the case's fields, the rows' fields and whether the intervals overlap (batches --json)."""
        return {**self.case, "rows": [asdict(r) for r in self.rows], "overlap": self.overlap}


def batch_benchmark(case: CaseSpec, *, batches=BATCHES, repeats: int = REPEATS,
                    lead_in: bool = True) -> BatchResult:
    """One case of the sweep (vertex, fragment and the calibration draw in each round, set up as the sweep sets
    them up: sweep.open_case) timed at each batch size. lead_in False turns the lead-in frames off, to see what
    they fix."""
    plan = TimingPlan(min_rounds=ROUNDS, max_rounds=ROUNDS, budget=1e9,
                      lead_in_below=TimingPlan.lead_in_below if lead_in else 0.0)
    with open_case(case) as opened:
        rows = measure_batches(opened.frames, batches, plan, repeats=repeats)
        return BatchResult(dict(opened.info), tuple(rows))


def text(result: BatchResult) -> str:
    """The benchmark's table and verdict, for the terminal."""
    c = result.case
    head = (f"{c['model']} {c['lod']} ({c['triangles']:,} triangles) view {c['view']} {c['sampling']} "
            f"{c['width']}x{c['height']} on {c['renderer']}")
    lines = [head, "batch  rounds  lead-in  vertex ms  fragment ms  cost ratio [95% interval]"]
    for r in result.rows:
        lines.append(f"{r.batch:>5}  {r.rounds:>6}  {r.lead_in:>7}  {r.vertex_ms:>9.2f}  {r.fragment_ms:>11.2f}  "
                     f"{r.ratio:.3f} [{r.ci_low:.3f}, {r.ci_high:.3f}]")
    lines.append("intervals overlap: the batch does not change the ratio" if result.overlap else
                 "intervals do NOT overlap: the batch changes what is measured")
    return "\n".join(lines)
