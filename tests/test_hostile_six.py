"""Issue 36, hostile input round five, second pass (about 384 cases by a session, 14 findings; items 7 and 8 are
issue 33's): each finding reproduced from the command line, by area: outputs, the gate and compare, documents,
history, the run and its options. Every refusal is one line and exit 2, and what was there is intact afterwards."""
from __future__ import annotations

import json

import pytest

from bench.gate import make_baseline
from tests.test_bench_gate import pair, results
from tests.test_hostile_four import cli, digest
from tests.test_limits_results import one_error_line


# Outputs ---------------------------------------------------------------------------------------------------------
@pytest.fixture
def folder_of_baselines(tmp_path):
    """A folder holding three baselines (car-a, car-b, car-c) of made-up runs, as a history of three commits."""
    held = tmp_path / "history"
    held.mkdir()
    for name in "abc":
        make_baseline(results(tmp_path / f"run-{name}", pair() + pair("25%")), held / f"car-{name}.json")
    return held


@pytest.mark.parametrize("outputs", [
    lambda held: ["--out", held / "car-b.html"],  # its --json defaults to car-b.json, beside the page
    lambda held: ["--out", held.parent / "h.html", "--json", held / "car-c.json"],
])
def test_history_refuses_to_write_over_a_baseline_found_in_a_folder_it_reads(folder_of_baselines, outputs):
    # Both replaced a baseline the command itself read from the folder, exit 0; a later `history FOLDER` counted
    # two runs where there had been three.
    held = folder_of_baselines
    before = digest(held)
    code, err = cli(["history", held, *outputs(held)])
    assert code == 2 and "is an input of this command" in one_error_line(err), err
    assert digest(held) == before


def test_history_writes_its_own_json_into_the_folder_it_reads(folder_of_baselines):
    # The folder's own history.json is passed over when read, and rewritten by the next history: not an input.
    held = folder_of_baselines
    for _ in range(2):
        code, err = cli(["history", held, "--out", held / "history.html"])
        assert code == 0, err
    assert json.loads((held / "history.json").read_text())["runs"][2]["name"].endswith("car-c.json")


@pytest.mark.parametrize("argv", [
    lambda a, b, base: ["compare", base, a, "--out", b / "compare.html"],
    lambda a, b, base: ["compare", base, b, "--out", b / "compare.html"],
    lambda a, b, base: ["history", a, "--out", b / "compare.html"],
])
def test_no_other_command_writes_over_the_gates_page_in_a_run(tmp_path, argv):
    # `gate --html` writes compare.html into the run it gates; the run's own files did not list it, so compare's
    # or history's --out there replaced that run's gate page.
    a, b = (results(tmp_path / n, pair() + pair("25%")) for n in "AB")
    base = tmp_path / "base.json"
    make_baseline(a, base)
    assert cli(["gate", "--baseline", base, "--current", b, "--html"])[0] == 0
    before = digest(b)
    code, err = cli(argv(a, b, base))
    assert code == 2 and ("is an input of this command" in err or "is a file of the results in" in err), err
    assert one_error_line(err) and digest(b) == before


def test_run_force_moves_the_old_runs_gate_page_aside(tmp_path):
    # `run --force` moved the old run's files aside but left its compare.html beside the new run.
    from tests.test_hostile_five import SPHERE
    out = tmp_path / "o"
    argv = ["run", *SPHERE, "--levels", "1", "--out", out]
    assert cli(argv)[0] == 0
    make_baseline(out, tmp_path / "base.json")
    assert cli(["gate", "--baseline", tmp_path / "base.json", "--current", out, "--html"])[0] == 0
    page = (out / "compare.html").read_bytes()
    code, err = cli([*argv, "--force"])
    assert code == 0, err
    aside = [p for p in out.iterdir() if p.name.startswith("replaced-")]
    assert not (out / "compare.html").exists() and len(aside) == 1
    assert (aside[0] / "compare.html").read_bytes() == page


# The gate and compare ----------------------------------------------------------------------------------------
#: A small real run of builtin:car: two levels at 64x36, one sampling, no search, six short rounds a case (by
#: default its original level's per-vertex configuration is placed: 13 s a run here, under the shared load).
CAR = ["run", "--model", "builtin:car", "--levels", "0.05,1", "--sizes", "64x36", "--samples", "1", "--no-search",
       "--rounds", "6", "--budget", "0.01", "--total-budget", "0.1", "--quiet", "--no-report"]


