"""The predictor's study (issue 35): bench.predict's crossovers and highlight SSIMs against finished runs'
measured ones, its constants fitted on some runs and tested on the others, leaving one model out.

`python -m bench.studies predict --runs DIR ...` (docs/PREDICTION.md names the runs and gives the table).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import predict as P

#: Bootstrap resamples of the cells for each metric's 95% interval, and the seed that makes them repeatable.
BOOTSTRAP = 2000
SEED = 35
#: Gaps between the modes below this (in highlight SSIM) are left out of the spread's fit: their ratio is noise.
SPREAD_FLOOR = 0.002
#: Where no training cell has an edge statistic this large, edge_scale is not fitted (0): nothing to learn it from.
EDGES_SEEN = 0.005


@dataclass(frozen=True, eq=False)
class Cell:
    """One (run, size, sampling) with the statistics of each level and view and what the run measured.

    levels : per level (label, fraction, triangles), coarse to fine; stats : per level, per view, the statistics
    (bench.predict.level_statistics) or None; measured : per level, per view, (vertex, fragment) highlight SSIM
    against the reference (NaN where not drawn); crossover : the run's seed question: (estimate, low, high), or
    (ratio, ratio, ratio) where it matched with no level below drawn, or None where nothing matched."""

    run: str
    model: str
    size: tuple
    sampling: str
    levels: tuple
    stats: list
    measured: list
    crossover: tuple | None

    @property
    def name(self) -> str:
        return f"{self.run} {self.size[0]}x{self.size[1]} {self.sampling}"


def model_group(source: str) -> str:
    """The model a run is of, for leaving one out: builtin:sphere:16 -> sphere, a path -> its stem."""
    from pathlib import Path
    if source.startswith("builtin:"):
        return source.split(":")[1]
    return Path(source).name.split(".")[0]


def _seed_crossover(q) -> tuple | None:
    """A SeedAnswer's crossover as a cell keeps it (Cell.crossover)."""
    if q.crossover is not None:
        return tuple(float(v) for v in q.crossover)
    if q.matched:
        return (float(q.triangles_ratio),) * 3
    return None


def read_cells(folder) -> list[Cell]:
    """The cells of one finished run: its ladder rebuilt (from the cache where the run left it) and each level's
    statistics computed, beside what its results.json and answer.json measured."""
    import meshes
    from .analysis.findings import answer as work_out
    from .analysis.answer import read_answer
    from .results.document import read_results
    from shading import Scene, load_scene
    results = read_results(folder)
    found = read_answer(folder, results, work_out)
    model = meshes.load(results.source)
    scene = Scene() if results.scene.source == "defaults" else load_scene(results.scene.source)
    fractions = sorted({float(lv.fraction) for lv in results.ladder})
    levels = meshes.lod_ladder(model, fractions, recipe=meshes.Recipe(results.method))
    meshes_ = [P.level_mesh(lv.model, scene, label=lv.label, fraction=lv.fraction, hausdorff=lv.hausdorff_mean)
               for lv in levels]
    frame = (np.asarray(results.frame.center, dtype=np.float64), float(results.frame.radius))
    measured = _measured(results)
    cells = []
    for size_answer in found.sizes:
        size = (size_answer.width, size_answer.height)
        stats, _ = P.size_statistics(meshes_, scene, size, model, frame, model.diagonal)
        for q in size_answer.per_sampling:
            rows = [[measured.get((size, q.sampling, m.label, v), (math.nan, math.nan))
                     for v in range(len(scene.views))] for m in meshes_]
            cells.append(Cell(str(folder), model_group(results.source), size, q.sampling,
                              tuple((m.label, m.fraction, m.triangle_count) for m in meshes_), stats, rows,
                              _seed_crossover(q)))
    return cells


