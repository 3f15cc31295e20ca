"""`shadebench suite SUITE.toml --out DIR`: many models (and their scenes) at every size, sampling and level of a
suite file (bench.suite_file), their cases run as tasks on Dask distributed.

Embedded by default: a LocalCluster whose scheduler runs in this process, with one worker process per GPU (one
here; --workers N), so a suite needs no set-up. `--scheduler tcp://HOST:PORT` sends the same tasks to an existing
cluster, whose GPU workers were started with `dask worker tcp://HOST:PORT --resources GPU=1 --nthreads 1`, and
which share DIR's disk.

The tasks (bench.suite_tasks): one per model builds its LOD ladder into the cache the workers share; then one per
slice (model, size, sampling), submitted with resources={"GPU": 1} so that a worker times one slice at a time,
runs bench.sweep.run_sweep with the worker's one GL context (made once per worker process) into
DIR/<model>/tasks/<W>x<H>-<sampling>/<machine>/. A worker that dies mid-slice loses the case it was timing:
the scheduler reruns the task, which resumes from the rows written. The client then merges each model's slices
of one machine into DIR/<model>/ as `run` writes it (bench.suite_merge; other machines' rows go to
DIR/<model>@<machine>/), writes each one's answer and report, and the suite's DIR/report.html and
DIR/summary.md (reports.suite). `--resume` submits only the slices that are not complete.
"""
from __future__ import annotations

import argparse
import contextlib
import json
import logging
import os
import sys
import time
import uuid
import warnings
from collections import Counter
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

from reports.schema import case_key, clean, read_results, row_key

from .errors import BenchError, is_user_error, one_line
from .suite_file import Suite, SuiteModel, load_suite
from .suite_merge import Merged, machine_folders, merge_model
from .suite_tasks import build_ladder, read_attempts, run_slice

#: Seconds between looks at the slices' results (the progress bar) and at the cluster.
POLL_SECONDS = 0.5
#: Seconds to reach a --scheduler (its answer included: a server that accepts and never speaks is refused in
#: this time), and for a GPU worker to join.
CONNECT_TIMEOUT = 20
WORKER_TIMEOUT = 60
SUITE_KIND = "shadebench-suite"
#: The schemes of a scheduler on other machines (distributed.comm); inproc:// lives inside one process.
SCHEDULER_SCHEMES = ("tcp", "tls", "ws", "wss")
#: The most worker processes an embedded cluster gets: one a CPU core (each draws and times on its own).
MAX_WORKERS = max(os.cpu_count() or 1, 1)


@dataclass(frozen=True)
class Slice:
    """One task's share of a suite: a model at one size and sampling (every level x view x mode)."""

    model: SuiteModel
    size: tuple[int, int]
    sampling: str
    folder: Path
    cases: int          # planned cases: levels x views (each case is two rows, one per mode)

    @property
    def name(self) -> str:
        return f"{self.model.name} {self.size[0]}x{self.size[1]} {self.sampling}"


@dataclass
class Executed:
    """What the cluster did in this run: ladder results per model, slice results, failures, cases per worker."""

    ladders: dict = field(default_factory=dict)
    results: list = field(default_factory=list)
    failures: list = field(default_factory=list)
    cases: Counter = field(default_factory=Counter)
    cluster: str = "none (nothing to run)"


def plan_slices(suite: Suite, out: Path) -> list[Slice]:
    """Every slice of the suite, model by model, in the order of its sizes and samplings."""
    return [Slice(m, tuple(size), s, out / m.name / "tasks" / f"{size[0]}x{size[1]}-{s}",
                  len(suite.levels) * len(m.scene.views))
            for m in suite.models for size in suite.sizes_of(m) for s in suite.samplings]


def slice_complete(s: Slice) -> bool:
    """A machine folder of the slice holds a finished run with every case it planned."""
    for folder in machine_folders(s.folder):
        try:
            doc = read_results(folder)
        except ValueError:
            continue
        done = {row_key(r) for r in doc["rows"]}
        if doc.get("finished") and all(tuple(p) in done for p in doc.get("planned", [])):
            return True
    return False


