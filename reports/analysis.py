"""The answers a report gives, computed from the results' typed rows only (reports.rows).

A configuration is (mode, level, sampling) at one picture size; its accuracy is the mean over views of the
highlight SSIM against the reference, its frame time (for display) the mean over views of each view's median
frame with a 95% bootstrap interval of that statistic. For each target the answer is the set of configurations
that reach it and are not decided slower than the cheapest (reports.decisions: time ratios on drift-free
quantities, Holm over each target's comparisons), or the cause that bounds the best one.
"""
from __future__ import annotations

import math
import zlib
from dataclasses import dataclass, fields

import numpy as np
import pandas as pd

from . import decisions
from .rows import CaseRow, case_rows
from .schema import CAUSES, KEY, clean, region_column

__all__ = ["ACCURACY", "TARGETS", "Configuration", "answer", "clean", "configurations", "per_configuration", "table"]

#: Default targets: highlight SSIM against the reference.
TARGETS = (0.90, 0.95, 0.98, 0.99)
#: The accuracy the answer is about.
ACCURACY = "ssim_highlight_ref"
#: Per-vertex matches per-fragment's accuracy when it comes within this much highlight SSIM of it.
MATCH_TOLERANCE = 0.005
CAUSE_WORDS = {"shading": "shading (per-vertex interpolates colours)",
               "geometry": "geometry (the level moves the surface)",
               "sampling": "sampling (too few samples a pixel for the highlights)"}
MODE_WORDS = {"vertex": "per-vertex", "fragment": "per-fragment"}
REGION_SSIMS = ("ssim_highlight_ref", "ssim_highlight_shading")
_BOOTSTRAP, _SEED = 2000, 20041


def table(doc: dict) -> pd.DataFrame:
    """The case rows (reports.rows) as a table of results.csv's columns, without the raw per-frame lists; each
    region's metrics as columns 'ssim_highlight_ref[REGION]' and 'ssim_highlight_shading[REGION]'."""
    def flat(r: CaseRow):
        return {**r.as_columns(), **{region_column(m, name): getattr(metrics, m) for name, metrics in r.regions
                                     for m in REGION_SSIMS}}
    return pd.DataFrame([flat(r) for r in case_rows(doc)])


def region_names(df: pd.DataFrame) -> list[str]:
    """The regions that have columns in the table, in their order."""
    prefix = f"{ACCURACY}["
    return [c[len(prefix):-1] for c in df.columns if c.startswith(prefix)]


def frame_time(samples_per_view: list, key: str) -> tuple[float, float, float]:
    """A configuration's frame time (ms) for display: the mean over views of each view's median frame, and a 95%
    percentile bootstrap of that same statistic (each view's frames resampled; seeded by `key`), widened to hold
    the estimate. (nan, nan, nan) where a view has no samples."""
    views = [np.asarray(s, dtype=np.float64) for s in samples_per_view]
    views = [x[np.isfinite(x)] for x in views]
    if not views or any(x.size == 0 for x in views):
        return math.nan, math.nan, math.nan
    estimate = float(np.mean([np.median(x) for x in views]))
    rng = np.random.default_rng([_SEED, zlib.crc32(key.encode())])
    total = sum(np.median(x[rng.integers(0, x.size, size=(_BOOTSTRAP, x.size))], axis=1) for x in views)
    low, high = np.quantile(total / len(views), [0.025, 0.975])
    return (estimate, *decisions.hull(estimate, float(low), float(high)))


def _mean(values) -> float:
    """The mean of the finite values; NaN where there is none."""
    v = [float(x) for x in values if x is not None and math.isfinite(x)]
    return float(np.mean(v)) if v else math.nan


def _median(values) -> float:
    v = [float(x) for x in values if x is not None and math.isfinite(x)]
    return float(np.median(v)) if v else math.nan


def configuration_name(row: CaseRow) -> str:
    """A configuration's name, from any of its rows: 'fragment 5% 1 640x360' (the name of its decisions.Timed)."""
    return f"{row.mode} {row.lod} {row.sampling} {row.width}x{row.height}"


