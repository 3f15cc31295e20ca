"""Frame timing: frames interleaved in rounds (A A B B C C, ...) until a ratio has the precision asked for or the
case's time budget is spent; warm-up and lead-in frames apart, GC off, an injectable clock.

What makes a steady-state frame: the first frame drawn after a different draw (another program, framebuffer or
the calibration's buffers) costs more than the next ones, and a batch median over it and its followers mixes the
two. Each batch of a short frame therefore starts with one untimed lead-in frame, so that every recorded frame
follows a frame like itself, whatever the batch size; frames of lead_in_below or more skip it, the extra cost
then under the precision asked for (docs/METHOD.md, Lead-in frames; docs/MEASUREMENTS.md, Lead-in frames).
"""
from __future__ import annotations

import gc
import math
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from bench.analysis import decisions

from .stats import median_ci

#: A frame: draws, waits for the GPU, and returns its GPU time in ns (or None where there are no timer queries).
Frame = Callable[[], "int | None"]
#: How a case's timing stopped.
STOPS = ("precision", "budget", "max_rounds")
#: The fewest rounds whose median has a 95% interval (stats.median_ci: 6 values give 96.9%): bench.analysis.decisions'
#: one definition; the gate refuses runs with fewer, and the answer decides nothing from them.
MIN_ROUNDS = decisions.MIN_ROUNDS


@dataclass(frozen=True)
class TimingPlan:
    """warmup: frames per side before timing (not recorded). Then rounds: each frame `batch` times in a row,
    preceded by one untimed lead-in frame where the frame is shorter than `lead_in_below` seconds. Rounds go on
    until, once `min_rounds` are in, the 95% interval of the target ratio (per round: one frame's batch median
    over another's) is within +-precision of it, or the case has `budget` seconds of timed frames, or
    `max_rounds` rounds. min_rounds is also what the gate needs for a real interval: no rule stops sooner.
    A round may take at most budget / min_rounds: a slower case gets smaller batches (down to one frame)."""

    warmup: int = 2
    batch: int = 2
    precision: float = 0.02
    budget: float = 8.0
    min_rounds: int = MIN_ROUNDS
    max_rounds: int = 400
    lead_in_below: float = 0.02

    def __post_init__(self):
        wrong = [words for bad, words in (
            (self.batch < 1, f"batch is {self.batch}, needs 1 or more"),
            (self.warmup < 0, f"warmup is {self.warmup}, needs 0 or more"),
            (self.min_rounds < 1, f"min_rounds is {self.min_rounds}, needs 1 or more"),
            (self.max_rounds < self.min_rounds, f"max_rounds is {self.max_rounds}, needs min_rounds "
                                                f"({self.min_rounds}) or more"),
            (not self.precision > 0, f"precision is {self.precision}, needs a number > 0"),
            (not self.budget > 0, f"budget is {self.budget}, needs a number > 0"),
            (self.lead_in_below < 0, f"lead_in_below is {self.lead_in_below}, needs 0 or more")) if bad]
        if wrong:  # each field named (a suite's [suite.timing] says which key to fix)
            raise ValueError("; ".join(wrong))


@dataclass
class Interleaved:
    """Raw samples of each frame (seconds), GPU samples (ns, may be empty), per round the median of each frame's
    batch (ratios within a round are ratios of things measured side by side), and how the timing went: the
    batch, which frames' batches had a lead-in frame, why it stopped, the relative half-width of the target ratio's
    95% interval, and the seconds of frames drawn but not recorded (warm-up and lead-in)."""

    samples: list[list[float]]
    gpu: list[list[int]]
    rounds: list[list[float]] = field(default_factory=list)
    batch: int = 1
    lead_in: tuple = ()         # per frame: whether each of its batches starts with an untimed lead-in frame
    stop: str = ""
    precision: float = math.nan
    untimed_s: float = 0.0

    def ratios(self, numerator: int, denominator: int) -> list[float]:
        """One ratio per round: frame `numerator`'s batch median over frame `denominator`'s."""
        return [float(r[numerator] / max(r[denominator], 1e-12)) for r in self.rounds]

    @property
    def timed_s(self) -> float:
        return float(sum(sum(s) for s in self.samples))


@dataclass
class PairTiming:
    """Raw samples of both sides (seconds), GPU samples (ns, may be empty), and one ratio B/A per round."""

    a: list[float] = field(default_factory=list)
    b: list[float] = field(default_factory=list)
    a_gpu: list[int] = field(default_factory=list)
    b_gpu: list[int] = field(default_factory=list)
    ratios: list[float] = field(default_factory=list)
    timing: Interleaved | None = None


def _timed(frame: Frame, clock) -> tuple[float, int | None]:
    start = clock()
    gpu = frame()
    return clock() - start, gpu


def relative_halfwidth(ratios: Sequence[float]) -> float:
    """The larger distance from the median to an end of its 95% interval, over the median (nan if undefined)."""
    if not len(ratios):
        return math.nan
    median = float(np.median(ratios))
    low, high = median_ci(ratios)
    return max(median - low, high - median) / median if median > 0 else math.nan


