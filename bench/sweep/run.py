"""The sweep: LOD levels x samplings x modes x views x sizes, timed interleaved, compared with a supersampled
reference, with each picture's error split by cause (shading, geometry, sampling)."""
from __future__ import annotations

import re
import time
import warnings
from contextlib import ExitStack, contextmanager
from dataclasses import asdict, dataclass, field, replace
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

import meshes
from meshes import limits
from meshes.lod import DEFAULT_METHOD, DEFAULT_TARGETS
from reports import analysis
from reports.html import write_answer
from reports.schema import CASE, KEY, case_key, render_name, row_key
from shading import MODES, GLContext, Renderer, Scene, effects_for, load_scene
from shading import calibration as calibration_draw
from shading.renderer import apply_overrides
from shading.programs import installed_patches
from shading.scene import region_parts, regions_warning, unknown_material_overrides
from shading.sampling import DEFAULT_SAMPLINGS, SINGLE, Sampling, parse_samplings

from . import costmodel, metrics, racing, rounds
from .casework import CaseWork, Reference, free_core
from .environment import fingerprint
from .errors import BenchError
from .images import save_png
from .progress import Progress
from .stats import ratio_summary
from .store import ResultsStore, claim
from .timing import TimingPlan, measure_interleaved, measure_pair

QUICK_LODS = (0.05, 0.25, 1.0)
QUICK_SIZE = (640, 360)
QUICK_SAMPLINGS = ("1", "ssaa4")
#: The first pass of the quick sweep: the same precision as the full sweep's, on a smaller budget a case; and
#: the whole quick run's seconds of timed frames, first pass and racing (60 s of wall time on this kind of
#: machine: README "Timing").
QUICK_PLAN = TimingPlan(budget=0.7)
QUICK_TOTAL_BUDGET = 22.0
#: The full sweep's first pass: each case until its cost ratio is known to +-2% (95%), at most 3 s of timed
#: frames a case once min_rounds rounds are in (a 6 s frame of x16 with MSAA on a software rasterizer has just
#: those); then racing, the run's timed frames up to TOTAL_PER_BUDGET times the first pass's budget a case.
DEFAULT_PLAN = TimingPlan(budget=3.0)
TOTAL_PER_BUDGET = 2.0
#: The reference: per-fragment, finest level, REFERENCE_FACTOR^2 shaded samples a pixel; and the denser
#: picture it is checked against.
REFERENCE_FACTOR = 4
CHECK_FACTOR = 8
#: Renderers whose timer queries time no GPU (software rasterizers): gpu_ms is NaN there.
SOFTWARE_RENDERERS = re.compile(r"llvmpipe|softpipe|swrast|software", re.IGNORECASE)


@dataclass
class RunConfig:
    model: str = "builtin:car"
    scene: Path | None = None
    out: Path = Path("out")
    sizes: list | None = None           # [(w, h)], default: the scene's resolution
    lods: tuple = DEFAULT_TARGETS
    method: str = DEFAULT_METHOD
    samplings: tuple = DEFAULT_SAMPLINGS
    targets: tuple = analysis.TARGETS
    plan: TimingPlan = field(default_factory=lambda: DEFAULT_PLAN)
    total_budget: float | None = None   # seconds of timed frames for the run (None: TOTAL_PER_BUDGET x budget a case)
    reference_factor: int = REFERENCE_FACTOR   # the reference has reference_factor^2 shaded samples a pixel
    check_factor: int = CHECK_FACTOR           # the denser picture the reference is checked against; 0: none
    resume: bool = False
    force: bool = False                 # replace a run already in `out` (its files move aside)
    frame: str = "body"                 # what the camera frames: "body" (meshes.framing) or "all" parts
    ablate: bool = False
    row_tags: dict = field(default_factory=dict)  # extra columns on every row (a suite's worker and host)
    clock: object = time.perf_counter

    @classmethod
    def quick(cls, **kwargs) -> "RunConfig":
        base = dict(lods=QUICK_LODS, sizes=[QUICK_SIZE], plan=QUICK_PLAN, samplings=QUICK_SAMPLINGS,
                    total_budget=QUICK_TOTAL_BUDGET)
        base.update({k: v for k, v in kwargs.items() if v is not None})
        return cls(**base)


