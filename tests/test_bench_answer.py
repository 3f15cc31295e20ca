"""The answer: samplings, the reference above every candidate, the error split by cause, highlights that follow
the model's own specular range, and answer.json (one for every target, or the cause that bounds it)."""
import json

import numpy as np
import pytest

from bench import metrics
from bench.cli import main
from tests.typed import read_raw
from bench.casework import Job, Reference, work
from meshes.procedural import sphere
from shading import ShadingError
from shading.sampling import Sampling, parse_sampling, parse_samplings

SMALL = ["--levels", "0.25,1,4", "--sizes", "96x64", "--rounds", "6", "--budget", "0.001", "--samples", "1,msaa4,ssaa4"]


def sphere_part(tmp_path, name, **material):
    """A smooth sphere as one JSON part file, with the given Phong material (Kd, Ks, Ns)."""
    ball = sphere(24).parts[0]
    part = {"alias": name, "vertices": ball.positions.ravel().tolist(), "indices": ball.triangles.ravel().tolist(),
            "Kd": [0.5, 0.2, 0.2], **material}
    path = tmp_path / f"{name}.json"
    path.write_text(json.dumps(part))
    return path


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("answer") / "out"
    assert main(["run", "--model", "builtin:sphere:16", "--out", str(out), *SMALL, "--no-search"]) == 0
    return out


def test_samplings_are_named_so_a_user_sees_which_is_which():
    assert parse_sampling("1") == Sampling("single", 1)
    assert parse_sampling("4") == parse_sampling("msaa4") == Sampling("msaa", 4)  # a plain 4 is MSAA
    ssaa = parse_sampling("SSAA16")
    assert (ssaa.name, ssaa.factor, ssaa.shaded_samples) == ("ssaa16", 4, 16)
    assert parse_sampling("msaa4").shaded_samples == 1  # MSAA samples share one shading
    assert [s.name for s in parse_samplings(["1", "4", "msaa4", "ssaa4"])] == ["1", "msaa4", "ssaa4"]
    for bad, message in (("ssaa8", "k\\*k samples"), ("x2", "not a sampling"), ("0", "at least 1")):
        with pytest.raises(ShadingError, match=message):
            parse_sampling(bad)


def test_ssaa_resolve_is_the_box_filter_of_the_larger_picture(gl):
    # 2x2 SSAA drawn and resolved on the GPU equals the 2x-larger picture box-filtered on the CPU, up to the
    # rounding of the resolve's 8-bit output (half a step).
    from shading import Renderer, Scene
    ball = sphere(24)
    scene = Scene()
    pictures = {}
    for key, size, sampling in (("ssaa", (96, 64), parse_sampling("ssaa4")), ("big", (192, 128), Sampling("single", 1)),
                                ("one", (96, 64), Sampling("single", 1)), ("msaa", (96, 64), parse_sampling("msaa4"))):
        renderer = Renderer(gl, scene.with_resolution(*size), size, sampling)
        mesh = renderer.upload(ball)
        pictures[key] = renderer.render(mesh, "fragment", 0).astype(np.float64)
        mesh.release()
        renderer.release()
    box = metrics.downsample(pictures["big"], 2)
    assert np.abs(pictures["ssaa"] - box).max() <= 0.5 / 255 + 1e-6
    # MSAA changes the silhouette (coverage) a lot, and inside the sphere only where two triangles share a pixel
    # (each shaded once): a few 8-bit steps.
    diff = np.abs(pictures["msaa"] - pictures["one"]).max(axis=2)
    covered = pictures["one"].max(axis=2) > 0.12  # the background is 0.1 at most
    inside = covered & np.roll(covered, 1, 0) & np.roll(covered, -1, 0) & np.roll(covered, 1, 1) & \
        np.roll(covered, -1, 1)
    assert diff[covered & ~inside].max() > 0.1 and diff[inside].max() <= 4 / 255


def test_cause_terms_are_one_where_they_must_be(tmp_path):
    # The finest level's per-fragment picture at the reference's sampling against itself: every term is 1 exactly.
    # Through the case's job (casework.work), as the sweep sends it: 8-bit pictures, the reference and the finest
    # picture with the first job of their keys only.
    rng = np.random.default_rng(7)
    picture = rng.integers(0, 256, (40, 60, 3), dtype=np.uint8)
    spec = np.zeros(picture.shape)
    spec[15:25, 20:40] = 0.8
    reference = Reference(picture / 255.0, metrics.highlights(spec))
    pngs = {kind: tmp_path / f"{kind}.png" for kind in ("vertex", "fragment", "diff")}
    keys = dict(view_key=(60, 40, 0), finest_key=(60, 40, "1", 0), pictures=pngs)
    same, spent = work(Job({"vertex": picture, "fragment": picture}, **keys, reference=reference, finest=picture))
    for mode in ("vertex", "fragment"):
        for cause in ("shading", "geometry", "sampling"):
            assert same[mode][f"ssim_highlight_{cause}"] == pytest.approx(1.0, abs=1e-12)
        assert same[mode]["ssim_highlight_ref"] == pytest.approx(1.0, abs=1e-12)
    assert all(p.stat().st_size > 0 for p in pngs.values()) and spent["metrics"] > 0
    # A different per-vertex picture moves only its shading term and its total (the reference and the finest
    # picture are the ones the first job sent).
    other = np.clip(picture + rng.normal(0, 50, picture.shape), 0, 255).astype(np.uint8)
    moved, _ = work(Job({"vertex": other, "fragment": picture}, **keys))
    assert moved["vertex"]["ssim_highlight_shading"] < 0.9 and moved["vertex"]["bounded_by"] == "shading"
    assert moved["vertex"]["ssim_highlight_geometry"] == pytest.approx(1.0, abs=1e-12)
    assert moved["fragment"]["ssim_highlight_ref"] == pytest.approx(1.0, abs=1e-12)