def _measured(results) -> dict:
    """{(size, sampling, lod, view): (vertex, fragment)} highlight SSIM against the reference, from typed rows."""
    out: dict = {}
    for r in results.rows:
        key = ((r.width, r.height), r.sampling, r.lod, r.view)
        pair = list(out.get(key, (math.nan, math.nan)))
        pair[0 if r.mode == "vertex" else 1] = float(r.accuracy.ssim_highlight_ref)
        out[key] = tuple(pair)
    return out


# Fitting ------------------------------------------------------------------------------------------------------

def _pairs(cells: list[Cell]):
    """Per level and view with a measurement and statistics: (cell, level, view, stats, vertex, fragment)."""
    for cell in cells:
        for i, (per_view, got) in enumerate(zip(cell.stats, cell.measured)):
            for v, (s, (vertex, fragment)) in enumerate(zip(per_view, got)):
                if s is not None and np.isfinite(vertex) and np.isfinite(fragment):
                    yield cell, i, v, s, vertex, fragment


def fit(cells: list[Cell]) -> P.PredictorFit:
    """The constants by least squares over every level and view of `cells`: per-fragment's loss
    1 - fragment = share x (sampling_loss + edge_scale x edges) + geometry_scale x Hausdorff pixels (three
    constants, linear), then per candidate the gap fragment - vertex = scale x statistic / (1 + loss / dilution),
    dilution on a grid (DILUTIONS) and scale in closed form for each (two constants a candidate), and the spread
    of the best candidate's gaps."""
    rows = list(_pairs(cells))
    if not rows:
        return P.PredictorFit()
    share = np.array([P.sampling_share(c.sampling) for c, *_ in rows])
    edges = np.array([s.get("edges", 0.0) for _, _, _, s, _, _ in rows])
    if edges.max(initial=0.0) < EDGES_SEEN:  # no model with borders to learn edge_scale from: none
        edges = np.zeros_like(edges)
    a = np.column_stack([share, share * edges, [s["hausdorff_px"] for _, _, _, s, _, _ in rows]])
    (sampling_loss, edge_scale, geometry_scale), *_ = np.linalg.lstsq(a, np.array([1.0 - f for *_, f in rows]),
                                                                      rcond=None)
    sampling_loss, edge_scale = max(float(sampling_loss), 0.0), max(float(edge_scale), 0.0)
    loss = share * (sampling_loss + edge_scale * edges)
    gap = np.array([f - v for *_, v, f in rows])
    scale, dilution = {}, {}
    for c in P.CANDIDATES:
        x = np.array([s[c] for _, _, _, s, _, _ in rows])
        scale[c], dilution[c] = _gap_fit(x, loss, gap)
    best = np.array([s[P.BEST] for _, _, _, s, _, _ in rows]) * scale[P.BEST] / (1 + loss / dilution[P.BEST])
    seen = (gap > SPREAD_FLOOR) & (best > SPREAD_FLOOR)
    spread = math.exp(float(np.std(np.log(gap[seen] / best[seen])))) if seen.sum() > 2 else P.SCALE_SPREAD
    return P.PredictorFit(scale, dilution, max(float(geometry_scale), 0.0), sampling_loss, edge_scale, max(spread, 1.0))


#: The dilutions tried (sampling loss at which the gap halves), the last as good as none.
DILUTIONS = tuple(np.geomspace(0.002, 1.0, 28)) + (1e9,)


def _gap_fit(x: np.ndarray, loss: np.ndarray, gap: np.ndarray) -> tuple[float, float]:
    """(scale, dilution) of gap = scale x / (1 + loss / dilution) with the least squared error."""
    best = (math.inf, 0.0, DILUTIONS[-1])
    for d in DILUTIONS:
        xd = x / (1.0 + loss / d)
        denominator = float((xd * xd).sum())
        s = float((xd * gap).sum()) / denominator if denominator > 0 else 0.0
        error = float(((gap - s * xd) ** 2).sum())
        if error < best[0]:
            best = (error, s, float(d))
    return best[1], best[2]


