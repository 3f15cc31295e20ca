"""Merging a suite's slices into the run layout: DIR/<model>/ gets results.json, results.csv, regions.csv and
renders/ as `shadebench run` writes them (so report, gate and baseline work on it), from the slices timed on one
machine. Rows are merged only where the machine (host and environment fingerprint) and the scene agree: the
machine that timed most of a model's cases fills DIR/<model>/, each other machine DIR/<model>@<machine>/, and a
time is never averaged across machines."""
from __future__ import annotations

import json
import os
import shutil
from dataclasses import dataclass
from pathlib import Path

from reports.rows import case_rows
from reports.schema import clean, read_json, read_results, row_key

from .. import costmodel
from ..errors import BenchError
from ..store import IDENTITY, ResultsStore, claim
from .tasks import MACHINE

#: What every slice merged into one folder must share (the scene without its file path, the ladder without the
#: seconds it took to build).
AGREE = (*IDENTITY, "schema_version", "environment", "calibration", "regions", "parts", "targets", "ladder")


@dataclass(frozen=True)
class Merged:
    """One folder written: the model, the machine's slug and host, rows and planned rows, and whether it is the
    model's main folder (DIR/<model>/) or another machine's (DIR/<model>@<machine>/)."""

    folder: Path
    model: str
    machine: str
    host: str
    rows: int
    planned: int
    main: bool


def machine_folders(slice_folder: Path) -> list[Path]:
    """The machine folders of one slice that hold results (one per machine that ran it)."""
    if not slice_folder.is_dir():
        return []
    return sorted(p for p in slice_folder.iterdir() if (p / "results.json").is_file())


def merge_model(model_dir: Path, slice_folders: list[Path], planned: list | None = None) -> list[Merged]:
    """Merge the slices of one model, grouped by machine, into DIR/<model>/ (the machine with most rows; ties by
    name) and DIR/<model>@<machine>/; `planned`, the model's planned case keys where known (else the union of
    the slices'). Returns the folders written, main first; none where no slice has results."""
    groups: dict[str, list[tuple[Path, dict]]] = {}
    for folder in slice_folders:
        for sub in machine_folders(folder):
            groups.setdefault(sub.name, []).append((sub, read_results(sub)))
    order = sorted(groups, key=lambda slug: (-sum(len(d["rows"]) for _, d in groups[slug]), slug))
    out = []
    for i, slug in enumerate(order):
        target = model_dir if i == 0 else model_dir.parent / f"{model_dir.name}@{slug}"
        doc = merged_doc(groups[slug], planned)
        _write(target, doc, groups[slug])
        out.append(Merged(target, model_dir.name, slug, doc["suite"]["host"], len(doc["rows"]),
                          len(doc["planned"]), main=i == 0))
    return out


def _comparable(doc: dict, key: str):
    value = doc.get(key)
    if key == "scene":
        value = {k: v for k, v in (value or {}).items() if k != "source"}
    if key == "ladder":
        value = [{k: v for k, v in lv.items() if k != "seconds"} for lv in value or []]
    return json.loads(json.dumps(clean(value), sort_keys=True))


def check_agree(docs: list[tuple[Path, dict]]) -> None:
    """Refuse to merge slices that differ in anything but their cases (one BenchError naming both)."""
    first_folder, first = docs[0]
    for folder, doc in docs[1:]:
        differ = [k for k in AGREE if _comparable(doc, k) != _comparable(first, k)]
        if differ:
            raise BenchError(f"{folder} and {first_folder} differ in {', '.join(differ)}: slices of one model must "
                             "be the same run but for their cases (was the model, scene or suite changed in "
                             "between?); rerun the suite with --force")


