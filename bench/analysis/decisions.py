"""Decisions between timed configurations: a time ratio with its interval, decided at a family-wise 95% (Holm) or
named a tie with the bound reached. Pure functions over per-round samples (numpy); the answer (bench.analysis.findings)
builds its claims from these only.

What is compared (docs/METHOD.md, Rounds and the first pass; Decisions): the sweep times every configuration of a
size and view with a calibration draw in the same rounds, and stores per round each configuration's frame over the
calibration draw (`calibration_ratios`).
- Two configurations drawn in the same rounds (every timed pair of one size and view; in runs before the same
  rounds, the two modes of one level and sampling) are compared per view by the median of their per-round ratio,
  over the rounds they share: frames drawn side by side, no drift between them.
- Configurations timed in rounds of their own are compared per view by the ratio of the medians of their
  frames-per-calibration: the calibration draw of each one's rounds cancels the machine's drift between them (the
  study that chose it over milliseconds: docs/MEASUREMENTS.md, Frames per calibration).
- Over views: the geometric mean of the per-view ratios.
The interval is a percentile bootstrap of that same statistic (rounds resampled, in pairs where rounds are shared),
widened to hold its estimate where the percentiles miss it, and widened by the spread between timing designs where
the two draw different numbers of triangles (DESIGN_SPREAD); a value and its interval always come from the same
samples by the same statistic.
"""
from __future__ import annotations

import math
import zlib
from dataclasses import dataclass

import numpy as np

__all__ = ["ALPHA", "Timed", "compare", "decide", "geometric_cost", "hull", "look_alpha"]

#: The family-wise error rate of one target's comparisons (and of the seed question's one comparison), over
#: every look the racing takes (look_alpha).
ALPHA = 0.05
#: Draws and seed of every bootstrap shadebench makes (a comparison here, a configuration's frame time for
#: display, the gate's new over old): one generator (generator), seeded by the name of what is resampled, so that a
#: report or a verdict is reproducible, and one resampling of medians (resampled_medians).
DRAWS = 4000
SEED = 20041
#: The fewest rounds whose median has a 95% interval (the sign-test interval of 6 values covers 96.9%; of 5,
#: 93.8%): a comparison with fewer rounds at a view decides nothing (bench.timing refuses to plan fewer).
MIN_ROUNDS = 6
#: How far apart timing designs read the ratio of two configurations, per unit of |ln| of their triangle ratio:
#: the interval of such a comparison is widened by exp(+-DESIGN_SPREAD * |ln(triangles_b / triangles_a)|) (0.15
#: for builtin:car's original over its 5%, 20x the triangles; nothing for two modes or samplings of one level).
#: The harness, a plain A B loop and the loop with a lead-in frame read the same pair up to 30% apart on llvmpipe,
#: more the more the triangle counts differ (docs/MEASUREMENTS.md, DESIGN_SPREAD).
DESIGN_SPREAD = 0.05


@dataclass(frozen=True)
class Timed:
    """One configuration's timing: per view, the case it was timed in (any hashable id), its per-round frame
    over the calibration draw, (n,) float64 > 0, and optionally each round's key (n hashables: rounds with the
    same key were the same round, their frames drawn moments apart; the sweep's rows are known by their
    calibration frames, bench.results.rows.Timing.round_keys). Without keys, configurations with the same case id and
    as many rounds at a view were timed in the same rounds."""

    name: str
    views: dict          # view -> (case id, per-round ratios) or (case id, per-round ratios, round keys)
    triangles: float = math.nan  # the triangles it draws (DESIGN_SPREAD); nan: unknown, no spread

    def samples(self, view) -> np.ndarray:
        return np.asarray(self.views[view][1], dtype=np.float64)

    def keys(self, view) -> tuple:
        entry = self.views[view]
        return tuple(entry[2]) if len(entry) > 2 and entry[2] is not None else ()


def aligned(a: Timed, b: Timed, view) -> tuple[np.ndarray, np.ndarray, bool]:
    """The two configurations' per-round ratios at a view, and whether they pair round by round: on the rounds
    both were drawn in where both have round keys, each key once, and share MIN_ROUNDS or more (those rounds
    only, in a's order); else, without keys, where they share a case id and their number of rounds; else all of each,
    unpaired."""
    xa, xb = a.samples(view), b.samples(view)
    ka, kb = a.keys(view), b.keys(view)
    if len(ka) == xa.size and len(kb) == xb.size and ka and kb and len(set(ka)) == len(ka) \
            and len(set(kb)) == len(kb):
        at = {k: i for i, k in enumerate(kb)}
        shared = [(i, at[k]) for i, k in enumerate(ka) if k in at]
        if len(shared) >= MIN_ROUNDS:
            ia, ib = (np.asarray(x, dtype=np.intp) for x in zip(*shared))
            return xa[ia], xb[ib], True
        return xa, xb, False
    return xa, xb, a.views[view][0] == b.views[view][0] and xa.size == xb.size


