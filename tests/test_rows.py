"""bench.results.rows: a case row read into its typed parts and written back is the same row, column for column; a
field that breaks its kind is refused in one line that names the file, the row and the field."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from bench.results import rows
from bench.results import schema
from bench.results.rows import CaseRow


def full_row(**changes) -> dict:
    """A row of results.json as a run writes it (values chosen by hand, each within its kind)."""
    row = {"model": "builtin:car", "lod": "25%", "fraction": 0.25, "method": "quadric", "triangles": 1200,
           "vertices": 640, "geometric_error": 0.01, "geometric_error_mean": 0.002, "mode": "vertex",
           "sampling": "msaa4", "samples": 4, "shaded_samples": 1, "view": 1, "view_name": "front", "width": 64,
           "height": 36, "effects": "ambient+diffuse+specular", "frames": 40, "rounds": 8, "batch": 5,
           "lead_in": True, "timing_stop": "precision", "precision": 0.02, "precision_target": 0.03,
           "rounds_raced": 0, "timing_note": "", "frame_ms": 2.0, "frame_ms_p10": 1.8, "frame_ms_p90": 2.4,
           "frame_ms_iqr": 0.3, "frame_ms_ci_low": 1.9, "frame_ms_ci_high": 2.1, "gpu_ms": None,
           "gpu_note": "software rasterizer", "submit_ms": 0.1, "cost_ratio": 0.9, "cost_ratio_ci_low": 0.85,
           "cost_ratio_ci_high": 0.95, "frame_per_calibration": 1.5, "frame_per_calibration_ci_low": 1.4,
           "frame_per_calibration_ci_high": 1.6, "calibration_ms": 1.3, "ssim_pair": 0.97, "ssim_ref": 0.95,
           "ssim_highlight_ref": 0.8, "ssim_highlight_shading": 0.82, "ssim_highlight_geometry": 0.99,
           "ssim_highlight_sampling": None, "bounded_by": "shading", "psnr_ref": 31.5, "flip_ref": 0.05,
           "highlight_pixels": 120, "highlight_threshold": 0.6, "highlight_note": "",
           "samples_ms": [2.0, 2.1], "ratios": [0.9, 0.91], "calibration_ratios": [1.5, 1.6],
           "calibration_samples_ms": [1.3, 1.31], "gpu_ns": [], "calibration_lead_in": False,
           "regions": {"headlights": {"ssim_highlight_ref": 0.7, "ssim_highlight_shading": None, "pixels": 300,
                                      "highlight_pixels": 20, "note": None}},
           "worker": "w1", "machine": "host-a"}
    return {**row, **changes}


def test_a_row_read_and_written_back_is_the_same_row():
    row = full_row()
    typed = CaseRow.from_columns(row, required=schema.REPORT_FIELDS)
    assert json.dumps(schema.clean(typed.as_record()), sort_keys=True) == json.dumps(row, sort_keys=True)
    assert list(typed.as_columns()) == list(schema.COLUMNS)
    # Each field lands in its part, typed as the dataclass says: null numbers NaN, lists tuples, tags kept.
    assert typed.key == ("builtin:car", "25%", "vertex", "msaa4", 4, 1, 64, 36) == schema.row_key(row)
    assert typed.case == schema.case_key(row)
    assert typed.level.triangles == 1200 and typed.timing.ratios == (0.9, 0.91)
    assert math.isnan(typed.timing.gpu_ms) and math.isnan(typed.accuracy.term("sampling"))
    assert typed.accuracy.term("shading") == 0.82
    assert typed.regions.names == ["headlights"] and math.isnan(typed.regions.get("headlights").ssim_highlight_shading)
    assert typed.tag("worker") == "w1" and typed.tag("host") is None


def test_the_flat_columns_are_the_csv_a_run_writes():
    """The store writes results.csv from as_columns(): NaN and null are both an empty cell, and the PSNR of two
    identical pictures (inf in memory, null in JSON) is "inf", as before."""
    row = CaseRow.from_columns(full_row(gpu_ms=math.nan, psnr_ref=math.inf))
    table = pd.DataFrame([row.as_columns()], columns=list(schema.COLUMNS))
    line = table.to_csv(index=False).splitlines()[1].split(",")
    at = dict(zip(schema.COLUMNS, line))
    assert at["gpu_ms"] == "" and at["ssim_highlight_sampling"] == "" and at["frame_ms"] == "2.0"
    assert at["psnr_ref"] == "inf" and schema.clean(row.as_record())["psnr_ref"] is None


@pytest.mark.parametrize("field, value, words", [
    ("frame_ms", "abc", 'rows[3].frame_ms is not a number > 0'),
    ("triangles", 1.5, "rows[3].triangles is not an integer >= 1"),
    ("mode", "per-pixel", 'rows[3].mode is not one of "vertex", "fragment"'),
    ("ssim_ref", 1.5, "rows[3].ssim_ref is not a number from -1 to 1"),
    ("ratios", [1.0, -2.0], "rows[3].ratios[1] is not a number > 0"),
])
def test_a_field_out_of_its_kind_is_refused_in_one_line(field, value, words):
    with pytest.raises(schema.ResultsError) as e:
        CaseRow.from_columns(full_row(**{field: value}), where="rows[3]", path="DIR/results.json")
    message = str(e.value)
    assert message.startswith("DIR/results.json: " + words) and "\n" not in message and "rerun" in message


def test_a_partial_row_reads_with_what_it_needs_and_is_written_without_what_it_lacks():
    """A baseline keeps some fields: it reads with the gate's required fields, and writes back only those."""
    kept = {k: v for k, v in full_row().items() if k in (*schema.GATE_FIELDS, "cost_ratio")}
    typed = CaseRow.from_columns(kept, required=schema.GATE_FIELDS)
    assert math.isnan(typed.level.fraction) and typed.timing.frames is None
    assert set(typed.as_record()) == set(kept)
    with pytest.raises(schema.ResultsError, match="rows\\[0\\] lacks ratios"):
        rows.case_rows({"rows": [{k: v for k, v in kept.items() if k != "ratios"}]}, required=schema.GATE_FIELDS)


