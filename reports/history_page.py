"""The history of runs across commits (`shadebench history RUN... --out history.html`): per case and mode, over
the runs, each run's frames over the calibration draw and cost ratio with the run's own interval and its
highlight SSIM; the steps between them, decided (bench.analysis.steps); the page (self-contained, as the report) and
history.json, the same content for scripts.

It reads results files only: each run is a run's document or a baseline's (bench.results.document), with when its
commit was made where the caller could find it (bench/cli/history.py asks git). The caller has refused runs
that do not compare (bench.gate.check_comparable); this module orders, measures, decides and words.
"""
from __future__ import annotations

import json
import math
import zlib
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

from markupsafe import Markup

from . import words
from bench.analysis import steps as step_stats
from bench.analysis.answer import BY_PROBE, Answer, read_answer
from bench.results.document import Results
from bench.results.files import write_atomic
from bench.results.schema import clean

from .compare import case_label

__all__ = ["HISTORY_KIND", "HistoryRun", "History", "work_out", "ordered", "as_json", "write_page", "write_json"]

#: history.json's kind and schema (a folder of runs holding it is read past it: it is not a run).
HISTORY_KIND = "shadebench history"
HISTORY_SCHEMA = 1
#: The timed quantities of a case whose steps are decided: (quantity, the mode it is of, None: the case's).
TIME_QUANTITIES = (("frame_per_calibration", "vertex"), ("frame_per_calibration", "fragment"), ("cost_ratio", None))
ACCURACY = "ssim_highlight_ref"


@dataclass(frozen=True)
class HistoryRun:
    """One run of a history: what it was given as, its results, its folder (None for a baseline, which keeps
    no answer.json) and when its commit was made (ISO 8601; None where unknown: its start time orders it)."""

    name: str
    results: Results
    folder: Path | None = None
    commit_time: str | None = None

    @property
    def commit(self) -> str | None:
        return self.results.environment.git_commit if self.results.environment is not None else None

    @property
    def started(self) -> str | None:
        return self.results.started

    @property
    def ordered_by(self) -> str:
        return "commit time" if _when(self.commit_time) else "start time" if _when(self.started) else "unknown"

    @property
    def date(self) -> str:
        """The time that orders it, as text ('' where there is none)."""
        return (self.commit_time if _when(self.commit_time) else self.started) or ""

    @property
    def switches(self) -> tuple:
        """The test-only shader patches the run had (tests/hooks.py), by name."""
        found = self.results.test_switches
        return tuple(found.patches) if found is not None else ()

    @property
    def short(self) -> str:
        return self.commit[:10] if self.commit else "no commit"


def _when(text: str | None) -> datetime | None:
    """An ISO 8601 time as an aware datetime (UTC where it names no zone); None where absent or unreadable."""
    try:
        found = datetime.fromisoformat(text) if text else None
    except ValueError:
        return None
    return found.replace(tzinfo=timezone.utc) if found is not None and found.tzinfo is None else found


def ordered(runs) -> list[HistoryRun]:
    """The runs by commit time, or by start time where the commit's time is unknown; runs of one commit by their
    start time; runs with neither last. Ties (start times are recorded to the second) keep the order given."""
    never = datetime.max.replace(tzinfo=timezone.utc)

    def key(run: HistoryRun):
        return (_when(run.commit_time) or _when(run.started) or never, _when(run.started) or never)
    return sorted(runs, key=key)  # stable: runs of one second stay in the order the command line gave


# The series ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Value:
    """One run's value of a series: the run (history index), the value it recorded with its own 95% interval,
    and its rounds (time) or nothing (accuracy)."""

    run: int
    value: float
    low: float = math.nan
    high: float = math.nan
    rounds: int | None = None


@dataclass(frozen=True)
class Series:
    """One quantity of one case (and mode, or None for the case's cost ratio) over the runs that have it, and
    what was decided about it: time steps (bench.analysis.steps.SeriesSteps) or accuracy steps."""

    case: tuple
    label: str
    size: tuple
    quantity: str
    mode: str | None
    values: tuple
    decided: object = None
    steps: tuple = ()

    @property
    def name(self) -> str:
        what = {"frame_per_calibration": "frame per calibration", "cost_ratio": "cost ratio"}.get(self.quantity,
                                                                                                 "highlight SSIM")
        return f"{self.label}, {what}" + (f" [{self.mode}]" if self.mode else "")