@pytest.fixture(scope="module")
def placed_and_timed(tmp_path_factory):
    """The same code run twice: by default (what the answer does not depend on is placed, its FLIP not computed)
    and with --time-all (every configuration timed, FLIP for each); a baseline of each."""
    root = tmp_path_factory.mktemp("placed-and-timed")
    runs = {}
    for name, option in (("placed", "--no-time-all"), ("timed", "--time-all")):
        code, err = cli([*CAR, option, "--out", root / name])
        assert code == 0, err
        make_baseline(root / name, root / f"{name}.json")
        runs[name] = (root / name, root / f"{name}.json")
    return runs


@pytest.mark.parametrize("baseline, current", [("timed", "placed"), ("placed", "timed")])
def test_the_gate_passes_a_default_run_against_a_time_all_run_of_the_same_code(placed_and_timed, baseline, current):
    # A placed configuration has no FLIP by design; "flip_ref: n/a on one side" was a change: two runs of the
    # same code failed the gate ("gate FAIL: 9 changed" on this run of the issue). The time tolerance is wide: six
    # rounds a case on a shared machine are noise, and the accuracy checks are what this is about.
    from bench.results.document import read_results
    placed = [r for r in read_results(placed_and_timed["placed"][0]).rows if r.timing.placed]
    assert placed and all(r.accuracy.flip_ref != r.accuracy.flip_ref for r in placed)  # NaN: not computed
    folder = placed_and_timed[current][0]
    code, err = cli(["gate", "--baseline", placed_and_timed[baseline][1], "--current", folder,
                     "--time-tolerance", "0.9"])
    gate = json.loads((folder / "gate.json").read_text())
    assert code == 0 and gate["verdict"] == "pass", [c for c in gate["checks"] if c["verdict"] == "changed"]
    flip = [c for c in gate["checks"] if c["metric"].startswith("flip_ref") and c["baseline"] != c["current"]]
    unmeasured = [c for c in flip if None in (c["baseline"], c["current"])]
    assert unmeasured and {c["verdict"] for c in unmeasured} == {"not compared"}
    assert gate["counts"]["not compared"] == len(unmeasured) == len(placed)  # one flip_ref check a placed row


def test_compare_does_not_list_an_unmeasured_flip_as_an_accuracy_change(placed_and_timed, tmp_path):
    page = tmp_path / "page.html"
    code, err = cli(["compare", placed_and_timed["timed"][0], placed_and_timed["placed"][0], "--out", page,
                     "--time-tolerance", "0.9"])
    assert code == 0, err
    assert "no case changed beyond" in page.read_text()


# Paths -----------------------------------------------------------------------------------------------------------
@pytest.fixture
def loop(tmp_path):
    """A symbolic link that points at a link that points back at it (`ln -s b a; ln -s a b`)."""
    (tmp_path / "a").symlink_to(tmp_path / "b")
    (tmp_path / "b").symlink_to(tmp_path / "a")
    return tmp_path / "a"


@pytest.mark.parametrize("argv", [
    lambda loop, run, base: ["run", "--model", loop, "--out", loop.parent / "o"],
    lambda loop, run, base: ["run", "--scene", loop, "--out", loop.parent / "o"],
    lambda loop, run, base: ["run", "--out", loop],
    lambda loop, run, base: ["run", "--out", loop / "sub"],
    lambda loop, run, base: ["render", "--mode", "vertex", "--out", loop],
    lambda loop, run, base: ["render", "--mode", "vertex", "--model", loop, "--out", loop.parent / "x.png"],
    lambda loop, run, base: ["history", loop, "--out", loop.parent / "h.html"],
    lambda loop, run, base: ["history", run, "--out", loop],
    lambda loop, run, base: ["history", run, "--out", loop.parent / "h.html", "--json", loop],
    lambda loop, run, base: ["compare", loop, run, "--out", loop.parent / "c.html"],
    lambda loop, run, base: ["compare", base, loop, "--out", loop.parent / "c.html"],
    lambda loop, run, base: ["compare", base, run, "--out", loop],
    lambda loop, run, base: ["gate", "--baseline", loop, "--current", run],
    lambda loop, run, base: ["gate", "--baseline", base, "--current", loop],
    lambda loop, run, base: ["baseline", "--from", loop, "--out", loop.parent / "b.json"],
    lambda loop, run, base: ["baseline", "--from", run, "--out", loop],
    lambda loop, run, base: ["suite", loop, "--out", loop.parent / "s"],
    lambda loop, run, base: ["suite", loop.parent / "suite.toml", "--out", loop],
    lambda loop, run, base: ["batches", "--json", loop],
    lambda loop, run, base: ["fetch", "nissan-gtr", "--dest", loop],
])
def test_a_symlink_loop_given_as_any_path_is_refused_in_one_line(loop, argv):
    # run, render, history, compare, gate, baseline and suite ended in a traceback (RuntimeError "Symlink loop",
    # OSError [Errno 40]); report and lod already answered in one line.
    run = results(loop.parent / "run", pair())
    make_baseline(run, loop.parent / "base.json")
    code, err = cli(argv(loop, run, loop.parent / "base.json"))
    assert code == 2 and "Traceback" not in err, err
    assert f"{loop}" in err.splitlines()[-1] and "a loop of symbolic links" in err.splitlines()[-1], err
    assert not (loop.parent / "o").exists() and not (loop.parent / "s").exists()


