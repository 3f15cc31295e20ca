"""The suite report: DIR/report.html (self-contained: plots as base64 PNG, styles inline) and DIR/summary.md,
comparing a suite's models side by side. Read from DIR/suite.json (the index bench.suite.report writes: the suite's
model folders and runs) and each model folder's results.json and answer.json only.

What it shows: the answer per model (per size and target: the cheapest configuration or its tie set, its frame
time with the 95% interval, and the other mode's cheapest with its time ratio); frame time against triangles for every model
and both modes on one plot; and how the per-vertex/per-fragment trade moves with the model (the fragment/vertex
cost ratio and the highlight SSIM gap, fragment minus vertex, against triangles, and per model at the level
nearest the original). A model timed on several machines has a folder per machine, shown as separate entries.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from . import plots, words
from bench.analysis import findings
from bench.analysis.answer import Answer, read_answer
from bench.results.files import write_atomic
from .html import data_uri, markdown_table, markdown_text, templates
from .plots import LABELS, new_figure, png_bytes
from bench.results.document import Results, read_results
from bench.results.schema import ANY, FOLDER, NON_NEGATIVE, ResultsError, check, list_of, obj, read_json, text

SUITE_INDEX = "suite.json"
#: The table per worker of a suite run (bench.suite.report.worker_table), as suite.json keeps it.
WORKER_COLUMNS = ("worker", "host", "cases", "slices", "attempts", "interrupted", "failed")
MODEL_COLORS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22")
MODE_STYLES = {"vertex": "--", "fragment": "-"}
SAMPLING_MARKERS = ("o", "s", "^", "D", "v")
#: What the suite report reads of DIR/suite.json (bench.suite.report writes it), and the kind of each field: a model
#: folder is one name inside DIR, never a path out of it.
SUITE_INDEX_FIELDS = obj({
    "name": ANY, "skipped": list_of(ANY),
    "models": list_of(obj({"folders": list_of(obj({"folder": FOLDER}, ("folder",)))})),
    "runs": list_of(obj({"cluster": text(null=True), "wall_seconds": NON_NEGATIVE, "workers": list_of(obj()),
                         "reruns": list_of(obj({"workers": list_of(ANY)})),
                         "failures": list_of(obj({"task": ANY, "error": ANY}, ("task", "error")))}), null=True)})


def read_suite_index(folder) -> dict:
    """DIR/suite.json, checked: one ResultsError for a missing, unreadable or foreign file, or a field the
    suite report reads that does not hold its kind (SUITE_INDEX_FIELDS)."""
    path = Path(folder) / SUITE_INDEX
    doc = read_json(path, "suite index", f"run `shadebench suite SUITE.toml --out {Path(folder)}` first")
    if not isinstance(doc, dict) or doc.get("kind") != "shadebench-suite" or not isinstance(doc.get("models"), list):
        raise ResultsError(f"{path}: not a shadebench suite index (no kind 'shadebench-suite' with models); rerun "
                           "`shadebench suite`")
    check(SUITE_INDEX_FIELDS, doc, "", path, "the file is damaged or was edited by hand: rerun `shadebench suite "
                                             "--resume` to write it again")
    return doc


@dataclass(frozen=True)
class SuiteEntry:
    """One model folder of the suite: its label (folder name), results, answer and configurations."""

    label: str
    folder: Path
    results: Results
    answer: Answer
    configs: pd.DataFrame
    main: bool

    @property
    def machine(self) -> str:
        hosts = sorted({str(host) for r in self.results.rows if (host := r.tag("host"))})
        renderer = self.results.renderer or "unknown renderer"
        return renderer + (f" on {', '.join(hosts)}" if hosts else "")


def entries(folder: Path, index: dict) -> list[SuiteEntry]:
    """Every model folder the index names that holds results, in the suite's order (main folder first), with its
    answer (its answer.json read back where it is the answer of these results, else worked out from them)."""
    out = []
    for model in index["models"]:
        for f in model.get("folders") or []:
            path = folder / f["folder"]
            if not (path / "results.json").exists():
                continue
            results = read_results(path)
            out.append(SuiteEntry(f["folder"], path, results, read_answer(path, results, words.answer_of),
                             findings.per_configuration(results), bool(f.get("main"))))
    return out


def answer_rows(items: list[SuiteEntry]) -> list[dict]:
    """Per model, size and target: the cheapest configuration and its time, or what bounds the best one."""
    rows = []
    for e in items:
        for size in e.answer.sizes:
            for t in size.targets:
                row = {"model": e.label, "size": f"{size.width}x{size.height}", "target": t.target}
                if t.reached:
                    c = t.configuration
                    tied = "".join(f"; tied: {words.MODE_WORDS[v.mode]}, {v.lod}, {v.sampling}" for v in t.ties)
                    row.update(cheapest=f"{words.MODE_WORDS[c.mode]}, {c.lod}, {c.sampling}{tied}", decision=t.status,
                               mode=c.mode, triangles=c.triangles, frame_ms=c.frame_ms,
                               ci=words.ms_range(c), ssim=c.ssim_highlight_ref,
                               other=words.other_mode_words(t))
                else:
                    best = t.best
                    row.update(cheapest="not reached", mode="", other=(
                        f"best {words.short_of(best.ssim_highlight_ref, t.target)} ({best.mode}, {best.lod}, "
                        f"{best.sampling}), bounded by {t.bounded_by}" if best is not None else
                        "no highlights to judge"))
                rows.append(row)
    return rows


def _first_size(configs: pd.DataFrame) -> pd.DataFrame:
    if configs.empty:
        return configs
    w, h = configs.width.iloc[0], configs.height.iloc[0]
    return configs[(configs.width == w) & (configs.height == h)]


def _pairs(e: SuiteEntry) -> pd.DataFrame:
    """Per level and sampling (first size): triangles, the cost ratio (median over views, widest 95% interval
    of the views), per-vertex and per-fragment highlight SSIM and their gap (fragment minus vertex)."""
    c = _first_size(e.configs)
    if c.empty:
        return pd.DataFrame()
    v = c[c["mode"] == "vertex"].set_index(["lod", "sampling"])
    f = c[c["mode"] == "fragment"].set_index(["lod", "sampling"])
    size = (c.width.iloc[0], c.height.iloc[0])
    frag_rows = [r for r in e.results.rows if r.mode == "fragment" and r.size == size]
    ci = pd.DataFrame([{"lod": r.lod, "sampling": r.sampling, "low": r.timing.cost_ratio_ci_low,
                        "high": r.timing.cost_ratio_ci_high} for r in frag_rows], columns=["lod", "sampling", "low", "high"])
    ci = ci.groupby(["lod", "sampling"]).agg(low=("low", "min"), high=("high", "max"))
    out = f[["triangles", "fraction", "cost_ratio"]].join(ci).copy()
    out["ssim_vertex"] = v[findings.ACCURACY].reindex(out.index)
    out["ssim_fragment"] = f[findings.ACCURACY]
    out["ssim_gap"] = out.ssim_fragment - out.ssim_vertex
    return out.reset_index().sort_values(["sampling", "triangles"], kind="stable")


def trade_rows(items: list[SuiteEntry]) -> list[dict]:
    """Per model and sampling, at the level nearest the original (first size): the cost ratio with its
    interval, both modes' highlight SSIM and their gap, and the answer's sentence on matching per-fragment."""
    out = []
    for e in items:
        pairs = _pairs(e)
        sentences = {s.sampling: s.sentence for size in e.answer.sizes[:1] for s in size.per_sampling}
        for sampling, p in (pairs.groupby("sampling", sort=False) if not pairs.empty else []):
            r = p.iloc[int(np.argmin(np.abs(np.log(p.fraction.astype(float)))))]
            out.append({"model": e.label, "sampling": sampling, "lod": r["lod"], "triangles": int(r.triangles),
                        "cost_ratio": r.cost_ratio, "cost_ratio_ci": f"{words.fmt(r.low, 2)} - {words.fmt(r.high, 2)}",
                        "ssim_vertex": r.ssim_vertex, "ssim_fragment": r.ssim_fragment, "ssim_gap": r.ssim_gap,
                        "sentence": sentences.get(sampling, "")})
    return out


def _legend(ax, items: list[SuiteEntry], samplings: list[str], modes: bool = True) -> None:
    """One legend: colours are models, line styles modes (where `modes`), markers samplings."""
    from matplotlib.lines import Line2D
    handles = [Line2D([], [], color=MODEL_COLORS[i % len(MODEL_COLORS)], lw=2, label=e.label)
               for i, e in enumerate(items)]
    handles += [Line2D([], [], color="#444", ls=MODE_STYLES[m], label=LABELS[m]) for m in MODE_STYLES if modes]
    handles += [Line2D([], [], color="#444", ls="", marker=SAMPLING_MARKERS[i % len(SAMPLING_MARKERS)],
                       label=f"sampling {s}") for i, s in enumerate(samplings)]
    ax.legend(handles=handles, fontsize=7)


def _samplings(items: list[SuiteEntry]) -> list[str]:
    return list(dict.fromkeys(s for e in items if not e.configs.empty for s in e.configs.sampling))


def frame_time_plot(items: list[SuiteEntry]) -> bytes | None:
    """Frame time (mean of views, 95% interval) against triangles: every model, both modes, every sampling, at
    each model's first size."""
    samplings = _samplings(items)
    if not samplings:
        return None
    fig, ax = new_figure(7.6, 4.6)
    for i, e in enumerate(items):
        for (mode, sampling), c in _first_size(e.configs).groupby(["mode", "sampling"], sort=False):
            c = c.sort_values("triangles")
            ax.errorbar(c.triangles, c.frame_ms, yerr=plots.error_bars(c.frame_ms, c.frame_ms_ci_low, c.frame_ms_ci_high),
                        color=MODEL_COLORS[i % len(MODEL_COLORS)], ls=MODE_STYLES[mode], capsize=2,
                        marker=SAMPLING_MARKERS[samplings.index(sampling) % len(SAMPLING_MARKERS)], ms=4)
    plots.log_axis(ax.xaxis, counts=True)
    plots.log_axis(ax.yaxis)
    ax.set(xlabel="triangles", ylabel="frame time (ms, mean of views, 95% CI)",
           title="Frame time against triangles, every model")
    _legend(ax, items, samplings)
    return png_bytes(fig)


