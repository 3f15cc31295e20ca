"""`shadebench history` (issue 30): the step decisions on made-up histories with known answers (a +15% step at run
6 of 12 is found there with its interval; flat histories at the quick plan's noise give no step in at least 95
of 100 seeds; an accuracy change is found at its run), the command on made-up run folders (order, refusals, one
run, a folder of many), and on real quick runs with the test-only fragment slowdown, in Chromium too."""
import json
import math
import zlib
from pathlib import Path

import numpy as np
import pytest

from bench.cli import main
from bench.gate import make_baseline
from bench.analysis import steps as step_stats
from tests import browser
from tests.test_bench_gate import RENDERER, results, row

# Made-up histories at the quick plan's noise -------------------------------------------------------------------
#: (rounds, per-round noise) of every series of the quick baseline of 2026-12-15 (bench/baselines/
#: llvmpipe-car-quick.json at b4c6e12, builtin:car, 18 cases): each mode's frames over the calibration draw and each
#: case's cost ratio; the noise is the robust standard deviation (1.4826 MAD) of the log of the per-round ratios,
#: 0.7% to 13%. Kept here, so that a refreshed baseline does not change the made-up histories the rates were
#: measured on (docs/MEASUREMENTS.md, History: false steps and power).
QUICK_NOISE = Path(__file__).parent / "data" / "quick_noise.json"


def quick_noise() -> list[tuple[int, float]]:
    """The series' (rounds, per-round noise), QUICK_NOISE."""
    return [(int(n), float(sigma)) for n, sigma in json.loads(QUICK_NOISE.read_text())["series"]]


#: The robust standard deviation of Student's t with 3 degrees of freedom (1.4826 MAD): the rounds' noise is
#: heavy-tailed, as the timing's is.
T3 = 1.4826 * 0.7648923284


def made_up(seed: int, *, runs: int = 12, shift: float = 0.0, step: float | None = None, at: int = 5,
            noise=None) -> list[list[step_stats.RunPoint]]:
    """A made-up history: every series of the quick plan (quick_noise), `runs` runs each of its rounds at its
    noise (t3), each run shifted as a whole by N(0, shift) per series; series 0 multiplied by `step` from run
    index `at` on."""
    rng = np.random.default_rng(seed)
    out = []
    for s, (n, sigma) in enumerate(noise or quick_noise()):
        points = []
        for i in range(runs):
            level = rng.normal(0, shift) + (math.log(step) if step and s == 0 and i >= at else 0.0)
            x = np.exp(level + sigma * rng.standard_t(3, n) / T3)
            points.append(step_stats.run_point(i, x, seed=[seed, s, i]))
        out.append(points)
    return out


def found_steps(decision) -> list[tuple[int, int]]:
    """(series, run index) of every decided step."""
    return [(i, st.run) for i, s in enumerate(decision.series) for st in s.steps]


@pytest.fixture(scope="module")
def noise():
    return quick_noise()


def test_a_step_of_15_percent_at_run_6_of_12_is_found_at_run_6_with_its_interval(noise):
    d = step_stats.decide_steps(made_up(1, step=1.15, shift=0.02, noise=noise))
    assert found_steps(d) == [(0, 5)]
    step = d.series[0].steps[0]
    assert step.ci[0] < 1.15 < step.ci[1] and step.ci[0] > 1 and step.direction == "slower"
    assert step.before < step.after and math.isclose(step.ratio, step.after / step.before)
    # Bonferroni over every place: 54 series of 12 runs, 11 places each.
    assert d.places == len(noise) * 11 and d.z == pytest.approx(step_stats.critical_z(594))
    segments = d.series[0].segments
    assert [(g.first, g.last) for g in segments] == [(0, 4), (5, 11)]


