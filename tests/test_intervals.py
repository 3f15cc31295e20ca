"""An interval always holds its own estimate (issue: a quick run's report crashed on a frame time outside its
interval): every value and its interval come from the same samples by the same statistic, for random sample sets
with bursty outliers and a step change in the middle of a case; and the report of such a case is written, with
the step named."""
import json

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bench.timing import rounds
from bench.cli import main
from bench.timing.stats import median_ci, ratio_of_medians, summarize
from bench.timing import Interleaved
from bench.analysis import findings
from bench.analysis import decisions
from bench.results.schema import clean
from tests.typed import typed
from tests.quick import examples


@st.composite
def frame_samples(draw, min_size=1):
    """Frame times (ms): a base time with noise, bursts of stalls, and optionally a step part way through."""
    n = draw(st.integers(min_size, 60))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    base = draw(st.floats(0.5, 120.0))
    x = base * (1 + rng.normal(0, draw(st.sampled_from([0.0, 0.01, 0.05])), n))
    stalls = rng.random(n) < draw(st.sampled_from([0.0, 0.05, 0.3]))
    x[stalls] *= rng.uniform(1.3, 1.5, int(stalls.sum()))
    if draw(st.booleans()):  # the machine changes speed part way through
        x[draw(st.integers(0, n)):] *= draw(st.floats(0.4, 1.6))
    return [float(v) for v in np.maximum(x, 1e-3)]


def case(vertex, fragment, calibration, batch=2) -> Interleaved:
    """The Interleaved a case with these frames (ms, in order, `batch` a round) would have recorded."""
    n = min(len(vertex), len(fragment), len(calibration)) // batch
    frames = [np.asarray(f[:n * batch]) / 1e3 for f in (vertex, fragment, calibration)]
    medians = [np.median(f.reshape(n, batch), axis=1) for f in frames]
    return Interleaved([list(f) for f in frames], [[], [], []], [list(r) for r in zip(*medians)], batch=batch)


def rows_of(lod, view, timing, ssim):
    out = []
    for index, mode in enumerate(("vertex", "fragment")):
        raw = rounds.raw_lists(timing, index)
        cols = rounds.columns(raw, timing.batch, "", [s * 1e3 for s in timing.samples[1 - index]])
        out.append({"model": "m", "lod": lod, "fraction": 1.0 if lod == "original" else 0.25, "mode": mode,
                    "sampling": "1", "samples": 1, "view": view, "width": 32, "height": 32,
                    "triangles": 100 if lod == "original" else 25, "batch": timing.batch, "ssim_ref": ssim[index],
                    "flip_ref": 0.1, "ssim_highlight_ref": ssim[index], "ssim_highlight_shading": 1.0,
                    "ssim_highlight_geometry": 1.0, "ssim_highlight_sampling": 1.0, **cols, **raw.as_dict()})
    return out


def inside(value, interval):
    low, high = interval
    return not (np.isfinite(value) and np.isfinite(low) and np.isfinite(high)) or low <= value <= high