def trade_plot(items: list[SuiteEntry]) -> bytes | None:
    """Two panels against triangles, one line per model and sampling: the fragment/vertex cost ratio (band: the
    widest 95% interval of the views) and the highlight SSIM gap (per-fragment minus per-vertex)."""
    import matplotlib.pyplot as plt
    samplings = _samplings(items)
    if not samplings:
        return None
    pairs = [_pairs(e) for e in items]
    drawn = {column: any(not p.empty and np.isfinite(p[column]).any() for p in pairs)
             for column in ("cost_ratio", "ssim_gap")}
    if not any(drawn.values()):
        return None
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4), dpi=100)
    for i, p_all in enumerate(pairs):
        color = MODEL_COLORS[i % len(MODEL_COLORS)]
        for sampling, p in (p_all.groupby("sampling", sort=False) if not p_all.empty else []):
            marker = SAMPLING_MARKERS[samplings.index(sampling) % len(SAMPLING_MARKERS)]
            left.plot(p.triangles, p.cost_ratio, marker=marker, color=color, ms=4)
            left.fill_between(p.triangles, p.low, p.high, color=color, alpha=0.12)
            right.plot(p.triangles, p.ssim_gap, marker=marker, color=color, ms=4)
    left.axhline(1.0, color="#555", lw=0.8)
    right.axhline(0.0, color="#555", lw=0.8)
    left.set(xlabel="triangles", ylabel="cost ratio (fragment / vertex)", title="What per-fragment costs over per-vertex")
    right.set(xlabel="triangles", ylabel="highlight SSIM: fragment minus vertex",
              title="What per-fragment gains in the highlights")
    for ax, column, absent in ((left, "cost_ratio", "no level had both modes timed"),
                               (right, "ssim_gap", "no level had both modes measured")):
        ax.grid(True, alpha=0.3)
        if drawn[column]:
            plots.log_axis(ax.xaxis, counts=True)
        else:  # a log axis of no point is matplotlib's error: the panel says why it is empty
            ax.text(0.5, 0.5, absent, transform=ax.transAxes, ha="center", va="center", color="#555")
    _legend(right, items, samplings, modes=False)
    return png_bytes(fig)


