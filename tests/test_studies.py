"""The timing studies' measuring cores on a fake clock: block order, counts, intervals and the widening, exactly."""
import gc
import math
import threading
import time
from concurrent.futures import Future

import pytest

from bench.studies import (BusyWork, abab_core, beside_core, condition_order, raw_pairs, summary, text,
                           widening_pct)
from bench.timing import TimingPlan

#: Warm-up, lead-in and batching off: every frame a round draws is one recorded sample.
PLAIN = TimingPlan(warmup=0, batch=1, min_rounds=6, max_rounds=6, budget=1e9, lead_in_below=0)
#: Six per-round ratios and what median_ci gives for them by hand: n = 6 has k = 1 (2 / 64 = 3.1% <= 5%, 14 / 64
#: is not), so the interval is the range; median 1.25, half-width 0.25 / 1.25 = 0.2.
BETWEEN = [1.3, 1.0, 1.5, 1.1, 1.4, 1.2]
#: Median 1.5, interval (1.0, 2.0), half-width 0.5 / 1.5 = 1/3.
BESIDE = [1.0, 2.0, 1.2, 1.8, 1.4, 1.6]
INFO = {"model": "box", "lod": "original", "triangles": 12, "view": 0, "sampling": "1", "width": 64, "height": 36,
        "renderer": "fake", "lp_num_threads": "1", "free_core": True, "free_core_note": "fake: a core is free"}


class FakeClock:
    """Advances only when a frame runs, by that frame's duration; frames log their names."""

    def __init__(self):
        self.now, self.log = 0.0, []

    def __call__(self):
        return self.now

    def frame(self, name, durations):
        calls = [0]

        def run():
            self.now += durations[calls[0] % len(durations)]
            calls[0] += 1
            self.log.append(name)
        return run


def test_summary_of_six_ratios():
    s = summary(BETWEEN, 4.0)
    assert (s["n"], s["seconds"], s["ci_low"], s["ci_high"]) == (6, 4.0, 1.0, 1.5)
    assert s["ratio"] == pytest.approx(1.25) and s["halfwidth"] == pytest.approx(0.2)
    assert s["halfwidth_a_second"] == pytest.approx(0.4)  # 0.2 x sqrt(4 s)


def test_raw_pairs_time_each_frame_alone_until_the_seconds_are_spent():
    clock = FakeClock()
    vertex, fragment = clock.frame("V", [1 / 64]), clock.frame("F", [1 / 32, 1 / 16])
    assert gc.isenabled()
    pairs = raw_pairs(vertex, fragment, 0.1, warmup=1, clock=clock)
    # The warm-up pair takes fragment's 1/32; then 5/64 + 3/64 = 0.125 s >= 0.1 after two pairs.
    assert pairs == [(1 / 64, 1 / 16), (1 / 64, 1 / 32)]
    assert clock.log == ["V", "F"] * 3 and gc.isenabled()


def test_abab_blocks_alternate_and_each_way_gets_its_share():
    clock = FakeClock()
    raw = [clock.frame("rv", [1 / 64]), clock.frame("rf", [1 / 32])]
    sweep = [clock.frame("sv", [1 / 64]), clock.frame("sf", [1 / 32]), clock.frame("sc", [1 / 128])]
    out = abab_core(raw, sweep, 0.375, TimingPlan(warmup=0, batch=1, lead_in_below=0), blocks=2, clock=clock)
    # Share 3/16 s a block. Raw: one untimed pair, then pairs of 3/64 s: 4 reach 3/16. Sweep: rounds of 7/128 s:
    # 3 make 21/128 < 24/128, 4 make 28/128. Order raw sweep sweep raw.
    raw_block, sweep_block = ["rv", "rf"] * 5, ["sv", "sf", "sc"] * 4
    assert clock.log == raw_block + sweep_block + sweep_block + raw_block
    r, s = out["raw"], out["sweep"]
    assert (r["n"], r["seconds"], s["n"], s["seconds"]) == (8, 0.375, 8, 0.4375)
    assert (r["ratio"], r["ci_low"], r["ci_high"], r["halfwidth"]) == (2.0, 2.0, 2.0, 0.0)
    assert (s["ratio"], s["halfwidth"], s["halfwidth_a_second"]) == (2.0, 0.0, 0.0)
    assert (r["vertex_ms"], r["fragment_ms"], s["vertex_ms"], s["fragment_ms"]) == (15.625, 31.25, 15.625, 31.25)
    assert (s["batch"], s["lead_in"], out["blocks"]) == (1, [False, False, False], 2)


