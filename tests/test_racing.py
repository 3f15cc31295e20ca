"""Decisions and racing on a fake clock: configurations of known frame times, timed by the real timing code
(measure_interleaved) with bursty noise and a machine whose speed changes between cases, answered by the real
answer (bench.analysis.findings) and raced by the real race (bench.timing.racing).

The noise, as seen on this kind of machine (docs/MEASUREMENTS.md, look_alpha): each frame +-3% (normal, sd), 5% of
frames stalled by 30-50%, and every case timed at its own machine speed (x0.7 to x1.3: the drift between cases
that the calibration draw of each case's own rounds cancels). "Twice the noise bound" is a true gap of 6%.
"""
import math

import numpy as np
import pytest

from bench.timing import racing, rounds
from bench.timing import TimingPlan, measure_interleaved

from bench.analysis import findings
from reports import words
from bench.analysis import decisions
from bench.results.schema import case_key
from tests.typed import typed

NOISE, STALL_P, STALL = 0.03, 0.05, (1.3, 1.5)
CALIBRATION_MS = 8.0
#: The first pass of the quick sweep: min rounds, a small budget.
FIRST = TimingPlan(warmup=1, batch=2, budget=0.2, precision=0.02)


class Machine:
    """A fake clock and frames: a frame of `ms` takes ms x speed x noise, speed set per case."""

    def __init__(self, seed):
        self.rng = np.random.default_rng(seed)
        self.now = 0.0
        self.speed = 1.0

    def __call__(self):
        return self.now

    def frame(self, ms):
        def run():
            stall = self.rng.uniform(*STALL) if self.rng.random() < STALL_P else 1.0
            self.now += ms / 1e3 * self.speed * stall * max(0.5, 1 + self.rng.normal(0, NOISE))
        return run

    def case(self, vertex_ms, fragment_ms, plan, like=None):
        self.speed = self.rng.uniform(0.7, 1.3)
        frames = [self.frame(vertex_ms), self.frame(fragment_ms), self.frame(CALIBRATION_MS)]
        return measure_interleaved(frames, plan, clock=self, target=None if like else (1, 0), like=like)


#: level -> (fraction, triangles, {mode: (true frame ms, highlight SSIM)})
def levels(gap, level_gap=None):
    """25%: per-fragment reaches 0.9 at 10 ms, per-vertex does not; original: per-vertex reaches it at 10 x
    (1 + level_gap) ms (level_gap: gap unless given) and matches per-fragment's accuracy, per-fragment costs that x
    (1 + gap) ms."""
    slow = 10.0 * (1 + (gap if level_gap is None else level_gap))
    return {"25%": (0.25, 2500, {"vertex": (7.0, 0.80), "fragment": (10.0, 0.93)}),
            "original": (1.0, 10000, {"vertex": (slow, 0.96), "fragment": (slow * (1 + gap), 0.962)})}


#: The gap between the two levels (10,000 against 2,500 triangles) that stands twice the noise beyond the spread
#: between timing designs (decisions.DESIGN_SPREAD widens their interval by exp(+-0.05 ln 4), 7.2%): a gap of twice
#: the noise alone between levels is a tie by design now.
LEVEL_GAP = (1 + 2 * NOISE) * math.exp(decisions.DESIGN_SPREAD * math.log(10000 / 2500)) - 1


def _rows(lod, spec, view, timing):
    fraction, triangles, modes = spec
    out = []
    for index, mode in enumerate(("vertex", "fragment")):
        raw = rounds.raw_lists(timing, index)
        other = [s * 1e3 for s in timing.samples[1 - index]]
        ssim = modes[mode][1]
        out.append({"model": "fake", "lod": lod, "fraction": fraction, "mode": mode, "sampling": "1",
                    "samples": 1, "view": view, "width": 64, "height": 64, "triangles": triangles,
                    "batch": timing.batch, "lead_in": timing.lead_in[index], "calibration_lead_in": timing.lead_in[2],
                    "timing_stop": timing.stop, "precision_target": FIRST.precision, "rounds_raced": 0,
                    "ssim_ref": ssim, "flip_ref": 0.1, "ssim_highlight_ref": ssim,
                    "ssim_highlight_shading": 1.0 if mode == "fragment" else ssim, "ssim_highlight_geometry": 1.0,
                    "ssim_highlight_sampling": 1.0, **rounds.columns(raw, timing.batch, "", other), **raw.as_dict()})
    return out