def test_rows_are_frozen():
    typed = CaseRow.from_columns(full_row())
    with pytest.raises(AttributeError):
        typed.mode = "fragment"
    assert rows.replace(typed, mode="fragment").mode == "fragment" and typed.mode == "vertex"


# Schema history: the previous version is read (upgraded), an older one refused in one line ---------------------
def _run(folder, version: int):
    """A finished two-row run (one case, both modes) written as schema `version`: 5 as a run writes it, 4
    without what schema 5 added (bench.results.document.upgrade_4 says which fields)."""
    rng = np.random.default_rng(5)
    rows_ = []
    for mode in ("vertex", "fragment"):
        r = full_row(mode=mode, ratios=list(0.9 + 0.01 * rng.standard_normal(20)),
                     calibration_ratios=list(1.5 + 0.01 * rng.standard_normal(20)),
                     samples_ms=list(2.0 + 0.02 * rng.standard_normal(100)))
        if version == 4:
            for added in ("rounds_raced", "timing_note", "calibration_samples_ms", "gpu_ns", "calibration_lead_in"):
                r.pop(added)
        rows_.append(r)
    doc = {"schema_version": version, "model": "builtin:car", "source": "builtin:car",
           "environment": {"gl_renderer": "llvmpipe (test)", "git_commit": "abc"}, "calibration": {"version": 1},
           "planned": [list(schema.row_key(r)) for r in rows_], "finished": "2026-12-15T00:00:00+00:00",
           "rows": rows_}
    folder.mkdir(parents=True)
    (folder / "results.json").write_text(json.dumps(doc))
    return folder


