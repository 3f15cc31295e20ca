"""The regression gate: verdict rules on made-up results with known answers, bad input, and real runs (the same
code twice passes, a slower fragment shader fails the time gate, a wrong normal matrix fails the accuracy gate)."""
import json
import re
import zlib
from pathlib import Path

import numpy as np
import pytest

from bench.cli import main
from bench.errors import BenchError
from bench.gate import accuracy_check, make_baseline, run_gate, time_check
from bench.results.document import read_baseline
from bench.store import SCHEMA_VERSION
from bench.results.schema import row_key
from tests import hooks

RENDERER = "llvmpipe (LLVM 15.0.6, 256 bits)"


def row(lod="original", mode="fragment", view=0, *, ratios=None, cal=None, **metrics):
    rng = np.random.default_rng(zlib.crc32(f"{lod} {mode} {view}".encode()))
    base = dict(model="car", lod=lod, mode=mode, sampling="1", samples=1, view=view, view_name=f"v{view}", width=64,
                height=32, triangles=1000, frames=40, frame_ms=10.0, ssim_pair=0.99,
                ssim_highlight_shading=0.9 if mode == "vertex" else 1.0, ssim_highlight_geometry=0.95,
                ssim_highlight_sampling=0.97, ssim_ref=0.98, ssim_highlight_ref=0.9, psnr_ref=40.0, flip_ref=0.02,
                ratios=list(1.2 * (1 + 0.05 * rng.standard_normal(20))) if ratios is None else ratios,
                calibration_ratios=list(3.0 * (1 + 0.05 * rng.standard_normal(20))) if cal is None else cal)
    base.update(metrics)
    base["cost_ratio"] = float(np.median(base["ratios"]))
    base["frame_per_calibration"] = float(np.median(base["calibration_ratios"]))
    return base


def results(folder: Path, rows, *, renderer=RENDERER, scene=None, switches=None, finished=True, lp=None) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    doc = {"schema_version": SCHEMA_VERSION, "model": "car", "source": "builtin:car",
           "scene": scene or {"source": "defaults", "ambient": [0.1, 0.1, 0.1]},
           "environment": {"gl_renderer": renderer, "git_commit": "abc", "lp_num_threads": lp},
           "calibration": {"version": 1},
           "timing_plan": {"batch": 2}, "planned": [list(row_key(r)) for r in rows],
           "test_switches": switches or {"patches": []},
           "finished": "2026-12-13T00:00:00+00:00" if finished else None, "rows": rows}
    (folder / "results.json").write_text(json.dumps(doc))
    return folder


def pair(lod="original", view=0, **kwargs):
    return [row(lod, "vertex", view, **kwargs), row(lod, "fragment", view, **kwargs)]


@pytest.fixture
def baseline(tmp_path):
    run = results(tmp_path / "base", pair() + pair("25%"))
    path = tmp_path / "baseline.json"
    make_baseline(run, path)
    return path


# Rules, with known answers -----------------------------------------------------------------------------------
def test_accuracy_rule_is_absolute():
    # tolerance 0.002: a drop of 0.003 regresses, 0.001 does not; FLIP is lower-is-better.
    assert accuracy_check("c", "ssim_ref", 0.990, 0.987, 0.002, +1).verdict == "regressed"
    assert accuracy_check("c", "ssim_ref", 0.990, 0.989, 0.002, +1).verdict == "ok"
    assert accuracy_check("c", "ssim_ref", 0.990, 0.995, 0.002, +1).verdict == "improved"
    assert accuracy_check("c", "flip_ref", 0.020, 0.023, 0.002, -1).verdict == "regressed"
    assert accuracy_check("c", "flip_ref", 0.020, 0.015, 0.002, -1).verdict == "improved"
    assert accuracy_check("c", "ssim_highlight_shading", None, None, 0.002, +1).verdict == "ok"  # no highlights
    assert accuracy_check("c", "ssim_highlight_shading", 0.9, None, 0.002, +1).verdict == "changed"
    # FLIP is measured for the configurations the answer depends on only: n/a on one side is not a change
    assert accuracy_check("c", "flip_ref [vertex]", 0.02, None, 0.002, -1).verdict == "not compared"
    assert accuracy_check("c", "ssim_ref", 0.990, 0.987, 0.002, +1).change == "-0.0030"