@dataclass(frozen=True)
class Configuration:
    """One (mode, level, sampling, size) over its views: the level's triangles, the frame time over views with
    its interval (frame_time), the median cost ratio, the accuracy and its three cause terms averaged over the
    views that have highlights, each region's mean highlight SSIM (`regions`: name -> (against the reference,
    against per-fragment)), the cause that bounds it; `timed` its per-round frames over the calibration draw per
    view (decisions.Timed), `cost` its drift-free rank (decisions.geometric_cost)."""

    mode: str
    lod: str
    fraction: float
    sampling: str
    samples: int
    width: int
    height: int
    triangles: int
    views: int
    frame_ms: float
    frame_ms_ci_low: float
    frame_ms_ci_high: float
    cost_ratio: float
    cost: float
    ssim_ref: float
    flip_ref: float
    ssim_highlight_ref: float
    ssim_highlight_shading: float
    ssim_highlight_geometry: float
    ssim_highlight_sampling: float
    regions: tuple
    timed: decisions.Timed
    bounded_by: str

    def term(self, cause: str) -> float:
        return {"shading": self.ssim_highlight_shading, "geometry": self.ssim_highlight_geometry,
                "sampling": self.ssim_highlight_sampling}[cause]

    def region(self, name: str, metric: str = ACCURACY) -> float:
        """A region's mean highlight SSIM: `metric` ssim_highlight_ref or ssim_highlight_shading."""
        ref, shading = dict(self.regions).get(name, (math.nan, math.nan))
        return ref if metric == ACCURACY else shading

    def as_columns(self) -> dict:
        """The configuration as a row of per_configuration's table (regions as 'metric[REGION]' columns)."""
        out = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "regions"}
        out.update({region_column(m, name): self.region(name, m) for name, _ in self.regions for m in REGION_SSIMS})
        return out


def _configuration(rows: list[CaseRow], regions: list[str]) -> Configuration:
    """The configuration of `rows`, its rows at every view."""
    first = rows[0]
    name = configuration_name(first)
    timed = decisions.Timed(name, {r.view: (r.case, list(r.timing.calibration_ratios)) for r in rows})
    ms, low, high = frame_time([r.timing.samples_ms for r in rows], name)
    accuracy = [r.accuracy for r in rows]
    terms = {c: _mean(a.term(c) for a in accuracy) for c in CAUSES}
    finite = {c: t for c, t in terms.items() if np.isfinite(t)}

    def region(name, metric):
        return _mean(getattr(r.regions.get(name), metric, math.nan) for r in rows)
    return Configuration(
        mode=first.mode, lod=first.lod, fraction=float(first.level.fraction), sampling=first.sampling,
        samples=int(first.samples), width=first.width, height=first.height, triangles=int(first.level.triangles),
        views=len({r.view for r in rows}), frame_ms=ms, frame_ms_ci_low=low, frame_ms_ci_high=high,
        cost_ratio=_median(r.timing.cost_ratio for r in rows), cost=decisions.geometric_cost(timed),
        ssim_ref=_mean(a.ssim_ref for a in accuracy), flip_ref=_mean(a.flip_ref for a in accuracy),
        ssim_highlight_ref=_mean(a.ssim_highlight_ref for a in accuracy),
        ssim_highlight_shading=terms["shading"], ssim_highlight_geometry=terms["geometry"],
        ssim_highlight_sampling=terms["sampling"],
        regions=tuple((n, tuple(region(n, m) for m in REGION_SSIMS)) for n in regions), timed=timed,
        bounded_by=min(finite, key=finite.get) if finite else "")


def configurations(doc: dict) -> list[Configuration]:
    """One Configuration per (mode, lod, sampling, size) of the results' typed rows, sorted by size, mode,
    sampling and triangles."""
    rows = case_rows(doc)
    regions = list(dict.fromkeys(name for r in rows for name in r.regions.names))
    groups: dict = {}
    for r in rows:
        groups.setdefault((r.mode, r.lod, r.sampling, r.width, r.height), []).append(r)
    out = [_configuration(g, regions) for g in groups.values()]
    return sorted(out, key=lambda c: (c.width, c.height, c.mode, c.sampling, c.triangles))


