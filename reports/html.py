"""DIR/report.html (self-contained: pictures as base64 PNG, styles inline, no network) and DIR/summary.md."""
from __future__ import annotations

import functools
import html as html_text
import math
import re
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

from markupsafe import Markup

from . import pictures, plots, words
from bench.analysis import findings
from bench.analysis.answer import BY_PROBE, Answer, dumps, results_sha256
from bench.analysis.dependence import PROBE_ALONE, PROBE_FRAMES, chains
from bench.results.files import write_atomic
from bench.results.document import Results, read_results
from bench.results.schema import GATE_DOCUMENT, ResultsError, problem, read_json, render_name

TEMPLATES = Path(__file__).parent / "templates"
SUMMARY_COLUMNS = ["width", "height", "lod", "sampling", "mode", "triangles", "frame_ms", "frame_ms_ci_low", "frame_ms_ci_high",
                   "ssim_highlight_ref", "ssim_highlight_shading", "ssim_highlight_geometry",
                   "ssim_highlight_sampling", "bounded_by", "cost_ratio"]


data_uri = pictures.data_uri
_folded = pictures.folded
_file_uri = pictures.file_uri
_mask = pictures.mask
encode_png = pictures.encode_png


def _strongest_highlight(mask_path: Path, box: int) -> tuple[int, int] | None:
    """Centre (row, col) of the box x box window holding the most highlight pixels."""
    found = _mask(mask_path)
    return None if found is None else pictures.densest_window(found, box)


def _crop(path: Path, center, box: int, zoom: int = 3) -> str | None:
    """A box x box crop around `center` (row, col), enlarged `zoom` times nearest-neighbour."""
    image = pictures.picture(path) if center is not None else None
    if image is None:
        return None
    window = pictures.Window.around(center, box, image.shape)
    return data_uri(encode_png(pictures.Window(window.row, window.col, window.side, zoom).cut(image)))


