"""The results format: schema version, the case key, the columns of a case row, and the names of render files.

reports/ reads results files only and bench/ writes them; both import these definitions from here (bench may
import reports, never the other way), so the format has one definition.
"""
from __future__ import annotations

import json
import math
import re
from pathlib import Path

from .files import ShadebenchError

#: Schema history (results.json "schema_version"):
#: 3: sampling as an axis, the error split by cause, answer.json.
#: 4: the timing columns (rounds, batch, lead_in, timing_stop, precision, precision_target).
#: 5: racing and decisions: rows keep calibration_samples_ms and gpu_ns beside their other raw lists, and have
#:    rounds_raced (rounds added after the first pass), calibration_lead_in and timing_note (a step in the
#:    machine's speed inside the case); the document has "decisions" (what the answer decided and where the
#:    timed seconds went). A schema-4 file is read by upgrading it (upgrade_4); older ones are refused.
SCHEMA_VERSION = 5
#: What makes a case row unique. `sampling` names the samples ('1', 'msaa4', 'ssaa4'); `samples` is its count.
KEY = ("model", "lod", "mode", "sampling", "samples", "view", "width", "height")
#: A case is the key without the mode: its two rows (vertex, fragment) are timed together.
CASE = tuple(k for k in KEY if k != "mode")
#: The three causes an error against the reference is split into; each has a column ssim_highlight_<cause>.
CAUSES = ("shading", "geometry", "sampling")
#: Columns of results.csv, in order; results.json rows carry these and the raw samples.
COLUMNS = ("model", "lod", "fraction", "method", "triangles", "vertices", "mode", "sampling", "samples",
           "shaded_samples", "view", "view_name", "width", "height", "effects", "frames", "rounds", "batch",
           "lead_in", "timing_stop", "precision", "precision_target", "rounds_raced", "timing_note", "frame_ms",
           "frame_ms_p10", "frame_ms_p90", "frame_ms_iqr", "frame_ms_ci_low", "frame_ms_ci_high", "gpu_ms",
           "gpu_note", "submit_ms", "cost_ratio", "cost_ratio_ci_low", "cost_ratio_ci_high", "frame_per_calibration",
           "frame_per_calibration_ci_low", "frame_per_calibration_ci_high", "calibration_ms", "ssim_pair", "ssim_ref",
           "ssim_highlight_ref", "ssim_highlight_shading", "ssim_highlight_geometry", "ssim_highlight_sampling",
           "bounded_by", "psnr_ref", "flip_ref", "highlight_pixels", "highlight_threshold", "highlight_note",
           "geometric_error", "geometric_error_mean")

#: Columns of regions.csv: one row per case row and region (results.json keeps them in each row's "regions").
REGION_METRICS = ("ssim_highlight_ref", "ssim_highlight_shading", "pixels", "highlight_pixels", "note")
REGION_COLUMNS = (*KEY, "region", *REGION_METRICS)


def region_rows(rows) -> list[dict]:
    """The tidy table of region metrics: one dict per (case row, region), REGION_COLUMNS."""
    return [{**{k: r[k] for k in KEY}, "region": name, **{m: v.get(m) for m in REGION_METRICS}}
            for r in rows for name, v in (r.get("regions") or {}).items()]


def region_column(metric: str, region: str) -> str:
    """The column a region's metric takes in a flat table: 'ssim_highlight_ref[headlights]'."""
    return f"{metric}[{region}]"


def clean(value):
    """JSON has no NaN or inf: write them as null (the CSV keeps them as empty cells)."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [clean(v) for v in value]
    if hasattr(value, "tolist"):  # numpy scalars and arrays
        return clean(value.tolist())
    return value


def row_key(row: dict) -> tuple:
    return tuple(row[k] for k in KEY)


def case_key(row: dict) -> tuple:
    return tuple(row[k] for k in CASE)


def render_name(kind: str, *, view: int, width: int, height: int, lod: str | None = None,
                sampling: str | None = None, region: str | None = None) -> str:
    """The file name under DIR/renders/ of one picture.

    kind : 'vertex', 'fragment', 'diff' (|vertex - fragment|, needs lod and sampling), 'reference',
    'highlights' (one per view and size) or 'region' (the pixels a region covers in the reference, needs region).
    """
    stem = f"v{view}_{width}x{height}.png"
    if kind in ("reference", "highlights"):
        return f"{kind}_{stem}"
    if kind == "region":
        if not region:
            raise ValueError("render 'region' needs the region's name")
        return f"region-{re.sub(r'[^A-Za-z0-9_-]', '_', region)}_{stem}"
    if lod is None or sampling is None:
        raise ValueError(f"render {kind!r} needs its level and sampling")
    return f"{lod}_{sampling}_{kind}_{stem}"


class ResultsError(ShadebenchError):
    """A results (or baseline) file that is missing or malformed; the message names the file and the fix."""


def read_json(path, what: str, fix: str):
    """A JSON file's content, or one ResultsError naming the file: missing (with `fix`) or unreadable."""
    try:
        return json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise ResultsError(f"{path}: no {what} file; {fix}") from None
    except (OSError, ValueError) as e:
        raise ResultsError(f"{path}: not a readable {what} file ({e}); {fix}") from None


def check_rows(rows, path, fields=KEY) -> None:
    """Every row is an object with the case key's fields, or one ResultsError naming the first that is not."""
    if not isinstance(rows, list):
        raise ResultsError(f"{path}: 'rows' must be a list of case rows, got {type(rows).__name__}")
    for i, row in enumerate(rows):
        if not isinstance(row, dict):
            raise ResultsError(f"{path}: rows[{i}] is not an object")
        absent = [k for k in fields if k not in row]
        if absent:
            raise ResultsError(f"{path}: rows[{i}] lacks {', '.join(absent)}; the file is damaged or from "
                               "another tool, rerun `shadebench run`")


def upgrade_4(doc: dict) -> dict:
    """A schema-4 document as schema 5: no racing (rounds_raced 0), no timing note, the raw lists it did not
    keep empty (the calibration time and GPU time keep their columns), no decisions recorded."""
    rows = [{"rounds_raced": 0, "timing_note": "", "calibration_samples_ms": [], "gpu_ns": [], **r}
            if isinstance(r, dict) else r for r in doc["rows"]]
    return {**doc, "schema_version": SCHEMA_VERSION, "rows": rows, "upgraded_from": 4}


def read_results(folder) -> dict:
    """DIR/results.json (or the file itself), checked: one ResultsError for a missing or malformed file, an
    unknown schema (schema 4 is upgraded), rows without their case key, or an environment that is not an object."""
    path = Path(folder)
    path = path / "results.json" if path.is_dir() else path
    doc = read_json(path, "results", f"run `shadebench run --out {path.parent}` first")
    if not isinstance(doc, dict) or "rows" not in doc:
        raise ResultsError(f"{path}: not a shadebench results file (no 'rows')")
    if doc.get("schema_version") == 4 and isinstance(doc["rows"], list):
        doc = upgrade_4(doc)
    if doc.get("schema_version") != SCHEMA_VERSION:
        raise ResultsError(f"{path}: schema version {doc.get('schema_version')!r}, this shadebench reads "
                           f"{SCHEMA_VERSION}; rerun with this version")
    check_rows(doc["rows"], path)
    for key, kind in (("environment", dict), ("planned", list), ("scene", dict)):
        if key in doc and doc[key] is not None and not isinstance(doc[key], kind):
            raise ResultsError(f"{path}: '{key}' must be a{'n object' if kind is dict else ' list'}, got "
                               f"{type(doc[key]).__name__}; the file is damaged, rerun `shadebench run`")
    return doc