def configuration_table(configs: list[Configuration]) -> pd.DataFrame:
    """Configurations as a table (Configuration.as_columns), for display and plots."""
    return pd.DataFrame([c.as_columns() for c in configs])


def per_configuration(doc: dict) -> pd.DataFrame:
    """The table of the results' configurations (configurations(), configuration_table())."""
    return configuration_table(configurations(doc))


@dataclass(frozen=True)
class Measure:
    """The accuracy a target is judged on: the whole picture's highlight SSIM, or a region's."""

    region: str | None = None

    def __call__(self, c: Configuration) -> float:
        return c.ssim_highlight_ref if self.region is None else c.region(self.region)


WHOLE = Measure()


def _config(c: Configuration, measure: Measure = WHOLE) -> dict:
    return {"mode": c.mode, "lod": c.lod, "sampling": c.sampling, "samples": c.samples, "triangles": c.triangles,
            "width": int(c.width), "height": int(c.height), ACCURACY: float(c.ssim_highlight_ref),
            "accuracy": float(measure(c)), "frame_ms": float(c.frame_ms),
            "frame_ms_ci": [float(c.frame_ms_ci_low), float(c.frame_ms_ci_high)], "bounded_by": c.bounded_by,
            "cases": [list(case) for case, _ in c.timed.views.values()]}


def _versus(pick: Configuration, other: Configuration, measure: Measure, verdict: dict) -> dict:
    """`other` as compared with the pick: its configuration, time ratio to the pick with the interval, decision."""
    return {**_config(other, measure), "ratio": verdict["ratio"], "ratio_ci": verdict["ci"],
            "decision": verdict["decision"], "level": verdict["level"], "bound": verdict["bound"],
            "paired_views": verdict["paired_views"], "difference_ms": float(other.frame_ms - pick.frame_ms)}


def _by_cost(configs: list[Configuration]) -> list[Configuration]:
    return sorted(configs, key=lambda c: (not np.isfinite(c.cost), c.cost if np.isfinite(c.cost) else 0.0))


def _family(reach: list[Configuration], alpha: float) -> tuple[Configuration, list]:
    """The pick among configurations that reach a target, and every other's decision against it (Holm over the
    family), as (other, verdict) pairs. The pick is the cheapest by drift-free cost; where a comparison says
    another is cheaper (two modes of one case, compared per round, can disagree with the cross-case rank), that
    one is picked instead."""
    order = _by_cost(reach)
    pick, seen = order[0], set()
    while True:
        seen.add(id(pick))
        others = [c for c in order if c is not pick]
        verdicts = decisions.decide([decisions.compare(pick.timed, c.timed) for c in others], alpha)
        pairs = list(zip(others, verdicts))
        cheaper = [(c, v) for c, v in pairs if v["ratio"] < 1]
        if not cheaper:
            return pick, pairs
        nxt = min(cheaper, key=lambda cv: cv[1]["ratio"])[0]
        if id(nxt) in seen:
            return pick, pairs
        pick = nxt


def _ratio_words(v: dict) -> str:
    lo, hi = v["ratio_ci"]
    return f"{v['ratio']:.3f}x [{lo:.3f}, {hi:.3f}]"


def _bound(verdicts) -> float:
    bounds = [v["bound"] for v in verdicts if v["decision"] == "tied" and np.isfinite(v["bound"])]
    return float(max(bounds)) if bounds else math.nan


def sampling_words(name: str) -> str:
    """'1' -> '1 sample a pixel', 'msaa4' -> '4x MSAA', 'ssaa4' -> '2x2 SSAA' (names as shading.sampling makes)."""
    if name.startswith("msaa"):
        return f"{name[4:]}x MSAA"
    if name.startswith("ssaa"):
        k = math.isqrt(int(name[4:]))
        return f"{k}x{k} SSAA"
    return f"{name} sample a pixel"


def _name(c: dict) -> str:
    return f"{MODE_WORDS[c['mode']]} at level {c['lod']} with {sampling_words(c['sampling'])}"