def test_a_flat_history_has_no_step_and_says_what_it_could_have_seen(noise):
    d = step_stats.decide_steps(made_up(2, shift=0.02, noise=noise))
    assert found_steps(d) == []
    seen = [s.detectable for s in d.series]
    assert all(0 < x < 0.15 for x in seen), seen  # +15% would have been seen in every series
    assert 0.01 < d.tau < 0.04  # the made-up runs' own shift, 2%


def test_the_smallest_detectable_change_is_the_critical_value_times_the_smallest_se():
    points = [step_stats.RunPoint(i, 0.0, 0.01, 20) for i in range(4)]
    found = step_stats.series_steps(points, 0.0, 3.0)
    # the best place splits 2 | 2: SE = sqrt(0.01^2 / 2 + 0.01^2 / 2) = 0.01
    assert found.steps == () and found.detectable == pytest.approx(math.exp(3.0 * 0.01) - 1)
    assert math.isnan(step_stats.series_steps(points[:1], 0.0, 3.0).detectable)


def test_a_step_must_rest_on_two_runs_on_each_side_and_no_run_may_contradict_it():
    def points(values, se=0.005):
        return [step_stats.RunPoint(i, math.log(v), se, 20) for i, v in enumerate(values)]
    z = step_stats.critical_z(10)
    # The last run alone: a change, not yet a step.
    last = step_stats.series_steps(points([1, 1, 1, 1, 1.3]), 0.0, z)
    assert last.steps == () and last.unsettled[0].run == 4 and "next run" in last.unsettled[0].why
    # One run of the new level contradicts it: it is nearer the old level (noisy runs: the three after the change
    # are not told apart, the change itself is beyond z).
    torn = step_stats.series_steps(points([1] * 8 + [1.3, 1.3, 1.02], se=0.08), 0.0, z)
    assert torn.steps == () and "nearer the level on the other side" in torn.unsettled[0].why
    # Two runs that agree: a step, up and then down again.
    both = step_stats.series_steps(points([1, 1, 1.3, 1.3, 1, 1]), 0.0, z)
    assert [(s.run, s.direction) for s in both.steps] == [(2, "slower"), (4, "faster")]


def test_the_between_run_shift_is_estimated_through_steps():
    rng = np.random.default_rng(5)
    series = []
    for s in range(30):
        m = rng.normal(0, 0.03, 10) + (0.3 if s < 5 else 0) * (np.arange(10) >= 5)  # 5 series step
        series.append([step_stats.RunPoint(i, float(v), 0.01, 20) for i, v in enumerate(m)])
    tau = math.sqrt(step_stats.between_run_variance(series))
    assert 0.02 < tau < 0.04
    assert step_stats.between_run_variance([[step_stats.RunPoint(0, 0.0, 0.01, 9)]]) == 0.0


def test_an_accuracy_change_is_found_at_its_run():
    values = [0.95, 0.9505, 0.9498, 0.95, 0.94, 0.9401, 0.9399]
    found = step_stats.accuracy_steps(range(7), values, 0.002)
    assert [(s.run, s.before, s.after) for s in found] == [(4, 0.95, 0.94)]
    assert found[0].change == pytest.approx(-0.01)
    # Drift within the tolerance each run, beyond it from the segment's first: a step where it passes it.
    drift = step_stats.accuracy_steps(range(4), [0.95, 0.9485, 0.947, 0.9455], 0.002)
    assert [s.run for s in drift] == [2]
    # A value where there was none (no highlight): a change.
    assert [s.run for s in step_stats.accuracy_steps(range(3), [math.nan, math.nan, 0.9], 0.002)] == [2]


#: Seeds of the shifted and the power histories: 50 each keep CI's full run under its 30 minutes (the three sets
#: of 100 took 120 s of it); docs/MEASUREMENTS.md (History: false steps and power) gives the rates measured over
#: 100 each.
SHIFTED_SEEDS = 50


