"""Racing through GL: the answer's open comparisons get the run's remaining timing budget (bench.timing.racing),
each case timed again as the first pass timed it (the same modes, batch and lead-in frames: bench.sweep.timed)."""
from __future__ import annotations

from dataclasses import replace

from ..timing import racing
from .cases import gpu_note
from .plan import Run
from .timed import Case, TimingJob, time_cases, within_row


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
    """Time each case again (the modes its first pass timed and the calibration draw, `n` rounds with the case's
    own batch and lead-in frames), in order, until the `left` seconds of timed frames are spent."""
    timed: dict = {}
    for r in run.store.rows:
        if not r.timing.placed:
            timed.setdefault(r.case, []).append(r)
    jobs = []
    for key in cases:
        rows = sorted(timed.get(tuple(key), []), key=lambda r: r.mode != "vertex")
        if not rows:
            continue
        t = rows[0].timing
        calibration_lead_in = True if t.calibration_lead_in is None else t.calibration_lead_in
        like = (t.batch, (*(r.timing.lead_in for r in rows), calibration_lead_in))
        held = max(max(len(r.timing.samples_ms), len(r.timing.calibration_samples_ms)) for r in rows)
        plan = within_row(replace(run.config.plan, min_rounds=1, max_rounds=n, budget=left), t.batch, held)
        if plan is not None:  # a case whose rows hold all the frames a row may is timed no more
            jobs.append(TimingJob(Case._make(key), tuple(r.mode for r in rows), plan, None, like))
    return time_cases(run, jobs, left)