def _ms(c: dict) -> str:
    lo, hi = c["frame_ms_ci"]
    return f"{c['frame_ms']:.2f} ms [{lo:.2f}, {hi:.2f}]"


def _target(configs: list[Configuration], target: float, measure: Measure = WHOLE, where: str = "", *,
            alpha: float = decisions.ALPHA) -> dict:
    """The cheapest configuration whose accuracy (`measure`) reaches `target`, and the cheapest of the other
    mode; or the best one and (for the whole picture) the cause that bounds it. `where` starts the sentence ('On
    the headlights, ')."""
    judged = [c for c in configs if np.isfinite(measure(c))]
    if not judged:
        return {"target": target, "reached": False, "bounded_by": None,
                "sentence": _capital(f"{where}highlight SSIM {target}: there are no highlights to judge.")}
    reach = sorted((c for c in judged if measure(c) >= target), key=lambda c: c.frame_ms)
    if not reach:
        best = max(judged, key=measure)
        c = _config(best, measure)
        cause = c["bounded_by"] if measure is WHOLE else ""
        term = best.term(cause) if cause else math.nan
        because = (f", bounded by {CAUSE_WORDS.get(cause, 'an unknown cause')}" if cause else "") + (
            f" (that term alone is {term:.3f})" if np.isfinite(term) else "")
        return {"target": target, "reached": False, "bounded_by": cause or None, "best": c,
                "sentence": _capital(f"{where}no configuration reaches highlight SSIM {target}: the best, "
                                     f"{_name(c)}, reaches {short_of(c['accuracy'], target)}{because}.")}
    pick, verdicts = _family(reach, alpha)
    c = _config(pick, measure)
    versus = [_versus(pick, other, measure, v) for other, v in verdicts]
    ties = [v for v in versus if v["decision"] != "slower"]
    bound = _bound(ties)
    out = {"target": target, "reached": True, "configuration": c, "comparisons": versus,
           "tie_set": [c] + ties, "decided": not ties, "bound": bound, "other_mode": None,
           "status": "decided" if not ties else f"tied within ±{100 * bound:.1f}%" if np.isfinite(bound)
           else "tied (not measured)"}
    other = [v for v in versus if v["mode"] != c["mode"]]
    if other:
        out["other_mode"] = min(other, key=lambda v: v["ratio"] if np.isfinite(v["ratio"]) else math.inf)
    else:
        out["other_mode_note"] = f"{MODE_WORDS['vertex' if c['mode'] == 'fragment' else 'fragment']} shading " \
                                 "does not reach it in this sweep"
    out["sentence"] = _capital(f"{where}highlight SSIM {target}: " + _target_words(out))
    return out


def _target_words(t: dict) -> str:
    """The sentence of a reached target: the pick, decided against the others or tied with some, and the
    other mode's cheapest."""
    c, versus, ties = t["configuration"], t["comparisons"], t["tie_set"][1:]
    slower = len(versus) - len(ties)
    if not ties:
        words = (f"cheapest is {_name(c)}, {_ms(c)} a frame ({c['accuracy']:.3f}); decided: "
                 + (f"the {len(versus)} other configuration(s) that reach it are slower at 95% (Holm)"
                    if versus else "no other configuration reaches it"))
    else:
        listed = "; ".join(f"{_name(v)} {_ratio_words(v)}" for v in ties[:3])
        more = f" and {len(ties) - 3} more" if len(ties) > 3 else ""
        words = (f"no single cheapest at this precision: {_name(c)} ({_ms(c)} a frame, {c['accuracy']:.3f}) is "
                 f"{t['status']} with {len(ties)} other(s), time ratio to it {listed}{more}"
                 + (f"; the other {slower} are slower at 95% (Holm)" if slower else ""))
    o = t["other_mode"]
    if o is None:
        return words + f"; {t['other_mode_note']}."
    relation = {"slower": "slower", "faster": "faster", "tied": "tied with it"}[o["decision"]]
    return words + (f"; the cheapest {MODE_WORDS[o['mode']]} is level {o['lod']} with "
                    f"{sampling_words(o['sampling'])}, {_ms(o)}, {_ratio_words(o)} the time: {relation}.")