def _time_value(run: int, row, quantity: str) -> tuple[Value, tuple]:
    t = row.timing
    if quantity == "cost_ratio":
        return Value(run, t.cost_ratio, t.cost_ratio_ci_low, t.cost_ratio_ci_high, len(t.ratios)), t.ratios
    return (Value(run, t.frame_per_calibration, t.frame_per_calibration_ci_low, t.frame_per_calibration_ci_high,
                  len(t.calibration_ratios)), t.calibration_ratios)


def _gathered(runs: list[HistoryRun]) -> dict:
    """(case, quantity, mode) -> [(Value, samples or None), ...] in history order, the cases in the order the
    runs first have them; accuracy under (case, ACCURACY, mode). A row a run placed by its probe (timing_stop
    'placed') has no rounds to compare: its time series skip that run."""
    out: dict = {}
    for i, run in enumerate(runs):
        by_case: dict = {}
        for row in run.results.rows:
            by_case.setdefault(row.case, {})[row.mode] = row
        for case, rows in by_case.items():
            timed = {m: r for m, r in rows.items() if not r.timing.placed}  # placed: a probe, no rounds
            for quantity, mode in TIME_QUANTITIES:
                row = timed.get(mode) if mode else timed.get("fragment") or next(iter(timed.values()), None)
                if row is not None and (mode or len(timed) == 2):
                    out.setdefault((case, quantity, mode), []).append(_time_value(i, row, quantity))
            for mode, row in rows.items():
                out.setdefault((case, ACCURACY, mode), []).append((Value(i, row.accuracy.ssim_highlight_ref), None))
    return out


def _labels(runs: list[HistoryRun]) -> dict:
    """case -> (its name, its size), from the last run that has it."""
    return {row.case: (case_label(row), row.size) for run in runs for row in run.results.rows}


@dataclass(frozen=True)
class History:
    """A history worked out: its runs in order, the time series and the decision over them, the accuracy series
    with their steps, each run's answer (or None where it could not be had), the tolerance, and the machine
    differences allowed (None: one machine)."""

    runs: tuple
    time: tuple
    decision: step_stats.Decision
    accuracy: tuple
    answers: tuple
    ssim_tolerance: float
    across: str | None = None
    created: str = field(default_factory=lambda: datetime.now(timezone.utc).isoformat(timespec="seconds"))


def _seed(key: tuple, run: int) -> list[int]:
    return [step_stats.SEED, zlib.crc32(repr((key, run)).encode())]


def _time_series(gathered: dict, labels: dict) -> tuple[list[Series], step_stats.Decision]:
    """The time series (TIME_QUANTITIES of every case) and their steps, decided together."""
    keys = [k for k in gathered if k[1] != ACCURACY]
    points = [[p for p in (step_stats.run_point(v.run, s, seed=_seed(k, v.run)) for v, s in gathered[k])
               if p is not None] for k in keys]
    decision = step_stats.decide_steps(points)
    series = [Series(k[0], *labels[k[0]], k[1], k[2], tuple(v for v, _ in gathered[k]), found)
              for k, found in zip(keys, decision.series)]
    return series, decision


def _accuracy_series(gathered: dict, labels: dict, tolerance: float) -> list[Series]:
    out = []
    for k, found in gathered.items():
        if k[1] != ACCURACY:
            continue
        values = tuple(v for v, _ in found)
        steps = step_stats.accuracy_steps([v.run for v in values], [v.value for v in values], tolerance)
        out.append(Series(k[0], *labels[k[0]], k[1], k[2], values, None, tuple(steps)))
    return out


def _answer(run: HistoryRun) -> Answer | None:
    """The run's answer: its answer.json where it is the answer of these results, else worked out."""
    if run.folder is None:
        return words.answer_of(run.results)
    return read_answer(run.folder, run.results, words.answer_of)


def work_out(runs, *, ssim_tolerance: float, across: str | None = None) -> History:
    """The history of `runs` (HistoryRun, any order): ordered, its series gathered, its steps decided."""
    runs = ordered(runs)
    gathered, labels = _gathered(runs), _labels(runs)
    time, decision = _time_series(gathered, labels)
    return History(tuple(runs), tuple(time), decision, tuple(_accuracy_series(gathered, labels, ssim_tolerance)),
                   tuple(_answer(r) for r in runs), ssim_tolerance, across)