def build_suite_report(folder) -> Path:
    """Write DIR/report.html and DIR/summary.md from DIR/suite.json and the model folders; returns the HTML."""
    folder = Path(folder)
    index = read_suite_index(folder)
    items = entries(folder, index)
    charts = [(title, png) for title, png in (
        ("Frame time against triangles (each model's first size)", frame_time_plot(items)),
        ("The per-vertex / per-fragment trade against triangles, per model", trade_plot(items))) if png]
    # What the index may lack (only models is required), the pages show as nothing.
    run = {"cluster": None, "started": None, "wall_seconds": None, "workers": [], "reruns": [], "failures": [],
           **((index.get("runs") or [{}])[-1] or {})}
    run["workers"] = [{**dict.fromkeys(WORKER_COLUMNS, ""), **w} for w in run["workers"] or []]
    run["reruns"] = [{"slice": "", "workers": [], **r} for r in run["reruns"] or []]
    index = {"name": folder.name, "file": None, "skipped": [], **index}
    context = dict(index=index, items=items, answers=answer_rows(items), trade=trade_rows(items), run=run,
                   charts=[(t, data_uri(p)) for t, p in charts])
    html = templates().get_template("suite.html.j2").render(**context)
    write_atomic(folder / "report.html", html.encode(errors="backslashreplace"))
    write_atomic(folder / "summary.md", _markdown(index, items, context).encode(errors="backslashreplace"))
    return folder / "report.html"


