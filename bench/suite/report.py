"""What a suite run did (Executed, Outcome), the table per worker, DIR/suite.json and the reports."""
from __future__ import annotations

import json
import warnings
from collections import Counter
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

from bench.results.schema import clean

from .file import Suite
from .merge import Merged
from .progress import worker_name
from .slices import Slice
from .tasks import read_attempts

SUITE_KIND = "shadebench-suite"


@dataclass
class Executed:
    """What the cluster did in this run: ladder results per model, slice results, failures, cases per worker."""

    ladders: dict = field(default_factory=dict)
    results: list = field(default_factory=list)
    failures: list = field(default_factory=list)
    cases: Counter = field(default_factory=Counter)
    cluster: str = "none (nothing to run)"


def worker_table(todo: list[Slice], run: str, executed: Executed) -> tuple[list[dict], list[dict]]:
    """Per worker in this run: cases timed, slices finished, attempts started, attempts interrupted (no end: the
    worker died or was lost), attempts failed; and the slices started more than once (reruns)."""
    per: dict[str, Counter] = {}
    hosts, reruns = {}, []
    for s in todo:
        records = [a for a in read_attempts(s.folder) if a.get("run") == run]
        starts = [a for a in records if a["event"] == "start"]
        # a slice runs as two tasks, its accuracy pass and its timing: a rerun is a second start of one of them
        phases = [a.get("phase", "all") for a in starts]
        ended = {a["attempt"]: a["event"] for a in records if a["event"] in ("end", "error")}
        for a in starts:
            count = per.setdefault(a["worker"], Counter())
            hosts[a["worker"]] = a.get("host")
            count["attempts"] += 1
            outcome = ended.get(a["attempt"])
            count["slices" if outcome == "end" else "failed" if outcome == "error" else "interrupted"] += 1
        if len(phases) > len(set(phases)):
            reruns.append({"slice": s.name, "workers": [a["worker"] for a in starts]})
    for worker in executed.cases:
        per.setdefault(worker, Counter())
    rows = [{"worker": w, "host": hosts.get(w, ""), "cases": executed.cases.get(w, 0), "slices": c["slices"],
             "attempts": c["attempts"], "interrupted": c["interrupted"], "failed": c["failed"]}
            for w, c in sorted(per.items())]
    return rows, reruns


def table_text(rows: list[dict], reruns: list[dict], failures: list[dict]) -> str:
    """The final table: cases per worker, then the reruns and failures, one line each."""
    import pandas as pd
    if rows:
        frame = pd.DataFrame(rows)
        total = {"worker": "all", "host": "", **{c: int(frame[c].sum()) for c in frame.columns[2:]}}
        lines = [pd.DataFrame(rows + [total]).to_string(index=False)]
    else:
        lines = ["no task ran"]
    lines.append(f"reruns: {len(reruns)}" + "".join(f"\n  {r['slice']}: " + " -> ".join(map(worker_name, r["workers"]))
                                                   for r in reruns))
    lines.append(f"failures: {len(failures)}" + "".join(f"\n  {f['task']}: {f['error']}" for f in failures))
    return "\n".join(lines)


@dataclass
class Outcome:
    """What a suite run did: the folders merged, the table per worker, reruns, failures (with their errors)."""

    out: Path
    run: str
    merged: list
    workers: list
    reruns: list
    failures: list
    errors: list
    cluster: str
    cases: int
    wall_seconds: float = 0.0
    ladders: dict = field(default_factory=dict)


def show_warnings(executed: Executed) -> None:
    """Each warning a task raised, once (every slice of a model raises the same ones)."""
    seen = dict.fromkeys(f"{r['model']}: {w}" for r in [*executed.ladders.values(), *executed.results]
                         if "model" in r for w in r.get("warnings", []))
    for message in seen:
        warnings.warn(message, stacklevel=2)


def suite_record(outcome: Outcome) -> dict:
    """What suite.json keeps of a finished run: cluster, wall time, the table per worker, reruns, failures and
    the ladder tasks."""
    return {"finished": datetime.now(timezone.utc).isoformat(timespec="seconds"), "cluster": outcome.cluster,
            "wall_seconds": outcome.wall_seconds, "workers": outcome.workers, "reruns": outcome.reruns,
            "failures": outcome.failures, "ladders": {m: {k: ladder[k] for k in ("worker", "seconds", "levels")}
                                                      for m, ladder in outcome.ladders.items()}}


def write_index(out: Path, suite: Suite, record: dict, merged: list[Merged] | None = None) -> None:
    """DIR/suite.json: the suite's identity (what --resume checks), its model folders (the merged ones, else
    those already listed), and a record of each run, this one's replaced; reports.suite reads it."""
    from bench.results.files import write_atomic
    from reports.suite import SUITE_INDEX, read_suite_index
    previous = read_suite_index(out) if (out / SUITE_INDEX).exists() else {}
    listed = {m["name"]: m.get("folders", []) for m in previous.get("models", [])}
    doc = {"kind": SUITE_KIND, "name": suite.name, "file": str(suite.path), "identity": suite.identity(),
           "skipped": list(suite.skipped),
           "models": [{"name": m.name, "source": m.source, "scene": str(m.scene_path or "") or None,
                       "folders": listed.get(m.name, []) if merged is None else
                       [{"folder": r.folder.name, "machine": r.machine, "host": r.host, "rows": r.rows,
                         "planned": r.planned, "main": r.main} for r in merged if r.model == m.name]}
                      for m in suite.models],
           "runs": [*(r for r in previous.get("runs", []) if r.get("id") != record["id"]), record]}
    write_atomic(out / SUITE_INDEX, (json.dumps(clean(doc), indent=1) + "\n").encode())


def write_reports(outcome: Outcome) -> None:
    """Each merged folder's answer.json, report.html and summary.md, then the suite's report and summary."""
    from reports.html import build_report
    from reports.suite import build_suite_report
    for merged in outcome.merged:
        build_report(merged.folder)
    build_suite_report(outcome.out)