def _match_level(configs: list[Configuration]) -> str | None:
    """The level the seed's question starts from: the original, or the level nearest it."""
    levels = list({c.lod: c.fraction for c in configs}.items())
    if not levels:
        return None
    return levels[int(np.argmin([abs(math.log(fraction)) for _, fraction in levels]))][0]


def _seed_question(configs: list[Configuration], sampling: str, measure: Measure = WHOLE, where: str = "", *,
                   alpha: float = decisions.ALPHA) -> dict:
    """To match per-fragment's highlight accuracy (`measure`) at level L, how many triangles per-vertex needs,
    and what that costs a frame."""
    at = [c for c in configs if c.sampling == sampling]
    level = _match_level(at)
    frag = [c for c in at if c.mode == "fragment" and c.lod == level]
    words = f"{where}with {sampling_words(sampling)}"
    if not frag or not np.isfinite(measure(frag[0])):
        return {"sampling": sampling, "level": level, "matched": False,
                "sentence": _capital(f"{words}: no per-fragment highlight accuracy to match at {level}.")}
    f = frag[0]
    goal = float(measure(f))
    vertex = [c for c in at if c.mode == "vertex" and np.isfinite(measure(c))]
    match = _by_cost([c for c in vertex if measure(c) >= goal - MATCH_TOLERANCE])
    out = {"sampling": sampling, "level": level, "fragment": _config(f, measure), "matched": bool(match)}
    lead = (f"{words}: to match per-fragment's highlight accuracy at level {level} "
            f"({goal:.3f}, {_ms(_config(f, measure))})")
    if not match:
        b = max(vertex, key=measure) if vertex else None
        out["best_vertex"] = None if b is None else _config(b, measure)
        out["sentence"] = _capital(lead + ", per-vertex is not enough on any level of this sweep" + (
            f" (best {measure(b):.3f} at {b.lod})." if b is not None else "."))
        return out
    v = match[0]
    verdict = decisions.decide([decisions.compare(f.timed, v.timed)], alpha)[0]
    vc = _versus(f, v, measure, verdict)
    times = v.triangles / f.triangles
    out.update(vertex=vc, triangles_ratio=float(times), decision=verdict["decision"],
               percent=float(100 * (verdict["ratio"] - 1)))
    needs = "needs" if times > 1 else "already matches it with"
    lo, hi = (100 * (x - 1) for x in verdict["ci"])
    if verdict["decision"] == "tied":
        effect = (f"with no difference in time measurable at this precision (±{100 * verdict['bound']:.1f}%: "
                  f"{out['percent']:+.1f}% [{lo:+.1f}, {hi:+.1f}])" if np.isfinite(verdict["bound"]) else
                  "with no difference in time measured (no timing to compare)")
    else:
        word = "costs {:.1f}% more time a frame" if verdict["decision"] == "slower" else \
            "saves {:.1f}% of the frame time"
        effect = (f"which {word.format(abs(out['percent']))} [{lo:+.1f}%, {hi:+.1f}%], about "
                  f"{abs(vc['difference_ms']):.2f} ms (decided at 95%)")
    out["sentence"] = _capital(lead + f", per-vertex {needs} {times:.3g} times the triangles (level {v.lod}, "
                               f"{measure(v):.3f}), {effect}.")
    return out


def short_of(value: float, target: float) -> str:
    """An accuracy that does not reach `target`, with the digits that show it: 3 decimals, more where 3 would
    round it up to the target (0.9798 against 0.98 is '0.9798', not '0.980')."""
    if not math.isfinite(value):
        return "n/a"
    digits = 3
    while digits < 6 and round(value, digits) >= target > value:
        digits += 1
    return f"{value:.{digits}f}"


def _capital(text: str) -> str:
    return text[0].upper() + text[1:] if text else text


