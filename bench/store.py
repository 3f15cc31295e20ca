"""The results store: DIR/results.json and DIR/results.csv rewritten atomically as each case finishes."""
from __future__ import annotations

import json
from pathlib import Path

from meshes.cache import write_atomic
from reports.schema import COLUMNS, SCHEMA_VERSION, clean, row_key

from .errors import BenchError

__all__ = ["COLUMNS", "SCHEMA_VERSION", "ResultsStore", "read_json", "read_results", "row_key"]

class ResultsStore:
    """Holds one run's document; every save rewrites both files through a temporary file, so an interrupted
    run leaves complete files holding every case that finished."""

    def __init__(self, folder: Path, header: dict, *, resume: bool = False):
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        (self.folder / "renders").mkdir(exist_ok=True)
        self.doc = {"schema_version": SCHEMA_VERSION, **header, "rows": [], "finished": None}
        if resume and (self.folder / "results.json").exists():
            previous = read_results(self.folder)
            if previous.get("model") != header.get("model"):
                raise BenchError(f"{self.folder}: --resume of a run of {previous.get('model')!r}, not "
                                 f"{header.get('model')!r}; use another --out")
            self.doc["rows"] = previous["rows"]
            self.doc["started"] = previous.get("started", header.get("started"))
            for key in ("ablation", "calibration", "references"):
                if key in previous:
                    self.doc[key] = previous[key]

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


def read_json(path: Path, what: str, fix: str):
    """A JSON file's content, or one BenchError naming the file: missing (with `fix`) or unreadable."""
    try:
        return json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise BenchError(f"{path}: no {what} file; {fix}") from None
    except (OSError, ValueError) as e:
        raise BenchError(f"{path}: not a readable {what} file ({e}); {fix}") from None


def read_results(folder) -> dict:
    """DIR/results.json, checked: a clear error for a missing or malformed file or an unknown schema."""
    path = Path(folder)
    path = path / "results.json" if path.is_dir() else path
    doc = read_json(path, "results", f"run `shadebench run --out {path.parent}` first")
    if not isinstance(doc, dict) or "rows" not in doc:
        raise BenchError(f"{path}: not a shadebench results file (no 'rows')")
    if doc.get("schema_version") != SCHEMA_VERSION:
        raise BenchError(f"{path}: schema version {doc.get('schema_version')!r}, this shadebench reads "
                         f"{SCHEMA_VERSION}; rerun with this version")
    return doc
