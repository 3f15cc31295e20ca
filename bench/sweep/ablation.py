"""The ablation: what each lighting term costs, the full shader against the variant without it."""
from __future__ import annotations

import numpy as np

from shading import MODES, Renderer

from ..timing import measure_pair
from ..timing.stats import ratio_summary
from .cases import timed_frame


def run_ablation(run) -> list[dict]:
    """What each effect costs: full shader against the variant without it, interleaved, per mode, at the level
    nearest the original, view 0, one sample a pixel, the run's (plan.Run) first size."""
    sweep, config = run.sweep, run.config
    size = sweep.sizes[0]
    level = min(sweep.levels, key=lambda lv: abs(np.log(lv.fraction)))
    out = []
    with Renderer(run.gl, sweep.scene.with_resolution(*size), size) as renderer, \
            renderer.upload(level.model, sweep.bounds) as mesh:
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
                run.log(f"ablation {term} ({mode}): {full_ms - without_ms:+.2f} ms, {ratio['ratio']:.3f}x")
    return out
