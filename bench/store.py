"""The results store: a run's document, owned and written here alone. DIR/results.json, results.csv and regions.csv
are rewritten atomically as each case finishes; the sweep adds to the document through named methods (rows,
references, decisions, cost model, ablation, wall seconds, finished), one writer per part."""
from __future__ import annotations

import json
from dataclasses import replace
from datetime import datetime, timezone
from pathlib import Path

from bench.errors import BenchError
from bench.results.files import write_atomic
from bench.results.document import (CostModel, Decisions, LadderLevel, PlanRecord, PredictionRecord, ReferenceEntry,
                                    Results, SearchRecord, WallSeconds, read_results)
from bench.results.rows import CaseRow
from bench.results.schema import COLUMNS, KEY, REGION_COLUMNS, REGION_METRICS, SCHEMA_VERSION, clean, row_key

from . import folder as claims

__all__ = ["COLUMNS", "SCHEMA_VERSION", "ResultsStore", "read_results", "row_key", "write_results"]

#: What defines a run's cases: --resume refuses a folder where any of these differs (renderer: environment's).
IDENTITY = ("model", "model_hash", "method", "scene", "timing_plan", "reference", "test_switches", "frame")
#: What a run's folder holds of the commands' outputs; --force moves these aside (one list: bench.folder's).
OUTPUTS = claims.RUN_OUTPUTS


def identity(results: Results) -> dict:
    """The fields of IDENTITY as JSON holds them (the scene without its file path), and the renderer."""
    out = {}
    for name in IDENTITY:
        value = getattr(results, name) if results.has(name) else None
        out[name] = value.identity() if name == "scene" and value is not None else \
            value.as_json() if hasattr(value, "as_json") else value
    out["renderer"] = results.renderer
    return json.loads(json.dumps(clean(out)))


