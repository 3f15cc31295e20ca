"""Issue 27: time what the answer depends on. On made-up results with known answers (no GL): which configurations
the answer depends on (bench.analysis.dependence), a chain that breaks the level rule timed whole, placed configurations
never raced and never decided on, the answer's words for them, the crossover search's bisection on a made-up
accuracy curve; and, on the fake clock of tests/test_racing.py, the false-decision rate with placed decoys beside
the timed configurations."""
from __future__ import annotations

import math

import numpy as np
import pytest

from bench.sweep.search import SEARCH_PRECISION, bisect
from bench.timing import racing, rounds
from bench.analysis import findings
from reports import words
from bench.analysis.dependence import depends_on
from tests import test_racing as fake
from tests.typed import typed


def said(part) -> str:
    """A said target's whole text: its first sentence and its details."""
    return " ".join((part.sentence, *part.details))


def placed_rows(lod, fraction, triangles, mode, ssim, ms, sampling="1", views=3, **accuracy):
    """A configuration's rows as the accuracy pass leaves them: pictures measured, frame time a probe."""
    return [{"model": "m", "lod": lod, "fraction": fraction, "triangles": triangles, "mode": mode,
             "sampling": sampling, "samples": 1 if sampling == "1" else 4, "view": v, "width": 64, "height": 64,
             "ssim_ref": ssim, "ssim_highlight_ref": ssim, "flip_ref": math.nan, "ssim_pair": ssim,
             "ssim_highlight_shading": 1.0 if mode == "fragment" else ssim, "ssim_highlight_geometry": 1.0,
             "ssim_highlight_sampling": 1.0, **accuracy, **rounds.placed([ms, ms], "")} for v in range(views)]


def results(chains: dict, targets=(0.9,)):
    """Results of made-up chains: {(mode, sampling): [(lod, fraction, triangles, ssim, probe ms), ...]}."""
    rows = [r for (mode, sampling), levels in chains.items() for lod, fraction, tri, ssim, ms in levels
            for r in placed_rows(lod, fraction, tri, mode, ssim, ms, sampling)]
    return typed({"model": "m", "targets": list(targets), "rows": rows})


# Levels 5% to x16 of a model of 10,000 triangles; frame time grows with the triangles, accuracy too.
VERTEX = [("5%", 0.05, 500, 0.50, 2.0), ("25%", 0.25, 2500, 0.80, 4.0), ("original", 1.0, 10000, 0.91, 10.0),
          ("x4", 4.0, 40000, 0.955, 40.0), ("x16", 16.0, 160000, 0.97, 160.0)]
FRAGMENT = [("5%", 0.05, 500, 0.70, 3.0), ("25%", 0.25, 2500, 0.93, 6.0), ("original", 1.0, 10000, 0.96, 15.0),
            ("x4", 4.0, 40000, 0.965, 60.0), ("x16", 16.0, 160000, 0.97, 240.0)]


def test_the_answer_depends_on_each_chains_cheapest_level_that_reaches_a_target_and_the_seed_pair():
    found = depends_on(results({("vertex", "1"): VERTEX, ("fragment", "1"): FRAGMENT}, targets=(0.9, 0.95)))
    timed = {(m, lod) for m, lod, *_ in found.timed}
    # 0.9: vertex at the original (0.91), fragment at 25% (0.93); 0.95: vertex x4, fragment original; the seed
    # question: fragment at the original (0.96) against the cheapest vertex within 0.005 of it (x4, 0.955).
    assert timed == {("vertex", "original"), ("fragment", "25%"), ("vertex", "x4"), ("fragment", "original")}
    assert all(ch.held for ch in found.chains)
    assert not any(lod == "x16" for _, lod in timed)  # 16 times the triangles: placed, not timed
    assert "the cheapest of its mode and sampling that reaches 0.9" in found.reasons(("vertex", "original", "1", 64,
                                                                                      64))


def test_a_chain_whose_cost_does_not_grow_with_the_level_is_timed_whole():
    broken = [(lod, f, tri, ssim, {"25%": 4.0, "original": 10.0, "x4": 5.0}.get(lod, ms))
              for lod, f, tri, ssim, ms in VERTEX]  # x4's probe half the coarser original's
    found = depends_on(results({("vertex", "1"): broken, ("fragment", "1"): FRAGMENT}))
    chain = next(ch for ch in found.chains if ch.mode == "vertex")
    assert not chain.held and "x4" in chain.broken and "original" in chain.broken
    assert {lod for m, lod, *_ in found.timed if m == "vertex"} == {lod for lod, *_ in VERTEX}  # every level
    assert all(ch.held for ch in found.chains if ch.mode == "fragment")