# Testing ------------------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class CellOutcome:
    """One cell predicted by one candidate under a fit: the crossovers and the SSIM errors."""

    cell: str
    model: str
    candidate: str
    predicted: tuple | None
    measured: tuple | None
    log2_error: float
    ssim_errors: tuple


class _Level:
    def __init__(self, label, fraction, triangles):
        self.label, self.fraction, self.triangle_count = label, fraction, triangles


def outcome(cell: Cell, candidate: str, fitted: P.PredictorFit) -> CellOutcome:
    """How `candidate` under `fitted` predicts `cell`."""
    record = P.sampling_record([_Level(*lv) for lv in cell.levels], cell.stats, cell.sampling, fitted)
    got = record["candidates"][candidate]["crossover"]
    errors = []
    for lv, per_view in zip(record["levels"], cell.measured):
        for mode, i in (("vertex", 0), ("fragment", 1)):
            measured = [pair[i] for pair, s in zip(per_view, lv["views"]) if s is not None and np.isfinite(pair[i])]
            if measured:
                errors.append(abs(lv["ssim"][candidate][mode] - float(np.mean(measured))))
    return CellOutcome(cell.name, cell.model, candidate, None if got is None else tuple(got), cell.crossover,
                   _log2_error(got, cell.crossover, cell.levels[0][1]), tuple(errors))


def _log2_error(predicted, measured, coarsest: float) -> float:
    """|log2(predicted / measured)|; 0 where both are beyond the ladder, or both at or below the coarsest level;
    inf where one is beyond and the other not."""
    if predicted is None or measured is None:
        return 0.0 if predicted is None and measured is None else math.inf
    p, m = predicted[0], measured[0]
    if m <= coarsest and p <= coarsest:
        return 0.0
    return abs(math.log2(p / m))


def leave_one_model_out(cells: list[Cell]) -> dict:
    """{candidate: [CellOutcome per cell]}: each model's cells predicted with constants fitted on the other models'
    (on all cells where there is one model only), and the fits used, by held-out model."""
    groups = sorted({c.model for c in cells})
    out: dict = {c: [] for c in P.CANDIDATES}
    fits = {}
    for group in groups:
        train = [c for c in cells if c.model != group] or cells
        fits[group] = fit(train)
        for cell in (c for c in cells if c.model == group):
            for candidate in P.CANDIDATES:
                out[candidate].append(outcome(cell, candidate, fits[group]))
    return {"outcomes": out, "fits": fits}


def _spearman(outcomes: list[CellOutcome]) -> float:
    from scipy.stats import spearmanr
    both = [(o.predicted[0], o.measured[0]) for o in outcomes if o.predicted and o.measured]
    if len(both) < 3:
        return math.nan
    rho = spearmanr(*zip(*both)).statistic
    return float(rho)


def metrics(outcomes: list[CellOutcome]) -> dict:
    """The issue's figures over cells: median |log2(predicted/measured)|, the share within a factor 1.5 and 2
    (of cells where the run found a crossover), the share of 'beyond the ladder' cells predicted so, the SSIM's
    mean absolute error, Spearman's rho of the crossovers."""
    found = [o for o in outcomes if o.measured is not None]
    beyond = [o for o in outcomes if o.measured is None]
    errors = np.array([o.log2_error for o in found])
    ssim = np.concatenate([np.array(o.ssim_errors) for o in outcomes]) if outcomes else np.array([])
    return {"cells": len(outcomes), "with_crossover": len(found),
            "median_log2": float(np.median(errors)) if len(errors) else math.nan,
            "within_1.5": float(np.mean(errors <= math.log2(1.5))) if len(errors) else math.nan,
            "within_2": float(np.mean(errors <= 1.0)) if len(errors) else math.nan,
            "beyond_hit": float(np.mean([o.predicted is None for o in beyond])) if beyond else math.nan,
            "ssim_mae": float(ssim.mean()) if len(ssim) else math.nan, "spearman": _spearman(outcomes)}


