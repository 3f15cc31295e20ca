"""DIR/report.html (self-contained: pictures as base64 PNG, styles inline, no network) and DIR/summary.md."""
from __future__ import annotations

import base64
import html as html_text
import io
import json
import re
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

from . import analysis, plots
from .files import write_atomic
from .schema import (GATE_DOCUMENT, ResultsError, byte_limit, problem, read_bytes, read_json, read_results,
                     render_name)

TEMPLATES = Path(__file__).parent / "templates"
SUMMARY_COLUMNS = ["width", "height", "lod", "sampling", "mode", "triangles", "frame_ms", "frame_ms_ci_low", "frame_ms_ci_high",
                   "ssim_highlight_ref", "ssim_highlight_shading", "ssim_highlight_geometry",
                   "ssim_highlight_sampling", "bounded_by", "cost_ratio"]


def _data_uri(png: bytes) -> str:
    return "data:image/png;base64," + base64.b64encode(png).decode()


#: Bytes read from one picture of renders/ (a PNG the run wrote: 1280x720 takes about 1 MB); the environment
#: variable raises it. A larger file, one that is not a regular file, or not a PNG, is left out with a warning.
MAX_PICTURE_BYTES = 256 << 20
PICTURE_BYTES_VARIABLE = "SHADEBENCH_MAX_PICTURE_BYTES"
#: Pixels of one picture decoded: the largest framebuffer GL draws (16384 x 16384).
MAX_PICTURE_PIXELS = 16384 * 16384
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _png_bytes(path: Path) -> bytes | None:
    """A picture's PNG bytes, None where there is none (an interrupted run's, say), or None with a warning where
    the file is not a regular file, larger than the limit or not a PNG."""
    if not path.exists():
        return None
    try:
        data = read_bytes(path, "picture", byte_limit(PICTURE_BYTES_VARIABLE, MAX_PICTURE_BYTES),
                          PICTURE_BYTES_VARIABLE)
    except (ResultsError, OSError) as e:
        warnings.warn(f"{_folded(e)}; the report leaves this picture out", stacklevel=3)
        return None
    if not data.startswith(PNG_SIGNATURE):
        warnings.warn(f"{path}: not a PNG file; the report leaves this picture out", stacklevel=3)
        return None
    return data


def _picture(path: Path) -> np.ndarray | None:
    """A picture of renders/ as (h, w, 3) float in [0, 1], or None (see _png_bytes; a PNG that does not decode,
    or of more than MAX_PICTURE_PIXELS, is left out with a warning)."""
    from PIL import Image
    data = _png_bytes(path)
    if data is None:
        return None
    try:
        with Image.open(io.BytesIO(data)) as image:
            if image.width * image.height > MAX_PICTURE_PIXELS:
                raise ValueError(f"{image.width}x{image.height} pixels, more than {MAX_PICTURE_PIXELS}")
            return np.asarray(image.convert("RGB"), dtype=np.float64) / 255
    except (OSError, ValueError, SyntaxError, Image.DecompressionBombError) as e:
        warnings.warn(f"{path}: not a picture the report can read ({_folded(e)}); the report leaves it out",
                      stacklevel=3)
        return None


def _folded(error: BaseException) -> str:
    """An error's message on one line."""
    return " ".join(str(error).split())


def _file_uri(path: Path) -> str | None:
    data = _png_bytes(path)
    return None if data is None else _data_uri(data)


def encode_png(image: np.ndarray) -> bytes:
    """(h, w, 3) float in [0, 1] as 8-bit PNG bytes (rounded to the nearest step): the one PNG encoder, for the
    report's inline pictures and the harness's files (bench.images)."""
    from PIL import Image
    buffer = io.BytesIO()
    Image.fromarray((np.clip(image, 0, 1) * 255).round().astype(np.uint8)).save(buffer, format="PNG")
    return buffer.getvalue()