def _history_outcome(case: tuple[str, int]) -> bool:
    """One seed of test_false_step_rate_and_power_over_100_seeds: ("flat", seed): a step was found in a flat
    history; ("shifted", seed): in one with a 2% shift a run; ("power", seed): the +15% at run 6 was found there,
    alone, its interval holding 1.15."""
    kind, seed = case
    if kind == "flat":
        return bool(found_steps(step_stats.decide_steps(made_up(seed, noise=quick_noise()))))
    if kind == "shifted":
        return bool(found_steps(step_stats.decide_steps(made_up(1000 + seed, shift=0.02, noise=quick_noise()))))
    d = step_stats.decide_steps(made_up(2000 + seed, step=1.15, shift=0.02, noise=quick_noise()))
    steps = d.series[0].steps
    return len(steps) == 1 and steps[0].run == 5 and steps[0].ci[0] < 1.15 < steps[0].ci[1]


@pytest.mark.slow
def test_false_step_rate_and_power_over_100_seeds(noise, capsys):
    # Each seed's history is made and decided alone, so the seeds are drawn in parallel (tests/seeds.py).
    from tests.seeds import over_seeds
    assert noise == quick_noise()  # what the workers make their histories with
    cases = ([("flat", seed) for seed in range(100)] + [("shifted", seed) for seed in range(SHIFTED_SEEDS)]
             + [("power", seed) for seed in range(SHIFTED_SEEDS)])
    outcome = over_seeds(_history_outcome, cases)
    flat, shifted, power = outcome[:100], outcome[100:100 + SHIFTED_SEEDS], sum(outcome[100 + SHIFTED_SEEDS:])
    with capsys.disabled():
        print(f"\nhistory: flat histories with a step: {sum(flat)}/100 (rounds' noise only), {sum(shifted)}/"
              f"{SHIFTED_SEEDS} (and a 2% shift a run); +15% at run 6 of 12 found there, its interval holding 1.15: "
              f"{power}/{SHIFTED_SEEDS}")
    assert sum(flat) <= 5 and sum(shifted) <= 0.05 * SHIFTED_SEEDS
    assert power >= 0.9 * SHIFTED_SEEDS


# The command on made-up run folders ----------------------------------------------------------------------------
def made_up_run(folder, index: int, *, slow: float = 1.0, ssim: float = 0.9, renderer=RENDERER, model=None):
    """A made-up run folder: two cases (original and 25%, view 0), 20 rounds each at 3% noise, its own noise per
    run; the fragment frames of the original `slow` times slower; started `index` minutes after 10:00."""
    rows = []
    for lod in ("original", "25%"):
        for mode in ("vertex", "fragment"):
            rng = np.random.default_rng(zlib.crc32(f"{folder.name} {lod} {mode}".encode()))
            factor = slow if (lod, mode) == ("original", "fragment") else 1.0
            cal = list(3.0 * factor * np.exp(0.03 * rng.standard_normal(20)))
            ratios = list(1.2 * (slow if lod == "original" else 1.0) * np.exp(0.03 * rng.standard_normal(20)))
            rows.append(row(lod, mode, cal=cal, ratios=ratios, ssim_highlight_ref=ssim if mode == "vertex" else 0.95))
    path = results(folder, rows, renderer=renderer)
    doc = json.loads((path / "results.json").read_text())
    doc["started"] = f"2026-12-13T10:{index:02d}:00+00:00"
    if model:
        doc["model"] = model
        for r in doc["rows"]:
            r["model"] = model
        doc["planned"] = [[model, *k[1:]] for k in doc["planned"]]
    (path / "results.json").write_text(json.dumps(doc))
    return path


@pytest.fixture
def six(tmp_path):
    """Six made-up runs; the third and fourth with the original's fragment 30% slower."""
    return [made_up_run(tmp_path / "runs" / f"r{i}", i, slow=1.3 if i in (3, 4) else 1.0) for i in range(1, 7)]