class Tracker:
    """Cases done per slice (distinct cases in its machine folders) and per worker in this run, read from the
    slices' results.json as they change (each is rewritten atomically after every case)."""

    def __init__(self, slices: list[Slice], run: str):
        self.slices, self.run = slices, run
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
            rows = json.loads(path.read_text())["rows"]
        except (OSError, ValueError, KeyError):
            return set(), Counter()
        cases = {case_key(r) for r in rows}
        mine = Counter(w for w, _ in {(r.get("worker"), case_key(r)) for r in rows if r.get("suite_run") == self.run})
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


# The cluster ------------------------------------------------------------------------------------------------
def _has_bokeh() -> bool:
    """Whether bokeh, which the Dask dashboard needs, is importable (run on the scheduler)."""
    import importlib.util
    return importlib.util.find_spec("bokeh") is not None


def scheduler_address(text: str) -> str:
    """--scheduler: a Dask scheduler's address, SCHEME://HOST:PORT (HOST:PORT means tcp://), checked before
    anything is made; returned with its scheme."""
    from distributed.comm.addressing import parse_address, parse_host_port
    form = f"a Dask scheduler's address such as tcp://10.0.0.5:8786 (SCHEME://HOST:PORT, SCHEME one of " \
           f"{', '.join(SCHEDULER_SCHEMES)})"
    try:
        scheme, location = parse_address(text.strip(), strict=False)
        if scheme not in SCHEDULER_SCHEMES:
            raise ValueError(f"{scheme}:// is not a scheme of a scheduler on other machines")
        host, port = parse_host_port(location)
    except (ValueError, TypeError) as e:
        raise argparse.ArgumentTypeError(f"--scheduler takes {form}; got {text!r} ({e})") from None
    if not host or not 0 < int(port) < 65536:
        raise argparse.ArgumentTypeError(f"--scheduler takes {form}; got {text!r} (no host, or a port outside "
                                         "1..65535)")
    return f"{scheme}://{location}"


_HOW_TO_START = ("start one with `dask scheduler` and its workers with `dask worker ADDRESS --resources GPU=1 "
                 "--nthreads 1`")


def probe_scheduler(address: str, timeout: float) -> None:
    """Refuse (BenchError), within `timeout` seconds, an address where no Dask scheduler answers: Client's own
    timeout bounds the connection, not a server that accepts it and never speaks."""
    import asyncio

    from distributed.core import rpc

    async def identity():
        async with rpc(address) as remote:
            return await remote.identity()
    try:
        found = asyncio.run(asyncio.wait_for(identity(), timeout))
    except Exception as e:  # refused, timed out, or not the Dask protocol: all mean no scheduler there
        why = f"no answer in {timeout:g} s" if isinstance(e, TimeoutError) else one_line(e) or type(e).__name__
        raise BenchError(f"--scheduler {address}: no Dask scheduler answers there ({why}); {_HOW_TO_START}") \
            from None
    if not isinstance(found, dict) or found.get("type") != "Scheduler":
        raise BenchError(f"--scheduler {address}: a Dask {found.get('type') if isinstance(found, dict) else '?'} "
                         f"answers there, not a scheduler; give the scheduler's address")


@contextlib.contextmanager
def cluster(scheduler: str | None, workers: int):
    """A Dask client: of the cluster at `scheduler`, else of an embedded LocalCluster of `workers` worker
    processes, one thread each, each with the resource GPU=1. Yields (client, description)."""
    from distributed import Client, LocalCluster
    if scheduler:
        probe_scheduler(scheduler, CONNECT_TIMEOUT)
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT)
        except (OSError, TimeoutError, ValueError) as e:
            raise BenchError(f"--scheduler {scheduler}: no Dask scheduler answers there ({one_line(e)}); "
                             f"{_HOW_TO_START}") from None
        with client:
            yield client, f"the Dask cluster at {scheduler}"
        return
    # Its workers' own logs are silenced: a task's error and traceback are in its slice's log.txt and the table.
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, resources={"GPU": 1},
                      dashboard_address=":0", silence_logs=logging.CRITICAL) as local, Client(local) as client:
        yield client, f"an embedded Dask cluster of {workers} worker process(es), GPU=1 each"


