"""Racing through GL: the answer's open comparisons get the run's remaining timing budget (bench.timing.racing),
their configurations of one size and view timed again together, in the same rounds, as the first pass timed
them (the same modes, batch and lead-in frames: bench.sweep.timed)."""
from __future__ import annotations

from dataclasses import replace

from ..timing import racing
from .cases import gpu_note
from .plan import Run
from .timed import Case, job_of, time_cases, within_row


def race_open(run: Run) -> None:
    """The answer's open comparisons get the rest of the run's timing budget (bench.timing.racing); each case is timed
    again as the first pass timed it, and the seconds count as timed (and untimed) frames."""
    store, log = run.store, run.log
    budget = store.results.timing_plan.total_budget

    def retime(cases, left, n):
        return _retime(run, cases, left, n)
    rows, decided = racing.race(store.results, retime, racing.Race(budget, gpu_note(run.gl.renderer)),
                                save=store.update_rows, log=log)
    store.update_rows(rows)
    store.set_decisions(decided)
    race = decided.race
    store.spend("timed_frames", race.timed_s)
    store.spend("untimed_frames", race.untimed_s)
    first, final = decided.first_pass, decided.final
    log(f"decisions: the first pass ({first.timed_s:.0f} s) left {first.tied} of {first.total} comparison(s) "
        f"open; racing ({race.steps} step(s), {race.timed_s:.0f} s) ends with {final.tied} of {final.total} open "
        f"({decided.stopped})")


def _retime(run: Run, cases: list, left: float, n: int) -> dict:
    """Time the open cases again, every timed configuration of theirs of one size and view in the same rounds
    (the modes their first pass timed, and the calibration draw; `n` rounds with the first pass's batch and
    lead-in frames), until the `left` seconds of timed frames are spent: {(width, height, view, batch):
    racing.Drawn}."""
    timed: dict = {}
    for r in run.store.rows:
        if not r.timing.placed:
            timed.setdefault(r.case, []).append(r)
    groups: dict = {}
    for key in cases:
        for r in timed.get(tuple(key), []):
            groups.setdefault((r.width, r.height, r.view, r.timing.batch), []).append(r)
    race = replace(run.config.plan, min_rounds=1, max_rounds=n, budget=left)
    jobs, members = [], {}  # a size and view whose rows differ in batch (a resumed run's) are timed apart
    for (w, h, view, batch), rows in groups.items():
        held = max(max(len(r.timing.samples_ms), len(r.timing.calibration_samples_ms)) for r in rows)
        plan = within_row(race, batch, held)
        if plan is None:  # rows that hold all the frames a row may are timed no more
            continue
        job = job_of([(Case._make(r.case), r.mode) for r in rows], plan)
        by_key = {(r.case, r.mode): r for r in rows}
        ordered = [by_key[(tuple(c), m)] for c, m in job.members]
        last = ordered[-1].timing.calibration_lead_in
        like = (batch, (*(r.timing.lead_in for r in ordered), True if last is None else last))
        job = replace(job, plan=plan, target=None, like=like)
        jobs.append(job)
        members[job.key] = tuple((r.case, r.mode) for r in ordered)
    return {key: racing.Drawn(members[key], timing) for key, timing in time_cases(run, jobs, left).items()}