# Documents -------------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    """A small finished run of builtin:sphere:8 (one level, 48x32, every case timed) and a baseline of it."""
    from tests.test_hostile_five import SPHERE
    root = tmp_path_factory.mktemp("small-run")
    code, err = cli(["run", *SPHERE, "--levels", "0.5,1", "--time-all", "--out", root / "run"])
    assert code == 0, err
    make_baseline(root / "run", root / "base.json")
    return root / "run", root / "base.json"


def edited(small_run, tmp_path, edit) -> object:
    """A copy of the small run whose results.json `edit(doc)` changed (its answer.json removed: it is of the
    results as they were)."""
    import shutil
    folder = tmp_path / "edited"
    shutil.copytree(small_run[0], folder)
    doc = json.loads((folder / "results.json").read_text())
    edit(doc)
    (folder / "results.json").write_text(json.dumps(doc))
    (folder / "answer.json").unlink(missing_ok=True)
    return folder


@pytest.mark.parametrize("argv", [
    lambda run, base, out: ["report", run],
    lambda run, base, out: ["compare", base, run, "--out", out / "c.html"],
    lambda run, base, out: ["history", base, run, "--out", out / "h.html"],
    lambda run, base, out: ["gate", "--baseline", base, "--current", run],
])
def test_a_row_with_more_samples_than_a_run_writes_is_refused_naming_it(small_run, tmp_path, argv):
    # 2,000,000 samples_ms in one row (an 8 MB file, under the results size limit): report, compare and history
    # asked numpy for 59.6 GiB for the bootstrap and died with its MemoryError.
    from meshes.limits import MAX_ROW_SAMPLES

    def many(doc):  # one more than a row may hold: the same refusal as 2,000,000, faster to write and read
        doc["rows"][0]["samples_ms"] = [1.0] * (MAX_ROW_SAMPLES + 1)
    folder = edited(small_run, tmp_path, many)
    code, err = cli(argv(folder, small_run[1], tmp_path))
    line = one_error_line(err)
    assert code == 2 and "rows[0].samples_ms" in line and f"at most {MAX_ROW_SAMPLES:,} values" in line, err
    assert f"found a list of {MAX_ROW_SAMPLES + 1:,} values" in line


def test_the_bootstrap_draws_many_samples_a_block_at_a_time(monkeypatch):
    # The bootstrap of a median drew (draws, n) indices at once: 59.6 GiB for 2,000,000 samples. In blocks of
    # BOOTSTRAP_BLOCK values its memory is bounded; at or under one block it is the one draw it was (the same
    # numbers as before for every row a run writes at its defaults).
    import tracemalloc

    import numpy as np

    from bench.analysis import decisions
    x = np.random.default_rng(1).random(1000)
    one = np.median(x[decisions.generator("x").integers(0, x.size, size=(400, x.size))], axis=1)
    assert np.array_equal(decisions.resampled_medians(x, decisions.generator("x"), 400), one)
    monkeypatch.setattr(decisions, "BOOTSTRAP_BLOCK", 1 << 14)  # 16 draws of 1000 a block
    rng = decisions.generator("x")
    blocks = np.concatenate([np.median(x[rng.integers(0, x.size, size=(16, x.size))], axis=1) for _ in range(25)])
    tracemalloc.start()
    blocked = decisions.resampled_medians(x, decisions.generator("x"), 400)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert np.array_equal(blocked, blocks)
    assert peak < 4 * 8 * (1 << 14) + 8 * 400 * 2  # a few blocks' arrays, and the draws: not 400 x 1000 x 8 bytes


def test_a_run_whose_rounds_and_batch_would_hold_more_samples_than_a_row_may_is_refused(tmp_path):
    # The bound on what a row may hold is the timing's too: --rounds 10000 --batch 11 would time 110,000 frames of
    # a mode a case, and the run's own results.json would be refused.
    from meshes.limits import MAX_ROW_SAMPLES
    from tests.test_hostile_five import SPHERE
    rounds = 10_000
    batch = MAX_ROW_SAMPLES // rounds + 1
    code, err = cli(["run", *SPHERE, "--levels", "1", "--rounds", rounds, "--batch", batch, "--out", tmp_path / "o"])
    line = one_error_line(err)
    assert code == 2 and f"--rounds {rounds} x --batch {batch}" in line and f"{MAX_ROW_SAMPLES:,}" in line, err
    assert not (tmp_path / "o").exists()