def test_condition_order_alternates_which_goes_first():
    assert condition_order(3) == ["beside", "between", "between", "beside", "beside", "between"]
    assert condition_order(0) == []


def _beside_run(repeats=2):
    """beside_core on fake frames: vertex 10 ms, calibration 5 ms, fragment 10 ms x BESIDE while the fake
    helper is busy, x BETWEEN while it is idle."""
    clock, busy, events = FakeClock(), [False], []
    idle, loaded = [0.010 * r for r in BETWEEN], [0.010 * r for r in BESIDE]
    calls = [0]

    def fragment():
        clock.now += (loaded if busy[0] else idle)[calls[0] % 6]
        calls[0] += 1

    def start():
        busy[0] = True
        events.append("start")

    def stop():
        busy[0] = False
        events.append("stop")
        return {"jobs": 3, "jobs_after": 2, "work_s": 1.5}
    frames = [clock.frame("V", [0.010]), fragment, clock.frame("C", [0.005])]
    return beside_core(frames, start, stop, PLAIN, repeats=repeats, clock=clock), events


def test_beside_core_widening_from_hand_worked_intervals():
    out, events = _beside_run()
    assert [b["condition"] for b in out["blocks"]] == ["beside", "between", "between", "beside"]
    assert events == ["start", "stop", "start", "stop"]
    assert [b["halfwidth"] for b in out["blocks"]] == pytest.approx([1 / 3, 0.2, 0.2, 1 / 3])
    assert [b.get("jobs") for b in out["blocks"]] == [3, None, None, 3]
    assert out["beside"]["median_halfwidth"] == pytest.approx(1 / 3)
    assert out["between"]["median_halfwidth"] == pytest.approx(0.2)
    assert out["widening_pct"] == pytest.approx(100 * ((1 / 3) / 0.2 - 1))  # +66.7%
    # Pooled, 12 rounds: k = 3 (2 x 79 / 4096 = 3.9% <= 5%), so the 3rd and 10th of the sorted ratios.
    between, beside = out["between"]["pooled"], out["beside"]["pooled"]
    assert (between["n"], between["ratio"]) == (12, pytest.approx(1.25))
    assert (between["ci_low"], between["ci_high"]) == pytest.approx((1.1, 1.4))
    assert (beside["ratio"], beside["ci_low"], beside["ci_high"]) == pytest.approx((1.5, 1.2, 1.8))
    # A block's frames: 6 x (10 + 5) ms plus 10 ms x the sum of its ratios (7.5 between, 9 beside); no warm-up.
    assert [b["seconds"] for b in out["blocks"]] == pytest.approx([0.18, 0.165, 0.165, 0.18])
    assert [b["wall_s"] for b in out["blocks"]] == pytest.approx([0.18, 0.165, 0.165, 0.18])


def test_widening_is_undefined_over_a_zero_halfwidth():
    assert math.isnan(widening_pct({"median_halfwidth": 0.1}, {"median_halfwidth": 0.0}))
    assert widening_pct({"median_halfwidth": 0.1}, {"median_halfwidth": 0.08}) == pytest.approx(25.0)


