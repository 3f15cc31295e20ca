"""Configurations timed in rounds through GL: the first pass of those the answer depends on (bench.analysis.dependence),
and the race's further rounds (bench.sweep.race). Every configuration of a size and view is drawn in the same
rounds, so that every comparison of the answer is a per-round ratio of frames drawn moments apart
(docs/METHOD.md, Rounds and the first pass). One renderer per size and sampling, one upload per sampling and
level, the calibration draw per size, held while the size lasts."""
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
from .cases import gpu_note, timed_frame, timed_rows
from .plan import Run

#: A case's key (bench.results.schema.CASE) by name.
Case = namedtuple("Case", CASE)


@dataclass(frozen=True)
class TimingJob:
    """The configurations of one size and view to time in the same rounds (docs/METHOD.md, Rounds and the first
    pass): members, (case, mode) each in frame order (by case, vertex first), the calibration draw after them; the
    plan; the ratios whose precision stops it (pairs of frame indices, None: the plan's budget or rounds); and the
    batch and lead-in frames to keep (an earlier timing of the same frames, whose rounds these are pooled with;
    None: found by the warm-up)."""

    members: tuple
    plan: TimingPlan
    target: tuple | None = None
    like: tuple | None = None

    @property
    def size(self) -> tuple:
        c = self.members[0][0]
        return c.width, c.height

    @property
    def key(self) -> tuple:
        """(width, height, view) of the job's frames, and the batch it keeps where it keeps one (a resumed run's
        rows of one size and view may hold two)."""
        return (*self.size, self.members[0][0].view, *((self.like[0],) if self.like else ()))


def job_of(members, plan: TimingPlan, like: tuple | None = None) -> TimingJob:
    """A job of `members` ((Case, mode) each), its members ordered by case then vertex first, its target each
    case's cost ratio (fragment over vertex) where both modes are timed, else its frame over the calibration
    draw, and its budget the plan's for each case it holds (as when each case had its own rounds)."""
    members = sorted(members, key=lambda m: (tuple(m[0]), m[1] != "vertex"))
    at = {(tuple(c), m): i for i, (c, m) in enumerate(members)}
    cases = list(dict.fromkeys(tuple(c) for c, _ in members))
    target = tuple((at[(k, "fragment")], at[(k, "vertex")]) if (k, "vertex") in at and (k, "fragment") in at
                   else (at.get((k, "fragment"), at.get((k, "vertex"))), len(members)) for k in cases)
    return TimingJob(tuple(members), replace(plan, budget=plan.budget * len(cases)), target, like)


def within_row(plan: TimingPlan, batch: int, held: int = 0) -> TimingPlan | None:
    """`plan` with its rounds cut so that a row, holding `held` frames of its mode already, holds at most
    meshes.limits.MAX_ROW_SAMPLES after rounds of `batch` frames (what a results row may hold where the document is
    read); None where no round fits."""
    room = (limits.MAX_ROW_SAMPLES - held) // max(batch, 1)
    if room < 1:
        return None
    return replace(plan, min_rounds=min(plan.min_rounds, room), max_rounds=min(plan.max_rounds, room))


def time_cases(run: Run, jobs: list[TimingJob], left: float | None = None, done=None) -> dict:
    """Time each job in order (its configurations and the calibration draw, in the same rounds, each round in
    rotating order) until `left` seconds of timed frames are spent (None: no limit); {job key: Interleaved},
    each also handed to `done(job, timing)` as it is timed. The jobs of one size share its renderers (one a
    sampling), uploads (one a sampling and level) and calibration draw, so they are grouped by size."""
    gl, sweep, config = run.gl, run.sweep, run.config
    by_sampling = {s.name: s for s in sweep.samplings}
    gpu_time = not gpu_note(gl.renderer)
    order: dict = {}
    for job in jobs:
        order.setdefault(job.size, len(order))
    out: dict = {}
    held = _Held(gl, sweep, run.levels, by_sampling)
    with held:
        for job in sorted(jobs, key=lambda j: order[j.size]):
            spent = sum(t.timed_s for t in out.values())
            if left is not None and spent >= left:
                break
            frames = [held.frame(c, mode, gpu_time) for c, mode in job.members] + [held.calibration(job.size).frame]
            plan = job.plan if left is None else replace(job.plan, budget=min(job.plan.budget, left - spent))
            out[job.key] = measure_interleaved(frames, plan, clock=config.clock, target=job.target, like=job.like,
                                               rotate=True)
            if done is not None:
                done(job, out[job.key])
    return out


class _Held:
    """The GL objects of one size at a time: its calibration draw, a renderer a sampling, an upload a sampling
    and level; all released when the size changes and at the end."""

    def __init__(self, gl, sweep, levels, by_sampling):
        self.gl, self.sweep, self.levels, self.by_sampling = gl, sweep, levels, by_sampling
        self.size, self.objects, self.stack = None, {}, ExitStack()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stack.close()

    def _get(self, size, key, make):
        if size != self.size:
            self.stack.close()
            self.size, self.objects, self.stack = size, {}, ExitStack()
        if key not in self.objects:
            self.objects[key] = self.stack.enter_context(make())
        return self.objects[key]

    def calibration(self, size):
        return self._get(size, ("calibration",), lambda: calibration_draw.Calibration(self.gl, size))

    def frame(self, c, mode: str, gpu_time: bool):
        """The timed frame of case `c` in `mode` (bench.sweep.cases.timed_frame)."""
        size = (c.width, c.height)
        renderer = self._get(size, ("renderer", c.sampling), lambda: Renderer(
            self.gl, self.sweep.scene.with_resolution(*size), size, self.by_sampling[c.sampling]))
        mesh = self._get(size, ("mesh", c.sampling, c.lod),
                         lambda: renderer.upload(self.levels[c.lod].model, self.sweep.bounds))
        return timed_frame(renderer, renderer.prepare(mesh, mode, c.view), gpu_time)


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
    """Time the modes the answer depends on that are still placed (a resumed run keeps what was timed), every
    configuration of a size and view in the same rounds (job_of): the run's timing plan, to its precision (of
    each case's cost ratio where both modes are timed, else of the frame over the calibration draw) or its
    budget; the rows saved as each size and view is timed."""
    store, config = run.store, run.config
    placed: dict = {}
    for r in store.rows:
        if r.timing.placed:
            placed.setdefault(r.case, {})[r.mode] = r
    groups: dict = {}
    for key, rows in placed.items():
        c = Case._make(key)
        for m in dependence.modes((c.lod, c.sampling, c.width, c.height)):
            if m in rows:
                groups.setdefault((c.width, c.height, c.view), []).append((c, m))
    plan = within_row(config.plan, config.plan.batch)
    jobs = [job_of(members, plan) for members in groups.values()] if plan is not None else []
    note = gpu_note(run.gl.renderer)
    progress = Progress(len(jobs), "timing")

    def save(job: TimingJob, timing) -> None:  # each size and view saved as soon as it is timed
        store.spend("timed_frames", timing.timed_s)
        store.spend("untimed_frames", timing.untimed_s)
        rows = [placed[tuple(c)][m] for c, m in job.members]
        members = [(tuple(c), m) for c, m in job.members]
        timed = {(r.case, r.mode): r for r in timed_rows(rows, timing, config.plan, note, members)}
        store.update_rows([timed.get((r.case, r.mode), r) for r in store.rows])
        w, h, view = job.key[:3]
        progress.step(f"{w}x{h} view {view}, {len(job.members)} configuration(s) in the same rounds: "
                      f"{timing.stop} after {len(timing.rounds)} rounds")
    time_cases(run, jobs, done=save)