def test_history_of_six_runs_finds_the_slower_fragment_and_its_return(six, tmp_path, capsys):
    out = tmp_path / "history.html"
    # Given out of order: the runs are ordered by their start time (their commit, "abc", is in no repository).
    assert main(["history", *map(str, reversed(six)), "--out", str(out)]) == 0
    assert "6 run(s)" in capsys.readouterr().out
    data = json.loads((tmp_path / "history.json").read_text())
    assert data["kind"] == "shadebench history" and [r["name"] for r in data["runs"]] == list(map(str, six))
    assert {r["ordered_by"] for r in data["runs"]} == {"start time"}
    found = {(s["case"], s["quantity"], s["mode"], s["run"], s["direction"]) for s in data["steps"]}
    assert found == {("original 1 v0 64x32", "frame_per_calibration", "fragment", 3, "slower"),
                     ("original 1 v0 64x32", "frame_per_calibration", "fragment", 5, "faster"),
                     ("original 1 v0 64x32", "cost_ratio", None, 3, "slower"),
                     ("original 1 v0 64x32", "cost_ratio", None, 5, "faster")}
    up = next(s for s in data["steps"] if s["run"] == 3 and s["mode"] == "fragment")
    assert up["ci"][0] < 1.3 < up["ci"][1] and up["words"].startswith("+")
    assert data["method"]["places"] == 6 * 5 and "Bonferroni" in data["method"]["sentence"]
    quiet = [s for s in data["time"] if not s["steps"]]
    assert len(quiet) == 4 and all(0 < s["detectable"] < 0.2 for s in quiet)
    page = out.read_text()
    assert '<figure class="history" id="history-64x32">' in page and "<svg" in page
    assert page.index('id="history-64x32"') < page.index('id="steps"') < page.index('id="runs"')
    assert "http://" not in page.replace("http-equiv", "") and "https://" not in page


def test_an_accuracy_change_in_a_run_folder_is_a_step_at_its_run(tmp_path):
    runs = [made_up_run(tmp_path / f"r{i}", i, ssim=0.9 if i < 4 else 0.89) for i in range(1, 7)]
    out = tmp_path / "h.html"
    assert main(["history", *map(str, runs), "--out", str(out), "--json", str(tmp_path / "h.json")]) == 0
    data = json.loads((tmp_path / "h.json").read_text())
    accuracy = [s for s in data["steps"] if s["kind"] == "accuracy"]
    assert [(s["case"], s["mode"], s["run"], round(s["change"], 4)) for s in accuracy] == \
        [("original 1 v0 64x32", "vertex", 4, -0.01), ("25% 1 v0 64x32", "vertex", 4, -0.01)]
    assert [s for s in data["steps"] if s["kind"] == "time"] == []
    assert "accuracy changed" in out.read_text()


def test_a_folder_of_many_runs_and_baselines(six, tmp_path, capsys):
    folder = six[0].parent
    make_baseline(six[0], folder / "b0.json")  # the same run twice, as its folder and its baseline
    (folder / "notes.json").write_text('{"kind": "something else"}')
    out = tmp_path / "h.html"
    assert main(["history", str(folder), "--out", str(folder / "history.html")]) == 0
    assert (folder / "history.json").exists()
    assert "notes.json: not a baseline" in capsys.readouterr().err
    # Again, now with its own history.json in the folder: read past, without a warning.
    assert main(["history", str(folder), "--out", str(out)]) == 0
    assert "history.json" not in capsys.readouterr().err
    data = json.loads(out.with_suffix(".json").read_text())
    assert len(data["runs"]) == 7 and sum(r["baseline"] for r in data["runs"]) == 1


def test_one_run_says_there_is_nothing_to_compare_yet(tmp_path):
    run = made_up_run(tmp_path / "only", 1)
    make_baseline(run, tmp_path / "only.json")
    out = tmp_path / "h.html"
    assert main(["history", str(tmp_path / "only.json"), "--out", str(out)]) == 0
    assert "One run: nothing to compare yet." in out.read_text()
    data = json.loads(out.with_suffix(".json").read_text())
    assert data["steps"] == [] and data["method"]["places"] == 0 and data["runs"][0]["baseline"]