def gpu_workers(client, timeout: float = WORKER_TIMEOUT) -> dict:
    """The workers offering the GPU resource, waiting up to `timeout` for one; warns where several share a
    host (their timings would overlap on its GPU)."""
    deadline = time.monotonic() + timeout
    while True:
        workers = client.scheduler_info(n_workers=-1).get("workers", {})
        gpu = {a: w for a, w in workers.items() if (w.get("resources") or {}).get("GPU", 0) >= 1}
        if gpu:
            break
        if time.monotonic() > deadline:
            raise BenchError(f"no worker with the GPU resource joined in {timeout:.0f} s ({len(workers)} without "
                             "it); start workers with `dask worker ADDRESS --resources GPU=1 --nthreads 1`")
        time.sleep(0.5)
    hosts = Counter(w.get("host") for w in gpu.values())
    for host, n in sorted(hosts.items()):
        if n > 1:
            warnings.warn(f"{n} GPU workers on host {host}: their cases are timed at the same time on one machine "
                          "and slow each other; give one worker per GPU for timings to report", stacklevel=2)
    return gpu


def dashboard_line(client) -> str:
    services = client.scheduler_info(n_workers=0).get("services", {})
    if "dashboard" in services and client.run_on_scheduler(_has_bokeh):
        return f"Dask dashboard: {client.dashboard_link}"
    return "Dask dashboard: none (bokeh is not installed where the scheduler runs; `pip install bokeh` adds it)"


# Submitting and following -------------------------------------------------------------------------------------
def _task(suite: Suite, s: Slice, run: str, cache: Path) -> dict:
    """What a slice task needs, all plain values (paths absolute: workers run elsewhere)."""
    m = s.model
    return {"run": run, "slice": s.name, "model": m.name, "source": m.source, "folder": str(s.folder),
            "scene": str(m.scene_path) if m.scene_path else None, "size": list(s.size), "sampling": s.sampling,
            "levels": list(suite.levels), "method": suite.method, "targets": list(suite.targets),
            "plan": suite.plan, "frame": suite.frame, "cache": str(cache)}


def submit(client, suite: Suite, todo: list[Slice], run: str, cache: Path) -> tuple[dict, dict]:
    """One ladder task per model (any worker), then its slices (a GPU worker each, after the ladder)."""
    ladders, slices = {}, {}
    for m in dict.fromkeys(s.model for s in todo):
        first = _task(suite, next(s for s in todo if s.model == m), run, cache)
        ladders[m.name] = client.submit(build_ladder, first, key=f"ladder-{m.name}-{run}", pure=False)
    for s in todo:
        key = f"slice-{s.model.name}-{s.size[0]}x{s.size[1]}-{s.sampling}-{run}"
        slices[s.name] = client.submit(run_slice, _task(suite, s, run, cache), ladders[s.model.name], key=key,
                                       resources={"GPU": 1}, pure=False)
    return ladders, slices


def follow(client, futures: dict, tracker: Tracker, total: int) -> None:
    """Until every task is done: one progress bar of the cases done against those planned, with the cases per
    worker; warns once when no GPU worker is connected for a while (the tasks wait for one)."""
    from .progress import Progress
    bar = Progress(total, "suite")
    counted, alone_since, warned = 0, None, False
    while True:
        finished = all(f.done() for f in futures.values())
        now = tracker.done() - tracker.start
        if now > counted:
            per = ", ".join(f"{_short(w)} {n}" for w, n in sorted(tracker.per_worker().items()))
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


def _short(worker: str | None) -> str:
    return str(worker).replace("tcp://", "")


@dataclass
class Connection:
    """A Dask client ready for a suite's tasks: its description, its GPU workers, and the LOD cache the workers
    share (DIR/cache on an existing cluster, whose machines share DIR's disk; this machine's otherwise)."""

    client: object
    described: str
    cache: Path