def test_a_run_times_a_case_in_no_more_frames_than_a_row_may_hold(tmp_path, monkeypatch):
    # The bound where the document is read is the sweep's too: the first pass and the racing stop a case there,
    # so a run's own results.json is never refused for it. A bound of 24 frames here: 12 rounds of 2, where the
    # plan's precision (unreachable) and budget would go on to its 400.
    from bench.results import schema
    from bench.results.document import read_results
    from meshes import limits
    from tests.test_hostile_five import SPHERE
    monkeypatch.setattr(limits, "MAX_ROW_SAMPLES", 24)
    monkeypatch.setattr(schema, "MAX_ROW_SAMPLES", 24)
    argv = ["run", *SPHERE, "--levels", "1", "--time-all", "--budget", "5", "--precision", "1e-9",
            "--total-budget", "20", "--batch", "2", "--out", tmp_path / "o"]
    code, err = cli(argv)
    assert code == 0, err
    rows = read_results(tmp_path / "o").rows
    held = [len(r.timing.samples_ms) for r in rows] + [len(r.timing.calibration_samples_ms) for r in rows]
    assert max(held) == 24 and {r.timing.timing_stop for r in rows} == {"max_rounds"}
    assert cli(["report", tmp_path / "o"])[0] == 0


def test_the_racing_gives_a_case_no_rounds_past_what_a_row_may_hold(monkeypatch):
    # The race's steps double a case's rounds (6, 12, 24 ...) until its comparison is decided: each is cut to what
    # the case's rows still have room for, and a case whose rows are full is timed no more.
    from bench.sweep.timed import within_row
    from bench.timing import TimingPlan
    from meshes import limits
    monkeypatch.setattr(limits, "MAX_ROW_SAMPLES", 24)
    step = TimingPlan(min_rounds=1, max_rounds=48)
    assert within_row(step, 2, held=12).max_rounds == 6  # 12 frames held, room for 12 more: 6 rounds of 2
    assert within_row(step, 2, held=23) is None and within_row(step, 2, held=24) is None
    assert within_row(TimingPlan(), 2).max_rounds == 12 and within_row(TimingPlan(), 2).min_rounds == 6


#: One crossover search as bench.sweep.search records it (its fields and their forms), to edit.
SEARCH = {"width": 48, "height": 32, "sampling": "1", "mode": "vertex", "goal": 0.95, "what": "the seed question",
          "grid": ["50%", "original"], "tried": [["70.7%", 180, 0.9]], "bracket": ["70.7%", "original"],
          "triangles": [180, 256], "seconds": 1.5}


@pytest.mark.parametrize("searches, says", [
    ([{"x": 1}], "searches[0] lacks"),
    ([{**SEARCH, "tried": [[1]]}], "searches[0].tried[0]"),
    ([{**SEARCH, "tried": [["70.7%", 180, "x"]]}], "searches[0].tried[0][2]"),
    ([{**SEARCH, "bracket": ["x"]}], "searches[0].bracket"),
    ([{**SEARCH, "triangles": [180]}], "searches[0].triangles"),
    ([{k: v for k, v in SEARCH.items() if k != "grid"}], "searches[0] lacks grid"),
    ([{**SEARCH, "grid": ["50%", "../x"]}], "searches[0].grid[1]"),
    ([{**SEARCH, "mode": "both"}], "searches[0].mode"),
    ([{**SEARCH, "seconds": -1}], "searches[0].seconds"),
    ([7], "searches[0] is not"),
])
def test_a_malformed_search_record_is_refused_where_the_document_is_read(small_run, tmp_path, searches, says):
    # `report` crashed in the Jinja template (a traceback) on each of these; every other part of a document is
    # checked where it is read, and so is the search record now.
    folder = edited(small_run, tmp_path, lambda doc: doc.__setitem__("searches", searches))
    code, err = cli(["report", folder])
    assert code == 2 and says in one_error_line(err), err
    assert not (folder / "report.html").exists()


def test_a_well_formed_search_record_is_reported(small_run, tmp_path):
    folder = edited(small_run, tmp_path, lambda doc: doc.__setitem__("searches", [SEARCH]))
    code, err = cli(["report", folder])
    assert code == 0, err
    assert "bracket found 70.7% to original (180 to 256 triangles)" in (folder / "report.html").read_text()


