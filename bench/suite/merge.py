"""Merging a suite's slices into the run layout: DIR/<model>/ gets results.json, results.csv, regions.csv and
renders/ as `shadebench run` writes them (so report, gate and baseline work on it), from the slices timed on one
machine. Rows are merged only where the machine (host and environment fingerprint) and the scene agree: the
machine that timed most of a model's cases fills DIR/<model>/, each other machine DIR/<model>@<machine>/, and a
time is never averaged across machines."""
from __future__ import annotations

import json
import os
import shutil
from dataclasses import dataclass, replace
from pathlib import Path

from bench.results.document import Decisions, PlanRecord, Results, SuiteInfo, WallSeconds, plain, read_results
from bench.results.schema import clean, read_json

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
    groups: dict[str, list[tuple[Path, Results]]] = {}
    for folder in slice_folders:
        for sub in machine_folders(folder):
            groups.setdefault(sub.name, []).append((sub, read_results(sub)))
    order = sorted(groups, key=lambda slug: (-sum(len(r.rows) for _, r in groups[slug]), slug))
    out = []
    for i, slug in enumerate(order):
        target = model_dir if i == 0 else model_dir.parent / f"{model_dir.name}@{slug}"
        merged = merged_results(groups[slug], planned)
        _write(target, merged, groups[slug])
        out.append(Merged(target, model_dir.name, slug, merged.suite.host, len(merged.rows), len(merged.planned),
                          main=i == 0))
    return out


def _comparable(results: Results, key: str):
    """A part of the document as slices compare it (the scene without its file path, the ladder without the
    seconds each level took), in JSON's terms."""
    value = getattr(results, key) if results.has(key) else None
    if key == "scene":
        value = value.identity() if value is not None else {}
    elif key == "ladder":  # by label: a slice's crossover search adds levels of its own (compared where shared)
        value = {lv.lod: {k: v for k, v in lv.as_json().items() if k != "seconds"} for lv in value}
    elif key == "regions":
        value = {r.name: r.as_json() for r in value}
    return json.loads(json.dumps(clean(plain(value)), sort_keys=True))


def _agree(a, b, key: str) -> bool:
    """Whether two slices agree on a part; their ladders on the levels both have."""
    if key == "ladder":
        return all(a[lod] == b[lod] for lod in set(a) & set(b))
    return a == b


def check_agree(slices: list[tuple[Path, Results]]) -> None:
    """Refuse to merge slices that differ in anything but their cases (one BenchError naming both)."""
    first_folder, first = slices[0]
    for folder, results in slices[1:]:
        differ = [k for k in AGREE if not _agree(_comparable(results, k), _comparable(first, k), k)]
        if differ:
            raise BenchError(f"{folder} and {first_folder} differ in {', '.join(differ)}: slices of one model must "
                             "be the same run but for their cases (was the model, scene or suite changed in "
                             "between?); rerun the suite with --force")


def merged_results(slices: list[tuple[Path, Results]], planned: list | None = None) -> Results:
    """One results document of the slices of one machine: rows concatenated, references and samplings united,
    wall_seconds summed, the cost model fitted again over all rows, the slices' decisions (_decisions), the rest
    from the slices (which agree)."""
    check_agree(slices)
    first = slices[0][1]
    rows = tuple(r for _, s in slices for r in s.rows)
    keys = [r.key for r in rows]
    if len(set(keys)) != len(keys):
        raise BenchError(f"{slices[0][0].parent.parent}: a case appears in two slices of one machine; the task "
                         "folders were edited by hand? rerun the suite with --force")
    plan = tuple(tuple(p) for p in planned) if planned is not None else \
        tuple(dict.fromkeys(p for _, s in slices for p in s.planned))
    done = set(keys)
    finished = [s.finished for _, s in slices]
    complete = all(finished) and all(p in done for p in plan)
    folder = slices[0][0]
    machine = read_json(folder / MACHINE, "machine", "rerun the suite") if (folder / MACHINE).exists() \
        else {"slug": folder.name, "host": None}
    wall = [s.wall_seconds for _, s in slices if s.wall_seconds is not None]
    return first.updated(
        rows=rows, planned=plan,
        samplings=_first_by((s for _, r in slices for s in r.samplings), lambda s: s.sampling),
        ladder=tuple(sorted(_first_by((lv for _, r in slices for lv in r.ladder), lambda lv: lv.lod),
                            key=lambda lv: (lv.triangles or 0))),
        searches=tuple(s for _, r in slices for s in r.searches), plan=_plan(slices),
        references=_first_by((e for _, r in slices for e in r.references), lambda e: (e.width, e.height, e.view)),
        wall_seconds=WallSeconds(**{f: sum(getattr(w, f) for w in wall) for f in WallSeconds.names()}),
        started=min(s.started or "" for _, s in slices) or None, finished=max(finished) if complete else None,
        cost_model=costmodel.fit_rows(rows), decisions=_decisions(slices),
        suite=SuiteInfo(machine=machine.get("slug"), host=machine.get("host"),
                        slices=tuple(str(Path(f.parent.name) / f.name) for f, _ in slices)))


def _plan(slices) -> PlanRecord | None:
    """The slices' records of what they timed and why, and their chains' level rule, as one (None: none has one,
    an unfinished suite)."""
    plans = [r.plan for _, r in slices if r.plan is not None]
    if not plans:
        return None
    return PlanRecord(time_all=all(p.time_all for p in plans), timed=tuple(t for p in plans for t in p.timed),
                      chains=tuple(c for p in plans for c in p.chains))


def _first_by(items, key) -> tuple:
    """The items without repeats of their key, each the first of its key, in order."""
    out: dict = {}
    for item in items:
        out.setdefault(key(item), item)
    return tuple(out.values())


def _decisions(slices) -> Decisions:
    """The slices' racing records, and the most looks any slice took at the answer: the merged answer decides at
    that look's level (bench.analysis.decisions.look_alpha), the strictest of any slice's. Each slice raced only its own
    comparisons; one across slices (another sampling or size) rests on the rounds its slices gave it."""
    records = tuple(s.decisions or Decisions() for _, s in slices)
    return Decisions(looks=max((d.looks for d in records), default=0), slices=records)


def _write(target: Path, merged: Results, slices: list[tuple[Path, Results]]) -> None:
    """results.json, results.csv, regions.csv (bench.store's writer) and renders/ of the merged document; the
    folder is locked while written, and its results replaced (they are derived from the slices)."""
    lock = claim(target, resume=True)  # resume: a folder holding results is ours to rewrite, not refused
    (target / "results.json").unlink(missing_ok=True)
    store = ResultsStore(target, replace(merged, rows=()), lock=lock)
    try:
        store.add(merged.rows)
        if merged.finished:  # the store starts every document unfinished; a complete suite's is not
            store.finish(merged.finished)
        for folder, _ in slices:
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
