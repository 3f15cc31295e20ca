"""The results store: DIR/results.json and DIR/results.csv rewritten atomically as each case finishes."""
from __future__ import annotations

import json
from pathlib import Path

from reports.files import write_atomic
from reports.schema import (COLUMNS, REGION_COLUMNS, SCHEMA_VERSION, clean, read_json, read_results, region_rows,
                            row_key)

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
    """Holds one run's document; every save rewrites both files through a temporary file, so an interrupted
    run leaves complete files holding every case that finished.

    The folder is locked while the store lives (a second run into it refuses). A folder that already holds a
    run is refused unless `resume` (which keeps its rows, and refuses where the run's identity differs) or
    `force` (which moves the old outputs into DIR/replaced-TIME/)."""

    def __init__(self, folder: Path, header: dict, *, resume: bool = False, force: bool = False, lock=None):
        self.folder = Path(folder)
        self._lock = lock or claim(self.folder, resume=resume, force=force)
        self.doc = {"schema_version": SCHEMA_VERSION, **header, "rows": [], "finished": None}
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
        self.doc["rows"] = previous["rows"]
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
        return {row_key(r) for r in self.doc["rows"]}

    def add(self, rows: list[dict]) -> None:
        self.doc["rows"].extend(rows)
        self.save()

    def save(self) -> None:
        write_atomic(self.folder / "results.json", json.dumps(clean(self.doc), indent=1).encode())
        import pandas as pd
        table = pd.DataFrame([{c: r.get(c) for c in COLUMNS} for r in self.doc["rows"]], columns=list(COLUMNS))
        write_atomic(self.folder / "results.csv", table.to_csv(index=False).encode())
        regions = pd.DataFrame(region_rows(self.doc["rows"]), columns=list(REGION_COLUMNS))
        write_atomic(self.folder / "regions.csv", regions.to_csv(index=False).encode())


def claim(folder: Path, *, resume: bool = False, force: bool = False) -> claims.Claim:
    """Lock DIR for this run (before any long work), refusing a folder another run holds, or one that holds a
    finished or interrupted run unless `resume` or `force` (bench.folder); returns the lock for ResultsStore."""
    return claims.claim(folder, "results.json", "run", resume=resume, force=force)