def first_pass(machine, spec_by_level, views=3):
    rows = []
    for lod, spec in spec_by_level.items():
        times = spec[2]
        for v in range(views):
            rows += _rows(lod, spec, v, machine.case(times["vertex"][0], times["fragment"][0], FIRST))
    return {"rows": rows, "targets": [0.9], "reference": {}, "references": [], "regions": {}}


def retimer(machine, spec_by_level, doc):
    """Times cases again as the sweep does: `rounds` rounds with the first pass's batch and lead-in frames, none
    once the seconds left are spent."""
    first = {case_key(r): r for r in doc["rows"] if r["mode"] == "vertex"}

    def retime(cases, left, rounds):
        out, spent = {}, 0.0
        for key in cases:
            if spent >= left:
                break
            plan = TimingPlan(warmup=1, min_rounds=1, max_rounds=rounds, budget=left - spent)
            lod = key[1]
            times = spec_by_level[lod][2]
            row = first[key]
            like = (row["batch"], (row["lead_in"], row["lead_in"], row["calibration_lead_in"]))
            t = machine.case(times["vertex"][0], times["fragment"][0], plan, like=like)
            out[key] = t
            spent += t.timed_s
        return out
    return retime


def raced_answer(seed, gap, level_gap=None, budget=6.0):
    machine = Machine(seed)
    spec = levels(gap, level_gap)
    doc = first_pass(machine, spec)
    rows, record = racing.race(typed(doc), retimer(machine, spec, doc), racing.Race(budget))
    raced = typed(doc).updated(rows=tuple(rows), decisions=record)
    return raced.as_json(), words.answer_of(raced).as_json()["sizes"][0]


# Rates over 100 seeds of the simulated machine (about 0.1-0.25 s a seed): fewer seeds could not tell a 5% false
# decision rate from a larger one, so these two run in the full run only.
def _tie_outcome(seed: int) -> tuple[bool, bool]:
    """One seed of a true tie: (a winner was crowned, the sentences say a tie where none was)."""
    doc, size = raced_answer(seed, 0.0)
    target, question = size["targets"][0], size["per_sampling"][0]
    crowned = bool(target["decided"] or question["decision"] != "tied")
    said_a_tie = ("costs" not in question["sentence"] and "saves" not in question["sentence"]
                  and "no difference in time measurable" in question["sentence"] and "tied within" in target["status"])
    return crowned, crowned or said_a_tie


def _gap_outcome(seed: int) -> tuple[bool, bool]:
    """One seed of a gap of twice the noise between the modes, LEVEL_GAP between the levels: (the truly cheapest
    found and decided, the racing settled a tie)."""
    doc, size = raced_answer(seed, 2 * NOISE, LEVEL_GAP)
    target, question = size["targets"][0], size["per_sampling"][0]
    c = target["configuration"]
    found = (c["mode"], c["lod"]) == ("fragment", "25%") and bool(target["decided"]) \
        and question["decision"] == "faster"  # per-vertex saves (1 + gap) against per-fragment
    return found, doc["decisions"]["first_pass"]["tied"] > doc["decisions"]["final"]["tied"]


# Rates over 100 seeds of the simulated machine (about 0.1-0.25 s a seed): fewer seeds could not tell a 5% false
# decision rate from a larger one, so these two run in the full run only; each seed alone, in parallel worker
# processes (tests/seeds.py).
@pytest.mark.slow
def test_a_tie_is_never_crowned():
    # True gap 0: the pick of target 0.9 (per-fragment 25% against per-vertex original, different cases) and
    # the seed question (per-vertex against per-fragment at the original, one case) must be ties, never a
    # decided winner; the answer never says "costs" or "saves" for them.
    from tests.seeds import over_seeds
    outcomes = over_seeds(_tie_outcome, range(100))
    assert all(worded for _, worded in outcomes), [seed for seed, (_, worded) in enumerate(outcomes) if not worded]
    wrong = sum(crowned for crowned, _ in outcomes)
    assert wrong <= 5, f"{wrong} of 100 seeds crowned a winner where the true gap is 0"


