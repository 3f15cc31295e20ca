"""The answer of a run, typed: per picture size each target's result (the pick, its tie set, every comparison with
its ratio, interval, level and verdict), the other mode's cheapest, the seed question per sampling, the regions;
its serialisation (answer.json) and the one reader of it. Its sentences are given by reports.words (say): the
analysis works the answer out unsaid.

bench.analysis.findings works the answer out of a run's results (bench.results.document.Results); this module holds
what it found. answer.json is Answer.as_json(); read_answer() reads it back into an Answer, checked, or works
it out again where the file is absent or was written from other results than the run's own.
"""
from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path

from bench.results import schema
from bench.results.schema import (ANY, FLAG, ResultsError, SSIM_OR_NAN, TEXT, Kind, check, count, list_of, number, obj, one_of,
                     text)

__all__ = ["Answer", "Picked", "Versus", "TargetAnswer", "SeedAnswer", "RegionAnswer", "SizeAnswer",
           "ReferenceCheck", "Counts", "read_answer"]

#: The accuracy the answer is about.
ACCURACY = "ssim_highlight_ref"
#: The two modes, as answer.json names them.
MODES = ("vertex", "fragment")
ANSWER_FILE = "answer.json"
#: The status of a claim said by frame times of which some are probes (placed configurations: a region's claim,
#: answered from what the whole picture's answer timed): not decided.
BY_PROBE = "by probe frames, not decided"
#: The decision of a comparison with a placed configuration: none (its ratio is of probe frames).
NOT_TIMED = "not timed"
#: A placed configuration that reaches a target, beaten by no timed one of its chain (the level rule), whose probe
#: frame time is at least this many times the pick's timed one, is said slower by its probe frames, not decided
#: at 95% (bench.analysis.findings; bench.analysis.dependence places a candidate at FAR_MARGIN, 3x, the cheapest's probe: the
#: 1.5x between the two leaves room for the machine's drift between the accuracy pass and the timing).
PROBE_SLOWER = 2.0


def _num(value) -> float:
    """A number as the answer holds it: null (NaN or inf in JSON) is NaN."""
    return math.nan if value is None else float(value)


def _pair(value) -> tuple[float, float]:
    return tuple(_num(v) for v in value)  # type: ignore[return-value]


def _details(details: tuple) -> dict:
    """answer.json's "details" of a part: the sentences after its first, where it has any."""
    return {"details": list(details)} if details else {}


# The parts ---------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Picked:
    """A configuration as the answer names it: mode, level, sampling, its triangles and size, its accuracy
    (the whole picture's highlight SSIM, and the one the claim is judged on: a region's where the claim is a
    region's), its frame time for display with the 95% interval, the cause that bounds it, and the cases (each
    view's bench.results.schema.CASE key) its timing comes from."""

    mode: str
    lod: str
    sampling: str
    samples: int
    triangles: int
    width: int
    height: int
    ssim_highlight_ref: float
    accuracy: float
    frame_ms: float
    frame_ms_ci: tuple
    bounded_by: str
    cases: tuple
    #: Placed, not timed: its frame time is its probe frames' median (no interval), written "placed": true.
    placed: bool = False

    def as_json(self) -> dict:
        return {"mode": self.mode, "lod": self.lod, "sampling": self.sampling, "samples": self.samples,
                "triangles": self.triangles, "width": self.width, "height": self.height,
                ACCURACY: self.ssim_highlight_ref, "accuracy": self.accuracy, "frame_ms": self.frame_ms,
                "frame_ms_ci": list(self.frame_ms_ci), "bounded_by": self.bounded_by,
                "cases": [list(c) for c in self.cases], **({"placed": True} if self.placed else {})}

    @classmethod
    def read(cls, d: dict) -> "Picked":
        return cls(d["mode"], d["lod"], d["sampling"], d["samples"], d["triangles"], d["width"], d["height"],
                   _num(d[ACCURACY]), _num(d["accuracy"]), _num(d["frame_ms"]), _pair(d["frame_ms_ci"]),
                   d["bounded_by"], tuple(tuple(c) for c in d["cases"]), bool(d.get("placed", False)))

    @property
    def label(self) -> str:
        """'fragment 5% 1': how a change of pick is named."""
        return f"{self.mode} {self.lod} {self.sampling}"