# History ---------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("stray", ['{"kind": "editor backup", "rows": [', '{"name": "x", "lockfileVersion": 3,'])
def test_history_passes_over_an_unparseable_json_in_a_folder_with_a_warning(folder_of_baselines, stray):
    # One JSON cut short (an editor's backup, a package-lock.json) refused the whole folder, though a parseable
    # non-baseline there was passed over with a warning.
    held = folder_of_baselines
    (held / "package-lock.json").write_text(stray)
    code, err = cli(["history", held, "--out", held.parent / "h.html"])
    assert code == 0, err
    warned = [line for line in err.splitlines() if "package-lock.json" in line]
    assert len(warned) == 1 and warned[0].startswith("shadebench: warning: ") and "leaves it out" in warned[0]
    assert len(json.loads((held.parent / "h.json").read_text())["runs"]) == 3


def test_history_marks_the_picks_of_an_interrupted_run_as_by_probe_frames(tmp_path, monkeypatch):
    # Item 14: `history` showed an interrupted run's picks (every configuration placed by its probe frames, the
    # run cut before its timing) as if decided, beside a finished run's decided ones.
    from bench.sweep import run as sweep_run
    from tests.test_hostile_five import SPHERE
    argv = ["run", *SPHERE, "--model", "builtin:sphere:12", "--levels", "0.25,1"]
    assert cli([*argv, "--out", tmp_path / "finished"])[0] == 0

    def cut_before_the_timing(*args):
        raise KeyboardInterrupt
    monkeypatch.setattr(sweep_run, "first_pass", cut_before_the_timing)
    assert cli([*argv, "--out", tmp_path / "cut"])[0] == 130
    code, err = cli(["history", tmp_path / "finished", tmp_path / "cut", "--out", tmp_path / "h.html"])
    assert code == 0, err
    finished, cut = json.loads((tmp_path / "h.json").read_text())["runs"]
    assert (finished["complete"], "interrupted" in finished) == (True, False)
    assert (cut["complete"], cut["interrupted"]) == (False, "interrupted: not finished")  # every row placed
    assert [p["by_probe"] for p in cut["answer"]] == [True] * 4  # the run's four default targets
    # the finished run timed what its answer depends on: a pick is marked where its status says so alone (a
    # placed level that no timed one beats by the level rule or by far, which the probes' noise decides)
    marked = [p["by_probe"] for p in finished["answer"]]
    assert marked == [p["status"] == "by probe frames, not decided" for p in finished["answer"]]
    assert len(marked) == 4 and not all(marked)  # the original reaches 0.99 and was timed: decided
    page = (tmp_path / "h.html").read_text()
    assert page.count("(by probe frames, not decided)") == 4 + sum(marked)
    assert page.count("interrupted: not finished") == 1


# The run and its options -----------------------------------------------------------------------------------------
def test_a_target_the_command_line_takes_is_one_the_document_takes(tmp_path):
    # `run --targets 1e-13` passed the command line, the sweep ran, and then report, gate and baseline refused
    # the run's own results.json as "damaged or edited by hand", for good. One rule now, at both ends.
    from tests.test_hostile_five import SPHERE
    out = tmp_path / "o"
    code, err = cli(["run", *SPHERE, "--levels", "1", "--targets", "1e-13,0.9", "--out", out])
    assert code == 0, err
    assert cli(["report", out])[0] == 0
    code, err = cli(["baseline", "--from", out, "--out", tmp_path / "b.json"])
    assert code == 0, err
    assert json.loads((out / "results.json").read_text())["targets"] == [1e-13, 0.9]


@pytest.mark.parametrize("targets", ["0", "-0.5", "1.5", "nan", "inf", "1e-400"])
def test_a_target_outside_the_rule_is_refused_at_the_option(tmp_path, targets):
    from tests.test_hostile_five import SPHERE
    code, err = cli(["run", *SPHERE, "--levels", "1", "--targets", targets, "--out", tmp_path / "o"])
    assert code == 2 and "--targets takes highlight SSIMs in (0, 1]" in err.splitlines()[-1], err
    assert not (tmp_path / "o").exists()


def test_a_target_outside_the_rule_is_refused_where_the_document_is_read(small_run, tmp_path):
    folder = edited(small_run, tmp_path, lambda doc: doc.__setitem__("targets", [0.9, 0.0]))
    code, err = cli(["report", folder])
    assert code == 2 and "targets[1] is not a highlight SSIM in (0, 1]" in one_error_line(err), err