def bootstrap(outcomes: list[CellOutcome], resamples: int = BOOTSTRAP, seed: int = SEED) -> dict:
    """{metric: (low, high)}, the 95% percentile interval of each metric over cells resampled with replacement."""
    rng = np.random.default_rng(seed)
    draws = [metrics([outcomes[i] for i in rng.integers(0, len(outcomes), len(outcomes))])
             for _ in range(resamples)] if outcomes else []
    out = {}
    for key in ("median_log2", "within_1.5", "within_2", "ssim_mae", "spearman"):
        values = np.array([d[key] for d in draws], dtype=float)
        values = values[np.isfinite(values)]
        out[key] = (float(np.percentile(values, 2.5)), float(np.percentile(values, 97.5))) if len(values) else \
            (math.nan, math.nan)
    return out


def study(folders) -> dict:
    """The whole study over finished runs: cells, the fit on all of them, leave-one-model-out outcomes and
    each candidate's metrics with bootstrap intervals."""
    cells = [cell for folder in folders for cell in read_cells(folder)]
    held = leave_one_model_out(cells)
    table = {c: {"metrics": metrics(held["outcomes"][c]), "interval": bootstrap(held["outcomes"][c])}
             for c in P.CANDIDATES}
    return {"cells": cells, "fit_all": fit(cells), "fits": held["fits"], "outcomes": held["outcomes"],
            "table": table}


def text(result: dict) -> str:
    """The study as lines: per cell the measured and predicted crossovers, then the table."""
    lines = [f"fit on all cells: {result['fit_all'].as_json()}"]
    for group, f in result["fits"].items():
        lines.append(f"fit without {group}: {f.as_json()}")
    lines.append("cell | measured | " + " | ".join(P.CANDIDATES))
    by_cell = {}
    for c in P.CANDIDATES:
        for o in result["outcomes"][c]:
            by_cell.setdefault(o.cell, {"measured": o.measured})[c] = o
    for cell, got in by_cell.items():
        shown = [_shown(got[c].predicted) + f" ({got[c].log2_error:.2f})" for c in P.CANDIDATES]
        lines.append(f"{cell} | {_shown(got['measured'])} | " + " | ".join(shown))
    lines.append("candidate | median |log2| [95%] | within 1.5 | within 2 | beyond hit | SSIM MAE [95%] | rho [95%]")
    for c, row in result["table"].items():
        m, ci = row["metrics"], row["interval"]
        lines.append(f"{c} | {m['median_log2']:.2f} [{ci['median_log2'][0]:.2f}, {ci['median_log2'][1]:.2f}] | "
                     f"{m['within_1.5']:.2f} | {m['within_2']:.2f} | {m['beyond_hit']:.2f} | "
                     f"{m['ssim_mae']:.4f} [{ci['ssim_mae'][0]:.4f}, {ci['ssim_mae'][1]:.4f}] | "
                     f"{m['spearman']:.2f} [{ci['spearman'][0]:.2f}, {ci['spearman'][1]:.2f}]")
    return "\n".join(lines)


def _shown(value) -> str:
    return "beyond" if value is None else f"{value[0]:.3g}x [{value[1]:.3g}, {value[2]:.3g}]"


def as_json(result: dict) -> dict:
    """The study's outcomes, fits and table as JSON."""
    return {"fit_all": result["fit_all"].as_json(), "fits": {g: f.as_json() for g, f in result["fits"].items()},
            "table": result["table"],
            "outcomes": {c: [{"cell": o.cell, "model": o.model, "predicted": o.predicted, "measured": o.measured,
                              "log2_error": o.log2_error, "ssim_mae": float(np.mean(o.ssim_errors))
                              if o.ssim_errors else None} for o in outs] for c, outs in result["outcomes"].items()}}
