"""Statistics over raw timing samples: small pure functions (median, percentiles, intervals)."""
from __future__ import annotations

import functools
from fractions import Fraction

import numpy as np

from bench.analysis.decisions import generator, percentile_interval, resampled_medians


def median_ci(samples, level: float = 0.95) -> tuple[float, float]:
    """Distribution-free interval of the median from order statistics: (x_(k), x_(n+1-k)) with the largest k
    whose coverage 1 - 2 P(Binomial(n, 1/2) < k) is at least `level` (the sign-test interval). Exact for any
    continuous distribution, needs no resampling; with fewer than 6 values no k reaches 95%, and the range
    (coverage 1 - 2^(1-n)) is returned. (nan, nan) for no samples."""
    x = np.sort(np.asarray(samples, dtype=np.float64))
    n = x.size
    if n == 0:
        return float("nan"), float("nan")
    k = sign_test_rank(n, level)
    return float(x[k - 1]), float(x[n - k])


@functools.lru_cache(maxsize=1024)
def sign_test_rank(n: int, level: float = 0.95) -> int:
    """median_ci's k for n samples: the number of j < n/2 whose two tails 2 P(Binomial(n, 1/2) <= j) stay within
    1 - level (at least 1), in integers: 2 sum_{i<=j} C(n, i) <= (1 - level) 2^n, with 1 - level the float's exact
    value. scipy.stats.binom.cdf gives the same k (tests/test_bench_core.py), but importing scipy.stats was most of
    a short process's start (docs/MEASUREMENTS.md, The test commands)."""
    allowed = Fraction(1.0 - level) * 2 ** n
    k, term, tail = 0, 1, 0
    for j in range(n // 2):
        tail += term  # sum_{i<=j} C(n, i)
        if 2 * tail > allowed:
            break
        k += 1
        term = term * (n - j) // (j + 1)  # C(n, j + 1)
    return max(k, 1)


def summarize(samples) -> dict:
    """median, p10, p90, iqr, ci_low, ci_high (the median's 95% interval, median_ci: order statistics of the same
    samples, so it always holds the median) and n of the samples."""
    x = np.asarray(samples, dtype=np.float64)
    if x.size == 0:
        nan = float("nan")
        return dict(median=nan, p10=nan, p90=nan, iqr=nan, ci_low=nan, ci_high=nan, n=0)
    q10, q25, q50, q75, q90 = np.quantile(x, [0.10, 0.25, 0.50, 0.75, 0.90])
    low, high = median_ci(x)
    return dict(median=float(q50), p10=float(q10), p90=float(q90), iqr=float(q75 - q25), ci_low=low,
                ci_high=high, n=int(x.size))


def ratio_summary(ratios) -> dict:
    """Median and 95% interval (median_ci) of per-round ratios (each from one interleaved round)."""
    r = np.asarray(ratios, dtype=np.float64)
    low, high = median_ci(r)
    return dict(ratio=float(np.median(r)) if r.size else float("nan"), ci_low=low, ci_high=high, n=int(r.size))


def ratio_of_medians(current, baseline, *, name: str = "", level: float = 0.95) -> dict:
    """median(current) / median(baseline) with a percentile bootstrap interval (widened to hold the ratio), the
    two sample sets resampled independently (they come from two runs) by the one bootstrap
    (bench.analysis.decisions.resampled_medians, its generator seeded by `name`). ratio, ci_low, ci_high are nan when
    either side is empty."""
    c = np.asarray(current, dtype=np.float64)
    b = np.asarray(baseline, dtype=np.float64)
    if c.size == 0 or b.size == 0:
        nan = float("nan")
        return dict(ratio=nan, ci_low=nan, ci_high=nan)
    rng = generator(name)
    draws = resampled_medians(c, rng) / resampled_medians(b, rng)
    ratio = float(np.median(c) / np.median(b))
    low, high = percentile_interval(ratio, draws, level)
    return dict(ratio=ratio, ci_low=low, ci_high=high)