def test_time_rule_needs_the_whole_interval_beyond_the_tolerance():
    rng = np.random.default_rng(7)
    base = 1.2 * (1 + 0.03 * rng.standard_normal(30))
    same = 1.2 * (1 + 0.03 * rng.standard_normal(30))
    assert time_check("c", "cost_ratio", (1.2, base), (1.2, same), 0.10).verdict == "ok"
    slow = time_check("c", "cost_ratio", (1.2, base), (1.5, base * 1.25), 0.10)
    assert slow.verdict == "regressed" and slow.ci_low > 1.10 and slow.change.startswith("+25.0%")
    assert time_check("c", "cost_ratio", (1.2, base), (0.8, base * 0.75), 0.10).verdict == "improved"
    # 15% slower on average, but so noisy that the interval reaches below +10%: noise alone does not fail.
    noisy = 1.2 * 1.15 * (1 + 0.4 * rng.standard_normal(8))
    wide = time_check("c", "cost_ratio", (1.2, base), (1.38, noisy), 0.10)
    assert wide.verdict == "ok" and wide.ci_low < 1.10 < wide.ci_high
    assert time_check("c", "cost_ratio", (1.2, base), (None, []), 0.10).verdict == "missing"


# Whole gate on made-up runs ----------------------------------------------------------------------------------
def test_identical_run_passes_and_writes_files(baseline, tmp_path):
    current = results(tmp_path / "same", pair() + pair("25%"))
    result = run_gate(baseline, current)
    # 15 checks a case: triangles, 11 accuracy checks (GATED_METRICS, per case or per mode), 3 time checks.
    assert result.verdict == "pass" and result.counts == {"ok": 2 * 15}
    gate = json.loads((current / "gate.json").read_text())
    assert gate["verdict"] == "pass" and len(gate["checks"]) == 30 and gate["renderer"] == RENDERER
    assert {"case", "metric", "baseline", "current", "change", "verdict"} <= set(gate["checks"][0])
    assert (current / "gate.md").read_text().startswith("## shadebench gate: PASS")


def test_regressions_improvements_and_missing_cases(baseline, tmp_path, capsys):
    slow = [r * 1.3 for r in row()["ratios"]]
    rows = [row("original", "vertex", ssim_ref=0.95), row("original", "fragment", ratios=slow, flip_ref=0.01),
            *pair("x4")]  # 25% is missing, x4 is new
    current = results(tmp_path / "cur", rows)
    assert main(["gate", "--baseline", str(baseline), "--current", str(current)]) == 1
    out = capsys.readouterr().out
    gate = json.loads((current / "gate.json").read_text())
    verdicts = {(c["case"], c["metric"]): c["verdict"] for c in gate["checks"]}
    assert verdicts[("original 1 v0 64x32", "ssim_ref [vertex]")] == "regressed"
    assert verdicts[("original 1 v0 64x32", "flip_ref [fragment]")] == "improved"
    assert verdicts[("original 1 v0 64x32", "cost_ratio")] == "regressed"
    assert verdicts[("25% 1 v0 64x32", "case (vertex, fragment)")] == "missing"
    assert "regressed: original 1 v0 64x32: cost_ratio: +30.0%" in out
    assert "improved beyond the tolerance" in out and "not in the baseline" in out
    assert "gate FAIL: 2 regressed, 1 missing, 1 improved" in out
    md = (current / "gate.md").read_text()
    assert "### Not ok" in md and "| original 1 v0 64x32 | cost_ratio |" in md


def test_changed_triangle_count_fails(baseline, tmp_path):
    current = results(tmp_path / "cur", pair(triangles=999) + pair("25%"))
    result = run_gate(baseline, current)
    assert result.verdict == "fail"
    assert {(c.case, c.metric, c.verdict) for c in result.failed} == {("original 1 v0 64x32", "triangles", "changed")}


