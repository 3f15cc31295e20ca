"""Racing: after the first pass, the run's remaining timing budget goes to the cases that the answer's open
comparisons rest on, a few rounds at a time, round robin, until every comparison is decided or the budget is
spent (docs/METHOD.md, Racing and looks). Knows nothing of GL: the sweep passes a `retime` that times cases again as
they were prepared, and tests pass one on a fake clock.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from bench.analysis import findings
from bench.analysis import decisions
from bench.analysis.answer import Counts
from bench.results.document import Decisions, Phase, RacedCase, RaceRecord, Results, Tally
from bench.results.rows import CaseRow
from bench.results.schema import CASE

from . import rounds
from .interleaved import MIN_ROUNDS, Interleaved

#: Rounds an open case gets in the first step of the race (the fewest with a 95% interval of their own); each
#: step doubles it, so that the looks at the answer (each spends some of its error rate: decisions.look_alpha)
#: grow with the logarithm of the rounds, not with the rounds.
RACE_ROUNDS = MIN_ROUNDS

#: retime(cases, seconds left, rounds) -> {key: Drawn (the sweep: every timed configuration of the open cases of
#: one size and view in the same rounds) or Interleaved (one case's vertex, fragment and calibration frames, key
#: the case's key)}: times them in order, `rounds` rounds each, and none once the seconds of timed frames given
#: are spent (a timing stops after the round that spends them).
Retime = Callable[[list, float, int], dict]


@dataclass(frozen=True)
class Drawn:
    """Configurations drawn in the same rounds: members[i] the (case key, mode) of frame i of the timing, the
    calibration draw after them."""

    members: tuple
    timing: Interleaved


@dataclass(frozen=True)
class Race:
    """What the race may spend: the run's budget of timed frames (seconds; first pass included) and the GPU note
    of the rows' GPU columns."""

    total_budget: float
    gpu_note: str = ""


def timed_seconds(rows: list[CaseRow]) -> float:
    """Seconds of timed frames the rows hold: every mode's frames and each round's calibration frames once (a
    round known by its calibration frames: bench.results.rows.Timing.round_keys; rows without them, each case's
    calibration frames once); a placed row's probe frames are the accuracy pass's, not timed ones."""
    seen, total = set(), 0.0
    for r in rows:
        if r.timing.placed:
            continue
        total += sum(r.timing.samples_ms)
        keys = r.timing.round_keys
        for key in keys or ((r.case,) if r.case not in seen else ()):
            if key not in seen:
                seen.add(key)
                total += sum(key[0]) if keys else sum(r.timing.calibration_samples_ms)  # key: (frames, nth)
    return total / 1e3


def _tally(results: Results, rows: list[CaseRow], looks: int) -> Counts:
    """The typed answer's decisions at this look (bench.analysis.decisions.look_alpha), over these rows: how many are
    decided and tied, and the cases the open ones rest on."""
    found = findings.answer(results.with_rows(rows), looks=looks)
    return found.decisions or Counts(0, 0, ())


def race(results: Results, retime: Retime, plan: Race, *, save: Callable[[list], None] = lambda rows: None,
         log: Callable[[str], None] = lambda message: None) -> tuple[list[CaseRow], Decisions]:
    """Give the open cases of the run's rows (`results`: its document after the first pass) more rounds until
    the answer decides every comparison or the budget is spent; `save(rows)` is called after each step with the
    rows as they stand (each raced case's rows replaced by its pooled ones). Returns the rows and what was
    decided: the decided and tied comparisons after the first pass and at the end, the timed seconds of each
    phase, the steps, how many rounds each raced case got, and why the race stopped."""
    rows = list(results.rows)
    first_s = timed_seconds(rows)
    tally = first = _tally(results, rows, 0)
    raced: dict = {}
    steps, race_s, untimed_s, offset = 0, 0.0, 0.0, 0
    while tally.open_cases and first_s + race_s < plan.total_budget:
        cases = list(tally.open_cases)
        cases = cases[offset % len(cases):] + cases[:offset % len(cases)]  # who goes first turns each step
        timings = retime(cases, plan.total_budget - first_s - race_s, RACE_ROUNDS * 2 ** steps)
        if not timings:
            break
        for key, drawn in timings.items():
            timing = drawn.timing if isinstance(drawn, Drawn) else drawn
            members = drawn.members if isinstance(drawn, Drawn) else None
            _pool(rows, key, timing, plan.gpu_note, members)
            for case in dict.fromkeys(c for c, _ in members) if members else (key,):
                raced[case] = raced.get(case, 0) + len(timing.rounds)
            race_s += timing.timed_s
            untimed_s += timing.untimed_s
        steps, offset = steps + 1, offset + len(timings)
        save(rows)
        tally = _tally(results, rows, steps)
        log(f"race step {steps}: {len(timings)} case(s) timed again, {tally.tied} comparison(s) still open, "
            f"{first_s + race_s:.0f} s of the {plan.total_budget:g} s timing budget spent")
    stopped = ("every comparison decided" if not tally.open_cases else
               "timing budget spent" if first_s + race_s >= plan.total_budget else "nothing left to time")
    decided = Decisions(
        looks=steps, alpha=decisions.look_alpha(steps),
        first_pass=Phase(decided=first.decided, tied=first.tied, timed_s=first_s),
        race=RaceRecord(steps=steps, timed_s=race_s, untimed_s=untimed_s, first_step_rounds=RACE_ROUNDS,
                        cases=tuple(RacedCase(**dict(zip(CASE, key)), rounds=n) for key, n in raced.items())),
        final=Tally(decided=tally.decided, tied=tally.tied), total_budget=plan.total_budget, stopped=stopped)
    return rows, decided


def _pool(rows: list[CaseRow], key: tuple, timing: Interleaved, gpu_note: str, members=None) -> None:
    """Replace the timed rows of the timing's frames in the list by the rows with its rounds appended: `members`
    the (case key, mode) of each frame; None: the frames are case `key`'s timed rows, vertex first (a case timed
    alone; a placed one is not timed)."""
    if members is not None:
        where = {(r.case, r.mode): i for i, r in enumerate(rows) if not r.timing.placed}
        at = [where[m] for m in members]
    else:
        at = sorted((i for i, r in enumerate(rows) if r.case == key and not r.timing.placed),
                    key=lambda i: rows[i].mode != "vertex")
    for i, row in zip(at, rounds.pooled([rows[i] for i in at], timing, gpu_note, members)):
        rows[i] = row
