"""Following a suite's tasks: cases done per slice and per worker, read from the slices' results.json as they
change, as one progress bar; a warning when no GPU worker is connected."""
from __future__ import annotations

import time
import warnings
from collections import Counter
from pathlib import Path

from bench.results.document import read_results
from bench.results.schema import KEY

from .merge import machine_folders
from .slices import Slice

#: Seconds between looks at the slices' results (the progress bar) and at the cluster.
POLL_SECONDS = 0.5


class Tracker:
    """Cases done per slice (distinct cases in its machine folders) and per worker in this run, read from the
    slices' results.json as they change (each is rewritten atomically after every case)."""

    def __init__(self, slices: list[Slice], run: str, *, timed: bool = False):
        self.slices, self.run, self.timed = slices, run, timed
        self._seen: dict[Path, tuple[float, set, Counter]] = {}
        self.start = self.done()

    def _rows_in(self, folder: Path) -> tuple[set, Counter]:
        path = folder / "results.json"
        try:
            mtime = path.stat().st_mtime
        except FileNotFoundError:
            return set(), Counter()
        if path in self._seen and self._seen[path][0] == mtime:
            return self._seen[path][1:]
        try:
            rows = read_results(path, KEY).rows
        except (OSError, ValueError):  # a file being replaced, or not yet a results document
            return set(), Counter()
        rows = [r for r in rows if not self.timed or not r.timing.placed]  # timed: counts those timed
        cases = {r.case for r in rows}
        mine = Counter(w for w, _ in {(r.tag("worker"), r.case) for r in rows if r.tag("suite_run") == self.run})
        self._seen[path] = (mtime, cases, mine)
        return cases, mine

    def done(self) -> int:
        return sum(len(set().union(*[self._rows_in(f)[0] for f in machine_folders(s.folder)] or [set()]))
                   for s in self.slices)

    def per_worker(self) -> Counter:
        total = Counter()
        for s in self.slices:
            for folder in machine_folders(s.folder):
                total.update(self._rows_in(folder)[1])
        return total


def follow(client, futures: dict, tracker: Tracker, total: int, label: str = "suite") -> None:
    """Until every task is done: one progress bar of the cases done against those planned, with the cases per
    worker; warns once when no GPU worker is connected for a while (the tasks wait for one)."""
    from ..progress import Progress
    bar = Progress(total, label)
    counted, alone_since, warned = 0, None, False
    while True:
        finished = all(f.done() for f in futures.values())
        now = tracker.done() - tracker.start
        if now > counted:
            per = ", ".join(f"{worker_name(w)} {n}" for w, n in sorted(tracker.per_worker().items()))
            for i in range(now - counted, 0, -1):
                bar.step(per if i == 1 else "")
            counted = now
        if finished:
            return
        alone_since, warned = _watch_workers(client, alone_since, warned)
        time.sleep(POLL_SECONDS)


def _watch_workers(client, alone_since, warned) -> tuple:
    workers = client.scheduler_info(n_workers=-1).get("workers", {})
    if any((w.get("resources") or {}).get("GPU", 0) >= 1 for w in workers.values()):
        return None, False
    alone_since = alone_since or time.monotonic()
    if not warned and time.monotonic() - alone_since > 30:
        warnings.warn("no GPU worker is connected: the suite waits for one (Ctrl-C stops it; --resume goes on "
                      "later)", stacklevel=2)
        warned = True
    return alone_since, warned


def worker_name(worker: str | None) -> str:
    return str(worker).replace("tcp://", "")
