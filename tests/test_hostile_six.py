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
