"""Issue 20, results readers: every field that `report` and `gate` read is checked where the file enters
(bench.results.schema: one table of kinds), so a hand-edited results.json or baseline gives a report, a verdict, or one
line with exit 2, never a traceback or a lie; region names map to distinct files; summary.md shows text from the
files as text; JSON and picture readers read regular files of bounded size only."""
from __future__ import annotations

import base64
import contextlib
import copy
import io
import json
import math
import os
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from PIL import Image

from bench.cli import main
from bench.results.schema import (KEY, REPORT_FIELDS, ROW_FIELDS, ResultsError, check_rows, read_json,
                            region_file_name, render_name)
from tests.quick import examples
from tests.typed import read_raw

SMALL = ["--rounds", "6", "--budget", "0.001", "--total-budget", "0.001", "--samples", "1", "--quiet", "--time-all"]


def cli(argv) -> tuple[int, str]:
    """(exit code, stderr) of one command."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main([str(a) for a in argv])
    return code, err.getvalue()


def one_error_line(err: str) -> str:
    """The one `shadebench: error:` line of a refusal (warnings, one line each, may come before it)."""
    lines = [line for line in err.splitlines() if not line.startswith("shadebench: warning:")]
    assert len(lines) == 1 and lines[0].startswith("shadebench: error: "), err
    return lines[0]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A small finished run (the brief's) and a baseline of it."""
    root = tmp_path_factory.mktemp("limits-results")
    out = root / "run"
    code, err = cli(["run", "--model", "builtin:sphere:12", "--levels", "0.25,1", "--sizes", "48x32", *SMALL,
                     "--no-report", "--out", out])
    assert code == 0, err
    code, err = cli(["baseline", "--from", out, "--out", root / "baseline.json"])
    assert code == 0, err
    return out, root / "baseline.json"


def edited(run_folder: Path, target: Path, change) -> Path:
    """A copy of the run (results and renders) whose results.json `change(doc)` edited."""
    if target.exists():
        shutil.rmtree(target)
    shutil.copytree(run_folder, target)
    doc = json.loads((target / "results.json").read_text())
    change(doc)
    (target / "results.json").write_text(json.dumps(doc))
    return target


def set_field(i: int, field: str, value):
    def change(doc):
        doc["rows"][i][field] = value
    return change


# The cases of the issue, each one line naming the file, the row, the field and what was there -----------------
@pytest.mark.parametrize("field, value, says", [
    ("frame_ms", "12.5", r'rows\[3\]\.frame_ms is not a number > 0 .*: found "12\.5"'),
    ("frame_ms", None, r"rows\[3\]\.frame_ms is not a number > 0 .*: found null"),
    ("frame_ms", -1.5, r"rows\[3\]\.frame_ms is not a number > 0 .*: found -1\.5"),
    ("mode", "gouraud", r'rows\[3\]\.mode is not one of "vertex", "fragment": found "gouraud"'),
    ("samples_ms", [0.1, "0.2"], r'rows\[3\]\.samples_ms\[1\] is not a number > 0 .*: found "0\.2"'),
    ("ssim_highlight_ref", 1.5, r"rows\[3\]\.ssim_highlight_ref is not a number from -1 to 1 or null: found 1\.5"),
    ("triangles", 224.0, r"rows\[3\]\.triangles is not an integer >= 1: found 224\.0"),
    ("sampling", "ssaa5", r'rows\[3\]\.sampling is not a sampling name.*found "ssaa5"'),
    ("lod", "../../etc", r"rows\[3\]\.lod is not a level's label"),
    ("regions", {"all": {"pixels": -3}}, r'rows\[3\]\.regions\["all"\]\.pixels is not an integer >= 0: found -3'),
    ("ssim_highlight_ref[x]", 0.5, r'rows\[3\] has a field "ssim_highlight_ref\[x\]", a region\'s column'),
])
def test_a_hand_edited_results_field_is_one_line_for_report_and_gate(run, tmp_path, field, value, says):
    out, baseline = run
    folder = edited(out, tmp_path / "edited", set_field(3, field, value))
    for argv in (["report", folder], ["gate", "--baseline", baseline, "--current", folder]):
        code, err = cli(argv)
        line = one_error_line(err)
        assert code == 2 and str(folder / "results.json") in line and re.search(says, line), (argv, line)
        assert "rerun `shadebench run`" in line


