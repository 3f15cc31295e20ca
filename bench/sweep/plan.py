"""What a sweep runs (Sweep), worked out before any case: the scene, sizes and samplings checked, the model and its
ladder, the views and the bounds every level is framed by, and the results header; and the Run that carries it
with the rest of what the sweep's functions share (the GL context, the config, the store, the case work)."""
from __future__ import annotations

import json
import time
import warnings
from typing import Callable
from dataclasses import asdict, dataclass, field, replace
from datetime import datetime, timezone

import meshes
from meshes import limits
from bench.results.document import Results
from bench.results.schema import clean, row_key
from shading import MODES, GLContext, Scene, load_scene
from shading import calibration as calibration_draw
from shading.programs import installed_patches
from shading.scene import region_parts, regions_warning, unknown_material_overrides
from shading.sampling import parse_samplings

from ..casework import CaseWork, free_core
from ..environment import fingerprint
from ..errors import BenchError
from ..progress import Progress
from ..store import ResultsStore
from .config import SOFTWARE_RENDERERS, TOTAL_PER_BUDGET, RunConfig


@dataclass(frozen=True)
class Sweep:
    """What a sweep runs, worked out before any case: the scene, sizes, samplings, model, ladder, views, the
    bounds (centre, radius) of the original model that every level is framed by, and the results header (a
    Results without rows: what the store starts the run's document with)."""

    scene: Scene
    sizes: list
    samplings: list
    model: object
    levels: list
    views: list
    bounds: tuple
    header: Results = field(default_factory=Results)

    @property
    def finest(self):
        """The finest level: the reference's, and the one the geometry term is measured against."""
        return self.levels[-1]


@dataclass
class Run:
    """One run of a sweep, what its functions share: the GL context it draws with, what it was asked (config),
    what it runs (sweep), where its results go (store), where each case's work runs (work), and where it reports
    (progress a step per case, log a line). Where the run's wall time goes is the store's to record
    (ResultsStore.spend)."""

    gl: GLContext
    config: RunConfig
    sweep: Sweep
    store: ResultsStore
    work: CaseWork
    progress: Progress
    log: Callable[[str], None] = print
    #: Per size, the references per view (the accuracy pass makes them; the search and FLIP measure against them).
    references: dict = field(default_factory=dict)
    #: Per (size, sampling), the finest level's per-fragment picture per view (the geometry term's).
    finest: dict = field(default_factory=dict)
    #: The levels a crossover search added to the sweep's.
    searched: list = field(default_factory=list)

    @property
    def levels(self) -> dict:
        """Every level of the run by label: the sweep's and the searched ones."""
        return {lv.label: lv for lv in (*self.sweep.levels, *self.searched)}


