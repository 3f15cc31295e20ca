"""The sweep: LOD levels x modes x views x sizes, timed interleaved, compared with a supersampled reference."""
from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field, replace
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

import meshes
from meshes.lod import DEFAULT_TARGETS
from shading import GLContext, Renderer, Scene, load_scene
from shading import calibration as calibration_draw

from . import costmodel, metrics
from .environment import fingerprint
from .progress import Progress
from .stats import ratio_summary, summarize
from .store import ResultsStore
from .timing import TimingPlan, measure_interleaved, measure_pair

QUICK_LODS = (0.05, 0.25, 1.0, 4.0)
QUICK_SIZE = (640, 360)
#: Enough interleaved rounds (16 or more) for the time gate's intervals to be narrow; cheap cases get more.
QUICK_PLAN = TimingPlan(warmup=2, min_frames=32, min_seconds=0.4, batch=2)


@dataclass
class RunConfig:
    model: str = "builtin:car"
    scene: Path | None = None
    out: Path = Path("out")
    sizes: list | None = None           # [(w, h)], default: the scene's resolution
    lods: tuple = DEFAULT_TARGETS
    method: str = "fast-simplification"
    plan: TimingPlan = field(default_factory=TimingPlan)
    supersample: int = 2                # the reference has supersample^2 samples a pixel
    resume: bool = False
    ablate: bool = False
    extra_defines: dict = field(default_factory=dict)  # test-only shader switches, recorded in the results
    normal_matrix_error: bool = False   # test-only: a wrong normal matrix, to check the accuracy gate
    clock: object = time.perf_counter

    @classmethod
    def quick(cls, **kwargs) -> "RunConfig":
        base = dict(lods=QUICK_LODS, sizes=[QUICK_SIZE], plan=QUICK_PLAN)
        base.update({k: v for k, v in kwargs.items() if v is not None})
        return cls(**base)


def _png(store: ResultsStore, name: str, image) -> None:
    from .commands import save_png
    save_png(store.folder / "renders" / name, image)


def _frame(renderer, mesh, mode, view, defines):
    def run():
        with renderer.gpu_timer() as gpu:
            renderer.draw(mesh, mode, view, extra_defines=defines)
            renderer.finish()
        return gpu["ns"]
    return run


def _level_info(level) -> dict:
    return {"lod": level.label, "fraction": level.fraction, "method": level.method,
            "requested_triangles": level.requested_triangles, "triangles": level.achieved_triangles,
            "vertices": level.vertices, "seconds": level.seconds, "hausdorff_max": level.hausdorff_max,
            "hausdorff_mean": level.hausdorff_mean, "kept_parts": level.kept_parts, "note": level.note}


