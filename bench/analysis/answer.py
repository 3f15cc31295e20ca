"""The answer of a run, typed: per picture size each target's result (the pick, its tie set, every comparison with
its ratio, interval, level and verdict), the other mode's cheapest, the seed question per sampling, the regions;
its serialisation (answer.json) and the one reader of it; and every sentence the answer says, made here from it.

bench.analysis.findings works the answer out of a run's results (bench.results.document.Results); this module holds what it
found and says it. answer.json is Answer.as_json(); read_answer() reads it back into an Answer, checked, or works
it out again where the file is absent or was written from other results than the run's own.
"""
from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, replace
from pathlib import Path

from bench.results import schema
from bench.results.vocabulary import sampling_words
from bench.results.schema import (ANY, FLAG, ResultsError, SSIM_OR_NAN, TEXT, Kind, check, count, list_of, number, obj, one_of,
                     text)

__all__ = ["Answer", "Picked", "Versus", "TargetAnswer", "SeedAnswer", "RegionAnswer", "SizeAnswer",
           "ReferenceCheck", "Counts", "read_answer", "sampling_words", "short_of"]

#: The accuracy the answer is about.
ACCURACY = "ssim_highlight_ref"
MODE_WORDS = {"vertex": "per-vertex", "fragment": "per-fragment"}
CAUSE_WORDS = {"shading": "shading (per-vertex interpolates colours)",
               "geometry": "geometry (the level moves the surface)",
               "sampling": "sampling (too few samples a pixel for the highlights)"}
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
    def name(self) -> str:
        """'per-fragment at level 5% with 1 sample a pixel'."""
        return f"{MODE_WORDS[self.mode]} at level {self.lod} with {sampling_words(self.sampling)}"

    @property
    def label(self) -> str:
        """'fragment 5% 1': how a change of pick is named."""
        return f"{self.mode} {self.lod} {self.sampling}"

    @property
    def ms(self) -> str:
        """'12.31 ms [12.20, 12.45]' (median and 95% interval), or 'about 476 ms by probe frames' where placed."""
        if self.placed:
            return f"about {self.frame_ms:.3g} ms by probe frames"
        lo, hi = self.frame_ms_ci
        return f"{self.frame_ms:.2f} ms [{lo:.2f}, {hi:.2f}]"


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

    @property
    def ratio_words(self) -> str:
        lo, hi = self.ratio_ci
        return f"{self.ratio:.3f}x [{lo:.3f}, {hi:.3f}]"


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

    @property
    def tie_set(self) -> tuple:
        """The pick and every configuration tied with it."""
        return (self.configuration, *self.ties) if self.reached else ()

    def as_json(self) -> dict:
        if not self.reached:
            out = {"target": self.target, "reached": False, "bounded_by": self.bounded_by}
            if self.best is not None:
                out["best"] = self.best.as_json()
            return {**out, "sentence": self.sentence}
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
        return {**out, "sentence": self.sentence}

    @classmethod
    def read(cls, d: dict, region: str | None = None) -> "TargetAnswer":
        if not d["reached"]:
            return cls(d["target"], False, d["sentence"], region, bounded_by=d.get("bounded_by"),
                       best=Picked.read(d["best"]) if d.get("best") is not None else None)
        return cls(d["target"], True, d["sentence"], region, Picked.read(d["configuration"]),
                   tuple(Versus.read(v) for v in d["comparisons"]), tuple(Versus.read(v) for v in d["tie_set"][1:]),
                   d["decided"], _num(d["bound"]), Versus.read(d["other_mode"]) if d["other_mode"] else None,
                   d.get("other_mode_note"), d["status"],
                   by_level_rule=tuple(Picked.read(c) for c in d.get("by_level_rule") or ()),
                   slower_by_probe=tuple(Versus.read(v) for v in d.get("slower_by_probe") or ()))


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
        return {**out, "sentence": self.sentence}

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
                   d.get("crossover_recipes"))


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
PICKED = obj({"mode": one_of(MODE_WORDS), "lod": TEXT, "sampling": TEXT, "samples": count(1), "triangles": count(1),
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
              "by_level_rule": list_of(obj(PICKED.fields, PICKED.required)), "slower_by_probe": list_of(VERSUS)},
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
            "crossover_recipes": TEXT}, ("sampling", "level", "matched", "sentence"), test=_seed_ok,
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


