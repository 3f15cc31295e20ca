"""Steps over a history of runs, decided: pure functions over per-round samples (numpy; no GL, no files).

A history is runs in order (by commit time). A series is one timed quantity of one case over those runs (a
mode's frames over the calibration draw, the case's fragment/vertex cost ratio), each run holding its per-round
ratios; an accuracy series is one highlight SSIM of one case and mode over the runs.

The model of a time series: run i's log median m_i = (its segment's level) + u_i + e_i, where
- e_i is the median's own noise over the run's rounds: se_i, the bootstrap standard error of the log median
  (each run's rounds resampled, as the gate resamples them; seeded, so a page is reproducible);
- u_i is the run's own shift, the same for all its rounds: on a shared machine the load of the moment moves a
  frame over the calibration draw by a few percent for a whole run, more than the run's own interval
  (docs/MEASUREMENTS.md, History: the runs' own shift). Its variance tau^2 is shared by every series of the history
  and estimated from them all (between_run_variance: robust to steps, from the median of the successive
  differences), so that a run's shift is not taken for a step.

Steps are found bottom-up. Each run starts as a segment of its own; between two adjacent segments [a, k) and
[k, b) the step estimate is D = L[k, b) - L[a, k) (L: the inverse-variance weighted mean of the log medians,
weights 1 / (se_i^2 + tau^2)), its standard error SE and z = D / SE; the two adjacent segments with the smallest
|z| merge, and again, until every step left has |z| beyond z*, the two-sided normal quantile at alpha / P, P the
number of places in the whole history (each series' runs less one, summed over the series): Bonferroni over every
place a step could be, in every series. (Bottom-up rather than top-down binary segmentation: a short bump in the
middle of a history, two slow runs between fast ones, has no single split that stands out from the whole, and
binary segmentation misses it.) Because the segments are chosen by the data, the family-wise rate is measured, not
only bounded, on made-up histories (tests/test_history.py; docs/MEASUREMENTS.md, History: false steps and power).
A step's interval is at the level it was tested at (exp(D +- z* SE)), so "a step"
is exactly "its interval excludes 1"; the smallest change a series could have seen is z* times its smallest SE
over the places of the whole series. A change beyond z* is a decided step only where it rests on two runs or more
on each side and no run contradicts it (each run nearer its own side's level than the other's): on a shared
machine one run can be far off with a tight interval of its own, and one run is not a step.

An accuracy step is a change beyond the gate's tolerance (absolute: pictures are deterministic on one
renderer): a run whose value moves more than the tolerance from the first run of its segment, or that has a
value where the segment has none (or the other way), starts a new segment.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from statistics import NormalDist
from typing import Sequence

import numpy as np

from .decisions import ALPHA, resampled_medians

__all__ = ["ALPHA", "AccuracyStep", "Decision", "RunPoint", "Segment", "SeriesSteps", "Step", "accuracy_steps",
           "between_run_variance", "critical_z", "decide_steps", "run_point"]

#: Bootstrap draws of a run's median (as the gate's, bench.timing.stats.BOOTSTRAP).
DRAWS = 2000
SEED = 20041
#: The median of a chi-square variable of one degree of freedom: what the median of (difference / its standard
#: deviation)^2 is for normal differences (between_run_variance).
MEDIAN_CHI2_1 = 0.454936423119572
#: The smallest standard error a run's log median is given (0.01%): rounds that all agree (a made-up run) would
#: otherwise weigh infinitely.
MIN_SE = 1e-4


@dataclass(frozen=True)
class RunPoint:
    """One run's value of one series: its index in the history, the log of the median of its per-round ratios,
    that median's bootstrap standard error (log scale) and its rounds."""

    run: int
    log_median: float
    se: float
    rounds: int

    @property
    def median(self) -> float:
        return math.exp(self.log_median)


def run_point(run: int, samples, *, seed) -> RunPoint | None:
    """The RunPoint of one run's per-round ratios ((n,) float, > 0; others are left out), its bootstrap seeded by
    `seed` (an int or a sequence of ints); None where no sample is positive and finite."""
    x = np.asarray(samples, dtype=np.float64)
    x = np.log(x[np.isfinite(x) & (x > 0)])
    if not x.size:
        return None
    draws = resampled_medians(x, np.random.default_rng(seed), DRAWS)
    return RunPoint(run, float(np.median(x)), max(float(np.std(draws)), MIN_SE), int(x.size))