def run_sweep(config: RunConfig, *, log=print) -> Path:
    """Run the sweep into config.out; returns the folder. Rows are saved as each case finishes."""
    scene = load_scene(config.scene) if config.scene else Scene()
    sizes = [tuple(s) for s in (config.sizes or [scene.resolution])]
    views = list(range(len(scene.views)))
    model = meshes.load(config.model)
    ladder_progress = Progress(len(set(config.lods)), "ladder")
    levels = meshes.lod_ladder(model, config.lods, method=config.method,
                               progress=lambda i, n, label: ladder_progress.step(label))
    finest = levels[-1]
    started = datetime.now(timezone.utc).isoformat(timespec="seconds")
    with GLContext() as gl:
        header = {"model": model.name, "source": str(config.model), "scene": scene.to_dict(),
                  "environment": fingerprint(gl), "started": started, "ladder": [_level_info(lv) for lv in levels],
                  "planned": [[model.name, lv.label, m, v, w, h] for (w, h) in sizes for lv in levels
                              for v in views for m in ("vertex", "fragment")],
                  "timing_plan": asdict(config.plan),
                  "reference": {"lod": finest.label, "mode": "fragment", "samples_per_pixel": config.supersample ** 2},
                  "test_switches": {"defines": config.extra_defines, "normal_matrix_error": config.normal_matrix_error},
                  "parts": [{"name": p.name, "material": p.material.name, "triangles": p.triangle_count,
                             "opacity": p.material.opacity} for p in model.parts],
                  "diagnostics": {"isolated_vertices": model.diagnostics.isolated_vertices,
                                  "degenerate_triangles": model.diagnostics.degenerate_triangles,
                                  "skipped_parts": list(model.diagnostics.skipped_parts)}}
        store = ResultsStore(config.out, header, resume=config.resume)
        done = store.done
        todo = [(size, lv, v) for size in sizes for lv in levels for v in views
                if any((model.name, lv.label, m, v, *size) not in done for m in ("vertex", "fragment"))]
        if config.resume:
            log(f"resume: {len(done)} rows kept, {len(todo)} case(s) to run")
        progress = Progress(len(todo), "sweep")
        store.doc["calibration"] = {"version": calibration_draw.VERSION, "draw": calibration_draw.DESCRIPTION}
        for size in sizes:
            size_todo = [(lv, v) for s, lv, v in todo if s == size]
            if not size_todo:
                continue
            refs, masks = _references(gl, scene, size, finest, views, config, store)
            renderer = Renderer(gl, scene.with_resolution(*size), size)
            renderer.normal_matrix_error = config.normal_matrix_error
            calibration = calibration_draw.Calibration(gl, size)
            for level in levels:
                level_views = [v for lv, v in size_todo if lv is level]
                if not level_views:
                    continue
                mesh = renderer.upload(level.model)
                fx = renderer.effects(mesh)
                for v in level_views:
                    rows = _case(renderer, calibration, mesh, fx, level, v, size, refs[v], masks[v], config, store,
                                 model.name, scene)
                    store.add(rows)
                    progress.step(f"{level.label} view {v} {size[0]}x{size[1]}: cost ratio "
                                  f"{rows[1]['cost_ratio']:.2f}, highlight SSIM {rows[0]['ssim_highlight_pair']:.3f}")
                mesh.release()
            calibration.release()
            renderer.release()
        if config.ablate:
            store.doc["ablation"] = _ablation(gl, scene, sizes[0], levels, config, progress_log=log)
        store.doc["cost_model"] = {mode: costmodel.fit([r["frame_ms"] for r in rows], [r["triangles"] for r in rows],
                                                       [r["width"] * r["height"] for r in rows])
                                   for mode in ("vertex", "fragment")
                                   for rows in [[r for r in store.doc["rows"] if r["mode"] == mode]]}
        store.doc["finished"] = datetime.now(timezone.utc).isoformat(timespec="seconds")
        store.save()
    return store.folder


def _references(gl, scene, size, finest, views, config, store):
    """Per view: the supersampled per-fragment picture of the finest level, and the highlight mask from a
    specular-only pass of the same."""
    w, h = size
    k = config.supersample
    renderer = Renderer(gl, scene.with_resolution(w * k, h * k), (w * k, h * k))
    mesh = renderer.upload(finest.model)
    fx = renderer.effects(mesh)
    specular_only = replace(fx, ambient=False, diffuse=False)
    refs, masks = {}, {}
    for v in views:
        refs[v] = metrics.downsample(renderer.render(mesh, "fragment", v), k)
        if fx.specular:
            spec = metrics.downsample(renderer.render(mesh, "fragment", v, effects=specular_only), k)
            masks[v] = metrics.highlight_mask(spec)
        else:
            masks[v] = np.zeros(refs[v].shape[:2], dtype=bool)
        _png(store, f"reference_v{v}_{w}x{h}.png", refs[v])
        _png(store, f"highlights_v{v}_{w}x{h}.png", np.repeat(masks[v][..., None], 3, axis=2).astype(float))
    mesh.release()
    renderer.release()
    return refs, masks