def _strongest_highlight(mask_path: Path, box: int) -> tuple[int, int] | None:
    """Centre (row, col) of the box x box window holding the most highlight pixels."""
    mask = _mask(mask_path)
    if mask is None or not mask.any():
        return None
    s = np.pad(mask.astype(np.int64).cumsum(0).cumsum(1), ((1, 0), (1, 0)))
    h, w = mask.shape
    b = min(box, h, w)
    window = s[b:, b:] - s[:-b, b:] - s[b:, :-b] + s[:-b, :-b]
    r, c = np.unravel_index(np.argmax(window), window.shape)
    return int(r + b // 2), int(c + b // 2)


def _crop(path: Path, center, box: int, zoom: int = 3, outline: np.ndarray | None = None) -> str | None:
    """A box x box crop around `center` (row, col), zoomed; with `outline` (h, w) bool, its edge drawn yellow
    (where the picture has the outline's size)."""
    image = _picture(path) if center is not None else None
    if image is None:
        return None
    if outline is not None and outline.shape == image.shape[:2]:
        from scipy.ndimage import binary_erosion
        image[outline & ~binary_erosion(outline)] = (1.0, 0.85, 0.0)
    h, w = image.shape[:2]
    b = min(box, h, w)
    r0 = int(np.clip(center[0] - b // 2, 0, h - b))
    c0 = int(np.clip(center[1] - b // 2, 0, w - b))
    crop = image[r0:r0 + b, c0:c0 + b]
    return _data_uri(encode_png(np.repeat(np.repeat(crop, zoom, 0), zoom, 1)))


def _pictures(folder: Path, doc: dict, df: pd.DataFrame) -> list[dict]:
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
            return renders / render_name(kind, lod=lod, sampling=sampling, view=int(view), width=w, height=h)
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


def _mask(path: Path) -> np.ndarray | None:
    """A mask PNG of renders/ (white where set) as (h, w) bool, or None where the file is absent (_picture)."""
    picture = _picture(path)
    return None if picture is None else picture[..., 0] > 0.5


def _region_pictures(folder: Path, df: pd.DataFrame, regions: list[str]) -> list[dict]:
    """Per region and view of the first size where it is visible: the reference with the region outlined, and
    per-vertex | per-fragment at the level nearest the original, first sampling, cropped around the region."""
    if df.empty or not regions:
        return []
    renders = folder / "renders"
    w, h = int(df.width.iloc[0]), int(df.height.iloc[0])
    sampling = df.sampling.iloc[0]
    lod = df.iloc[(np.log(df.fraction.astype(float))).abs().argsort().iloc[0]]["lod"]
    out = []
    for region in regions:
        for view in sorted(df.view.unique()):
            def path(kind, **kw):
                return renders / render_name(kind, view=int(view), width=w, height=h, **kw)
            mask = _mask(path("region", region=region))
            if mask is None or not mask.any():
                continue
            rows, cols = np.nonzero(mask)
            center = (int(rows.mean()), int(cols.mean()))
            box = int(min(max(np.ptp(rows), np.ptp(cols), 32) * 1.2, min(w, h)))
            zoom = max(1, 240 // box)
            crops = {"reference": _crop(path("reference"), center, box, zoom, outline=mask)}
            for mode in ("vertex", "fragment"):
                crops[mode] = _crop(path(mode, lod=lod, sampling=sampling), center, box, zoom, outline=mask)
            out.append({"region": region, "view": int(view), "lod": lod, "sampling": sampling, **crops})
    return out


def _fmt(value, digits=3):
    if value is None or (isinstance(value, float) and not np.isfinite(value)):
        return "n/a"
    if isinstance(value, float):
        return f"{value:.{digits}f}"
    return str(value)


def summary_table(configs: pd.DataFrame) -> pd.DataFrame:
    if configs.empty:
        return configs
    s = configs[[c for c in SUMMARY_COLUMNS if c in configs.columns]].copy()
    return s.sort_values(["width", "height", "triangles", "sampling", "mode"]).reset_index(drop=True)


def write_answer(folder, doc: dict, answer: dict | None = None) -> Path:
    """DIR/answer.json: reports.analysis.answer of the results (given, or worked out here), machine-readable."""
    path = Path(folder) / "answer.json"
    answer = analysis.answer(doc) if answer is None else answer
    write_atomic(path, (json.dumps(analysis.clean(answer), indent=1) + "\n").encode())
    return path


def _charts(doc: dict, df: pd.DataFrame, configs: pd.DataFrame) -> list[tuple[str, bytes]]:
    """The plots of the first picture size, each (title, PNG); a plot with nothing to show is left out."""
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
               plots.frame_time(first, doc.get("cost_model") or {})),
              ("Accuracy against triangles" + size, plots.accuracy(first)),
              ("Frame time against highlight accuracy (Pareto front)" + size, plots.pareto(first)),
              ("What bounds each configuration: the error of each cause alone" + size, plots.causes(first)),
              ("Fragment / vertex cost ratio", plots.cost_ratio(df))]
    if df[["width", "height"]].drop_duplicates().shape[0] > 1:
        charts.append(("Frame time against pixels", plots.pixels(df)))
    if doc.get("ablation"):
        charts.append(("Per-effect cost", plots.ablation(doc["ablation"])))
    return [(t, png) for t, png in charts if png is not None]


FULL_COLUMNS = ("lod", "sampling", "mode", "view", "width", "height", "triangles", "vertices", "effects", "frames",
                "rounds", "batch", "precision", "frame_ms", "frame_ms_ci_low", "frame_ms_ci_high", "gpu_ms", "cost_ratio", "ssim_pair",
                "ssim_ref", "ssim_highlight_ref", "ssim_highlight_shading", "ssim_highlight_geometry",
                "ssim_highlight_sampling", "bounded_by", "psnr_ref", "flip_ref", "geometric_error",
                "highlight_note", "gpu_note")


def build_report(folder) -> Path:
    """Write DIR/report.html, DIR/summary.md and DIR/answer.json from DIR/results.json and DIR/renders/;
    returns the HTML path."""
    import jinja2
    folder = Path(folder)
    doc = read_results(folder)
    df = analysis.table(doc)
    configs = analysis.per_configuration(doc, df)
    answer = analysis.answer(doc)
    missing = analysis.missing_cases(doc)
    gate = _gate(folder)
    full_columns = [c for c in FULL_COLUMNS if c in df.columns]
    summary = summary_table(configs)
    ladder = pd.DataFrame(doc.get("ladder", []))
    env = doc.get("environment") or {}
    env_rows = [(k, v) for k, v in env.items() if k != "packages"] + \
               [(f"package {k}", v) for k, v in (env.get("packages") or {}).items()]
    loader = jinja2.Environment(loader=jinja2.FileSystemLoader(TEMPLATES), autoescape=True)
    loader.filters["fmt"] = _fmt
    html = loader.get_template("report.html.j2").render(
        doc=doc, answer=answer, decisions=doc.get("decisions"), missing=missing, environment=env, scene=doc.get("scene") or {},
        reference=doc.get("reference") or {},
        charts=[(t, _data_uri(p)) for t, p in _charts(doc, df, configs)],
        pictures=_pictures(folder, doc, df), summary=summary.to_dict("records"), summary_columns=list(summary.columns),
        rows=df[full_columns].to_dict("records") if not df.empty else [], full_columns=full_columns,
        ladder=ladder.to_dict("records"), ladder_columns=list(ladder.columns), env_rows=env_rows,
        behaviour=analysis.decimation_behaviour(configs), cost_model=_cost_model_rows(doc), gate=gate,
        references=doc.get("references") or [], regions=_region_pictures(folder, df, analysis.region_names(df)),
        region_parts=doc.get("regions") or {}, parts=list(doc.get("diagnostics", {}).get("skipped_parts", [])),
        timing=analysis.timing_summary(doc))
    write_atomic(folder / "report.html", html.encode(errors="backslashreplace"))
    write_atomic(folder / "summary.md", _markdown(doc, answer, summary, missing, gate).encode(errors="backslashreplace"))
    write_answer(folder, doc, answer)
    return folder / "report.html"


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
    return gate


def _cost_model_rows(doc: dict) -> list[dict]:
    """The cost model as rows (mode, sampling, fit)."""
    return [{"mode": mode, "sampling": sampling, **fit}
            for mode, by_sampling in (doc.get("cost_model") or {}).items()
            for sampling, fit in (by_sampling or {}).items()]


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
        body = frame.to_string(index=False)
        fence = "`" * max(3, 1 + max((len(run) for run in re.findall(r"`+", body)), default=0))
        return f"{fence}\n{body}\n{fence}"
    frame = frame.copy()
    for column in frame.columns:
        if frame[column].dtype == object:
            frame[column] = [markdown_text(v) if isinstance(v, str) else v for v in frame[column]]
    return frame.to_markdown(index=False, **options)


def _markdown(doc, answer, summary: pd.DataFrame, missing, gate) -> str:
    """summary.md: every piece of text from the results file goes through markdown_text."""
    md = markdown_text
    lines = [f"# shadebench: {md(doc.get('model'))}", "",
             f"GL: {md((doc.get('environment') or {}).get('gl_renderer', 'unknown'))}; started "
             f"{md(doc.get('started'))}, finished {md(doc.get('finished') or 'not finished')}", ""]
    lines += ["## The answer", ""] + [f"- {md(s)}" for s in answer["sentences"]] + [""]
    lines += _decisions_lines(doc.get("decisions") or {})
    if answer.get("region_sentences"):
        lines += ["## Regions", ""] + [f"- {md(s)}" for s in answer["region_sentences"]] + [""]
    if not summary.empty:
        lines.append(markdown_table(summary, floatfmt=".3f"))
    timing = analysis.timing_summary(doc)
    if timing["short"]:
        lines += ["", f"{len(timing['short'])} of {timing['cases']} case(s) did not reach the +-"
                      f"{100 * timing['precision']:g}% precision asked for: " +
                  ", ".join(md(f"{r['lod']} {r['sampling']} view {r['view']} (")
                            + (f"+-{100 * r['precision']:.1f}%)" if r.get("precision") is not None else "n/a)")
                            for r in timing["short"][:20])]
    for r in timing["steps"]:
        lines += ["", md(f"Timing note, {r['lod']} {r['sampling']} view {r['view']}: {r['timing_note']}")]
    if missing:
        lines += ["", f"**{len(missing)} planned case(s) missing** (interrupted run): " + md(", ".join(missing[:20]))]
    if gate:
        counts = ", ".join(f"{n} {v}" for v, n in sorted((gate.get("counts") or {}).items()))
        lines += ["", f"Gate: {md(gate.get('verdict'))} against {md(gate.get('baseline'))} ({md(counts)})"]
    return "\n".join(lines) + "\n"


def _decisions_lines(decided: dict) -> list[str]:
    """What the answer decided and where the timed seconds went, where the run raced (results 'decisions')."""
    if not decided.get("final"):
        return []
    first, race, final = decided["first_pass"], decided["race"], decided["final"]
    return [f"Decisions at 95% family-wise (Holm, over {decided.get('looks', 0) + 1} look(s)): the first pass "
            f"({first['timed_s']:.0f} s of timed frames) left {first['tied']} of "
            f"{first['decided'] + first['tied']} comparison(s) open; racing ({race['steps']} step(s), "
            f"{race['timed_s']:.0f} s) ended with {final['tied']} open ({markdown_text(decided['stopped'])}).", ""]


def _has_tabulate() -> bool:
    try:
        import tabulate  # noqa: F401
        return True
    except ImportError:
        return False
