"""Plots from the results table (matplotlib, Agg). The report's plots are inline SVG text (svg_text: crisp at any
zoom, text kept as text); the suite report's are PNG bytes (png_bytes). The same colour per mode everywhere."""
from __future__ import annotations

import io
import math
import re

import numpy as np
import pandas as pd

COLORS = {"vertex": "#d95f02", "fragment": "#1b9e77"}
LABELS = {"vertex": "per-vertex (Gouraud)", "fragment": "per-fragment (Phong)"}


def new_figure(width=6.4, height=4.0):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(width, height), dpi=100)
    ax.grid(True, alpha=0.3)
    return fig, ax


def png_bytes(fig, layout: bool = True) -> bytes:
    import matplotlib.pyplot as plt
    buffer = io.BytesIO()
    if layout:
        fig.tight_layout()
    fig.savefig(buffer, format="png")
    plt.close(fig)
    return buffer.getvalue()


def svg_text(fig, layout: bool = True) -> str:
    """The figure as an <svg> element to put inline in a page: no XML prologue, text as text (the page's
    sans-serif), scaled down with its container (its width in pt is its largest size)."""
    import matplotlib.pyplot as plt
    buffer = io.StringIO()
    if layout:
        fig.tight_layout()
    with plt.rc_context({"svg.fonttype": "none"}):  # the figure as laid out: a tight bbox would draw it twice
        fig.savefig(buffer, format="svg", metadata={"Creator": None, "Date": None, "Format": None, "Type": None})
    plt.close(fig)
    text = buffer.getvalue()
    text = text[text.index("<svg"):]
    # Inline in HTML, the parser gives <svg> its namespace (and xlink:href its own): no declarations, so the
    # page names no address at all.
    text = re.sub(r'\s+xmlns(:xlink)?="[^"]*"', "", text, count=2)
    return text.replace("<svg ", '<svg style="max-width: 100%; height: auto" ', 1)


def _finite(value) -> bool:
    """A number that is there: results JSON writes NaN as null."""
    return value is not None and np.isfinite(value)


_MARKERS = ("o", "s", "^", "D", "v", "P")
#: The accuracy a configuration of the answer carries (bench.analysis.findings.ACCURACY).
ACCURACY_KEY = "ssim_highlight_ref"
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


def with_frames(frame: pd.DataFrame) -> pd.DataFrame:
    """The rows with a frame time a log axis can show (finite, > 0): a run whose rows hold no frames (emptied
    samples) has none, and its time plots are left out (None), as a plot with nothing to show is."""
    ms = pd.to_numeric(frame.frame_ms, errors="coerce")
    return frame[np.isfinite(ms) & (ms > 0)]


def frame_time(configs: pd.DataFrame, cost_model) -> str | None:
    """Frame time against triangles per mode and sampling, with the fitted cost model's line (bench.results.document
    CostModel; None: no lines) where it has a fit; None where no configuration has a frame time."""
    configs = with_frames(configs)
    if configs.empty:
        return None
    fig, ax = new_figure()
    for sampling, marker, style, s in _by_sampling(configs):
        for mode, c in s.groupby("mode"):
            c = c.sort_values("triangles")
            err = error_bars(c.frame_ms, c.frame_ms_ci_low, c.frame_ms_ci_high)
            ax.errorbar(c.triangles, c.frame_ms, yerr=err, fmt=marker, color=COLORS[mode], capsize=3,
                        label=f"{LABELS[mode]}, {sampling}")
            fit = cost_model.fit(mode, sampling) if cost_model is not None else None
            if fit is not None and _finite(fit.ms_per_mtri) and _finite(fit.a_ms):
                x = np.geomspace(c.triangles.min(), c.triangles.max(), 50)
                pixels = float((c.width * c.height).iloc[0]) / 1e6
                pix_term = fit.ms_per_mpix * pixels if _finite(fit.ms_per_mpix) else 0.0
                ax.plot(x, fit.a_ms + fit.ms_per_mtri * x / 1e6 + pix_term, style, color=COLORS[mode], lw=0.8)
    log_axis(ax.xaxis, counts=True)
    log_axis(ax.yaxis)
    ax.set(xlabel="triangles", ylabel="frame time (ms, mean of views, 95% CI)",
           title="Frame time against triangles (lines: fitted cost model)")
    ax.legend(fontsize=7)
    return svg_text(fig)