def test_a_missing_field_that_report_reads_is_named(run, tmp_path):
    folder = edited(run[0], tmp_path / "edited", lambda doc: doc["rows"][5].pop("fraction"))
    code, err = cli(["report", folder])
    assert code == 2 and "rows[5] lacks fraction" in one_error_line(err)
    # The gate does not read `fraction`: it gates the run.
    code, err = cli(["gate", "--baseline", run[1], "--current", folder])
    assert code == 0, err


def test_a_repeated_case_row_is_refused(run, tmp_path):
    folder = edited(run[0], tmp_path / "edited", lambda doc: doc["rows"].append(copy.deepcopy(doc["rows"][0])))
    code, err = cli(["report", folder])
    assert code == 2 and "rows[12] is the same case row as rows[0]" in one_error_line(err)


@pytest.mark.parametrize("change, says", [
    (lambda b: b["rows"][0].update(ratios=[-r for r in b["rows"][0]["ratios"]]),
     r"rows\[0\]\.ratios\[0\] is not a number > 0"),
    (lambda b: b["rows"][1].update(calibration_ratios=["fast"] * 6), r"rows\[1\]\.calibration_ratios\[0\]"),
    (lambda b: b["rows"][2].update(ssim_ref="0.9"), r'rows\[2\]\.ssim_ref is not a number from -1 to 1: found "0\.9"'),
    (lambda b: b["rows"][2].update(triangles=-224), r"rows\[2\]\.triangles is not an integer >= 1"),
    (lambda b: b.update(ladder=[{"lod": "original"}]), r"ladder\[0\] lacks triangles"),
])
def test_a_hand_edited_baseline_is_refused_not_read_as_improved(run, tmp_path, change, says):
    # Before: a baseline with negative ratios made every time check "improved", and the gate passed.
    out, baseline = run
    doc = json.loads(baseline.read_text())
    change(doc)
    bad = tmp_path / "baseline.json"
    bad.write_text(json.dumps(doc))
    code, err = cli(["gate", "--baseline", bad, "--current", out])
    line = one_error_line(err)
    assert code == 2 and str(bad) in line and re.search(says, line), line
    assert "shadebench baseline --from DIR --out FILE" in line


@pytest.mark.parametrize("change, says", [
    (lambda d: d.update(targets=[0.9, "0.95"]), r'targets\[1\] is not a highlight SSIM in \(0, 1\]: found "0\.95"'),
    (lambda d: d["planned"].__setitem__(0, ["builtin:sphere", "original"]), r"planned\[0\] is not a case key"),
    (lambda d: d["decisions"].update(looks="two"), r'decisions\.looks is not an integer >= 0: found "two"'),
    (lambda d: d["decisions"].pop("race"), r"decisions is not an object \(with first_pass, race and stopped"),
    (lambda d: d.update(wall_seconds={"total": -1.0, "timed_frames": 1.0, "metrics": 0.0, "pictures": 0.0}),
     r'wall_seconds\["total"\] is not a number >= 0'),
    (lambda d: d.update(diagnostics=None), r"diagnostics is not an object: found null"),
    (lambda d: d["cost_model"]["vertex"]["1"].update(ms_per_mtri=2.0, a_ms=None), r'cost_model\["vertex"\]\["1"\] is not'),
    (lambda d: d.update(ablation=[{"term": "specular", "mode": "vertex", "cost_ms": 1.0}] * 2),
     r"ablation is not a list of \{term, mode, cost_ms\}, one per term and mode"),
])
def test_a_hand_edited_document_field_is_one_line(run, tmp_path, change, says):
    folder = edited(run[0], tmp_path / "edited", change)
    code, err = cli(["report", folder])
    line = one_error_line(err)
    assert code == 2 and re.search(says, line), line


