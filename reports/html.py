"""DIR/report.html (self-contained: pictures as base64 PNG, styles inline, no network) and DIR/summary.md."""
from __future__ import annotations

import base64
import io
import json
from pathlib import Path

import numpy as np
import pandas as pd

from . import analysis, plots

TEMPLATES = Path(__file__).parent / "templates"
SUMMARY_COLUMNS = ["lod", "mode", "triangles", "frame_ms", "frame_ms_ci_low", "frame_ms_ci_high",
                   "ssim_highlight_ref", "ssim_highlight_pair", "cost_ratio"]


class ReportError(ValueError):
    """A results folder the report cannot read; the message says the fix."""


def _read(folder: Path) -> dict:
    path = folder / "results.json"
    try:
        doc = json.loads(path.read_text())
    except FileNotFoundError:
        raise ReportError(f"{path}: no results file; run `shadebench run --out {folder}` first") from None
    except (OSError, ValueError) as e:
        raise ReportError(f"{path}: not a readable results file ({e})") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("rows"), list):
        raise ReportError(f"{path}: not a shadebench results file (no 'rows')")
    return doc


def _write_atomic(path: Path, data: bytes) -> None:
    """Through a temporary file, so a reader never sees half a report (reports/ imports no mesh code, so
    meshes.cache.write_atomic is not used here)."""
    import os
    import tempfile
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    with os.fdopen(fd, "wb") as f:
        f.write(data)
    os.replace(tmp, path)


def _data_uri(png: bytes) -> str:
    return "data:image/png;base64," + base64.b64encode(png).decode()


def _file_uri(path: Path) -> str | None:
    return _data_uri(path.read_bytes()) if path.exists() else None


def _encode(image: np.ndarray) -> bytes:
    import matplotlib.image
    buffer = io.BytesIO()
    matplotlib.image.imsave(buffer, np.clip(image, 0, 1), format="png")
    return buffer.getvalue()