@contextlib.contextmanager
def connected(scheduler: str | None, workers: int, out: Path, log):
    """The cluster (cluster()) once a GPU worker is there, as a Connection; nothing is written before."""
    import meshes.cache
    with cluster(scheduler, workers) as (client, described):
        found = gpu_workers(client)
        log(f"{described}: {len(found)} GPU worker(s): {', '.join(sorted(found))}")
        log(dashboard_line(client))
        yield Connection(client, described, out / "cache" if scheduler else meshes.cache.cache_dir().resolve())


def execute(connection: Connection, suite: Suite, todo: list[Slice], run: str, log) -> Executed:
    """Run the slices on the cluster and wait for them; failures are collected, not raised."""
    client = connection.client
    done = Executed(cluster=connection.described)
    tracker = Tracker(todo, run)  # before the tasks start: the cases already there are not this run's
    ladders, slices = submit(client, suite, todo, run, connection.cache)
    follow(client, {**ladders, **slices}, tracker, sum(s.cases for s in todo) - tracker.start)
    done.cases = tracker.per_worker()
    done.ladders = _gather({f"ladder of {m}": f for m, f in ladders.items()}, done.failures)
    done.ladders = {name[len("ladder of "):]: result for name, result in done.ladders.items()}
    done.results = list(_gather(slices, done.failures).values())
    for model, ladder in done.ladders.items():
        levels = ", ".join(f"{lv['lod']} {lv['triangles']:,}" for lv in ladder["levels"])
        log(f"ladder of {model} ({levels} triangles): {ladder['seconds']:.1f} s on {ladder['worker']}")
    return done


def _gather(futures: dict, failures: list) -> dict:
    """The results of the finished futures by name; the others appended to `failures` with their error."""
    out = {}
    for name, future in futures.items():
        if future.status == "finished":
            out[name] = future.result()
        else:
            failures.append({"task": name, "error": _failure(future)})
    return out


def _failure(future) -> BaseException:
    try:
        return future.exception(timeout=10) or RuntimeError(f"task {future.status}")
    except Exception as e:  # a cancelled future raises here
        return e


# The folder ---------------------------------------------------------------------------------------------------
def prepare(out: Path, suite: Suite, *, resume: bool, force: bool):
    """Lock DIR (a second suite into it refuses) and refuse a DIR that holds a suite unless `resume` (the same
    suite: refused where its cases differ) or `force` (its outputs move to DIR/replaced-TIME/). Returns the lock."""
    from reports.suite import SUITE_INDEX, read_suite_index
    from .store import claim
    if resume and force:
        raise BenchError("--resume keeps the suite in --out and --force replaces it: give one of them")
    lock = claim(out, resume=True)  # a lock only: a suite's folder never holds a results.json of its own
    try:
        if (out / SUITE_INDEX).exists():
            previous = read_suite_index(out)
            if resume:
                _check_same(out, previous, suite)
            elif force:
                _move_aside(out, previous)
            else:
                raise BenchError(f"{out} already holds a suite; --resume finishes it, --force replaces it (the old "
                                 "files move to a replaced-TIME folder inside), or use another --out")
    except BaseException:
        lock.close()
        raise
    return lock


def _check_same(out: Path, previous: dict, suite: Suite) -> None:
    before = previous.get("identity") or {}
    now = json.loads(json.dumps(clean(suite.identity())))
    differ = [k for k in now if before.get(k) != now[k]]
    if differ:
        raise BenchError(f"{out}: --resume of a different suite: {', '.join(differ)} differ(s) from the one in the "
                         "folder; use another --out, or --force to replace it")


def _move_aside(out: Path, previous: dict) -> Path:
    """The previous suite's outputs (its index, report, summary and model folders) into DIR/replaced-TIME/."""
    from reports.suite import SUITE_INDEX

    from .store import aside_folder
    aside = aside_folder(out)
    names = {SUITE_INDEX, "report.html", "summary.md"} | {m["name"] for m in previous.get("models", [])}
    for entry in sorted(out.iterdir()):
        if entry.name in names or entry.name.split("@")[0] in names:
            entry.rename(aside / entry.name)
    return aside


