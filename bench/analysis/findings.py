"""The answers a report gives, computed from the results' typed rows only (bench.results.rows).

A configuration is (mode, level, sampling) at one picture size; its accuracy is the mean over views of the
highlight SSIM against the reference, its frame time (for display) the mean over views of each view's median
frame with a 95% bootstrap interval of that statistic. For each target the answer is the set of configurations
that reach it and are not decided slower than the cheapest (bench.analysis.decisions: time ratios on drift-free
quantities, Holm over each target's comparisons), or the cause that bounds the best one.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from typing import TYPE_CHECKING

import numpy as np


from . import decisions
from .answer import (ACCURACY, BY_PROBE, NOT_TIMED, PROBE_SLOWER, Answer, Counts, Picked, ReferenceCheck,
                     RegionAnswer, SeedAnswer, SizeAnswer, TargetAnswer, Versus)
from bench.results.document import Results
from bench.results.rows import CaseRow
from bench.results.schema import CAUSES, KEY, region_column

if TYPE_CHECKING:  # pandas is imported where a table is made: the parser imports this module for TARGETS
    import pandas as pd

__all__ = ["ACCURACY", "TARGETS", "Configuration", "answer", "configurations", "per_configuration", "table"]

#: Default targets: highlight SSIM against the reference.
TARGETS = (0.90, 0.95, 0.98, 0.99)
#: Per-vertex matches per-fragment's accuracy when it comes within this much highlight SSIM of it.
MATCH_TOLERANCE = 0.005
REGION_SSIMS = ("ssim_highlight_ref", "ssim_highlight_shading")


def table(results: Results) -> pd.DataFrame:
    """The case rows (bench.results.rows) as a table of results.csv's columns, without the raw per-frame lists; each
    region's metrics as columns 'ssim_highlight_ref[REGION]' and 'ssim_highlight_shading[REGION]'."""
    def flat(r: CaseRow):
        return {**r.as_columns(), **{region_column(m, name): getattr(metrics, m) for name, metrics in r.regions
                                     for m in REGION_SSIMS}}
    import pandas as pd
    return pd.DataFrame([flat(r) for r in results.rows])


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
    rng = decisions.generator(key)
    total = sum(decisions.resampled_medians(x, rng) for x in views)
    return (estimate, *decisions.percentile_interval(estimate, total / len(views)))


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
    #: Placed, not timed in rounds: its frame time is a probe of a few untimed frames (bench.analysis.dependence), and
    #: no claim is decided on it.
    placed: bool = False
    #: Its own frame time as measured (the mean over views of each view's median, at the moments its frames were
    #: drawn), where `frame_ms` is on the size's one scale (on_one_scale); nan until put on it.
    measured_ms: float = math.nan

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
    timed = decisions.Timed(name, {r.view: (r.case, list(r.timing.calibration_ratios), r.timing.round_keys)
                                   for r in rows}, float(first.level.triangles))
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
        bounded_by=min(finite, key=finite.get) if finite else "",
        placed=any(r.timing.placed for r in rows))


def configurations(results: Results) -> list[Configuration]:
    """One Configuration per (mode, lod, sampling, size) of the results' typed rows, sorted by size, mode,
    sampling and triangles."""
    rows = results.rows
    regions = list(dict.fromkeys(name for r in rows for name in r.regions.names))
    groups: dict = {}
    for r in rows:
        groups.setdefault((r.mode, r.lod, r.sampling, r.width, r.height), []).append(r)
    out = [_configuration(g, regions) for g in groups.values()]
    return sorted(out, key=lambda c: (c.width, c.height, c.mode, c.sampling, c.triangles))


def configuration_table(configs: list[Configuration]) -> pd.DataFrame:
    """Configurations as a table (Configuration.as_columns), for display and plots."""
    import pandas as pd
    return pd.DataFrame([c.as_columns() for c in configs])


def per_configuration(results: Results) -> pd.DataFrame:
    """The table of the results' configurations on each size's one scale (shown_configurations(),
    configuration_table())."""
    return configuration_table(shown_configurations(results))


# One time scale ----------------------------------------------------------------------------------------------
def ratio_to(anchor: Configuration, c: Configuration) -> float:
    """c's frame time over the anchor's, as the decisions estimate it (decisions.compare: per round where they
    share their rounds, else through the calibration draw); the probe frames' ratio where either is placed, or
    where they share no view with enough rounds."""
    if c is anchor:
        return 1.0
    ratio = math.nan
    if not (anchor.placed or c.placed):
        ratio = decisions.compare(anchor.timed, c.timed, draws=1)["ratio"]
    if not math.isfinite(ratio) and anchor.frame_ms > 0:
        ratio = c.frame_ms / anchor.frame_ms
    return ratio


