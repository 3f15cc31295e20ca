"""Frame timing: warm-up apart, interleaved A/B batches, GC off while timing, an injectable clock."""
from __future__ import annotations

import gc
import time
from dataclasses import dataclass, field
from typing import Callable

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


def measure_pair(frame_a: Frame, frame_b: Frame, plan: TimingPlan = TimingPlan(), *,
                 clock: Callable[[], float] = time.perf_counter) -> PairTiming:
    """Time two frames interleaved in alternating batches, so that drift of the machine hits both alike.

    The ratio of a batch pair is median(B batch) / median(A batch); its median over pairs is the cost ratio.
    """
    for _ in range(plan.warmup):
        frame_a()
        frame_b()
    out = PairTiming()
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        while True:
            batch_a, batch_b = [], []
            for side, frame, batch, samples, gpu in ((0, frame_a, batch_a, out.a, out.a_gpu),
                                                     (1, frame_b, batch_b, out.b, out.b_gpu)):
                for _ in range(plan.batch):
                    seconds, gpu_ns = _timed(frame, clock)
                    batch.append(seconds)
                    samples.append(seconds)
                    if gpu_ns is not None:
                        gpu.append(gpu_ns)
            out.ratios.append(float(np.median(batch_b) / max(np.median(batch_a), 1e-12)))
            n = len(out.a)
            enough = n >= plan.min_frames and min(sum(out.a), sum(out.b)) >= plan.min_seconds
            if enough or n >= plan.max_frames:
                return out
    finally:
        if was_enabled:
            gc.enable()


def measure(frame: Frame, plan: TimingPlan = TimingPlan(), *, clock=time.perf_counter) -> list[float]:
    """Time one frame alone (warm-up excluded): the samples in seconds."""
    for _ in range(plan.warmup):
        frame()
    samples: list[float] = []
    while len(samples) < plan.max_frames:
        samples.append(_timed(frame, clock)[0])
        if len(samples) >= plan.min_frames and sum(samples) >= plan.min_seconds:
            break
    return samples