def test_report_gate_and_suite_read_the_previous_schema(tmp_path):
    from bench.cli import main
    from reports import suite
    current, old = _run(tmp_path / "v5", 5), _run(tmp_path / "suite" / "m", 4)
    assert main(["baseline", "--from", str(current), "--out", str(tmp_path / "b.json")]) == 0
    assert main(["gate", "--baseline", str(tmp_path / "b.json"), "--current", str(old)]) == 0
    assert json.loads((old / "gate.json").read_text())["verdict"] == "pass"
    assert main(["report", str(old)]) == 0 and (old / "report.html").stat().st_size > 0
    from bench.results.document import read_results
    typed = read_results(old).rows
    assert [r.timing.rounds_raced for r in typed] == [0, 0] and typed[0].timing.gpu_ns == ()
    entries = suite.entries(tmp_path / "suite", {"models": [{"folders": [{"folder": "m"}]}]})
    assert [e.label for e in entries] == ["m"] and entries[0].results.upgraded_from == 4


@pytest.mark.parametrize("version", [3, 7])
def test_report_and_gate_refuse_another_schema_in_one_line(tmp_path, capsys, version):
    from bench.cli import main
    current = _run(tmp_path / "v5", 5)
    assert main(["baseline", "--from", str(current), "--out", str(tmp_path / "b.json")]) == 0
    other = _run(tmp_path / "other", 5)
    doc = json.loads((other / "results.json").read_text())
    (other / "results.json").write_text(json.dumps({**doc, "schema_version": version}))
    capsys.readouterr()
    for argv in (["report", str(other)], ["gate", "--baseline", str(tmp_path / "b.json"), "--current", str(other)]):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert "\n" not in err and f"schema version {version}, this shadebench reads 6" in err, err


# The upgrade chain, on stored files of each version (tests/data: written by shadebench at the commit each names
# in environment.git_commit: results-v4.json by the last commit of schema 4, results-v5.json by c2cd065; a tiny
# sweep of builtin:sphere:8, levels 25% and original, 48x32, one sample) -----------------------------------------
DATA = Path(__file__).parent / "data"


@pytest.mark.parametrize("version", [4, 5])
def test_a_stored_file_of_each_version_is_read_reported_and_gated(tmp_path, version):
    from bench.cli import main
    from bench.results.document import read_results
    assert set(schema.UPGRADES) | {schema.SCHEMA_VERSION} == {4, 5, 6}  # a new version adds its stored file here
    folder = tmp_path / "run"
    folder.mkdir()
    (folder / "results.json").write_bytes((DATA / f"results-v{version}.json").read_bytes())
    results = read_results(folder)
    assert results.schema_version == schema.SCHEMA_VERSION == 6 and len(results.rows) == 12
    assert results.upgraded_from == version
    assert all(r.timing.rounds_raced == 0 for r in results.rows) if version == 4 else results.decisions is not None
    assert main(["report", str(folder)]) == 0 and (folder / "report.html").stat().st_size > 0
    assert main(["baseline", "--from", str(folder), "--out", str(tmp_path / "b.json")]) == 0
    assert main(["gate", "--baseline", str(tmp_path / "b.json"), "--current", str(folder)]) == 0


def test_the_suite_plots_of_a_model_with_no_timed_pair_draw_what_was_measured(tmp_path):
    """A suite's slice may time no pair of modes (the timing its answer asks; the rest placed by a probe frame): no
    level has a cost ratio. The trade plot drew a log axis of no point, matplotlib's ValueError, and the suite lost
    its report (CI, issue 27); now that panel says why it is empty and the accuracy panel is drawn."""
    from reports import suite
    folder = _run(tmp_path / "suite" / "m", 5)
    doc = json.loads((folder / "results.json").read_text())
    placed = {"cost_ratio": None, "cost_ratio_ci_low": None, "cost_ratio_ci_high": None, "ratios": [],
              "calibration_ratios": [], "rounds": 0, "frames": 1, "timing_stop": "placed", "samples_ms": [2.0]}
    doc["rows"] = [{**r, **placed} for r in doc["rows"]]
    (folder / "results.json").write_text(json.dumps(doc))
    items = suite.entries(tmp_path / "suite", {"models": [{"folders": [{"folder": "m"}]}]})
    assert suite._pairs(items[0]).cost_ratio.isna().all()
    for png in (suite.trade_plot(items), suite.frame_time_plot(items)):
        assert png is not None and png.startswith(b"\x89PNG")
