"""Hostile input round seven (a session's pass of 714 cases from the command line; the tally is in the
session's closing note): each finding reproduced from the command line. Every refusal is one line and exit 2, and what
was there is intact afterwards."""
from __future__ import annotations

import json

import pytest

from bench.gate import make_baseline
from tests.test_bench_gate import pair, results
from tests.test_hostile_four import cli, digest
from tests.test_limits_results import one_error_line


# Outputs ---------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("argv", [
    lambda f, t: ["render", "--model", "builtin:sphere:8", "--mode", "fragment", "--size", "48x32", "--out", f"{f}/"],
    lambda f, t: ["baseline", "--from", t / "run", "--out", f"{f}/"],
    lambda f, t: ["compare", t / "run", t / "run2", "--out", f"{f}/"],
])
def test_a_file_output_written_as_a_folder_does_not_replace_a_file(tmp_path, argv):
    # `--out plainfile/` (a trailing slash: the user means a folder) replaced the file plainfile with the output,
    # exit 0: the slash was dropped where the path entered.
    results(tmp_path / "run", pair() + pair("25%"))
    results(tmp_path / "run2", pair() + pair("25%"))
    held = tmp_path / "held"
    held.mkdir()
    (held / "notes.txt").write_text("mine")
    before = digest(held)
    code, err = cli(argv(held / "notes.txt", tmp_path))
    assert code == 2 and "ends with '/', the name of a folder" in err.splitlines()[-1], err  # argparse's
    assert digest(held) == before


# Documents -------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("argv", [
    lambda b: ["gate", "--baseline", b.parent / "base.json", "--current", b],
    lambda b: ["baseline", "--from", b, "--out", b.parent / "b.json"],
    lambda b: ["compare", b.parent / "A", b, "--out", b.parent / "page.html"],
])
def test_a_row_of_a_level_neither_the_plan_nor_the_ladder_holds_is_refused(tmp_path, argv):
    # A row relabelled to a level the run never planned (nor its ladder holds) was read as a configuration of its
    # own: the report named "per-vertex at 7%" the cheapest that reaches 0.98, decided, from one view's row. (A
    # suite's merged results hold its searches' levels in the ladder, not the plan: tests/test_suite.py.)
    make_baseline(results(tmp_path / "A", pair() + pair("25%")), tmp_path / "base.json")
    b = results(tmp_path / "B", pair() + pair("25%"))
    doc = json.loads((b / "results.json").read_text())
    doc["rows"][0]["lod"] = "7%"
    (b / "results.json").write_text(json.dumps(doc))
    before = digest(b)
    code, err = cli(argv(b))
    assert code == 2 and "rows[0] is at level '7%'" in one_error_line(err), err
    assert {k: v for k, v in digest(b).items() if k != ".lock"} == before  # the gate takes the folder's lock


# The run and its options -----------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def finished_run(tmp_path_factory):
    """A finished run of builtin:sphere:16 at two levels, 48x32, one sampling."""
    from tests.test_hostile_five import SPHERE
    out = tmp_path_factory.mktemp("hostile-seven") / "run"
    code, err = cli(["run", *SPHERE, "--model", "builtin:sphere:16", "--levels", "0.25,1", "--out", out])
    assert code == 0, err
    return out


@pytest.mark.parametrize("option", [["--sizes", "64x36"], ["--samples", "ssaa4"]])
def test_a_resume_that_plans_fewer_cases_than_the_folders_run_is_refused(finished_run, tmp_path, option):
    # `run --resume --sizes 64x36` on a run of 48x32 ran the new size and wrote a results.json whose plan no longer
    # held the old rows: the report failed, and report, gate, baseline and every later --resume refused the folder
    # as "damaged or edited by hand".
    import shutil
    from tests.test_hostile_five import SPHERE
    out = tmp_path / "run"
    shutil.copytree(finished_run, out)
    before = digest(out)
    code, err = cli(["run", *SPHERE, "--model", "builtin:sphere:16", "--levels", "0.25,1", *option, "--out", out,
                     "--resume"])
    assert code == 2 and "--resume of a different run" in one_error_line(err) and "48x32, sampling 1" in err, err
    assert digest(out) == before
    assert cli(["report", out])[0] == 0


def test_a_resume_that_adds_a_size_keeps_the_folders_run(finished_run, tmp_path):
    # More cases than the folder's run (and a level left out, kept as the folder's): the old ones are kept, the
    # new ones run, the document reads as one run.
    import shutil
    from tests.test_hostile_five import SPHERE
    out = tmp_path / "run"
    shutil.copytree(finished_run, out)
    code, err = cli(["run", *SPHERE, "--model", "builtin:sphere:16", "--levels", "1", "--sizes", "48x32,64x36",
                     "--out", out, "--resume"])
    assert code == 0, err
    assert cli(["report", out])[0] == 0
    assert {(r["width"], r["height"]) for r in json.loads((out / "results.json").read_text())["rows"]} == \
        {(48, 32), (64, 36)}


# Meshes and scenes -----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("text, key", [("[[lights]]\nposition = [0.0, 0.0, 1e308]\n", "lights[0].position[2]"),
                                       ("[[views]]\nazimuth = 1e39\n", "views[0].azimuth"),
                                       ("[materials.sphere]\nks = [1e300, 0.0, 0.0]\n", "materials.sphere.ks[0]")])
