"""Harness pieces against exact answers: timing with a fake clock, statistics, metrics, the cost model."""
import numpy as np
import pytest

from bench import costmodel, metrics
from bench.errors import BenchError
from bench.stats import bootstrap_ci, ratio_summary, summarize
from bench.timing import TimingPlan, measure_interleaved, measure_pair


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
    plan = TimingPlan(warmup=2, min_frames=6, min_seconds=0.0, batch=3)
    t = measure_pair(clock.frame(0.010, 5_000_000, log, "A"), clock.frame(0.030, None, log, "B"), plan, clock=clock)
    assert log[:4] == ["A", "B", "A", "B"]  # warm-up, not timed
    assert log[4:] == ["A"] * 3 + ["B"] * 3 + ["A"] * 3 + ["B"] * 3
    assert t.a == pytest.approx([0.010] * 6) and t.b == pytest.approx([0.030] * 6)
    assert t.ratios == pytest.approx([3.0, 3.0])
    assert t.a_gpu == [5_000_000] * 6 and t.b_gpu == []


def test_drift_hits_both_sides_alike():
    # The machine slows down 10% a batch; interleaving keeps each pair's ratio exact.
    clock = FakeClock()
    state = {"batch": 0, "calls": 0}

    def frame(base):
        def run():
            state["calls"] += 1
            clock.now += base * (1.1 ** (state["calls"] // 4))
        return run
    t = measure_pair(frame(0.01), frame(0.02), TimingPlan(warmup=0, min_frames=8, min_seconds=0, batch=2),
                     clock=clock)
    assert np.allclose(t.ratios, 2.0, rtol=0.11)
    assert max(t.a) > 1.3 * min(t.a)  # the drift is there in the raw samples


def test_minimum_seconds_extends_the_run():
    clock = FakeClock()
    t = measure_pair(clock.frame(0.1), clock.frame(0.1), TimingPlan(warmup=0, min_frames=2, min_seconds=1.0, batch=1),
                     clock=clock)
    assert len(t.a) == 10


def test_three_frames_interleaved_in_rounds():
    # vertex, fragment, calibration as the sweep times them: warm-up untimed, then rounds of one batch each.
    clock, log = FakeClock(), []
    frames = [clock.frame(0.010, None, log, "V"), clock.frame(0.015, None, log, "F"),
              clock.frame(0.005, None, log, "C")]
    t = measure_interleaved(frames, TimingPlan(warmup=1, min_frames=4, min_seconds=0, batch=2), clock=clock)
    assert log == ["V", "F", "C"] + ["V", "V", "F", "F", "C", "C"] * 2
    assert [len(s) for s in t.samples] == [4, 4, 4] and t.samples[2] == pytest.approx([0.005] * 4)
    assert t.rounds == [pytest.approx([0.010, 0.015, 0.005])] * 2
    assert t.ratios(1, 0) == pytest.approx([1.5, 1.5]) and t.ratios(0, 2) == pytest.approx([2.0, 2.0])
    assert clock.now == pytest.approx(0.030 * 5)  # one warm-up round and four timed frames of each


def test_summary_statistics_exact():
    s = summarize(np.arange(1, 12, dtype=float))  # 1..11
    assert (s["median"], s["p10"], s["p90"], s["iqr"], s["n"]) == (6.0, 2.0, 10.0, 5.0, 11)
    assert s["ci_low"] <= 6.0 <= s["ci_high"]
    constant = summarize([3.0] * 20)
    assert constant["ci_low"] == constant["ci_high"] == 3.0
    assert np.isnan(summarize([])["median"])


def test_bootstrap_is_deterministic_and_narrows_with_more_samples():
    rng = np.random.default_rng(1)
    small, large = rng.normal(10, 1, 10), rng.normal(10, 1, 1000)
    assert bootstrap_ci(small) == bootstrap_ci(small)
    assert np.diff(bootstrap_ci(large))[0] < np.diff(bootstrap_ci(small))[0]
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


def test_a_slow_case_stops_at_its_time_budget():
    # 2 s frames under a 5 s budget: one warm-up frame each (2 * 2 * 3 > 5), batches of one, and the run stops
    # after min_rounds rounds once a side has 5 s of frames, far short of min_frames.
    clock, log = FakeClock(), []
    frames = [clock.frame(2.0, None, log, "V"), clock.frame(1.0, None, log, "F")]
    plan = TimingPlan(warmup=2, min_frames=10, min_seconds=0, batch=2, max_seconds=5.0, min_rounds=3)
    t = measure_interleaved(frames, plan, clock=clock)
    assert log == ["V", "F"] + ["V", "F"] * 3
    assert t.batch == 1 and [len(s) for s in t.samples] == [3, 3] and len(t.rounds) == 3
    # A fast case under the same plan keeps its batches and runs to min_frames.
    clock, log = FakeClock(), []
    t = measure_interleaved([clock.frame(0.01, None, log, "V"), clock.frame(0.01, None, log, "F")], plan,
                            clock=clock)
    assert t.batch == 2 and [len(s) for s in t.samples] == [10, 10] and log[:4] == ["V", "F", "V", "F"]