def test_tolerances_are_options(baseline, tmp_path):
    current = results(tmp_path / "cur", [row("original", "vertex", ssim_ref=0.975), row()] + pair("25%"))
    assert run_gate(baseline, current).verdict == "fail"            # -0.005 against 0.002
    assert run_gate(baseline, current, ssim_tolerance=0.01).verdict == "pass"
    assert main(["gate", "--baseline", str(baseline), "--current", str(current), "--ssim-tolerance", "0.01"]) == 0


# Refusals: exit 2 with one line ------------------------------------------------------------------------------
def test_other_renderer_is_refused(baseline, tmp_path, capsys):
    current = results(tmp_path / "gpu", pair() + pair("25%"), renderer="NVIDIA H100 PCIe/PCIe/SSE2")
    assert main(["gate", "--baseline", str(baseline), "--current", str(current)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"renderer {RENDERER!r}" in err and "'NVIDIA H100 PCIe/PCIe/SSE2'" in err
    assert "shadebench baseline --from" in err
    assert not (current / "gate.json").exists()


def test_other_scene_or_model_is_refused(baseline, tmp_path):
    current = results(tmp_path / "scene", pair() + pair("25%"), scene={"source": "x.toml", "ambient": [0.5] * 3})
    with pytest.raises(BenchError, match="scene field 'ambient'"):
        run_gate(baseline, current)
    same_scene_elsewhere = results(tmp_path / "moved", pair() + pair("25%"),
                                   scene={"source": "copy.toml", "ambient": [0.1, 0.1, 0.1]})
    assert run_gate(baseline, same_scene_elsewhere).verdict == "pass"
    doc = json.loads((same_scene_elsewhere / "results.json").read_text())
    doc["model"] = "truck"
    for row in doc["rows"]:  # a run of another model: its rows too (rows of two models are refused on reading)
        row["model"] = "truck"
    (same_scene_elsewhere / "results.json").write_text(json.dumps(doc))
    with pytest.raises(BenchError, match="baseline of model 'car'"):
        run_gate(baseline, same_scene_elsewhere)


@pytest.mark.parametrize("content, message", [
    (None, "no baseline file"),
    ("{not json", "not a readable baseline file"),
    ('{"rows": []}', "not a shadebench baseline"),
    ('{"kind": "shadebench baseline", "schema_version": 99}', "baseline schema version 99"),
    ('{"kind": "shadebench baseline", "schema_version": 2, "environment": {"gl_renderer": "x"}, '
     '"rows": [{"model": "car"}]}', r"rows\[0\] lacks lod"),
    ('{"kind": "shadebench baseline", "schema_version": 2, "environment": "llvmpipe", "rows": []}',
     "environment.gl_renderer is missing"),
    ('{"kind": "shadebench baseline", "schema_version": 2, "environment": {"gl_renderer": "x"}, "rows": [7]}',
     r"rows\[0\] is not an object"),
])
def test_bad_baseline_files(tmp_path, capsys, content, message):
    path = tmp_path / "b.json"
    if content is not None:
        path.write_text(content)
    current = results(tmp_path / "cur", pair())
    assert main(["gate", "--baseline", str(path), "--current", str(current)]) == 2
    err = capsys.readouterr().err
    assert str(path) in err and re.search(message, err)


def test_bad_current_folder_and_tolerance(baseline, tmp_path, capsys):
    assert main(["gate", "--baseline", str(baseline), "--current", str(tmp_path / "none")]) == 2
    assert "no results file" in capsys.readouterr().err
    old = results(tmp_path / "old", pair())
    doc = json.loads((old / "results.json").read_text())
    doc["schema_version"] = 1
    (old / "results.json").write_text(json.dumps(doc))
    assert main(["gate", "--baseline", str(baseline), "--current", str(old)]) == 2
    assert "schema version 1" in capsys.readouterr().err
    with pytest.raises(SystemExit) as refused:  # argparse's refusal: its usage line and one error line
        main(["gate", "--baseline", str(baseline), "--current", str(old), "--time-tolerance", "2"])
    assert refused.value.code == 2 and "--time-tolerance must be a fraction" in capsys.readouterr().err


def test_baseline_refuses_unfinished_or_switched_runs(tmp_path, capsys):
    unfinished = results(tmp_path / "half", pair(), finished=False)
    assert main(["baseline", "--from", str(unfinished), "--out", str(tmp_path / "b.json")]) == 2
    assert "not finished" in capsys.readouterr().err
    switched = results(tmp_path / "slow", pair(), switches={"patches": ["slow_fragment(4)"]})
    assert main(["baseline", "--from", str(switched), "--out", str(tmp_path / "b.json")]) == 2
    assert "test-only switches" in capsys.readouterr().err
    assert not (tmp_path / "b.json").exists()
    good = results(tmp_path / "good", pair())
    assert main(["baseline", "--from", str(good), "--out", str(tmp_path / "b.json")]) == 0
    kept = read_baseline(tmp_path / "b.json")
    assert kept.renderer == RENDERER and kept.scene.identity()["ambient"] == [0.1, 0.1, 0.1]
    raw = json.loads((tmp_path / "b.json").read_text())
    assert len(kept.rows) == 2 and "samples_ms" not in raw["rows"][0] and kept.rows[0].timing.ratios


# Real runs on this renderer ----------------------------------------------------------------------------------
GATE_LODS = (0.05, 0.25)  # the levels where the fragment shader is a large part of a frame on llvmpipe


def sweep(out, size=None, **kwargs):
    from bench.sweep import QUICK, RunConfig, run_sweep
    # One sampling and no denser check of the reference: the gate's rules do not depend on them, and they halve
    # the time of each sweep.
    config = RunConfig.quick(model="builtin:car", levels=GATE_LODS, sizes=[size or QUICK.size], out=out,
                             samplings=("1",), check_factor=0, **kwargs)
    return run_sweep(config, log=lambda *a: None)


def tiny_sweep(out):
    """The accuracy gate's sweep: the gate's levels at 160x90, six rounds a case and 0.1 s of timed frames in all
    (seconds, not the quick sweep's minute). Accuracy does not depend on how long a case is timed, and wrong
    normals turn the highlights at this size as at 640x360."""
    from bench.timing import TimingPlan
    return sweep(out, size=(160, 90), plan=TimingPlan(warmup=1, budget=0.01, min_rounds=6), total_budget=0.1)


def gated_copy(run: Path, folder: Path) -> Path:
    """A copy of one of the shared real runs (tests/real_runs.py) to gate: the gate writes gate.json and the
    report writes its pages into the run's folder, and compare's and history's tests read the originals."""
    import shutil
    return Path(shutil.copytree(run, folder))


@pytest.fixture
def car_baseline(real_runs, tmp_path):
    """A baseline of the first shared real run (builtin:car, quick sweep, one sampling, timed twice as long a case
    as CI's gate)."""
    make_baseline(real_runs[0], tmp_path / "baseline.json")
    return tmp_path / "baseline.json"


@pytest.fixture(scope="module")
def tiny_car_baseline(tmp_path_factory):
    folder = tmp_path_factory.mktemp("tiny-gate")
    make_baseline(tiny_sweep(folder / "first"), folder / "baseline.json")
    return folder / "baseline.json"


# The time gate's runs are the shared real runs (tests/real_runs.py: quick sweeps of builtin:car timed twice as
# long a case as CI's gate): a shorter budget would make "same code passes" a coin toss and hide the slowdown in
# noise. Run 2 is the same code as run 1; run 3 has the slower fragment shader (real_runs.SLOW).
@pytest.mark.slow
def test_same_code_twice_passes(car_baseline, real_runs, tmp_path):
    result = run_gate(car_baseline, gated_copy(real_runs[1], tmp_path / "second"))
    assert result.verdict == "pass", [(c.case, c.metric, c.change) for c in result.failed]
    assert all(c.change == "+0.0000" for c in result.checks if c.kind == "accuracy" and c.metric != "triangles")


@pytest.mark.slow
def test_slower_fragment_shader_fails_the_time_gate(car_baseline, real_runs, tmp_path, capsys):
    from tests.real_runs import SLOW, SLOWED
    assert SLOWED[0] == 3 and SLOW > 0  # run 3 is drawn with hooks.slow_fragment(SLOW)
    current = gated_copy(real_runs[2], tmp_path / "slow")
    assert main(["gate", "--baseline", str(car_baseline), "--current", str(current)]) == 1
    assert "this run had test-only switches on" in capsys.readouterr().out
    result = run_gate(car_baseline, current)
    regressed = [c for c in result.checks if c.verdict == "regressed"]
    assert regressed and all(c.kind == "time" for c in regressed)
    assert {c.metric for c in regressed} <= {"cost_ratio", "frame_per_calibration [fragment]"}
    # The extra work does not change the picture: accuracy passes exactly.
    assert all(c.verdict == "ok" for c in result.checks if c.kind == "accuracy")
    # The report carries the verdict and lists what regressed above the full table.
    from reports.html import build_report
    html = build_report(current).read_text()
    notable = html[html.index("Checks that are not ok"):html.index(f"<summary>All {len(result.checks)} checks</summary>")]
    assert "<h2>Gate: fail</h2>" in html and notable.count("<td class=\"text\">regressed</td>") == len(regressed)
    assert "Gate: fail against" in (current / "summary.md").read_text()


def test_wrong_normal_matrix_fails_the_accuracy_gate(tiny_car_baseline, tmp_path, capsys):
    # The quick command's end-to-end gate: a baseline of a real (tiny) run, a run with the bug, the gate's CLI.
    with hooks.wrong_normal_matrix():
        current = tiny_sweep(tmp_path / "normals")
    assert main(["gate", "--baseline", str(tiny_car_baseline), "--current", str(current)]) == 1
    assert "gate FAIL" in capsys.readouterr().out
    result = run_gate(tiny_car_baseline, current)
    assert result.verdict == "fail"
    # The patch reaches every program, the reference's too, so whole pictures against the reference move little;
    # the highlights move where the wrong normals turn them, and their masks with them.
    wrong = {c.metric for c in result.checks if c.verdict == "regressed" and c.kind == "accuracy"}
    assert {"ssim_highlight_ref [fragment]", "ssim_highlight_geometry"} <= wrong, wrong
    assert all(c.verdict == "ok" for c in result.checks if c.metric == "triangles")


def test_runs_with_too_few_rounds_are_refused(tmp_path, baseline, capsys):
    # `run --frames 2` gives two rounds a case: no 95% interval, so the gate refuses it (and its baseline) in one
    # line rather than let noise decide. Six rounds (timing.MIN_ROUNDS) are enough.
    short = results(tmp_path / "short", pair(ratios=[1.2, 1.21], cal=[3.0, 3.1]))
    assert main(["gate", "--baseline", str(baseline), "--current", str(short)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "fewer than 6 timing rounds (fewest 2)" in err and "--rounds 6" in err
    assert main(["baseline", "--from", str(short), "--out", str(tmp_path / "b.json")]) == 2
    assert "fewer than 6 timing rounds" in capsys.readouterr().err and not (tmp_path / "b.json").exists()
    enough = results(tmp_path / "six", pair(ratios=[1.2] * 6, cal=[3.0] * 6))
    assert main(["baseline", "--from", str(enough), "--out", str(tmp_path / "b.json")]) == 0


def test_another_llvmpipe_thread_count_is_refused(tmp_path, capsys):
    # LP_NUM_THREADS changes llvmpipe's frame times and ratios: a run is held only against a baseline timed with
    # the same setting.
    base = results(tmp_path / "base", pair(), lp="1")
    assert main(["baseline", "--from", str(base), "--out", str(tmp_path / "b.json")]) == 0
    other = results(tmp_path / "two", pair(), lp="2")
    assert main(["gate", "--baseline", str(tmp_path / "b.json"), "--current", str(other)]) == 2
    err = capsys.readouterr().err
    assert "timed with LP_NUM_THREADS=1" in err and "LP_NUM_THREADS=2" in err and len(err.strip().splitlines()) == 1
    assert main(["gate", "--baseline", str(tmp_path / "b.json"), "--current", str(base)]) == 0
