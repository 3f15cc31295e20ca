"""Frame timing: warm-up apart, frames interleaved in rounds (A A B B, ...), GC off, an injectable clock."""
from __future__ import annotations

import gc
import math
import time
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

#: A frame: draws, waits for the GPU, and returns its GPU time in ns (or None where there are no timer queries).
Frame = Callable[[], "int | None"]


@dataclass(frozen=True)
class TimingPlan:
    """warmup frames per side (excluded); then batches of `batch` frames alternate A, B, A, B ... until each side
    has at least `min_frames` frames and `min_seconds` of frames, or has `max_frames`, or, once `min_rounds`
    rounds are in, one side has `max_seconds` of frames (a slow case: a 6 s frame cannot have 10 of them).
    A case whose first warm-up frame shows it would pass max_seconds within min_rounds batches is slow: it
    has that one warm-up frame per side and batches of one frame."""

    warmup: int = 2
    min_frames: int = 10
    min_seconds: float = 0.5
    batch: int = 2
    max_frames: int = 400
    max_seconds: float = math.inf
    min_rounds: int = 3

    def __post_init__(self):
        if (self.batch < 1 or self.min_frames < 1 or self.max_frames < self.min_frames or self.warmup < 0
                or self.min_rounds < 1 or not self.max_seconds > 0):
            raise ValueError(f"timing plan needs batch >= 1, 1 <= min_frames <= max_frames, warmup >= 0, "
                             f"min_rounds >= 1, max_seconds > 0: {self}")


@dataclass
class Interleaved:
    """Raw samples of each frame (seconds), GPU samples (ns, may be empty), and per round the median of each
    frame's batch: ratios within a round are ratios of things measured side by side."""

    samples: list[list[float]]
    gpu: list[list[int]]
    rounds: list[list[float]] = field(default_factory=list)
    batch: int = 1

    def ratios(self, numerator: int, denominator: int) -> list[float]:
        """One ratio per round: frame `numerator`'s batch median over frame `denominator`'s."""
        return [float(r[numerator] / max(r[denominator], 1e-12)) for r in self.rounds]


@dataclass
class PairTiming:
    """Raw samples of both sides (seconds), GPU samples (ns, may be empty), and one ratio B/A per batch pair."""

    a: list[float] = field(default_factory=list)
    b: list[float] = field(default_factory=list)
    a_gpu: list[int] = field(default_factory=list)
    b_gpu: list[int] = field(default_factory=list)
    ratios: list[float] = field(default_factory=list)


def _timed(frame: Frame, clock) -> tuple[float, int | None]:
    start = clock()
    gpu = frame()
    return clock() - start, gpu


def _warm_up(frames: Sequence[Frame], plan: TimingPlan, clock) -> int:
    """Run the warm-up frames (not recorded) and return the batch size: plan.batch, or 1 for a slow case,
    which also skips the rest of its warm-up."""
    for i in range(plan.warmup):
        slowest = max(_timed(frame, clock)[0] for frame in frames)
        if i == 0 and slowest * plan.batch * plan.min_rounds > plan.max_seconds:
            return 1
    return plan.batch


def measure_interleaved(frames: Sequence[Frame], plan: TimingPlan = TimingPlan(), *,
                        clock: Callable[[], float] = time.perf_counter) -> Interleaved:
    """Time several frames in rounds of one batch each (A A B B C C, A A B B C C, ...), so that drift of the
    machine hits all of them alike, until every frame has `min_frames` frames and `min_seconds` of them, or
    `max_frames`; a slow case stops earlier (see TimingPlan)."""
    batch = _warm_up(frames, plan, clock)
    out = Interleaved([[] for _ in frames], [[] for _ in frames], batch=batch)
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        while True:
            medians = []
            for frame, samples, gpu in zip(frames, out.samples, out.gpu):
                times = []
                for _ in range(batch):
                    seconds, gpu_ns = _timed(frame, clock)
                    times.append(seconds)
                    if gpu_ns is not None:
                        gpu.append(gpu_ns)
                samples.extend(times)
                medians.append(float(np.median(times)))
            out.rounds.append(medians)
            n = len(out.samples[0])
            enough = n >= plan.min_frames and min(sum(s) for s in out.samples) >= plan.min_seconds
            spent = len(out.rounds) >= plan.min_rounds and max(sum(s) for s in out.samples) >= plan.max_seconds
            if enough or spent or n >= plan.max_frames:
                return out
    finally:
        if was_enabled:
            gc.enable()


def measure_pair(frame_a: Frame, frame_b: Frame, plan: TimingPlan = TimingPlan(), *,
                 clock: Callable[[], float] = time.perf_counter) -> PairTiming:
    """Time two frames interleaved in alternating batches. The ratio of a batch pair is
    median(B batch) / median(A batch); its median over pairs is the cost ratio."""
    t = measure_interleaved([frame_a, frame_b], plan, clock=clock)
    return PairTiming(t.samples[0], t.samples[1], t.gpu[0], t.gpu[1], t.ratios(1, 0))
