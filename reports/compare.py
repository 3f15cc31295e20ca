"""The page that compares two runs (`shadebench compare OLD NEW`, `shadebench gate --html`): the answer of each
side by side with what changed, per case the cost ratio and the frame time of each with the gate's verdict on
their ratio, and the pictures of the cases whose accuracy changed with their difference map.

It reads results files only: OLD is a run folder or a baseline (its results document as bench.gate reads it;
a baseline keeps no pictures and no per-frame times), NEW a run folder. The verdicts are the gate's checks
(bench.gate.compare), handed over as gate.json holds them: this module words them, it does not decide them.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from markupsafe import Markup

from . import analysis, pictures
from .files import write_atomic
from .rows import CaseRow, case_rows
from .schema import GATE_FIELDS, render_name

TEMPLATES = Path(__file__).parent / "templates"
#: The gate's time verdicts in the page's words (bench.gate.time_check: regressed only when the whole 95%
#: interval of new/old lies above 1 + the tolerance, improved only when wholly below 1 - it).
TIME_WORDS = {"regressed": "slower", "improved": "faster", "ok": "same within noise", "missing": "missing"}
#: Accuracy verdicts that show a case's pictures.
CHANGED = ("regressed", "improved", "changed")
#: What makes two runs' times comparable: the machine and the renderer (environment fields).
MACHINE_FIELDS = (("gl_renderer", "renderer"), ("lp_num_threads", "LP_NUM_THREADS"), ("cpu_model", "CPU"),
                  ("cpu_count", "CPU count"))


@dataclass(frozen=True)
class Side:
    """One side of a comparison: what it was given as (a path), its results document (or a baseline), and its
    run folder where it has one (renders/), None for a baseline."""

    name: str
    doc: dict
    folder: Path | None = None

    @property
    def rows(self) -> list[CaseRow]:
        return case_rows(self.doc, required=GATE_FIELDS)

    @property
    def environment(self) -> dict:
        return self.doc.get("environment") or {}


def case_label(row: CaseRow) -> str:
    """A case's name in the gate's checks and on the page: 'original 1 front-left 640x360'."""
    return f"{row.lod} {row.sampling} {row.view_name or f'view {row.view}'} {row.width}x{row.height}"


def machine_difference(old: dict, new: dict) -> str | None:
    """How the two runs' machines or renderers differ (environment: renderer, llvmpipe threads, CPU), in one
    phrase; None where they are the same."""
    a, b = old.get("environment") or {}, new.get("environment") or {}
    for key, words in MACHINE_FIELDS:
        if a.get(key) != b.get(key):
            return f"their {words} differ ({a.get(key)!r} against {b.get(key)!r})"
    return None


def _configuration(c: dict | None) -> str:
    return "" if not c else f"{c.get('mode')} {c.get('lod')} {c.get('sampling')}"


def _target_changes(old: dict | None, new: dict | None) -> list[str]:
    """What changed in one target's answer: reached, the pick, the tie set, the bound."""
    if old is None or new is None:
        return ["only in one run"]
    if bool(old.get("reached")) != bool(new.get("reached")):
        return ["now reached" if new.get("reached") else "no longer reached"]
    if not new.get("reached"):
        return [] if old.get("bounded_by") == new.get("bounded_by") else \
            [f"bound by {old.get('bounded_by')} \u2192 {new.get('bounded_by')}"]
    out = []
    if _configuration(old.get("configuration")) != _configuration(new.get("configuration")):
        out.append(f"pick {_configuration(old.get('configuration'))} \u2192 {_configuration(new.get('configuration'))}")
    ties_old = {_configuration(c) for c in old.get("tie_set", [])[1:]}
    ties_new = {_configuration(c) for c in new.get("tie_set", [])[1:]}
    out += [f"tied now: {c}" for c in sorted(ties_new - ties_old)]
    out += [f"no longer tied: {c}" for c in sorted(ties_old - ties_new)]
    if old.get("status") != new.get("status"):
        out.append(f"{old.get('status')} \u2192 {new.get('status')}")
    return out


def answers_side_by_side(old: dict, new: dict) -> list[dict]:
    """Per picture size of the new answer, per target: the old and the new target's answer and what changed."""
    old_sizes = {(s.get("width"), s.get("height")): s for s in old.get("sizes", [])}
    out = []
    for size in new.get("sizes", []):
        before = old_sizes.get((size.get("width"), size.get("height"))) or {}
        by_target = {t.get("target"): t for t in before.get("targets", [])}
        rows = []
        for t in size.get("targets", []):
            o = by_target.get(t.get("target"))
            rows.append({"target": t.get("target"), "old": o, "new": t, "changes": _target_changes(o, t)})
        out.append({"size": f"{size.get('width')}x{size.get('height')}", "targets": rows})
    return out


def _time_cell(check: dict | None) -> dict:
    """One time check as the page shows it: the change with its interval, and the verdict in words."""
    if check is None:
        return {"change": "not gated", "verdict": "", "words": ""}
    return {"change": check.get("change"), "verdict": check.get("verdict"),
            "words": TIME_WORDS.get(check.get("verdict"), check.get("verdict"))}