class ResultsStore:
    """Holds one run's document (`results`: its header, what the run adds to it, its typed case rows) and writes
    it: every save rewrites results.json, results.csv and regions.csv through a temporary file, so an interrupted
    run leaves complete files holding every case that finished.

    The folder is locked while the store lives (a second run into it refuses). A folder that already holds a
    run is refused unless `resume` (which keeps its rows, references and ablation, and refuses where the run's
    identity differs) or `force` (which moves the old outputs into DIR/replaced-TIME/)."""

    def __init__(self, folder: Path, header: Results, *, resume: bool = False, force: bool = False, lock=None):
        self.folder = Path(folder)
        self._lock = lock or claim(self.folder, resume=resume, force=force)
        self._results = replace(header, rows=(), path=str(self.folder / "results.json"))
        self._set(schema_version=SCHEMA_VERSION, finished=None)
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

    def _resume(self, header: Results) -> None:
        previous = read_results(self.folder)
        self._lock.check_same(identity(previous), identity(header))
        kept = {"started": previous.started or header.started, "rows": previous.rows}
        for name in ("ablation", "references", "searches"):
            if previous.has(name):
                kept[name] = getattr(previous, name)
        # the levels a crossover search added, and their planned cases (bench.sweep.search)
        grid = {lv.lod for lv in header.ladder}
        searched = tuple(lv for lv in previous.ladder if lv.lod not in grid)
        planned = {tuple(k) for k in header.planned}
        lods = {lv.lod for lv in searched}
        dropped = next((k for k in previous.planned if tuple(k) not in planned and k[KEY.index("lod")] not in lods),
                       None)
        if dropped is not None:  # its rows would stay, outside the plan: a document no command reads as one run
            case = dict(zip(KEY, dropped))
            raise BenchError(f"{self.folder}: --resume of a different run: the folder's run plans "
                             f"{case['width']}x{case['height']}, sampling {case['sampling']}, level {case['lod']}, "
                             "which this command does not; give its --sizes, --samples and --levels (more may be "
                             "added), use another --out, or --force to replace it")
        kept["ladder"] = (*header.ladder, *searched)
        kept["planned"] = (*header.planned, *(k for k in previous.planned if k not in planned and
                                              k[KEY.index("lod")] in lods))
        self._set(**kept)

    def close(self) -> None:
        """Release the folder's lock (also released when the process ends)."""
        if self._lock is not None:
            self._lock.close()
            self._lock = None

    # What is there ---------------------------------------------------------------------------------------------
    @property
    def results(self) -> Results:
        """The document as it stands (frozen: a later write makes a new one)."""
        return self._results

    @property
    def rows(self) -> tuple[CaseRow, ...]:
        return self._results.rows

    @property
    def done(self) -> set[tuple]:
        """The keys (bench.results.schema.KEY) of the rows the store holds."""
        return self._results.done

    @property
    def wall(self) -> WallSeconds:
        """Where the run's wall time went so far."""
        return self._results.wall_seconds or WallSeconds()

    # The writers, one a part -----------------------------------------------------------------------------------
    def add(self, rows: list[CaseRow]) -> None:
        """Finished case rows, saved at once."""
        self._set(rows=(*self._results.rows, *rows))
        self.save()

    def update_rows(self, rows) -> None:
        """The rows replaced by these (the race's pooled rows: the same keys, more rounds), saved at once."""
        self._set(rows=tuple(rows))
        self.save()

    def set_references(self, size: tuple[int, int], entries: list[ReferenceEntry]) -> None:
        """The references of one picture size (those of other sizes are kept)."""
        kept = tuple(e for e in self._results.references if (e.width, e.height) != tuple(size))
        self._set(references=(*kept, *entries))

    def add_level(self, level: dict, planned: list) -> None:
        """A level the run adds to its ladder (a crossover search's: LadderLevel fields, as Level.info() gives
        them) and its planned case rows."""
        known = {tuple(k) for k in self._results.planned}
        ladder = self._results.ladder
        if all(lv.lod != level["lod"] for lv in ladder):
            ladder = (*ladder, LadderLevel.read(clean(level)))
        self._set(ladder=ladder, planned=(*self._results.planned, *(tuple(k) for k in planned if tuple(k) not in known)))

    def add_search(self, record: SearchRecord) -> None:
        """A finished crossover search's record, saved at once (a run cut right after it keeps it: a resumed run
        does not search again what is recorded, bench.sweep.search)."""
        self._set(searches=(*self._results.searches, record))
        self.save()

    def set_prediction(self, record: PredictionRecord) -> None:
        """What bench.predict predicted before the search (the seed question's crossover per size and sampling)."""
        self._set(prediction=record)

    def set_plan(self, record: PlanRecord) -> None:
        """What the run chose to time and why (bench.analysis.dependence), and the level rule's check."""
        self._set(plan=record)

    def set_decisions(self, decisions: Decisions) -> None:
        self._set(decisions=decisions)

    def set_cost_model(self, model: CostModel) -> None:
        self._set(cost_model=model)

    def set_ablation(self, rows: tuple) -> None:
        self._set(ablation=tuple(rows))

    def spend(self, what: str, seconds: float) -> None:
        """Add `seconds` to the run's wall_seconds[what] (in memory; the next save writes it)."""
        wall = self.wall
        self._set(wall_seconds=wall.updated(**{what: getattr(wall, what) + seconds}))

    def set_spent(self, what: str, seconds: float) -> None:
        """Set the run's wall_seconds[what] (the total, at the end)."""
        self._set(wall_seconds=self.wall.updated(**{what: seconds}))

    def finish(self, at: str | None = None) -> None:
        """Mark the run finished `at` (an ISO time; default now), and save."""
        self._set(finished=at or datetime.now(timezone.utc).isoformat(timespec="seconds"))
        self.save()

    def _set(self, **parts) -> None:
        self._results = self._results.updated(**parts)

    def save(self) -> None:
        write_results(self.folder, self._results)


def write_results(folder: Path, results: Results) -> None:
    """DIR/results.json, results.csv and regions.csv of `results`, each through a temporary file."""
    import pandas as pd
    folder = Path(folder)
    write_atomic(folder / "results.json", json.dumps(clean(results.as_json()), indent=1).encode())
    table = pd.DataFrame([r.as_columns() for r in results.rows], columns=list(COLUMNS))
    write_atomic(folder / "results.csv", table.to_csv(index=False).encode())
    regions = pd.DataFrame(_region_rows(results.rows), columns=list(REGION_COLUMNS))
    write_atomic(folder / "regions.csv", regions.to_csv(index=False).encode())


def _region_rows(rows) -> list[dict]:
    """regions.csv: one row per (case row, region), REGION_COLUMNS."""
    return [{**dict(zip(KEY, r.key)), "region": name, **{m: getattr(metrics, m) for m in REGION_METRICS}}
            for r in rows for name, metrics in r.regions]


def claim(folder: Path, *, resume: bool = False, force: bool = False) -> claims.Claim:
    """Lock DIR for this run (before any long work), refusing a folder another run holds, or one that holds a
    finished or interrupted run unless `resume` or `force` (bench.folder); returns the lock for ResultsStore."""
    return claims.claim(folder, "results.json", "run", resume=resume, force=force)
