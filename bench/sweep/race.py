"""Racing through GL: the answer's open comparisons get the run's remaining timing budget (bench.timing.racing),
each case timed again as the first pass prepared it."""
from __future__ import annotations

from collections import namedtuple
from contextlib import ExitStack
from dataclasses import replace

from reports.schema import CASE
from shading import Renderer
from shading import calibration as calibration_draw

from ..timing import measure_interleaved, racing
from .cases import _gpu_note, case_frames
from .plan import Run

#: A case's key (reports.schema.CASE) by name.
Case = namedtuple("Case", CASE)


def _race(run: Run) -> None:
    """The answer's open comparisons get the rest of the run's timing budget (bench.timing.racing); each case is timed
    again as the first pass prepared it, and the seconds count as timed (and untimed) frames."""
    store, log = run.store, run.log
    budget = store.results.timing_plan.total_budget

    def retime(cases, left, n):
        return _retime(run, cases, left, n)
    rows, decided = racing.race(store.results, retime, racing.Race(budget, _gpu_note(run.gl.renderer)),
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
    """Time each case again (vertex, fragment and the calibration draw, `n` rounds with the case's own batch and
    lead-in frames), in order, until the `left` seconds of timed frames are spent; one renderer per size and
    sampling, one upload per level, as the first pass had."""
    gl, sweep, config = run.gl, run.sweep, run.config
    rows = {r.case: r for r in run.store.rows if r.mode == "vertex"}
    frag = {r.case: r for r in run.store.rows if r.mode == "fragment"}
    levels = {lv.label: lv for lv in sweep.levels}
    by_sampling = {s.name: s for s in sweep.samplings}
    out: dict = {}
    gpu_time = not _gpu_note(gl.renderer)
    # Cases of one size, sampling and level together (one renderer, one upload), the groups in the order the
    # race gave (it turns who goes first each step, so that a budget spent mid-step does not starve one group).
    def together(c: Case) -> tuple:
        return c.width, c.height, c.sampling, c.lod
    group: dict = {}
    for c in map(Case._make, cases):
        group.setdefault(together(c), len(group))
    order = sorted(map(Case._make, cases), key=lambda c: group[together(c)])
    with ExitStack() as stack:
        held: dict = {}
        for c in order:
            key = tuple(c)
            budget = left - sum(t.timed_s for t in out.values())
            if budget <= 0 or key not in rows:
                continue
            size = (c.width, c.height)
            calibration = _held(stack, held, "calibration", size, lambda: calibration_draw.Calibration(gl, size))
            renderer = _held(stack, held, "renderer", (size, c.sampling), lambda: Renderer(
                gl, sweep.scene.with_resolution(*size), size, by_sampling[c.sampling]))
            mesh = _held(stack, held, "mesh", (size, c.sampling, c.lod),
                         lambda: renderer.upload(levels[c.lod].model, sweep.bounds))
            frames = case_frames(renderer, mesh, c.view, calibration, gpu_time)
            v, f = rows[key].timing, frag[key].timing
            like = (v.batch, (v.lead_in, f.lead_in, True if v.calibration_lead_in is None else v.calibration_lead_in))
            race_plan = replace(config.plan, min_rounds=1, max_rounds=n, budget=budget)
            out[key] = measure_interleaved(frames, race_plan, clock=config.clock, target=None, like=like)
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