# The words ----------------------------------------------------------------------------------------------------
def short_of(value: float, target: float) -> str:
    """An accuracy that does not reach `target`, with the digits that show it: 3 decimals, more where 3 would
    round it up to the target (0.9798 against 0.98 is '0.9798', not '0.980')."""
    if value is None or not math.isfinite(value):
        return "n/a"
    digits = 3
    while digits < 6 and round(value, digits) >= target > value:
        digits += 1
    return f"{value:.{digits}f}"


def capital(words: str) -> str:
    return words[0].upper() + words[1:] if words else words


def where_words(region: str | None) -> str:
    """How a claim on a region starts ('On the headlights, '); '' for the whole picture."""
    if region is None:
        return ""
    return "on all parts, " if region == "all" else f"on the {region}, "


def no_highlights_sentence(t: TargetAnswer) -> str:
    return capital(f"{where_words(t.region)}highlight SSIM {t.target}: there are no highlights to judge.")


def unreached_sentence(t: TargetAnswer, term: float) -> str:
    """A target no configuration reaches: the best, its accuracy, and the cause that bounds it (with that
    term's own value where known)."""
    cause = t.bounded_by or ""
    because = (f", bounded by {CAUSE_WORDS.get(cause, 'an unknown cause')}" if cause else "") + (
        f" (that term alone is {term:.3f})" if math.isfinite(term) else "")
    return capital(f"{where_words(t.region)}no configuration reaches highlight SSIM {t.target}: the best, "
                   f"{t.best.name}, reaches {short_of(t.best.accuracy, t.target)}{because}.")


def target_sentence(t: TargetAnswer) -> str:
    """A reached target: the pick, decided against the others or tied with some, and the other mode's cheapest."""
    c, versus, ties = t.configuration, t.comparisons, t.ties
    slower = len(versus) - len(ties)
    rule = (f"; {len(t.by_level_rule)} more that reach it were placed, not timed: slower by the level rule (a "
            "coarser level of their mode and sampling reaches it)") if t.by_level_rule else ""
    if t.slower_by_probe:
        far = sorted(t.slower_by_probe, key=lambda v: v.ratio)
        named = "; ".join(f"{v.name}: {v.ratio:.3g}x" for v in far[:3]) + (f"; and {len(far) - 3} more"
                                                                             if len(far) > 3 else "")
        rule += (f"; {len(far)} more that reach it were placed, not timed: slower by their probe frames, at least "
                 f"{PROBE_SLOWER:g}x the pick's frame time ({named})")
    if t.status == BY_PROBE:
        words = (f"the cheapest by frame time is {c.name}, about {c.frame_ms:.3g} ms a frame ({c.accuracy:.3f}); "
                 "nothing decided: some configurations that reach it were placed by probe frames, not timed")
    elif not ties:
        timed = " timed" if t.by_level_rule or t.slower_by_probe else ""
        words = (f"cheapest is {c.name}, {c.ms} a frame ({c.accuracy:.3f}); decided: "
                 + (f"the {len(versus)} other configuration(s){timed} that reach it are slower at 95% (Holm)"
                    if versus else f"no other{timed} configuration reaches it")) + rule
    else:
        listed = "; ".join(f"{v.name} {v.ratio_words}" for v in ties[:3])
        more = f" and {len(ties) - 3} more" if len(ties) > 3 else ""
        words = (f"no single cheapest at this precision: {c.name} ({c.ms} a frame, {c.accuracy:.3f}) is "
                 f"{t.status} with {len(ties)} other(s), time ratio to it {listed}{more}"
                 + (f"; the other {slower} are slower at 95% (Holm)" if slower else "") + rule)
    o = t.other_mode
    if o is None:
        words += f"; {t.other_mode_note}." if t.other_mode_note else "."
    else:
        if o.decision == NOT_TIMED:
            words += (f"; the cheapest {MODE_WORDS[o.mode]} is level {o.lod} with {sampling_words(o.sampling)}, "
                      f"about {o.frame_ms:.3g} ms a frame by probe frames, {o.ratio:.3g}x the time: slower by "
                      "probe frames (placed, not timed).")
        else:
            relation = {"slower": "slower", "faster": "faster", "tied": "tied with it"}[o.decision]
            words += (f"; the cheapest {MODE_WORDS[o.mode]} is level {o.lod} with {sampling_words(o.sampling)}, "
                      f"{o.ms}, {o.ratio_words} the time: {relation}.")
    return capital(f"{where_words(t.region)}highlight SSIM {t.target}: " + words)


def status_words(bound: float, ties: int) -> str:
    """A target's status: 'decided', or 'tied within +-x%' (the widest bound of its ties)."""
    if not ties:
        return "decided"
    return f"tied within ±{100 * bound:.1f}%" if math.isfinite(bound) else "tied (not measured)"