def on_one_scale(configs: list[Configuration], anchor: Configuration | None) -> list[Configuration]:
    """The configurations of one size with their frame times on one scale: the anchor's measured frame time times
    each one's ratio to it (ratio_to), each interval moved with its estimate, the measured time kept as
    `measured_ms`. Two shown times then have the ratio the run measured (docs/METHOD.md, One time scale)."""
    out = []
    for c in configs:
        k = 1.0
        if anchor is not None and c.frame_ms > 0:
            k = anchor.frame_ms * ratio_to(anchor, c) / c.frame_ms
        out.append(replace(c, frame_ms=c.frame_ms * k, frame_ms_ci_low=c.frame_ms_ci_low * k,
                           frame_ms_ci_high=c.frame_ms_ci_high * k, measured_ms=c.frame_ms))
    return out


def anchor_of(configs: list[Configuration], targets, alpha: float = decisions.ALPHA) -> Configuration | None:
    """The configuration whose measured frame time sets its size's scale: the pick of the lowest target a timed
    configuration reaches, else the cheapest timed configuration by drift-free cost; None where none was timed."""
    timed = [c for c in configs if not c.placed and np.isfinite(c.cost)]
    for target in sorted(targets):
        reach = [c for c in timed if np.isfinite(c.ssim_highlight_ref) and c.ssim_highlight_ref >= target]
        if reach:
            return _family(reach, alpha)[0]
    return _by_cost(timed)[0] if timed else None


def by_size(configs: list[Configuration]) -> dict:
    """(width, height) -> that size's configurations, in their order."""
    sizes: dict = {}
    for c in configs:
        sizes.setdefault((c.width, c.height), []).append(c)
    return sizes


def shown_configurations(results: Results, targets=None, looks: int | None = None) -> list[Configuration]:
    """configurations() with each size's frame times on its one scale (on_one_scale, anchor_of), as every page
    shows them."""
    targets = tuple(targets or results.targets or TARGETS)
    alpha = decisions.look_alpha(results.looks if looks is None else looks)
    return [c for at in by_size(configurations(results)).values() for c in on_one_scale(at, anchor_of(at, targets,
                                                                                                       alpha))]


@dataclass(frozen=True)
class Measure:
    """The accuracy a target is judged on: the whole picture's highlight SSIM, or a region's."""

    region: str | None = None

    def __call__(self, c: Configuration) -> float:
        return c.ssim_highlight_ref if self.region is None else c.region(self.region)


WHOLE = Measure()


def _picked(c: Configuration, measure: Measure = WHOLE) -> Picked:
    return Picked(c.mode, c.lod, c.sampling, c.samples, c.triangles, int(c.width), int(c.height),
                  float(c.ssim_highlight_ref), float(measure(c)), float(c.frame_ms),
                  (float(c.frame_ms_ci_low), float(c.frame_ms_ci_high)), c.bounded_by,
                  tuple(tuple(entry[0]) for entry in c.timed.views.values()), bool(c.placed))


def _versus(pick: Configuration, other: Configuration, measure: Measure, verdict: dict) -> Versus:
    """`other` as compared with the pick: its configuration, time ratio to the pick with the interval, decision;
    its frame time shown as the pick's times that ratio (one scale: the shown times have the shown ratio), its
    interval the pick's times the ratio's, and the difference the two shown times' (with its sign)."""
    ratio, (lo, hi) = verdict["ratio"], verdict["ci"]
    shown = replace(_picked(other, measure), frame_ms=float(pick.frame_ms * ratio),
                    frame_ms_ci=(float(pick.frame_ms * lo), float(pick.frame_ms * hi)))
    return Versus(shown, verdict["ratio"], tuple(verdict["ci"]), verdict["decision"],
                  verdict["level"], verdict["bound"], verdict["paired_views"],
                  float(pick.frame_ms * (verdict["ratio"] - 1)), verdict.get("note"))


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


def _bound(ties) -> float:
    bounds = [v.bound for v in ties if v.decision == "tied" and np.isfinite(v.bound)]
    return float(max(bounds)) if bounds else math.nan