def test_run_writes_the_split_and_the_reference(small_run):
    doc = read_raw(small_run)
    rows = doc["rows"]
    assert len(rows) == 3 * 3 * 3 * 2  # levels x samplings x views x modes
    assert doc["reference"]["samples_per_pixel"] == 16 and doc["reference"]["checked_against"] == 64
    assert {(r["sampling"], r["samples"], r["shaded_samples"]) for r in rows} == {("1", 1, 1), ("msaa4", 4, 1),
                                                                               ("ssaa4", 4, 4)}
    for r in rows:
        if r["lod"] == "x4":  # the finest level: its geometry term is itself
            assert r["ssim_highlight_geometry"] == 1.0
        if r["mode"] == "fragment":
            assert r["ssim_highlight_shading"] == 1.0
        assert r["bounded_by"] in ("shading", "geometry", "sampling")
        assert 0 < r["ssim_highlight_ref"] <= 1 and r["highlight_pixels"] > 0
    # The sampling term belongs to (sampling, view): the same on every level.
    by = {}
    for r in rows:
        by.setdefault((r["sampling"], r["view"]), set()).add(r["ssim_highlight_sampling"])
    assert all(len(v) == 1 for v in by.values())
    checks = doc["references"]
    assert len(checks) == 3 and all(c["check_samples"] == 64 and 0.99 < c["check_ssim_highlight"] <= 1
                                    for c in checks)


def test_answer_json_answers_every_target(small_run):
    answer = json.loads((small_run / "answer.json").read_text())
    assert answer["targets"] == [0.9, 0.95, 0.98, 0.99] and answer["metric"] == "ssim_highlight_ref"
    (size,) = answer["sizes"]
    for t in size["targets"]:
        if t["reached"]:
            c = t["configuration"]
            assert c["ssim_highlight_ref"] >= t["target"] and c["frame_ms_ci"][0] <= c["frame_ms"] <= c["frame_ms_ci"][1]
            if t["other_mode"]:
                o = t["other_mode"]
                # The pick is the cheapest by the drift-free ratio (milliseconds, shown, may disagree on a busy
                # machine): no other configuration is decided faster than it.
                assert o["mode"] != c["mode"] and o["decision"] != "faster"
                assert o["difference_ms"] == pytest.approx(o["frame_ms"] - c["frame_ms"])
        else:
            assert t["bounded_by"] in ("shading", "geometry", "sampling") and "bounded by" in t["sentence"]
    assert [s["sampling"] for s in size["per_sampling"]] == ["1", "msaa4", "ssaa4"]
    for s in size["per_sampling"]:
        assert s["level"] == "original" and "per-fragment at original (" in s["sentence"]
        if s["matched"]:
            assert s["triangles_ratio"] >= 1 and "x the triangles" in s["sentence"]
    assert answer["reference_check"]["ok"] is True
    summary = (small_run / "summary.md").read_text()
    assert summary.index("## The answer") < summary.index("```") and size["targets"][0]["sentence"] in summary


def test_the_reference_must_stand_above_every_candidate(tmp_path, capsys):
    assert main(["run", "--model", "builtin:sphere:8", "--out", str(tmp_path), "--samples", "1,ssaa16"]) == 2
    assert "must stand above every candidate" in capsys.readouterr().err


def test_dim_plastic_highlights_are_judged_and_no_specular_is_nan_with_a_reason(tmp_path):
    plastic = sphere_part(tmp_path, "plastic", Ks=[0.04, 0.04, 0.04], Ns=256)
    matte = sphere_part(tmp_path, "matte")  # no Ks: no specular term is compiled
    small = ["--levels", "1,4", "--sizes", "96x64", "--rounds", "6", "--budget", "0.001", "--samples", "1",
             "--no-search"]
    plastic_run = ["run", "--model", str(plastic), "--out", str(tmp_path / "plastic"), *small, "--no-report"]
    assert main(plastic_run) == 0  # its rows are read, not its report
    rows = read_raw(tmp_path / "plastic")["rows"]
    assert all(np.isfinite(r["ssim_highlight_ref"]) and r["highlight_pixels"] > 0 for r in rows)
    assert all(0.0035 < r["highlight_threshold"] < 0.0045 for r in rows)  # a tenth of the ~0.04 peak
    assert main(["run", "--model", str(matte), "--out", str(tmp_path / "matte"), *small]) == 0
    doc = read_raw(tmp_path / "matte")
    for r in doc["rows"]:
        assert r["ssim_highlight_ref"] is None and r["ssim_highlight_shading"] is None  # NaN, written as null
        assert "no specular term" in r["highlight_note"]
    answer = json.loads((tmp_path / "matte" / "answer.json").read_text())
    assert answer["note"].startswith("no highlights to judge")
    assert all(not t["reached"] for t in answer["sizes"][0]["targets"])
    html = (tmp_path / "matte" / "report.html").read_text()
    assert "no highlights to judge" in html


def test_an_accuracy_short_of_its_target_is_shown_short_of_it():
    """'not reached, best 0.980' against a target of 0.98 would read as reached: the digits that show the gap."""
    from reports.words import short_of
    assert short_of(0.9798, 0.98) == "0.9798" and short_of(0.97996, 0.98) == "0.97996"
    assert short_of(0.9712, 0.98) == "0.971" and short_of(float("nan"), 0.9) == "n/a"