def _regions(configs: list[Configuration], targets, region_list, alpha: float) -> list[dict]:
    """Per region: the cheapest configuration reaching each target on the region's highlights, and the seed's
    question there per sampling (the lab's remark about the headlights, measured)."""
    out = []
    for region in region_list:
        measure = Measure(region)
        where = "on all parts, " if region == "all" else f"on the {region}, "
        out.append({"region": region, "targets": [_target(configs, t, measure, where, alpha=alpha) for t in targets],
                    "per_sampling": [_seed_question(configs, s, measure, where, alpha=alpha)
                                     for s in dict.fromkeys(c.sampling for c in configs)]})
    return out


def reference_check(doc: dict, targets) -> dict:
    """How far the reference is from a denser one (worst view, 1 - highlight SSIM), against the smallest
    difference the answer draws conclusions from (the match tolerance, or the closest two targets)."""
    gaps = np.diff(sorted(targets))
    smallest = float(min([MATCH_TOLERANCE, *gaps[gaps > 0]]))
    errors = [1 - r["check_ssim_highlight"] for r in doc.get("references") or []
              if r.get("check_ssim_highlight") is not None and np.isfinite(r["check_ssim_highlight"])]
    if not errors:
        notes = [r.get("check_note") for r in doc.get("references") or [] if r.get("check_note")]
        return {"worst": None, "smallest_difference": smallest, "ok": None,
                "sentence": "The reference was not checked against a denser one" + (f" ({notes[0]})." if notes
                                                                                      else ".")}
    worst = float(max(errors))
    dense = doc.get("reference", {}).get("checked_against")
    ok = worst < smallest
    return {"worst": worst, "smallest_difference": smallest, "ok": ok,
            "sentence": f"With {dense} samples a pixel instead of {doc.get('reference', {}).get('samples_per_pixel')}, "
                        f"the reference's highlight SSIM moves by at most {worst:.4f} (worst view): "
                        + ("smaller than" if ok else "NOT smaller than")
                        + f" the smallest difference the answer draws conclusions from ({smallest:g})"
                        + ("." if ok else "; read answers closer than that to a target as undecided.")}


def answer(doc: dict, targets=None) -> dict:
    """The answer of a run, per picture size: every target's cheapest configuration (or bounding cause), and
    the seed's question per sampling. JSON-able once passed through clean(). Its timing claims are decided at
    the level decisions.look_alpha gives the number of times the run's racing looked at them (doc "decisions"
    "looks"; 0 for the first pass)."""
    targets = list(targets or doc.get("targets") or TARGETS)
    looks = int((doc.get("decisions") or {}).get("looks") or 0)
    alpha = decisions.look_alpha(looks)
    out = {"metric": ACCURACY, "targets": targets, "reference": doc.get("reference"), "looks": looks,
           "alpha": alpha,
           "match_tolerance": MATCH_TOLERANCE, "reference_check": reference_check(doc, targets), "sizes": [],
           "sentences": []}
    configs = configurations(doc)
    regions = [name for name, _ in configs[0].regions] if configs else []
    out["regions"] = {name: (doc.get("regions") or {}).get(name, {}).get("part_names", []) for name in regions}
    if not configs:
        out["note"] = "no finished case: nothing to answer"
        return out
    if not any(np.isfinite(c.ssim_highlight_ref) for c in configs):
        notes = list(dict.fromkeys(n for r in case_rows(doc) if (n := r.accuracy.highlight_note)))
        out["note"] = "no highlights to judge" + (f": {notes[0]}" if notes else "")
        out["sentences"].append(out["note"][0].upper() + out["note"][1:] + ".")
    sizes: dict = {}
    for c in configs:
        sizes.setdefault((c.width, c.height), []).append(c)
    for (w, h), at in sizes.items():
        size = {"width": int(w), "height": int(h), "targets": [_target(at, t, alpha=alpha) for t in targets],
                "per_sampling": [_seed_question(at, s, alpha=alpha) for s in dict.fromkeys(c.sampling for c in at)],
                "regions": _regions(at, targets, regions, alpha)}
        out["sizes"].append(size)
        prefix = f"{w}x{h}: " if len(sizes) > 1 else ""
        if "note" not in out:
            out["sentences"] += [prefix + t["sentence"] for t in size["targets"]]
            out["sentences"] += [prefix + s["sentence"] for s in size["per_sampling"]]
            out["region_sentences"] = out.get("region_sentences", []) + [
                prefix + s["sentence"] for r in size["regions"] for s in r["per_sampling"]]
    out["decisions"] = decision_summary(out)
    return out