@dataclass(frozen=True)
class Versus:
    """A configuration compared with a pick: its time ratio to the pick with the interval at the level it was
    tested at, the decision (slower, faster or tied), the bound a tie reached, the views compared per round (the
    two share their cases there), and its frame time minus the pick's (ms, for display)."""

    config: Picked
    ratio: float
    ratio_ci: tuple
    decision: str
    level: float
    bound: float
    paired_views: int
    difference_ms: float
    note: str | None = None

    def __getattr__(self, name):  # the configuration's fields read through (mode, lod, sampling, ...)
        if name.startswith("__") or name == "config":
            raise AttributeError(name)
        return getattr(self.config, name)

    def as_json(self) -> dict:
        out = {**self.config.as_json(), "ratio": self.ratio, "ratio_ci": list(self.ratio_ci),
               "decision": self.decision, "level": self.level, "bound": self.bound,
               "paired_views": self.paired_views, "difference_ms": self.difference_ms}
        return out if self.note is None else {**out, "note": self.note}

    @classmethod
    def read(cls, d: dict) -> "Versus":
        return cls(Picked.read(d), _num(d["ratio"]), _pair(d["ratio_ci"]), d["decision"], _num(d["level"]),
                   _num(d["bound"]), d["paired_views"], _num(d["difference_ms"]), d.get("note"))


@dataclass(frozen=True)
class TargetAnswer:
    """One target's result. Reached: the pick (`configuration`), every comparison of another configuration that
    reaches it against the pick, those not decided slower (`ties`), the status ('decided', 'tied within +-x%'),
    the widest bound of the ties, and the other mode's cheapest (or why there is none). Not reached: the best
    configuration and the cause that bounds it (None for a region, or where no highlight can be judged).
    `region` is the region the target is judged on (None: the whole picture)."""

    target: float
    reached: bool
    sentence: str = ""
    region: str | None = None
    configuration: Picked | None = None
    comparisons: tuple = ()
    ties: tuple = ()
    decided: bool | None = None
    bound: float = math.nan
    other_mode: Versus | None = None
    other_mode_note: str | None = None
    status: str | None = None
    bounded_by: str | None = None
    best: Picked | None = None
    #: Configurations that reach the target but were placed, not timed: slower than a timed one by the level rule
    #: (a coarser level of their mode and sampling reaches it).
    by_level_rule: tuple = ()
    #: Configurations that reach the target but were placed, not timed: slower than the pick by their probe frames
    #: (PROBE_SLOWER times its frame or more), each a Versus of decision NOT_TIMED.
    slower_by_probe: tuple = ()
    #: What the first sentence (`sentence`) leaves out, one sentence each (reports.words).
    details: tuple = ()

    @property
    def tie_set(self) -> tuple:
        """The pick and every configuration tied with it."""
        return (self.configuration, *self.ties) if self.reached else ()

    def as_json(self) -> dict:
        if not self.reached:
            out = {"target": self.target, "reached": False, "bounded_by": self.bounded_by}
            if self.best is not None:
                out["best"] = self.best.as_json()
            return {**out, "sentence": self.sentence, **_details(self.details)}
        out = {"target": self.target, "reached": True, "configuration": self.configuration.as_json(),
               "comparisons": [v.as_json() for v in self.comparisons],
               "tie_set": [self.configuration.as_json(), *(v.as_json() for v in self.ties)],
               "decided": self.decided, "bound": self.bound,
               "other_mode": None if self.other_mode is None else self.other_mode.as_json(), "status": self.status}
        if self.other_mode_note is not None:
            out["other_mode_note"] = self.other_mode_note
        if self.by_level_rule:
            out["by_level_rule"] = [c.as_json() for c in self.by_level_rule]
        if self.slower_by_probe:
            out["slower_by_probe"] = [v.as_json() for v in self.slower_by_probe]
        return {**out, "sentence": self.sentence, **_details(self.details)}

    @classmethod
    def read(cls, d: dict, region: str | None = None) -> "TargetAnswer":
        if not d["reached"]:
            return cls(d["target"], False, d["sentence"], region, bounded_by=d.get("bounded_by"),
                       best=Picked.read(d["best"]) if d.get("best") is not None else None,
                       details=tuple(d.get("details") or ()))
        return cls(d["target"], True, d["sentence"], region, Picked.read(d["configuration"]),
                   tuple(Versus.read(v) for v in d["comparisons"]), tuple(Versus.read(v) for v in d["tie_set"][1:]),
                   d["decided"], _num(d["bound"]), Versus.read(d["other_mode"]) if d["other_mode"] else None,
                   d.get("other_mode_note"), d["status"],
                   by_level_rule=tuple(Picked.read(c) for c in d.get("by_level_rule") or ()),
                   slower_by_probe=tuple(Versus.read(v) for v in d.get("slower_by_probe") or ()),
                   details=tuple(d.get("details") or ()))


