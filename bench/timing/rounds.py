"""A case's timing as the columns of its two rows, computed from the raw per-round samples the rows keep, so
that more rounds (the sweep's racing) pool into a case by appending samples and computing the columns again.

Every value and its interval come from the same samples by the same statistic: a frame time is the median of
that mode's timed frames with the order-statistic interval of that median; a ratio is the median of the
per-round ratios with theirs (stats.median_ci, which always holds its median).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bench.results.rows import PLACED, CaseRow, replace

from .stats import median_ci, ratio_summary, summarize
from .interleaved import Interleaved, relative_halfwidth

#: The raw lists of a row (results.json only; results.csv keeps the columns computed from them).
RAW = ("samples_ms", "ratios", "calibration_ratios", "calibration_samples_ms", "gpu_ns")
#: Fewest rounds a half needs before a step between the first and the last half of a case is looked for.
STEP_HALF = 6
#: A change of the rounds' median time between the halves larger than this, with intervals apart, is a step.
STEP_CHANGE = 0.05


@dataclass(frozen=True)
class Raw:
    """A row's raw lists (RAW): its frames (ms), the per-round ratios fragment / vertex and this mode / the
    calibration draw, the calibration's frames (ms) and the GPU nanoseconds."""

    samples_ms: tuple = ()
    ratios: tuple = ()
    calibration_ratios: tuple = ()
    calibration_samples_ms: tuple = ()
    gpu_ns: tuple = ()

    def __add__(self, more: "Raw") -> "Raw":
        return Raw(*(tuple(getattr(self, k)) + tuple(getattr(more, k)) for k in RAW))

    def as_dict(self) -> dict:
        """The lists by name, as a row of results.json holds them."""
        return {k: list(getattr(self, k)) for k in RAW}


#: The modes a case's timing holds, in frame order, the calibration draw after them (bench.sweep.case_frames):
#: both modes where the answer needs both, one where it needs only that one.
BOTH = ("vertex", "fragment")


def raw_lists(timing: Interleaved, index: int, modes: tuple = BOTH) -> Raw:
    """The raw lists of the mode at frame `index` of one timing whose frames are `modes` (one case's) then the
    calibration draw: drawn_raws of that case."""
    return drawn_raws(timing, [(None, m) for m in modes])[index]


def partner(members, index: int) -> int | None:
    """The frame of the other mode of member `index`'s case (members: (case key, mode) per frame), or None."""
    case, mode = members[index]
    other = [i for i, (c, m) in enumerate(members) if c == case and m != mode]
    return other[0] if other else None


def drawn_raws(timing: Interleaved, members) -> list[Raw]:
    """The raw lists of each frame of one timing whose frames are `members` ((case key, mode) each: the
    configurations of one size and view, in the same rounds) then the calibration draw: its frames, the
    per-round ratios fragment / vertex of its case (where both modes were timed; else none), its frame over the
    calibration draw per round, the calibration's frames, its GPU nanoseconds."""
    calibration = len(members)
    out = []
    for index, (_, mode) in enumerate(members):
        other = partner(members, index)
        ratios = [] if other is None else timing.ratios(*((index, other) if mode == "fragment" else (other, index)))
        out.append(Raw(tuple(s * 1e3 for s in timing.samples[index]), tuple(ratios),
                       tuple(timing.ratios(index, calibration)),
                       tuple(s * 1e3 for s in timing.samples[calibration]), tuple(timing.gpu[index])))
    return out


def columns(raw: Raw, batch: int, gpu_note: str, other_samples_ms) -> dict:
    """A row's timing columns from its raw lists: frame time (median, p10, p90, IQR, interval), GPU time, cost
    ratio, frame per calibration draw, calibration time, rounds, the precision the cost ratio reached, and a
    timing note where the case's speed changed part way through (step_note). `other_samples_ms`: the other
    mode's frames (the note looks at whole rounds)."""
    stats = summarize(list(raw.samples_ms))
    cost = ratio_summary(list(raw.ratios))
    relative = ratio_summary(list(raw.calibration_ratios))
    return {"rounds": len(raw.calibration_ratios), "frames": stats["n"], "frame_ms": stats["median"],
            "frame_ms_p10": stats["p10"], "frame_ms_p90": stats["p90"], "frame_ms_iqr": stats["iqr"],
            "frame_ms_ci_low": stats["ci_low"], "frame_ms_ci_high": stats["ci_high"],
            **gpu_columns(list(raw.gpu_ns), stats["median"], gpu_note),
            "cost_ratio": cost["ratio"], "cost_ratio_ci_low": cost["ci_low"], "cost_ratio_ci_high": cost["ci_high"],
            "frame_per_calibration": relative["ratio"], "frame_per_calibration_ci_low": relative["ci_low"],
            "frame_per_calibration_ci_high": relative["ci_high"],
            "calibration_ms": float(np.median(raw.calibration_samples_ms)) if raw.calibration_samples_ms
            else float("nan"),
            # the precision of what the first pass timed to a precision: the cost ratio where both modes were
            # timed, else the frame over the calibration draw
            "precision": relative_halfwidth(list(raw.ratios or raw.calibration_ratios)),
            "timing_note": step_note([f for f in (list(raw.samples_ms), list(other_samples_ms),
                                                  list(raw.calibration_samples_ms)) if f], batch)}