def _pictures(folder: Path, df: pd.DataFrame) -> list[dict]:
    """Per view of the first size: the coarse, middle and finest levels' pictures at the first sampling, and
    crops of the strongest highlight at every sampling."""
    renders = folder / "renders"
    if df.empty:
        return []
    levels = df.sort_values("triangles").lod.drop_duplicates().tolist()
    chosen = list(dict.fromkeys([levels[0], levels[len(levels) // 2], levels[-1]]))
    samplings = list(dict.fromkeys(df.sampling))
    w, h = int(df.width.iloc[0]), int(df.height.iloc[0])
    box = max(32, min(w, h) // 6)
    out = []
    for view in sorted(df.view.unique()):
        def path(kind, lod=None, sampling=None):
            return renders / render_name(kind, lod=lod, sampling=sampling, view=int(view), size=(w, h))
        name = df[df.view == view].view_name.iloc[0]
        center = _strongest_highlight(path("highlights"), box)
        rows = [{"lod": lod, "sampling": samplings[0],
                 **{kind: _file_uri(path(kind, lod, samplings[0])) for kind in ("vertex", "fragment", "diff")}}
                for lod in chosen]
        crops = [{"lod": lod, "sampling": s, **{mode: _crop(path(mode, lod, s), center, box)
                                              for mode in ("vertex", "fragment")}}
                 for s in samplings for lod in chosen]
        out.append({"view": int(view), "name": name, "size": f"{w}x{h}", "reference": _file_uri(path("reference")),
                    "crop_reference": _crop(path("reference"), center, box), "rows": rows, "crops": crops})
    return out


def _first_size_rows(results: Results) -> list:
    """The typed rows of the first picture size (bench.results.rows), in the file's order."""
    typed = results.rows
    return [r for r in typed if r.size == typed[0].size] if typed else []


def _strongest(candidates: list, accuracy) -> tuple | None:
    """The per-vertex row of the case where per-vertex falls furthest behind per-fragment (`accuracy`: row ->
    highlight SSIM against the reference), and that gap: the view, level and sampling where per-vertex shading
    goes wrong the most. None where no case has both modes judged."""
    cases: dict = {}
    for r in candidates:
        cases.setdefault(r.case, {})[r.mode] = r
    scored = [(accuracy(pair["fragment"]) - accuracy(pair["vertex"]), pair["vertex"], pair["fragment"])
              for pair in cases.values() if {"vertex", "fragment"} <= set(pair)]
    scored = [s for s in scored if np.isfinite(s[0])]
    return max(scored, key=lambda s: s[0]) if scored else None


def _trio_of(folder: Path, found: tuple, accuracy, side: int, **where) -> dict | None:
    """pictures.trio of the case `found` (_strongest), with the two modes' accuracy for its caption."""
    _, vertex, fragment = found
    w, h = vertex.size
    shot = pictures.Shot(int(vertex.view), w, h, vertex.lod, vertex.sampling)
    trio = pictures.trio(folder / "renders", shot, side, **where)
    return None if trio is None else {**trio, "view_name": vertex.view_name, "vertex_accuracy": accuracy(vertex),
                                      "fragment_accuracy": accuracy(fragment)}


def _where_vertex_fails(folder: Path, results: Results) -> dict | None:
    """The trio (reference | per-vertex | per-fragment) and error maps of the case where per-vertex's highlight
    SSIM against the reference falls furthest below per-fragment's, at the first size."""
    def accuracy(r):
        return r.accuracy.ssim_highlight_ref
    found = _strongest(_first_size_rows(results), accuracy)
    if found is None:
        return None
    w, h = found[1].size
    return _trio_of(folder, found, accuracy, max(48, min(w, h) // 4))


def _largest_part(found: np.ndarray) -> np.ndarray:
    """The largest connected piece of a mask (a region in two places, the two headlights, is cropped around
    one of them, so that it is enlarged as much as a region in one place)."""
    from scipy.ndimage import label
    labels, count = label(found)
    if count <= 1:
        return found
    sizes = np.bincount(labels.ravel())[1:]
    return labels == 1 + int(np.argmax(sizes))


def _region_pictures(folder: Path, results: Results, regions: list[str]) -> list[dict]:
    """Per region, for its strongest view and level at the first size (where per-vertex's highlight SSIM on the
    region falls furthest below per-fragment's, any sampling): the trio and error maps, cropped around the
    region's largest piece (the whole region outlined), every region's crops at least pictures.CROP_WIDTH px wide
    and shown at one width."""
    candidates = _first_size_rows(results)
    out = []
    for region in regions:
        def accuracy(r, region=region):
            m = r.regions.get(region)
            return m.ssim_highlight_ref if m is not None else math.nan
        found = _strongest(candidates, accuracy)
        if found is None:
            continue
        row = found[1]
        w, h = row.size
        region_mask = _mask(folder / "renders" / render_name("region", region=region, view=int(row.view), size=(w, h)))
        if region_mask is None or not region_mask.any():
            continue
        r, c = np.nonzero(_largest_part(region_mask))
        side = int(min(max(np.ptp(r), np.ptp(c), 40) * 1.3, min(w, h)))
        trio = _trio_of(folder, found, accuracy, side, center=((r.min() + r.max()) // 2, (c.min() + c.max()) // 2),
                        region_mask=region_mask)
        if trio is not None:
            out.append({**trio, "region": region})
    return out


def _headlines(answer: Answer, configs: pd.DataFrame) -> list[dict]:
    """The headline figure of each picture size: (size, SVG), in the answer's order."""
    out = []
    for size in answer.sizes:
        at = configs[(configs.width == size.width) & (configs.height == size.height)]
        svg = plots.headline(at, size.targets)
        if svg is not None:
            out.append({"size": f"{size.width}x{size.height}", "svg": Markup(svg)})
    return out


def summary_table(configs: pd.DataFrame) -> pd.DataFrame:
    """The configurations' table of the report and summary.md, on the one time scale; a placed configuration's
    frame time is its probe frames' (marked 'placed' under `timed`), with no interval."""
    if configs.empty:
        return configs
    s = configs[[c for c in SUMMARY_COLUMNS if c in configs.columns]].copy()
    placed = configs["placed"].astype(bool) if "placed" in configs else pd.Series(False, index=configs.index)
    s.insert(s.columns.get_loc("frame_ms"), "timed", ["placed" if p else "rounds" for p in placed])
    for column in ("frame_ms_ci_low", "frame_ms_ci_high"):
        if column in s:
            s[column] = [None if p else v for p, v in zip(placed, s[column])]
    return s.sort_values(["width", "height", "triangles", "sampling", "mode"]).reset_index(drop=True)


def write_answer(folder, results: Results, answer: Answer | None = None) -> Path:
    """DIR/answer.json: bench.analysis.findings.answer of the results (given, or worked out here), machine-readable,
    naming the DIR/results.json it was worked out from (answer.results_sha256)."""
    from dataclasses import replace
    path = Path(folder) / "answer.json"
    answer = words.answer_of(results) if answer is None else answer
    write_atomic(path, dumps(replace(answer, results_sha256=results_sha256(folder))).encode())
    return path


def _charts(results: Results, df: pd.DataFrame, configs: pd.DataFrame) -> list[tuple[str, str]]:
    """The plots of the first picture size, each (title, inline SVG); a plot with nothing to show is left out
    (frame time against highlight accuracy is the headline figure, at the top)."""
    if configs.empty:
        return []
    w, h = configs.width.iloc[0], configs.height.iloc[0]
    first = configs[(configs.width == w) & (configs.height == h)]
    size = f" ({w}x{h})"
    outside = plots.outside_intervals(first)
    if outside:
        warnings.warn(f"{len(outside)} frame time(s) outside their own interval, drawn at the estimate: "
                      f"{'; '.join(outside[:5])}", stacklevel=3)
    note = f" (NOTE: {len(outside)} frame time(s) outside their own interval; their bars end at the estimate: " \
           f"{'; '.join(outside[:3])})" if outside else ""
    charts = [("Frame time against triangles, with the fitted cost model" + size + note,
               plots.frame_time(first, results.cost_model)),
              ("Accuracy against triangles" + size, plots.accuracy(first)),
              ("What bounds each configuration: the error of each cause alone" + size, plots.causes(first)),
              ("Fragment / vertex cost ratio", plots.cost_ratio(df))]
    if df[["width", "height"]].drop_duplicates().shape[0] > 1:
        charts.append(("Frame time against pixels", plots.pixels(df)))
    if results.ablation:
        charts.append(("Per-effect cost", plots.ablation([a.as_json() for a in results.ablation])))
    return [(t, png) for t, png in charts if png is not None]


FULL_COLUMNS = ("lod", "sampling", "mode", "view", "width", "height", "triangles", "vertices", "effects", "frames",
                "rounds", "batch", "precision", "frame_ms", "frame_ms_ci_low", "frame_ms_ci_high", "gpu_ms", "cost_ratio", "ssim_pair",
                "ssim_ref", "ssim_highlight_ref", "ssim_highlight_shading", "ssim_highlight_geometry",
                "ssim_highlight_sampling", "bounded_by", "psnr_ref", "flip_ref", "geometric_error",
                "highlight_note", "gpu_note")


def build_report(folder) -> Path:
    """Write DIR/report.html, DIR/summary.md and DIR/answer.json from DIR/results.json and DIR/renders/;
    returns the HTML path."""
    folder = Path(folder)
    results = read_results(folder)
    df = findings.table(results)
    typed_configs = findings.shown_configurations(results)
    configs = findings.configuration_table(typed_configs)
    answer = words.answer_of(results)
    missing = findings.missing_cases(results)
    gate = _gate(folder)
    full_columns = [c for c in FULL_COLUMNS if c in df.columns]
    summary = summary_table(configs)
    ladder = pd.DataFrame([lv.as_json() for lv in results.ladder])
    html = templates().get_template("report.html.j2").render(
        results=results, answer=answer, parts=words.answer_parts(answer), decisions=results.decisions,
        missing=missing,
        environment=results.environment, env_rows=results.environment.items() if results.environment else [],
        charts=[(t, Markup(svg)) for t, svg in _charts(results, df, configs)], headlines=_headlines(answer, configs),
        where_vertex_fails=_where_vertex_fails(folder, results),
        pictures=_pictures(folder, df), summary=summary.to_dict("records"), summary_columns=list(summary.columns),
        rows=df[full_columns].to_dict("records") if not df.empty else [], full_columns=full_columns,
        ladder=ladder.to_dict("records"), ladder_columns=list(ladder.columns),
        behaviour=words.decimation_words(typed_configs), cost_model=_cost_model_rows(results), gate=gate,
        regions=_region_pictures(folder, results, findings.region_names(df)),
        skipped_parts=list(results.diagnostics.skipped_parts) if results.diagnostics else [],
        timing=findings.timing_summary(results), plan=results.plan, plan_total=len(typed_configs),
        level_rule=chains(typed_configs), by_probe=BY_PROBE, probe_frames=PROBE_FRAMES, probe_alone=PROBE_ALONE)
    write_atomic(folder / "report.html", html.encode(errors="backslashreplace"))
    write_atomic(folder / "summary.md", _markdown(results, answer, summary, missing, gate).encode(
        errors="backslashreplace"))
    write_answer(folder, results, answer)
    return folder / "report.html"


@functools.lru_cache(maxsize=1)
def templates():
    """The Jinja environment of the pages (reports/templates): autoescaped, and strict, so that a field a
    template names and the data lacks is an error (a test fails) instead of blank text. One a process, so that
    each template is compiled once (it is read again where its file changed: Jinja's auto_reload)."""
    import jinja2
    env = jinja2.Environment(loader=jinja2.FileSystemLoader(TEMPLATES), autoescape=True,
                             undefined=jinja2.StrictUndefined)
    for name in ("fmt", "short_of", "count", "percent", "percent_g", "signed", "ms", "times", "ms_interval", "ms_range",
                 "ms_cell", "other_mode_words", "seconds"):
        env.filters[name] = getattr(words, name)
    return env


def _gate(folder: Path) -> dict | None:
    """DIR/gate.json, or None where there is none; a damaged one is left out of the report with a warning (the
    gate's verdict is an extra: the report stands without it)."""
    path = folder / "gate.json"
    if not path.exists():
        return None
    try:
        gate = read_json(path, "gate", f"rerun `shadebench gate --current {folder}` to write it again")
    except ResultsError as e:
        warnings.warn(f"{e}; the report leaves the gate's verdict out", stacklevel=3)
        return None
    if not isinstance(gate, dict):
        warnings.warn(f"{path}: not a gate file (a JSON object); the report leaves the gate's verdict out",
                      stacklevel=3)
        return None
    found = problem(GATE_DOCUMENT, gate, "")
    if found:
        warnings.warn(f"{path}: not a gate file as `shadebench gate` writes it ({found}); the report leaves the "
                      "gate's verdict out", stacklevel=3)
        return None
    # Only the verdict is required: what the page shows of the rest, where the file lacks it, is nothing.
    checks = [{**dict.fromkeys(("case", "metric", "baseline", "current", "change", "verdict")), **c}
              for c in gate.get("checks") or []]
    return {"baseline": None, "renderer": None, "tolerances": None, "counts": {}, "notes": [],
            **{k: v for k, v in gate.items() if v is not None}, "checks": checks}


def _cost_model_rows(results: Results) -> list:
    """The cost model's fits (bench.results.document.Fit), mode by mode; none where the run has no cost model (a mode or
    sampling without a fit is left out)."""
    return list(results.cost_model.fits) if results.cost_model is not None else []


#: What markdown would read as markup in text from a file: its inline punctuation, an '_' that is not inside a
#: word ('cost_ratio' cannot start emphasis), and the ']' that closes a link's text ('](', '][', ']:'). HTML
#: (<, >, &) is escaped as HTML.
MARKDOWN_SPECIAL = re.compile(r"[\\`*~|#]|(?<!\w)_|_(?!\w)|\](?=[(\[:])")


def markdown_text(value) -> str:
    """Text from a file (a model, region, view or level name, a note, a sentence that holds one) as markdown
    that shows it as it is: on one line, HTML escaped (no tags), markdown's markup backslash-escaped (no
    emphasis, links, code or table cells). Plain words, numbers and intervals such as [0.9, 1.1] are unchanged."""
    escaped = html_text.escape(re.sub(r"\s", " ", str(value)), quote=False)
    return MARKDOWN_SPECIAL.sub(lambda m: "\\" + m.group(0), escaped)


def markdown_table(frame: pd.DataFrame, **options) -> str:
    """A table as markdown: tabulate's, its text cells markdown_text, where tabulate is installed; else
    pandas' text in a fenced block (where nothing is markup), its fence longer than any run of backticks in it."""
    if not _has_tabulate():
        body = frame.to_string(index=False, na_rep="n/a")  # a missing value reads 'n/a', never 'NaN'
        fence = "`" * max(3, 1 + max((len(run) for run in re.findall(r"`+", body)), default=0))
        return f"{fence}\n{body}\n{fence}"
    frame = frame.astype(object).where(frame.notna(), None)  # a missing value reads 'n/a', never 'nan'
    for column in frame.columns:
        frame[column] = [markdown_text(v) if isinstance(v, str) else v for v in frame[column]]
    return frame.to_markdown(index=False, missingval="n/a", **options)


def _markdown(results: Results, answer: Answer, summary: pd.DataFrame, missing, gate) -> str:
    """summary.md: every piece of text from the results file goes through markdown_text."""
    md = markdown_text
    renderer = results.renderer if results.environment is not None and results.environment.has("gl_renderer") \
        else "unknown"
    lines = [f"# shadebench: {md(results.model)}", "",
             f"GL: {md(renderer)}; started {md(results.started)}, finished {md(results.finished or 'not finished')}",
             ""]
    lines += ["## The answer", ""] + [line for s, more in words.answer_parts(answer)
                                      for line in [f"- {md(s)}", *(f"  - {md(d)}" for d in more)]] + [""]
    lines += _decisions_lines(results.decisions)
    if answer.region_sentences:
        lines += ["## Regions", ""] + [f"- {md(s)}" for s in answer.region_sentences] + [""]
    if not summary.empty:
        lines.append(markdown_table(summary, floatfmt=".3f"))
    timing = findings.timing_summary(results)
    if timing["short"]:
        lines += ["", f"{len(timing['short'])} of {timing['cases']} case(s) did not reach the +-"
                      f"{words.percent_g(timing['precision_asked'])} precision asked for: " +
                  ", ".join(md(f"{r.lod} {r.sampling} view {r.view} (+-{words.percent(r.timing.precision)})")
                            for r in timing["short"][:20])]
    for r in timing["steps"]:
        lines += ["", md(f"Timing note, {r.lod} {r.sampling} view {r.view}: {r.timing.timing_note}")]
    if missing:
        lines += ["", f"**{len(missing)} planned case(s) missing** (interrupted run): " + md(", ".join(missing[:20]))]
    if gate:
        counts = ", ".join(f"{n} {v}" for v, n in sorted((gate.get("counts") or {}).items()))
        lines += ["", f"Gate: {md(gate.get('verdict'))} against {md(gate.get('baseline'))} ({md(counts)})"]
    return "\n".join(lines) + "\n"


def _decisions_lines(decided) -> list[str]:
    """What the answer decided and where the timed seconds went, where the run raced (results 'decisions';
    nothing where it has no whole racing record: a partial run, a suite's merged folder)."""
    if decided is None or not decided.raced:
        return []
    first, race, final = decided.first_pass, decided.race, decided.final
    return [f"Decisions at 95% family-wise (Holm, over {decided.looks + 1} look(s)): the first pass "
            f"({words.seconds(first.timed_s)} of timed frames) left {first.tied} of {first.total} comparison(s) open; "
            f"racing ({race.steps} step(s), {words.seconds(race.timed_s)}) ended with {final.tied} open "
            f"({markdown_text(decided.stopped)}).", ""]


def _has_tabulate() -> bool:
    try:
        import tabulate  # noqa: F401
        return True
    except ImportError:
        return False
