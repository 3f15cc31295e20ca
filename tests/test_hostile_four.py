"""Issue 29 (hostile input, round four), each case from the command line: no output over an input or a run's data,
one set of tolerance checks for gate and compare, one verdict on the page and from the gate, a results file of
one run, and joins on the view's index rather than its name. Made-up runs (tests/test_bench_gate.py) with known
answers; every refusal is one line and exit 2, and what was there is intact afterwards."""
from __future__ import annotations

import contextlib
import hashlib
import io
import json
import re
from pathlib import Path

import pytest

from bench.cli import main
from bench.gate import make_baseline
from tests.test_bench_gate import pair, results, row
from tests.test_limits_results import one_error_line


def cli(argv) -> tuple[int, str]:
    """(exit code, stderr) of one command."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            code = main([str(a) for a in argv])
        except SystemExit as e:  # argparse's refusal of a value: its usage line and one error line
            code = e.code
    return code, err.getvalue()


def digest(folder: Path) -> dict:
    """Every file under `folder` and the SHA-256 of its bytes: what must be intact after a refusal."""
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture
def two_runs(tmp_path):
    old = results(tmp_path / "A", pair() + pair("25%"))
    new = results(tmp_path / "B", pair() + pair("25%"))
    make_baseline(old, tmp_path / "base.json")
    return old, new, tmp_path / "base.json"


# 1. No output over an input or a run's data ------------------------------------------------------------------
@pytest.mark.parametrize("argv, says", [
    (lambda a, b, base: ["compare", a, b, "--out", a / "results.json"], "is an input of this command"),
    (lambda a, b, base: ["compare", base, b, "--out", base], "is an input of this command"),
    (lambda a, b, base: ["compare", a, b, "--out", b / "report.html"], "is an input of this command"),
    (lambda a, b, base: ["baseline", "--from", b, "--out", b / "results.json"], "is an input of this command"),
    (lambda a, b, base: ["baseline", "--from", b, "--out", a / "answer.json"], "is a file of the results in"),
    (lambda a, b, base: ["compare", base, b, "--out", a / "renders" / "x.html"], "is a file of the results in"),
    (lambda a, b, base: ["compare", base, b, "--out", a / ".lock"], "is a file of the results in"),
    (lambda a, b, base: ["gate", "--baseline", b / "gate.json", "--current", b], "is an input of this command"),
])
def test_no_command_writes_over_an_input_or_a_runs_own_files(two_runs, argv, says):
    a, b, base = two_runs
    (b / "gate.json").write_text("{}")  # a gate file given as the baseline: the gate would write over it
    before = {p: digest(p.parent) for p in (a, b)} | {base: base.read_bytes()}
    code, err = cli(argv(a, b, base))
    assert code == 2 and says in one_error_line(err), err
    assert {p: digest(p.parent) for p in (a, b)} | {base: base.read_bytes()} == before  # nothing written


def test_a_page_beside_the_run_and_the_gates_own_files_are_written(two_runs):
    a, b, base = two_runs
    code, err = cli(["compare", base, b, "--out", b.parent / "compare.html"])  # beside the run, not in it (issue 36)
    assert code == 0 and (b.parent / "compare.html").stat().st_size > 0, err
    code, err = cli(["gate", "--baseline", base, "--current", b, "--html"])  # writes only gate.*, compare.html
    assert code == 0 and json.loads((b / "results.json").read_text())["rows"], err


def test_render_refuses_to_write_over_its_model(tmp_path):
    model = tmp_path / "part.json"
    model.write_text(json.dumps({"vertices": [0, 0, 0, 1, 0, 0, 0, 1, 0], "indices": [0, 1, 2]}))
    code, err = cli(["render", "--model", model, "--mode", "fragment", "--out", model])
    assert code == 2 and "is an input of this command" in one_error_line(err)
    assert json.loads(model.read_text())["indices"] == [0, 1, 2]


# 3. One set of tolerance checks, and one verdict ---------------------------------------------------------------
@pytest.mark.parametrize("option, value", [("--time-tolerance", "-0.1"), ("--time-tolerance", "nan"),
                                           ("--time-tolerance", "inf"), ("--time-tolerance", "1"),
                                           ("--time-tolerance", "0"), ("--ssim-tolerance", "-0.5"),
                                           ("--ssim-tolerance", "nan"), ("--ssim-tolerance", "1")])
@pytest.mark.parametrize("command", ["gate", "compare"])
def test_gate_and_compare_refuse_the_same_tolerances_in_one_line(two_runs, command, option, value):
    a, b, base = two_runs
    argv = ["gate", "--baseline", base, "--current", b] if command == "gate" else \
        ["compare", a, b, "--out", b.parent / "page.html"]
    code, err = cli([*argv, option, value])
    assert code == 2 and "Traceback" not in err
    assert f"{option} must be" in err.splitlines()[-1], err
    assert not (b.parent / "page.html").exists()


def test_a_missing_case_is_missing_on_the_page_as_in_the_gate(tmp_path):
    base = results(tmp_path / "base", pair() + pair("25%"))
    make_baseline(base, tmp_path / "base.json")
    other = results(tmp_path / "other", pair() + pair("50%"))  # levels 50% and original against 25% and original
    gate_code, gate_err = cli(["gate", "--baseline", tmp_path / "base.json", "--current", other])
    gate = json.loads((other / "gate.json").read_text())
    assert gate_code == 1 and gate["counts"]["missing"] == 1
    code, err = cli(["compare", tmp_path / "base.json", other, "--out", tmp_path / "page.html"])
    assert code == gate_code == 1, err
    page = (tmp_path / "page.html").read_text()
    summary = re.search(r'<p id="verdict"><b>(.*?)</b>', page).group(1)
    counts = ", ".join(f"{gate['counts'][v]} {v}" for v in ("regressed", "changed", "missing", "improved", "ok")
                       if v in gate["counts"])
    assert summary == f"gate FAIL: {counts} ({len(gate['checks'])} checks)"
    table = page[page.index('<table id="cases">'):]
    rows_25 = re.findall(r'<tr data-case="25% 1 v0 64x32" data-mode="(\w+)".*?</tr>', table, flags=re.S)
    assert sorted(rows_25) == ["fragment", "vertex"]
    for mode in ("vertex", "fragment"):
        tr = re.search(rf'<tr data-case="25% 1 v0 64x32" data-mode="{mode}".*?</tr>', table, flags=re.S).group(0)
        assert ">missing<" in tr and "not gated" not in tr


# 4. A document holds one run -----------------------------------------------------------------------------------
def two_models(folder: Path) -> Path:
    """A run whose results hold the rows of another model's run appended (a hand-made mix)."""
    doc = json.loads((folder / "results.json").read_text())
    extra = [{**r, "model": "torus"} for r in doc["rows"]]
    doc["rows"] += extra
    (folder / "results.json").write_text(json.dumps(doc))
    return folder


