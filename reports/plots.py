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


def _png(fig, layout: bool = True) -> bytes:
    import matplotlib.pyplot as plt
    buffer = io.BytesIO()
    if layout:
        fig.tight_layout()
    fig.savefig(buffer, format="png")
    plt.close(fig)
    return buffer.getvalue()


def _finite(value) -> bool:
    """A number that is there: results JSON writes NaN as null."""
    return value is not None and np.isfinite(value)


_MARKERS = ("o", "s", "^", "D", "v", "P")
_STYLES = ("-", "--", ":", "-.")


def _by_sampling(configs: pd.DataFrame):
    """(sampling, marker, line style, its rows) for each sampling, in the sweep's order."""
    for i, (sampling, c) in enumerate(configs.groupby("sampling", sort=False)):
        yield sampling, _MARKERS[i % len(_MARKERS)], _STYLES[i % len(_STYLES)], c


def outside_intervals(configs: pd.DataFrame) -> list[str]:
    """The configurations whose frame time lies outside its own interval, one phrase each (none should: the
    answer's estimates and intervals come from the same samples; a hand-made or damaged file may still)."""
    low, high = configs["frame_ms_ci_low"], configs["frame_ms_ci_high"]
    bad = configs[(configs["frame_ms"] < low) | (configs["frame_ms"] > high)]
    return [f"{r['mode']} {r['lod']} {r['sampling']}: {r['frame_ms']:.3g} ms outside [{r['frame_ms_ci_low']:.3g}, "
            f"{r['frame_ms_ci_high']:.3g}]" for _, r in bad.iterrows()]


def error_bars(value: pd.Series, low: pd.Series, high: pd.Series) -> list:
    """matplotlib's yerr of intervals around values, an end on the wrong side of its value drawn at the value
    (outside_intervals names those; matplotlib refuses negative lengths), a missing end as no bar."""
    return [np.clip((value - low).fillna(0).to_numpy(dtype=float), 0, None),
            np.clip((high - value).fillna(0).to_numpy(dtype=float), 0, None)]


def frame_time(configs: pd.DataFrame, cost_model: dict) -> bytes:
    fig, ax = _figure()
    for sampling, marker, style, s in _by_sampling(configs):
        for mode, c in s.groupby("mode"):
            c = c.sort_values("triangles")
            err = error_bars(c.frame_ms, c.frame_ms_ci_low, c.frame_ms_ci_high)
            ax.errorbar(c.triangles, c.frame_ms, yerr=err, fmt=marker, color=COLORS[mode], capsize=3,
                        label=f"{LABELS[mode]}, {sampling}")
            fit = (cost_model.get(mode) or {}).get(sampling) or {}
            if _finite(fit.get("ms_per_mtri")):
                x = np.geomspace(c.triangles.min(), c.triangles.max(), 50)
                pixels = float((c.width * c.height).iloc[0]) / 1e6
                pix_term = fit["ms_per_mpix"] * pixels if _finite(fit.get("ms_per_mpix")) else 0.0
                ax.plot(x, fit["a_ms"] + fit["ms_per_mtri"] * x / 1e6 + pix_term, style, color=COLORS[mode],
                        lw=0.8)
    ax.set(xscale="log", yscale="log", xlabel="triangles", ylabel="frame time (ms, mean of views, 95% CI)",
           title="Frame time against triangles (lines: fitted cost model)")
    ax.legend(fontsize=7)
    return _png(fig)


def accuracy(configs: pd.DataFrame) -> bytes:
    import matplotlib.pyplot as plt
    plt.switch_backend("Agg")
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6), dpi=100)
    for ax, column, label in zip(axes, ("ssim_ref", "ssim_highlight_ref", "flip_ref"),
                                 ("SSIM against reference", "highlight SSIM against reference",
                                  "FLIP against reference (lower is better)")):
        for sampling, marker, style, s in _by_sampling(configs):
            for mode, c in s.groupby("mode"):
                c = c.sort_values("triangles")
                ax.plot(c.triangles, c[column], marker=marker, ls=style, color=COLORS[mode],
                        label=f"{LABELS[mode]}, {sampling}")
        ax.set(xscale="log", xlabel="triangles", ylabel=label)
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7)
    return _png(fig)