def _warm_up(frames: Sequence[Frame], plan: TimingPlan, clock) -> tuple[int, tuple, float]:
    """Run the warm-up (not recorded); returns (batch, lead-in per frame, seconds spent). A case whose first
    warm-up round alone would make min_rounds rounds overrun the budget skips the rest of its warm-up. Each frame
    shorter than lead_in_below in the last warm-up round gets lead-in frames."""
    spent, times = 0.0, []
    for i in range(plan.warmup):
        times = [_timed(frame, clock)[0] for frame in frames]
        spent += sum(times)
        if i == 0 and sum(times) * plan.min_rounds > plan.budget:
            break
    if not times:  # no warm-up: plan as for fast frames
        return plan.batch, tuple(plan.lead_in_below > 0 for _ in frames), spent
    per_round = plan.budget / plan.min_rounds
    batch = max(1, min(plan.batch, int(per_round // max(sum(times), 1e-12))))
    return batch, tuple(t < plan.lead_in_below for t in times), spent


def rotation(n: int, k: int, rotate: bool) -> list[int]:
    """The order of n frames in round k: 0 .. n-1, or with `rotate` starting at frame k mod n (0 1 2, 1 2 0,
    2 0 1, ...), so that no frame is always drawn after the same one."""
    start = k % n if rotate and n else 0
    return list(range(start, n)) + list(range(start))


def _round(frames, out: Interleaved, clock, rotate: bool = False) -> None:
    medians = [0.0] * len(frames)
    for i in rotation(len(frames), len(out.rounds), rotate):
        frame, samples, gpu = frames[i], out.samples[i], out.gpu[i]
        if out.lead_in[i]:
            out.untimed_s += _timed(frame, clock)[0]
        times = []
        for _ in range(out.batch):
            seconds, gpu_ns = _timed(frame, clock)
            times.append(seconds)
            if gpu_ns is not None:
                gpu.append(gpu_ns)
        samples.extend(times)
        medians[i] = float(np.median(times))
    out.rounds.append(medians)


def targets_of(target) -> tuple:
    """A target as a tuple of (numerator, denominator) frame-index pairs: one pair (1, 0) or several."""
    if target is None:
        return ()
    return (tuple(target),) if isinstance(target[0], int) else tuple(tuple(t) for t in target)


def _stop(out: Interleaved, plan: TimingPlan, target) -> str:
    """Why to stop after this round, or '' to go on. Several targets: the least precise of them decides."""
    if len(out.rounds) < plan.min_rounds:
        return ""
    pairs = targets_of(target)
    if pairs:
        out.precision = max(relative_halfwidth(out.ratios(*t)) for t in pairs)
        # Under MIN_ROUNDS ratios the "interval" is their range, of no width for steady frames: not a precision
        # reached, whatever min_rounds a plan (the race's, a study's) has.
        if len(out.rounds) >= MIN_ROUNDS and out.precision <= plan.precision:
            return "precision"
    if out.timed_s >= plan.budget:
        return "budget"
    return "max_rounds" if len(out.rounds) >= plan.max_rounds else ""


@contextmanager
def gc_off():
    """The garbage collector off inside the block (no collection lands in a timed frame), as it was after."""
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()


def measure_interleaved(frames: Sequence[Frame], plan: TimingPlan = TimingPlan(), *,
                        clock: Callable[[], float] = time.perf_counter,
                        target=(1, 0), like: tuple[int, tuple] | None = None, rotate: bool = False
                        ) -> Interleaved:
    """Time several frames in rounds of one batch each (A A B B C C, A A B B C C, ...), so that drift of the
    machine hits all of them alike, until the ratio frame target[0] / frame target[1] is as precise as the plan
    asks (target a tuple of such pairs: each of them), or the budget is spent (see TimingPlan). target None:
    until the budget or max_rounds. like: (batch, lead-in per frame) of an earlier timing of the same frames,
    kept so that more rounds pool with its rounds (the warm-up still runs). rotate: round k starts at frame
    k mod n (B B C C A A in the second round, ...: rotation), as the sweep times every configuration of a size
    and view in the same rounds."""
    batch, lead_in, warm = _warm_up(frames, plan, clock)
    if like is not None:
        batch, lead_in = like
    out = Interleaved([[] for _ in frames], [[] for _ in frames], batch=batch, lead_in=lead_in, untimed_s=warm)
    with gc_off():
        while not out.stop:
            _round(frames, out, clock, rotate)
            out.stop = _stop(out, plan, target)
    return out


def measure_pair(frame_a: Frame, frame_b: Frame, plan: TimingPlan = TimingPlan(), *,
                 clock: Callable[[], float] = time.perf_counter) -> PairTiming:
    """Time two frames interleaved in alternating batches. The ratio of a round is
    median(B batch) / median(A batch); its median over rounds is the cost ratio."""
    t = measure_interleaved([frame_a, frame_b], plan, clock=clock)
    return PairTiming(t.samples[0], t.samples[1], t.gpu[0], t.gpu[1], t.ratios(1, 0), t)