# After the cluster ---------------------------------------------------------------------------------------------
def planned_keys(ladder: dict | None, slices: list[Slice]) -> list | None:
    """A model's planned case keys in the sweep's order (size, sampling, level, view, mode), from its ladder
    task's levels; None where the ladder did not run in this suite run (the slices' own plans are used)."""
    from shading.sampling import parse_sampling
    from .sweep import MODES
    if ladder is None:
        return None
    return [[ladder["model_name"], lv["lod"], mode, s.sampling, parse_sampling(s.sampling).samples, v, *s.size]
            for s in slices for lv in ladder["levels"] for v in range(len(s.model.scene.views)) for mode in MODES]


def merge_all(suite: Suite, slices: list[Slice], ladders: dict, out: Path) -> list[Merged]:
    """Each model's slices merged into DIR/<model>/ (and DIR/<model>@<machine>/ for other machines)."""
    merged = []
    for m in suite.models:
        mine = [s for s in slices if s.model == m]
        merged += merge_model(out / m.name, [s.folder for s in mine], planned_keys(ladders.get(m.name), mine))
    return merged


def worker_table(todo: list[Slice], run: str, executed: Executed) -> tuple[list[dict], list[dict]]:
    """Per worker in this run: cases timed, slices finished, attempts started, attempts interrupted (no end: the
    worker died or was lost), attempts failed; and the slices started more than once (reruns)."""
    per: dict[str, Counter] = {}
    hosts, reruns = {}, []
    for s in todo:
        records = [a for a in read_attempts(s.folder) if a.get("run") == run]
        starts = [a for a in records if a["event"] == "start"]
        ended = {a["attempt"]: a["event"] for a in records if a["event"] in ("end", "error")}
        for a in starts:
            count = per.setdefault(a["worker"], Counter())
            hosts[a["worker"]] = a.get("host")
            count["attempts"] += 1
            outcome = ended.get(a["attempt"])
            count["slices" if outcome == "end" else "failed" if outcome == "error" else "interrupted"] += 1
        if len(starts) > 1:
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
    lines.append(f"reruns: {len(reruns)}" + "".join(f"\n  {r['slice']}: " + " -> ".join(map(_short, r["workers"]))
                                                   for r in reruns))
    lines.append(f"failures: {len(failures)}" + "".join(f"\n  {f['task']}: {f['error']}" for f in failures))
    return "\n".join(lines)


# The suite ----------------------------------------------------------------------------------------------------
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


def run_suite(suite: Suite, out, *, scheduler: str | None = None, workers: int = 1, resume: bool = False,
              force: bool = False, log=print) -> Outcome:
    """Run the suite into `out` (see the module docstring); returns what happened. Failed tasks do not raise:
    they are in Outcome.failures (the cases that finished are merged and reported all the same). The folder
    holds the suite (DIR/suite.json) only once the cluster answers: a refused or silent --scheduler leaves it
    as it was, and a folder made for this run is removed again."""
    started, when = time.perf_counter(), datetime.now(timezone.utc).isoformat(timespec="seconds")
    out = Path(out).expanduser().resolve()
    made = not out.exists()
    lock = prepare(out, suite, resume=resume, force=force)
    try:
        slices = plan_slices(suite, out)
        todo = [s for s in slices if not slice_complete(s)]
        run = f"{datetime.now(timezone.utc):%Y%m%dT%H%M%S}-{uuid.uuid4().hex[:6]}"
        cases = sum(s.cases for s in slices)
        record = {"id": run, "started": when, "finished": None, "cases": cases}
        log(f"suite {suite.name}: {len(suite.models)} model(s), {len(slices)} slice(s), {cases} case(s); "
            f"{len(todo)} slice(s) to run" + (f", {len(slices) - len(todo)} complete" if len(todo) < len(slices)
                                              else ""))
        executed = Executed()
        if not todo:
            write_index(out, suite, record)
        else:
            with connected(scheduler, workers, out, log) as connection:
                write_index(out, suite, record)  # at once: an interrupted suite is a suite, which --resume finishes
                executed = execute(connection, suite, todo, run, log)
        _show_warnings(executed)
        merged = merge_all(suite, slices, executed.ladders, out)
        table, reruns = worker_table(todo, run, executed)
        failures = [{"task": f["task"], "error": f"{type(f['error']).__name__}: {one_line(f['error'])}"}
                    for f in executed.failures]
        outcome = Outcome(out, run, merged, table, reruns, failures, [f["error"] for f in executed.failures],
                          executed.cluster, cases, time.perf_counter() - started, executed.ladders)
        write_index(out, suite, {**record, **_record(outcome)}, outcome.merged)
        write_reports(outcome)
    except BaseException:
        lock.close()
        if made:
            _remove_if_unused(out)
        raise
    lock.close()
    return outcome