def accuracy(configs: pd.DataFrame) -> str:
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
        log_axis(ax.xaxis, counts=True)
        ax.set(xlabel="triangles", ylabel=label)
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7)
    return svg_text(fig)


#: One colour per target of the answer (its line, the ring of its pick and of those tied with it).
TARGET_COLORS = ("#2b6cb0", "#7b3fa0", "#b83280", "#444444", "#2c7a7b", "#975a16")


def pareto_front(judged: pd.DataFrame) -> pd.DataFrame:
    """The configurations no other one beats on both frame time and highlight SSIM, fastest first."""
    front, best = [], -np.inf
    for _, r in judged.sort_values("frame_ms").iterrows():
        if r.ssim_highlight_ref > best:
            front.append(r)
            best = r.ssim_highlight_ref
    return pd.DataFrame(front)


#: The headline's accuracy axis is the error 1 - highlight SSIM on a log scale (as image-quality work plots it), so
#: that targets 0.90 to 0.99 spread over a decade instead of sharing the top tenth; errors below this are drawn
#: at it.
ERROR_FLOOR = 1e-4


def _error(ssim) -> np.ndarray:
    return np.maximum(1.0 - np.asarray(ssim, dtype=np.float64), ERROR_FLOOR)


def headline(configs: pd.DataFrame, targets) -> str | None:
    """The report's first figure, for one picture size: every configuration's frame time (log x) against its
    highlight SSIM (as 1 - SSIM on a log scale, better up); colour the mode, marker the sampling, label the level.
    A configuration timed in rounds is filled, with its 95% interval; one placed by probe frames (no answer rests
    on it: bench.analysis.dependence) is hollow, without an interval. The Pareto front; each target (the answer's targets
    of the size) a line, its pick ringed and the configurations tied with the pick ringed dashed, in the target's
    colour. None where no configuration has highlights and a frame time."""
    from matplotlib.lines import Line2D
    judged = with_frames(configs[np.isfinite(configs.ssim_highlight_ref)])
    if judged.empty:
        return None
    fig, ax = new_figure(11.0, 4.8)
    placed = judged["placed"] if "placed" in judged else pd.Series(False, index=judged.index)
    handles = [Line2D([], [], ls="", marker="o", color=COLORS[m], label=LABELS[m]) for m in COLORS]
    for sampling, marker, _, s in _by_sampling(judged):
        handles.append(Line2D([], [], ls="", marker=marker, color="#666", mfc="none", label=f"sampling {sampling}"))
        for mode, c in s.groupby("mode"):
            timed = c[~placed.loc[c.index].astype(bool)]
            probed = c[placed.loc[c.index].astype(bool)]
            ax.errorbar(timed.frame_ms, _error(timed.ssim_highlight_ref),
                        xerr=error_bars(timed.frame_ms, timed.frame_ms_ci_low, timed.frame_ms_ci_high), fmt=marker,
                        ms=7, color=COLORS[mode], ecolor=COLORS[mode], elinewidth=0.8, capsize=2, zorder=3)
            ax.plot(probed.frame_ms, _error(probed.ssim_highlight_ref), marker, ms=7, mfc="white",
                    mec=COLORS[mode], mew=1.3, ls="", zorder=3)
    if placed.any():
        handles.append(Line2D([], [], ls="", marker="o", mfc="white", mec="#666", mew=1.3,
                              label="placed: probe frames, no interval"))
    f = pareto_front(judged)
    ax.step(f.frame_ms, _error(f.ssim_highlight_ref), where="post", color="#999", lw=1.2, zorder=1)
    handles.append(Line2D([], [], color="#999", lw=1.2, label="Pareto front"))
    errors = _error([*judged.ssim_highlight_ref, *(t.target for t in targets)])
    ax.set_yscale("log")
    ax.set_ylim(min(1.0, errors.max() * 1.6), errors.min() / 1.6)  # inverted: better (smaller error) up
    _ssim_ticks(ax.yaxis)
    shown = {(r.mode, r.lod, r.sampling): r.frame_ms for r in judged.itertuples()}
    _draw_targets(ax, targets, handles, shown)
    ax.set(xscale="log", xlabel="frame time (ms, the run's one scale; bar: 95% interval of a timed one)",
           ylabel="highlight SSIM against reference\n(1 − SSIM, log scale)")
    _plain_log_ticks(ax.xaxis)
    _level_labels(ax, judged)
    ax.legend(handles=handles, fontsize=9, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    return svg_text(fig)


#: Where a level's label may sit beside its point (offset in points from it, the label's left or right end), in
#: the order tried; a label that fits none without covering another is left out (the tables name every point).
_LABEL_SPOTS = ((5, 2, "left"), (5, -10, "left"), (-5, 2, "right"), (-5, -10, "right"), (5, 12, "left"),
                (-5, -20, "right"))


def _level_labels(ax, configs: pd.DataFrame, size: float = 8.5) -> None:
    """Each point's level beside it, at the first spot (_LABEL_SPOTS) where its box covers no label already
    placed; timed points first, then placed ones, each fastest first. The axes' limits must be set."""
    placed: list = []
    to_px = ax.figure.dpi / 72.0
    order = configs.assign(_placed=configs.get("placed", False)).sort_values(["_placed", "frame_ms"])
    for _, r in order.iterrows():
        x, y = ax.transData.transform((r.frame_ms, float(_error(r.ssim_highlight_ref))))
        width, height = 0.65 * size * len(str(r["lod"])) * to_px, size * to_px
        for dx, dy, side in _LABEL_SPOTS:
            left = x + dx * to_px - (width if side == "right" else 0.0)
            box = (left, y + dy * to_px, left + width, y + dy * to_px + height)
            if all(box[2] < b[0] or box[0] > b[2] or box[3] < b[1] or box[1] > b[3] for b in placed):
                placed.append(box)
                ax.annotate(r["lod"], (r.frame_ms, float(_error(r.ssim_highlight_ref))), fontsize=size,
                            xytext=(dx, dy), textcoords="offset points", ha=side, color="#333")
                break


def _ssim_ticks(axis) -> None:
    """The error axis labelled in SSIM (0.9, 0.99 ...), at the decades and their halves."""
    from matplotlib.ticker import FixedLocator, FuncFormatter, NullLocator
    low, high = sorted(axis.axes.get_ylim())
    ticks = [e for k in range(0, 5) for e in (10.0 ** -k, 5 * 10.0 ** -(k + 1), 2 * 10.0 ** -(k + 1))
             if low <= e <= high]
    axis.set_major_locator(FixedLocator(ticks))
    axis.set_minor_locator(NullLocator())
    axis.set_major_formatter(FuncFormatter(lambda e, _: f"{1 - e:.{max(1, int(np.ceil(-np.log10(e))) + 1)}g}"))


def _plain_log_ticks(axis) -> None:
    """A log axis labelled with plain numbers (3, 10, 30) rather than powers of ten."""
    from matplotlib.ticker import FuncFormatter, LogLocator
    axis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
    axis.set_minor_locator(LogLocator(base=10, subs=(3.0, 4.0, 6.0, 7.0, 8.0, 9.0)))
    axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    axis.set_minor_formatter(FuncFormatter(lambda v, _: ""))


def _count(v: float) -> str:
    """A count on an axis: 500, 40k, 1.5M."""
    for scale, suffix in ((1e6, "M"), (1e3, "k")):
        if v >= scale:
            return f"{v / scale:g}{suffix}"
    return f"{v:g}"


def _coefficients(decades: float) -> tuple:
    """The leading digits a log axis labels: the decades alone past 1.6 of them, 1, 2 and 5 down to half a decade,
    every digit below (a narrow panel of three decades labelled at 2 and 5 runs its labels into each other)."""
    if decades > 1.6:
        return (1,)
    return (1, 2, 5) if decades > 0.5 else tuple(range(1, 10))


def log_axis(axis, counts: bool = False) -> None:
    """A log axis at matplotlib's ticks, labelled in plain text (40k triangles, 20 ms) where matplotlib would
    typeset 4x10^4 with its TeX parser, several times a chart (most of a chart's time)."""
    from matplotlib.ticker import Formatter

    class Plain(Formatter):
        keep = (1,)

        def set_locs(self, locs):
            lo, hi = sorted(self.axis.get_view_interval())
            self.keep = _coefficients(math.log10(hi / lo)) if lo > 0 else (1,)

        def __call__(self, x, pos=None):
            if not x > 0:
                return ""
            scale = 10.0 ** math.floor(math.log10(x) + 1e-9)
            digit = round(x / scale)
            if abs(x / scale - digit) > 1e-6 or digit not in self.keep:
                return ""
            return _count(x) if counts else f"{x:g}"
    axis.axes.set(**{f"{axis.axis_name}scale": "log"})
    axis.set_major_formatter(Plain())
    axis.set_minor_formatter(Plain())


def _draw_targets(ax, targets, handles: list, shown: dict) -> None:
    """Each target's line and label, its pick ringed (solid) and its tie set ringed (dashed), each ring on its
    configuration's point (`shown`: (mode, lod, sampling) -> the frame time it is drawn at); rings of later
    targets larger, so that one configuration picked for several targets shows every ring. Labels sit just
    above their lines, pushed up where the one below would overlap them (the y limits are set first)."""
    from matplotlib.lines import Line2D
    bottom, top = (np.log10(e) for e in ax.get_ylim())  # inverted: bottom is the larger error
    placed, last = {}, -1.0
    for value in sorted(t.target for t in targets):  # lowest target (largest error) first, from the bottom up
        at = (np.log10(_error(value)) - bottom) / (top - bottom)
        last = max(at + 0.006, last + 0.05)
        placed[value] = last
    for i, t in enumerate(targets):
        color = TARGET_COLORS[i % len(TARGET_COLORS)]
        ax.axhline(_error(t.target), color=color, ls=(0, (4, 3)), lw=0.9, zorder=0)
        ax.text(0.005, placed[t.target], f"\u2265 {t.target:g}", transform=ax.transAxes, ha="left",
                va="bottom", fontsize=8.5, color=color)
        if not t.reached:
            continue
        size = 150 + 110 * i
        ties = t.tie_set
        pick = ties[0]
        def x(v):
            return shown.get((v.mode, v.lod, v.sampling), v.frame_ms)
        ax.scatter([x(pick)], _error([pick.ssim_highlight_ref]), s=size, facecolors="none", edgecolors=color,
                   linewidths=1.8, zorder=4)
        if len(ties) > 1:
            ax.scatter([x(v) for v in ties[1:]], _error([v.ssim_highlight_ref for v in ties[1:]]), s=size,
                       facecolors="none", edgecolors=color, linewidths=1.0, linestyles="--", zorder=4)
        words = f"pick for \u2265 {t.target:g}" + (f" (+{len(ties) - 1} tied, dashed)" if len(ties) > 1 else "")
        handles.append(Line2D([], [], ls="", marker="o", ms=10, mfc="none", mec=color, mew=1.8, label=words))


def causes(configs: pd.DataFrame) -> str | None:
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
        log_axis(ax.yaxis)
        ax.set(title=f"sampling {sampling}", xlabel="level")
        ax.grid(True, alpha=0.3, axis="y")
    axes[0][0].set_ylabel("1 - highlight SSIM (error)")
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=5, fontsize=7, frameon=False)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    return svg_text(fig, layout=False)


