"""Issue 29, hostile input round five (a fresh pass of 333 cases by a helper, 14 findings): each finding that was
a traceback, data loss or a refusal in the wrong place, reproduced from the command line. Every refusal is one
line and exit 2, and what was there is intact afterwards."""
from __future__ import annotations

import json
import os
import stat

import pytest

from bench.store import claim
from tests.test_bench_gate import pair, results
from tests.test_hostile_four import cli
from tests.test_limits_results import one_error_line

SPHERE = ["--model", "builtin:sphere:8", "--sizes", "48x32", "--samples", "1", "--rounds", "6", "--budget", "0.001",
          "--total-budget", "0.001", "--quiet", "--no-report"]


# Output paths ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("argv", [
    lambda out, run: ["render", "--model", "builtin:sphere:8", "--mode", "vertex", "--size", "48x32", "--out", out],
    lambda out, run: ["baseline", "--from", run, "--out", out],
    lambda out, run: ["compare", run, run, "--out", out],
    lambda out, run: ["history", run, "--out", out],
])
def test_an_output_that_is_a_fifo_or_device_is_refused_not_replaced(tmp_path, argv):
    # `render --out /dev/null` (as root) replaced the device with an empty regular file: the atomic writer renames
    # a new file over the path. A FIFO stands in for the device here.
    run = results(tmp_path / "run", pair())
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    code, err = cli(argv(fifo, run))
    assert code == 2 and "is not a regular file (a device, FIFO or socket)" in one_error_line(err), err
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)


def test_two_outputs_of_one_command_on_one_file_are_refused(tmp_path):
    # `history RUN --out h.html --json h.html` wrote the page, then the JSON over it: the page was lost.
    run = results(tmp_path / "run", pair())
    page = tmp_path / "h.html"
    code, err = cli(["history", run, "--out", page, "--json", page])
    assert code == 2 and "is given for two of this command's outputs" in one_error_line(err), err
    assert not page.exists()


def test_run_out_on_a_file_names_the_option_and_the_fix(tmp_path):
    # It printed `shadebench: error: PATH: File exists`, naming neither --out nor what to give.
    target = tmp_path / "target.txt"
    target.write_text("mine")
    code, err = cli(["run", *SPHERE, "--levels", "1", "--out", target])
    assert code == 2 and f"--out {target}: {target} is a file, not a folder" in one_error_line(err), err
    assert target.read_text() == "mine"


# Values refused where they enter --------------------------------------------------------------------------------
@pytest.mark.parametrize("samples", ["3", "msaa3", "msaa6"])
def test_an_msaa_count_gl_cannot_draw_is_refused_at_the_option(tmp_path, samples):
    # `--samples 3` reached moderngl: `_moderngl.Error: the number of samples is invalid`, a traceback.
    code, err = cli(["run", *SPHERE[:4], "--samples", samples, "--levels", "1", "--out", tmp_path / "o"])
    assert code == 2 and "MSAA takes a power of 2 samples a pixel" in err.splitlines()[-1], err
    assert not (tmp_path / "o").exists()


def test_a_level_too_small_to_hold_a_triangle_is_refused_at_the_option(tmp_path):
    # `--levels 1e-30` built the ladder and was refused only when its rows were saved, as a damaged results file.
    code, err = cli(["run", *SPHERE, "--levels", "1e-30,1", "--out", tmp_path / "o"])
    assert code == 2 and "at least 1e-06" in err.splitlines()[-1], err
    assert not (tmp_path / "o").exists()


def test_an_obj_face_that_indexes_vertex_0_is_refused(tmp_path):
    # OBJ counts from 1; `f 0 1 2` was read as a triangle of 2 vertices, exit 0.
    obj = tmp_path / "zero.obj"
    obj.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n")
    code, err = cli(["lod", "--model", obj, "--levels", "1"])
    assert code == 2 and "line 4: face index 0" in one_error_line(err) and "start at 1" in err, err


