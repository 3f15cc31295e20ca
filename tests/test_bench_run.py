"""`shadebench run`: the files it writes, a run killed mid-sweep and resumed, the quick sweep."""
import json
import os
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import pytest

from bench.cli import main
from bench.store import COLUMNS, SCHEMA_VERSION
from tests.typed import read_raw

SMALL = ["--model", "builtin:sphere:16", "--levels", "0.25,1,4", "--sizes", "96x64", "--time-all", "--rounds", "10",
         "--budget", "0.001", "--samples", "1,ssaa4", "--no-report"]
ACCURACY = ["triangles", "ssim_pair", "ssim_highlight_shading", "ssim_highlight_geometry", "ssim_highlight_sampling",
            "ssim_ref", "ssim_highlight_ref", "flip_ref"]
ORDER = ["lod", "sampling", "view", "mode"]


def run_cli(out, *extra):
    return subprocess.Popen([sys.executable, "-m", "bench.cli", "run", *SMALL, "--out", str(out), *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=os.environ.copy())


def rows_of(out):
    doc = read_raw(out)
    table = pd.DataFrame(doc["rows"]).sort_values(ORDER).reset_index(drop=True)
    return doc, table


@pytest.fixture(scope="module")
def complete(tmp_path_factory):
    out = tmp_path_factory.mktemp("complete")
    proc = run_cli(out)
    assert proc.wait(timeout=300) == 0, proc.stdout.read().decode()
    return out


def test_run_writes_results_and_pictures(complete):
    doc, table = rows_of(complete)
    assert len(table) == 3 * 2 * 3 * 2  # levels x samplings x views x modes
    assert set(COLUMNS) <= set(table.columns)
    assert doc["schema_version"] == SCHEMA_VERSION and doc["finished"]
    env = doc["environment"]
    assert env["gl_renderer"] and env["cpu_count"] and env["python"] and "numpy" in env["packages"]
    assert doc["scene"]["resolution"] == [1280, 720] and len(doc["ladder"]) == 3
    csv = pd.read_csv(complete / "results.csv")
    assert list(csv.columns) == list(COLUMNS) and len(csv) == 36
    assert all(len(r["samples_ms"]) == r["frames"] >= 10 for r in doc["rows"])  # --rounds 10
    renders = {p.name for p in (complete / "renders").iterdir()}
    assert "reference_v0_96x64.png" in renders and "x4_ssaa4_fragment_v2_96x64.png" in renders
    assert "original_1_diff_v1_96x64.png" in renders and "highlights_v2_96x64.png" in renders
    # The cost ratio is on both rows of a pair.
    pairs = table.groupby(["lod", "sampling", "view"])["cost_ratio"].nunique()
    assert (pairs == 1).all()
    # Accuracy is sane: the finest level per fragment is close to its own supersampled picture.
    finest = table[(table.lod == "x4") & (table["mode"] == "fragment")]
    assert (finest.ssim_ref > 0.95).all()


def test_killed_run_resumes_to_the_same_rows(complete, tmp_path):
    out = tmp_path / "killed"
    proc = run_cli(out)
    deadline = time.time() + 120
    while time.time() < deadline:
        path = out / "results.json"
        if path.exists() and len(json.loads(path.read_text())["rows"]) >= 4:
            break
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    partial = read_raw(out)  # complete, readable files, whatever moment the kill came
    assert 4 <= len(partial["rows"]) < 36 and partial["finished"] is None
    assert not [p for p in out.iterdir() if p.name.endswith(".tmp")]
    resumed = run_cli(out, "--resume")
    assert resumed.wait(timeout=300) == 0
    assert b"resume:" in resumed.stdout.read()
    _, a = rows_of(complete)
    _, b = rows_of(out)
    assert list(a[ORDER].itertuples(index=False)) == list(b[ORDER].itertuples(index=False))
    pd.testing.assert_frame_equal(a[ACCURACY], b[ACCURACY])


def test_bad_run_input_is_one_line(capsys, tmp_path):
    assert main(["run", "--model", "nothing.zip", "--out", str(tmp_path)]) == 2
    assert "nothing.zip: no such file or folder" in capsys.readouterr().err
    (tmp_path / "results.json").write_text("{broken")
    assert main(["run", *SMALL, "--out", str(tmp_path), "--resume"]) == 2
    assert "not a readable results file" in capsys.readouterr().err


@pytest.mark.slow
def test_quick_run_with_ablation(tmp_path):  # its assertions read no frame time: it runs beside other tests
    # One sampling: the ablation draws one sample a pixel whatever the run's samplings (ssaa4 doubled this test);
    # 320x180, a quarter of quick's pixels (28 s -> 12 s): per-vertex's shading SSIM still falls 0.999, 0.991, 0.953.
    assert main(["run", "--quick", "--samples", "1", "--sizes", "320x180", "--out", str(tmp_path), "--ablate",
                 "--no-report", "--rounds", "6", "--budget", "0.001"]) == 0
    doc = read_raw(tmp_path)
    assert len(doc["rows"]) == 3 * 1 * 3 * 2  # levels x samplings x views x modes
    terms = {(a["term"], a["mode"]) for a in doc["ablation"]}
    assert ("specular", "fragment") in terms and ("blend", "vertex") in terms
    assert set(doc["cost_model"]) == {"vertex", "fragment"} and set(doc["cost_model"]["vertex"]) == {"1"}
    assert np.isfinite(doc["cost_model"]["fragment"]["1"]["ms_per_mtri"])
    table = pd.DataFrame(doc["rows"])
    vertex = table[(table["mode"] == "vertex") & (table.sampling == "1")]
    shading = vertex.groupby("lod")["ssim_highlight_shading"].mean()  # accuracy, not time
    assert shading["original"] > shading["25%"] > shading["5%"]


TINY = ["--model", "builtin:sphere:8", "--levels", "1", "--sizes", "96x64", "--time-all", "--rounds", "6",
        "--budget", "0.001",
        "--samples", "1", "--no-report"]


def test_a_folder_holding_a_run_is_refused_replaced_with_force_and_resumed_only_when_the_same(tmp_path, capsys):
    out = str(tmp_path / "out")
    assert main(["run", *TINY, "--out", out]) == 0
    (tmp_path / "out" / "gate.json").write_text("{}")  # a stale gate of the old run
    assert main(["run", *TINY, "--out", out]) == 2
    assert "already holds a run; --resume finishes it, --force replaces it" in capsys.readouterr().err
    for change, what in ((["--model", "builtin:torus:8"], "model, model_hash"), (["--method", "pymeshlab"], "method"),
                         (["--rounds", "7"], "timing_plan")):
        assert main(["run", *TINY, *change, "--out", out, "--resume"]) == 2
        assert f"--resume of a different run: {what}" in capsys.readouterr().err
    assert main(["run", *TINY, "--out", out, "--resume"]) == 0
    assert "resume: 6 rows kept, 0 case(s) to run" in capsys.readouterr().out
    assert main(["run", *TINY, "--out", out, "--force"]) == 0
    (aside,) = [p for p in (tmp_path / "out").iterdir() if p.name.startswith("replaced-")]
    assert (aside / "results.json").exists() and (aside / "gate.json").exists()
    assert not (tmp_path / "out" / "gate.json").exists()  # the new run's report cannot show the old gate


def test_a_second_run_into_a_locked_folder_refuses(tmp_path, capsys):
    from bench.errors import BenchError
    from bench.store import ResultsStore
    from bench.results.document import Results
    first = ResultsStore(tmp_path, Results(model="a"))
    with pytest.raises(BenchError, match="in use by another shadebench run"):
        ResultsStore(tmp_path, Results(model="b"))
    first.close()
    ResultsStore(tmp_path, Results(model="b")).close()  # free again once the first is done


def test_repeated_sizes_and_levels_run_once_with_a_warning(tmp_path, capsys):
    argv = ["run", *TINY, "--sizes", "96x64,96x64", "--levels", "100%,1", "--out", str(tmp_path / "o")]
    assert main(argv) == 0
    err = capsys.readouterr().err
    assert "size 96x64 given more than once" in err and "a level given more than once" in err
    assert len(read_raw(tmp_path / "o")["rows"]) == 6


@pytest.mark.parametrize("argv, message", [
    (["--levels", "inf"], "--lod takes a level"), (["--rounds", "0"], "--rounds takes a finite number > 0"),
    (["--budget", "nan"], "--budget takes a finite number > 0"),
    (["--precision", "-1"], "--precision takes a finite number > 0"), (["--samples", "ssaa8"], "k\\*k samples"),
])
def test_bad_numbers_are_refused_by_the_parser(argv, message, capsys, tmp_path):
    with pytest.raises(SystemExit) as exit_info:
        main(["run", "--out", str(tmp_path), *argv])
    assert exit_info.value.code == 2 and re.search(message, capsys.readouterr().err)


def test_sizes_the_reference_cannot_draw_are_refused_up_front(tmp_path, capsys):
    assert main(["run", *TINY, "--sizes", "8192x4608", "--out", str(tmp_path)]) == 2
    assert "over the 16384 pixels a side GL allows; give a smaller --sizes (at most 4096 pixels" in capsys.readouterr().err
    assert not (tmp_path / "results.json").exists()


def test_a_picture_with_nothing_of_the_model_is_an_error(tmp_path, capsys):
    # A black model (Kd = Ks = 0: no diffuse or specular term is compiled, so the programs read no normal) on a
    # black background: every pixel of the reference is background, which must not score as perfect accuracy.
    part = {"alias": "black", "vertices": [0, 0, 0, 1, 0, 0, 0, 1, 0], "indices": [0, 1, 2], "Kd": [0, 0, 0]}
    (tmp_path / "black.json").write_text(json.dumps(part))
    scene = tmp_path / "black.toml"
    scene.write_text("background = [0.0, 0.0, 0.0]\n")
    argv = ["run", *TINY, "--model", str(tmp_path / "black.json"), "--scene", str(scene), "--out", str(tmp_path / "o")]
    assert main(argv) == 2
    assert "view 0 (front-left) shows nothing of the model at 96x64" in capsys.readouterr().err


def test_an_stl_without_highlights_ablates_and_reports(tmp_path, capsys):
    # STL carries no material: grey diffuse, no specular. Ablating its only lit term leaves a program without a
    # normal; every highlight metric is NaN with a reason, and the report and the answer are still written.
    import trimesh
    path = tmp_path / "ball.stl"
    trimesh.creation.icosphere(subdivisions=2).export(path)
    argv = ["run", *TINY[2:-1], "--model", str(path), "--ablate", "--out", str(tmp_path / "o")]
    assert main(argv) == 0
    doc = read_raw(tmp_path / "o")
    assert doc["finished"] and {a["term"] for a in doc["ablation"]} == {"diffuse", "two_sided"}
    assert all(r["ssim_highlight_ref"] is None and "no specular term" in r["highlight_note"] for r in doc["rows"])
    assert "no highlights to judge" in (tmp_path / "o" / "report.html").read_text()


FACTORIES = ("buffer", "vertex_array", "simple_vertex_array", "program", "texture", "depth_texture", "renderbuffer",
             "depth_renderbuffer", "framebuffer", "query", "sampler")


def test_every_gl_object_a_sweep_makes_is_released(gl, tmp_path, monkeypatch):
    # moderngl keeps no count of live objects, so count what is made: every factory of the context is wrapped, and
    # after each sweep (many cases: levels x samplings x views, the references, the calibration, the id pass)
    # every object made must have been released. Two sweeps: the count returns to zero after each, not only once.
    from bench.sweep import RunConfig, run_sweep
    from bench.timing import TimingPlan
    made = []

    def counting(name):
        factory = getattr(gl.ctx, name)

        def make(*args, **kwargs):
            obj = factory(*args, **kwargs)
            made.append((name, obj))
            return obj
        return make
    for name in FACTORIES:
        monkeypatch.setattr(gl.ctx, name, counting(name))

    def live():
        return sorted({name for name, obj in made if type(obj.mglo).__name__ != "InvalidObject"})
    for run in ("first", "second"):
        config = RunConfig(model="builtin:torus:12", levels=(0.25, 1.0), sizes=[(48, 32)], out=tmp_path / run,
                           samplings=("1", "msaa4", "ssaa4"), plan=TimingPlan(warmup=1, budget=0.001),
                           ablate=True)
        run_sweep(config, log=lambda *a: None, gl=gl)
        assert len(read_raw(tmp_path / run)["rows"]) == 2 * 3 * 3 * 2
        assert len(made) > 100 and not live(), live()
    kinds = {name for name, _ in made}
    assert {"buffer", "vertex_array", "program", "framebuffer", "renderbuffer", "texture"} <= kinds


def test_case_work_beside_the_timing_gives_the_same_rows(gl, tmp_path, monkeypatch):
    # The metrics and PNGs of a case run in a helper process beside the next case's timing where the frames draw
    # on a GPU, between cases on a software rasterizer (free_core). Pictures are deterministic, so every metric and
    # every PNG must be the same both ways, and the rows in the same order.
    from bench.sweep import plan as sweep  # where the sweep calls free_core
    from bench.casework import free_core
    from bench.sweep import RunConfig, run_sweep
    from bench.timing import TimingPlan
    assert free_core("llvmpipe (LLVM 15)", True)[0] is False and "between cases" in free_core("llvmpipe", True)[1]
    assert free_core("NVIDIA H100", False)[0] is (os.cpu_count() > 1)
    docs = {}
    for name, where in (("between", free_core(gl.renderer, True)), ("beside", (True, "beside, for this test"))):
        monkeypatch.setattr(sweep, "free_core", lambda *args, where=where: where)
        config = RunConfig(model="builtin:sphere:12", levels=(0.25, 1.0), sizes=[(48, 32)], out=tmp_path / name,
                           samplings=("1", "ssaa4"), plan=TimingPlan(warmup=1, budget=0.001), time_all=True)
        run_sweep(config, log=lambda *a: None, gl=gl)
        docs[name] = read_raw(tmp_path / name)
    assert docs["beside"]["case_work"]["beside_timing"] and not docs["between"]["case_work"]["beside_timing"]
    metrics = ACCURACY + ["psnr_ref", "bounded_by", "highlight_pixels", "regions"]
    rows = {name: [{k: r[k] for k in ["lod", "sampling", "view", "mode", *metrics]} for r in doc["rows"]]
            for name, doc in docs.items()}
    assert len(rows["beside"]) == 2 * 2 * 3 * 2 and rows["beside"] == rows["between"]
    for png in sorted((tmp_path / "between" / "renders").glob("*.png")):
        assert png.read_bytes() == (tmp_path / "beside" / "renders" / png.name).read_bytes(), png.name


def test_the_sweep_races_open_comparisons_through_gl_until_its_budget(gl, tmp_path):
    # A clock on which every frame takes exactly 1 ms: every ratio is 1, so every comparison is a tie and stays
    # open, and the racing times the open cases again through GL (sweep._retime) until the run's budget of timed
    # frames is spent. The rounds pool into the rows, and results.json records each phase.
    from bench.sweep import RunConfig, run_sweep
    from bench.timing import TimingPlan

    class Ticks:
        now = 0.0

        def __call__(self):
            self.now += 0.001  # a frame reads the clock at its start and at its end: 1 ms apart
            return self.now
    config = RunConfig(model="builtin:sphere:12", levels=(0.25, 1.0), sizes=[(48, 32)], samplings=("1",),
                       out=tmp_path / "race", plan=TimingPlan(warmup=1, budget=0.01, min_rounds=6),
                       total_budget=0.4, clock=Ticks(), time_all=True)
    run_sweep(config, log=lambda *a: None, gl=gl)
    doc = read_raw(tmp_path / "race")
    record = doc["decisions"]
    assert record["first_pass"]["tied"] > 0 and record["race"]["steps"] >= 1
    assert record["stopped"] == "timing budget spent" and record["final"]["tied"] > 0
    assert 0.4 <= record["first_pass"]["timed_s"] + record["race"]["timed_s"] < 0.4 + 0.01
    raced = [r for r in doc["rows"] if r["rounds_raced"]]
    assert raced and sum(c["rounds"] for c in record["race"]["cases"]) * 2 == sum(r["rounds_raced"] for r in raced)
    for r in doc["rows"]:
        assert len(r["ratios"]) == len(r["calibration_ratios"]) == r["rounds"] and r["frames"] == r["rounds"] * r["batch"]
        assert r["frame_ms"] == pytest.approx(1.0) and r["cost_ratio"] == pytest.approx(1.0)
    answer = json.loads((tmp_path / "race" / "answer.json").read_text())
    # sphere:12's 25% is a level of its own (sphere:8's was the original's mesh, now kept once as the original):
    # a target only one configuration reaches is decided with nothing to race; the one two reach stays tied. Every
    # ratio is exactly 1, so the tie's bound is the spread between timing designs of the two levels' triangles
    # alone (bench.analysis.decisions.DESIGN_SPREAD): exp(0.05 |ln(t_b / t_a)|) - 1.
    from bench.analysis.decisions import DESIGN_SPREAD
    triangles = sorted({r["triangles"] for r in doc["rows"]})
    bound = f"tied within ±{100 * (np.exp(DESIGN_SPREAD * np.log(triangles[-1] / triangles[0])) - 1):.1f}%"
    statuses = [t["status"] for s in answer["sizes"] for t in s["targets"] if t["reached"]]
    assert bound in statuses and set(statuses) <= {bound, "decided"}, (bound, statuses)
