"""The results store: DIR/results.json and DIR/results.csv rewritten atomically as each case finishes."""
from __future__ import annotations

import json
from pathlib import Path

from reports.files import write_atomic
from reports.rows import CaseRow, case_rows
from reports.schema import (COLUMNS, KEY, REGION_COLUMNS, REGION_METRICS, SCHEMA_VERSION, clean, read_json,
                            read_results, row_key)

from . import folder as claims

__all__ = ["COLUMNS", "SCHEMA_VERSION", "ResultsStore", "read_json", "read_results", "row_key"]

#: What defines a run's cases: --resume refuses a folder where any of these differs (renderer: environment's).
IDENTITY = ("model", "model_hash", "method", "scene", "timing_plan", "reference", "test_switches", "frame")
#: What a run writes into its folder; --force moves these aside.
OUTPUTS = ("results.json", "results.csv", "regions.csv", "answer.json", "report.html", "summary.md", "gate.json", "gate.md",
           "renders")


def _identity(doc: dict) -> dict:
    """The fields of IDENTITY as they read back from JSON (tuples as lists), the scene without its file path."""
    scene = {k: v for k, v in (doc.get("scene") or {}).items() if k != "source"}
    env = doc.get("environment") if isinstance(doc.get("environment"), dict) else {}
    identity = {**{k: doc.get(k) for k in IDENTITY}, "scene": scene, "renderer": env.get("gl_renderer")}
    return json.loads(json.dumps(clean(identity)))


class ResultsStore:
    """Holds one run's document: `doc` its header and what the run adds to it (references, decisions, the cost
    model...), `rows` its typed case rows (reports.rows.CaseRow). Every save rewrites results.json, results.csv
    and regions.csv through a temporary file, so an interrupted run leaves complete files holding every case
    that finished.

    The folder is locked while the store lives (a second run into it refuses). A folder that already holds a
    run is refused unless `resume` (which keeps its rows, and refuses where the run's identity differs) or
    `force` (which moves the old outputs into DIR/replaced-TIME/)."""

    def __init__(self, folder: Path, header: dict, *, resume: bool = False, force: bool = False, lock=None):
        self.folder = Path(folder)
        self._lock = lock or claim(self.folder, resume=resume, force=force)
        self.doc = {"schema_version": SCHEMA_VERSION, **header, "finished": None}
        self.rows: list[CaseRow] = []
        try:
            if (self.folder / "results.json").exists():
                if resume:
                    self._resume(header)
                else:  # claim() refused it unless force
                    self._lock.move_aside(OUTPUTS)
            (self.folder / "renders").mkdir(exist_ok=True)
        except BaseException:
            self.close()
            raise

    def _resume(self, header: dict) -> None:
        previous = read_results(self.folder)
        self._lock.check_same(_identity(previous), _identity(header))
        self.rows = case_rows(previous, path=self.folder / "results.json")
        self.doc["started"] = previous.get("started", header.get("started"))
        for key in ("ablation", "references"):
            if key in previous:
                self.doc[key] = previous[key]

    def close(self) -> None:
        """Release the folder's lock (also released when the process ends)."""
        if self._lock is not None:
            self._lock.close()
            self._lock = None

    @property
    def done(self) -> set[tuple]:
        """The keys (reports.schema.KEY) of the rows the store holds."""
        return {r.key for r in self.rows}

    def add(self, rows: list[CaseRow]) -> None:
        self.rows.extend(rows)
        self.save()

    def document(self) -> dict:
        """The run's document as results.json holds it: the header, then the rows as records, then the rest."""
        return {**self.doc, "rows": [r.as_record() for r in self.rows]}

    def save(self) -> None:
        write_atomic(self.folder / "results.json", json.dumps(clean(self.document()), indent=1).encode())
        import pandas as pd
        table = pd.DataFrame([r.as_columns() for r in self.rows], columns=list(COLUMNS))
        write_atomic(self.folder / "results.csv", table.to_csv(index=False).encode())
        regions = pd.DataFrame(_region_rows(self.rows), columns=list(REGION_COLUMNS))
        write_atomic(self.folder / "regions.csv", regions.to_csv(index=False).encode())


def _region_rows(rows: list[CaseRow]) -> list[dict]:
    """regions.csv: one row per (case row, region), REGION_COLUMNS."""
    return [{**dict(zip(KEY, r.key)), "region": name, **{m: getattr(metrics, m) for m in REGION_METRICS}}
            for r in rows for name, metrics in r.regions]


def claim(folder: Path, *, resume: bool = False, force: bool = False) -> claims.Claim:
    """Lock DIR for this run (before any long work), refusing a folder another run holds, or one that holds a
    finished or interrupted run unless `resume` or `force` (bench.folder); returns the lock for ResultsStore."""
    return claims.claim(folder, "results.json", "run", resume=resume, force=force)