def test_levels_that_come_out_the_same_as_the_original_are_kept_once_as_the_original(tmp_path):
    # On a model too small to decimate, --levels 0.5,0.51,1 kept a level "100%" (all 224 triangles) beside
    # "original" (the same 224): drawn twice, and the answer compared "level 100%" with "level original".
    from bench.results.document import read_results
    from tests.test_hostile_five import SPHERE
    out = tmp_path / "o"
    code, err = cli(["run", *SPHERE, "--levels", "0.5,0.51,1", "--out", out])
    assert code == 0, err
    warned = [line for line in err.splitlines() if "kept once" in line]
    assert warned == ["shadebench: warning: levels 50%, 51% and original of model 'builtin:sphere' all hold all "
                      "224 triangles: kept once, as original"], err
    done = read_results(out)
    assert [lv.lod for lv in done.ladder] == ["original"] and {r.lod for r in done.rows} == {"original"}


# Messages --------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("argv", [
    lambda run, base, tmp: ["report", base],
    lambda run, base, tmp: ["gate", "--baseline", base, "--current", base],
    lambda run, base, tmp: ["baseline", "--from", base, "--out", tmp / "b2.json"],
])
def test_a_baseline_given_where_a_run_folder_is_expected_is_named_a_baseline(small_run, tmp_path, argv):
    # It said "schema version 2, this shadebench reads 6 ... rerun with this version".
    run, base = small_run
    code, err = cli(argv(run, base, tmp_path))
    line = one_error_line(err)
    assert code == 2 and f"{base} is a baseline, not a run's results" in line and f"its run: {run}" in line, err
    assert "schema version" not in line


def test_two_run_folders_of_different_models_are_named_runs(tmp_path):
    # compare and history of two run folders said "A is a baseline of model 'car'".
    a = results(tmp_path / "A", pair())
    b = results(tmp_path / "B", [{**r, "model": "torus"} for r in pair()])
    doc = json.loads((b / "results.json").read_text())
    doc["model"] = "torus"
    (b / "results.json").write_text(json.dumps(doc))
    for argv in (["compare", a, b, "--out", tmp_path / "c.html"], ["history", a, b, "--out", tmp_path / "h.html"]):
        code, err = cli(argv)
        line = one_error_line(err)
        assert code == 2 and "is a run of model 'car'" in line and "is a baseline" not in line, err


def test_time_all_and_no_time_all_together_are_refused(tmp_path):
    from tests.test_hostile_five import SPHERE
    code, err = cli(["run", *SPHERE, "--levels", "1", "--time-all", "--no-time-all", "--out", tmp_path / "o"])
    assert code == 2 and "--time-all and --no-time-all" in err.splitlines()[-1], err
    assert not (tmp_path / "o").exists()


def test_report_refuses_a_folder_another_run_holds(small_run, tmp_path):
    # `report DIR` while a run held DIR's lock wrote the report of a run still being written.
    import shutil

    from bench.folder import claim
    folder = tmp_path / "held"
    shutil.copytree(small_run[0], folder)
    (folder / "report.html").unlink(missing_ok=True)
    held = claim(folder, "results.json", "run", resume=True)
    try:
        code, err = cli(["report", folder])
    finally:
        held.close()
    assert code == 2 and "is in use by another shadebench run" in one_error_line(err), err
    assert not (folder / "report.html").exists()


@pytest.mark.parametrize("command", ["report", "gate"])
def test_a_read_only_run_folder_is_refused_before_the_work_naming_it(small_run, tmp_path, command):
    # report and gate did the work, then named a temporary file they could not make.
    import os
    import shutil
    if os.geteuid() == 0:
        pytest.skip("root writes into a read-only folder")
    folder = tmp_path / "ro"
    shutil.copytree(small_run[0], folder)
    os.chmod(folder, 0o555)
    try:
        argv = ["report", folder] if command == "report" else ["gate", "--baseline", small_run[1], "--current", folder]
        code, err = cli(argv)
    finally:
        os.chmod(folder, 0o755)
    assert code == 2 and f"cannot write {folder}" in one_error_line(err), err


def test_a_full_disk_names_the_file_being_written(small_run, tmp_path, monkeypatch):
    # It said "shadebench: error: No space left on device", naming no file.
    import errno
    import io

    from bench.results import files

    class Full(io.BytesIO):
        def write(self, data):
            raise OSError(errno.ENOSPC, "No space left on device")
    monkeypatch.setattr(files.os, "fdopen", lambda fd, mode: (files.os.close(fd), Full())[1])
    out = tmp_path / "b.json"
    code, err = cli(["baseline", "--from", small_run[0], "--out", out])
    assert code == 2 and one_error_line(err) == f"shadebench: error: {out}: No space left on device", err
    assert not out.exists() and not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


