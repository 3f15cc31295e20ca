"""Every configuration of a size and view in the same rounds (docs/METHOD.md, Rounds and the first pass), on a fake clock: the rotating
order, every configuration in each round, rows paired on the rounds they share (a round known by its
calibration frames), each round's calibration counted once, and the race adding rounds to the open
comparisons' configurations together."""
import numpy as np
import pytest

from bench.sweep.timed import Case, job_of
from bench.timing import TimingPlan, measure_interleaved, racing, rounds
from bench.timing.interleaved import rotation
from bench.analysis import decisions, findings as analysis
from tests.typed import typed

CALIBRATION_MS = 8.0


class Clock:
    """A fake clock whose frames add their milliseconds (times a speed and a little noise) and record their
    names in the order drawn."""

    def __init__(self, seed=0, noise=0.0):
        self.now, self.calls, self.speed = 0.0, [], 1.0
        self.rng, self.noise = np.random.default_rng(seed), noise

    def __call__(self):
        return self.now

    def frame(self, name, ms):
        def run():
            self.calls.append(name)
            self.now += ms / 1e3 * self.speed * (1 + self.noise * self.rng.standard_normal())
        return run


def test_rounds_rotate_so_that_round_k_starts_at_frame_k_mod_n():
    assert rotation(3, 0, True) == [0, 1, 2] and rotation(3, 1, True) == [1, 2, 0]
    assert rotation(3, 5, True) == [2, 0, 1] and rotation(3, 5, False) == [0, 1, 2]
    clock = Clock()
    frames = [clock.frame(n, 30.0) for n in "abc"]  # 30 ms: no lead-in frames (lead_in_below 20 ms)
    plan = TimingPlan(warmup=0, batch=2, budget=100.0, min_rounds=3, max_rounds=3)
    out = measure_interleaved(frames, plan, clock=clock, target=None, rotate=True)
    # no warm-up, so the plan's batch of 2 and lead-ins for all (as for fast frames): each batch one untimed
    # lead-in frame, then two timed ones
    assert "".join(clock.calls) == "aaabbbccc" + "bbbcccaaa" + "cccaaabbb"
    assert [len(s) for s in out.samples] == [6, 6, 6] and len(out.rounds) == 3
    assert all(len(r) == 3 for r in out.rounds)  # each round's medians in frame order, whatever the order drawn


def test_a_job_holds_every_configuration_of_its_size_and_view_with_each_cases_target_and_budget():
    def case(lod, sampling):
        return Case("m", lod, sampling, 1, 0, 64, 36)
    members = [(case("5%", "1"), "fragment"), (case("original", "1"), "vertex"), (case("5%", "1"), "vertex"),
               (case("original", "msaa4"), "fragment")]
    job = job_of(members, TimingPlan(budget=0.5))
    assert [(c.lod, c.sampling, m) for c, m in job.members] == [
        ("5%", "1", "vertex"), ("5%", "1", "fragment"), ("original", "1", "vertex"), ("original", "msaa4", "fragment")]
    # the 5% case's cost ratio (fragment 1 over vertex 0); the others' frame over the calibration draw (frame 4)
    assert job.target == ((1, 0), (2, 4), (3, 4))
    assert job.plan.budget == pytest.approx(1.5)  # three cases, 0.5 s each
    assert job.key == (64, 36, 0)


def _row(lod, mode, view, raw, timing, index, other):
    return {"model": "fake", "lod": lod, "fraction": {"5%": 0.05, "original": 1.0}[lod], "mode": mode,
            "sampling": "1", "samples": 1, "view": view, "width": 64, "height": 36,
            "triangles": {"5%": 500, "original": 10000}[lod], "batch": timing.batch, "lead_in": timing.lead_in[index],
            "calibration_lead_in": timing.lead_in[-1], "timing_stop": timing.stop, "precision_target": 0.02,
            "rounds_raced": 0, "ssim_ref": 0.95, "flip_ref": 0.1,
            "ssim_highlight_ref": {("5%", "vertex"): 0.8, ("5%", "fragment"): 0.93, ("original", "vertex"): 0.96,
                                   ("original", "fragment"): 0.97}[(lod, mode)],
            "ssim_highlight_shading": 1.0, "ssim_highlight_geometry": 1.0, "ssim_highlight_sampling": 1.0,
            **rounds.columns(raw, timing.batch, "", other), **raw.as_dict()}


TIMES = {("5%", "vertex"): 7.0, ("5%", "fragment"): 10.0, ("original", "vertex"): 10.1,
         ("original", "fragment"): 21.0}
MEMBERS = tuple(TIMES)  # (lod, mode), by case then vertex first


def _group(clock, view, plan, like=None):
    """One size and view: the four configurations and the calibration draw in the same rounds, rotating."""
    clock.speed = clock.rng.uniform(0.7, 1.3)  # the machine's speed differs from one group to the next
    frames = [clock.frame(m, ms) for m, ms in TIMES.items()] + [clock.frame("calibration", CALIBRATION_MS)]
    return measure_interleaved(frames, plan, clock=clock, target=None, like=like, rotate=True)


def _first_pass(clock, views=2):
    rows = []
    for v in range(views):
        t = _group(clock, v, TimingPlan(warmup=1, batch=2, budget=0.3))
        members = [(("fake", lod, "1", 1, v, 64, 36), mode) for lod, mode in MEMBERS]
        raws = rounds.drawn_raws(t, members)
        for i, (lod, mode) in enumerate(MEMBERS):
            other = rounds.partner(members, i)
            rows.append(_row(lod, mode, v, raws[i], t, i, raws[other].samples_ms))
    return {"rows": rows, "targets": [0.9], "reference": {}, "references": [], "regions": {}}


