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