def _remove_if_unused(out: Path) -> None:
    """Remove a folder this run made and left holding nothing but its lock (the cluster never answered)."""
    from reports.suite import SUITE_INDEX
    with contextlib.suppress(OSError):
        if not (out / SUITE_INDEX).exists() and {p.name for p in out.iterdir()} <= {".lock"}:
            (out / ".lock").unlink(missing_ok=True)
            out.rmdir()


def _show_warnings(executed: Executed) -> None:
    """Each warning a task raised, once (every slice of a model raises the same ones)."""
    seen = dict.fromkeys(f"{r['model']}: {w}" for r in [*executed.ladders.values(), *executed.results]
                         if "model" in r for w in r.get("warnings", []))
    for message in seen:
        warnings.warn(message, stacklevel=2)


def _record(outcome: Outcome) -> dict:
    """What suite.json keeps of a finished run: cluster, wall time, the table per worker, reruns, failures and
    the ladder tasks."""
    return {"finished": datetime.now(timezone.utc).isoformat(timespec="seconds"), "cluster": outcome.cluster,
            "wall_seconds": outcome.wall_seconds, "workers": outcome.workers, "reruns": outcome.reruns,
            "failures": outcome.failures, "ladders": {m: {k: ladder[k] for k in ("worker", "seconds", "levels")}
                                                      for m, ladder in outcome.ladders.items()}}


def write_index(out: Path, suite: Suite, record: dict, merged: list[Merged] | None = None) -> None:
    """DIR/suite.json: the suite's identity (what --resume checks), its model folders (the merged ones, else
    those already listed), and a record of each run, this one's replaced; reports.suite reads it."""
    from reports.files import write_atomic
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


# The command --------------------------------------------------------------------------------------------------
def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The `suite` command's arguments, on its (sub)parser."""
    from .progress import add_quiet_option
    parser.add_argument("suite", type=_path, help="suite file (TOML; see examples/suite.toml and bench/suite_file.py)")
    parser.add_argument("--out", type=_path, required=True, metavar="DIR",
                        help="suite folder: DIR/<model>/ per model as `run` writes it, DIR/report.html and "
                             "DIR/summary.md comparing them, DIR/suite.json (on the workers' shared disk with "
                             "--scheduler)")
    parser.add_argument("--scheduler", type=scheduler_address, metavar="ADDRESS",
                        help="run the cases on the existing Dask cluster at ADDRESS (tcp://HOST:PORT), whose GPU "
                             "workers were started with `dask worker ADDRESS --resources GPU=1 --nthreads 1` "
                             "(default: an embedded cluster on this machine)")
    parser.add_argument("--workers", type=_count, metavar="N",
                        help="worker processes of the embedded cluster, each timing one case at a time with its "
                             f"own GL context (default 1: one per GPU; more share this machine's GPU; at most "
                             f"{MAX_WORKERS}, one a CPU core)")
    parser.add_argument("--resume", action="store_true",
                        help="keep the finished cases in --out and run only the missing ones (refused when the "
                             "suite's models, scenes, sizes, samplings, levels or timing differ)")
    parser.add_argument("--force", action="store_true",
                        help="replace a suite already in --out; its files move to --out/replaced-TIME/")
    add_quiet_option(parser)