def test_a_configuration_that_could_tie_with_a_pick_is_timed():
    # Fragment at the original reaches 0.9 too, and its probe (11 ms) is within 25% of vertex original's (10 ms).
    close = [(lod, f, tri, ssim, 11.0 if lod == "original" else ms) for lod, f, tri, ssim, ms in FRAGMENT]
    close = [(lod, f, tri, 0.85 if lod == "25%" else ssim, ms) for lod, f, tri, ssim, ms in close]
    found = depends_on(results({("vertex", "1"): VERTEX, ("fragment", "1"): close}))
    assert any("could tie" in why for why in found.reasons(("fragment", "original", "1", 64, 64))) or \
        ("fragment", "original", "1", 64, 64) in found.timed


def test_a_candidate_far_slower_by_its_probe_is_placed_not_timed():
    # Target 0.93: per-fragment reaches it at 25% (probe 6 ms), per-vertex first at x4 (40 ms, 6.7x: at least
    # FAR_MARGIN, 3x): placed. The seed question's match (per-vertex x16, 0.97 against per-fragment original's
    # 0.96) is timed whatever its probe: its cost is the question.
    from bench.analysis.dependence import FAR_MARGIN
    vertex = [(lod, f, tri, {"x4": 0.94}.get(lod, ssim), ms) for lod, f, tri, ssim, ms in VERTEX]
    found = depends_on(results({("vertex", "1"): vertex, ("fragment", "1"): FRAGMENT}, targets=(0.93,)))
    timed = {(m, lod) for m, lod, *_ in found.timed}
    assert 40.0 / 6.0 >= FAR_MARGIN and ("vertex", "x4") not in timed
    assert timed == {("fragment", "25%"), ("fragment", "original"), ("vertex", "x16")}
    assert found.reasons(("vertex", "x16", "1", 64, 64)) == ["the seed question: the cheapest per-vertex level "
                                                             "that matches it"]


def _timed_and_placed(seed=3):
    """A fake first pass (tests/test_racing.py: known frame times, noise, drift) of levels 25% and original, and
    a placed x4 level that reaches every target: the answer's family is the timed ones."""
    machine = fake.Machine(seed)
    spec = fake.levels(0.0)
    doc = fake.first_pass(machine, spec)
    for mode, ssim, ms in (("vertex", 0.97, 40.0), ("fragment", 0.97, 60.0)):
        doc["rows"] += [{**r, "model": "fake", "width": 64, "height": 64}
                        for r in placed_rows("x4", 4.0, 40000, mode, ssim, ms)]
    return machine, spec, doc


def test_a_placed_configuration_gets_no_racing_rounds_and_is_slower_by_the_level_rule():
    machine, spec, doc = _timed_and_placed()
    asked = []

    def retime(cases, left, n):
        asked.extend(cases)
        return fake.retimer(machine, spec, doc)(cases, left, n)
    rows, decided = racing.race(typed(doc), retime, racing.Race(racing.timed_seconds(typed(doc).rows) + 6.0))
    assert not any(key[1] == "x4" for key in asked)  # never raced
    placed = [r for r in rows if r.lod == "x4"]
    assert placed and all(r.timing.rounds_raced == 0 and r.timing.timing_stop == "placed" for r in placed)
    answer = words.answer_of(typed({**doc, "rows": [r.as_record() for r in rows]}))
    t = answer.sizes[0].targets[0]
    assert t.reached and all(c.lod == "x4" for c in t.by_level_rule) and len(t.by_level_rule) == 2
    assert all(v.lod != "x4" for v in t.comparisons)  # no claim decided on a probe
    assert "were placed, not timed: slower by the level rule" in said(t)


def test_a_placed_configuration_far_above_the_pick_is_slower_by_its_probe_frames_and_nothing_is_decided_on_it():
    # Per-vertex with 4x MSAA at x4 reaches 0.9 (no timed level of its chain does: the level rule cannot say
    # it), placed by a 1000 ms probe, 100x the pick's 10 ms: slower by its probe frames (PROBE_SLOWER, 2x), in
    # slower_by_probe and as the other mode's cheapest only where no timed one of that mode reaches it.
    machine, spec, doc = _timed_and_placed()
    doc["rows"] += [{**r, "model": "fake", "width": 64, "height": 64}
                    for r in placed_rows("x4", 4.0, 40000, "vertex", 0.97, 1000.0, sampling="msaa4")]
    t = words.answer_of(typed(doc)).sizes[0].targets[0]
    assert t.reached and t.status != "by probe frames, not decided"
    assert all(v.sampling != "msaa4" for v in t.comparisons)
    (far,) = t.slower_by_probe
    assert (far.mode, far.lod, far.sampling, far.decision) == ("vertex", "x4", "msaa4", "not timed")
    assert far.ratio == pytest.approx(1000.0 / t.configuration.frame_ms) and far.ratio > 50
    assert "slower by their probe frames, at least 2x the pick's frame time" in said(t)
    assert t.other_mode.decision != "not timed"  # per-vertex at the original is timed and reaches it
    # One that is not far (its probe 1.5x the pick's) leaves the claim open: said by probe frames, not decided.
    doc["rows"] += [{**r, "model": "fake", "width": 64, "height": 64}
                    for r in placed_rows("x4", 4.0, 40000, "fragment", 0.97, 1.5 * t.configuration.frame_ms,
                                         sampling="msaa4")]
    t = words.answer_of(typed(doc)).sizes[0].targets[0]
    assert t.status == "by probe frames, not decided" and not t.comparisons