def _target(configs: list[Configuration], target: float, measure: Measure = WHOLE, *,
            alpha: float = decisions.ALPHA) -> TargetAnswer:
    """The cheapest configuration whose accuracy (`measure`) reaches `target`, and the cheapest of the other
    mode; or the best one and (for the whole picture) the cause that bounds it."""
    judged = [c for c in configs if np.isfinite(measure(c))]
    if not judged:
        t = TargetAnswer(target, False, region=measure.region)
        return t
    reached = sorted((c for c in judged if measure(c) >= target), key=lambda c: c.frame_ms)
    reach = [c for c in reached if not c.placed]
    by_rule = [c for c in reached if c.placed and any(t.mode == c.mode and t.sampling == c.sampling and
                                                      t.triangles < c.triangles for t in reach)]
    pick, verdicts = _family(reach, alpha) if reach else (None, [])
    rest = [c for c in reached if c.placed and not any(c is r for r in by_rule)]
    far = [c for c in rest if pick is not None and c.frame_ms >= PROBE_SLOWER * pick.frame_ms]
    if len(far) < len(rest):
        # A placed configuration that no timed one beats by the level rule or by far (a region's, answered from
        # what the whole picture timed): the cheapest by frame time, probes included, and nothing decided.
        c = _picked(reached[0], measure)
        t = TargetAnswer(target, True, region=measure.region, configuration=c, decided=False, status=BY_PROBE)
        return t
    if not reach:
        best = max(judged, key=measure)
        cause = best.bounded_by if measure is WHOLE else ""
        t = TargetAnswer(target, False, region=measure.region, bounded_by=cause or None, best=_picked(best, measure))
        return t
    c = _picked(pick, measure)
    versus = tuple(_versus(pick, other, measure, v) for other, v in verdicts)
    ties = tuple(v for v in versus if v.decision != "slower")
    bound = _bound(ties)
    by_probe = tuple(_versus(pick, f, measure, _by_probe(pick, f)) for f in far)
    # The other mode's cheapest, timed or placed far (by its probe frames: NOT_TIMED says so).
    other = [v for v in versus + by_probe if v.mode != c.mode]
    t = TargetAnswer(target, True, region=measure.region, configuration=c, comparisons=versus, ties=ties,
                     decided=not ties, bound=bound, status="tied" if ties else "decided",
                     other_mode=min(other, key=lambda v: v.ratio if np.isfinite(v.ratio) else math.inf)
                     if other else None, 
                     by_level_rule=tuple(_picked(c, measure) for c in by_rule),
                     slower_by_probe=by_probe)
    return t


def match_level(configs: list[Configuration]) -> str | None:
    """The level the seed's question starts from: the original, or the level nearest it."""
    levels = list({c.lod: c.fraction for c in configs}.items())
    if not levels:
        return None
    return levels[int(np.argmin([abs(math.log(fraction)) for _, fraction in levels]))][0]


def _seed_question(configs: list[Configuration], sampling: str, measure: Measure = WHOLE, *,
                   alpha: float = decisions.ALPHA, searched=None, methods=None) -> SeedAnswer:
    """To match per-fragment's highlight accuracy (`measure`) at level L, how many triangles per-vertex needs,
    and what that costs a frame. `searched`: the crossover search of this size and sampling (a results.json
    SearchRecord), whose bracket the crossover is, or None where none was made."""
    at = [c for c in configs if c.sampling == sampling]
    level = match_level(at)
    frag = [c for c in at if c.mode == "fragment" and c.lod == level]
    if not frag or not np.isfinite(measure(frag[0])):
        q = SeedAnswer(sampling, level, False, region=measure.region)
        return q
    f = frag[0]
    goal = float(measure(f))
    vertex = [c for c in at if c.mode == "vertex" and np.isfinite(measure(c))]
    match = _by_cost([c for c in vertex if measure(c) >= goal - MATCH_TOLERANCE])
    if not match:
        b = max(vertex, key=measure) if vertex else None
        q = SeedAnswer(sampling, level, False, region=measure.region, fragment=_picked(f, measure),
                       best_vertex=None if b is None else _picked(b, measure))
        return q
    v = match[0]
    found = searched.bracket if searched is not None and len(searched.bracket) == 2 else None
    if found is not None and measure is WHOLE:  # the search's bracket: its matching level is the one timed
        v = next((c for c in match if c.lod == found[1]), v)
    crossover = _crossover(vertex, v, f, goal - MATCH_TOLERANCE, measure, found) if searched else None
    verdict = _by_probe(f, v) if f.placed or v.placed else \
        decisions.decide([decisions.compare(f.timed, v.timed)], alpha)[0]
    q = SeedAnswer(sampling, level, True, region=measure.region, fragment=_picked(f, measure),
                   vertex=_versus(f, v, measure, verdict), triangles_ratio=float(v.triangles / f.triangles),
                   decision=verdict["decision"], percent=float(100 * (verdict["ratio"] - 1)),
                   crossover=crossover[:3] if crossover else None,
                   crossover_recipes=_recipes(crossover[3], v.lod, methods or {}) if crossover else None)
    return q