def test_every_field_report_needs_has_a_kind():
    assert set(REPORT_FIELDS) <= set(ROW_FIELDS) and REPORT_FIELDS[:len(KEY)] == KEY
    # The gate's old minimal rows are still gated (bench/gate.py keeps only what it needs).
    check_rows([{**dict(zip(KEY, ("m", "original", "vertex", "1", 1, 0, 8, 8))), "triangles": 4,
                 "ratios": [1.0] * 6, "calibration_ratios": [2.0] * 6}], "x.json",
               (*KEY, "triangles", "ratios", "calibration_ratios"))


# The property: any mutation of a valid results.json --------------------------------------------------------
def _paths(value, prefix=(), depth=0):
    """Every place in a JSON document (lists: their first 3 items), as key paths."""
    out = [prefix] if prefix else []
    if depth < 5 and isinstance(value, dict):
        for k, v in value.items():
            out += _paths(v, (*prefix, k), depth + 1)
    elif depth < 5 and isinstance(value, list):
        for i, v in enumerate(value[:3]):
            out += _paths(v, (*prefix, i), depth + 1)
    return out


VALUES = st.one_of(
    st.none(), st.booleans(), st.integers(-10, 10), st.integers(-2 ** 70, 2 ** 70),
    st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([0, 0.0, -0.0, 1e-300, 1e300, 1.5, -1.0]),
    st.text(max_size=8), st.sampled_from(["", "vertex", "fragment", "original", "msaa4", "ssaa9", "1", "../x"]),
    st.lists(st.one_of(st.floats(-10, 10), st.text(max_size=3), st.none()), max_size=4),
    st.dictionaries(st.text(max_size=4), st.one_of(st.none(), st.integers(), st.text(max_size=4)), max_size=3))


#: (where, operation, value, name): `where` picks a place in the document (rows, 3 of 4 times, or the rest, and
#: which place: resolved against the document by `place`, so an @example can also name a path outright); replace a
#: value (types), negate a number (signs), delete a field (missing), or add a field `name` (extra).
MUTATIONS = st.tuples(st.tuples(st.booleans() | st.just(True), st.integers(0, 10 ** 6)),
                      st.sampled_from(["replace", "replace", "negate", "delete", "extra"]), VALUES,
                      st.one_of(st.sampled_from(list(ROW_FIELDS) + ["regions", "extra"]), st.text(max_size=6)))


def place(doc, where) -> tuple:
    """The path a mutation's `where` names in `doc`: a path itself (a tuple whose first step is a key), or (rows?,
    index) into the document's places (lists: their first 3 items)."""
    if where and isinstance(where[0], str):
        return tuple(where)
    in_rows, index = where
    paths = [p for p in _paths(doc) if (p[0] == "rows") == in_rows]
    return paths[index % len(paths)]


def apply(doc, mutation):
    where, operation, value, name = mutation
    path = place(doc, where)
    parent = doc
    for step in path[:-1]:
        parent = parent[step]
    last = path[-1]
    if operation == "negate" and isinstance(parent[last], (int, float)) and not isinstance(parent[last], bool):
        parent[last] = -parent[last]
    elif operation == "delete":
        del parent[last]
    elif operation == "extra" and isinstance(parent[last], dict):
        parent[last][name] = value
    else:
        parent[last] = value
    return doc


@pytest.fixture(scope="module")
def mutable(run, tmp_path_factory):
    """Two copies of the run to mutate: with renders (report) and without (gate)."""
    out, baseline = run
    root = tmp_path_factory.mktemp("mutated")
    shutil.copytree(out, root / "report")
    (root / "gate").mkdir()
    return json.loads((out / "results.json").read_text()), root / "report", root / "gate", baseline


def _no_traceback(code: int, err: str, allowed: tuple) -> None:
    assert "Traceback" not in err and "this is a bug" not in err, err
    assert code in allowed, (code, err)
    if code == 2:
        one_error_line(err)


