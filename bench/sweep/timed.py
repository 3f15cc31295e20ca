"""Cases timed in rounds through GL: the first pass of the cases the answer depends on (bench.analysis.dependence), and
the race's further rounds (bench.sweep.race). One renderer per size and sampling, one upload per level, the
calibration draw per size, held while consecutive cases share them."""
from __future__ import annotations

from collections import namedtuple
from contextlib import ExitStack
from dataclasses import dataclass, replace

from bench.analysis.findings import configurations
from bench.analysis.dependence import Dependence, chains, depends_on
from bench.results.document import ChainRecord, PlanRecord, TimedRecord
from bench.results.schema import CASE
from meshes import limits
from shading import Renderer
from shading import calibration as calibration_draw

from ..progress import Progress
from ..timing import TimingPlan, measure_interleaved
from .cases import gpu_note, case_frames, timed_rows
from .plan import Run

#: A case's key (bench.results.schema.CASE) by name.
Case = namedtuple("Case", CASE)


@dataclass(frozen=True)
class TimingJob:
    """One case to time: its key, the modes to time (vertex first), the plan, the ratio whose precision stops it
    (frame indices, None: the plan's budget or rounds), and the batch and lead-in frames to keep (an earlier
    timing of the same frames, whose rounds these are pooled with; None: found by the warm-up)."""

    case: Case
    modes: tuple
    plan: TimingPlan
    target: tuple | None = None
    like: tuple | None = None


def within_row(plan: TimingPlan, batch: int, held: int = 0) -> TimingPlan | None:
    """`plan` with its rounds cut so that a row, holding `held` frames of its mode already, holds at most
    meshes.limits.MAX_ROW_SAMPLES after rounds of `batch` frames (what a results row may hold where the document is
    read); None where no round fits."""
    room = (limits.MAX_ROW_SAMPLES - held) // max(batch, 1)
    if room < 1:
        return None
    return replace(plan, min_rounds=min(plan.min_rounds, room), max_rounds=min(plan.max_rounds, room))


def time_cases(run: Run, jobs: list[TimingJob], left: float | None = None, done=None) -> dict:
    """Time each job in order (its modes and the calibration draw, interleaved in rounds) until `left` seconds
    of timed frames are spent (None: no limit); {case key: Interleaved}, each also handed to `done(job, timing)`
    as it is timed. Cases of one size, sampling and level share a renderer and an upload, so the jobs are grouped
    by them, the groups in the order the jobs came."""
    gl, sweep, config = run.gl, run.sweep, run.config
    levels = run.levels
    by_sampling = {s.name: s for s in sweep.samplings}
    gpu_time = not gpu_note(gl.renderer)

    def together(job: TimingJob) -> tuple:
        c = job.case
        return c.width, c.height, c.sampling, c.lod
    group: dict = {}
    for job in jobs:
        group.setdefault(together(job), len(group))
    out: dict = {}
    with ExitStack() as stack:
        held: dict = {}
        for job in sorted(jobs, key=lambda j: group[together(j)]):
            c, spent = job.case, sum(t.timed_s for t in out.values())
            if left is not None and spent >= left:
                break
            size = (c.width, c.height)
            calibration = _held(stack, held, "calibration", size, lambda: calibration_draw.Calibration(gl, size))
            renderer = _held(stack, held, "renderer", (size, c.sampling), lambda: Renderer(
                gl, sweep.scene.with_resolution(*size), size, by_sampling[c.sampling]))
            mesh = _held(stack, held, "mesh", (size, c.sampling, c.lod),
                         lambda: renderer.upload(levels[c.lod].model, sweep.bounds))
            frames = case_frames(renderer, mesh, c.view, calibration, gpu_time, modes=job.modes)
            plan = job.plan if left is None else replace(job.plan, budget=min(job.plan.budget, left - spent))
            out[tuple(c)] = measure_interleaved(frames, plan, clock=config.clock, target=job.target, like=job.like)
            if done is not None:
                done(job, out[tuple(c)])
    return out