def cost_ratio(df: pd.DataFrame) -> str | None:
    """The fragment / vertex cost ratio of each case timed in both modes, per sampling against triangles; None
    where no case was (every case placed, or timed in one mode)."""
    if not np.isfinite(df[df["mode"] == "fragment"].cost_ratio.astype(float)).any():
        return None
    fig, ax = new_figure()
    for sampling, marker, _, s in _by_sampling(df[df["mode"] == "fragment"]):
        f = s.groupby("lod").agg(triangles=("triangles", "first"), ratio=("cost_ratio", "median"),
                                 low=("cost_ratio_ci_low", "min"), high=("cost_ratio_ci_high", "max"))
        f = f.sort_values("triangles")
        line, = ax.plot(f.triangles, f.ratio, marker=marker, label=f"{sampling}: median over views")
        ax.fill_between(f.triangles, f.low, f.high, color=line.get_color(), alpha=0.15)
    ax.axhline(1.0, color="#555", lw=0.8)
    log_axis(ax.xaxis, counts=True)
    ax.set(xlabel="triangles", ylabel="cost ratio (fragment / vertex)",
           title="Cost ratio, measured pair by pair, interleaved\n(band: widest 95% CI of the views)")
    ax.legend(fontsize=7)
    return svg_text(fig)


