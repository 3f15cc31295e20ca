"""The sweep: LOD levels x samplings x modes x views x sizes, timed interleaved, compared with a supersampled
reference, with each picture's error split by cause (shading, geometry, sampling)."""
from __future__ import annotations

import re
import time
from dataclasses import asdict, dataclass, field, replace
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

import meshes
from meshes.lod import DEFAULT_METHOD, DEFAULT_TARGETS
from reports import analysis
from reports.html import write_answer
from reports.schema import render_name
from shading import GLContext, Renderer, Scene, effects_for, load_scene
from shading import calibration as calibration_draw
from shading.renderer import apply_overrides
from shading.sampling import DEFAULT_SAMPLINGS, SINGLE, Sampling, parse_samplings

from . import costmodel, metrics
from .environment import fingerprint
from .errors import BenchError
from .images import save_png
from .progress import Progress
from .stats import ratio_summary, summarize
from .store import ResultsStore
from .timing import TimingPlan, measure_interleaved, measure_pair

MODES = ("vertex", "fragment")
QUICK_LODS = (0.05, 0.25, 1.0, 4.0)
QUICK_SIZE = (640, 360)
QUICK_SAMPLINGS = ("1", "ssaa4")
#: Enough interleaved rounds (16 or more) for the time gate's intervals to be narrow; cheap cases get more.
QUICK_PLAN = TimingPlan(warmup=2, min_frames=32, min_seconds=0.4, batch=2, max_seconds=3.0)
#: The full sweep's plan: a slow case (a 6 s frame of x16 with MSAA on a software rasterizer) stops after three
#: rounds once a side has 4 s of frames.
DEFAULT_PLAN = TimingPlan(warmup=2, min_frames=10, min_seconds=0.5, batch=2, max_seconds=4.0)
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
    reference_factor: int = REFERENCE_FACTOR   # the reference has reference_factor^2 shaded samples a pixel
    check_factor: int = CHECK_FACTOR           # the denser picture the reference is checked against; 0: none
    resume: bool = False
    ablate: bool = False
    extra_defines: dict = field(default_factory=dict)  # test-only shader switches, recorded in the results
    normal_matrix_error: bool = False   # test-only: a wrong normal matrix, to check the accuracy gate
    clock: object = time.perf_counter

    @classmethod
    def quick(cls, **kwargs) -> "RunConfig":
        base = dict(lods=QUICK_LODS, sizes=[QUICK_SIZE], plan=QUICK_PLAN, samplings=QUICK_SAMPLINGS)
        base.update({k: v for k, v in kwargs.items() if v is not None})
        return cls(**base)


@dataclass(frozen=True, eq=False)
class Reference:
    """The ground truth of one view at one size: the picture (h, w, 3) float64 in [0, 1] and its highlights."""

    image: np.ndarray
    highlights: metrics.Highlights


@dataclass
class SizeContext:
    """What every case of one size shares: the references per view, the finest level's per-fragment picture per
    view at the sampling being run, and the calibration draw."""

    size: tuple[int, int]
    references: dict
    calibration: object
    finest: dict = field(default_factory=dict)
    sampling_terms: dict = field(default_factory=dict)  # view -> the sampling cause's highlight SSIM

    def sampling_term(self, view: int) -> float:
        """Per-fragment at the finest level with this sampling against the reference: one value per view."""
        if view not in self.sampling_terms:
            found = self.references[view].highlights
            ssim = metrics.ssim_map(self.finest[view], self.references[view].image)
            self.sampling_terms[view] = metrics.masked_mean(ssim, found.mask, empty_reason=found.reason).value
        return self.sampling_terms[view]


