"""A suite run: its slices submitted to the cluster as tasks (a ladder task per model, then a slice task each on a
GPU worker), followed, gathered, merged into the models' folders and reported."""
from __future__ import annotations

import time
import uuid
from datetime import datetime, timezone
from pathlib import Path

from ..errors import one_line
from .cluster import ClusterSpec, Connection, connected
from .file import Suite
from .folder import prepare, remove_if_unused
from .progress import Tracker, follow
from .report import Executed, Outcome, suite_record, show_warnings, worker_table, write_index, write_reports
from .slices import Slice, merge_all, plan_slices, slice_complete
from .tasks import build_ladder, run_slice


def _task(suite: Suite, s: Slice, run: str, cache: Path, timed: tuple | None = None) -> dict:
    """What a slice task needs (paths absolute: workers run elsewhere): the slice's RunConfig as it is (the worker
    sets its out folder and row tags), and the run, slice, model, folder and cache it belongs to. Without `timed`
    the task is the slice's accuracy pass (phase "accuracy"); with it, the rest of the slice's run, timing those
    configurations (the suite's plan over the model's slices: _timing_plans)."""
    from ..sweep import RunConfig
    m = s.model
    slices = len(suite.sizes_of(m)) * len(suite.samplings)
    config = RunConfig(model=m.source, scene=m.scene_path, out=s.folder, sizes=(tuple(s.size),), levels=suite.levels,
                       method=suite.method, samplings=(s.sampling,), targets=suite.targets, plan=suite.plan,
                       total_budget=slice_budget(suite, s.cases, s.cases * slices),
                       resume=True, framing=suite.frame, time_all=suite.quick, search=suite.search,
                       phase="accuracy" if timed is None else "all", timed=None if suite.quick else timed)
    return {"run": run, "slice": s.name, "model": m.name, "folder": str(s.folder), "cache": str(cache),
            "config": config}


def slice_budget(suite: Suite, cases: int, of: int) -> float | None:
    """A slice's total budget: its cases' share of the model's (the suite's total_budget, else quick's), None
    (the run's own default) in a full suite without one."""
    from ..sweep import QUICK
    total = suite.total_budget if suite.total_budget is not None else QUICK.total_budget if suite.quick else None
    return None if total is None else total * cases / max(of, 1)


def submit(client, suite: Suite, todo: list[Slice], run: str, cache: Path) -> tuple[dict, dict]:
    """One ladder task per model (any worker), then its slices' accuracy passes (a GPU worker each, after the
    ladder); in a quick suite, the slices' whole runs."""
    ladders, slices = {}, {}
    for m in dict.fromkeys(s.model for s in todo):
        first = _task(suite, next(s for s in todo if s.model == m), run, cache)
        ladders[m.name] = client.submit(build_ladder, first, key=f"ladder-{m.name}-{run}", pure=False)
    for s in todo:  # a quick suite times every case: one task a slice does it all, as `run --quick` does
        key = f"{'slice' if suite.quick else 'accuracy'}-{s.model.name}-{s.size[0]}x{s.size[1]}-{s.sampling}-{run}"
        slices[s.name] = client.submit(run_slice, _task(suite, s, run, cache, () if suite.quick else None),
                                       ladders[s.model.name], key=key, resources={"GPU": 1}, pure=False)
    return ladders, slices


def submit_timing(client, suite: Suite, todo: list[Slice], run: str, cache: Path, found: tuple) -> dict:
    """Each slice's timing task (a GPU worker each): the rest of its run, timing what the suite's plan over its
    model's slices says (found: the ladders done, the plans by slice name)."""
    ladders, plans = found
    slices = {}
    for s in todo:
        if s.model.name not in ladders:
            continue  # its ladder failed: the failure is reported, nothing to time
        key = f"timing-{s.model.name}-{s.size[0]}x{s.size[1]}-{s.sampling}-{run}"
        slices[s.name] = client.submit(run_slice, _task(suite, s, run, cache, plans.get(s.name, ())),
                                       ladders[s.model.name], key=key, resources={"GPU": 1}, pure=False)
    return slices