# 200 examples in CI's full run (500 took 24 s of it), new ones each run; the quick command 20.
@settings(max_examples=examples(200), deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(frame_samples(min_size=2), frame_samples(min_size=2), frame_samples(min_size=2), frame_samples(min_size=2))
def test_every_estimate_lies_inside_its_interval(a, b, c, d):
    for x in (a, b, c, d):
        assert inside(float(np.median(x)), median_ci(x))
        s = summarize(x)
        assert inside(s["median"], (s["ci_low"], s["ci_high"]))
    r = ratio_of_medians(a, b)
    assert inside(r["ratio"], (r["ci_low"], r["ci_high"]))
    ms, low, high = findings.frame_time([a, b], "x")
    assert inside(ms, (low, high))
    # Two levels, two views each: per_configuration's frame times and the answer's every ratio.
    doc = {"rows": rows_of("original", 0, case(a, b, c), (0.95, 0.96)) + rows_of("original", 1, case(b, a, d), (0.95, 0.96))
           + rows_of("25%", 0, case(c, d, a), (0.91, 0.97)) + rows_of("25%", 1, case(d, c, b), (0.91, 0.97)),
           "targets": [0.9], "reference": {}, "references": [], "regions": {}}
    for _, row in findings.per_configuration(typed(doc)).iterrows():
        assert inside(row["frame_ms"], (row["frame_ms_ci_low"], row["frame_ms_ci_high"]))
    size = findings.answer(typed(doc)).as_json()["sizes"][0]
    for t in size["targets"]:
        if t["reached"]:
            assert inside(t["configuration"]["frame_ms"], t["configuration"]["frame_ms_ci"])
            for v in t["comparisons"]:
                assert inside(v["ratio"], v["ratio_ci"])
                # Decided is exactly "the interval excludes 1"; under MIN_ROUNDS rounds at a view nothing is
                # decided and there is no interval (NaN).
                low, high = v["ratio_ci"]
                assert (v["decision"] == "tied") == (not np.isfinite(low) or low <= 1 <= high)
                assert np.isfinite(low) or v["decision"] == "tied"
    for q in size["per_sampling"]:
        if q.get("vertex"):
            assert inside(q["vertex"]["ratio"], q["vertex"]["ratio_ci"])


def test_hull_widens_to_the_estimate_and_never_narrows():
    assert decisions.hull(2.5, 2.6, 2.7) == (2.5, 2.7)
    assert decisions.hull(2.8, 2.6, 2.7) == (2.6, 2.8)
    assert decisions.hull(2.65, 2.6, 2.7) == (2.6, 2.7)


@settings(max_examples=examples(200), deadline=None)
@given(st.integers(1, 60), st.integers(1, 40), st.integers(0, 2 ** 32 - 1), st.booleans())
def test_row_medians_are_numpys_medians_bit_for_bit(n, m, seed, with_nan):
    # The bootstrap's medians sort each row (faster than np.median's partition for rows this short); the answer
    # must not move by one bit, ties and repeated values included (values drawn from a few levels).
    rng = np.random.default_rng(seed)
    r = rng.choice(rng.standard_normal(max(1, n // 3)), size=(m, n))
    if with_nan:
        r[rng.integers(m), rng.integers(n)] = np.nan
    expected = np.median(r, axis=1)
    assert np.array_equal(decisions.row_medians(r), expected, equal_nan=True)


# The case of the report that crashed: per-fragment, original, 1 sample, view 0 of a renamed nissan-gtr quick
# run; its first 18 frames about 2.7 ms, the rest 1.6-1.9 ms (the machine got faster part way through).
def step_case():
    rng = np.random.default_rng(23)
    fragment = list(2.7 + rng.normal(0, 0.02, 18)) + list(rng.uniform(1.6, 1.9, 18))
    vertex = list(1.8 + rng.normal(0, 0.02, 18)) + list(rng.uniform(1.1, 1.25, 18))
    calibration = list(8.2 + rng.normal(0, 0.05, 18)) + list(rng.uniform(5.0, 5.6, 18))
    return case(vertex, fragment, calibration)


def test_a_step_inside_a_case_is_a_timing_note_and_the_ratios_stand():
    t = step_case()
    vertex, fragment = (rounds.columns(rounds.raw_lists(t, i), t.batch, "", [s * 1e3 for s in t.samples[1 - i]])
                        for i in (0, 1))
    assert "got faster part way through this case" in fragment["timing_note"]
    assert "first 9 rounds" in fragment["timing_note"] and fragment["timing_note"] == vertex["timing_note"]
    assert inside(fragment["frame_ms"], (fragment["frame_ms_ci_low"], fragment["frame_ms_ci_high"]))
    # The same frames without the step: no note.
    steady = case(*(list(np.full(36, v)) for v in (1.8, 2.7, 8.2)))
    assert rounds.columns(rounds.raw_lists(steady, 1), 2, "", [1.8] * 36)["timing_note"] == ""


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("step") / "out"
    assert main(["run", "--model", "builtin:sphere:12", "--out", str(out), "--levels", "0.25,1", "--sizes", "48x32",
                 "--rounds", "6", "--budget", "0.001", "--total-budget", "0.001", "--samples", "1",
                 "--no-report", "--quiet"]) == 0
    return out


def test_the_report_of_the_crashed_case_is_written_with_its_step_named(small_run):
    # The results folder of the crash, rebuilt: a real run whose per-fragment original view-0 case carries the
    # quoted frames. The report must be written, its frame time inside its interval, the step listed.
    doc = json.loads((small_run / "results.json").read_text())
    t = step_case()
    at = [i for i, r in enumerate(doc["rows"]) if r["lod"] == "original" and r["view"] == 0]
    for index, i in enumerate(sorted(at, key=lambda i: doc["rows"][i]["mode"] != "vertex")):
        raw = rounds.raw_lists(t, index)
        doc["rows"][i].update(raw.as_dict(), **rounds.columns(raw, t.batch, "", [s * 1e3 for s in t.samples[1 - index]]),
                              batch=t.batch)
    (small_run / "results.json").write_text(json.dumps(clean(doc)))
    assert main(["report", str(small_run)]) == 0
    configs = findings.per_configuration(typed(doc))
    frag = configs[(configs["mode"] == "fragment") & (configs["lod"] == "original")].iloc[0]
    assert frag["frame_ms_ci_low"] <= frag["frame_ms"] <= frag["frame_ms_ci_high"]
    html = (small_run / "report.html").read_text()
    assert "changed speed part way through their timing" in html and "got faster part way through" in html
    assert "got faster part way through" in (small_run / "summary.md").read_text()