# Interrupted and resumed -----------------------------------------------------------------------------------------
SEARCHED = ["run", "--model", "builtin:sphere", "--levels", "0.05,1", "--sizes", "48x32", "--samples", "1",
            "--rounds", "6", "--budget", "0.001", "--total-budget", "0.001", "--quiet", "--no-report"]


@pytest.mark.slow
def test_a_run_interrupted_during_its_search_resumes_the_same_search(tmp_path, monkeypatch):
    # Item 10: SIGTERM during the search and --resume recorded the search as if it had started where it was cut
    # (grid ["47.3%", "original"] where the grid is 5% and original, "3 level(s) tried" where 5 were). A second
    # interruption, after the search and before the timing, keeps the finished search's one record.
    import os
    import signal
    from bench.results.document import read_results
    from bench.sweep import run as sweep_run, search
    out = tmp_path / "o"
    argv = [*SEARCHED, "--out", out]
    drawn, draw = [], search._draw_level

    def cut_at_the_third_level(run, s, level):
        drawn.append(level.label)
        if len(drawn) == 3:  # SIGTERM as a user's `kill` would send it, during the search's third level
            os.kill(os.getpid(), signal.SIGTERM)
        return draw(run, s, level)
    monkeypatch.setattr(search, "_draw_level", cut_at_the_third_level)
    assert cli(argv)[0] == 128 + signal.SIGTERM
    cut = read_results(out)
    assert not cut.searches and len(drawn) == 3
    kept = {r.key: r for r in cut.rows if r.lod in drawn[:2]}
    assert {r.lod for r in kept.values()} == set(drawn[:2])  # the two levels tried before the cut kept their rows
    monkeypatch.setattr(search, "_draw_level", draw)
    first_pass = sweep_run.first_pass

    def cut_before_the_timing(*args):
        raise KeyboardInterrupt
    monkeypatch.setattr(sweep_run, "first_pass", cut_before_the_timing)
    assert cli([*argv, "--resume"])[0] == 130
    monkeypatch.setattr(sweep_run, "first_pass", first_pass)
    code, err = cli([*argv, "--resume"])
    assert code == 0, err
    done = read_results(out)
    assert len(done.searches) == 1, done.searches
    record = done.searches[0]
    grid = {lv.lod for lv in done.ladder[:2]}
    assert record.grid == ("5%", "original") and grid == set(record.grid)  # the command's --levels 0.05,1
    tried = [t[0] for t in record.tried]
    assert tried[:2] == drawn[:2]  # the levels tried before the cut, then those after it
    assert sorted(tried) == sorted(lv.lod for lv in done.ladder[2:])  # every level the search added, once
    assert set(record.bracket) <= set(tried)
    assert record.triangles[1] <= record.triangles[0] * search.SEARCH_PRECISION
    rows = {r.key: r for r in done.rows}
    assert len(rows) == len(done.rows) and all(
        rows[k].accuracy.ssim_highlight_ref == r.accuracy.ssim_highlight_ref for k, r in kept.items())


# The fresh hostile pass (issue 36: what it found and what was fixed) ---------------------------------------------
def test_the_yardstick_refuses_an_output_inside_the_run_it_reads(small_run, tmp_path):
    # `python -m bench.studies yardstick r --out r/results.json` replaced the run's results with the study's JSON.
    import contextlib
    import io
    import shutil

    from bench import studies
    run = tmp_path / "r"
    shutil.copytree(small_run[0], run)
    before = digest(run)
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = studies.main(["yardstick", str(run), "--pairs", "6", "--no-alone", "--out", str(run / "results.json")])
    assert code == 2 and "inside the run's folder" in err.getvalue() and len(err.getvalue().splitlines()) == 1
    assert digest(run) == before


@pytest.mark.parametrize("argv", [
    lambda run, long: ["baseline", "--from", run, "--out", long.with_suffix(".json")],
    lambda run, long: ["report", long],
])
def test_a_file_name_too_long_for_the_file_system_is_one_line(small_run, tmp_path, argv):
    # A 300-character name ended in OSError [Errno 36] and the "this is a bug" line.
    long = tmp_path / ("L" * 300)
    code, err = cli(argv(small_run[0], long))
    assert code == 2 and "File name too long" in one_error_line(err), err