@dataclass
class SizeContext:
    """What every case of one size shares: the references per view, the finest level's per-fragment picture per
    view (uint8) at the sampling being run, the calibration draw, and where the cases' work runs."""

    size: tuple[int, int]
    references: dict
    calibration: object
    work: CaseWork
    finest: dict = field(default_factory=dict)
    frame: tuple | None = None          # (center, radius) of the original model: every level is seen alike


# The run ------------------------------------------------------------------------------------------------------
def run_sweep(config: RunConfig, *, log=print, gl: GLContext | None = None) -> Path:
    """Run the sweep into config.out; returns the folder. Rows are saved as each case finishes; answer.json is
    written at the end. `gl`: a context to draw with, which stays open (a suite worker's, made once per
    process); default: one made and closed here."""
    started = time.perf_counter()
    config = replace(config, out=Path(config.out).expanduser().absolute())  # the helper writes there too
    lock = claim(config.out, resume=config.resume, force=config.force)  # refuse a busy folder before any work
    try:
        if gl is not None:
            return _sweep(config, started, lock, log, gl)
        with GLContext() as own:
            return _sweep(config, started, lock, log, own)
    finally:
        lock.close()


@dataclass
class Plan:
    """What a sweep runs, worked out before any case: the scene, sizes, samplings, model, ladder, views and
    framing, and the results header."""

    scene: Scene
    sizes: list
    samplings: list
    model: object
    levels: list
    views: list
    frame: tuple
    header: dict