@pytest.mark.slow
def test_racing_finds_the_cheapest_when_the_gap_is_twice_the_noise():
    from tests.seeds import over_seeds
    outcomes = over_seeds(_gap_outcome, range(100))
    found, settled = sum(f for f, _ in outcomes), sum(s for _, s in outcomes)
    assert found >= 95, f"the truly cheapest was found, decided, in {found} of 100 seeds"
    assert settled > 0  # the first pass alone does not decide them all: the racing does


def test_the_race_spends_no_more_than_its_budget_and_records_its_phases():
    machine = Machine(3)
    spec = levels(0.0)
    doc = first_pass(machine, spec)
    first = racing.timed_seconds(typed(doc).rows)
    rows, decided = racing.race(typed(doc), retimer(machine, spec, doc), racing.Race(first + 1.0))
    record = decided.as_json()
    assert racing.timed_seconds(rows) == pytest.approx(first + record["race"]["timed_s"])
    doc["rows"] = [r.as_record() for r in rows]
    assert record["first_pass"]["timed_s"] == pytest.approx(first)
    # The last step may overrun by at most one round (the budget is checked after each).
    one_round = max(sum(r["samples_ms"]) / r["rounds"] for r in doc["rows"]) / 1e3 * 3
    assert 1.0 <= record["race"]["timed_s"] <= 1.0 + one_round
    assert record["stopped"] == "timing budget spent"
    raced = {(c["lod"], c["view"]): c["rounds"] for c in record["race"]["cases"]}
    for r in doc["rows"]:
        assert r["rounds_raced"] == raced.get((r["lod"], r["view"]), 0)
        assert r["rounds"] == len(r["ratios"]) == len(r["calibration_ratios"])
        assert r["frames"] == len(r["samples_ms"]) == r["rounds"] * r["batch"]


def test_comparisons_use_per_round_ratios_within_a_case_and_calibration_across_cases():
    # Exact answers: per-round ratios of 1.1 in one case give 1.1 whatever the absolute times; across cases the
    # frames over the calibration draw, so a case timed at half the machine's speed compares as equal.
    a = decisions.Timed("a", {0: ("case", [1.0, 2.0, 3.0, 4.0, 5.0, 6.0])})
    b = decisions.Timed("b", {0: ("case", [1.1, 2.2, 3.3, 4.4, 5.5, 6.6])})
    assert decisions.compare(a, b)["ratio"] == pytest.approx(1.1)
    assert decisions.compare(a, b)["paired"] == 1
    c = decisions.Timed("c", {0: ("other", [2.0, 2.0, 2.2, 2.0, 2.0, 2.0])})
    d = decisions.Timed("d", {0: ("another", [2.0, 2.0, 2.0, 2.1, 2.0, 2.0])})
    same = decisions.compare(c, d)
    assert same["ratio"] == pytest.approx(1.0) and same["paired"] == 0
    verdict = decisions.decide([same])[0]
    assert verdict["decision"] == "tied" and verdict["ci"][0] <= 1.0 <= verdict["ci"][1]
    assert decisions.geometric_cost(decisions.Timed("e", {0: ("x", [4.0]), 1: ("y", [9.0])})) == pytest.approx(6.0)


def test_holm_steps_down_and_ties_what_follows_the_first_open_comparison():
    # Three comparisons: two far apart (decided), one within the noise (tied). Holm tests the clearest at
    # alpha/3, the next at alpha/2 and the last at alpha; every decided one's interval excludes 1 and the tie's
    # holds it.
    rng = np.random.default_rng(5)
    base = decisions.Timed("base", {0: ("p", 1 + 0.01 * rng.standard_normal(40))})
    far = decisions.Timed("far", {0: ("q", 1.5 + 0.01 * rng.standard_normal(40))})
    farther = decisions.Timed("farther", {0: ("r", 2.0 + 0.01 * rng.standard_normal(40))})
    near = decisions.Timed("near", {0: ("s", 1.0 + 0.01 * rng.standard_normal(40))})
    out = decisions.decide([decisions.compare(base, t) for t in (far, near, farther)])
    assert [v["decision"] for v in out] == ["slower", "tied", "slower"]
    assert sorted(v["level"] for v in out) == pytest.approx([1 - 0.05, 1 - 0.05 / 2, 1 - 0.05 / 3])
    assert out[0]["ci"][0] > 1 and out[2]["ci"][0] > 1 and out[1]["ci"][0] <= 1 <= out[1]["ci"][1]
    assert math.isfinite(out[1]["bound"]) and out[1]["bound"] > 0
