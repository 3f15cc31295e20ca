"""Hostile input round seven (a session's pass of about 300 cases from the command line; the tally is in the
session's report): each finding reproduced from the command line. Every refusal is one line and exit 2, and what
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
def test_a_row_of_a_level_the_plan_does_not_hold_is_refused(tmp_path, argv):
    # A row relabelled to a level the run never planned (nor its ladder holds) was read as a configuration of its
    # own: the report named "per-vertex at 7%" the cheapest that reaches 0.98, decided, from one view's row.
    make_baseline(results(tmp_path / "A", pair() + pair("25%")), tmp_path / "base.json")
    b = results(tmp_path / "B", pair() + pair("25%"))
    doc = json.loads((b / "results.json").read_text())
    doc["rows"][0]["lod"] = "7%"
    (b / "results.json").write_text(json.dumps(doc))
    before = digest(b)
    code, err = cli(argv(b))
    assert code == 2 and "rows[0] is at level '7%'" in one_error_line(err), err
    assert {k: v for k, v in digest(b).items() if k != ".lock"} == before  # the gate takes the folder's lock
