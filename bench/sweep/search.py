"""The crossover, found: where the grid's levels only bracket an answer (per-vertex matches per-fragment's accuracy
at the original somewhere between two levels), the level between them is searched by accuracy alone, on a log
scale of the triangles, until the bracket is within SEARCH_PRECISION; the level found is then a configuration like
the grid's (the first pass times it where the answer depends on it). Per target, the same search of each mode and
sampling's cheapest level that reaches it is an option (--refine).

A searched level below the original is the original decimated to it; above it, the original subdivided to the
next power of 4 and decimated to it, keeping the interpolated normals (meshes.lod_ladder). Every level tried keeps
its rows (placed: drawn for its accuracy, probed, not timed), and results.json `searches` records each search:
its grid bracket, the levels tried with their accuracy, and the bracket found.

A run interrupted during a search and resumed continues the same search: it starts again from the grid's bracket
(the levels tried before are not grid levels), walks the same levels (the bisection is the same on the same
accuracy), and reuses the rows those levels kept instead of drawing them again, so that its record has the grid's
bracket and every level tried before and after the cut; its seconds are the resumed attempt's. A search the
document records finished is not searched again.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import meshes
from bench.analysis.findings import MATCH_TOLERANCE, match_level, configurations
from bench.results.document import SearchRecord
from bench.results.schema import KEY, row_key
from shading import MODES, Renderer

from ..progress import Progress
from .cases import SizeContext, accuracy_case, save_done
from .plan import Run

#: The bracket a search ends at: its two levels' triangles within this ratio (10%).
SEARCH_PRECISION = 1.10
#: Digits a searched level's fraction is rounded to (its label: '57.3%', 'x2.71').
LEVEL_DIGITS = 3


@dataclass(frozen=True)
class Search:
    """One search: at one size and sampling, along one mode, the level between `low` (does not reach the goal) and
    `high` (reaches it) where the accuracy crosses `goal`; `what` says which claim it serves."""

    width: int
    height: int
    sampling: str
    mode: str
    goal: float
    low: tuple            # (lod, fraction, triangles)
    high: tuple
    what: str
    first: tuple = ()     # fractions to try before bisecting, each where it lies inside the bracket then


def seed_searches(run: Run) -> list[Search]:
    """The seed question's search at each size and sampling whose grid brackets per-vertex's match: per-vertex
    from the coarsest level that matches per-fragment at the original (within the match tolerance) down to the
    finer of the levels below it that does not."""
    out = []
    configs = grid_configurations(run)
    for (w, h, sampling) in dict.fromkeys((c.width, c.height, c.sampling) for c in configs):
        at = [c for c in configs if (c.width, c.height, c.sampling) == (w, h, sampling)]
        level = match_level(at)
        fragment = next((c for c in at if c.mode == "fragment" and c.lod == level), None)
        if fragment is None or not math.isfinite(fragment.ssim_highlight_ref):
            continue
        search = bracket(at, "vertex", fragment.ssim_highlight_ref - MATCH_TOLERANCE, "the seed question")
        if search is not None:
            out.append(replace(search, first=predicted_probes(run.store.results.prediction, w, h, sampling)))
    return out


def predicted_probes(prediction, width: int, height: int, sampling: str) -> tuple:
    """Where a search starts when bench.predict predicted the crossover (results.json prediction): just above and
    just below the predicted estimate, SEARCH_PRECISION apart, so that a right prediction ends the search in two
    levels; () where there is no prediction of this size and sampling."""
    if prediction is None:
        return ()
    found = next((c for c in prediction.crossovers if (c.width, c.height, c.sampling) == (width, height, sampling)
                  and c.crossover is not None), None)
    if found is None:
        return ()
    half = SEARCH_PRECISION ** 0.45  # two probes a little within SEARCH_PRECISION of each other
    return (found.crossover[0] * half, found.crossover[0] / half)


def target_searches(run: Run) -> list[Search]:
    """--refine: per size, target, mode and sampling, the search below the cheapest level that reaches it."""
    out = []
    configs = grid_configurations(run)
    for (w, h, sampling) in dict.fromkeys((c.width, c.height, c.sampling) for c in configs):
        at = [c for c in configs if (c.width, c.height, c.sampling) == (w, h, sampling)]
        for target in run.config.targets:
            for mode in MODES:
                search = bracket(at, mode, target, f"target {target:g}")
                if search is not None:
                    out.append(search)
    return out


def grid_configurations(run: Run) -> list:
    """The configurations of the sweep's grid levels alone: a search starts from the grid's bracket, also in a
    resumed run whose document holds the levels an interrupted search tried (which would narrow it)."""
    grid = {lv.label for lv in run.sweep.levels}
    return [c for c in configurations(run.store.results) if c.lod in grid]


def bracket(configs: list, mode: str, goal: float, what: str) -> Search | None:
    """Along one mode (the configurations of one size and sampling), the grid's bracket of `goal`: the coarsest
    level reaching it and the finer of the levels below it that does not; None where the coarsest level reaches
    it, none does, or the two are within SEARCH_PRECISION already."""
    chain = sorted((c for c in configs if c.mode == mode and math.isfinite(c.ssim_highlight_ref)),
                   key=lambda c: c.triangles)
    first = next((i for i, c in enumerate(chain) if c.ssim_highlight_ref >= goal), None)
    if not first:  # None: no level reaches it; 0: the coarsest already does
        return None
    low, high = chain[first - 1], chain[first]
    if high.triangles <= low.triangles * SEARCH_PRECISION:
        return None
    c = high
    return Search(c.width, c.height, c.sampling, mode, goal, (low.lod, low.fraction, low.triangles),
                  (high.lod, high.fraction, high.triangles), what)


def search_crossovers(run: Run) -> None:
    """Every search the run asks for (the seed question's, and each target's with --refine), each to its end,
    its levels tried kept as rows and the search recorded (results.json searches)."""
    searches = (seed_searches(run) if run.config.search else []) + \
        (target_searches(run) if run.config.refine else [])
    recorded = {_identity(r) for r in run.store.results.searches}
    for search in (s for s in searches if _identity(s) not in recorded):
        start = time.perf_counter()
        tried, low, high = _search(run, search)
        seconds = time.perf_counter() - start
        run.store.spend("search", seconds)
        run.store.add_search(SearchRecord(
            width=search.width, height=search.height, sampling=search.sampling, mode=search.mode, goal=search.goal,
            what=search.what, grid=(search.low[0], search.high[0]), tried=tuple(tried), bracket=(low[0], high[0]),
            triangles=(low[2], high[2]), seconds=seconds))
        start_words = f" from the predicted x{search.first[0]:.3g} and x{search.first[1]:.3g}" if search.first else ""
        run.log(f"search ({search.what}, {search.mode}, {search.sampling}, {search.width}x{search.height}): "
                f"between {search.low[0]} and {search.high[0]}{start_words}, {len(tried)} level(s) tried, bracket "
                f"{low[0]} to {high[0]} ({high[2] / max(low[2], 1):.3f}x the triangles), {seconds:.0f} s")


def _identity(search) -> tuple:
    """What one search is of (a Search or its SearchRecord): a resumed run's search that its document records
    finished is not searched again."""
    return search.width, search.height, search.sampling, search.mode, search.what


def bisect(low: tuple, high: tuple, goal: float, measure, first=()) -> tuple[list, tuple, tuple]:
    """Bisect a bracket in log(triangles) until its two levels are within SEARCH_PRECISION: `low` and `high` are
    (lod, fraction, triangles), `low` not reaching the goal and `high` reaching it; measure(fraction) makes and
    measures the level at the bracket's geometric mean (rounded to LEVEL_DIGITS), or first at each of `first`
    (predicted fractions) that lies inside the bracket then, and returns (lod, triangles, accuracy), or None where
    it cannot. Returns the levels tried ((lod, triangles, accuracy), ...) and the bracket found (low, high)."""
    tried = []
    queue = list(first)
    while high[2] > low[2] * SEARCH_PRECISION:
        ahead = [f for f in queue if low[1] < f < high[1]]
        queue = ahead[1:]
        middle = ahead[0] if ahead else math.sqrt(low[1] * high[1])
        fraction = float(f"{middle:.{LEVEL_DIGITS}g}")
        if not low[1] < fraction < high[1]:
            break  # the rounding leaves nothing between them
        found = measure(fraction)
        if found is None or not low[2] < found[1] < high[2]:
            break  # not made, or outside the bracket (a model too small to tell the levels apart)
        tried.append(found)
        point = (found[0], fraction, found[1])
        if found[2] >= goal:
            high = point
        else:
            low = point
    return tried, low, high


def _search(run: Run, search: Search) -> tuple[list, tuple, tuple]:
    """The search's bisection (bisect), each level built from the run's model and its case drawn at every view."""
    def measure(fraction: float):
        try:
            level = _level(run, search, fraction)
        except meshes.MeshError as e:  # a level the ladder cannot make here (its memory, its limits): stop
            run.log(f"search ({search.what}): level {fraction:g} could not be made ({e}); the bracket stays")
            return None
        return level.label, level.achieved_triangles, _draw_level(run, search, level)
    return bisect(search.low, search.high, search.goal, measure, search.first)


def _level(run: Run, search: Search, fraction: float):
    """The level at `fraction` of the run's model (from the ladder's cache where it was made before), added to
    the run's levels and to the document's ladder, and its cases at the search's size and sampling to the plan."""
    known = run.levels.get(next((label for label, lv in run.levels.items() if lv.fraction == fraction), ""))
    level = known or meshes.lod_ladder(run.sweep.model, (fraction,), recipe=meshes.Recipe(run.config.method))[0]
    if known is None:
        run.searched.append(level)
    sampling = next(s for s in run.sweep.samplings if s.name == search.sampling)
    planned = [row_key({"model": run.store.results.model, "lod": level.label, "mode": m, "sampling": sampling.name,
                        "samples": sampling.samples, "view": v, "width": search.width, "height": search.height})
               for v in run.sweep.views for m in MODES]
    run.store.add_level(level.info(), planned)
    return level