def case_table(old: Side, new: Side, checks: list[dict]) -> list[dict]:
    """Per case of the old run (the gate's cases) and mode: its frame time on each side (ms, shown), the gate's
    verdict on the ratio of its frames over the calibration draw, and (on the case's first row) the cost ratio of
    each side with the verdict on theirs."""
    by_check = {(c.get("case"), c.get("metric")): c for c in checks if c.get("kind") in ("time", "case")}
    new_rows = {r.key: r for r in new.rows}
    out = []
    for row in old.rows:
        label = case_label(row)
        other = new_rows.get(row.key)
        cost = by_check.get((label, "cost_ratio"))
        out.append({"case": label, "lod": row.lod, "sampling": row.sampling, "view": row.view, "mode": row.mode,
                    "old_ms": row.timing.frame_ms, "new_ms": other.timing.frame_ms if other else math.nan,
                    "old_cost": row.timing.cost_ratio, "new_cost": other.timing.cost_ratio if other else math.nan,
                    "time": _time_cell(by_check.get((label, f"frame_per_calibration [{row.mode}]"))),
                    "cost": _time_cell(cost), "missing": other is None})
    return out


def verdict_counts(table: list[dict]) -> dict:
    """How many mode rows are slower, faster, the same within noise (or missing)."""
    out: dict = {}
    for r in table:
        words = r["time"]["words"] or "not gated"
        out[words] = out.get(words, 0) + 1
    return out


def _difference(old_path: Path, new_path: Path) -> dict | None:
    """The old and the new picture and 1 - SSIM of the new against the old, as a heat map with its colour bar;
    None where a picture is missing or the two differ in size."""
    a, b = pictures.picture(old_path), pictures.picture(new_path)
    if a is None or b is None or a.shape != b.shape:
        return None
    error = pictures.error_map(b, a)
    vmax = pictures.map_scale([error])
    return {"old": pictures.data_uri(pictures.encode_png(a)), "new": pictures.data_uri(pictures.encode_png(b)),
            "map": pictures.data_uri(pictures.encode_png(pictures.heat(error, vmax))), "vmax": vmax,
            "bar": Markup(pictures.colour_bar(vmax, "1 \u2212 SSIM, new against old")),
            "mean": float(np.mean(error))}


def accuracy_changes(old: Side, new: Side, checks: list[dict], limit: int = 12) -> list[dict]:
    """The cases whose accuracy the gate saw change (regressed, improved or changed), each with its checks and,
    per mode, the old and new pictures and their difference map (where both sides have renders/); at most
    `limit` cases get pictures."""
    changed: dict = {}
    for c in checks:
        if c.get("kind") == "accuracy" and c.get("verdict") in CHANGED:
            changed.setdefault(c.get("case"), []).append(c)
    by_label: dict = {}
    for row in new.rows:
        by_label.setdefault(case_label(row), []).append(row)
    out = []
    for i, (label, found) in enumerate(changed.items()):
        shown = []
        for row in by_label.get(label, []) if i < limit else []:
            name = render_name(row.mode, lod=row.lod, sampling=row.sampling, view=int(row.view),
                               size=(row.width, row.height))
            if new.folder is None:
                continue
            pair = _difference(old.folder / "renders" / name, new.folder / "renders" / name) \
                if old.folder is not None else None
            only = pictures.file_uri(new.folder / "renders" / name)
            shown.append({"mode": row.mode, "pair": pair, "new_only": only})
        out.append({"case": label, "checks": found, "pictures": shown})
    return out


@dataclass(frozen=True)
class Verdicts:
    """What the gate found (bench.gate.compare, as gate.json holds it): every check as a dict, the notes, and
    the tolerances it was run with ({"time": 0.1, "ssim": 0.002})."""

    checks: list
    notes: list
    tolerances: dict


def build_page(old: Side, new: Side, verdicts: Verdicts, out, *, across: str | None = None) -> Path:
    """Write the comparison page to `out` (one self-contained HTML file); returns its path. `across` is the
    machine difference the caller allowed (machine_difference), None for one machine."""
    import jinja2
    from .html import _fmt
    checks = verdicts.checks
    table = case_table(old, new, checks)
    answers = answers_side_by_side(analysis.answer(old.doc), analysis.answer(new.doc))
    loader = jinja2.Environment(loader=jinja2.FileSystemLoader(TEMPLATES), autoescape=True)
    loader.filters["fmt"] = _fmt
    html = loader.get_template("compare.html.j2").render(
        old=old, new=new, table=table, counts=verdict_counts(table), answers=answers, notes=verdicts.notes,
        accuracy=accuracy_changes(old, new, checks), checks=checks, tolerances=verdicts.tolerances, across=across,
        time_words=TIME_WORDS, model=new.doc.get("model"))
    out = Path(out)
    write_atomic(out, html.encode(errors="backslashreplace"))
    return out