@dataclass(frozen=True)
class SeedAnswer:
    """The lab's question at one sampling: to match per-fragment's highlight accuracy at `level` (the original,
    or the level nearest it), how many times the triangles per-vertex needs (`vertex`, the cheapest that comes
    within the match tolerance) and what that costs a frame (its comparison with per-fragment); or, where none
    matches, per-vertex's best (`best_vertex`). `fragment` None: no per-fragment accuracy to match there."""

    sampling: str
    level: str | None
    matched: bool
    sentence: str = ""
    region: str | None = None
    fragment: Picked | None = None
    best_vertex: Picked | None = None
    vertex: Versus | None = None
    triangles_ratio: float = math.nan
    decision: str | None = None
    percent: float = math.nan
    #: Where the crossover was searched between the grid's levels (bench.sweep.search): (estimate, low, high) in
    #: times the triangles of `level`, `high` the matching level's, `low` the finest that does not match.
    crossover: tuple | None = None
    #: Where the crossover's bracket ends at levels made two ways, the two ways (bench.analysis.findings._recipes).
    crossover_recipes: str | None = None
    #: What the first sentence (`sentence`) leaves out, one sentence each (reports.words).
    details: tuple = ()

    def as_json(self) -> dict:
        out = {"sampling": self.sampling, "level": self.level}
        if self.fragment is not None:
            out["fragment"] = self.fragment.as_json()
        out["matched"] = self.matched
        if self.fragment is not None and not self.matched:
            out["best_vertex"] = None if self.best_vertex is None else self.best_vertex.as_json()
        if self.matched:
            out.update(vertex=self.vertex.as_json(), triangles_ratio=self.triangles_ratio, decision=self.decision,
                       percent=self.percent)
        if self.crossover is not None:
            out["crossover"] = list(self.crossover)
        if self.crossover_recipes is not None:
            out["crossover_recipes"] = self.crossover_recipes
        return {**out, "sentence": self.sentence, **_details(self.details)}

    @classmethod
    def read(cls, d: dict, region: str | None = None) -> "SeedAnswer":
        def picked(key):
            return Picked.read(d[key]) if d.get(key) is not None else None
        matched = d["matched"]
        return cls(d["sampling"], d["level"], matched, d["sentence"], region, picked("fragment"),
                   picked("best_vertex"), Versus.read(d["vertex"]) if matched else None,
                   _num(d["triangles_ratio"]) if matched else math.nan, d["decision"] if matched else None,
                   _num(d["percent"]) if matched else math.nan,
                   tuple(_num(x) for x in d["crossover"]) if d.get("crossover") is not None else None,
                   d.get("crossover_recipes"), tuple(d.get("details") or ()))