def look_alpha(looks: int, alpha: float = ALPHA) -> float:
    """The error rate of a decision made at look `looks` (0: after the first pass; k: after k racing steps):
    alpha / ((k + 1)(k + 2)), which sums to alpha over all looks. The racing stops once a comparison is decided,
    which tried at a fixed level would decide ties by chance (each look another chance); spending alpha over the
    looks keeps the chance that any look decides a tie below alpha (measured on a fake clock:
    tests/test_racing.py)."""
    return alpha / ((looks + 1) * (looks + 2))


def hull(estimate: float, low: float, high: float) -> tuple[float, float]:
    """The interval widened to hold its estimate (nan stays nan)."""
    if not (math.isfinite(estimate) and math.isfinite(low) and math.isfinite(high)):
        return low, high
    return min(low, estimate), max(high, estimate)


def generator(name: str) -> np.random.Generator:
    """The bootstrap's random generator for the thing called `name` (its own stream, the same every time)."""
    return np.random.default_rng([SEED, zlib.crc32(name.encode())])


#: The most values one block of bootstrap draws holds (8M: 64 MB of indices, as much again resampled): more draws
#: are made a block at a time, so that a row of many samples costs time, not all the memory (a row's lists are
#: bounded where the document is read: bench.results.schema.MAX_ROW_SAMPLES).
BOOTSTRAP_BLOCK = 1 << 23


