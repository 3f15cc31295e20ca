"""The answers a report gives, computed from the results table only (pandas)."""
from __future__ import annotations

import math

import pandas as pd

TARGETS = (0.95, 0.98, 0.99)
ACCURACY = "ssim_highlight_ref"


def table(doc: dict) -> pd.DataFrame:
    rows = [{k: v for k, v in r.items() if k not in ("samples_ms", "ratios")} for r in doc["rows"]]
    return pd.DataFrame(rows)


def per_configuration(df: pd.DataFrame) -> pd.DataFrame:
    """One row per (mode, lod, size): triangles, frame time (median over views, with the widest interval of
    its views), and accuracy averaged over views."""
    if df.empty:
        return df
    g = df.groupby(["mode", "lod", "width", "height"], sort=False)
    out = g.agg(triangles=("triangles", "first"), frame_ms=("frame_ms", "median"),
                frame_ms_ci_low=("frame_ms_ci_low", "min"), frame_ms_ci_high=("frame_ms_ci_high", "max"),
                ssim_highlight_ref=(ACCURACY, "mean"), ssim_ref=("ssim_ref", "mean"),
                ssim_highlight_pair=("ssim_highlight_pair", "mean"), flip_ref=("flip_ref", "mean"),
                cost_ratio=("cost_ratio", "median"), views=("view", "nunique")).reset_index()
    return out.sort_values(["mode", "triangles"]).reset_index(drop=True)


def cheapest(configs: pd.DataFrame, target: float, mode: str | None = None):
    """The cheapest configuration whose mean highlight SSIM against the reference reaches `target`."""
    c = configs[configs[ACCURACY] >= target]
    if mode is not None:
        c = c[c["mode"] == mode]
    if c.empty:
        return None
    return c.sort_values("frame_ms").iloc[0]


def headline(configs: pd.DataFrame) -> dict:
    """Targets with their cheapest configuration, and the sentences comparing the modes."""
    answers = []
    for target in TARGETS:
        best = cheapest(configs, target)
        answers.append({"target": target, "best": None if best is None else best.to_dict()})
    sentences = []
    for target in TARGETS:
        v, f = cheapest(configs, target, "vertex"), cheapest(configs, target, "fragment")
        if v is None or f is None:
            missing = [m for m, b in (("per-vertex", v), ("per-fragment", f)) if b is None]
            sentences.append(f"At highlight SSIM {target}: {' and '.join(missing)} shading does not reach it on "
                             "any level of this sweep.")
            continue
        more = v["triangles"] / f["triangles"]
        delta = v["frame_ms"] - f["frame_ms"]
        sentences.append(
            f"At highlight SSIM {target}, per-vertex shading needs {more:.1f}x the triangles of per-fragment "
            f"({int(v['triangles']):,} at level {v['lod']} against {int(f['triangles']):,} at {f['lod']}), and "
            f"that costs {abs(delta):.2f} ms a frame {'more' if delta > 0 else 'less'} "
            f"({v['frame_ms']:.2f} ms against {f['frame_ms']:.2f} ms).")
    return {"answers": answers, "sentences": sentences}


def missing_cases(doc: dict) -> list[str]:
    planned = {tuple(p) for p in doc.get("planned", [])}
    done = {(r["model"], r["lod"], r["mode"], r["view"], r["width"], r["height"]) for r in doc["rows"]}
    return sorted(f"{lod} {mode} view {view} {w}x{h}" for (_, lod, mode, view, w, h) in planned - done)


def decimation_behaviour(configs: pd.DataFrame) -> str:
    """How highlight SSIM of vertex against fragment moves across decimated and subdivided levels."""
    if configs.empty:
        return ""
    v = configs[configs["mode"] == "vertex"].sort_values("triangles")
    parts = []
    for _, r in v.iterrows():
        value = r["ssim_highlight_pair"]
        parts.append(f"{r['lod']} {value:.3f}" if not (isinstance(value, float) and math.isnan(value))
                     else f"{r['lod']} n/a")
    return ("Highlight SSIM of per-vertex against per-fragment, coarse to fine: " + ", ".join(parts) +
            ". Below the original the geometry changes too (decimation moves the surface), so both modes move "
            "away from the reference; above it (midpoint subdivision) only the sampling grows, and per-vertex "
            "converges to per-fragment.")