def _sweep(config: RunConfig, started: float, lock, log, gl: GLContext) -> Path:
    plan = _plan(config, gl)
    store = ResultsStore(config.out, plan.header, resume=config.resume, force=config.force, lock=lock)
    try:
        with CaseWork(plan.header["case_work"]["beside_timing"]) as work:
            todo = [dict(zip(KEY, k)) for k in map(tuple, plan.header["planned"]) if k not in store.done]
            if config.resume:
                log(f"resume: {len(store.doc['rows'])} rows kept, {len(todo) // 2} case(s) to run")
            progress = Progress(len(todo) // 2, "sweep")
            for size in plan.sizes:
                if _pending(todo, width=size[0], height=size[1]):
                    _run_size(gl, plan, size, todo, config, store, progress, work)
        _race(gl, plan, config, store, log)
        if config.ablate:
            store.doc["ablation"] = _ablation(gl, plan.scene, plan.sizes[0], plan.levels, config, plan.frame,
                                              progress_log=log)
        _finish(store, config, started, log)
    finally:
        store.close()
    return store.folder


def _plan(config: RunConfig, gl: GLContext) -> Plan:
    """Read and check everything the sweep needs, build the ladder, and make the results header."""
    scene = load_scene(config.scene) if config.scene else Scene()
    sizes = _unique("size", [tuple(int(v) for v in s) for s in (config.sizes or [scene.resolution])])
    samplings = parse_samplings(config.samplings)
    _check_reference(config, samplings)
    _check_memory(sizes, config)
    _check_samplings(gl, samplings)
    model = meshes.load(config.model)
    ladder_progress = Progress(len(set(config.lods)), "ladder")
    ladder_started = time.perf_counter()
    levels = meshes.lod_ladder(model, config.lods, method=config.method,
                               progress=lambda i, n, label: ladder_progress.step(label))
    ladder_s = time.perf_counter() - ladder_started
    unknown = unknown_material_overrides(scene, [p.material for p in model.parts])
    if unknown:
        warnings.warn(f"{scene.source}: [materials] override(s) of no material of {model.name}, ignored: "
                      f"{', '.join(unknown)}", stacklevel=3)
    views = list(range(len(scene.views)))
    framed = meshes.framing(model, frame=config.frame)
    header = _header(config, scene, model, levels, sizes, samplings, views, gl)
    header["timing_plan"]["total_budget"] = _total_budget(config, len(header["planned"]) // 2)
    header["wall_seconds"] = {"total": 0.0, "timed_frames": 0.0, "untimed_frames": 0.0, "references": 0.0,
                              "metrics": 0.0, "metrics_waited": 0.0, "regions": 0.0, "pictures": 0.0,
                              "ladder": ladder_s}
    header["frame"] = {"frame": config.frame, "center": framed.center, "radius": framed.radius,
                       "outside_parts": list(framed.outside_parts)}
    beside, why = free_core(gl.renderer, bool(SOFTWARE_RENDERERS.search(gl.renderer)))
    header["case_work"] = {"beside_timing": beside, "why": why}
    return Plan(scene, sizes, samplings, model, levels, views, framed[:2], header)


def _total_budget(config: RunConfig, cases: int) -> float:
    """The run's seconds of timed frames, first pass and racing: the config's, or TOTAL_PER_BUDGET times the
    first pass's budget a case."""
    if config.total_budget is not None:
        return float(config.total_budget)
    return TOTAL_PER_BUDGET * config.plan.budget * cases


def _pending(todo: list[dict], **match) -> list[dict]:
    """The planned cases still to run that match every given key field."""
    return [c for c in todo if all(c[k] == v for k, v in match.items())]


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


def _header(config, scene, model, levels, sizes, samplings, views, gl) -> dict:
    finest = levels[-1]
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


def _run_size(gl, plan: Plan, size, todo, config, store, progress, work: CaseWork) -> None:
    with _spending(store.doc["wall_seconds"], "references"):
        references = _references(gl, plan.scene, size, plan.levels[-1], plan.views, config, store, plan.frame)
    with calibration_draw.Calibration(gl, size) as calibration:
        context = SizeContext(size, references, calibration, work, frame=plan.frame)
        for sampling in plan.samplings:
            if _pending(todo, sampling=sampling.name, width=size[0], height=size[1]):
                _run_sampling(gl, plan, context, sampling, todo, config, store, progress)


def _run_sampling(gl, plan: Plan, context: SizeContext, sampling, todo, config, store, progress) -> None:
    """Every case of one size and sampling, finest level first: its per-fragment pictures are what the other
    levels' geometry term is measured against. Each case's work (metrics, PNGs) may run beside the next case's
    timing; its rows are saved when it is done, in order."""
    w, h = context.size
    context.finest = {}
    queue: list = []
    with Renderer(gl, plan.scene.with_resolution(w, h), context.size, sampling) as renderer:
        try:
            for level in reversed(plan.levels):
                pending = sorted({c["view"] for c in _pending(todo, lod=level.label, sampling=sampling.name,
                                                               width=w, height=h)})
                finest = level is plan.levels[-1]
                if not pending and not finest:
                    continue
                with renderer.upload(level.model, context.frame) as mesh:
                    if finest:
                        for v in (v for v in plan.views if v not in pending):
                            renderer.draw(mesh, "fragment", v)
                            context.finest[v] = renderer.read_u8("fragment").copy()
                    for v in pending:
                        queue.append(_case(renderer, context, mesh, level, v, sampling, config, store, finest))
                        _save_done(queue, store, progress, block=False)
            _save_done(queue, store, progress, block=True)
        finally:
            _save_done(queue, store, progress, block=False, after_error=True)


def _save_done(queue: list, store, progress, *, block: bool, after_error: bool = False) -> None:
    """Save, in order, the cases at the head of the queue whose work is done (block: wait for all of them).
    After an error only what is already done is kept; a failed job is not raised again."""
    spent = store.doc["wall_seconds"]
    while queue and (block or queue[0][1].done()):
        rows, future = queue[0]
        if after_error and (future.cancelled() or future.exception() is not None):
            return
        start = time.perf_counter()
        accuracy, seconds = future.result()
        spent["metrics_waited"] += time.perf_counter() - start
        for key in ("metrics", "regions", "pictures"):
            spent[key] += seconds[key]
        queue.pop(0)
        rows = [{**r, **accuracy[r["mode"]]} for r in rows]
        store.add(rows)
        progress.step(f"{rows[0]['lod']} {rows[0]['sampling']} view {rows[0]['view']} {rows[0]['width']}x"
                      f"{rows[0]['height']}: cost ratio {rows[1]['cost_ratio']:.2f}, highlight SSIM vertex "
                      f"{rows[0]['ssim_highlight_ref']:.3f} fragment {rows[1]['ssim_highlight_ref']:.3f}")


def _finish(store: ResultsStore, config: RunConfig, started: float, log) -> None:
    rows = store.doc["rows"]
    spent = store.doc["wall_seconds"]
    spent["total"] = time.perf_counter() - started
    if spent["timed_frames"] > 0:
        log(wall_line(spent, store.doc["case_work"]["beside_timing"]))
        short = [r for r in rows if r["mode"] == "fragment" and not r["precision"] <= r["precision_target"]]
        if short:
            log(f"{len(short)} case(s) did not reach the +-{100 * config.plan.precision:g}% precision asked for "
                f"within their {config.plan.budget:g} s budget (the report lists them)")
    store.doc["cost_model"] = costmodel.fit_rows(rows, MODES)
    store.doc["finished"] = datetime.now(timezone.utc).isoformat(timespec="seconds")
    store.save()
    write_answer(store.folder, store.doc)


def wall_line(spent: dict, beside: bool) -> str:
    """Where a run's wall time went, in one line (results.json wall_seconds)."""
    parts = ", ".join(f"{k.replace('_', ' ')} {spent.get(k, 0.0):.1f} s" for k in
                      ("untimed_frames", "references", "ladder"))
    work = (f"metrics and pictures {spent['metrics'] + spent['pictures']:.1f} s beside the timing (waited for "
            f"{spent['metrics_waited']:.1f} s)" if beside else
            f"metrics {spent['metrics']:.1f} s, pictures {spent['pictures']:.1f} s")
    return (f"wall time {spent['total']:.0f} s, {spent['total'] / spent['timed_frames']:.2f}x the "
            f"{spent['timed_frames']:.0f} s of timed frames; besides those: {parts}, {work} (regions, within "
            f"references and metrics, {spent.get('regions', 0.0):.1f} s)")


# Racing -------------------------------------------------------------------------------------------------------
def _race(gl, plan: Plan, config: RunConfig, store: ResultsStore, log) -> None:
    """The answer's open comparisons get the rest of the run's timing budget (bench.racing); each case is timed
    again as the first pass prepared it, and the seconds count as timed (and untimed) frames."""
    budget = store.doc["timing_plan"]["total_budget"]
    spent = store.doc["wall_seconds"]
    before = (spent["timed_frames"], spent["untimed_frames"])

    def retime(cases, left, n):
        return _retime(gl, plan, cases, (config, store), (left, n))
    decided = racing.race(store.doc, retime, racing.Race(budget, _gpu_note(gl.renderer)), save=store.save, log=log)
    race = decided["race"]
    spent["timed_frames"], spent["untimed_frames"] = before[0] + race["timed_s"], before[1] + race["untimed_s"]
    first, final = decided["first_pass"], decided["final"]
    log(f"decisions: the first pass ({first['timed_s']:.0f} s) left {first['tied']} of "
        f"{first['decided'] + first['tied']} comparison(s) open; racing ({race['steps']} step(s), "
        f"{race['timed_s']:.0f} s) ends with {final['tied']} of {final['decided'] + final['tied']} open "
        f"({decided['stopped']})")


def _retime(gl, plan: Plan, cases: list, run: tuple, spend: tuple) -> dict:
    """Time each case again (vertex, fragment and the calibration draw, `spend` = (seconds left, rounds)
    rounds with the case's own batch and lead-in frames), in order, until the seconds of timed frames are spent;
    one renderer per size and sampling, one upload per level, as the first pass had. run: (config, store)."""
    (config, store), (left, n) = run, spend
    rows = {case_key(r): r for r in store.doc["rows"] if r["mode"] == "vertex"}
    frag = {case_key(r): r for r in store.doc["rows"] if r["mode"] == "fragment"}
    levels = {lv.label: lv for lv in plan.levels}
    by_sampling = {s.name: s for s in plan.samplings}
    out: dict = {}
    gpu_time = not _gpu_note(gl.renderer)
    # Cases of one size, sampling and level together (one renderer, one upload), the groups in the order the
    # race gave (it turns who goes first each step, so that a budget spent mid-step does not starve one group).
    group = {}
    for k in cases:
        group.setdefault((k[5], k[6], k[2], k[1]), len(group))  # width, height, sampling, lod
    order = sorted(cases, key=lambda k: group[(k[5], k[6], k[2], k[1])])
    with ExitStack() as stack:
        held: dict = {}
        for key in order:
            budget = left - sum(t.timed_s for t in out.values())
            if budget <= 0 or key not in rows:
                continue
            c = dict(zip(CASE, key))
            size = (c["width"], c["height"])
            calibration = _held(stack, held, "calibration", size, lambda: calibration_draw.Calibration(gl, size))
            renderer = _held(stack, held, "renderer", (size, c["sampling"]), lambda: Renderer(
                gl, plan.scene.with_resolution(*size), size, by_sampling[c["sampling"]]))
            mesh = _held(stack, held, "mesh", (size, c["sampling"], c["lod"]),
                         lambda: renderer.upload(levels[c["lod"]].model, plan.frame))
            frames = [timed_frame(renderer, renderer.prepare(mesh, m, c["view"]), gpu_time) for m in MODES]
            v, f = rows[key], frag[key]
            like = (v["batch"], (v["lead_in"], f["lead_in"], v.get("calibration_lead_in", True)))
            race_plan = replace(config.plan, min_rounds=1, max_rounds=n, budget=budget)
            out[key] = measure_interleaved(frames + [calibration.frame], race_plan, clock=config.clock, target=None,
                                           like=like)
    return out


def _held(stack: ExitStack, held: dict, kind: str, key, make):
    """The GL object of `kind` for `key`, made (and entered on the stack) when the key changes; the one it
    replaces is released first."""
    if kind in held and held[kind][0] == key:
        return held[kind][1]
    for inner in ("mesh", "renderer", "calibration")[:("mesh", "renderer", "calibration").index(kind) + 1]:
        if inner in held:
            held.pop(inner)[2].close()
    sub = ExitStack()
    obj = sub.enter_context(make())
    stack.callback(sub.close)
    held[kind] = (key, obj, sub)
    return obj


# References ---------------------------------------------------------------------------------------------------
def _supersampled(gl, scene, size, factor: int, model, frame, views, specular_only=None, regions=None,
                  spent: dict | None = None) -> dict:
    """Per view: (picture, specular-only picture or None, region masks) of `model` per fragment, drawn factor x
    factor times larger and box-filtered down, (h, w, 3) float64 in [0, 1]; the second with `specular_only`
    effects; the third, with `regions` ({name: part indices}), the pixels at least half of whose samples show
    one of the region's parts."""
    w, h = size
    renderer = Renderer(gl, scene.with_resolution(w * factor, h * factor), (w * factor, h * factor), SINGLE)
    mesh = renderer.upload(model, frame)

    def picture(view, effects=None):
        renderer.draw(mesh, "fragment", view, effects=effects, background=None if effects is None else (0, 0, 0))
        return metrics.downsample(renderer.read_u8(), factor) / 255.0

    def masks(view):
        if not regions:
            return {}
        start = time.perf_counter()
        ids = renderer.part_ids(mesh, view) + 1  # 0 is the background
        out = {}
        for name, parts in regions.items():
            member = np.zeros(len(model.parts) + 1, dtype=np.uint8)
            member[np.asarray(parts, dtype=np.int64) + 1] = 1
            out[name] = metrics.downsample(member[ids][..., None], factor)[..., 0] >= 0.5
        if spent is not None:
            spent["regions"] = spent.get("regions", 0.0) + time.perf_counter() - start
        return out
    try:
        return {v: (picture(v), picture(v, specular_only) if specular_only else None, masks(v)) for v in views}
    finally:
        mesh.release()
        renderer.release()


def _references(gl, scene, size, finest, views, config, store, frame) -> dict:
    """Per view: the reference (per-fragment, finest level, reference_factor^2 shaded samples a pixel) and its
    highlight mask from a specular-only pass of the same; the reference is checked against a denser one."""
    w, h = size
    fx = effects_for(scene, [apply_overrides(p.material, scene) for p in finest.model.parts])
    specular_only = replace(fx, ambient=False, diffuse=False) if fx.specular else None
    regions = {name: r["parts"] for name, r in (store.doc.get("regions") or {}).items()}
    pictures = _supersampled(gl, scene, size, config.reference_factor, finest.model, frame, views, specular_only,
                             regions, store.doc["wall_seconds"])
    references = {}
    background = np.round(np.asarray(scene.background, dtype=np.float64) * 255) / 255
    for v in views:
        image, spec, masks = pictures[v]
        if np.abs(image - background).max() < 0.5 / 255:
            raise BenchError(f"view {v} ({scene.views[v].name or 'unnamed'}) shows nothing of the model at {w}x{h}: "
                             "every pixel is background; check the view's angles and distance and the model's size")
        found = metrics.highlights(spec) if spec is not None else metrics.no_highlights(
            image.shape[:2], "no specular term: the scene and materials call for none (Ks or Cs is 0 everywhere), "
                             "so there are no highlights to judge")
        references[v] = Reference(image, found, masks)
        save_png(store.folder / "renders" / render_name("reference", view=v, width=w, height=h), image)
        for kind, region, mask in [("highlights", None, found.mask)] + [("region", n, m) for n, m in masks.items()]:
            save_png(store.folder / "renders" / render_name(kind, view=v, width=w, height=h, region=region),
                     np.repeat(mask[..., None], 3, axis=2).astype(float))
    checks = _check_against_denser(gl, scene, size, finest, frame, views, references, config)
    entries = [e for e in store.doc.get("references", []) if (e["width"], e["height"]) != size]
    entries += [{"width": w, "height": h, "view": v, **references[v].highlights.info(), **checks[v]} for v in views]
    store.doc["references"] = entries
    return references


def _check_against_denser(gl, scene, size, finest, frame, views, references, config) -> dict:
    """Per view: how far the reference is from the same picture with check_factor^2 samples a pixel (SSIM over
    the picture and over its highlights), or why that was not measured."""
    k = config.check_factor
    w, h = size
    if not k:
        return {v: {"check_note": "not checked (check_factor 0)"} for v in views}
    if max(w, h) * k > limits.MAX_FRAMEBUFFER_SIDE:
        return {v: {"check_note": f"not checked: {w * k}x{h * k} is over the {limits.MAX_FRAMEBUFFER_SIDE} a side "
                                  "GL allows"} for v in views}
    denser = _supersampled(gl, scene, size, k, finest.model, frame, views)
    out = {}
    for v in views:
        ref = references[v]
        ssim = metrics.ssim_map(ref.image, denser[v][0])
        masked = metrics.masked_mean(ssim, ref.highlights.mask, empty_reason=ref.highlights.reason)
        out[v] = {"check_samples": k * k, "check_ssim": float(ssim.mean()), "check_ssim_highlight": masked.value,
                  "check_note": masked.reason}
    return out


# One case -----------------------------------------------------------------------------------------------------
def timed_frame(renderer, prepared, gpu_time: bool = False):
    """The callable a timing round calls: a prepared frame (Renderer.prepare, made before the clock) drawn and
    waited for, so that the clock holds the frame only; with gpu_time, inside the renderer's one reused timer
    query, returning its GPU nanoseconds."""
    finish = renderer.finish
    query = renderer.timer_query() if gpu_time else None
    if query is None:
        def run():
            prepared.draw()
            finish()
        return run

    def run_with_query():
        with query:
            prepared.draw()
            finish()
        return int(query.elapsed)
    return run_with_query


def _case(renderer, context, mesh, level, view, sampling: Sampling, config, store, finest: bool) -> tuple:
    """Both modes and the calibration draw timed in interleaved rounds; the pictures are each mode's last timed
    frame. Returns the two rows without their metrics and the Future of the case's work (casework.work)."""
    gpu_note = _gpu_note(renderer.gl.renderer)
    frames = [timed_frame(renderer, renderer.prepare(mesh, mode, view), not gpu_note) for mode in MODES]
    timing = measure_interleaved(frames + [context.calibration.frame], config.plan, clock=config.clock)
    images = {mode: renderer.read_u8(mode).copy() for mode in MODES}
    if finest:
        context.finest[view] = images["fragment"]
    spent = store.doc["wall_seconds"]
    spent["timed_frames"] += timing.timed_s
    spent["untimed_frames"] += timing.untimed_s
    (w, h), lod = context.size, level.label
    pictures = {kind: store.folder / "renders" / render_name(kind, lod=lod, sampling=sampling.name, view=view,
                                                             width=w, height=h) for kind in (*MODES, "diff")}
    future = context.work.submit(images, (w, h, view), (w, h, sampling.name, view), pictures,
                                 context.references[view], context.finest[view])
    common = {"model": store.doc["model"], **_level_columns(level), "sampling": sampling.name,
              "samples": sampling.samples, "shaded_samples": sampling.shaded_samples, "view": view,
              "view_name": renderer.scene.views[view].name, "width": w, "height": h,
              "effects": renderer.effects(mesh).label(), **_timing_columns(timing, config.plan), **config.row_tags}
    return [_mode_row(common, mode, index, timing, renderer, gpu_note) for index, mode in enumerate(MODES)], future


def _mode_row(common: dict, mode: str, index: int, timing, renderer, gpu_note: str) -> dict:
    """One mode's row of a case: its raw samples and the columns computed from them (bench.rounds)."""
    raw = rounds.raw_lists(timing, index)
    other = [s * 1e3 for s in timing.samples[1 - index]]
    return {**common, "mode": mode, "lead_in": timing.lead_in[index], "submit_ms": renderer.submit_s[mode] * 1e3,
            **rounds.columns(raw, timing.batch, gpu_note, other), **raw, "rounds_raced": 0}


def _timing_columns(timing, plan: TimingPlan) -> dict:
    """How the case was timed in the first pass: its batch, whether the calibration draw had lead-in frames,
    why it stopped, and the precision asked for (the precision reached is computed with the other columns)."""
    return {"batch": timing.batch, "calibration_lead_in": timing.lead_in[2], "timing_stop": timing.stop,
            "precision_target": plan.precision}


@contextmanager
def _spending(spent: dict, what: str):
    """Add the wall time of the block to spent[what] (results.json wall_seconds)."""
    start = time.perf_counter()
    try:
        yield
    finally:
        spent[what] = spent.get(what, 0.0) + time.perf_counter() - start


def _level_columns(level) -> dict:
    return {"lod": level.label, "fraction": level.fraction, "method": level.method,
            "triangles": level.achieved_triangles, "vertices": level.vertices,
            "geometric_error": level.hausdorff_max, "geometric_error_mean": level.hausdorff_mean}


def _gpu_note(gl_renderer: str) -> str:
    if SOFTWARE_RENDERERS.search(gl_renderer or ""):
        return f"no GPU time: {gl_renderer} is a software rasterizer, its timer query times no GPU work"
    return ""


# Ablation -----------------------------------------------------------------------------------------------------
def _ablation(gl, scene, size, levels, config, frame, progress_log=print) -> list[dict]:
    """What each effect costs: full shader against the variant without it, interleaved, per mode, at the level
    nearest the original, view 0, one sample a pixel."""
    level = min(levels, key=lambda lv: abs(np.log(lv.fraction)))
    out = []
    with Renderer(gl, scene.with_resolution(*size), size) as renderer, renderer.upload(level.model, frame) as mesh:
        fx = renderer.effects(mesh)
        for term in fx.names:
            for mode in MODES:
                without, full = (timed_frame(renderer, renderer.prepare(mesh, mode, 0, effects=effects))
                                 for effects in (fx.without(term), fx))
                timing = measure_pair(without, full, config.plan, clock=config.clock)
                ratio = ratio_summary(timing.ratios)
                full_ms, without_ms = np.median(timing.b) * 1e3, np.median(timing.a) * 1e3
                out.append({"term": term, "mode": mode, "lod": level.label, "width": size[0], "height": size[1],
                            "full_ms": full_ms, "without_ms": without_ms, "cost_ms": full_ms - without_ms,
                            "ratio": ratio["ratio"], "ratio_ci_low": ratio["ci_low"],
                            "ratio_ci_high": ratio["ci_high"], "rounds": len(timing.ratios),
                            "precision": timing.timing.precision})
                progress_log(f"ablation {term} ({mode}): {full_ms - without_ms:+.2f} ms, {ratio['ratio']:.3f}x")
    return out


__all__ = ["MODES", "RunConfig", "run_sweep"]