def searched_levels(run: Run) -> list:
    """The levels a crossover search of an earlier attempt of this run added (its document's ladder beyond the
    sweep's grid), built again from the ladder's cache: a resumed run times and races them as its own."""
    grid = {lv.label for lv in run.sweep.levels}
    fractions = [lv.fraction for lv in run.store.results.ladder if lv.lod not in grid and lv.fraction]
    if not fractions:
        return []
    return meshes.lod_ladder(run.sweep.model, tuple(fractions), recipe=meshes.Recipe(run.config.method))


def _draw_level(run: Run, search: Search, level) -> float:
    """The level's case at every view of the search's size and sampling, drawn for its accuracy (both modes: a
    case's rows) and saved; the search's mode's mean highlight SSIM over the views."""
    size = (search.width, search.height)
    sampling = next(s for s in run.sweep.samplings if s.name == search.sampling)
    context = SizeContext(size, run.references[size], dict(run.finest[(size, sampling.name)]))
    done = run.store.done
    queue = []
    with Renderer(run.gl, run.sweep.scene.with_resolution(*size), size, sampling) as renderer, \
            renderer.upload(level.model, run.sweep.bounds) as mesh:
        for view in run.sweep.views:
            key = dict(zip(KEY, (run.store.results.model, level.label, "vertex", sampling.name, sampling.samples,
                                 view, *size)))
            if tuple(key.values()) not in done:  # the mesh's first case probes its first draws (cases.probe)
                queue.append(accuracy_case(run, context, renderer, (level, mesh), view, first=not queue))
        save_done(run, queue, block=True, progress=Progress(len(queue), f"search {level.label}"))
    values = [r.accuracy.ssim_highlight_ref for r in run.store.rows if r.lod == level.label and
              r.mode == search.mode and r.sampling == search.sampling and r.size == size]
    finite = [v for v in values if math.isfinite(v)]
    return sum(finite) / len(finite) if finite else math.nan
