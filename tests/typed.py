"""Results documents that tests build by hand, typed as a reader gets them (bench.results.document.Results), with their
rows checked for the case key only (a test's made-up rows need not hold every field a run writes)."""
from __future__ import annotations

from bench.results.document import Results
from bench.results.rows import case_rows


def typed(doc: dict, path: str = "test") -> Results:
    """The Results of a hand-built document (its rows typed by bench.results.rows.case_rows)."""
    return Results.read({k: v for k, v in doc.items() if k != "rows"}, path=path, rows=tuple(case_rows(doc)))


def read_raw(folder, required=None) -> dict:
    """DIR/results.json as the file holds it (a dict, null where NaN), after the one reader checked it
    (bench.results.document.read_results refuses a malformed file in one line)."""
    import json
    from pathlib import Path

    from bench.results.document import read_results
    from bench.results.schema import REPORT_FIELDS
    read_results(folder, REPORT_FIELDS if required is None else required)
    path = Path(folder)
    return json.loads((path / "results.json" if path.is_dir() else path).read_text())