def _claims(answer_doc: dict):
    """Every claim of an answer that rests on timing: (kind, the claim's dict), over sizes, targets, the seed
    question and the regions."""
    for size in answer_doc.get("sizes", []):
        groups = [(size["targets"], size["per_sampling"])] + [(r["targets"], r["per_sampling"])
                                                              for r in size.get("regions", [])]
        for targets, per_sampling in groups:
            yield from (("target", t) for t in targets if t.get("reached"))
            yield from (("question", q) for q in per_sampling if q.get("decision"))


def decision_summary(answer_doc: dict) -> dict:
    """How many of the answer's timing claims are decided and how many tied, and the cases an open one rests
    on (the sweep's racing gives those more rounds): {"decided", "tied", "open_cases": [case key lists]}."""
    decided = tied = 0
    cases: dict = {}
    for kind, claim in _claims(answer_doc):
        if kind == "target":
            for v in claim["comparisons"]:
                open_ = v["decision"] == "tied"
                decided, tied = decided + (not open_), tied + open_
                if open_:
                    cases.update(dict.fromkeys(map(tuple, v["cases"] + claim["configuration"]["cases"])))
        else:
            open_ = claim["decision"] == "tied"
            decided, tied = decided + (not open_), tied + open_
            if open_:
                cases.update(dict.fromkeys(map(tuple, claim["vertex"]["cases"] + claim["fragment"]["cases"])))
    return {"decided": decided, "tied": tied, "open_cases": [list(c) for c in cases]}


def missing_cases(doc: dict) -> list[str]:
    """The planned cases that have no row, one line each."""
    done = {r.key for r in case_rows(doc)}
    out = []
    for key in sorted({tuple(p) for p in doc.get("planned", [])} - done):
        c = dict(zip(KEY, key))
        out.append(f"{c['lod']} {c['sampling']} {c['mode']} view {c['view']} {c['width']}x{c['height']}")
    return out


def decimation_behaviour(configs: list[Configuration]) -> str:
    """How the shading term (per-vertex against per-fragment) moves across levels, at the first sampling."""
    if not configs:
        return ""
    first = configs[0].sampling
    v = sorted((c for c in configs if c.mode == "vertex" and c.sampling == first), key=lambda c: c.triangles)
    parts = [f"{c.lod} {c.ssim_highlight_shading:.3f}" if np.isfinite(c.ssim_highlight_shading) else f"{c.lod} n/a"
             for c in v]
    return (f"Highlight SSIM of per-vertex against per-fragment (the shading term) with {sampling_words(first)}, "
            "coarse to fine: " + ", ".join(parts) + ". Above the original (midpoint subdivision) the geometry stays the "
            "same and only the sampling of the lighting grows, so per-vertex converges to per-fragment.")


def timing_summary(doc: dict) -> dict:
    """How the run's timing went: the precision asked for (`precision_asked`), the cases (fragment rows carry each case's cost
    ratio) that did not reach it, the cases whose speed changed part way through (`steps`: their timing_note),
    and where the wall time went (results.json wall_seconds). `short` and `steps` are typed rows (reports.rows)."""
    cases = [r for r in case_rows(doc) if r.mode == "fragment"]
    target = next((r.timing.precision_target for r in cases if np.isfinite(r.timing.precision_target)), None)
    short = [r for r in cases if target is not None and not r.timing.precision <= target]
    wall = doc.get("wall_seconds") or {}
    ratio = wall["total"] / wall["timed_frames"] if wall.get("timed_frames") else math.nan
    steps = [r for r in cases if r.timing.timing_note]
    return {"precision_asked": target, "cases": len(cases), "short": short, "steps": steps, "wall": wall,
            "wall_ratio": ratio}