@dataclass(frozen=True)
class RegionAnswer:
    """A region's answer: each target and the seed question per sampling, on the region's highlights."""

    region: str
    targets: tuple
    per_sampling: tuple

    def as_json(self) -> dict:
        return {"region": self.region, "targets": [t.as_json() for t in self.targets],
                "per_sampling": [s.as_json() for s in self.per_sampling]}

    @classmethod
    def read(cls, d: dict) -> "RegionAnswer":
        return cls(d["region"], tuple(TargetAnswer.read(t, d["region"]) for t in d["targets"]),
                   tuple(SeedAnswer.read(s, d["region"]) for s in d["per_sampling"]))


@dataclass(frozen=True)
class SizeAnswer:
    """The answer at one picture size."""

    width: int
    height: int
    targets: tuple
    per_sampling: tuple
    regions: tuple

    @property
    def size(self) -> tuple[int, int]:
        return self.width, self.height

    def as_json(self) -> dict:
        return {"width": self.width, "height": self.height, "targets": [t.as_json() for t in self.targets],
                "per_sampling": [s.as_json() for s in self.per_sampling],
                "regions": [r.as_json() for r in self.regions]}

    @classmethod
    def read(cls, d: dict) -> "SizeAnswer":
        return cls(d["width"], d["height"], tuple(TargetAnswer.read(t) for t in d["targets"]),
                   tuple(SeedAnswer.read(s) for s in d["per_sampling"]),
                   tuple(RegionAnswer.read(r) for r in d["regions"]))

    def target(self, value: float) -> TargetAnswer | None:
        return next((t for t in self.targets if t.target == value), None)


@dataclass(frozen=True)
class ReferenceCheck:
    """How far the reference is from a denser one (worst view, 1 - highlight SSIM; None: not checked), against
    the smallest difference the answer draws conclusions from; ok None where not checked."""

    worst: float | None
    smallest_difference: float
    ok: bool | None
    sentence: str

    def as_json(self) -> dict:
        return {"worst": self.worst, "smallest_difference": self.smallest_difference, "ok": self.ok,
                "sentence": self.sentence}

    @classmethod
    def read(cls, d: dict) -> "ReferenceCheck":
        return cls(d["worst"], d["smallest_difference"], d["ok"], d["sentence"])


@dataclass(frozen=True)
class Counts:
    """How many of the answer's timing claims are decided and how many tied, and the cases (CASE keys) the open
    ones rest on: the racing gives those more rounds."""

    decided: int
    tied: int
    open_cases: tuple

    def as_json(self) -> dict:
        return {"decided": self.decided, "tied": self.tied, "open_cases": [list(c) for c in self.open_cases]}

    @classmethod
    def read(cls, d: dict) -> "Counts":
        return cls(d["decided"], d["tied"], tuple(tuple(c) for c in d["open_cases"]))