def register(sub) -> None:
    """Add `suite` to the CLI's subparsers (bench.cli calls this; bench.commands cannot: bench.suite_file reads
    sizes and levels with its parsers)."""
    p = sub.add_parser("suite", help="run a suite file of models, scenes, sizes and levels as tasks on Dask, and "
                                     "compare the models",
                       description="Run every model of a suite file (every size, sampling, level, view and mode) "
                                   "as tasks on Dask distributed: an embedded cluster by default, or an existing "
                                   "one (--scheduler). Writes DIR/<model>/ as `run` does, and DIR/report.html and "
                                   "DIR/summary.md comparing the models.")
    add_arguments(p)
    p.set_defaults(func=cmd_suite)


def _count(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if not 1 <= value <= MAX_WORKERS:
        shown = repr(text) if len(text) <= 40 else f"{text[:24]!r}... ({len(text)} characters)"
        raise argparse.ArgumentTypeError(f"--workers takes a whole number from 1 to {MAX_WORKERS} (this machine's "
                                         f"CPU cores: each worker draws and times on its own), got {shown}")
    return value


def _path(text: str) -> Path:
    """A path argument made absolute where it enters (bench.commands.absolute): the workers run elsewhere."""
    from .commands import absolute
    return absolute(text)


def cmd_suite(args) -> int:
    """Run a suite file; print the table per worker and the folders written. Exit 0, or a BenchError (exit 2)
    naming the failed tasks once the rest is saved; a bug in a task is raised as it is."""
    if args.scheduler and args.workers is not None:
        raise BenchError("--workers sizes the embedded cluster; with --scheduler start the workers yourself "
                         "(`dask worker ADDRESS --resources GPU=1 --nthreads 1`, one per GPU)")
    suite = load_suite(args.suite)
    outcome = run_suite(suite, args.out, scheduler=args.scheduler, workers=args.workers or 1, resume=args.resume,
                        force=args.force)
    print(table_text(outcome.workers, outcome.reruns, outcome.failures))
    for m in outcome.merged:
        print(f"{m.folder}: {m.rows // 2} of {m.planned // 2} case(s), machine {m.machine}")
    print(f"{outcome.out / 'report.html'}, {outcome.out / 'summary.md'}; wall time {outcome.wall_seconds:.0f} s")
    _raise_failures(outcome)
    return 0


def _user_error(error: BaseException) -> bool:
    """bench.errors' rule (bad input or the user's files or machine), and a worker that kept dying (the
    machine, not a bug)."""
    from distributed.scheduler import KilledWorker
    return is_user_error(error) or isinstance(error, KilledWorker)


def _raise_failures(outcome: Outcome) -> None:
    for error in outcome.errors:
        if not _user_error(error):
            raise error
    if outcome.failures:
        first = outcome.failures[0]
        raise BenchError(f"{len(outcome.failures)} task(s) of the suite failed (first, {first['task']}: "
                         f"{first['error']}); the finished cases are saved in {outcome.out} (a failed slice's "
                         "traceback is in its log.txt under DIR/<model>/tasks/); fix the cause and run it again "
                         "with --resume")


def main(argv: list[str] | None = None) -> int:
    """`shadebench suite` on its own (for tests, and `python -m bench.suite`): errors as the CLI prints them."""
    from . import progress
    from .environment import steady_software_rasterizer
    steady_software_rasterizer()
    parser = argparse.ArgumentParser(prog="shadebench suite", description=__doc__.split("\n\n")[0])
    add_arguments(parser)
    args = parser.parse_args(argv)
    warnings.showwarning = lambda message, *rest, **kw: sys.stderr.write(f"shadebench: warning: {message}\n")
    progress.set_quiet(args.quiet)
    try:
        return cmd_suite(args)
    except KeyboardInterrupt:
        sys.stderr.write("shadebench: interrupted; finished cases are kept, --resume runs the rest\n")
        return 130
    except Exception as e:
        if not _user_error(e):
            raise
        sys.stderr.write(f"shadebench: error: {one_line(e)}\n")
        return 2


if __name__ == "__main__":
    sys.exit(main())