def merged_doc(docs: list[tuple[Path, dict]], planned: list | None = None) -> dict:
    """One results document of the slices of one machine: rows concatenated, references and samplings united,
    wall_seconds summed, the cost model fitted again over all rows, the slices' decisions (_decisions), the rest
    from the slices (which agree)."""
    check_agree(docs)
    first = docs[0][1]
    rows = [r for _, d in docs for r in d["rows"]]
    keys = [row_key(r) for r in rows]
    if len(set(keys)) != len(keys):
        raise BenchError(f"{docs[0][0].parent.parent}: a case appears in two slices of one machine; the task "
                         "folders were edited by hand? rerun the suite with --force")
    plan = planned if planned is not None else _union(p for _, d in docs for p in d.get("planned", []))
    done = set(keys)
    finished = [d.get("finished") for _, d in docs]
    complete = all(finished) and all(tuple(p) in done for p in plan)
    machine = read_json(docs[0][0] / MACHINE, "machine", "rerun the suite") if (docs[0][0] / MACHINE).exists() \
        else {"slug": docs[0][0].name, "host": None}
    return {**{k: v for k, v in first.items() if k != "rows"}, "rows": rows, "planned": [list(p) for p in plan],
            "samplings": _union_by((s for _, d in docs for s in d.get("samplings", [])), ("sampling",)),
            "references": _union_by((r for _, d in docs for r in d.get("references", [])),
                                    ("width", "height", "view")),
            "wall_seconds": _summed(d.get("wall_seconds") or {} for _, d in docs),
            "started": min(d.get("started") or "" for _, d in docs) or None,
            "finished": max(finished) if complete else None, "cost_model": costmodel.fit_rows(rows),
            "decisions": _decisions(docs),
            "suite": {"machine": machine.get("slug"), "host": machine.get("host"),
                      "slices": [str(Path(f.parent.name) / f.name) for f, _ in docs]}}


def _decisions(docs) -> dict:
    """The slices' racing records, and the most looks any slice took at the answer: the merged answer decides at
    that look's level (reports.decisions.look_alpha), the strictest of any slice's. Each slice raced only its own
    comparisons; one across slices (another sampling or size) rests on the rounds its slices gave it."""
    slices = [d.get("decisions") or {} for _, d in docs]
    return {"looks": max((s.get("looks") or 0 for s in slices), default=0), "slices": slices}


def _union(items) -> list:
    return [list(k) for k in dict.fromkeys(tuple(i) for i in items)]


def _union_by(items, fields) -> list:
    out = {}
    for item in items:
        out.setdefault(tuple(item.get(f) for f in fields), item)
    return list(out.values())


def _summed(parts) -> dict:
    out: dict = {}
    for part in parts:
        for key, value in part.items():
            if isinstance(value, (int, float)) and not isinstance(value, bool):
                out[key] = out.get(key, 0.0) + value
    return out


def _write(target: Path, doc: dict, docs: list[tuple[Path, dict]]) -> None:
    """results.json, results.csv, regions.csv (bench.store's writer) and renders/ of the merged document; the
    folder is locked while written, and its results replaced (they are derived from the slices)."""
    lock = claim(target, resume=True)  # resume: a folder holding results is ours to rewrite, not refused
    (target / "results.json").unlink(missing_ok=True)
    store = ResultsStore(target, {k: v for k, v in doc.items() if k not in ("rows", "finished")}, lock=lock)
    try:
        store.doc.update({k: v for k, v in doc.items() if k != "rows"})
        store.add(case_rows(doc, path=target / "results.json"))  # the store holds typed rows; add() saves
        for folder, _ in docs:
            _link_renders(folder / "renders", target / "renders")
    finally:
        store.close()


def _link_renders(source: Path, target: Path) -> None:
    """Every picture of a slice in the merged renders/ (hard links where the file system allows, else copies)."""
    if not source.is_dir():
        return
    target.mkdir(parents=True, exist_ok=True)
    for picture in source.iterdir():
        if picture.is_file():
            dest = target / picture.name
            dest.unlink(missing_ok=True)
            try:
                os.link(picture, dest)
            except OSError:
                shutil.copy2(picture, dest)