def between_run_variance(series: Sequence[Sequence[RunPoint]]) -> float:
    """tau^2, the variance of a run's own shift (log scale), pooled over every series: the value at which the
    median over all successive differences d (consecutive runs of a series) of d^2 / (se_a^2 + se_b^2 + 2 tau^2)
    is the median of a chi-square of one degree (MEDIAN_CHI2_1), 0 where it is below that already. A step moves
    only the differences across it, so the median holds while fewer than half of the differences cross one."""
    d2, s2 = [], []
    for points in series:
        for a, b in zip(points, points[1:]):
            d2.append((b.log_median - a.log_median) ** 2)
            s2.append(a.se ** 2 + b.se ** 2)
    if not d2:
        return 0.0
    d2, s2 = np.asarray(d2), np.asarray(s2)

    def excess(t2: float) -> float:
        return float(np.median(d2 / (s2 + 2 * t2))) - MEDIAN_CHI2_1
    if excess(0.0) <= 0:
        return 0.0
    low, high = 0.0, 10 * float(d2.max())
    for _ in range(100):
        mid = (low + high) / 2
        low, high = (mid, high) if excess(mid) > 0 else (low, mid)
    return high


def critical_z(places: int, alpha: float = ALPHA) -> float:
    """The two-sided normal quantile at alpha / places (Bonferroni over every place a step could be); inf where
    there is no place."""
    return NormalDist().inv_cdf(1 - alpha / (2 * places)) if places > 0 else math.inf


@dataclass(frozen=True)
class Step:
    """A decided step of a time series: the first run after it (history index), its size (after over before,
    ratio of the two segments' levels) with its interval at the level it was tested at, z, and the levels."""

    run: int
    ratio: float
    ci: tuple
    z: float
    before: float
    after: float
    why: str | None = None

    @property
    def direction(self) -> str:
        return "slower" if self.ratio > 1 else "faster"


@dataclass(frozen=True)
class Segment:
    """Runs first..last (history indices, inclusive) at one level (the weighted mean of their medians, as a
    ratio), with that level's standard error on the log scale."""

    first: int
    last: int
    level: float
    se: float


@dataclass(frozen=True)
class SeriesSteps:
    """What a series' history says: its steps, its segments, and the smallest change it could have seen (a
    fraction: 0.05 is a step of 5% either way, at the best place; nan with fewer than two runs)."""

    steps: tuple
    segments: tuple
    detectable: float
    unsettled: tuple = ()


@dataclass(frozen=True)
class Decision:
    """The steps of every series of a history, decided together: the error rate, the places a step could be
    (P), the critical z (two-sided at alpha / P), the level each step's interval is at, and tau (the standard
    deviation of a run's own shift, log scale)."""

    alpha: float
    places: int
    z: float
    level: float
    tau: float
    series: tuple


def _weights(points: Sequence[RunPoint], tau2: float) -> tuple[np.ndarray, np.ndarray]:
    m = np.array([p.log_median for p in points])
    w = 1.0 / (np.array([p.se for p in points]) ** 2 + tau2)
    return m, w


def _segments(m, w, cuts) -> list[tuple[int, int, float, float]]:
    """(start, end, level (log), its variance) of each segment between cuts (positions in the series)."""
    bounds = [0, *cuts, m.size]
    out = []
    for a, b in zip(bounds, bounds[1:]):
        total = float(w[a:b].sum())
        out.append((a, b, float((w[a:b] * m[a:b]).sum()) / total, 1 / total))
    return out


def _step(m, w, a: int, k: int, b: int) -> tuple[float, float, float, float]:
    """The step at k between the segments [a, k) and [k, b): (level before, level after (log), D, SE)."""
    before, after = float(w[a:k].sum()), float(w[k:b].sum())
    low, high = float((w[a:k] * m[a:k]).sum()) / before, float((w[k:b] * m[k:b]).sum()) / after
    return low, high, high - low, math.sqrt(1 / before + 1 / after)


def _merged(m, w, cuts, z) -> list[int]:
    """Bottom-up segmentation: the cuts (positions 1..n-1) less those whose step between its two adjacent
    segments is not beyond z, the weakest merged first (the levels move as segments merge), until every step
    left is beyond z."""
    cuts = list(cuts)
    while cuts:
        bounds = [0, *cuts, m.size]
        zs = [abs(d) / se for _, _, d, se in (_step(m, w, *bounds[i:i + 3]) for i in range(len(cuts)))]
        weakest = int(np.argmin(zs))
        if zs[weakest] > z:
            break
        del cuts[weakest]
    return cuts


