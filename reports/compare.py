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

from . import pictures
from . import words
from bench.analysis.answer import Answer, TargetAnswer, read_answer
from bench.results.files import write_atomic
from bench.results.document import Environment, Results
from bench.results.rows import CaseRow
from bench.results.schema import render_name

TEMPLATES = Path(__file__).parent / "templates"
#: The gate's time verdicts in the page's words (bench.gate.time_check: regressed only when the whole 95%
#: interval of new/old lies above 1 + the tolerance, improved only when wholly below 1 - it).
TIME_WORDS = {"regressed": "slower", "improved": "faster", "ok": "same within noise", "missing": "missing",
              "not timed": "not timed (placed)"}
#: Accuracy verdicts that show a case's pictures.
CHANGED = ("regressed", "improved", "changed")


@dataclass(frozen=True)
class Side:
    """One side of a comparison: what it was given as (a path), its results (a run's document, or a baseline's),
    and its run folder where it has one (renders/, answer.json), None for a baseline."""

    name: str
    results: Results
    folder: Path | None = None

    @property
    def rows(self) -> tuple[CaseRow, ...]:
        return self.results.rows

    @property
    def environment(self) -> Environment:
        return self.results.environment or Environment()

    def answer(self) -> Answer:
        """The side's answer: its answer.json read back where it is the answer of these results, else worked out."""
        if self.folder is None:
            return words.answer_of(self.results)
        return read_answer(self.folder, self.results, words.answer_of)


def case_label(row: CaseRow) -> str:
    """A case's name in the gate's checks and on the page: 'original 1 front-left 640x360'."""
    return f"{row.lod} {row.sampling} {row.view_name or f'view {row.view}'} {row.width}x{row.height}"


def _target_changes(old: TargetAnswer | None, new: TargetAnswer | None) -> list[str]:
    """What changed in one target's answer: reached, the pick, the tie set, the bound."""
    if old is None or new is None:
        return ["only in one run"]
    if old.reached != new.reached:
        return ["now reached" if new.reached else "no longer reached"]
    if not new.reached:
        return [] if old.bounded_by == new.bounded_by else [f"bound by {old.bounded_by} \u2192 {new.bounded_by}"]
    out = []
    if old.configuration.label != new.configuration.label:
        out.append(f"pick {old.configuration.label} \u2192 {new.configuration.label}")
    ties_old, ties_new = ({v.config.label for v in t.ties} for t in (old, new))
    out += [f"tied now: {c}" for c in sorted(ties_new - ties_old)]
    out += [f"no longer tied: {c}" for c in sorted(ties_old - ties_new)]
    if old.status != new.status:
        out.append(f"{old.status} \u2192 {new.status}")
    return out


def answers_side_by_side(old: Answer, new: Answer) -> list[dict]:
    """Per picture size of the new answer, per target: the old and the new target's answer and what changed."""
    out = []
    for size in new.sizes:
        before = old.size(size.width, size.height)
        rows = []
        for t in size.targets:
            o = before.target(t.target) if before is not None else None
            rows.append({"target": t.target, "old": o, "new": t, "changes": _target_changes(o, t)})
        out.append({"size": f"{size.width}x{size.height}", "targets": rows})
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
    by_check = {(_key(c), c["metric"]): c for c in checks if c["kind"] == "time"}
    missing = {_key(c): c for c in checks if c["kind"] == "case"}
    new_rows = {r.key: r for r in new.rows}
    out = []
    for row in old.rows:
        other = new_rows.get(row.key)
        gone = missing.get(row.case) if other is None else None
        out.append({"case": case_label(row), "lod": row.lod, "sampling": row.sampling, "view": row.view,
                    "mode": row.mode, "old_ms": row.timing.frame_ms,
                    "new_ms": other.timing.frame_ms if other else math.nan, "old_cost": row.timing.cost_ratio,
                    "new_cost": other.timing.cost_ratio if other else math.nan,
                    "time": _time_cell(gone or by_check.get((row.case, f"frame_per_calibration [{row.mode}]"))),
                    "cost": _time_cell(gone or by_check.get((row.case, "cost_ratio"))), "missing": other is None})
    return out


def _key(check: dict) -> tuple:
    """The case key (bench.results.schema.CASE) a gate check is about: how the page joins checks to rows."""
    return tuple(check["key"])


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
        if c["kind"] == "accuracy" and c["verdict"] in CHANGED:
            changed.setdefault(_key(c), []).append(c)
    by_case: dict = {}
    for row in new.rows:
        by_case.setdefault(row.case, []).append(row)
    out = []
    for i, (key, found) in enumerate(changed.items()):
        shown = []
        for row in by_case.get(key, []) if i < limit else []:
            name = render_name(row.mode, lod=row.lod, sampling=row.sampling, view=int(row.view),
                               size=(row.width, row.height))
            if new.folder is None:
                continue
            pair = _difference(old.folder / "renders" / name, new.folder / "renders" / name) \
                if old.folder is not None else None
            only = pictures.file_uri(new.folder / "renders" / name)
            shown.append({"mode": row.mode, "pair": pair, "new_only": only})
        out.append({"case": found[0]["case"], "checks": found, "pictures": shown})
    return out


@dataclass(frozen=True)
class Verdicts:
    """What the gate found (bench.gate.compare, as gate.json holds it): every check as a dict, the notes, the
    tolerances it was run with ({"time": 0.1, "ssim": 0.002}) and its summary line ('gate FAIL: 6 missing, 90 ok
    (96 checks)': the page heads with the gate's own verdict and counts)."""

    checks: list
    notes: list
    tolerances: dict
    summary: str = ""


def build_page(old: Side, new: Side, verdicts: Verdicts, out, *, across: str | None = None) -> Path:
    """Write the comparison page to `out` (one self-contained HTML file); returns its path. `across` is the
    machine difference the caller allowed (bench.gate.check_comparable), None for one machine."""
    from .html import templates
    checks = verdicts.checks
    table = case_table(old, new, checks)
    answers = answers_side_by_side(old.answer(), new.answer())
    html = templates().get_template("compare.html.j2").render(
        old=old, new=new, table=table, counts=verdict_counts(table), answers=answers, notes=verdicts.notes,
        accuracy=accuracy_changes(old, new, checks), checks=checks, tolerances=verdicts.tolerances, across=across,
        verdicts=verdicts,
        time_words=TIME_WORDS, model=new.results.model)
    out = Path(out)
    write_atomic(out, html.encode(errors="backslashreplace"))
    return out

