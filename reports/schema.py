"""The results format: schema version, the case key, the columns of a case row, and the names of render files.

reports/ reads results files only and bench/ writes them; both import these definitions from here (bench may
import reports, never the other way), so the format has one definition.
"""
from __future__ import annotations

import math

SCHEMA_VERSION = 3
#: What makes a case row unique. `sampling` names the samples ('1', 'msaa4', 'ssaa4'); `samples` is its count.
KEY = ("model", "lod", "mode", "sampling", "samples", "view", "width", "height")
#: A case is the key without the mode: its two rows (vertex, fragment) are timed together.
CASE = tuple(k for k in KEY if k != "mode")
#: The three causes an error against the reference is split into; each has a column ssim_highlight_<cause>.
CAUSES = ("shading", "geometry", "sampling")
#: Columns of results.csv, in order; results.json rows carry these and the raw samples.
COLUMNS = ("model", "lod", "fraction", "method", "triangles", "vertices", "mode", "sampling", "samples",
           "shaded_samples", "view", "view_name", "width", "height", "effects", "frames", "batch", "frame_ms",
           "frame_ms_p10", "frame_ms_p90", "frame_ms_iqr", "frame_ms_ci_low", "frame_ms_ci_high", "gpu_ms",
           "gpu_note", "submit_ms", "cost_ratio", "cost_ratio_ci_low", "cost_ratio_ci_high", "frame_per_calibration",
           "frame_per_calibration_ci_low", "frame_per_calibration_ci_high", "calibration_ms", "ssim_pair", "ssim_ref",
           "ssim_highlight_ref", "ssim_highlight_shading", "ssim_highlight_geometry", "ssim_highlight_sampling",
           "bounded_by", "psnr_ref", "flip_ref", "highlight_pixels", "highlight_threshold", "highlight_note",
           "geometric_error", "geometric_error_mean")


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
                sampling: str | None = None) -> str:
    """The file name under DIR/renders/ of one picture.

    kind : 'vertex', 'fragment', 'diff' (|vertex - fragment|, needs lod and sampling), 'reference' or
    'highlights' (one per view and size).
    """
    stem = f"v{view}_{width}x{height}.png"
    if kind in ("reference", "highlights"):
        return f"{kind}_{stem}"
    if lod is None or sampling is None:
        raise ValueError(f"render {kind!r} needs its level and sampling")
    return f"{lod}_{sampling}_{kind}_{stem}"