# What the page and the JSON say ----------------------------------------------------------------------------
def percent(ratio: float) -> str:
    return f"{words.signed(100 * (ratio - 1))}%" if math.isfinite(ratio) else "n/a"


def step_words(step: step_stats.Step) -> str:
    """'+23.4% [+18.1%, +29.0%]': a time step's size with its interval."""
    return f"{percent(step.ratio)} [{percent(step.ci[0])}, {percent(step.ci[1])}]"


def picks(answer: Answer | None) -> list[dict]:
    """A run's answer in short: per size and target, the pick ('vertex 25% 1', or 'not reached'), how many are
    tied with it, and `by_probe`: whether the pick is said by probe frames, not decided (its status BY_PROBE, or
    a placed pick: the answer of a run interrupted before its timing)."""
    if answer is None:
        return []
    return [{"size": f"{s.width}x{s.height}", "target": t.target,
             "pick": t.configuration.label if t.reached else "not reached", "tied": len(t.ties) if t.reached else 0,
             "status": t.status if t.reached else f"bounded by {t.bounded_by}" if t.bounded_by else "not reached",
             "by_probe": bool(t.reached and (t.status == BY_PROBE or t.configuration.placed))}
            for s in answer.sizes for t in s.targets]


def interrupted(run: HistoryRun) -> str:
    """'' for a finished run with a row for every planned case; else what it lacks, in words (a run interrupted
    and not resumed: its picks may be by probe frames)."""
    results = run.results
    missing = len(results.missing())
    if results.finished and not missing:
        return ""
    lacks = f"{missing} of {len(results.planned)} planned case(s) missing" if missing else "not finished"
    return f"interrupted: {lacks}"


def _step_record(h: History, series: Series, step, kind: str) -> dict:
    run = h.runs[step.run]
    base = {"kind": kind, "case": series.label, "key": list(series.case), "quantity": series.quantity,
            "mode": series.mode, "run": step.run + 1, "commit": run.commit, "date": run.date,
            "started": run.started}
    if kind == "accuracy":
        return {**base, "before": step.before, "after": step.after, "change": step.change}
    return {**base, "direction": step.direction, "ratio": step.ratio, "ci": list(step.ci), "z": step.z,
            "before": step.before, "after": step.after, "words": step_words(step),
            **({"why_not_decided": step.why} if step.why else {})}


def steps(h: History) -> list[dict]:
    """Every decided step (time and accuracy), in history order, then by case."""
    found = [_step_record(h, s, st, "time") for s in h.time for st in s.decided.steps]
    found += [_step_record(h, s, st, "accuracy") for s in h.accuracy for st in s.steps]
    return sorted(found, key=lambda r: r["run"])


def unsettled(h: History) -> list[dict]:
    """The changes beyond the critical value that are not decided steps, and why."""
    return [_step_record(h, s, st, "time") for s in h.time for st in s.decided.unsettled]


def _run_record(h: History, i: int) -> dict:
    run = h.runs[i]
    return {"run": i + 1, "name": run.name, "commit": run.commit, "commit_time": run.commit_time,
            "started": run.started, "ordered_by": run.ordered_by, "baseline": run.folder is None,
            "renderer": run.results.renderer, "test_switches": list(run.switches), "answer": picks(h.answers[i]),
            "complete": not interrupted(run), **({"interrupted": interrupted(run)} if interrupted(run) else {})}


def _series_record(h: History, s: Series) -> dict:
    out = {"case": s.label, "key": list(s.case), "size": list(s.size), "quantity": s.quantity, "mode": s.mode,
           "values": [{"run": v.run + 1, "value": v.value, "ci": [v.low, v.high], "rounds": v.rounds}
                      for v in s.values]}
    if s.decided is None:
        return {**out, "values": [{"run": v.run + 1, "value": v.value} for v in s.values],
                "steps": [_step_record(h, s, st, "accuracy") for st in s.steps]}
    d = s.decided
    return {**out, "steps": [_step_record(h, s, st, "time") for st in d.steps],
            "not_decided": [_step_record(h, s, st, "time") for st in d.unsettled],
            "segments": [{"first": g.first + 1, "last": g.last + 1, "level": g.level} for g in d.segments],
            "detectable": d.detectable}