def check_report_and_gate(mutable, mutation) -> None:
    """Write the mutated results to both copies; `report` gives a report or one line (exit 2), `gate` a verdict
    or one line; neither a traceback."""
    valid, report_dir, gate_dir, baseline = mutable
    text = json.dumps(apply(copy.deepcopy(valid), mutation))  # NaN and inf as JSON's NaN and Infinity
    for folder in (report_dir, gate_dir):
        (folder / "results.json").write_text(text)
        for name in ("gate.json", "gate.md"):
            (folder / name).unlink(missing_ok=True)
    code, err = cli(["report", report_dir])
    _no_traceback(code, err, (0, 2))
    if code == 0:
        assert (report_dir / "report.html").stat().st_size > 0 and (report_dir / "summary.md").exists()
    code, err = cli(["gate", "--baseline", baseline, "--current", gate_dir])
    _no_traceback(code, err, (0, 1, 2))  # 1: the gate's verdict "fail"


_SETTINGS = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow])


# 80 examples of the whole of `report` but its plots (which alone take about 0.8 s a report), and the gate: an
# accepted mutation (about a third) takes some 0.1 s, a refused one milliseconds. 300 took 68 s of CI's full run
# here (2026-12-18), too much of its 30 minutes; each CI run draws new ones (tests/quick.py; the quick command 10).
@settings(max_examples=examples(80), **_SETTINGS)
@given(mutation=MUTATIONS)
# A failure the search found (a newcomer's first pytest drew it): a mode's cost model null, which report's cost
# model table read as a mapping (TypeError, "this is a bug").
@example(mutation=(("cost_model", "vertex"), "replace", None, ""))
@example(mutation=(("cost_model", "fragment", "1"), "replace", "fit", ""))
def test_a_mutated_results_file_gives_a_report_a_verdict_or_one_line(mutable, mutation):
    from unittest import mock
    with mock.patch("reports.html._charts", return_value=[]):
        check_report_and_gate(mutable, mutation)


# 16 examples of the whole report, its plots included (about 0.9 s each accepted; 60 took 48 s of CI's full run
# here, 2026-12-18); each CI run draws new ones (the quick command 10).
@settings(max_examples=examples(16), **_SETTINGS)
@given(mutation=MUTATIONS)
@example(mutation=(("cost_model", "vertex"), "replace", None, ""))
def test_a_mutated_results_file_gives_a_report_with_its_plots_or_one_line(mutable, mutation):
    check_report_and_gate(mutable, mutation)


def test_the_unmutated_run_reports_and_passes_its_own_gate(mutable):
    valid, report_dir, gate_dir, baseline = mutable
    (gate_dir / "results.json").write_text(json.dumps(valid))
    code, err = cli(["gate", "--baseline", baseline, "--current", gate_dir])
    assert code == 0, err


# The same of answer.json, which compare and the suite read back (bench.analysis.answer.read_answer) ------------------
OTHER_KINDS = (None, 1, -1.5, "x", [], {}, True)


def answer_mutations(doc) -> list[tuple]:
    """Every part of an answer.json (objects and lists to depth 5, a list's first 3 items) set to null, removed,
    or given each other kind of value: (path, "delete" or the new value)."""
    out = []
    for path in _paths(doc):
        if path[-1] == "results_sha256":
            continue  # another digest is another results file's answer: worked out again, not read
        out += [(path, "delete")] + [(path, value) for value in OTHER_KINDS]
    return out


def mutated_answer(doc, mutation):
    path, change = mutation
    doc = copy.deepcopy(doc)
    parent = doc
    for step in path[:-1]:
        parent = parent[step]
    if change == "delete":
        del parent[path[-1]]
    else:
        parent[path[-1]] = change
    return doc


@pytest.fixture(scope="module")
def answered(run, tmp_path_factory):
    """A copy of the run (its answer.json written by the run) and its answer as the file holds it."""
    out, baseline = run
    folder = tmp_path_factory.mktemp("answered") / "run"
    shutil.copytree(out, folder)
    return folder, json.loads((folder / "answer.json").read_text()), baseline