def _recipes(low: str, high: str, methods: dict) -> str | None:
    """Where a searched crossover's bracket ends at levels made two ways (the original, or a power of 4 made by
    subdivision, against a level decimated from the next power: results.json `ladder` methods), the two ways in
    words; the accuracy then changes with the recipe as well as with the triangles. None where they agree."""
    a, b = methods.get(low), methods.get(high)
    if not a or not b or a.split(", then")[0] == b.split(", then")[0]:
        return None
    return f"{high} is {_recipe_words(b)}, and {low} is {_recipe_words(a)}"


def _recipe_words(method: str) -> str:
    """A level's method (results.json `ladder`) as words: 'the original mesh', 'midpoint subdivision',
    'decimated by meshoptimizer', 'midpoint x4, then decimated to x2.7'."""
    if method == "original":
        return "the original mesh"
    if method in ("midpoint", "loop"):
        return f"{method} subdivision"
    return method if ", then" in method else f"decimated by {method}"


def _by_probe(a: Configuration, b: Configuration) -> dict:
    """b against a where either was placed (its frame time a probe, not rounds: a region's seed question answered
    from what the whole picture timed): the ratio of their frame times, no interval, not decided."""
    return {"ratio": b.frame_ms / a.frame_ms if a.frame_ms > 0 else math.nan, "ci": [math.nan, math.nan],
            "level": math.nan, "decision": NOT_TIMED, "bound": math.nan, "paired_views": 0,
            "note": "placed: a frame time of probe frames, not timed in rounds"}


def _crossover(vertex: list, match: Configuration, fragment: Configuration, goal: float,
               measure: Measure, found: tuple | None = None) -> tuple | None:
    """Where per-vertex's accuracy crosses the goal, in times the triangles of `fragment`'s level: (estimate, low,
    high, the low level's label), `high` the match's, `low` the finest per-vertex level below it that does not
    match, the estimate interpolated between them on log(triangles); None where no level below the match was
    drawn."""
    below = [c for c in vertex if c.triangles < match.triangles and measure(c) < goal]
    if not below:
        return None
    low = max(below, key=lambda c: c.triangles)
    if found is not None and match.lod == found[1]:  # the search's bracket, where its lower level was drawn
        low = next((c for c in below if c.lod == found[0]), low)
    a, b = measure(low), measure(match)
    share = (goal - a) / (b - a) if b > a else 1.0
    estimate = math.exp(math.log(low.triangles) + min(max(share, 0.0), 1.0) *
                        (math.log(match.triangles) - math.log(low.triangles)))
    return (*(float(t / fragment.triangles) for t in (estimate, low.triangles, match.triangles)), low.lod)


def _regions(configs: list[Configuration], targets, region_list, alpha: float) -> tuple:
    """Per region: the cheapest configuration reaching each target on the region's highlights, and the seed's
    question there per sampling (the lab's remark about the headlights, measured)."""
    samplings = list(dict.fromkeys(c.sampling for c in configs))
    return tuple(RegionAnswer(region, tuple(_target(configs, t, Measure(region), alpha=alpha) for t in targets),
                              tuple(_seed_question(configs, s, Measure(region), alpha=alpha) for s in samplings))
                 for region in region_list)


def reference_check(results: Results, targets) -> ReferenceCheck:
    """How far the reference is from a denser one (worst view, 1 - highlight SSIM), against the smallest
    difference the answer draws conclusions from (the match tolerance, or the closest two targets)."""
    gaps = np.diff(sorted(targets))
    smallest = float(min([MATCH_TOLERANCE, *gaps[gaps > 0]]))
    errors = [1 - r.check_ssim_highlight for r in results.references
              if r.check_ssim_highlight is not None and np.isfinite(r.check_ssim_highlight)]
    if not errors:
        return ReferenceCheck(None, smallest, None, "")
    worst = float(max(errors))
    return ReferenceCheck(worst, smallest, worst < smallest, "")