def test_the_other_modes_cheapest_may_be_one_slower_by_its_probe_frames():
    # Per-vertex at the original made short of 0.9: the only per-vertex configuration that reaches it is the
    # placed x4 (40 ms, 4x the pick's 10 ms), the other mode's cheapest, said slower by its probe frames.
    _, _, doc = _timed_and_placed()
    for r in doc["rows"]:
        if r["lod"] == "original" and r["mode"] == "vertex":
            r["ssim_highlight_ref"] = 0.85
    t = words.answer_of(typed(doc)).sizes[0].targets[0]
    o = t.other_mode
    assert (o.mode, o.lod, o.decision) == ("vertex", "x4", "not timed") and o.ratio > 2
    assert "The cheapest per-vertex is level x4 with 1 sample a pixel, about 40 ms a frame by probe frames" in said(t)
    assert said(t).endswith("slower by probe frames (placed, not timed).")


def test_the_other_modes_cheapest_is_the_cheapest_of_timed_and_far_placed_alike():
    # Per-vertex at the original timed at 100 ms (10x the 25% per-fragment pick's 10 ms; per-fragment there 40 ms)
    # and a placed per-vertex
    # with 4x MSAA at x4 by a 30 ms probe (3x: far, PROBE_SLOWER 2x): the other mode's cheapest is the placed one,
    # said by its probe frames; the sentence lists the far ones by name and ratio.
    machine = fake.Machine(3)
    spec = fake.levels(0.0)
    spec["original"][2].update(vertex=(100.0, 0.96), fragment=(40.0, 0.962))
    doc = fake.first_pass(machine, spec)
    doc["rows"] += [{**r, "model": "fake", "width": 64, "height": 64}
                    for r in placed_rows("x4", 4.0, 40000, "vertex", 0.97, 30.0, sampling="msaa4")]
    t = words.answer_of(typed(doc)).sizes[0].targets[0]
    assert (t.configuration.mode, t.configuration.lod, t.configuration.placed) == ("fragment", "25%", False)
    o = t.other_mode
    assert (o.mode, o.lod, o.sampling, o.decision, o.config.placed) == ("vertex", "x4", "msaa4", "not timed", True)
    assert o.ratio == pytest.approx(30.0 / t.configuration.frame_ms)
    assert any(v.mode == "vertex" and v.lod == "original" and v.ratio > 5 for v in t.comparisons)
    assert f"(per-vertex at level x4 with 4x MSAA: {o.ratio:.3g}x)" in said(t), t.sentence


def test_a_placed_configurations_frame_time_is_said_by_its_probe_frames_not_as_an_interval():
    (v,) = [r for r in findings.configurations(results({("vertex", "1"): VERTEX[:1]})) if r.mode == "vertex"]
    picked = findings._picked(v)
    assert picked.placed and words.ms_interval(picked) == "about 2 ms by probe frames"
    assert findings.Picked.read(picked.as_json()) == picked and picked.as_json()["placed"] is True
    timed = findings.Picked.read({**picked.as_json(), "placed": False})
    assert words.ms_interval(timed).startswith("2.00 ms [") and "placed" not in timed.as_json()
    assert words.ms_cell(picked) == "about 2 (probe)" and words.ms_range(picked) == "placed: by probe frames"


def test_a_region_whose_cheapest_is_placed_is_said_by_probe_frames_not_decided():
    rows = []
    for (mode, levels) in (("vertex", VERTEX), ("fragment", FRAGMENT)):
        for lod, f, tri, ssim, ms in levels:
            region = {"lamp": {"ssim_highlight_ref": 0.95 if lod == "5%" else 0.99, "ssim_highlight_shading": 1.0,
                               "pixels": 10, "highlight_pixels": 5, "note": ""}}
            rows += [dict(r, regions=region) for r in placed_rows(lod, f, tri, mode, ssim, ms)]
    doc = {"model": "m", "targets": [0.9], "rows": rows}
    answer = words.answer_of(typed(doc))
    (lamp,) = answer.sizes[0].regions
    assert lamp.targets[0].status == "by probe frames, not decided" and not lamp.targets[0].comparisons
    assert "nothing decided" in said(lamp.targets[0]) and "5%" in lamp.targets[0].sentence