def pareto(configs: pd.DataFrame) -> bytes | None:
    """Frame time against highlight accuracy, with the front; None where no configuration has highlights."""
    judged = configs[np.isfinite(configs.ssim_highlight_ref)]
    if judged.empty:
        return None
    fig, ax = _figure()
    for sampling, marker, _, s in _by_sampling(judged):
        for mode, c in s.groupby("mode"):
            ax.scatter(c.frame_ms, c.ssim_highlight_ref, color=COLORS[mode], marker=marker,
                       label=f"{LABELS[mode]}, {sampling}")
            for _, r in c.iterrows():
                ax.annotate(r["lod"], (r.frame_ms, r.ssim_highlight_ref), fontsize=6, xytext=(3, 3),
                            textcoords="offset points")
    front, best = [], -np.inf
    for _, r in judged.sort_values("frame_ms").iterrows():
        if r.ssim_highlight_ref > best:
            front.append(r)
            best = r.ssim_highlight_ref
    f = pd.DataFrame(front)
    ax.step(f.frame_ms, f.ssim_highlight_ref, where="post", color="#555", alpha=0.6, label="Pareto front")
    ax.set(xscale="log", xlabel="frame time (ms, mean of views)", ylabel="highlight SSIM against reference",
           title="What accuracy costs")
    ax.legend(fontsize=7)
    return _png(fig)


def causes(configs: pd.DataFrame) -> bytes | None:
    """Per sampling, per level: the error (1 - highlight SSIM) of each cause alone, as grouped bars, and the
    total error of both modes as markers; None where nothing has highlights."""
    import matplotlib.pyplot as plt
    plt.switch_backend("Agg")
    if not np.isfinite(configs.ssim_highlight_ref).any():
        return None
    samplings = list(dict.fromkeys(configs.sampling))
    fig, axes = plt.subplots(1, len(samplings), figsize=(4.4 * len(samplings), 3.6), dpi=100, squeeze=False,
                             sharey=True)
    colors = {"shading": COLORS["vertex"], "geometry": "#7570b3", "sampling": "#666666"}
    for ax, sampling in zip(axes[0], samplings):
        v = configs[(configs["mode"] == "vertex") & (configs.sampling == sampling)].sort_values("triangles")
        f = configs[(configs["mode"] == "fragment") & (configs.sampling == sampling)].set_index("lod")
        x = np.arange(len(v))
        for i, cause in enumerate(colors):
            ax.bar(x + (i - 1) * 0.27, np.maximum(1 - v[f"ssim_highlight_{cause}"], 1e-4), width=0.27,
                   color=colors[cause], label=f"{cause} alone")
        ax.plot(x, np.maximum(1 - v.ssim_highlight_ref, 1e-4), "o", color="k", label="per-vertex, total")
        ax.plot(x, np.maximum(1 - f.reindex(v.lod).ssim_highlight_ref.values, 1e-4), "x", color=COLORS["fragment"],
                label="per-fragment, total")
        ax.set_xticks(x, v.lod, rotation=45, fontsize=7)
        ax.set(yscale="log", title=f"sampling {sampling}", xlabel="level")
        ax.grid(True, alpha=0.3, axis="y")
    axes[0][0].set_ylabel("1 - highlight SSIM (error)")
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=5, fontsize=7, frameon=False)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    return _png(fig, layout=False)


def cost_ratio(df: pd.DataFrame) -> bytes:
    fig, ax = _figure()
    for sampling, marker, _, s in _by_sampling(df[df["mode"] == "fragment"]):
        f = s.groupby("lod").agg(triangles=("triangles", "first"), ratio=("cost_ratio", "median"),
                                 low=("cost_ratio_ci_low", "min"), high=("cost_ratio_ci_high", "max"))
        f = f.sort_values("triangles")
        line, = ax.plot(f.triangles, f.ratio, marker=marker, label=f"{sampling}: median over views")
        ax.fill_between(f.triangles, f.low, f.high, color=line.get_color(), alpha=0.15)
    ax.axhline(1.0, color="#555", lw=0.8)
    ax.set(xscale="log", xlabel="triangles", ylabel="cost ratio (fragment / vertex)",
           title="Cost ratio, measured pair by pair, interleaved (band: widest 95% CI of the views)")
    ax.legend(fontsize=7)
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