def test_another_renderer_or_model_is_refused_in_one_line(tmp_path, capsys):
    a = made_up_run(tmp_path / "a", 1)
    gpu = made_up_run(tmp_path / "gpu", 2, renderer="NVIDIA H100 PCIe/PCIe/SSE2")
    out = tmp_path / "h.html"
    assert main(["history", str(a), str(gpu), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("shadebench: error: ") and "renderer" in err
    assert str(a) in err and str(gpu) in err and not out.exists()
    assert main(["history", str(a), str(gpu), "--out", str(out), "--across-machines"]) == 0
    assert "Across machines:" in out.read_text()
    torus = made_up_run(tmp_path / "torus", 3, model="torus")
    assert main(["history", str(a), str(torus), "--out", str(out), "--across-machines"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "model" in err


def test_a_missing_run_or_an_empty_folder_is_refused_in_one_line(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    for path in (tmp_path / "nothing", tmp_path / "empty"):
        assert main(["history", str(path), "--out", str(tmp_path / "h.html")]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and str(path) in err


def test_a_run_timed_in_too_few_rounds_is_refused(tmp_path, capsys):
    a = made_up_run(tmp_path / "a", 1)
    few = results(tmp_path / "few", [row("original", "vertex", ratios=[1.2] * 3, cal=[3.0] * 3),
                                     row("original", "fragment", ratios=[1.2] * 3, cal=[3.0] * 3)])
    assert main(["history", str(a), str(few), "--out", str(tmp_path / "h.html")]) == 2
    assert "fewer than 6 timing rounds" in capsys.readouterr().err


def test_commit_times_order_runs_and_fall_back_to_start_times():
    from reports.history_page import HistoryRun, ordered
    from bench.results.document import Environment, Results

    def run(name, commit_time, started):
        return HistoryRun(name, Results(environment=Environment(git_commit=name), started=started), None, commit_time)
    runs = [run("c", "2026-12-03T00:00:00+00:00", "2026-12-20T00:00:00+00:00"),
            run("a", "2026-12-01T00:00:00+01:00", "2026-12-21T00:00:00+00:00"),
            run("b", None, "2026-12-02T00:00:00"),  # no zone: UTC
            run("d", None, None)]
    assert [r.name for r in ordered(runs)] == ["a", "b", "c", "d"]
    assert [r.ordered_by for r in ordered(runs)] == ["commit time", "start time", "commit time", "unknown"]


# Real quick runs (the fixture real_runs, tests/real_runs.py: six, shared with compare's tests, 3 and 4 slowed) --
@pytest.mark.slow
def test_six_real_runs_step_up_at_the_third_and_down_at_the_fifth(real_runs, tmp_path, capsys):
    import os
    import shutil
    out = tmp_path / "history.html"
    keep = os.environ.get("SHADEBENCH_KEEP_HISTORY")  # a folder to keep the six runs in, to look at them again
    if keep:
        for run in real_runs:
            shutil.copytree(run, f"{keep}/{run.name}", dirs_exist_ok=True)
    assert main(["history", *map(str, real_runs), "--out", str(out)]) == 0
    data = json.loads(out.with_suffix(".json").read_text())
    steps = [(s["case"], s["quantity"], s["mode"], s["run"], s["direction"], s["words"]) for s in data["steps"]]
    with capsys.disabled():
        print(f"\nhistory of six real runs (tau {100 * data['method']['tau']:.1f}%):")
        for s in steps:
            print("  ", *s)
        for s in data["not_decided"]:
            print("   not decided:", s["case"], s["quantity"], s["mode"], s["run"], s["words"], s["why_not_decided"])
    # The fragment rows at the original level: in each case the slowdown is found at run 3 and its return at run 5,
    # in the fragment's frames over the calibration draw or in the case's cost ratio (fragment over vertex, the
    # same rounds). On this shared machine a case timed while other processes doubled the calibration draw's time
    # can move both modes' frames over it by 17-31%, and then only the cost ratio tells (MEASUREMENTS.md).
    for case in {s["case"] for s in data["time"] if s["case"].startswith("original ")}:
        fragment = {(s["run"], s["direction"]) for s in data["steps"] if s["case"] == case}
        assert fragment == {(3, "slower"), (5, "faster")}, (case, steps)
    # No step elsewhere: none in a vertex row, none at another run, none in accuracy (the patch keeps the picture).
    assert all(s["mode"] != "vertex" and s["kind"] == "time" and (s["run"], s["direction"]) in
               ((3, "slower"), (5, "faster")) for s in data["steps"]), steps


@pytest.mark.slow
@pytest.mark.skipif(browser.CHROMIUM is None, reason=browser.SKIP_REASON)
def test_the_history_page_in_chromium_has_the_figure_on_the_first_screen(real_runs, tmp_path):
    out = tmp_path / "history.html"
    assert main(["history", *map(str, real_runs), "--out", str(out)]) == 0
    found = browser.probe(out, """
      var f = document.querySelector('figure.history svg').getBoundingClientRect();
      var t = document.querySelector('#steps').getBoundingClientRect();
      result = layout();
      result.figure = {top: f.top + window.scrollY, bottom: f.bottom + window.scrollY, width: f.width};
      result.steps_top = t.top + window.scrollY;
      result.slower = document.querySelectorAll('#steps td.slower').length;
    """, tmp_path)
    assert found["errors"] == [] and found["overflowing"] == [] and found["width"] <= found["window"]
    assert found["figure"]["bottom"] <= 1000 and found["figure"]["width"] > 1000, found["figure"]
    assert found["steps_top"] < 1000 and found["slower"] >= 3


def test_a_placed_case_is_left_out_of_the_time_series_not_read_as_a_step(six, tmp_path, capsys):
    # A run that placed a case by its probe (timing_stop 'placed': no rounds, no ratios; bench.sweep.timed) has no
    # frame time to compare: its series skip that run, and its accuracy is still in the accuracy series.
    doc = json.loads((six[3] / "results.json").read_text())
    for r in doc["rows"]:
        if r["lod"] == "25%":
            r.update(timing_stop="placed", ratios=[], calibration_ratios=[], cost_ratio=None,
                     frame_per_calibration=None, frame_ms=12.0)
    (six[3] / "results.json").write_text(json.dumps(doc))
    out = tmp_path / "history.html"
    assert main(["history", *map(str, six), "--out", str(out)]) == 0
    data = json.loads((tmp_path / "history.json").read_text())
    by_series = {(s["case"], s["quantity"], s["mode"]): [v["run"] for v in s["values"]] for s in data["time"]}
    for key, runs in by_series.items():
        assert runs == ([1, 2, 3, 5, 6] if key[0].startswith("25%") else [1, 2, 3, 4, 5, 6]), key
    assert all(not s["case"].startswith("25%") for s in data["steps"])
    assert any(s["case"].startswith("25%") and len(s["values"]) == 6 for s in data["accuracy"])

def test_runs_of_one_second_keep_the_order_they_were_given():
    # CI failed when a finished run and the cut run after it started in one second (start times are recorded to
    # the second): the tie went to their names, "cut" before "finished", and the later run came first.
    from reports.history_page import HistoryRun, ordered
    from bench.results.document import Environment, Results

    def run(name):
        return HistoryRun(name, Results(environment=Environment(git_commit="c0ffee"), started="2026-12-22T07:00:00"))
    given = [run("finished"), run("cut"), run("b")]
    assert [r.name for r in ordered(given)] == ["finished", "cut", "b"]
    assert [r.name for r in ordered(given[::-1])] == ["b", "cut", "finished"]
