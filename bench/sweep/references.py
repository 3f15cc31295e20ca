"""The references: per-fragment pictures of the finest level, supersampled, with their highlight and region masks,
each checked against a denser one."""
from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from meshes import limits
from bench.results.document import ReferenceEntry
from bench.results.schema import clean, render_name
from shading import Renderer, effects_for
from shading.renderer import apply_overrides
from shading.sampling import SINGLE

from .. import metrics
from ..casework import Reference
from ..errors import BenchError
from ..images import save_png


def _supersampled(run, size, factor: int, specular_only=None, regions=None) -> dict:
    """Per view of the run (plan.Run): (picture, specular-only picture or None, region masks) of the finest level
    per fragment, drawn factor x factor times larger and box-filtered down, (h, w, 3) float64 in [0, 1]; the
    second with `specular_only` effects; the third, with `regions` ({name: part indices}), the pixels at least
    half of whose samples show one of the region's parts (their time added to the run's wall_seconds)."""
    w, h = size
    sweep, store = run.sweep, run.store
    model = sweep.finest.model
    renderer = Renderer(run.gl, sweep.scene.with_resolution(w * factor, h * factor), (w * factor, h * factor),
                        SINGLE)
    mesh = renderer.upload(model, sweep.bounds)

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
        store.spend("regions", time.perf_counter() - start)
        return out
    try:
        return {v: (picture(v), picture(v, specular_only) if specular_only else None, masks(v))
                for v in sweep.views}
    finally:
        mesh.release()
        renderer.release()


def draw_references(run, size) -> dict:
    """Per view of the run (plan.Run): the reference (per-fragment, finest level, reference_factor^2 shaded
    samples a pixel) and its highlight mask from a specular-only pass of the same; the reference is checked
    against a denser one."""
    w, h = size
    scene, views, store = run.sweep.scene, run.sweep.views, run.store
    fx = effects_for(scene, [apply_overrides(p.material, scene) for p in run.sweep.finest.model.parts])
    specular_only = replace(fx, ambient=False, diffuse=False) if fx.specular else None
    regions = {r.name: r.parts for r in store.results.regions}
    pictures = _supersampled(run, size, run.config.reference_factor, specular_only, regions)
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
        save_png(store.folder / "renders" / render_name("reference", view=v, size=(w, h)), image)
        for kind, region, mask in [("highlights", None, found.mask)] + [("region", n, m) for n, m in masks.items()]:
            save_png(store.folder / "renders" / render_name(kind, view=v, size=(w, h), region=region),
                     np.repeat(mask[..., None], 3, axis=2).astype(float))
    checks = _check_against_denser(run, size, references)
    store.set_references(size, [ReferenceEntry.read(clean({"width": w, "height": h, "view": v,
                                                           **references[v].highlights.info(), **checks[v]}))
                                 for v in views])
    return references


def _check_against_denser(run, size, references: dict) -> dict:
    """Per view: how far the reference is from the same picture with check_factor^2 samples a pixel (SSIM over
    the picture and over its highlights), or why that was not measured."""
    k, views = run.config.check_factor, run.sweep.views
    w, h = size
    if not k:
        return {v: {"check_note": "not checked (check_factor 0)"} for v in views}
    if max(w, h) * k > limits.MAX_FRAMEBUFFER_SIDE:
        return {v: {"check_note": f"not checked: {w * k}x{h * k} is over the {limits.MAX_FRAMEBUFFER_SIDE} a side "
                                  "GL allows"} for v in views}
    denser = _supersampled(run, size, k)
    out = {}
    for v in views:
        ref = references[v]
        ssim = metrics.ssim_map(ref.image, denser[v][0])
        masked = metrics.masked_mean(ssim, ref.highlights.mask, empty_reason=ref.highlights.reason)
        out[v] = {"check_samples": k * k, "check_ssim": float(ssim.mean()), "check_ssim_highlight": masked.value,
                  "check_note": masked.reason}
    return out
