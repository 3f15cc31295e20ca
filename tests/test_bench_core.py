"""Harness pieces against exact answers: timing with a fake clock, statistics, metrics, the cost model."""
from dataclasses import replace

import numpy as np
import pytest

from bench import costmodel, metrics
from bench.errors import BenchError
from bench.timing import stats
from bench.timing.stats import median_ci, ratio_of_medians, ratio_summary, summarize
from bench.timing import TimingPlan, measure_interleaved, measure_pair, relative_halfwidth


class FakeClock:
    """Advances only when a frame 'runs': each frame adds its own duration."""

    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now

    def frame(self, seconds, gpu_ns=None, log=None, name=""):
        def run():
            self.now += seconds
            if log is not None:
                log.append(name)
            return gpu_ns
        return run


def test_interleaved_batches_and_pairwise_ratio():
    clock, log = FakeClock(), []
    plan = TimingPlan(warmup=2, batch=3, min_rounds=2, max_rounds=2, lead_in_below=0)
    t = measure_pair(clock.frame(0.010, 5_000_000, log, "A"), clock.frame(0.030, None, log, "B"), plan, clock=clock)
    assert log[:4] == ["A", "B", "A", "B"]  # warm-up, not timed
    assert log[4:] == ["A"] * 3 + ["B"] * 3 + ["A"] * 3 + ["B"] * 3
    assert t.a == pytest.approx([0.010] * 6) and t.b == pytest.approx([0.030] * 6)
    assert t.ratios == pytest.approx([3.0, 3.0])
    assert t.a_gpu == [5_000_000] * 6 and t.b_gpu == []
    # Exact frames: the range of two ratios has no width, which is no 95% interval: max_rounds stopped it.
    assert t.timing.stop == "max_rounds" and t.timing.precision == pytest.approx(0.0, abs=1e-12) and t.timing.untimed_s == pytest.approx(0.08)


def test_a_zero_width_range_under_min_rounds_ratios_is_no_precision_reached():
    # Issue 29: a plan of min_rounds 2 (the race's and the studies' are 1) used to stop exact frames at round 2 for
    # "precision", with a precision of 0: the range of two ratios, not a 95% interval. Precision stops a case
    # once it has MIN_ROUNDS ratios, whatever the plan's min_rounds.
    from bench.timing import MIN_ROUNDS
    clock = FakeClock()
    plan = TimingPlan(warmup=0, batch=1, min_rounds=2, lead_in_below=0)
    t = measure_interleaved([clock.frame(0.010), clock.frame(0.020)], plan, clock=clock)
    assert t.stop == "precision" and len(t.rounds) == MIN_ROUNDS == 6
    t = measure_interleaved([clock.frame(0.010), clock.frame(0.020)], replace(plan, max_rounds=3), clock=clock)
    assert t.stop == "max_rounds" and len(t.rounds) == 3