@pytest.mark.parametrize("crossing", [1.37, 2.71, 3.9])
def test_the_search_finds_a_known_crossover_within_its_bracket(crossing):
    """A made-up accuracy curve along per-vertex's levels, rising with log(triangles) and crossing the goal at
    `crossing` times the original's: the bisection from the grid's bracket (original, x4) ends with a bracket
    within SEARCH_PRECISION that holds the crossing, the upper level reaching the goal, the lower not."""
    goal = 0.95

    def accuracy(fraction):
        return goal + 0.02 * math.log(fraction / crossing)

    def measure(fraction):
        return f"x{fraction:g}", int(round(10000 * fraction)), accuracy(fraction)
    tried, low, high = bisect(("original", 1.0, 10000), ("x4", 4.0, 40000), goal, measure)
    assert high[2] <= low[2] * SEARCH_PRECISION and low[2] / 10000 <= crossing <= high[2] / 10000
    assert accuracy(high[1]) >= goal > accuracy(low[1]) and 2 <= len(tried) <= 5


def _crowned_beside_decoys(seed: int) -> bool:
    """One seed of test_placed_decoys_leave_the_false_decision_rate_of_a_tie_unchanged: a winner was crowned."""
    machine, spec, doc = _timed_and_placed(seed)
    rows, record = racing.race(typed(doc), fake.retimer(machine, spec, doc), racing.Race(6.0))
    size = words.answer_of(typed({**doc, "rows": [r.as_record() for r in rows]})).sizes[0]
    target, question = size.targets[0], size.per_sampling[0]
    return bool(target.decided) or question.decision not in ("tied", None)


@pytest.mark.slow
def test_placed_decoys_leave_the_false_decision_rate_of_a_tie_unchanged():
    """tests/test_racing.py's 100 seeds of a true tie, each with a placed x4 level beside the timed ones: the pick
    of 0.9 and the seed question are never crowned in more than 5 seeds, as without decoys (each seed alone, in
    parallel worker processes: tests/seeds.py)."""
    from tests.seeds import over_seeds
    wrong = sum(over_seeds(_crowned_beside_decoys, range(100)))
    assert wrong <= 5, f"{wrong} of 100 seeds crowned a winner where the true gap is 0"


def test_a_placed_rows_probe_frames_are_not_counted_as_timed_seconds():
    # The race's budget and the log's "first pass (N s)" count timed frames only: a placed row's samples_ms are
    # its probe frames (accuracy pass), 2 x 10 ms here, and a run of placed rows only has timed nothing.
    placed = results({("vertex", "1"): VERTEX}).rows
    assert sum(sum(r.timing.samples_ms) for r in placed) == pytest.approx(sum(2 * ms for *_, ms in VERTEX) * 3)
    assert racing.timed_seconds(placed) == 0.0


def test_probe_frames_are_the_warm_frame_alone_for_a_long_frame_and_more_for_a_short_one():
    from bench.sweep.cases import PROBE_ALONE, probe

    class Clock:
        def __init__(self, frame_s):
            self.now, self.frame_s = 0.0, frame_s

        def __call__(self):
            return self.now

        def frame(self):
            self.now += self.frame_s
    slow = Clock(PROBE_ALONE * 2)
    frames, spent = probe(slow.frame, slow)
    assert frames == [pytest.approx(PROBE_ALONE * 2)] and spent == pytest.approx(PROBE_ALONE * 2)
    fast = Clock(0.01)
    frames, spent = probe(fast.frame, fast)
    assert len(frames) == 3 and spent == pytest.approx(0.04)
    assert len(probe(fast.frame, fast, more=False)[0]) == 1
    assert np.all(np.isfinite(frames))


def test_a_crossover_whose_bracket_ends_are_made_two_ways_says_so():
    # The ladder's methods (results.json `ladder`): a searched level decimated from the next power against the
    # grid's subdivided power of 4, or the original mesh, are two recipes; two searched levels are one.
    from bench.analysis.findings import _recipes
    methods = {"x4": "midpoint", "x4.36": "midpoint x16, then decimated to x4.36", "original": "original",
               "x8": "midpoint x16, then decimated to x8", "40%": "meshoptimizer"}
    assert _recipes("x4", "x4.36", methods) == ("x4.36 is midpoint x16, then decimated to x4.36, and x4 is "
                                                "midpoint subdivision")
    assert _recipes("40%", "original", methods) == \
        "original is the original mesh, and 40% is decimated by meshoptimizer"
    assert _recipes("x4.36", "x8", methods) is None and _recipes("x4", "unknown", methods) is None