def method(h: History) -> dict:
    d = h.decision
    return {"alpha": d.alpha, "places": d.places, "z": d.z, "level": d.level, "tau": d.tau,
            "ssim_tolerance": h.ssim_tolerance, "sentence": words.history_method(h.decision, len(h.time), h.ssim_tolerance)}


def as_json(h: History) -> dict:
    """history.json: the same content as the page."""
    first = h.runs[0].results
    return clean({"kind": HISTORY_KIND, "schema_version": HISTORY_SCHEMA, "created": h.created,
                  "model": first.model, "renderer": first.renderer, "across_machines": h.across,
                  "method": method(h), "runs": [_run_record(h, i) for i in range(len(h.runs))],
                  "steps": steps(h), "not_decided": unsettled(h),
                  "time": [_series_record(h, s) for s in h.time],
                  "accuracy": [_series_record(h, s) for s in h.accuracy]})


def write_json(h: History, out) -> Path:
    out = Path(out)
    write_atomic(out, (json.dumps(as_json(h), indent=1) + "\n").encode())
    return out


# The page --------------------------------------------------------------------------------------------------
def stepped_cases(h: History) -> set:
    """The cases with a decided step, in time or accuracy."""
    return {s.case for s in h.time if s.decided.steps} | {s.case for s in h.accuracy if s.steps}


def figures(h: History) -> list[dict]:
    """One small-multiples figure per picture size (reports.plots.history): the cases that stepped first."""
    from . import plots
    out = []
    stepped = stepped_cases(h)
    for size in dict.fromkeys(s.size for s in h.time):
        cases = list(dict.fromkeys(s.case for s in h.time if s.size == size))
        cases.sort(key=lambda c: c not in stepped)
        panels = [{"label": next(s.label for s in h.time if s.case == c), "stepped": c in stepped,
                   "series": [s for s in h.time if s.case == c],
                   "accuracy": [s for s in h.accuracy if s.case == c and s.steps]} for c in cases]
        out.append({"size": f"{size[0]}x{size[1]}", "cases": len(cases), "stepped": sum(p["stepped"] for p in panels),
                    "svg": Markup(plots.history(panels, len(h.runs)))})
    return out


def answer_lines(h: History) -> list[dict]:
    """Each run's answer in one line: per size and target the pick, marked where it changed from the run before
    and where it is by probe frames, not decided; an interrupted run says so."""
    out, before = [], {}
    for i, run in enumerate(h.runs):
        cells = []
        for p in picks(h.answers[i]):
            where = (p["size"], p["target"])
            cells.append({**p, "changed": where in before and before[where] != p["pick"]})
            before[where] = p["pick"]
        out.append({"run": i + 1, "commit": run.short, "date": run.date, "ordered_by": run.ordered_by,
                    "started": run.started, "name": run.name, "baseline": run.folder is None, "cells": cells,
                    "switches": run.switches, "interrupted": interrupted(run)})
    return out


def value_table(h: History) -> list[tuple[str, list[str]]]:
    """Every series' values run by run, as text: time with the run's interval, accuracy alone, '-' where a run
    lacks the case."""
    def cell(v: Value | None, time: bool) -> str:
        return "\u2013" if v is None else words.history_value(v.value, v.low, v.high, time)
    out = []
    for s in (*h.time, *h.accuracy):
        by_run = {v.run: v for v in s.values}
        out.append((s.name, [cell(by_run.get(i), s.decided is not None) for i in range(len(h.runs))]))
    return out


def write_page(h: History, out) -> Path:
    """Write the history page to `out` (one self-contained HTML file); returns its path."""
    from .html import templates
    first = h.runs[0].results
    quiet = [s for s in h.time if not s.decided.steps and math.isfinite(s.decided.detectable)]
    html = templates().get_template("history.html.j2").render(
        h=h, model=first.model, renderer=first.renderer, figures=figures(h), steps=steps(h),
        unsettled=unsettled(h), lines=answer_lines(h), quiet=quiet, method=method(h), percent=percent,
        by_probe=BY_PROBE, values=value_table(h))
    out = Path(out)
    write_atomic(out, html.encode(errors="backslashreplace"))
    return out