def test_drift_hits_both_sides_alike():
    # The machine slows down 10% every 4 frames; interleaving keeps each round's ratio within that step.
    clock = FakeClock()
    state = {"calls": 0}

    def frame(base):
        def run():
            state["calls"] += 1
            clock.now += base * (1.1 ** (state["calls"] // 4))
        return run
    t = measure_pair(frame(0.01), frame(0.02), TimingPlan(warmup=0, batch=2, min_rounds=4, lead_in_below=0),
                     clock=clock)
    assert np.allclose(t.ratios, 2.0, rtol=0.11)
    assert max(t.a) > 1.3 * min(t.a)  # the drift is there in the raw samples


def noisy(clock, base, noise):
    """A frame whose duration is base times the next factor of `noise` (cycled)."""
    state = {"i": 0}

    def run():
        clock.now += base * noise[state["i"] % len(noise)]
        state["i"] += 1
    return run


def test_rounds_go_on_until_the_ratio_has_the_precision_asked_for():
    # +-5% noise on B: the sign-test interval of the per-round ratio narrows as rounds come in; the run stops at
    # the first round where it is within +-2% of the median, after more than min_rounds rounds.
    clock = FakeClock()
    noise = list(1 + 0.05 * np.sin(np.arange(97) * 2.4))
    plan = TimingPlan(warmup=0, batch=1, min_rounds=6, precision=0.02, budget=100, lead_in_below=0)
    t = measure_interleaved([clock.frame(0.01), noisy(clock, 0.02, noise)], plan, clock=clock)
    assert t.stop == "precision" and len(t.rounds) > 6
    assert t.precision <= 0.02 and relative_halfwidth(t.ratios(1, 0)[:-1]) > 0.02  # not one round earlier
    low, high = median_ci(t.ratios(1, 0))
    median = float(np.median(t.ratios(1, 0)))
    assert max(median - low, high - median) / median == pytest.approx(t.precision)


def test_the_budget_stops_a_case_that_cannot_reach_the_precision():
    clock = FakeClock()
    noise = list(1 + 0.5 * np.sin(np.arange(97) * 2.4))  # +-50%: 2% would take thousands of rounds
    plan = TimingPlan(warmup=0, batch=1, min_rounds=6, precision=0.02, budget=1.0, lead_in_below=0)
    t = measure_interleaved([clock.frame(0.01), noisy(clock, 0.02, noise)], plan, clock=clock)
    assert t.stop == "budget" and t.precision > 0.02
    assert 1.0 <= t.timed_s < 1.0 + 0.03 + 1e-9  # stops at the first round past the budget


def test_three_frames_interleaved_in_rounds():
    # vertex, fragment, calibration as the sweep times them: warm-up untimed, then rounds of one batch each.
    clock, log = FakeClock(), []
    frames = [clock.frame(0.010, None, log, "V"), clock.frame(0.015, None, log, "F"),
              clock.frame(0.005, None, log, "C")]
    t = measure_interleaved(frames, TimingPlan(warmup=1, batch=2, min_rounds=2, max_rounds=2, lead_in_below=0),
                            clock=clock)
    assert log == ["V", "F", "C"] + ["V", "V", "F", "F", "C", "C"] * 2
    assert [len(s) for s in t.samples] == [4, 4, 4] and t.samples[2] == pytest.approx([0.005] * 4)
    assert t.rounds == [pytest.approx([0.010, 0.015, 0.005])] * 2
    assert t.ratios(1, 0) == pytest.approx([1.5, 1.5]) and t.ratios(0, 2) == pytest.approx([2.0, 2.0])
    assert clock.now == pytest.approx(0.030 * 5)  # one warm-up round and four timed frames of each


class SwitchingClock(FakeClock):
    """A frame after a different frame costs `switch` seconds more (llvmpipe's first frame after another
    program, framebuffer or buffers: docs/METHOD.md, Lead-in frames)."""

    def __init__(self, switch):
        super().__init__()
        self.switch, self.last = switch, None

    def frame(self, seconds, gpu_ns=None, log=None, name=""):
        def run():
            self.now += seconds + (self.switch if self.last != name else 0.0)
            self.last = name
        return run


@pytest.mark.parametrize("batch", [1, 2, 4, 8])
def test_lead_in_frames_make_the_ratio_independent_of_the_batch(batch):
    # True frames 3 ms and 4.5 ms (ratio 1.5) with a 0.2 ms switch cost. Without lead-in, batch 1 measures
    # (4.7 / 3.2) = 1.469 and batch 8's median frame follows its own kind: 1.5. With a lead-in every recorded
    # frame follows its own kind: 1.5 at every batch.
    plan = TimingPlan(warmup=1, batch=batch, min_rounds=6, lead_in_below=0.05)
    clock = SwitchingClock(0.0002)
    frames = [clock.frame(0.003, name="V"), clock.frame(0.0045, name="F"), clock.frame(0.006, name="C")]
    t = measure_interleaved(frames, plan, clock=clock)
    assert t.lead_in == (True, True, True) and t.batch == batch and len(t.samples[0]) == batch * len(t.rounds)
    assert t.ratios(1, 0) == pytest.approx([1.5] * len(t.rounds))
    assert t.untimed_s == pytest.approx((0.0032 + 0.0047 + 0.0062) * (1 + len(t.rounds)))
    clock = SwitchingClock(0.0002)
    frames = [clock.frame(0.003, name="V"), clock.frame(0.0045, name="F"), clock.frame(0.006, name="C")]
    t = measure_interleaved(frames, TimingPlan(warmup=1, batch=batch, min_rounds=6, lead_in_below=0), clock=clock)
    expected = 4.7 / 3.2 if batch == 1 else (4.7 + 4.5) / (3.2 + 3.0) if batch == 2 else 1.5
    assert not any(t.lead_in) and np.median(t.ratios(1, 0)) == pytest.approx(expected)


def test_summary_statistics_exact():
    s = summarize(np.arange(1, 12, dtype=float))  # 1..11
    assert (s["median"], s["p10"], s["p90"], s["iqr"], s["n"]) == (6.0, 2.0, 10.0, 5.0, 11)
    assert s["ci_low"] <= 6.0 <= s["ci_high"]
    constant = summarize([3.0] * 20)
    assert constant["ci_low"] == constant["ci_high"] == 3.0
    assert np.isnan(summarize([])["median"])


def test_the_sign_tests_rank_is_scipys_binomial_rank():
    # median_ci's k in integers (sign_test_rank) against the binomial cdf it was taken from (scipy.stats.binom),
    # at every n to 600 and at rows far longer, for the level the intervals use and two others; and the interval
    # of 1, 2, ..., n by hand: n = 5, 2 / 2^5 > 0.05, no k reaches 95%, the range; n = 6, 2 / 2^6 <= 0.05 but
    # 2 (1 + 6) / 2^6 > 0.05, k = 1; n = 9, 2 (1 + 9) / 2^9 <= 0.05 but 2 (1 + 9 + 36) / 2^9 > 0.05, k = 2.
    from scipy.stats import binom
    ns = np.arange(1, 601)
    for level in (0.95, 0.9, 0.99):
        j = np.arange(300)
        inside = (2 * binom.cdf(j[None, :], ns[:, None], 0.5) <= 1 - level) & (j[None, :] < ns[:, None] // 2)
        assert [stats.sign_test_rank(int(n), level) for n in ns] == list(np.maximum(inside.sum(axis=1), 1))
        for n in (1000, 4097, 10_000):
            expected = max(int(np.count_nonzero(2 * binom.cdf(np.arange(n // 2), n, 0.5) <= 1 - level)), 1)
            assert stats.sign_test_rank(n, level) == expected
    assert median_ci(np.arange(1.0, 6.0)) == (1.0, 5.0) and median_ci(np.arange(1.0, 7.0)) == (1.0, 6.0)
    assert median_ci(np.arange(1.0, 10.0)) == (2.0, 8.0)


def test_intervals_are_deterministic_and_narrow_with_more_samples():
    rng = np.random.default_rng(1)
    small, large = rng.normal(10, 1, 10), rng.normal(10, 1, 1000)
    assert median_ci(small) == median_ci(small)
    assert np.diff(median_ci(large))[0] < np.diff(median_ci(small))[0]
    two = ratio_of_medians(large * 1.1, large)
    assert two == ratio_of_medians(large * 1.1, large) and two["ci_low"] <= two["ratio"] <= two["ci_high"]
    r = ratio_summary([1.9, 2.0, 2.1])
    assert r["ratio"] == 2.0 and r["ci_low"] >= 1.9 and r["ci_high"] <= 2.1


def _picture(seed=0, shape=(64, 80, 3)):
    return np.random.default_rng(seed).random(shape)


def test_identical_pictures_score_one():
    a = _picture()
    assert metrics.ssim(a, a) == pytest.approx(1.0)
    assert metrics.psnr(a, a) == float("inf")
    assert metrics.flip(a, a) == pytest.approx(0.0, abs=1e-6)
    assert metrics.masked_mean(metrics.ssim_map(a, a), np.ones(a.shape[:2], bool)).value == pytest.approx(1.0)


def test_constant_pictures():
    # SSIM of two equal constants is 1 (the stabilizing constants keep 0/0 away); of different constants c1, c2
    # it is the luminance term (2 c1 c2 + C1) / (c1^2 + c2^2 + C1), C1 = (0.01 * data_range)^2.
    a, b = np.full((32, 32, 3), 0.5), np.full((32, 32, 3), 0.25)
    assert metrics.ssim(a, a) == pytest.approx(1.0)
    c1 = 1e-4
    assert metrics.ssim(a, b) == pytest.approx((2 * 0.5 * 0.25 + c1) / (0.25 + 0.0625 + c1), rel=1e-6)
    assert metrics.psnr(a, b) == pytest.approx(10 * np.log10(1 / 0.0625))


def test_psnr_is_skimages_bit_for_bit():
    # metrics.psnr computes skimage's peak_signal_noise_ratio (data_range 1) itself, to leave scipy.stats unimported.
    from skimage.metrics import peak_signal_noise_ratio
    for seed in range(5):
        a, b = _picture(seed=seed), _picture(seed=seed + 100)
        assert metrics.psnr(a, b) == peak_signal_noise_ratio(a, b, data_range=1.0)
        near = np.clip(a + 1e-3 * (b - 0.5), 0, 1)
        assert metrics.psnr(a, near) == peak_signal_noise_ratio(a, near, data_range=1.0)


def test_empty_highlight_mask_is_nan_with_a_reason():
    a = _picture()
    result = metrics.masked_mean(metrics.ssim_map(a, a), np.zeros(a.shape[:2], bool))
    assert np.isnan(result.value) and result.pixels == 0 and "empty highlight mask" in result.reason
    dark = metrics.highlights(np.zeros((20, 20, 3)))
    assert dark.pixels == 0 and dark.peak == 0.0 and "below the floor" in dark.reason


def test_highlight_mask_is_widened_by_the_ssim_window():
    spec = np.zeros((40, 40, 3))
    spec[20, 20] = 1.0
    found = metrics.highlights(spec)
    mask = found.mask
    assert mask.sum() == 11 * 11 and mask[15, 15] and mask[25, 25] and not mask[26, 20]
    assert found.peak == pytest.approx(1.0) and found.threshold == pytest.approx(metrics.HIGHLIGHT_FRACTION)


def test_highlight_mask_follows_the_models_own_specular_range():
    # A dim plastic highlight (peak 0.04, the specular of Ks 0.04 under a white light) is a highlight: the mask
    # takes HIGHLIGHT_FRACTION of the view's own peak, not an absolute level. The same picture scaled by 25
    # (Ks 1) gives the same mask; one below one 8-bit step has none.
    spec = np.zeros((40, 40, 3))
    spec[18:23, 18:23] = 0.005  # a faint rim at 12.5% of the peak: in
    spec[10, 10] = 0.003        # below 10% of the peak: out (its window does not reach the centre)
    spec[20, 20] = 0.04
    dim, bright = metrics.highlights(spec), metrics.highlights(spec * 25)
    assert dim.pixels == 15 * 15 and np.array_equal(dim.mask, bright.mask) and not dim.mask[10, 10]
    assert dim.threshold == pytest.approx(0.004) and bright.threshold == pytest.approx(0.1)
    assert metrics.highlights(spec * 0.05).pixels == 0


def test_different_sizes_are_a_clear_error():
    with pytest.raises(BenchError, match="pictures of different sizes"):
        metrics.ssim(np.zeros((32, 32, 3)), np.zeros((32, 33, 3)))
    with pytest.raises(BenchError, match="different sizes"):
        metrics.flip(np.zeros((32, 32, 3)), np.zeros((16, 16, 3)))
    with pytest.raises(BenchError, match=r"must be in \[0, 1\]"):
        metrics.flip(np.full((32, 32, 3), 2.0), np.zeros((32, 32, 3)))
    with pytest.raises(BenchError, match="NaN"):
        metrics.psnr(np.full((32, 32, 3), np.nan), np.zeros((32, 32, 3)))


def test_downsample_averages_blocks():
    a = np.arange(16, dtype=float).reshape(4, 4, 1)
    np.testing.assert_array_equal(metrics.downsample(a, 2)[..., 0], [[2.5, 4.5], [10.5, 12.5]])


def test_cost_model_recovers_known_coefficients():
    tri = np.array([1e5, 5e5, 1e6, 2e6, 1e5, 1e6])
    pix = np.array([1e6, 1e6, 1e6, 1e6, 4e6, 4e6])
    t = 2.0 + 3.0 * tri / 1e6 + 0.5 * pix / 1e6
    fit = costmodel.fit(t, tri, pix)
    assert fit["a_ms"] == pytest.approx(2.0) and fit["ms_per_mtri"] == pytest.approx(3.0)
    assert fit["ms_per_mpix"] == pytest.approx(0.5) and fit["r2"] == pytest.approx(1.0)
    one_size = costmodel.fit(t[:4], tri[:4], pix[:4])
    assert np.isnan(one_size["ms_per_mpix"]) and "one picture size" in one_size["note"]
    assert one_size["ms_per_mtri"] == pytest.approx(3.0)


def test_a_slow_case_gets_batches_of_one_and_min_rounds_rounds():
    # 2 s and 1 s frames under a 5 s budget with min_rounds 3: the first warm-up round (3 s) times 3 rounds is
    # over the budget, so the warm-up stops there and batches hold one frame (a round may take 5 / 3 s); the
    # rounds still go to min_rounds, the gate's floor, and exact frames stop there.
    clock, log = FakeClock(), []
    frames = [clock.frame(2.0, None, log, "V"), clock.frame(1.0, None, log, "F")]
    plan = TimingPlan(warmup=2, batch=2, budget=5.0, min_rounds=3)
    t = measure_interleaved(frames, plan, clock=clock)
    assert log == ["V", "F"] + ["V", "F"] * 3
    assert t.batch == 1 and not any(t.lead_in) and [len(s) for s in t.samples] == [3, 3] and len(t.rounds) == 3
    # A fast case under the same plan keeps its batches, and has its lead-in frames.
    clock, log = FakeClock(), []
    t = measure_interleaved([clock.frame(0.01, None, log, "V"), clock.frame(0.01, None, log, "F")], plan,
                            clock=clock)
    assert t.batch == 2 and t.lead_in == (True, True) and log[:4] == ["V", "F", "V", "F"] and log[4:7] == ["V"] * 3


def test_flip_each_gives_what_flip_gives_one_by_one():
    # flip_each sends the first picture to a helper process: the numbers must be those of flip itself, in order.
    a = _picture(1)
    tests = [np.clip(a + d, 0, 1) for d in (0.0, 0.02, 0.1)]
    assert metrics.flip_each(a, tests) == [metrics.flip(a, t) for t in tests]
    assert metrics.flip_each(a, tests[:1]) == [pytest.approx(0.0, abs=1e-6)]
    with pytest.raises(BenchError, match="LDR pictures must be in"):
        metrics.flip_each(a, [a, np.full(a.shape, 2.0)])


def test_the_batch_benchmark_tells_steady_frames_from_switch_costs():
    # bench.batches on the fake switching clock (0.2 ms more for a frame after a different one): with lead-in
    # frames every batch measures the true 1.5 and the intervals overlap; without, batch 1 measures 4.7 / 3.2 and
    # batch 8 1.5, and the benchmark says the batch changes what is measured.
    from bench.batches import measure_batches, overlap
    for lead_in, expect in ((0.05, True), (0.0, False)):
        clock = SwitchingClock(0.0002)
        frames = [clock.frame(0.003, name="V"), clock.frame(0.0045, name="F"), clock.frame(0.006, name="C")]
        plan = TimingPlan(warmup=1, min_rounds=12, max_rounds=12, budget=1e9, lead_in_below=lead_in)
        rows = measure_batches(frames, (1, 2, 4, 8), plan, repeats=2, clock=clock)
        assert [r.batch for r in rows] == [1, 2, 4, 8] and all(r.rounds == 24 for r in rows)
        assert overlap(rows) is expect
        assert rows[-1].ratio == pytest.approx(1.5)
        assert rows[0].ratio == pytest.approx(1.5 if lead_in else 4.7 / 3.2)


def test_only_short_frames_get_lead_in_frames():
    # A 10 ms frame and a 30 ms one under the 20 ms rule: the first's batches start with an untimed frame, the
    # second's do not (its first frame after a switch is under 0.5% of its ratio).
    clock, log = FakeClock(), []
    frames = [clock.frame(0.010, None, log, "A"), clock.frame(0.030, None, log, "B")]
    t = measure_interleaved(frames, TimingPlan(warmup=1, batch=2, min_rounds=2, max_rounds=2, lead_in_below=0.02),
                            clock=clock)
    assert t.lead_in == (True, False)
    assert log == ["A", "B"] + ["A", "A", "A", "B", "B"] * 2
    assert t.untimed_s == pytest.approx(0.040 + 2 * 0.010)