@dataclass(frozen=True)
class Answer:
    """The answer of a run (see the module docstring). `note` says why there is no answer, or no highlight to
    judge; `decisions` is None where there is no configuration; `results_sha256` names the results.json it was
    worked out from (None: not from a file)."""

    metric: str
    targets: tuple
    reference: dict | None
    looks: int
    alpha: float
    match_tolerance: float
    reference_check: ReferenceCheck
    sizes: tuple = ()
    sentences: tuple = ()
    regions: tuple = ()          # (region, its part names) pairs
    note: str | None = None
    region_sentences: tuple | None = None
    decisions: Counts | None = None
    results_sha256: str | None = None

    def as_json(self) -> dict:
        out = {"metric": self.metric, "targets": list(self.targets), "reference": self.reference,
               "looks": self.looks, "alpha": self.alpha, "match_tolerance": self.match_tolerance,
               "reference_check": self.reference_check.as_json(), "sizes": [s.as_json() for s in self.sizes],
               "sentences": list(self.sentences), "regions": {name: list(parts) for name, parts in self.regions}}
        if self.note is not None:
            out["note"] = self.note
        if self.region_sentences is not None:
            out["region_sentences"] = list(self.region_sentences)
        if self.decisions is not None:
            out["decisions"] = self.decisions.as_json()
        if self.results_sha256 is not None:
            out["results_sha256"] = self.results_sha256
        return out

    @classmethod
    def read(cls, d: dict) -> "Answer":
        return cls(d["metric"], tuple(d["targets"]), d["reference"], d["looks"], d["alpha"], d["match_tolerance"],
                   ReferenceCheck.read(d["reference_check"]), tuple(SizeAnswer.read(s) for s in d["sizes"]),
                   tuple(d["sentences"]), tuple((k, tuple(v)) for k, v in d["regions"].items()), d.get("note"),
                   tuple(d["region_sentences"]) if d.get("region_sentences") is not None else None,
                   Counts.read(d["decisions"]) if d.get("decisions") is not None else None, d.get("results_sha256"))

    def size(self, width: int, height: int) -> SizeAnswer | None:
        return next((s for s in self.sizes if s.size == (width, height)), None)

    @property
    def open_cases(self) -> tuple:
        return self.decisions.open_cases if self.decisions is not None else ()


# answer.json, read back --------------------------------------------------------------------------------------
_NUMBER = number(null=True)
_TEXT_OR_NULL = text(null=True)
_CASE = Kind("a case key (a list)", lambda v: isinstance(v, list))
PICKED = obj({"mode": one_of(MODES), "lod": TEXT, "sampling": TEXT, "samples": count(1), "triangles": count(1),
              "width": count(1), "height": count(1), ACCURACY: SSIM_OR_NAN, "accuracy": SSIM_OR_NAN,
              "frame_ms": _NUMBER, "frame_ms_ci": list_of(_NUMBER, test=lambda v: len(v) == 2, words="two numbers"),
              "bounded_by": TEXT, "cases": list_of(_CASE), "placed": FLAG},
             ("mode", "lod", "sampling", "samples", "triangles", "width", "height", ACCURACY, "accuracy", "frame_ms",
              "frame_ms_ci", "bounded_by", "cases"))
VERSUS = obj({**PICKED.fields, "ratio": _NUMBER, "ratio_ci": PICKED.fields["frame_ms_ci"],
              "decision": one_of(("slower", "faster", "tied", NOT_TIMED)), "level": _NUMBER, "bound": _NUMBER,
              "paired_views": count(), "difference_ms": _NUMBER, "note": TEXT},
             (*PICKED.required, "ratio", "ratio_ci", "decision", "level", "bound", "paired_views", "difference_ms"))


def _target_ok(t: dict) -> bool:
    if t.get("reached") is True:
        needed = ("configuration", "comparisons", "tie_set", "decided", "bound", "other_mode", "status")
        return all(k in t for k in needed) and isinstance(t["tie_set"], list) and len(t["tie_set"]) >= 1 \
            and t["configuration"] is not None
    return t.get("reached") is False


TARGET = obj({"target": number(), "reached": FLAG, "sentence": TEXT, "configuration": obj(PICKED.fields,
              PICKED.required, null=True), "comparisons": list_of(VERSUS), "tie_set": list_of(ANY),
              "decided": Kind("true or false", lambda v: isinstance(v, bool)), "bound": _NUMBER,
              "other_mode": obj(VERSUS.fields, VERSUS.required, null=True), "status": TEXT,
              "other_mode_note": TEXT, "bounded_by": _TEXT_OR_NULL, "best": obj(PICKED.fields, PICKED.required,
                                                                               null=True),
              "by_level_rule": list_of(obj(PICKED.fields, PICKED.required)), "slower_by_probe": list_of(VERSUS),
              "details": list_of(TEXT)},
             ("target", "reached", "sentence"), test=_target_ok,
             words="a target's answer (reached: with configuration, comparisons, tie_set, decided, bound, other_mode "
                   "and status)")