@pytest.mark.parametrize("argv", [
    lambda a, b, base: ["gate", "--baseline", base, "--current", b],
    lambda a, b, base: ["compare", a, b, "--out", a.parent / "page.html"],
    lambda a, b, base: ["baseline", "--from", b, "--out", a.parent / "b2.json"],
])
def test_rows_of_two_models_are_refused_wherever_results_are_read(two_runs, argv):
    a, b, base = two_runs
    two_models(b)
    code, err = cli(argv(a, b, base))
    assert code == 2 and "is of model 'torus', the document of 'car'" in one_error_line(err), err


def test_a_row_of_a_size_the_plan_does_not_hold_is_refused(two_runs):
    _, b, base = two_runs
    doc = json.loads((b / "results.json").read_text())
    doc["rows"].append({**doc["rows"][0], "width": 128})
    (b / "results.json").write_text(json.dumps(doc))
    code, err = cli(["gate", "--baseline", base, "--current", b])
    assert code == 2 and "which the document's plan does not hold" in one_error_line(err)


@pytest.fixture(scope="module")
def real_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("real") / "run"
    code, err = cli(["run", "--model", "builtin:sphere:12", "--levels", "0.25,1", "--sizes", "48x32", "--samples", "1",
                     "--rounds", "6", "--budget", "0.001", "--total-budget", "0.001", "--quiet", "--no-report",
                     "--out", out])
    assert code == 0, err
    return out


def test_report_refuses_the_rows_of_two_models(real_run, tmp_path):
    import shutil
    folder = tmp_path / "mixed"
    shutil.copytree(real_run, folder)
    two_models(folder)
    code, err = cli(["report", folder])
    assert code == 2 and "is of model 'torus', the document of 'builtin:sphere'" in one_error_line(err), err
    assert not (folder / "report.html").exists()


# 5. Joins on the view's index, not its name ------------------------------------------------------------------
def test_two_views_of_one_name_keep_their_own_verdicts(tmp_path):
    """Two views named alike (a results file of an older scene, or edited): the page joins the gate's checks to
    the rows by the case key (the view's index), so each view keeps its own verdict."""
    base_rows = pair("original", 0, view_name="same") + pair("original", 1, view_name="same")
    base = results(tmp_path / "base", base_rows)
    slow = row("original", "fragment", 1, view_name="same",
               cal=[c * 1.4 for c in row("original", "fragment", 1)["calibration_ratios"]])
    new = results(tmp_path / "new", pair("original", 0, view_name="same") +
                  [row("original", "vertex", 1, view_name="same"), slow])
    code, err = cli(["compare", base, new, "--out", tmp_path / "page.html"])
    assert code == 1, err
    gate = [c for c in json.loads(json.dumps(_checks(base, new))) if c["metric"] == "frame_per_calibration [fragment]"]
    by_view = {c["key"][4]: c["verdict"] for c in gate}
    assert by_view == {0: "ok", 1: "regressed"}
    page = (tmp_path / "page.html").read_text()
    table = page[page.index('<table id="cases">'):page.index("</table>", page.index('<table id="cases">'))]
    fragment = re.findall(r'<tr data-case="original 1 same 64x32" data-mode="fragment".*?</tr>', table, flags=re.S)
    assert len(fragment) == 2
    words = [re.findall(r'class="text verdict[^"]*">([^<]*)<', tr)[0] for tr in fragment]
    assert words == ["same within noise", "slower"]  # view 0, then view 1, as the rows are ordered


def _checks(base: Path, new: Path) -> list:
    from bench.gate import compare
    from bench.results.document import read_results
    from bench.results.schema import GATE_FIELDS
    checks, _ = compare(read_results(base, GATE_FIELDS), read_results(new, GATE_FIELDS))
    return [c.__dict__ for c in checks]