def test_beside_text_names_the_widening_the_order_and_the_helper_work():
    out, _ = _beside_run()
    lines = text({**INFO, "rounds": 6, "repeats": 2, **out}).splitlines()
    assert "widening: +66.7% (median beside half-width / median between half-width - 1)" in lines
    assert "order: beside between between beside" in lines
    assert any("2 jobs done in the beside blocks (4 more finishing after them), 3.0 s of work" in x for x in lines)
    assert any(x.startswith("beside ") and "33.33% 33.33%" in x and "1.500 [1.200, 1.800]" in x for x in lines)


def test_abab_text_says_whether_the_raw_pictures_match():
    s = {**summary(BETWEEN, 4.0), "vertex_ms": 10.0, "fragment_ms": 12.5}
    lines = text({**INFO, "raw": s, "sweep": s, "raw_matches_sweep": {"vertex": True, "fragment": False}})
    assert "raw pictures equal the sweep's: vertex yes, fragment NO" in lines.splitlines()
    assert "1.250 [1.000, 1.500]" in lines and "20.00%" in lines and "40.00%" in lines


class FakeWork:
    """CaseWork's submit(): records each job and hands back a Future the test completes."""

    def __init__(self):
        self.futures, self.jobs = [], []

    def submit(self, *job):
        self.jobs.append(job)
        self.futures.append(Future())
        return self.futures[-1]


def _stop_in_thread(busy):
    out, thread = {}, None

    def run():
        try:
            out["result"] = busy.stop()
        except Exception as e:
            out["error"] = e
    thread = threading.Thread(target=run)
    thread.start()
    deadline = time.monotonic() + 5
    while busy._on and time.monotonic() < deadline:  # stop() has turned it off: no job is replaced any more
        time.sleep(0.001)
    return out, thread


def test_busy_work_replaces_each_finished_job_until_stopped():
    work = FakeWork()
    busy = BusyWork(work, ("images", "key"), in_flight=2)
    busy.start()
    assert len(work.futures) == 2 and work.jobs == [("images", "key")] * 2
    work.futures[0].set_result(({}, {"metrics": 0.5, "pictures": 0.25}))
    assert len(work.futures) == 3  # the finished one replaced at once
    out, thread = _stop_in_thread(busy)
    for f in work.futures[1:]:
        f.set_result(({}, {"metrics": 1.0, "pictures": 0.5}))
    thread.join(5)
    assert len(work.futures) == 3  # none replaced after stop()
    assert out["result"] == {"jobs": 3, "jobs_after": 2, "work_s": 3.75}


def test_busy_work_does_not_replace_a_failed_job_and_stop_raises_it():
    work = FakeWork()
    busy = BusyWork(work, (), in_flight=2)
    busy.start()
    work.futures[0].set_exception(RuntimeError("the helper process ended"))
    assert len(work.futures) == 2
    out, thread = _stop_in_thread(busy)
    work.futures[1].set_result(({}, {"metrics": 1.0, "pictures": 0.0}))
    thread.join(5)
    assert isinstance(out.get("error"), RuntimeError) and "helper process ended" in str(out["error"])


def test_the_first_draw_study_times_each_mode_of_each_view_and_says_which_draw_is_a_mesh_s_first():
    # On the real renderer, a tiny model: one row per (sampling, level, view, mode) in the order drawn; every
    # time positive; the first view's draws flagged first, and the table's two summary lines present.
    from bench.studies import _first_draw_text, first_draw_study
    found = first_draw_study("builtin:sphere:8", levels=(1.0,), samplings=("1",), views=(0, 1), frames=2,
                             size=(64, 36))
    assert [(c["view"], c["mode"], c["first"]) for c in found["cases"]] == \
        [(0, "vertex", True), (0, "fragment", True), (1, "vertex", False), (1, "fragment", False)]
    assert all(c["draw_ms"] > 0 and c["after_ms"] > 0 for c in found["cases"])
    table = _first_draw_text(found)
    assert "a mesh's first draw in a mode: draw/after" in table and "a later view's draw: draw/after" in table