# The run ------------------------------------------------------------------------------------------------------
def run_sweep(config: RunConfig, *, log=print) -> Path:
    """Run the sweep into config.out; returns the folder. Rows are saved as each case finishes; answer.json is
    written at the end."""
    scene = load_scene(config.scene) if config.scene else Scene()
    sizes = [tuple(s) for s in (config.sizes or [scene.resolution])]
    samplings = parse_samplings(config.samplings)
    _check_reference(config, samplings)
    model = meshes.load(config.model)
    ladder_progress = Progress(len(set(config.lods)), "ladder")
    levels = meshes.lod_ladder(model, config.lods, method=config.method,
                               progress=lambda i, n, label: ladder_progress.step(label))
    views = list(range(len(scene.views)))
    with GLContext() as gl:
        header = _header(config, scene, model, levels, sizes, samplings, views, gl)
        store = ResultsStore(config.out, header, resume=config.resume)
        todo = {k for k in map(tuple, header["planned"]) if k not in store.done}
        if config.resume:
            log(f"resume: {len(store.doc['rows'])} rows kept, {len(todo) // 2} case(s) to run")
        progress = Progress(len(todo) // 2, "sweep")
        for size in sizes:
            if any(k[-2:] == size for k in todo):
                _run_size(gl, scene, size, samplings, levels, views, todo, config, store, progress)
        if config.ablate:
            store.doc["ablation"] = _ablation(gl, scene, sizes[0], levels, config, progress_log=log)
        _finish(store, config)
    return store.folder


def _check_reference(config: RunConfig, samplings) -> None:
    shaded = config.reference_factor ** 2
    if shaded < 16:
        raise BenchError(f"the reference needs at least 16 shaded samples a pixel (4x4), got {shaded}")
    top = max(samplings, key=lambda s: s.shaded_samples)
    if top.shaded_samples >= shaded:
        raise BenchError(f"--samples {top.name} shades {top.shaded_samples} samples a pixel, as many as the "
                         f"reference ({shaded}): the reference must stand above every candidate; ask for fewer")


def _header(config, scene, model, levels, sizes, samplings, views, gl) -> dict:
    finest = levels[-1]
    k = config.reference_factor
    return {"model": model.name, "source": str(config.model), "scene": scene.to_dict(),
            "environment": fingerprint(gl), "started": datetime.now(timezone.utc).isoformat(timespec="seconds"),
            "ladder": [lv.info() for lv in levels],
            "samplings": [{"sampling": s.name, "kind": s.kind, "samples": s.samples, "shaded_samples":
                           s.shaded_samples, "description": s.describe()} for s in samplings],
            "targets": list(config.targets),
            "planned": [[model.name, lv.label, m, s.name, s.samples, v, w, h] for (w, h) in sizes for s in samplings
                        for lv in levels for v in views for m in MODES],
            "timing_plan": asdict(config.plan),
            "reference": {"lod": finest.label, "mode": "fragment", "sampling": f"ssaa{k * k}",
                          "samples_per_pixel": k * k, "checked_against": config.check_factor ** 2 or None},
            "references": [],
            "calibration": {"version": calibration_draw.VERSION, "draw": calibration_draw.DESCRIPTION},
            "test_switches": {"defines": config.extra_defines, "normal_matrix_error": config.normal_matrix_error},
            "parts": [{"name": p.name, "material": p.material.name, "triangles": p.triangle_count,
                       "opacity": p.material.opacity} for p in model.parts],
            "diagnostics": {"isolated_vertices": model.diagnostics.isolated_vertices,
                            "degenerate_triangles": model.diagnostics.degenerate_triangles,
                            "skipped_parts": list(model.diagnostics.skipped_parts)}}


def _run_size(gl, scene, size, samplings, levels, views, todo, config, store, progress) -> None:
    references = _references(gl, scene, size, levels[-1], views, config, store)
    calibration = calibration_draw.Calibration(gl, size)
    try:
        context = SizeContext(size, references, calibration)
        for sampling in samplings:
            if any(k[3] == sampling.name and k[-2:] == size for k in todo):
                _run_sampling(gl, scene, context, sampling, levels, views, todo, config, store, progress)
    finally:
        calibration.release()


def _run_sampling(gl, scene, context, sampling, levels, views, todo, config, store, progress) -> None:
    """Every case of one size and sampling, finest level first: its per-fragment pictures are what the other
    levels' geometry term is measured against."""
    w, h = context.size
    renderer = Renderer(gl, scene.with_resolution(w, h), context.size, sampling)
    renderer.normal_matrix_error = config.normal_matrix_error
    context.finest, context.sampling_terms = {}, {}
    model_name = store.doc["model"]
    try:
        for level in reversed(levels):
            pending = [v for v in views if (model_name, level.label, "vertex", sampling.name, sampling.samples, v,
                                            w, h) in todo]
            finest = level is levels[-1]
            if not pending and not finest:
                continue
            mesh = renderer.upload(level.model)
            try:
                if finest:
                    for v in (v for v in views if v not in pending):
                        context.finest[v] = renderer.render(mesh, "fragment", v,
                                                            extra_defines=config.extra_defines).astype(np.float64)
                for v in pending:
                    rows = _case(renderer, context, mesh, level, v, sampling, config, store, finest)
                    store.add(rows)
                    progress.step(f"{level.label} {sampling.name} view {v} {w}x{h}: cost ratio "
                                  f"{rows[1]['cost_ratio']:.2f}, highlight SSIM vertex "
                                  f"{rows[0]['ssim_highlight_ref']:.3f} fragment {rows[1]['ssim_highlight_ref']:.3f}")
            finally:
                mesh.release()
    finally:
        renderer.release()


def _finish(store: ResultsStore, config: RunConfig) -> None:
    rows = store.doc["rows"]
    store.doc["cost_model"] = {
        mode: {s: costmodel.fit([r["frame_ms"] for r in sel], [r["triangles"] for r in sel],
                                [r["width"] * r["height"] for r in sel])
               for s in dict.fromkeys(r["sampling"] for r in rows)
               for sel in [[r for r in rows if r["mode"] == mode and r["sampling"] == s]]}
        for mode in MODES}
    store.doc["finished"] = datetime.now(timezone.utc).isoformat(timespec="seconds")
    store.save()
    write_answer(store.folder, store.doc)


# References ---------------------------------------------------------------------------------------------------
def _supersampled(gl, scene, size, factor: int, model, views, specular_only=None) -> dict:
    """Per view: (picture, specular-only picture or None) of `model` per fragment, drawn factor x factor times
    larger and box-filtered down, (h, w, 3) float64 in [0, 1]; the second with `specular_only` effects."""
    w, h = size
    renderer = Renderer(gl, scene.with_resolution(w * factor, h * factor), (w * factor, h * factor), SINGLE)
    mesh = renderer.upload(model)

    def picture(view, effects=None):
        renderer.draw(mesh, "fragment", view, effects=effects, background=None if effects is None else (0, 0, 0))
        return metrics.downsample(renderer.read_u8(), factor) / 255.0
    try:
        return {v: (picture(v), picture(v, specular_only) if specular_only else None) for v in views}
    finally:
        mesh.release()
        renderer.release()


def _references(gl, scene, size, finest, views, config, store) -> dict:
    """Per view: the reference (per-fragment, finest level, reference_factor^2 shaded samples a pixel) and its
    highlight mask from a specular-only pass of the same; the reference is checked against a denser one."""
    w, h = size
    fx = effects_for(scene, [apply_overrides(p.material, scene) for p in finest.model.parts])
    specular_only = replace(fx, ambient=False, diffuse=False) if fx.specular else None
    pictures = _supersampled(gl, scene, size, config.reference_factor, finest.model, views, specular_only)
    references = {}
    for v in views:
        image, spec = pictures[v]
        found = metrics.highlights(spec) if spec is not None else metrics.no_highlights(
            image.shape[:2], "no specular term: the scene and materials call for none (Ks or Cs is 0 everywhere), "
                             "so there are no highlights to judge")
        references[v] = Reference(image, found)
        save_png(store.folder / "renders" / render_name("reference", view=v, width=w, height=h), image)
        save_png(store.folder / "renders" / render_name("highlights", view=v, width=w, height=h),
                 np.repeat(found.mask[..., None], 3, axis=2).astype(float))
    checks = _check_against_denser(gl, scene, size, finest, views, references, config)
    entries = [e for e in store.doc.get("references", []) if (e["width"], e["height"]) != size]
    entries += [{"width": w, "height": h, "view": v, **references[v].highlights.info(), **checks[v]} for v in views]
    store.doc["references"] = entries
    return references


def _check_against_denser(gl, scene, size, finest, views, references, config) -> dict:
    """Per view: how far the reference is from the same picture with check_factor^2 samples a pixel (SSIM over
    the picture and over its highlights), or why that was not measured."""
    k = config.check_factor
    w, h = size
    if not k:
        return {v: {"check_note": "not checked (check_factor 0)"} for v in views}
    if max(w, h) * k > 16384:
        return {v: {"check_note": f"not checked: {w * k}x{h * k} is over the 16384 a side GL allows"}
                for v in views}
    denser = _supersampled(gl, scene, size, k, finest.model, views)
    out = {}
    for v in views:
        ref = references[v]
        ssim = metrics.ssim_map(ref.image, denser[v][0])
        masked = metrics.masked_mean(ssim, ref.highlights.mask, empty_reason=ref.highlights.reason)
        out[v] = {"check_samples": k * k, "check_ssim": float(ssim.mean()), "check_ssim_highlight": masked.value,
                  "check_note": masked.reason}
    return out


# One case -----------------------------------------------------------------------------------------------------
def _frame(renderer, mesh, mode, view, defines, gpu_time: bool):
    """One timed frame; with gpu_time, inside a timer query (skipped where it would time no GPU)."""
    if not gpu_time:
        def run():
            renderer.draw(mesh, mode, view, extra_defines=defines)
            renderer.finish()
        return run

    def run_with_query():
        with renderer.gpu_timer() as gpu:
            renderer.draw(mesh, mode, view, extra_defines=defines)
            renderer.finish()
        return gpu["ns"]
    return run_with_query


def _case(renderer, context, mesh, level, view, sampling: Sampling, config, store, finest: bool) -> list[dict]:
    """Both modes and the calibration draw timed in interleaved rounds; the pictures are each mode's last timed
    frame; then their metrics."""
    defines = config.extra_defines
    gpu_note = _gpu_note(renderer.gl.renderer)
    timing = measure_interleaved([_frame(renderer, mesh, "vertex", view, defines, not gpu_note),
                                  _frame(renderer, mesh, "fragment", view, defines, not gpu_note),
                                  context.calibration.frame], config.plan, clock=config.clock)
    images = {mode: renderer.read(mode).astype(np.float64) for mode in MODES}
    submit_ms = renderer.last_submit_s * 1e3
    if finest:
        context.finest[view] = images["fragment"]
    accuracy = _accuracy(images, context.references[view], context.finest[view], context.sampling_term(view))
    common = {"model": store.doc["model"], **_level_columns(level), "sampling": sampling.name,
              "samples": sampling.samples, "shaded_samples": sampling.shaded_samples, "view": view,
              "view_name": renderer.scene.views[view].name, "width": context.size[0], "height": context.size[1],
              "effects": renderer.effects(mesh).label(), "batch": timing.batch, "submit_ms": submit_ms,
              "calibration_ms": float(np.median(timing.samples[2]) * 1e3)}
    cost = ratio_summary(timing.ratios(1, 0))
    rows = []
    for index, mode in enumerate(MODES):
        stats = summarize(np.asarray(timing.samples[index]) * 1e3)
        relative = ratio_summary(timing.ratios(index, 2))
        rows.append({**common, "mode": mode, "frames": stats["n"], "frame_ms": stats["median"],
                     "frame_ms_p10": stats["p10"], "frame_ms_p90": stats["p90"], "frame_ms_iqr": stats["iqr"],
                     "frame_ms_ci_low": stats["ci_low"], "frame_ms_ci_high": stats["ci_high"],
                     **_gpu_columns(timing.gpu[index], stats["median"], gpu_note),
                     "cost_ratio": cost["ratio"], "cost_ratio_ci_low": cost["ci_low"],
                     "cost_ratio_ci_high": cost["ci_high"], "frame_per_calibration": relative["ratio"],
                     "frame_per_calibration_ci_low": relative["ci_low"],
                     "frame_per_calibration_ci_high": relative["ci_high"], **accuracy[mode],
                     "samples_ms": [s * 1e3 for s in timing.samples[index]], "ratios": timing.ratios(1, 0),
                     "calibration_ratios": timing.ratios(index, 2)})
    _save_pictures(store, images, level.label, sampling.name, view, context.size)
    return rows


def _level_columns(level) -> dict:
    return {"lod": level.label, "fraction": level.fraction, "method": level.method,
            "triangles": level.achieved_triangles, "vertices": level.vertices,
            "geometric_error": level.hausdorff_max, "geometric_error_mean": level.hausdorff_mean}


def _gpu_note(gl_renderer: str) -> str:
    if SOFTWARE_RENDERERS.search(gl_renderer or ""):
        return f"no GPU time: {gl_renderer} is a software rasterizer, its timer query times no GPU work"
    return ""


def _gpu_columns(gpu_ns, frame_ms: float, note: str) -> dict:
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


def _accuracy(images: dict, reference: Reference, finest_fragment: np.ndarray, sampling: float) -> dict:
    """Per mode: the error against the reference (whole, highlights, PSNR, FLIP) and the highlight SSIM split by
    cause, each on the reference's highlight mask:
    shading  : this picture against per-fragment at the same level and samples (1 for per-fragment);
    geometry : per-fragment at this level against per-fragment at the finest level, same samples;
    sampling : per-fragment at the finest level with these samples against the reference (given: it is the
      same for every level, SizeContext.sampling_term).
    bounded_by names the cause with the lowest of the three."""
    found = reference.highlights

    def highlight(a, b) -> metrics.Masked:
        return metrics.masked_mean(metrics.ssim_map(a, b), found.mask, empty_reason=found.reason)

    fragment = images["fragment"]
    pair = metrics.ssim_map(images["vertex"], fragment)
    shading = {"vertex": metrics.masked_mean(pair, found.mask, empty_reason=found.reason).value, "fragment": 1.0}
    geometry = highlight(fragment, finest_fragment).value
    out = {}
    for mode, image in images.items():
        ref_map = metrics.ssim_map(image, reference.image)
        total = metrics.masked_mean(ref_map, found.mask, empty_reason=found.reason)
        causes = {"shading": shading[mode] if found.pixels else float("nan"), "geometry": geometry,
                  "sampling": sampling}
        finite = {c: v for c, v in causes.items() if np.isfinite(v)}
        out[mode] = {"ssim_pair": float(pair.mean()), "ssim_ref": float(ref_map.mean()),
                     "ssim_highlight_ref": total.value,
                     **{f"ssim_highlight_{c}": v for c, v in causes.items()},
                     "bounded_by": min(finite, key=finite.get) if finite else "",
                     "psnr_ref": metrics.psnr(reference.image, image), "flip_ref": metrics.flip(reference.image, image),
                     "highlight_pixels": total.pixels, "highlight_threshold": found.threshold,
                     "highlight_note": total.reason}
    return out


def _save_pictures(store, images, lod, sampling, view, size) -> None:
    w, h = size
    renders = store.folder / "renders"
    for mode in MODES:
        save_png(renders / render_name(mode, lod=lod, sampling=sampling, view=view, width=w, height=h), images[mode])
    save_png(renders / render_name("diff", lod=lod, sampling=sampling, view=view, width=w, height=h),
             metrics.difference_heatmap(images["vertex"], images["fragment"]))


# Ablation -----------------------------------------------------------------------------------------------------
def _ablation(gl, scene, size, levels, config, progress_log=print) -> list[dict]:
    """What each effect costs: full shader against the variant without it, interleaved, per mode, at the level
    nearest the original, view 0, one sample a pixel."""
    level = min(levels, key=lambda lv: abs(np.log(lv.fraction)))
    renderer = Renderer(gl, scene.with_resolution(*size), size)
    mesh = renderer.upload(level.model)
    fx = renderer.effects(mesh)
    out = []
    try:
        for term in fx.names:
            variant = fx.without(term)
            for mode in MODES:
                def frame(effects, mode=mode):
                    def run():
                        renderer.draw(mesh, mode, 0, effects=effects)
                        renderer.finish()
                    return run
                timing = measure_pair(frame(variant), frame(fx), config.plan, clock=config.clock)
                ratio = ratio_summary(timing.ratios)
                full_ms, without_ms = np.median(timing.b) * 1e3, np.median(timing.a) * 1e3
                out.append({"term": term, "mode": mode, "lod": level.label, "width": size[0], "height": size[1],
                            "full_ms": full_ms, "without_ms": without_ms, "cost_ms": full_ms - without_ms,
                            "ratio": ratio["ratio"], "ratio_ci_low": ratio["ci_low"],
                            "ratio_ci_high": ratio["ci_high"]})
                progress_log(f"ablation {term} ({mode}): {full_ms - without_ms:+.2f} ms, {ratio['ratio']:.3f}x")
    finally:
        mesh.release()
        renderer.release()
    return out


__all__ = ["MODES", "RunConfig", "run_sweep"]