def test_every_mutation_of_answer_json_is_read_back_or_refused_in_one_line(answered):
    """Every part of answer.json set to null, removed or of another kind: read_answer gives an Answer or one
    ResultsError naming answer.json, never another exception (systematically, every place: some 900 reads)."""
    from bench.analysis import findings
    from bench.analysis.answer import Answer, read_answer
    from bench.results.document import read_results
    folder, valid, _ = answered
    results = read_results(folder)
    assert read_answer(folder, results, findings.answer) == Answer.read(valid)  # read back, not worked out
    refused = 0
    mutations = answer_mutations(valid)
    assert len(mutations) >= 800  # 800 on the fixture's run of sphere:12 (two levels of their own)
    for mutation in mutations:
        (folder / "answer.json").write_text(json.dumps(mutated_answer(valid, mutation)))
        try:
            assert isinstance(read_answer(folder, results, findings.answer), Answer)
        except ResultsError as e:
            assert str(e).startswith(f"{folder / 'answer.json'}: ") and "\n" not in str(e), e
            refused += 1
    assert refused > len(mutations) // 2  # most of them are damage, and refused as such
    (folder / "answer.json").write_text(json.dumps(valid))


@settings(max_examples=examples(40), **_SETTINGS)
@given(index=st.integers(0, 10 ** 6))
def test_a_mutated_answer_json_gives_a_compare_page_or_one_line(answered, index):
    folder, valid, baseline = answered
    mutations = answer_mutations(valid)
    (folder / "answer.json").write_text(json.dumps(mutated_answer(valid, mutations[index % len(mutations)])))
    page = folder.parent / "compare.html"
    page.unlink(missing_ok=True)  # a page left by an earlier example would pass for this one's
    try:
        code, err = cli(["compare", baseline, folder, "--out", page])
        _no_traceback(code, err, (0, 1, 2))
        assert code == 2 or page.read_text().startswith("<!DOCTYPE html>"), (code, err)  # a page, or one line
    finally:
        (folder / "answer.json").write_text(json.dumps(valid))


# Region names: distinct files by construction -------------------------------------------------------------
def test_region_file_names_are_one_to_one():
    names = ["a b", "a_b", "x.y", "x y", "Body", "body", "a" * 300, "a" * 301, "<b>x</b>|y*", "headlights"]
    files = [render_name("region", region=n, view=0, size=(48, 32)) for n in names]
    assert len(set(f.lower() for f in files)) == len(names)  # distinct, on case-insensitive file systems too
    assert files[1] == "region-a_b_v0_48x32.png" and files[-1] == "region-headlights_v0_48x32.png"
    # blake2b of the exact name, 4 bytes (hashlib.blake2b(b"a b", digest_size=4).hexdigest()).
    assert region_file_name("a b") == "a_b.7faae47c"
    assert all(len(f) < 100 and "/" not in f for f in files)


def _parts_model(root: Path) -> Path:
    from meshes.procedural import sphere
    model = root / "model"
    model.mkdir()
    ball = sphere(12).parts[0]
    for i, (name, x, kd) in enumerate((("left_red", -1.2, (1, 0, 0)), ("right_blue", 1.2, (0, 0, 1)))):
        positions = ball.positions + np.asarray([x, 0, 0], dtype=np.float32)
        (model / f"part{i}.json").write_text(json.dumps({
            "alias": name, "vertices": positions.ravel().tolist(), "indices": ball.triangles.ravel().tolist(),
            "Kd": list(kd), "Ks": [0.6, 0.6, 0.6], "Ns": 30}))
    return model


HOSTILE = "<b>x</b>|y*"


@pytest.fixture(scope="module")
def regions_run(tmp_path_factory):
    """A red part on the left and a blue one on the right; regions whose names slug alike, and a hostile one."""
    root = tmp_path_factory.mktemp("regions")
    scene = root / "scene.toml"
    scene.write_text('background = [0.0, 0.0, 0.0]\n[regions]\n"a b" = ["*red*"]\n"a_b" = ["*blue*"]\n'
                     f'"x.y" = ["*blue*"]\n"x y" = ["*red*"]\n"{HOSTILE}" = ["*red*"]\n')
    out = root / "out"
    code, err = cli(["run", "--model", _parts_model(root), "--scene", scene, "--levels", "1", "--sizes", "96x64",
                     *SMALL, "--out", out])
    assert code == 0, err
    return out


def _decoded(data: bytes) -> np.ndarray:
    """PNG bytes as (h, w, 3) float in [0, 1]."""
    return np.asarray(Image.open(io.BytesIO(data)).convert("RGB"), dtype=np.float64) / 255


