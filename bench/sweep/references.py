"""The references: per-fragment pictures of the finest level, supersampled, with their highlight and region masks,
each checked against a denser one."""
from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from meshes import limits
from reports.schema import render_name
from shading import Renderer, effects_for
from shading.renderer import apply_overrides
from shading.sampling import SINGLE

from .. import metrics
from ..casework import Reference
from ..errors import BenchError
from ..images import save_png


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