def answer(results: Results, targets=None, *, looks: int | None = None, configs: list | None = None) -> Answer:
    """The answer of a run, per picture size: every target's cheapest configuration (or bounding cause), and
    the seed's question per sampling. Its timing claims are decided at the level decisions.look_alpha gives the
    number of times the run's racing looked at them (`looks`; default the run's record of them, 0 for the
    first pass). `configs`: the results' configurations(), where the caller has them already."""
    targets = tuple(targets or results.targets or TARGETS)
    looks = results.looks if looks is None else looks
    alpha = decisions.look_alpha(looks)
    configs = configurations(results) if configs is None else configs
    regions = [name for name, _ in configs[0].regions] if configs else []
    base = dict(metric=ACCURACY, targets=targets,
                reference=results.reference.as_json() if results.reference is not None else None, looks=looks,
                alpha=alpha, match_tolerance=MATCH_TOLERANCE, reference_check=reference_check(results, targets),
                regions=tuple((name, tuple(r.part_names) if (r := results.region(name)) is not None else ())
                              for name in regions))
    if not configs:
        return Answer(**base, note="no finished case: nothing to answer")
    note = None
    if not any(np.isfinite(c.ssim_highlight_ref) for c in configs):
        notes = list(dict.fromkeys(n for r in results.rows if (n := r.accuracy.highlight_note)))
        note = "no highlights to judge" + (f": {notes[0]}" if notes else "")
    sizes = {size: on_one_scale(at, anchor_of(at, targets, alpha)) for size, at in by_size(configs).items()}
    out = []
    methods = {lv.lod: lv.method for lv in results.ladder if lv.method}
    for (w, h), at in sizes.items():
        searched = {r.sampling: r for r in results.searches if (r.width, r.height) == (w, h) and r.mode == "vertex"
                    and r.what in (None, "the seed question")}
        size = SizeAnswer(int(w), int(h), tuple(_target(at, t, alpha=alpha) for t in targets),
                          tuple(_seed_question(at, s, alpha=alpha, searched=searched.get(s), methods=methods)
                                for s in dict.fromkeys(c.sampling for c in at)),
                          _regions(at, targets, regions, alpha))
        out.append(size)
    found = Answer(**base, sizes=tuple(out), note=note)
    return replace(found, decisions=decision_summary(found))


def _claims(found: Answer):
    """Every claim of an answer that rests on timing: (kind, the claim), over sizes, targets, the seed question
    and the regions."""
    for size in found.sizes:
        for targets, per_sampling in [(size.targets, size.per_sampling)] + [(r.targets, r.per_sampling)
                                                                            for r in size.regions]:
            yield from (("target", t) for t in targets if t.reached)
            yield from (("question", q) for q in per_sampling if q.decision and q.decision != NOT_TIMED)


def decision_summary(found: Answer) -> Counts:
    """How many of the answer's timing claims are decided and how many tied, and the cases an open one rests
    on (the sweep's racing gives those more rounds)."""
    decided = tied = 0
    cases: dict = {}
    for kind, claim in _claims(found):
        pairs = [(v, claim.configuration) for v in claim.comparisons] if kind == "target" else \
            [(claim.vertex, claim.fragment)]
        for versus, against in pairs:
            open_ = versus.decision == "tied"
            decided, tied = decided + (not open_), tied + open_
            if open_:
                cases.update(dict.fromkeys((*versus.cases, *against.cases)))
    return Counts(decided, tied, tuple(cases))


def missing_cases(results: Results) -> list[str]:
    """The planned cases that have no row, one line each."""
    out = []
    for key in sorted(set(results.missing())):
        c = dict(zip(KEY, key))
        out.append(f"{c['lod']} {c['sampling']} {c['mode']} view {c['view']} {c['width']}x{c['height']}")
    return out


def timing_summary(results: Results) -> dict:
    """How the run's timing went: the precision asked for (`precision_asked`), the cases (fragment rows carry
    each case's cost ratio) that did not reach it, the cases whose speed changed part way through (`steps`: their
    timing_note), and where the wall time went (`wall`: results.json wall_seconds, None where it has none).
    `short` and `steps` are typed rows (bench.results.rows)."""
    cases = [r for r in results.rows if r.mode == "fragment" and not r.timing.placed]
    target = next((r.timing.precision_target for r in cases if np.isfinite(r.timing.precision_target)), None)
    short = [r for r in cases if target is not None and not r.timing.precision <= target]
    steps = [r for r in cases if r.timing.timing_note]
    return {"precision_asked": target, "cases": len(cases), "short": short, "steps": steps,
            "wall": results.wall_seconds}