def test_two_regions_that_slug_alike_have_their_own_files_and_crops(regions_run):
    renders = regions_run / "renders"
    reference = _decoded((renders / "reference_v0_96x64.png").read_bytes())
    red, blue = reference[..., 0] > reference[..., 2], reference[..., 2] > reference[..., 0]
    html = (regions_run / "report.html").read_text()
    for red_name, blue_name in (("a b", "a_b"), ("x y", "x.y")):
        masks = {}
        for name, colour in ((red_name, red), (blue_name, blue)):
            path = renders / render_name("region", region=name, view=0, size=(96, 64))
            masks[name] = _decoded(path.read_bytes())[..., 0] > 0.5
            # The region's pixels are its own part's: mostly that colour (the outline may be shared).
            assert masks[name].sum() > 100 and (masks[name] & colour).sum() > 0.8 * masks[name].sum(), name
        assert not (masks[red_name] & masks[blue_name]).any()
        # The report's crop of each: the reference with that region outlined, centred on its own part.
        crops = {}
        for name in (red_name, blue_name):
            uri = re.search(rf'<img src="(data:image/png;base64,[^"]+)" alt="reference, view [0-9]+, the '
                            rf'{re.escape(name)} outlined">', html)
            crops[name] = _decoded(base64.b64decode(uri.group(1).split(",", 1)[1]))
        assert not np.array_equal(crops[red_name], crops[blue_name])
        for name, channel in ((red_name, 0), (blue_name, 2)):
            c = crops[name]
            outline = (c[..., 0] > 0.9) & (c[..., 1] > 0.8) & (c[..., 2] < 0.1)  # the yellow edge drawn on it
            lit = (c.max(axis=2) > 0.1) & ~outline
            assert outline.any() and c[..., channel][lit].mean() > c[..., 2 - channel][lit].mean(), name


# summary.md: text from the files shows as text --------------------------------------------------------------
def test_summary_md_escapes_region_and_model_names(regions_run, tmp_path):
    summary = (regions_run / "summary.md").read_text()
    escaped = "&lt;b&gt;x&lt;/b&gt;\\|y\\*"
    assert "<b>" not in summary and f"On the {escaped}, " in summary
    # The model's name as a hand-edited (or another tool's) results file may have it.
    def rename(doc):
        doc["model"] = HOSTILE
        for r in doc["rows"]:
            r["model"] = HOSTILE
        doc["planned"] = [[HOSTILE, *p[1:]] for p in doc["planned"]]
    folder = edited(regions_run, tmp_path / "renamed", rename)
    assert cli(["report", folder])[0] == 0
    summary = (folder / "summary.md").read_text()
    assert summary.splitlines()[0] == f"# shadebench: {escaped}" and "<b>" not in summary


def test_suite_summary_md_escapes_model_names_and_refuses_folders_outside(regions_run, tmp_path):
    from reports.suite import build_suite_report
    suite = tmp_path / "suite"
    suite.mkdir()
    def rename(doc):  # the header and its rows: a document holds one model
        doc.update(model=HOSTILE)
        for r in doc["rows"]:
            r["model"] = HOSTILE
    edited(regions_run, suite / "m", rename)
    index = {"kind": "shadebench-suite", "name": "<i>suite</i>", "skipped": [],
             "models": [{"name": HOSTILE, "folders": [{"folder": "m", "main": True}]}],
             "runs": [{"cluster": "c|d", "wall_seconds": 1.0, "workers": [{"worker": "<w>", "host": "h*"}],
                       "reruns": [], "failures": [{"task": "t_", "error": "<script>x</script>"}]}]}
    (suite / "suite.json").write_text(json.dumps(index))
    build_suite_report(suite)
    summary = (suite / "summary.md").read_text()
    assert "<b>" not in summary and "<script>" not in summary and "<i>" not in summary
    assert summary.splitlines()[0] == "# shadebench suite: &lt;i&gt;suite&lt;/i&gt;"
    assert "&lt;b&gt;x&lt;/b&gt;\\|y\\*" in summary and "&lt;script&gt;x&lt;/script&gt;" in summary
    index["models"][0]["folders"][0]["folder"] = "../m"
    (suite / "suite.json").write_text(json.dumps(index))
    with pytest.raises(ResultsError, match=r'models\[0\]\.folders\[0\]\.folder is not a folder name.*"\.\./m"'):
        build_suite_report(suite)