def _unsettled(m, bounds: tuple[int, int, int], levels: tuple[float, float], runs) -> str | None:
    """Why a change beyond z between the segments [a, k) and [k, b) is not a decided step, or None where it is
    one: it must rest on two runs or more on each side, and no run may contradict it (each nearer its own
    side's level than the other's): one run on a busy machine can be off by 17% with a tight interval."""
    a, k, b = bounds
    if k - a < 2 or b - k < 2:
        return "it rests on one run" + (": the next run will tell" if b - k < 2 and b == m.size else "")
    middle, up = sum(levels) / 2, levels[1] > levels[0]
    against = [i for i in range(a, k) if (m[i] > middle) == up] + [i for i in range(k, b) if (m[i] > middle) != up]
    if against:
        return f"run {runs[against[0]] + 1} is nearer the level on the other side"
    return None


def series_steps(points: Sequence[RunPoint], tau2: float, z: float) -> SeriesSteps:
    """The steps of one series (its points in history order) at critical value z, with tau^2 the variance of a
    run's own shift: bottom-up segmentation (_merged), and each change left judged (_unsettled): the decided
    ones are `steps`, the others `unsettled`."""
    if len(points) < 2:
        return SeriesSteps((), tuple(Segment(p.run, p.run, p.median, p.se) for p in points), math.nan)
    m, w = _weights(points, tau2)
    cw = np.cumsum(w)
    smallest_se = float(np.min(np.sqrt(1 / cw[:-1] + 1 / (cw[-1] - cw[:-1]))))
    cuts = _merged(m, w, list(range(1, m.size)), z)  # bottom-up: each run its own segment to start
    bounds = [0, *cuts, m.size]
    runs = [p.run for p in points]
    steps, unsettled = [], []
    for i, k in enumerate(cuts):
        low, high, d, se = _step(m, w, *bounds[i:i + 3])
        step = Step(runs[k], math.exp(d), (math.exp(d - z * se), math.exp(d + z * se)), d / se, math.exp(low),
                    math.exp(high), _unsettled(m, tuple(bounds[i:i + 3]), (low, high), runs))
        (steps if step.why is None else unsettled).append(step)
    segments = tuple(Segment(runs[a], runs[b - 1], math.exp(level), math.sqrt(var))
                     for a, b, level, var in _segments(m, w, cuts))
    return SeriesSteps(tuple(steps), segments, math.exp(z * smallest_se) - 1, tuple(unsettled))


def decide_steps(series: Sequence[Sequence[RunPoint]], alpha: float = ALPHA) -> Decision:
    """The steps of every series (each its RunPoints in history order), decided together at a family-wise
    `alpha` over every place and series (see the module docstring)."""
    places = sum(max(len(p) - 1, 0) for p in series)
    z = critical_z(places, alpha)
    tau2 = between_run_variance(series)
    found = tuple(series_steps(p, tau2, z) for p in series)
    return Decision(alpha, places, z, 1 - alpha / places if places else math.nan, math.sqrt(tau2), found)


@dataclass(frozen=True)
class AccuracyStep:
    """A change of an accuracy series beyond the tolerance: the first run after it (history index), the value
    before (the previous run's) and after (nan: none, no highlights there), and the change (nan where one side
    has no value)."""

    run: int
    before: float
    after: float

    @property
    def change(self) -> float:
        return self.after - self.before


def accuracy_steps(runs: Sequence[int], values: Sequence[float], tolerance: float) -> list[AccuracyStep]:
    """The accuracy steps of one series: `values` (nan: no value) at history indices `runs`, in order. A run
    starts a new segment where its value differs from the first of the current segment by more than
    `tolerance`, or has a value where that one has none (or the other way)."""
    out: list[AccuracyStep] = []
    start = None
    for i, (run, value) in enumerate(zip(runs, values)):
        if start is None:
            start = value
            continue
        both = math.isfinite(start) and math.isfinite(value)
        changed = abs(value - start) > tolerance if both else math.isfinite(start) != math.isfinite(value)
        if changed:
            out.append(AccuracyStep(run, values[i - 1], value))
            start = value
    return out
