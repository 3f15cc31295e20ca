"""The suite's folder: claimed as a run's is (bench.folder), with the suite's index (DIR/suite.json) as what says
it holds a suite, the suite's identity as what --resume checks, and its outputs as what --force moves aside."""
from __future__ import annotations

import contextlib
import json
from pathlib import Path

from bench.results.schema import clean

from ..folder import LOCK, Claim, claim
from .file import Suite


def prepare(out: Path, suite: Suite, *, resume: bool, force: bool) -> Claim:
    """Lock DIR (a second suite into it refuses) and refuse a DIR that holds a suite unless `resume` (the same
    suite: refused where its cases differ) or `force` (its outputs move to DIR/replaced-TIME/). Returns the lock."""
    from reports.suite import SUITE_INDEX, read_suite_index
    lock = claim(out, SUITE_INDEX, "suite", resume=resume, force=force)
    try:
        if lock.holds:
            previous = read_suite_index(out)
            if resume:
                lock.check_same(previous.get("identity") or {}, json.loads(json.dumps(clean(suite.identity()))))
            else:
                lock.move_aside(_outputs(previous))
    except BaseException:
        lock.close()
        raise
    return lock


def _outputs(previous: dict) -> set:
    """The previous suite's outputs: its index, report, summary and model folders (with their @MACHINE ones)."""
    from reports.suite import SUITE_INDEX
    return {SUITE_INDEX, "report.html", "summary.md"} | {m["name"] for m in previous.get("models", [])}


def remove_if_unused(out: Path) -> None:
    """Remove a folder this run made and left holding nothing but its lock (the cluster never answered)."""
    from reports.suite import SUITE_INDEX
    with contextlib.suppress(OSError):
        if not (out / SUITE_INDEX).exists() and {p.name for p in out.iterdir()} <= {LOCK}:
            (out / LOCK).unlink(missing_ok=True)
            out.rmdir()