def other_mode_note(mode: str) -> str:
    other = "vertex" if mode == "fragment" else "fragment"
    return f"{MODE_WORDS[other]} shading does not reach it in this sweep"


def seed_sentence(q: SeedAnswer) -> str:
    """The lab's question, answered: what per-vertex needs to match per-fragment at the level, and its cost,
    said only as far as decided at 95%."""
    words = f"{where_words(q.region)}with {sampling_words(q.sampling)}"
    if q.fragment is None:
        return capital(f"{words}: no per-fragment highlight accuracy to match at {q.level}.")
    lead = (f"{words}: to match per-fragment's highlight accuracy at level {q.level} "
            f"({q.fragment.accuracy:.3f}, {q.fragment.ms})")
    if not q.matched:
        b = q.best_vertex
        return capital(lead + ", per-vertex is not enough on any level of this sweep" + (
            f" (best {b.accuracy:.3f} at {b.lod})." if b is not None else "."))
    v, times = q.vertex, q.triangles_ratio
    needs = "needs" if times > 1 else "already matches it with"
    lo, hi = (100 * (x - 1) for x in v.ratio_ci)
    if v.decision == NOT_TIMED:
        effect = (f"its cost not decided: about {100 * (v.ratio - 1):+.0f}% of the frame time by probe frames "
                  "(placed, not timed in rounds)")
    elif v.decision == "tied":
        effect = (f"with no difference in time measurable at this precision (±{100 * v.bound:.1f}%: "
                  f"{q.percent:+.1f}% [{lo:+.1f}, {hi:+.1f}])" if math.isfinite(v.bound) else
                  f"with no difference in time measured ({v.note or 'no timing to compare'})")
    else:
        word = "costs {:.1f}% more time a frame" if v.decision == "slower" else "saves {:.1f}% of the frame time"
        effect = (f"which {word.format(abs(q.percent))} [{lo:+.1f}%, {hi:+.1f}%], about "
                  f"{abs(v.difference_ms):.2f} ms (decided at 95%)")
    if q.crossover is not None:
        estimate, low, high = q.crossover
        recipes = (f"; {q.crossover_recipes}: the bracket's ends are made two ways, and the accuracy moves with the "
                   "recipe as well as the triangles") if q.crossover_recipes else ""
        return capital(lead + f", per-vertex needs {estimate:.3g}x [{low:.3g}, {high:.3g}] the triangles (searched "
                              f"between the grid's levels: level {v.lod} matches, {v.accuracy:.3f}, and is the one "
                              f"timed{recipes}), {effect}.")
    return capital(lead + f", per-vertex {needs} {times:.3g} times the triangles (level {v.lod}, "
                          f"{v.accuracy:.3f}), {effect}.")


def reference_sentence(worst: float | None, smallest: float, dense, samples, notes: list) -> str:
    if worst is None:
        return "The reference was not checked against a denser one" + (f" ({notes[0]})." if notes else ".")
    ok = worst < smallest
    return (f"With {dense} samples a pixel instead of {samples}, the reference's highlight SSIM moves by at most "
            f"{worst:.4f} (worst view): " + ("smaller than" if ok else "NOT smaller than")
            + f" the smallest difference the answer draws conclusions from ({smallest:g})"
            + ("." if ok else "; read answers closer than that to a target as undecided."))


def other_mode_words(t: TargetAnswer) -> str:
    """The other mode's cheapest in a table cell: 'per-vertex at 25%, 1: 14.06 ms, 2.041x [...] the time
    (slower)', or why there is none."""
    o = t.other_mode
    if o is None:
        return t.other_mode_note or ""
    if o.decision == NOT_TIMED:
        return (f"{MODE_WORDS[o.mode]} at {o.lod}, {o.sampling}: about {o.frame_ms:.3g} ms by probe frames, "
                f"{o.ratio:.3g}x the time (slower by probe frames, not timed)")
    return (f"{MODE_WORDS[o.mode]} at {o.lod}, {o.sampling}: {o.frame_ms:.2f} ms, {o.ratio_words} the time "
            f"({o.decision})")


def with_sentence(part, sentence: str):
    """The part with its sentence (the builder makes the part, then says it)."""
    return replace(part, sentence=sentence)


def dumps(answer: Answer) -> str:
    """answer.json's text."""
    return json.dumps(schema.clean(answer.as_json()), indent=1) + "\n"