def _held(stack: ExitStack, held: dict, kind: str, key, make):
    """The GL object of `kind` for `key`, made (and entered on the stack) when the key changes; the one it
    replaces is released first."""
    if kind in held and held[kind][0] == key:
        return held[kind][1]
    for inner in ("mesh", "renderer", "calibration")[:("mesh", "renderer", "calibration").index(kind) + 1]:
        if inner in held:
            held.pop(inner)[2].close()
    sub = ExitStack()
    obj = sub.enter_context(make())
    stack.callback(sub.close)
    held[kind] = (key, obj, sub)
    return obj


def plan_timing(run: Run) -> Dependence:
    """What the first pass times: every configuration where the run times all (--time-all, the quick sweep:
    what the gates compare case by case), else those the answer depends on (bench.analysis.dependence)."""
    results = run.store.results
    if run.config.timed is not None:  # a suite's plan over every slice of the model
        keys = tuple(dict.fromkeys(run.config.timed))
        return Dependence(frozenset(keys), tuple((k, "the suite's plan over the model's slices") for k in keys),
                          tuple(chains(configurations(results))))
    if run.config.time_all:
        keys = tuple(dict.fromkeys((r.mode, r.lod, r.sampling, r.width, r.height) for r in results.rows))
        return Dependence(frozenset(keys), tuple((k, "every configuration is timed (--time-all)") for k in keys),
                          tuple(chains(configurations(results))))
    return depends_on(results, run.config.targets)


def plan_record(dependence: Dependence, time_all: bool) -> PlanRecord:
    """What the sweep chose to time and why, and the level rule's check, as results.json keeps it (plan)."""
    why: dict = {}
    for key, reason in dependence.why:
        why.setdefault(key, []).append(reason)
    return PlanRecord(
        time_all=time_all, timed=tuple(TimedRecord(mode=m, lod=lod, sampling=s, width=w, height=h, why=tuple(r))
                                       for (m, lod, s, w, h), r in why.items()),
        chains=tuple(ChainRecord(mode=c.mode, sampling=c.sampling, width=c.width, height=c.height,
                                 levels=c.levels, broken=c.broken) for c in dependence.chains))


def first_pass(run: Run, dependence: Dependence) -> None:
    """Time, case by case, the modes the answer depends on that are still placed (a resumed run keeps what was
    timed): the run's timing plan, to its precision (of the cost ratio where both modes are timed, else of the
    frame over the calibration draw) or its budget; each case's rows saved as it is timed."""
    store, config = run.store, run.config
    placed = {}
    for r in store.rows:
        if r.timing.placed:
            placed.setdefault(r.case, {})[r.mode] = r
    jobs = []
    for key, rows in placed.items():
        c = Case._make(key)
        modes = tuple(m for m in dependence.modes((c.lod, c.sampling, c.width, c.height)) if m in rows)
        if modes:
            target = (1, 0) if len(modes) == 2 else (0, 1)
            jobs.append(TimingJob(c, modes, within_row(config.plan, config.plan.batch), target))
    note = gpu_note(run.gl.renderer)
    progress = Progress(len(jobs), "timing")

    def save(job: TimingJob, timing) -> None:  # each case saved as soon as it is timed
        store.spend("timed_frames", timing.timed_s)
        store.spend("untimed_frames", timing.untimed_s)
        rows = placed[tuple(job.case)]
        timed = {r.mode: r for r in timed_rows([rows[m] for m in job.modes], timing, config.plan, note)}
        store.update_rows([timed.get(r.mode, r) if r.case == tuple(job.case) else r for r in store.rows])
        c = job.case
        progress.step(f"{c.lod} {c.sampling} view {c.view} {c.width}x{c.height} ({', '.join(job.modes)}): "
                      f"{timing.stop} after {len(timing.rounds)} rounds")
    time_cases(run, jobs, done=save)
