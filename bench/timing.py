"""Frame timing: warm-up apart, frames interleaved in rounds (A A B B, ...), GC off, an injectable clock."""
from __future__ import annotations

import gc
import time
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

#: A frame: draws, waits for the GPU, and returns its GPU time in ns (or None where there are no timer queries).
Frame = Callable[[], "int | None"]


@dataclass(frozen=True)
class TimingPlan:
    """warmup frames per side (excluded); then batches of `batch` frames alternate A, B, A, B ... until each side
    has at least `min_frames` frames and `min_seconds` of frames, or has `max_frames`."""

    warmup: int = 2
    min_frames: int = 10
    min_seconds: float = 0.5
    batch: int = 2
    max_frames: int = 400

    def __post_init__(self):
        if self.batch < 1 or self.min_frames < 1 or self.max_frames < self.min_frames or self.warmup < 0:
            raise ValueError(f"timing plan needs batch >= 1, 1 <= min_frames <= max_frames, warmup >= 0: {self}")


@dataclass
class Interleaved:
    """Raw samples of each frame (seconds), GPU samples (ns, may be empty), and per round the median of each
    frame's batch: ratios within a round are ratios of things measured side by side."""

    samples: list[list[float]]
    gpu: list[list[int]]
    rounds: list[list[float]] = field(default_factory=list)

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


def measure_interleaved(frames: Sequence[Frame], plan: TimingPlan = TimingPlan(), *,
                        clock: Callable[[], float] = time.perf_counter) -> Interleaved:
    """Time several frames in rounds of one batch each (A A B B C C, A A B B C C, ...), so that drift of the
    machine hits all of them alike, until every frame has `min_frames` frames and `min_seconds` of them, or
    `max_frames`."""
    for _ in range(plan.warmup):
        for frame in frames:
            frame()
    out = Interleaved([[] for _ in frames], [[] for _ in frames])
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        while True:
            medians = []
            for frame, samples, gpu in zip(frames, out.samples, out.gpu):
                batch = []
                for _ in range(plan.batch):
                    seconds, gpu_ns = _timed(frame, clock)
                    batch.append(seconds)
                    if gpu_ns is not None:
                        gpu.append(gpu_ns)
                samples.extend(batch)
                medians.append(float(np.median(batch)))
            out.rounds.append(medians)
            n = len(out.samples[0])
            enough = n >= plan.min_frames and min(sum(s) for s in out.samples) >= plan.min_seconds
            if enough or n >= plan.max_frames:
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