def _timing_plans(suite: Suite, todo: list[Slice]) -> dict:
    """Per slice to run, the configurations to time: what the answer of its model depends on
    (bench.analysis.dependence), worked out over the accuracy of every slice of the model on each machine (the union
    where several machines ran it); a machine whose slices cannot be merged plans nothing."""
    from bench.analysis.dependence import depends_on
    from bench.results.document import read_results

    from ..errors import BenchError
    from .merge import machine_folders, merged_results
    from .slices import plan_slices
    plans: dict = {}
    every = plan_slices(suite, todo[0].folder.parents[2]) if todo else []
    for m in dict.fromkeys(s.model for s in todo):
        groups: dict = {}
        for s in (s for s in every if s.model == m):
            for sub in machine_folders(s.folder):
                try:
                    groups.setdefault(sub.name, []).append((sub, read_results(sub)))
                except ValueError:
                    continue  # a slice whose accuracy pass failed: the failure is reported
        keys: set = set()
        for group in groups.values():
            try:
                keys |= depends_on(merged_results(group), suite.targets).timed
            except BenchError:
                continue
        for s in (s for s in todo if s.model == m):
            plans[s.name] = tuple(sorted(k for k in keys if (k[2], k[3], k[4]) == (s.sampling, *s.size)))
    return plans


def execute(connection: Connection, suite: Suite, todo: list[Slice], run: str, log) -> Executed:
    """Run the slices on the cluster and wait for them, accuracy first: every slice's accuracy pass, then the
    plan of what to time over each model's slices, then each slice's timing. Failures are collected, not
    raised."""
    client = connection.client
    done = Executed(cluster=connection.described)
    # Before the tasks start: the cases already there are not this run's. A quick suite's one task a slice times
    # every case (the gates compare every case), and its progress is its timed cases.
    tracker = Tracker(todo, run, timed=suite.quick)
    if suite.quick:
        log("timing plan: every configuration (quick: the gates compare every case)")
    ladders, first = submit(client, suite, todo, run, connection.cache)
    follow(client, {**ladders, **first}, tracker, sum(s.cases for s in todo) - tracker.start,
           "suite" if suite.quick else "accuracy")
    done.ladders = _gather({f"ladder of {m}": f for m, f in ladders.items()}, done.failures)
    done.ladders = {name[len("ladder of "):]: result for name, result in done.ladders.items()}
    drawn = _gather(first, done.failures)  # a slice whose accuracy pass failed is not timed
    if suite.quick:
        done.results = list(drawn.values())
    else:
        done.results = _timed(connection, suite, [s for s in todo if s.name in drawn], run, (log, done))
    done.cases = tracker.per_worker()
    for model, ladder in done.ladders.items():
        levels = ", ".join(f"{lv['lod']} {lv['triangles']:,}" for lv in ladder["levels"])
        log(f"ladder of {model} ({levels} triangles): {ladder['seconds']:.1f} s on {ladder['worker']}")
    return done


def _timed(connection: Connection, suite: Suite, todo: list[Slice], run: str, said: tuple) -> list:
    """The timing phase: the plan of what to time over each model's slices, then each slice's timing task; their
    results (failures appended to the Executed's)."""
    log, done = said
    plans = _timing_plans(suite, todo)
    cases = {s.name: len({k[1] for k in plans.get(s.name, ())}) * len(s.model.scene.views) for s in todo}
    log(f"timing plan: {sum(len(p) for p in plans.values())} configuration(s), {sum(cases.values())} case(s) of "
        f"{len(plans)} slice(s), what the models' answers depend on")
    timing = Tracker(todo, run, timed=True)
    slices = submit_timing(connection.client, suite, todo, run, connection.cache, (done.ladders, plans))
    follow(connection.client, slices, timing, max(1, sum(cases.values())), "timing")
    return list(_gather(slices, done.failures).values())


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


def run_suite(suite: Suite, out, *, where: ClusterSpec = ClusterSpec(), resume: bool = False, force: bool = False,
              log=print) -> Outcome:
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
            with connected(where, out, log) as connection:
                write_index(out, suite, record)  # at once: an interrupted suite is a suite, which --resume finishes
                executed = execute(connection, suite, todo, run, log)
        show_warnings(executed)
        merged = merge_all(suite, slices, executed.ladders, out)
        table, reruns = worker_table(todo, run, executed)
        failures = [{"task": f["task"], "error": f"{type(f['error']).__name__}: {one_line(f['error'])}"}
                    for f in executed.failures]
        outcome = Outcome(out, run, merged, table, reruns, failures, [f["error"] for f in executed.failures],
                          executed.cluster, cases, time.perf_counter() - started, executed.ladders)
        write_index(out, suite, {**record, **suite_record(outcome)}, outcome.merged)
        write_reports(outcome)
    except BaseException:
        lock.close()
        if made:
            remove_if_unused(out)
        raise
    lock.close()
    return outcome