def ablation(items: list[dict]) -> str:
    fig, ax = new_figure()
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
    return svg_text(fig)


def pixels(df: pd.DataFrame) -> str | None:
    df = with_frames(df)
    if df.empty:
        return None
    fig, ax = new_figure()
    for mode, c in df.groupby("mode"):
        g = c.groupby(["width", "height"]).frame_ms.median().reset_index()
        ax.plot(g.width * g.height, g.frame_ms, "o-", color=COLORS[mode], label=LABELS[mode])
    log_axis(ax.xaxis, counts=True)
    log_axis(ax.yaxis)
    ax.set(xlabel="pixels", ylabel="frame time (ms, median)",
           title="Frame time against pixels")
    ax.legend(fontsize=8)
    return svg_text(fig)


#: How the history figure marks a step: per mode in its colour; the cost ratio's and accuracy's in their own.
STEP_COLORS = {**COLORS, None: "#555555", "accuracy": "#7b3fa0"}


def _history_panel(ax, panel: dict, runs: int) -> None:
    """One case of the history figure: each mode's frames over the calibration draw per run with the run's own
    interval, each segment's level, and a vertical line at each decided step (dashed: the cost ratio's; dash-dot:
    the highlight SSIM's)."""
    places: set = set()
    for s in panel["series"]:
        d = s.decided
        if s.mode is not None:
            x = np.array([v.run + 1 for v in s.values], dtype=float)
            y = np.array([v.value for v in s.values], dtype=float)
            low, high = (np.array([getattr(v, e) for v in s.values], dtype=float) for e in ("low", "high"))
            err = [np.clip(np.nan_to_num(y - low), 0, None), np.clip(np.nan_to_num(high - y), 0, None)]
            ax.errorbar(x, y, yerr=err, fmt="o", ms=3.5, color=COLORS[s.mode], elinewidth=0.8, capsize=1.5)
            for g in d.segments:
                ax.hlines(g.level, g.first + 0.7, g.last + 1.3, color=COLORS[s.mode], lw=1.0, alpha=0.6)
        for step in d.steps:
            ax.axvline(step.run + 0.5, color=STEP_COLORS[s.mode], lw=1.3, ls="-" if s.mode else "--")
            places.add(step.run + 1)
    for s in panel["accuracy"]:
        for step in s.steps:
            ax.axvline(step.run + 0.5, color=STEP_COLORS["accuracy"], lw=1.3, ls="-.")
            places.add(step.run + 1)
    title = panel["label"].rsplit(" ", 1)[0]  # the size is the figure's
    where = ", ".join(str(r) for r in sorted(places))
    ax.set_title(f"{title}\n" + (f"step{'s' * (len(places) > 1)} at run {where}" if places else "no step"),
                 fontsize=7.5, color="#b83280" if places else "#333", loc="left")
    ax.set_xlim(0.5, runs + 0.5)
    ax.tick_params(labelsize=6.5)
    ax.grid(True, alpha=0.3)