def test_rows_of_the_same_rounds_pair_round_by_round_and_their_calibration_counts_once():
    doc = typed(_first_pass(Clock(1, noise=0.02)))
    by = {(r.lod, r.mode, r.view): r for r in doc.rows}
    a, b = by[("5%", "fragment", 0)], by[("original", "vertex", 0)]
    assert a.timing.round_keys == b.timing.round_keys and len(a.timing.round_keys) == a.timing.rounds
    configs = {(c.lod, c.mode): c.timed for c in analysis.configurations(doc)}
    found = decisions.compare(configs[("5%", "fragment")], configs[("original", "vertex")])
    assert found["paired"] == 2  # both views paired: the two cases' rows were drawn in the same rounds
    # per view the median of the per-round log ratios (decisions._per_view, paired), then their mean: exp of it
    per_view = [np.median(np.log(np.asarray(by[("original", "vertex", v)].timing.calibration_ratios)
                                 / np.asarray(by[("5%", "fragment", v)].timing.calibration_ratios))) for v in (0, 1)]
    assert found["ratio"] == pytest.approx(float(np.exp(np.mean(per_view))))
    # timed seconds: every row's frames, and each round's calibration frames once (not once a case)
    frames = sum(sum(r.timing.samples_ms) for r in doc.rows)
    calibration = sum(sum(by[("5%", "vertex", v)].timing.calibration_samples_ms) for v in (0, 1))
    assert racing.timed_seconds(list(doc.rows)) == pytest.approx((frames + calibration) / 1e3)


def test_rows_pair_on_the_rounds_they_share_and_not_where_they_share_too_few():
    keys = [(float(k),) for k in range(10)]
    a = decisions.Timed("a", {0: ("x", [1.0] * 8, keys[:8])})
    b = decisions.Timed("b", {0: ("y", [1.5] * 8, keys[2:])})  # rounds 2-7 shared: six, paired on them
    assert decisions.compare(a, b)["paired"] == 1 and decisions.compare(a, b)["ratio"] == pytest.approx(1.5)
    c = decisions.Timed("c", {0: ("x", [1.5] * 8, keys[3:] + [(99.0,)] * 1)})  # rounds 3-7: five, too few
    assert decisions.compare(a, c)["paired"] == 0


def test_the_race_adds_rounds_to_the_open_comparisons_configurations_together():
    clock = Clock(2, noise=0.03)
    doc = _first_pass(clock)
    calls = []

    def retime(cases, left, n):
        """As bench.sweep.race does: every timed configuration of the open cases of a view in the same rounds."""
        out = {}
        for v in sorted({c[4] for c in cases}):
            open_here = {c for c in cases if c[4] == v}
            members = tuple((("fake", lod, "1", 1, v, 64, 36), mode) for lod, mode in MEMBERS
                            if ("fake", lod, "1", 1, v, 64, 36) in open_here)
            calls.append(members)
            plan = TimingPlan(warmup=1, min_rounds=1, max_rounds=n, budget=left)
            frames = [clock.frame(m, TIMES[(m[0][1], m[1])]) for m in members] + \
                [clock.frame("calibration", CALIBRATION_MS)]
            like = (doc["rows"][0]["batch"], (False,) * (len(members) + 1))
            out[(64, 36, v)] = racing.Drawn(members, measure_interleaved(frames, plan, clock=clock, target=None,
                                                                          like=like, rotate=True))
        return out

    results = typed(doc)
    rows, record = racing.race(results, retime, racing.Race(racing.timed_seconds(list(results.rows)) + 0.5))
    assert calls, "the first pass left comparisons open (per-vertex original 1% over the pick under 3% noise, in few rounds)"
    raced = [r for r in rows if r.timing.rounds_raced]
    assert raced
    for v in {r.view for r in raced}:
        together = [r for r in raced if r.view == v]
        # the configurations raced at a view got the same rounds: the same count, the same round keys
        assert len({r.timing.rounds_raced for r in together}) == 1
        assert len({r.timing.round_keys for r in together}) == 1
        assert {(r.case, r.mode) for r in together} == set(next(m for m in calls if m[0][0][4] == v))
    assert racing.timed_seconds(rows) == pytest.approx(record.first_pass.timed_s + record.race.timed_s)


def test_rounds_that_drew_the_same_calibration_frames_are_told_apart_by_their_order():
    # A coarse clock can give two rounds the same calibration milliseconds: keyed by those alone, the second
    # round would stand for the first and a pair would be drawn from two moments.
    from bench.results.rows import Timing
    t = Timing(batch=2, calibration_ratios=(1.0, 1.1, 1.2), calibration_samples_ms=(8.0, 8.5, 8.0, 8.5, 9.0, 9.0))
    keys = t.round_keys
    assert len(set(keys)) == 3 and keys[0] != keys[1]
    a = decisions.Timed("a", {0: ("x", [1.0, 2.0, 3.0, 4.0, 5.0, 6.0], [("k", i % 2) for i in range(6)])})
    b = decisions.Timed("b", {0: ("y", [2.0, 4.0, 6.0, 8.0, 10.0, 12.0], [("k", i % 2) for i in range(6)])})
    assert len(set(a.keys(0))) == 2  # keys that repeat in a row cannot pair: both sides kept whole, unpaired
    assert decisions.aligned(a, b, 0)[2] is False