def _strongest_highlight(mask_path: Path, box: int) -> tuple[int, int] | None:
    """Centre (row, col) of the box x box window holding the most highlight pixels."""
    import matplotlib.image
    if not mask_path.exists():
        return None
    mask = matplotlib.image.imread(str(mask_path))[..., 0] > 0.5
    if not mask.any():
        return None
    s = np.pad(mask.astype(np.int64).cumsum(0).cumsum(1), ((1, 0), (1, 0)))
    h, w = mask.shape
    b = min(box, h, w)
    window = s[b:, b:] - s[:-b, b:] - s[b:, :-b] + s[:-b, :-b]
    r, c = np.unravel_index(np.argmax(window), window.shape)
    return int(r + b // 2), int(c + b // 2)


def _crop(path: Path, center, box: int, zoom: int = 3) -> str | None:
    import matplotlib.image
    if not path.exists() or center is None:
        return None
    image = matplotlib.image.imread(str(path))[..., :3]
    h, w = image.shape[:2]
    b = min(box, h, w)
    r0 = int(np.clip(center[0] - b // 2, 0, h - b))
    c0 = int(np.clip(center[1] - b // 2, 0, w - b))
    crop = image[r0:r0 + b, c0:c0 + b]
    return _data_uri(_encode(np.repeat(np.repeat(crop, zoom, 0), zoom, 1)))


def _pictures(folder: Path, doc: dict, df: pd.DataFrame) -> list[dict]:
    renders = folder / "renders"
    if df.empty:
        return []
    levels = df.sort_values("triangles").lod.drop_duplicates().tolist()
    chosen = list(dict.fromkeys([levels[0], levels[len(levels) // 2], levels[-1]]))
    w, h = int(df.width.iloc[0]), int(df.height.iloc[0])
    out = []
    for view in sorted(df.view.unique()):
        name = df[df.view == view].view_name.iloc[0]
        center = _strongest_highlight(renders / f"highlights_v{view}_{w}x{h}.png", max(32, min(w, h) // 6))
        rows = []
        for lod in chosen:
            stem = f"v{view}_{w}x{h}.png"
            rows.append({"lod": lod,
                         "vertex": _file_uri(renders / f"{lod}_vertex_{stem}"),
                         "fragment": _file_uri(renders / f"{lod}_fragment_{stem}"),
                         "diff": _file_uri(renders / f"{lod}_diff_{stem}"),
                         "crop_vertex": _crop(renders / f"{lod}_vertex_{stem}", center, max(32, min(w, h) // 6)),
                         "crop_fragment": _crop(renders / f"{lod}_fragment_{stem}", center, max(32, min(w, h) // 6))})
        out.append({"view": int(view), "name": name, "size": f"{w}x{h}",
                    "reference": _file_uri(renders / f"reference_v{view}_{w}x{h}.png"),
                    "crop_reference": _crop(renders / f"reference_v{view}_{w}x{h}.png", center,
                                            max(32, min(w, h) // 6)),
                    "rows": rows})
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
    return s.sort_values(["triangles", "mode"]).reset_index(drop=True)


def build_report(folder) -> Path:
    """Write DIR/report.html and DIR/summary.md from DIR/results.json and DIR/renders/; returns the HTML path."""
    import jinja2
    folder = Path(folder)
    doc = _read(folder)
    df = analysis.table(doc)
    configs = analysis.per_configuration(df)
    head = analysis.headline(configs) if not configs.empty else {"answers": [], "sentences": []}
    missing = analysis.missing_cases(doc)
    gate = None
    if (folder / "gate.json").exists():
        try:
            gate = json.loads((folder / "gate.json").read_text())
        except ValueError:
            gate = None
    charts = []
    if not configs.empty:
        charts.append(("Frame time against triangles, with the fitted cost model",
                       plots.frame_time(configs, doc.get("cost_model") or {})))
        charts.append(("Accuracy against triangles", plots.accuracy(configs)))
        charts.append(("Frame time against accuracy (Pareto front)", plots.pareto(configs)))
        charts.append(("Fragment / vertex cost ratio", plots.cost_ratio(df)))
        if df[["width", "height"]].drop_duplicates().shape[0] > 1:
            charts.append(("Frame time against pixels", plots.pixels(df)))
    if doc.get("ablation"):
        charts.append(("Per-effect cost", plots.ablation(doc["ablation"])))
    full_columns = [c for c in ("lod", "mode", "view", "width", "height", "triangles", "vertices", "effects",
                                "frames", "frame_ms", "frame_ms_ci_low", "frame_ms_ci_high", "gpu_ms", "cost_ratio",
                                "ssim_pair", "ssim_highlight_pair", "ssim_ref", "ssim_highlight_ref", "psnr_ref",
                                "flip_ref", "geometric_error", "highlight_note") if c in df.columns]
    summary = summary_table(configs)
    ladder = pd.DataFrame(doc.get("ladder", []))
    env = doc.get("environment", {})
    env_rows = [(k, v) for k, v in env.items() if k != "packages"] + \
               [(f"package {k}", v) for k, v in (env.get("packages") or {}).items()]
    cost_model = doc.get("cost_model") or {}
    loader = jinja2.Environment(loader=jinja2.FileSystemLoader(TEMPLATES), autoescape=True)
    loader.filters["fmt"] = _fmt
    html = loader.get_template("report.html.j2").render(
        doc=doc, head=head, missing=missing, charts=[(t, _data_uri(p)) for t, p in charts],
        pictures=_pictures(folder, doc, df), summary=summary.to_dict("records"), summary_columns=list(summary.columns),
        rows=df[full_columns].to_dict("records") if not df.empty else [], full_columns=full_columns,
        ladder=ladder.to_dict("records"), ladder_columns=list(ladder.columns), env_rows=env_rows,
        behaviour=analysis.decimation_behaviour(configs), cost_model=cost_model, gate=gate,
        parts=[p for p in doc.get("diagnostics", {}).get("skipped_parts", [])])
    _write_atomic(folder / "report.html", html.encode())
    _write_atomic(folder / "summary.md", _markdown(doc, head, summary, missing, gate).encode())
    return folder / "report.html"


def _markdown(doc, head, summary: pd.DataFrame, missing, gate) -> str:
    lines = [f"# shadebench: {doc.get('model')}", "",
             f"GL: {doc.get('environment', {}).get('gl_renderer', 'unknown')}; started {doc.get('started')}, "
             f"finished {doc.get('finished') or 'not finished'}", ""]
    lines += [f"- {s}" for s in head["sentences"]] + [""]
    if not summary.empty:
        lines.append(summary.to_markdown(index=False, floatfmt=".3f") if _has_tabulate() else
                     "```\n" + summary.to_string(index=False) + "\n```")
    if missing:
        lines += ["", f"**{len(missing)} planned case(s) missing** (interrupted run): " + ", ".join(missing[:20])]
    if gate:
        counts = ", ".join(f"{n} {v}" for v, n in sorted((gate.get("counts") or {}).items()))
        lines += ["", f"Gate: {gate.get('verdict')} against `{gate.get('baseline')}` ({counts})"]
    return "\n".join(lines) + "\n"


def _has_tabulate() -> bool:
    try:
        import tabulate  # noqa: F401
        return True
    except ImportError:
        return False