def _seed_ok(q: dict) -> bool:
    if q.get("matched") is True:
        return all(k in q for k in ("fragment", "vertex", "triangles_ratio", "decision", "percent"))
    return q.get("matched") is False


SEED = obj({"sampling": TEXT, "level": _TEXT_OR_NULL, "matched": FLAG, "sentence": TEXT,
            "fragment": obj(PICKED.fields, PICKED.required), "best_vertex": obj(PICKED.fields, PICKED.required,
                                                                                null=True),
            "vertex": VERSUS, "triangles_ratio": _NUMBER, "decision": one_of(("slower", "faster", "tied", NOT_TIMED)),
            "percent": _NUMBER, "crossover": list_of(_NUMBER, test=lambda v: len(v) == 3, words="three numbers"),
            "crossover_recipes": TEXT, "details": list_of(TEXT)}, ("sampling", "level", "matched", "sentence"),
           test=_seed_ok,
           words="a seed question's answer (matched: with fragment, vertex, triangles_ratio, decision, percent)")
SIZE = obj({"width": count(1), "height": count(1), "targets": list_of(TARGET), "per_sampling": list_of(SEED),
            "regions": list_of(obj({"region": TEXT, "targets": list_of(TARGET), "per_sampling": list_of(SEED)},
                                   ("region", "targets", "per_sampling")))},
           ("width", "height", "targets", "per_sampling", "regions"))
ANSWER = obj({"metric": TEXT, "targets": list_of(number()), "reference": obj(null=True), "looks": count(),
              "alpha": number(0, 1, "a number from 0 to 1"), "match_tolerance": number(),
              "reference_check": obj({"worst": _NUMBER, "smallest_difference": number(),
                                      "ok": Kind("true, false or null", lambda v: isinstance(v, bool), True),
                                      "sentence": TEXT}, ("worst", "smallest_difference", "ok", "sentence")),
              "sizes": list_of(SIZE), "sentences": list_of(TEXT), "regions": schema.mapping(list_of(TEXT)),
              "note": TEXT, "region_sentences": list_of(TEXT),
              "decisions": obj({"decided": count(), "tied": count(), "open_cases": list_of(_CASE)},
                               ("decided", "tied", "open_cases"), null=True),
              "results_sha256": TEXT},
             ("metric", "targets", "reference", "looks", "alpha", "match_tolerance", "reference_check", "sizes",
              "sentences", "regions"))


def results_sha256(folder) -> str | None:
    """The SHA-256 of DIR/results.json as it is on disk (None where there is none): what an answer.json names
    as the results it was worked out from."""
    path = Path(folder) / "results.json"
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except FileNotFoundError:
        return None


def read_answer(folder, results, work_out) -> Answer:
    """The answer of the run in DIR: DIR/answer.json read back and checked where it names DIR/results.json as
    it is now (results_sha256); else `work_out(results)`, the answer worked out again (answer.json absent, or
    written before the results changed). A malformed answer.json of these results is one ResultsError naming
    the file, the field and the fix."""
    path = Path(folder) / ANSWER_FILE
    digest = results_sha256(folder)
    if not path.is_file() or digest is None:
        return work_out(results)
    data = schema.read_json(path, "answer", f"`shadebench report {Path(folder)}` writes it again")
    if not isinstance(data, dict) or data.get("results_sha256") != digest:
        return work_out(results)
    check(ANSWER, data, "", path, f"the file is damaged or was edited by hand: `shadebench report {Path(folder)}` "
                                  "writes it again")
    try:
        return Answer.read(data)
    except (KeyError, TypeError, IndexError, ValueError) as e:  # a shape the kinds let through
        raise ResultsError(f"{path}: not an answer as shadebench writes it ({type(e).__name__}: {e}); "
                           f"`shadebench report {Path(folder)}` writes it again") from None


def dumps(answer: Answer) -> str:
    """answer.json's text."""
    return json.dumps(schema.clean(answer.as_json()), indent=1) + "\n"