def _table(rows: list[dict], columns: list[str]) -> str:
    frame = pd.DataFrame(rows, columns=columns).round(3)
    if frame.empty:
        return "(none)"
    if "triangles" in frame:
        frame["triangles"] = frame["triangles"].astype("Int64")  # NaN where a target is not reached
    return markdown_table(frame, floatfmt=".3f")


def _markdown(index: dict, items: list[SuiteEntry], context: dict) -> str:
    """summary.md: every piece of text from the files (names, labels, machines, errors) through markdown_text."""
    md, run = markdown_text, context["run"]
    lines = [f"# shadebench suite: {md(index.get('name'))}", "",
             f"{len(items)} model folder(s); last run on {md(run.get('cluster') or 'no cluster')}, "
             f"wall time {words.seconds(run.get('wall_seconds') or 0)}", ""]
    lines += [f"- {md(e.label)}/: {md(e.results.model)}, {len(e.results.rows) // 2} of "
              f"{len(e.results.planned) // 2} case(s), {md(e.machine)}" for e in items] + [""]
    if index.get("skipped"):
        lines += [f"Skipped (optional, absent): {md(', '.join(map(str, index['skipped'])))}", ""]
    lines += ["## The answer per model", "", _table(context["answers"], ["model", "size", "target", "decision", "cheapest",
                                                                         "triangles", "frame_ms", "ci", "ssim",
                                                                         "other"]), ""]
    lines += ["## The per-vertex / per-fragment trade, per model (level nearest the original)", "",
              _table(context["trade"], ["model", "sampling", "lod", "triangles", "cost_ratio", "cost_ratio_ci",
                                        "ssim_vertex", "ssim_fragment", "ssim_gap"]), ""]
    lines += [f"- {md(r['model'])}: {md(r['sentence'])}" for r in context["trade"] if r["sentence"]] + [""]
    lines += ["## Cases per worker (last run)", "", _table(run.get("workers") or [], list(WORKER_COLUMNS)), "",
              f"Reruns: {len(run.get('reruns') or [])}; failures: {len(run.get('failures') or [])}"]
    lines += [f"- failed {md(f['task'])}: {md(f['error'])}" for f in run.get("failures") or []]
    return "\n".join(lines) + "\n"