def _case(renderer, calibration, mesh, fx, level, view, size, ref, mask, config, store, model_name, scene):
    """Both modes and the calibration draw timed in interleaved rounds, then the pictures and their metrics."""
    w, h = size
    defines = config.extra_defines
    timing = measure_interleaved([_frame(renderer, mesh, "vertex", view, defines),
                                  _frame(renderer, mesh, "fragment", view, defines), calibration.frame],
                                 config.plan, clock=config.clock)
    cal_ms = float(np.median(timing.samples[2]) * 1e3)
    cost = timing.ratios(1, 0)
    images, submit = {}, {}
    for mode in ("vertex", "fragment"):
        images[mode] = renderer.render(mesh, mode, view, extra_defines=defines).astype(np.float64)
        submit[mode] = renderer.last_submit_s
    pair_map = metrics.ssim_map(images["vertex"], images["fragment"])
    pair_highlight = metrics.masked_mean(pair_map, mask)
    ratio = ratio_summary(cost)
    rows = []
    for index, mode in enumerate(("vertex", "fragment")):
        samples, gpu = timing.samples[index], timing.gpu[index]
        per_calibration = timing.ratios(index, 2)
        relative = ratio_summary(per_calibration)
        image = images[mode]
        stats = summarize(np.asarray(samples) * 1e3)
        ref_map = metrics.ssim_map(image, ref)
        ref_highlight = metrics.masked_mean(ref_map, mask)
        rows.append({
            "model": model_name, "lod": level.label, "fraction": level.fraction, "method": level.method,
            "triangles": level.achieved_triangles, "vertices": level.vertices, "mode": mode, "view": view,
            "view_name": scene.views[view].name, "width": w, "height": h, "effects": fx.label(),
            "frames": stats["n"], "frame_ms": stats["median"], "frame_ms_p10": stats["p10"],
            "frame_ms_p90": stats["p90"], "frame_ms_iqr": stats["iqr"], "frame_ms_ci_low": stats["ci_low"],
            "frame_ms_ci_high": stats["ci_high"],
            "gpu_ms": float(np.median(gpu) / 1e6) if gpu else float("nan"), "submit_ms": submit[mode] * 1e3,
            "cost_ratio": ratio["ratio"], "cost_ratio_ci_low": ratio["ci_low"], "cost_ratio_ci_high": ratio["ci_high"],
            "frame_per_calibration": relative["ratio"], "frame_per_calibration_ci_low": relative["ci_low"],
            "frame_per_calibration_ci_high": relative["ci_high"], "calibration_ms": cal_ms,
            "ssim_pair": float(pair_map.mean()), "ssim_highlight_pair": pair_highlight.value,
            "ssim_ref": float(ref_map.mean()), "ssim_highlight_ref": ref_highlight.value,
            "psnr_ref": metrics.psnr(ref, image), "flip_ref": metrics.flip(ref, image),
            "highlight_pixels": pair_highlight.pixels, "highlight_note": pair_highlight.reason,
            "geometric_error": level.hausdorff_max, "geometric_error_mean": level.hausdorff_mean,
            "samples_ms": [s * 1e3 for s in samples], "ratios": cost, "calibration_ratios": per_calibration,
        })
        _png(store, f"{level.label}_{mode}_v{view}_{w}x{h}.png", image)
    _png(store, f"{level.label}_diff_v{view}_{w}x{h}.png", metrics.difference_heatmap(images["vertex"],
                                                                                     images["fragment"]))
    return rows


def _ablation(gl, scene, size, levels, config, progress_log=print) -> list[dict]:
    """What each effect costs: full shader against the variant without it, interleaved, per mode, at the level
    nearest the original, view 0."""
    level = min(levels, key=lambda lv: abs(np.log(lv.fraction)))
    renderer = Renderer(gl, scene.with_resolution(*size), size)
    mesh = renderer.upload(level.model)
    fx = renderer.effects(mesh)
    out = []
    for term in fx.names:
        variant = fx.without(term)
        for mode in ("vertex", "fragment"):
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
                        "ratio": ratio["ratio"], "ratio_ci_low": ratio["ci_low"], "ratio_ci_high": ratio["ci_high"]})
            progress_log(f"ablation {term} ({mode}): {full_ms - without_ms:+.2f} ms, {ratio['ratio']:.3f}x")
    mesh.release()
    renderer.release()
    return out