def placed(samples_ms, gpu_note: str) -> dict:
    """The timing columns of a row placed by a probe (bench.sweep.cases.probe: a few untimed frames, or the warm
    frame alone): its frames and their median, no rounds, no ratio to the other mode or to the calibration draw
    (NaN), timing_stop 'placed'. Its frame interval is the probes' range, which holds less than 95% (nothing is
    decided on it; the figure draws it as a probe)."""
    raw = Raw(samples_ms=tuple(samples_ms))
    return {**columns(raw, 1, gpu_note or "no GPU time: a probe is timed by the clock only", ()), **raw.as_dict(),
            "batch": 1, "lead_in": False, "calibration_lead_in": False, "timing_stop": PLACED,
            "precision_target": float("nan"), "rounds_raced": 0}


def gpu_columns(gpu_ns, frame_ms: float, note: str) -> dict:
    """gpu_ms where the timer query measured GPU work; NaN with the reason elsewhere."""
    if note:
        return {"gpu_ms": float("nan"), "gpu_note": note}
    if not gpu_ns:
        return {"gpu_ms": float("nan"), "gpu_note": "no timer query on this driver"}
    gpu_ms = float(np.median(gpu_ns) / 1e6)
    if gpu_ms > frame_ms:
        return {"gpu_ms": float("nan"), "gpu_note": f"timer query said {gpu_ms:.2f} ms, more than the frame's "
                                                    f"{frame_ms:.2f} ms wall time: not a GPU time"}
    return {"gpu_ms": gpu_ms, "gpu_note": ""}


def round_times(frames_ms: list, batch: int) -> np.ndarray:
    """Per round, the sum over the frames (each a list of samples, `batch` a round, in order) of the round's
    batch median: how long one round of the case took, frame by frame (ms)."""
    n = min((len(f) for f in frames_ms), default=0) // max(batch, 1)
    if n == 0:
        return np.zeros(0)
    return sum(np.median(np.asarray(f[:n * batch], dtype=np.float64).reshape(n, batch), axis=1)
               for f in frames_ms)


def step_note(frames_ms: list, batch: int) -> str:
    """'' or a sentence saying that the case's rounds got faster or slower part way through: the median time
    of a round in the first and the last half differ by more than STEP_CHANGE and their 95% intervals
    (median_ci) do not overlap. The per-round ratios the answer uses are unaffected (both sides of a ratio are
    drawn in the same round); the frame times mix the two speeds."""
    t = round_times(frames_ms, batch)
    half = t.size // 2
    if half < STEP_HALF:
        return ""
    first, last = t[:half], t[t.size - half:]
    a, b = float(np.median(first)), float(np.median(last))
    (a_low, a_high), (b_low, b_high) = median_ci(first), median_ci(last)
    if abs(b / a - 1) <= STEP_CHANGE or (a_low <= b_high and b_low <= a_high):
        return ""
    word = "faster" if b < a else "slower"
    return (f"the machine got {word} part way through this case: a round took {a:.2f} ms [{a_low:.2f}, "
            f"{a_high:.2f}] in the first {half} rounds and {b:.2f} ms [{b_low:.2f}, {b_high:.2f}] in the last "
            f"{half} ({100 * (b / a - 1):+.0f}%); the per-round ratios are drift-free, the frame times mix both")


def pooled(rows: list[CaseRow], timing: Interleaved, gpu_note: str, members=None) -> list[CaseRow]:
    """The timed rows of `timing`'s frames (members: (case key, mode) per frame, in frame order; None: one
    case's rows, vertex first) with its rounds appended to their raw lists and their columns computed again;
    rounds_raced counts the appended rounds."""
    members = members or [(None, row.mode) for row in rows]
    raws = [Raw(*(getattr(row.timing, k) for k in RAW)) + more for row, more in zip(rows, drawn_raws(timing, members))]
    out = []
    for index, row in enumerate(rows):
        other = partner(members, index)
        cols = columns(raws[index], row.timing.batch, gpu_note, raws[other].samples_ms if other is not None else ())
        raced = (row.timing.rounds_raced or 0) + len(timing.rounds)
        out.append(replace(row, timing=replace(row.timing, **vars(raws[index]), **cols, rounds_raced=raced)))
    return out