# Readers: regular files of bounded size ---------------------------------------------------------------------
def test_a_fifo_or_a_device_as_results_is_refused_without_reading(tmp_path):
    os.mkfifo(tmp_path / "results.json")  # opening it would block until a writer came
    code, err = cli(["report", tmp_path])
    assert code == 2 and "not a regular file" in one_error_line(err)
    with pytest.raises(ResultsError, match="not a regular file"):
        read_json("/dev/zero", "baseline", "make one")


def test_a_results_file_over_the_limit_is_refused_and_the_limit_can_be_raised(run, monkeypatch):
    out, _ = run
    size = (out / "results.json").stat().st_size
    monkeypatch.setenv("SHADEBENCH_MAX_RESULTS_BYTES", str(size - 1))
    code, err = cli(["report", out])
    assert code == 2 and f"more than {size - 1} bytes" in err and "SHADEBENCH_MAX_RESULTS_BYTES" in err
    monkeypatch.setenv("SHADEBENCH_MAX_RESULTS_BYTES", "1M")
    assert len(read_raw(out)["rows"]) == 12  # 2 levels x 3 views x 2 modes


def test_a_damaged_picture_is_left_out_of_the_report_with_a_warning(run, tmp_path):
    folder = edited(run[0], tmp_path / "pictures", lambda doc: None)
    reference = folder / "renders" / "reference_v0_48x32.png"
    reference.unlink()
    os.mkfifo(reference)
    (folder / "renders" / "highlights_v1_48x32.png").write_bytes(b"\x89PNG\r\n\x1a\n" + b"\0" * 64)
    code, err = cli(["report", folder])
    assert code == 0, err
    warnings = err.splitlines()
    assert any(str(reference) in w and "not a regular file" in w for w in warnings), err
    assert any("highlights_v1_48x32.png: not a picture the report can read" in w for w in warnings), err
    assert all(w.startswith("shadebench: warning: ") for w in warnings)


def test_a_gate_file_of_another_shape_is_left_out_with_a_warning(run, tmp_path):
    folder = edited(run[0], tmp_path / "gated", lambda doc: None)
    (folder / "gate.json").write_text(json.dumps({"verdict": "pass", "counts": [1, 2]}))
    code, err = cli(["report", folder])
    assert code == 0 and "gate.json: not a gate file as `shadebench gate` writes it (counts is not an object" in err
    assert "Gate:" not in (folder / "summary.md").read_text()


def test_numbers_beyond_a_measurement_are_refused():
    row = {**dict(zip(KEY, ("m", "original", "vertex", "1", 1, 0, 8, 8))), "triangles": 4,
           "ratios": [1.0] * 6, "calibration_ratios": [2.0] * 6}
    for field, value in (("ratios", [1e16] + [1.0] * 5), ("ratios", [math.inf] * 6), ("triangles", 2 ** 60),
                         ("width", 70000), ("calibration_ratios", [0.0] * 6)):
        with pytest.raises(ResultsError, match=rf"rows\[0\]\.{field}"):
            check_rows([{**row, field: value}], "x.json", ("triangles",))


def test_gate_md_escapes_text_from_the_files(run, tmp_path):
    out, baseline = run
    doc = json.loads(baseline.read_text())
    for r in doc["rows"]:
        r["view_name"] = HOSTILE
    edited_baseline = tmp_path / "baseline.json"
    edited_baseline.write_text(json.dumps(doc))
    folder = edited(out, tmp_path / "gated", lambda d: None)
    code, err = cli(["gate", "--baseline", edited_baseline, "--current", folder])
    assert code == 0, err
    md = (folder / "gate.md").read_text()
    assert "<b>" not in md and "| 25% 1 &lt;b&gt;x&lt;/b&gt;\\|y\\* 48x32 | triangles |" in md