def prepare(config: RunConfig, gl: GLContext) -> Sweep:
    """Read and check everything the sweep needs, build the ladder, and make the results header."""
    scene = load_scene(config.scene) if config.scene else Scene()
    sizes = _unique("size", [tuple(int(v) for v in s) for s in (config.sizes or [scene.resolution])])
    samplings = parse_samplings(config.samplings)
    _check_reference(config, samplings)
    _check_memory(sizes, config)
    _check_samplings(gl, samplings)
    model = meshes.load(config.model)
    ladder_progress = Progress(len(set(config.levels)), "ladder")
    ladder_started = time.perf_counter()
    levels = meshes.lod_ladder(model, config.levels, recipe=meshes.Recipe(config.method),
                               progress=lambda i, n, label: ladder_progress.step(label))
    ladder_s = time.perf_counter() - ladder_started
    unknown = unknown_material_overrides(scene, [p.material for p in model.parts])
    if unknown:
        warnings.warn(f"{scene.source}: [materials] override(s) of no material of {model.name}, ignored: "
                      f"{', '.join(unknown)}", stacklevel=3)
    views = list(range(len(scene.views)))
    framed = meshes.framing(model, frame=config.framing)
    sweep = Sweep(scene, sizes, samplings, model, levels, views, framed[:2])
    header = _header(config, sweep, gl)
    header["timing_plan"]["total_budget"] = _total_budget(config, len(header["planned"]) // 2)
    header["wall_seconds"] = {"total": 0.0, "timed_frames": 0.0, "untimed_frames": 0.0, "references": 0.0,
                              "metrics": 0.0, "metrics_waited": 0.0, "regions": 0.0, "pictures": 0.0,
                              "ladder": ladder_s}
    header["frame"] = {"frame": config.framing, "center": framed.center, "radius": framed.radius,
                       "outside_parts": list(framed.outside_parts)}
    beside, why = free_core(gl.renderer, bool(SOFTWARE_RENDERERS.search(gl.renderer)))
    header["case_work"] = {"beside_timing": beside, "why": why}
    return replace(sweep, header=Results.read(json.loads(json.dumps(clean(header)))))


def _total_budget(config: RunConfig, cases: int) -> float:
    """The run's seconds of timed frames, first pass and racing: the config's, or TOTAL_PER_BUDGET times the
    first pass's budget a case."""
    if config.total_budget is not None:
        _warn_first_pass(config, cases)
        return float(config.total_budget)
    return TOTAL_PER_BUDGET * config.plan.budget * cases


def _warn_first_pass(config: RunConfig, cases: int) -> None:
    """One warning where the first pass alone may spend more than the run's total budget: it gives every case at
    least min_rounds rounds and up to --budget seconds, whatever the total, and racing gets what is left."""
    first = config.plan.budget * cases
    if first > config.total_budget:
        warnings.warn(f"--budget {config.plan.budget:g} s a case x {cases} case(s): the first pass gives every case "
                      f"at least {config.plan.min_rounds} rounds and up to --budget seconds, so it alone may spend up "
                      f"to {first:g} s of timed frames, more than --total-budget {config.total_budget:g} s, and "
                      "leaves nothing for racing; lower --budget or raise --total-budget", stacklevel=3)


def _unique(what: str, values: list) -> list:
    """The values in order without repeats; a repeat is merged with a warning naming it."""
    out = list(dict.fromkeys(values))
    if len(out) < len(values):
        repeats = sorted({"x".join(map(str, v)) if isinstance(v, tuple) else str(v)
                          for v in values if values.count(v) > 1})
        warnings.warn(f"{what} {', '.join(repeats)} given more than once: run once", stacklevel=3)
    return out


def _check_memory(sizes, config: RunConfig) -> None:
    """Refuse, before any work, a size whose reference GL cannot draw, or whose pictures and metric maps would
    not fit in the memory this machine has free (meshes.limits, the one place of such estimates; the denser
    check is skipped, with a note, where GL cannot)."""
    for w, h in sizes:
        limits.check_picture(w, h, config.reference_factor, subject=f"size {w}x{h}", fix="give a smaller --sizes")


def _check_reference(config: RunConfig, samplings) -> None:
    shaded = config.reference_factor ** 2
    if shaded < 16:
        raise BenchError(f"the reference needs at least 16 shaded samples a pixel (4x4), got {shaded}")
    top = max(samplings, key=lambda s: s.samples)
    if top.samples >= shaded:
        raise BenchError(f"--samples {top.name} has {top.samples} samples a pixel, as many as the reference "
                         f"({shaded}): the reference must stand above every candidate; ask for fewer")


def _check_samplings(gl, samplings) -> None:
    """Refuse, before any case, an MSAA sample count this GL cannot make."""
    for s in samplings:
        if s.kind == "msaa" and s.samples > gl.ctx.max_samples:
            raise BenchError(f"--samples {s.name}: this GL ({gl.renderer}) allows at most {gl.ctx.max_samples} "
                             f"MSAA samples; ask for msaa{gl.ctx.max_samples} or fewer")


def _header(config: RunConfig, sweep: Sweep, gl: GLContext) -> dict:
    scene, model, levels, sizes, samplings, views = (sweep.scene, sweep.model, sweep.levels, sweep.sizes,
                                                     sweep.samplings, sweep.views)
    finest = sweep.finest
    k = config.reference_factor
    return {"model": model.name, "model_hash": model.content_hash, "method": config.method,
            "source": str(config.model), "scene": scene.to_dict(),
            "environment": fingerprint(gl), "started": datetime.now(timezone.utc).isoformat(timespec="seconds"),
            "ladder": [lv.info() for lv in levels],
            "samplings": [{"sampling": s.name, "kind": s.kind, "samples": s.samples, "shaded_samples":
                           s.shaded_samples, "description": s.describe()} for s in samplings],
            "targets": list(config.targets),
            "planned": [list(row_key({"model": model.name, "lod": lv.label, "mode": m, "sampling": s.name,
                                      "samples": s.samples, "view": v, "width": w, "height": h}))
                        for (w, h) in sizes for s in samplings for lv in levels for v in views for m in MODES],
            "timing_plan": asdict(config.plan),
            "reference": {"lod": finest.label, "mode": "fragment", "sampling": f"ssaa{k * k}",
                          "samples_per_pixel": k * k, "checked_against": config.check_factor ** 2 or None},
            "references": [],
            "regions": _regions(scene, model),
            "calibration": {"version": calibration_draw.VERSION, "draw": calibration_draw.DESCRIPTION},
            "test_switches": {"patches": installed_patches()},
            "parts": [{"name": p.name, "material": p.material.name, "triangles": p.triangle_count,
                       "opacity": p.material.opacity} for p in model.parts],
            "diagnostics": {"isolated_vertices": model.diagnostics.isolated_vertices,
                            "degenerate_triangles": model.diagnostics.degenerate_triangles,
                            "skipped_parts": list(model.diagnostics.skipped_parts)}}


def _regions(scene, model) -> dict:
    """The scene's regions on this model: {name: {patterns, parts (indices), part_names}}; regions that match
    nothing are one warning (shading.scene.regions_warning)."""
    names = [p.name for p in model.parts]
    parts, unmatched = region_parts(scene, names)
    message = regions_warning(scene, model.name, parts, unmatched)
    if message:
        warnings.warn(message, stacklevel=3)
    return {name: {"patterns": list(scene.regions[name]), "parts": indices,
                   "part_names": [names[i] for i in indices]} for name, indices in parts.items()}