def history(panels: list[dict], runs: int) -> str:
    """The history's small multiples for one picture size: one panel per case (reports.history_page.figures:
    those that stepped first), x the run, y the frame over the calibration draw."""
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.ticker import MaxNLocator
    plt.switch_backend("Agg")
    cols = max(1, min(6, len(panels)))
    rows = max(1, -(-len(panels) // cols))
    fig, axes = plt.subplots(rows, cols, figsize=(13.0, 0.5 + 1.75 * rows), dpi=100, squeeze=False, sharex=True)
    for ax, panel in zip(axes.flat, panels):
        _history_panel(ax, panel, runs)
        ax.xaxis.set_major_locator(MaxNLocator(integer=True, nbins=min(runs, 8)))
    for ax in list(axes.flat)[len(panels):]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("run", fontsize=7)
    for ax in axes[:, 0]:
        ax.set_ylabel("frame / calibration", fontsize=7)
    handles = [Line2D([], [], ls="", marker="o", color=COLORS[m], label=f"{LABELS[m]} (bar: the run's 95% interval)")
               for m in COLORS]
    handles += [Line2D([], [], color="#999", lw=1.0, label="a segment's level"),
                Line2D([], [], color="#555", lw=1.3, label="decided step (solid: the mode's colour)"),
                Line2D([], [], color=STEP_COLORS[None], lw=1.3, ls="--", label="step in the cost ratio"),
                Line2D([], [], color=STEP_COLORS["accuracy"], lw=1.3, ls="-.", label="step in highlight SSIM")]
    fig.legend(handles=handles, loc="upper center", ncol=3, fontsize=7.5, frameon=False, bbox_to_anchor=(0.5, 1.0))
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.45 / (0.5 + 1.75 * rows)))
    return svg_text(fig, layout=False)
