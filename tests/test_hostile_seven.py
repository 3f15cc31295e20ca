"""Hostile input round seven (a session's pass of about 300 cases from the command line; the tally is in the
session's report): each finding reproduced from the command line. Every refusal is one line and exit 2, and what
was there is intact afterwards."""
from __future__ import annotations

import pytest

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