def row_medians(r: np.ndarray) -> np.ndarray:
    """(m,) medians of the rows of `r` (m, n), as np.median(r, axis=1) gives them, bit for bit: the middle of each
    sorted row (the mean of the two middles where n is even); sorting short rows is several times faster than
    np.median's partition. A row holding nan is np.median's (nan)."""
    if np.isnan(r).any():
        return np.median(r, axis=1)
    s = np.sort(r, axis=1)
    return (s[:, (r.shape[1] - 1) // 2] + s[:, r.shape[1] // 2]) / 2


def resampled_medians(x: np.ndarray, rng: np.random.Generator, draws: int = DRAWS) -> np.ndarray:
    """(draws,) medians of `x` (n,) resampled with replacement: the one bootstrap of a median. Draws of more than
    BOOTSTRAP_BLOCK values in all are made in blocks (the same generator, in turn)."""
    per_block = max(1, BOOTSTRAP_BLOCK // max(x.size, 1))
    return np.concatenate([row_medians(x[rng.integers(0, x.size, size=(min(per_block, draws - start), x.size))])
                           for start in range(0, draws, per_block)])


def percentile_interval(estimate: float, draws: np.ndarray, level: float = 0.95) -> tuple[float, float]:
    """The percentile interval of bootstrap draws at `level`, widened to hold the estimate (hull)."""
    tail = (1.0 - level) / 2.0
    low, high = np.quantile(draws, [tail, 1.0 - tail])
    return hull(estimate, float(low), float(high))


def geometric_cost(t: Timed) -> float:
    """The drift-free cost of a configuration: the geometric mean over views of the median frame over the
    calibration draw (nan where a view has no positive sample). Ranks configurations; ratios of two are the
    cross-case comparison's estimate."""
    logs = []
    for v in t.views:
        x = t.samples(v)
        x = x[np.isfinite(x) & (x > 0)]
        if not x.size:
            return math.nan
        logs.append(math.log(float(np.median(x))))
    return math.exp(sum(logs) / len(logs)) if logs else math.nan


def _per_view(a: np.ndarray, b: np.ndarray, paired: bool, rng, draws: int) -> tuple[float, np.ndarray]:
    """log of the per-view statistic of b against a, and its bootstrap draws."""
    if paired:
        r = np.log(b / a)
        return float(np.median(r)), resampled_medians(r, rng, draws)
    la, lb = np.log(a), np.log(b)
    da = resampled_medians(la, rng, draws)
    db = resampled_medians(lb, rng, draws)
    return float(np.median(lb) - np.median(la)), db - da


def compare(a: Timed, b: Timed, *, draws: int = DRAWS) -> dict:
    """b's time over a's: {"ratio", "log_draws" ((draws,) bootstrap of the log ratio), "paired" (views where the
    two share a case), "views"}; ratio nan (and no draws) where they share no view with samples."""
    rng = generator(f"{a.name}|{b.name}")
    est, total, paired, views = 0.0, np.zeros(draws), 0, 0
    for v in a.views:
        if v not in b.views:
            continue
        xa, xb, same = aligned(a, b, v)
        ok_a, ok_b = np.isfinite(xa) & (xa > 0), np.isfinite(xb) & (xb > 0)
        if same:  # rounds in pairs: a round is kept where both of its ratios are
            ok_a = ok_b = ok_a & ok_b
        xa, xb = xa[ok_a], xb[ok_b]
        if not xa.size or not xb.size:
            return {"ratio": math.nan, "log_draws": None, "paired": paired, "views": 0}
        if min(xa.size, xb.size) < MIN_ROUNDS:
            few = {"ratio": math.nan, "log_draws": None, "paired": paired, "views": 0,
                   "note": f"fewer than {MIN_ROUNDS} timing rounds at a view: no 95% interval, nothing decided"}
            return few
        e, d = _per_view(xa, xb, same, rng, draws)
        est, total, paired, views = est + e, total + d, paired + same, views + 1
    if not views:
        return {"ratio": math.nan, "log_draws": None, "paired": 0, "views": 0}
    return {"ratio": math.exp(est / views), "log_draws": total / views, "paired": paired, "views": views,
            "spread": design_spread(a, b)}


def design_spread(a: Timed, b: Timed) -> float:
    """The log widening of a's and b's comparison for the spread between timing designs: DESIGN_SPREAD times
    |ln| of their triangle ratio (0 where either count is unknown or they draw as many)."""
    ta, tb = a.triangles, b.triangles
    if not (math.isfinite(ta) and math.isfinite(tb) and ta > 0 and tb > 0):
        return 0.0
    return DESIGN_SPREAD * abs(math.log(tb / ta))


def _interval(c: dict, alpha: float) -> tuple[float, float]:
    d, spread = c["log_draws"], c.get("spread", 0.0)
    lo, hi = np.quantile(d, [alpha / 2, 1 - alpha / 2])
    return hull(c["ratio"], math.exp(lo - spread), math.exp(hi + spread))


def _p_value(c: dict) -> float:
    """Two-sided bootstrap p-value of 'no difference' beyond the designs' spread (used to order Holm's steps)."""
    d, spread = c["log_draws"], c.get("spread", 0.0)
    return min(1.0, 2 * min(float(np.mean(d <= spread)), float(np.mean(d >= -spread))))


def decide(comparisons: list[dict], alpha: float = ALPHA) -> list[dict]:
    """Holm's step-down over one family: the comparisons ordered by p-value, the i-th (from 0) of m tested at
    alpha / (m - i), until the first that is not decided; the later ones are tested at the level of that one
    (stricter than their own step's, so they are tied unless the bootstrap's p-value and its quantiles disagree
    by a draw). Each comparison gets its interval at the level it was tested at, and "decided" is exactly "the
    interval excludes 1": {"ratio", "ci": [low, high], "level", "decision": "slower" | "faster" | "tied", "bound" (tied:
    the largest relative distance from 1 of the interval's ends, the precision the tie was reached at)}.
    A comparison without draws is "tied" with a nan interval."""
    m = len(comparisons)
    out: list[dict] = [{} for _ in comparisons]
    order = sorted(range(m), key=lambda j: _p_value(comparisons[j]) if comparisons[j]["log_draws"] is not None
                   else math.inf)
    stopped = None
    for rank, j in enumerate(order):
        c = comparisons[j]
        level = alpha / (m - rank) if stopped is None else stopped
        if c["log_draws"] is None:
            out[j] = {"ratio": c["ratio"], "ci": [math.nan, math.nan], "level": 1 - level, "decision": "tied",
                      "bound": math.nan, "paired_views": c["paired"], **({"note": c["note"]} if "note" in c else {})}
            stopped = level if stopped is None else stopped
            continue
        lo, hi = _interval(c, level)
        decision = "slower" if lo > 1 else "faster" if hi < 1 else "tied"
        if decision == "tied" and stopped is None:
            stopped = level
        bound = max(hi - 1, 1 - lo) if decision == "tied" else math.nan
        out[j] = {"ratio": c["ratio"], "ci": [lo, hi], "level": 1 - level, "decision": decision, "bound": bound,
                  "paired_views": c["paired"]}
    return out