def test_a_scene_number_beyond_a_gl_float_is_refused(tmp_path, text, key):
    # A light at z = 1e308 is finite as TOML reads it and inf as the GPU does: the render went on with a numpy
    # warning that named no file ("overflow encountered in cast"), and a run judged pictures with no highlight.
    scene = tmp_path / "scene.toml"
    scene.write_text(text)
    png = tmp_path / "a.png"
    code, err = cli(["render", "--model", "builtin:sphere:8", "--mode", "vertex", "--size", "48x32", "--scene", scene,
                     "--out", png])
    line = one_error_line(err)
    assert code == 2 and str(scene) in line and key in line and "3.4e+38" in line, err
    assert not png.exists()


# Bounds of what a run writes ---------------------------------------------------------------------------------------
def test_a_precision_its_results_could_not_hold_is_refused_where_it_enters(tmp_path):
    # `run --precision 1e16` ran every case, then refused its own results.json ("rows[1].precision_target is not a
    # number > 0 ...: the file is damaged or was edited by hand"): numbers in results are at most 1e15.
    from tests.test_hostile_five import SPHERE
    out = tmp_path / "run"
    code, err = cli(["run", *SPHERE, "--levels", "1", "--precision", "1e16", "--out", out])
    assert code == 2 and "--precision takes at most" in err.splitlines()[-1], err
    assert not out.exists()


@pytest.mark.parametrize("timing", ["budget = 1e300", "precision = 1e16", "lead_in_below = 1e16",
                                    "max_rounds = 100000000000000000000"])
def test_a_suite_timing_its_results_could_not_hold_is_refused_where_it_enters(tmp_path, timing):
    # [suite.timing] budget = 1e300 ran the tasks, whose results.json the suite's own reader then refused as
    # damaged; at full size the merge failed with a traceback (IndexError in the slices' merge).
    suite = tmp_path / "s.toml"
    suite.write_text('[suite]\nname = "x"\nsizes = [[48, 32]]\nlevels = [1.0]\nsamples = ["1"]\nquick = true\n'
                     f'[suite.timing]\n{timing}\n[[model]]\nsource = "builtin:sphere:8"\n')
    out = tmp_path / "out"
    code, err = cli(["suite", suite, "--out", out, "--quiet"])
    key = timing.split()[0]
    assert code == 2 and f"timing.{key} is" in one_error_line(err) and str(suite) in err, err
    assert not out.exists()


@pytest.mark.parametrize("command", [["render", "--mode", "vertex", "--size", "48x32", "--out", "{tmp}/a.png"],
                                     ["lod"], ["predict", "--sizes", "48x32", "--out", "{tmp}/p"]])
def test_an_empty_model_is_named_empty_not_read_as_the_working_folder(tmp_path, monkeypatch, command):
    # `--model ""` (an unset variable in a script) was read as the working folder: its JSON files were parsed as
    # parts, and the refusal named one of them ("base.json: missing field 'vertices'"), a file never given.
    monkeypatch.chdir(tmp_path)
    (tmp_path / "notes.json").write_text("{}")
    code, err = cli([command[0], "--model", "", *(a.format(tmp=tmp_path) for a in command[1:])])
    assert code == 2 and "--model is empty" in err.splitlines()[-1] and "notes.json" not in err, err


# Outputs through a link --------------------------------------------------------------------------------------------
def test_the_gate_writes_its_own_files_into_a_run_given_through_a_link(tmp_path):
    # `gate --current LINK` (LINK -> the run's folder) was refused: "LINK/gate.json is a file of the results in
    # RUN (its gate.json); a run's folder holds only what its own commands write there", of the gate's own file.
    run = results(tmp_path / "run", pair() + pair("25%"))
    make_baseline(run, tmp_path / "base.json")
    (tmp_path / "link").symlink_to(run)
    code, err = cli(["gate", "--baseline", tmp_path / "base.json", "--current", tmp_path / "link", "--html"])
    assert code == 0, err
    assert (run / "gate.json").is_file() and (run / "compare.html").is_file()


def test_run_force_replaces_a_run_given_through_a_link(tmp_path):
    from tests.test_hostile_five import SPHERE
    out = tmp_path / "run"
    argv = ["run", *SPHERE, "--levels", "1"]
    assert cli([*argv, "--out", out])[0] == 0
    (tmp_path / "link").symlink_to(out)
    code, err = cli([*argv, "--out", tmp_path / "link", "--force"])
    assert code == 0, err
    assert len([p for p in out.iterdir() if p.name.startswith("replaced-")]) == 1


# Documents the report reads beside the results -------------------------------------------------------------------
def test_a_gate_verdict_the_gate_never_writes_is_left_out_of_the_report(tmp_path):
    # gate.json's verdict was any text: a hand-edited "PASS but actually" was shown as "Gate: PASS but actually"
    # at the top of the report and the summary. The gate writes "pass" or "fail".
    from tests.test_hostile_five import SPHERE
    out = tmp_path / "run"
    assert cli(["run", *SPHERE, "--levels", "1", "--out", out])[0] == 0
    make_baseline(out, tmp_path / "base.json")
    assert cli(["gate", "--baseline", tmp_path / "base.json", "--current", out])[0] == 0
    doc = json.loads((out / "gate.json").read_text())
    doc["verdict"] = "PASS but actually"
    (out / "gate.json").write_text(json.dumps(doc))
    code, err = cli(["report", out])
    assert code == 0 and "gate.json: not a gate file as `shadebench gate` writes it (verdict" in err, err
    assert "PASS but actually" not in (out / "summary.md").read_text()