def test_a_row_of_a_view_the_scene_does_not_have_is_refused(tmp_path):
    # A row edited to view 99 (the scene has 0 to 2) passed `report` and reached answer.json; every reader refuses
    # it now (here `baseline`, on a made-up run).
    run = results(tmp_path / "run", pair())
    doc = json.loads((run / "results.json").read_text())
    doc["scene"]["views"] = [{"azimuth": a, "elevation": 10.0, "distance": 3.0, "fov": 40.0, "name": f"v{i}"}
                             for i, a in enumerate((0.0, 120.0, 240.0))]
    views = 3
    doc["rows"][0]["view"] = 99
    (run / "results.json").write_text(json.dumps(doc))
    code, err = cli(["baseline", "--from", run, "--out", tmp_path / "b.json"])
    assert code == 2 and f"rows[0].view is 99, and the document's scene has views 0 to {views - 1}" in \
        one_error_line(err), err


# A run's folder, interrupted or finished -----------------------------------------------------------------------
@pytest.mark.slow  # 14 s alone: the search it resumes bisects between levels; a smaller sphere has none to search
def test_a_run_interrupted_before_its_crossover_search_resumes(tmp_path, monkeypatch):
    # Interrupted after every accuracy case was saved and before the search: --resume died with
    # KeyError ((64, 36), '1') in bench/sweep/search.py (the finest level's pictures were drawn only with a case).
    from bench.sweep import run as sweep_run
    from bench.results.document import read_results
    out = tmp_path / "o"
    argv = ["run", "--model", "builtin:sphere", "--levels", "0.25,0.5,1", "--sizes", "64x36", "--samples", "1",
            "--rounds", "6", "--budget", "0.05", "--total-budget", "0.5", "--quiet", "--no-report", "--out", out]
    searched = sweep_run.search_crossovers

    def interrupted(run):
        raise KeyboardInterrupt
    monkeypatch.setattr(sweep_run, "search_crossovers", interrupted)
    assert cli(argv)[0] == 130
    monkeypatch.setattr(sweep_run, "search_crossovers", searched)
    kept = len(read_results(out).rows)
    code, err = cli([*argv, "--resume"])
    assert code == 0, err
    done = read_results(out)
    assert done.searches and len(done.rows) > kept and done.finished  # the search ran, on the kept accuracy pass


def test_a_run_keeps_its_lock_while_it_writes_its_report(tmp_path):
    # The lock was released before the report was written: a `run --force` started then got the folder, and the
    # old run's report.html and summary.md landed in the new run's folder.
    from bench.errors import BenchError
    from bench.sweep import RunConfig, run_sweep
    from bench.timing import TimingPlan
    seen = []

    def then(folder):
        with pytest.raises(BenchError, match="in use by another shadebench run"):
            claim(folder, force=True)
        seen.append(folder)
    config = RunConfig(model="builtin:sphere:8", levels=(1.0,), sizes=[(48, 32)], samplings=("1",),
                       out=tmp_path / "o", plan=TimingPlan(warmup=1, budget=0.001), total_budget=0.001,
                       check_factor=0)
    assert run_sweep(config, log=lambda *a: None, then=then) == seen[0]
    claim(seen[0], resume=True).close()  # released once the run returns


@pytest.mark.parametrize("where", ["renders", "model"])
def test_a_run_into_another_runs_renders_or_its_models_folder_is_refused(tmp_path, where):
    # `run --out BASE/renders` nested a run among another run's pictures; `run --out MODEL_DIR` (a folder of
    # partN.json) wrote results.json, renders/ ... beside the model's own parts. Both were accepted.
    base = results(tmp_path / "base", pair())
    (base / "renders").mkdir(exist_ok=True)
    model = tmp_path / "parts"
    model.mkdir()
    (model / "part0.json").write_text(json.dumps({"vertices": [0, 0, 0, 1, 0, 0, 0, 1, 0], "indices": [0, 1, 2]}))
    out = base / "renders" / "run" if where == "renders" else model
    argv = ["run", "--model", model if where == "model" else "builtin:sphere:8", *SPHERE[2:], "--levels", "1",
            "--out", out]
    before = sorted(p.name for p in out.parent.iterdir())
    code, err = cli(argv)
    says = "is a file of the results in" if where == "renders" else "is an input of this command"
    assert code == 2 and says in one_error_line(err), err
    assert sorted(p.name for p in out.parent.iterdir()) == before
