"""Plots from the results table (matplotlib, Agg), returned as PNG bytes. The same colour per mode everywhere."""
from __future__ import annotations

import io

import numpy as np
import pandas as pd

COLORS = {"vertex": "#d95f02", "fragment": "#1b9e77"}
LABELS = {"vertex": "per-vertex (Gouraud)", "fragment": "per-fragment (Phong)"}


def _figure(width=6.4, height=4.0):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(width, height), dpi=100)
    ax.grid(True, alpha=0.3)
    return fig, ax


def _png(fig) -> bytes:
    import matplotlib.pyplot as plt
    buffer = io.BytesIO()
    fig.tight_layout()
    fig.savefig(buffer, format="png")
    plt.close(fig)
    return buffer.getvalue()


def _finite(value) -> bool:
    """A number that is there: results JSON writes NaN as null."""
    return value is not None and np.isfinite(value)


def frame_time(configs: pd.DataFrame, cost_model: dict) -> bytes:
    fig, ax = _figure()
    for mode, c in configs.groupby("mode"):
        c = c.sort_values("triangles")
        err = [c.frame_ms - c.frame_ms_ci_low, c.frame_ms_ci_high - c.frame_ms]
        ax.errorbar(c.triangles, c.frame_ms, yerr=err, fmt="o", color=COLORS[mode], label=LABELS[mode], capsize=3)
        fit = cost_model.get(mode, {})
        if fit and _finite(fit.get("ms_per_mtri")):
            x = np.geomspace(c.triangles.min(), c.triangles.max(), 50)
            pixels = float((c.width * c.height).iloc[0]) / 1e6
            pix_term = fit["ms_per_mpix"] * pixels if _finite(fit.get("ms_per_mpix")) else 0.0
            ax.plot(x, fit["a_ms"] + fit["ms_per_mtri"] * x / 1e6 + pix_term, "--", color=COLORS[mode],
                    label=f"fit {mode}: {fit['ms_per_mtri']:.2f} ms/Mtri")
    ax.set(xscale="log", yscale="log", xlabel="triangles", ylabel="frame time (ms, median, 95% CI)",
           title="Frame time against triangles")
    ax.legend(fontsize=8)
    return _png(fig)


def accuracy(configs: pd.DataFrame) -> bytes:
    import matplotlib.pyplot as plt
    plt.switch_backend("Agg")
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6), dpi=100)
    for ax, column, label in zip(axes, ("ssim_ref", "ssim_highlight_ref", "flip_ref"),
                                 ("SSIM against reference", "highlight SSIM against reference",
                                  "FLIP against reference (lower is better)")):
        for mode, c in configs.groupby("mode"):
            c = c.sort_values("triangles")
            ax.plot(c.triangles, c[column], "o-", color=COLORS[mode], label=LABELS[mode])
        ax.set(xscale="log", xlabel="triangles", ylabel=label)
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8)
    return _png(fig)


def pareto(configs: pd.DataFrame) -> bytes:
    fig, ax = _figure()
    for mode, c in configs.groupby("mode"):
        ax.scatter(c.frame_ms, c.ssim_highlight_ref, color=COLORS[mode], label=LABELS[mode])
        for _, r in c.iterrows():
            ax.annotate(r["lod"], (r.frame_ms, r.ssim_highlight_ref), fontsize=7, xytext=(3, 3),
                        textcoords="offset points")
    both = configs.sort_values("frame_ms")
    front, best = [], -np.inf
    for _, r in both.iterrows():
        if r.ssim_highlight_ref > best:
            front.append(r)
            best = r.ssim_highlight_ref
    if front:
        f = pd.DataFrame(front)
        ax.step(f.frame_ms, f.ssim_highlight_ref, where="post", color="#555", alpha=0.6, label="Pareto front")
    ax.set(xscale="log", xlabel="frame time (ms, median)", ylabel="highlight SSIM against reference",
           title="What accuracy costs: both modes")
    ax.legend(fontsize=8)
    return _png(fig)


def cost_ratio(df: pd.DataFrame) -> bytes:
    fig, ax = _figure()
    f = df[df["mode"] == "fragment"].groupby("lod").agg(
        triangles=("triangles", "first"), ratio=("cost_ratio", "median"), low=("cost_ratio_ci_low", "min"),
        high=("cost_ratio_ci_high", "max")).sort_values("triangles")
    ax.plot(f.triangles, f.ratio, "o-", color=COLORS["fragment"], label="fragment / vertex (median over views)")
    ax.fill_between(f.triangles, f.low, f.high, color=COLORS["fragment"], alpha=0.2, label="95% CI (widest view)")
    ax.axhline(1.0, color="#555", lw=0.8)
    ax.set(xscale="log", xlabel="triangles", ylabel="cost ratio (fragment / vertex)",
           title="Cost ratio measured pair by pair, interleaved")
    ax.legend(fontsize=8)
    return _png(fig)


def ablation(items: list[dict]) -> bytes:
    fig, ax = _figure()
    a = pd.DataFrame(items)
    terms = list(dict.fromkeys(a.term))
    x = np.arange(len(terms))
    for i, mode in enumerate(("vertex", "fragment")):
        m = a[a["mode"] == mode].set_index("term").reindex(terms)
        ax.bar(x + (i - 0.5) * 0.38, m.cost_ms, width=0.38, color=COLORS[mode], label=LABELS[mode])
    ax.set_xticks(x, terms)
    ax.axhline(0, color="#555", lw=0.8)
    ax.set(ylabel="cost of the term (ms a frame)", title="What each effect costs (full minus without it)")
    ax.legend(fontsize=8)
    return _png(fig)


def pixels(df: pd.DataFrame) -> bytes:
    fig, ax = _figure()
    for mode, c in df.groupby("mode"):
        g = c.groupby(["width", "height"]).frame_ms.median().reset_index()
        ax.plot(g.width * g.height, g.frame_ms, "o-", color=COLORS[mode], label=LABELS[mode])
    ax.set(xscale="log", yscale="log", xlabel="pixels", ylabel="frame time (ms, median)",
           title="Frame time against pixels")
    ax.legend(fontsize=8)
    return _png(fig)