def test_a_run_whose_rows_hold_no_frames_is_reported_without_a_time_plot(small_run, tmp_path):
    # Every row's samples_ms emptied: report crashed in matplotlib ("Data cannot be log-scaled"); the table read NaN.
    def empty(doc):
        for r in doc["rows"]:
            r["samples_ms"] = []
    folder = edited(small_run, tmp_path, empty)
    code, err = cli(["report", folder])
    assert code == 0, err
    summary = (folder / "summary.md").read_text()
    assert "NaN" not in summary and "nan" not in summary.split("## The answer")[1] and "n/a" in summary


def test_the_yardsticks_pairs_are_bounded(small_run):
    # --pairs 100000000 was accepted and ran on (the pass killed it at 120 s).
    import contextlib
    import io

    from bench import studies
    err = io.StringIO()
    with contextlib.redirect_stderr(err), pytest.raises(SystemExit) as stop:
        studies.main(["yardstick", str(small_run[0]), "--pairs", "100000000", "--no-alone"])
    assert stop.value.code == 2 and "at most 10000" in err.getvalue().splitlines()[-1]


def test_history_warns_of_a_run_whose_results_file_is_not_a_file(small_run, tmp_path):
    # A run folder whose results.json is a folder (or a FIFO) was left out of the history without a word.
    import shutil
    runs = tmp_path / "runs"
    shutil.copytree(small_run[0], runs / "good")
    (runs / "odd" / "results.json").mkdir(parents=True)
    code, err = cli(["history", runs, "--out", tmp_path / "h.html"])
    assert code == 0, err
    assert any("odd/results.json: not a regular file" in line and "leaves" in line for line in err.splitlines()), err


@pytest.mark.parametrize("option", ["--budget", "--total-budget"])
def test_a_timing_budget_is_bounded(tmp_path, option):
    # --budget 1e300 was taken with a warning and run on.
    code, err = cli(["run", "--quick", option, "1e300", "--out", tmp_path / "out"])
    assert code == 2 and f"{option} takes at most 1,000,000" in err.splitlines()[-1], err
    assert not (tmp_path / "out").exists()


def test_a_report_of_a_run_cut_before_its_timing_says_its_placed_frame_times_as_placed(tmp_path, monkeypatch):
    # Item 8: the report of a run interrupted before its timing showed a placed pick's probe range under
    # "95% CI (ms)", the literal None as the other mode, and its tables listed probe ranges as intervals.
    from bench.sweep import run as sweep_run
    from tests.test_hostile_five import SPHERE

    def cut_before_the_timing(*args):
        raise KeyboardInterrupt
    monkeypatch.setattr(sweep_run, "first_pass", cut_before_the_timing)
    out = tmp_path / "cut"
    assert cli(["run", *SPHERE, "--model", "builtin:sphere:12", "--levels", "0.25,1", "--out", out])[0] == 130
    assert cli(["report", out])[0] == 0
    html = (out / "report.html").read_text()
    table = html[html.index('<table id="answer-'):html.index("</table>", html.index('<table id="answer-'))]
    assert "None" not in table and "(probe)" in table and "placed: by probe frames" in table
    summary = (out / "summary.md").read_text()
    assert "placed" in summary and "nan" not in summary.lower().replace("nan ", "") and "NaN" not in summary
    assert "by probe frames" in summary and "about " in summary  # the sentences say it, never as an interval


def test_the_seed_sentences_milliseconds_are_the_shown_difference_with_its_sign(tmp_path):
    # Item 7: "saves 40.2% of the frame time [...], about 9.05 ms" where per-vertex was 9.05 ms slower, and
    # "about 0.97 ms" on a 0.34 ms frame (+289%, outside the decided interval).
    from reports import words
    from tests.test_hostile_five import SPHERE
    folder = tmp_path / "r"
    code, err = cli(["run", *SPHERE, "--model", "builtin:sphere:12", "--levels", "0.25,1", "--time-all",
                     "--targets", "0.5,0.9", "--out", folder])
    assert code == 0, err
    answer = json.loads((folder / "answer.json").read_text())
    checked = 0
    for size in answer["sizes"]:
        pairs = [(t["configuration"], v, None) for t in size["targets"] if t["reached"] for v in t["comparisons"]]
        pairs += [(q["fragment"], q["vertex"], q) for q in size["per_sampling"] if q["matched"]]
        for f, v, q in pairs:
            assert v["frame_ms"] / f["frame_ms"] == pytest.approx(v["ratio"], rel=1e-6)
            assert v["difference_ms"] == pytest.approx(v["frame_ms"] - f["frame_ms"], rel=1e-6)
            assert (v["difference_ms"] > 0) == (v["ratio"] > 1)
            if q is not None and v["decision"] in ("slower", "faster"):
                assert words.difference(v["difference_ms"]) in q["sentence"]
            checked += 1
    assert checked
