"""bench.predict: the statistics on meshes of known form, the no-gap and nothing-to-match cases, and the CLI."""
import json
import math

import numpy as np
import pytest

from bench import predict as P
from bench.cli import main
from meshes import Level, Material, Model, Part
from meshes.procedural import sphere_grid, superellipsoid
from shading import Scene
from shading.scene import View


def test_normal_turn_on_a_uv_sphere_matches_its_closed_form():
    """A UV sphere of n_lat rows and n_lon columns (meshes.procedural.sphere_grid) with its exact normals (the unit
    positions): a vertex at latitude phi and longitude lambda has the normal (cos phi cos lambda, sin phi,
    cos phi sin lambda), so the angle d between the normals of two vertices is their great-circle distance,
    cos d = sin phi1 sin phi2 + cos phi1 cos phi2 cos(lambda2 - lambda1) (the spherical law of cosines). A quad's
    triangle spans one row step dphi = pi / n_lat and one column step dlambda = 2 pi / n_lon; its largest such
    angle is its diagonal's. For the triangles with a corner on the equator (phi1 = 0, phi2 = +-dphi) that is
    cos d = cos dphi cos dlambda; a pole's fan triangle (phi1 = +-pi/2) turns by dphi along each meridian and, across
    the row, by cos d = sin^2 phi + cos^2 phi cos dlambda with phi = pi/2 - dphi: the meridian's dphi is the larger."""
    n_lat, n_lon = 8, 16
    positions, triangles = sphere_grid(superellipsoid((0, 0, 0), (1, 1, 1)), n_lat, n_lon)
    turn = P.normal_turn(positions, triangles)
    dphi, dlam = math.pi / n_lat, 2 * math.pi / n_lon
    lat = np.arcsin(np.clip(positions[:, 1], -1, 1))
    on_equator = (np.abs(lat[triangles]) < 1e-9).any(axis=1) & (np.abs(lat[triangles]).max(axis=1) < 0.5 * math.pi - 1e-6)
    assert on_equator.sum() == 4 * n_lon  # two rows of quads touch the equator, two triangles a quad
    assert np.allclose(turn[on_equator], math.acos(math.cos(dphi) * math.cos(dlam)), atol=1e-6)
    fan = np.abs(lat[triangles]).max(axis=1) > 0.5 * math.pi - 1e-6
    assert fan.sum() == 2 * n_lon and np.allclose(turn[fan], dphi, atol=1e-6)


def test_lobe_halfwidth_and_toksvig_exponent():
    # (cos t)^Ns = 1/2 at t = arccos(2^(-1/Ns)); for Ns = 1 that is 60 degrees exactly.
    assert P.lobe_halfwidth(1.0) == pytest.approx(math.pi / 3)
    # the small-angle form sqrt(2 ln 2 / Ns) the issue quotes, within 0.1% at Ns = 1000
    assert P.lobe_halfwidth(1000.0) == pytest.approx(math.sqrt(2 * math.log(2) / 1000), rel=1e-3)
    # Toksvig 2004: |n| = 1 keeps Ns; Ns (1/|n| - 1) = 1 halves it
    assert P.toksvig_exponent(64.0, 1.0) == 64.0
    assert P.toksvig_exponent(64.0, 64.0 / 65.0) == pytest.approx(32.0)


def _plane(n: int = 6, ks=(0.5, 0.5, 0.5)) -> Model:
    """A flat n x n grid in the XY plane facing +Z, every vertex normal (0, 0, 1): flat faces."""
    x, y = np.meshgrid(np.linspace(-1, 1, n + 1), np.linspace(-1, 1, n + 1))
    positions = np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)]).astype(np.float32)
    i = np.arange((n + 1) * (n + 1)).reshape(n + 1, n + 1)
    a, b, c, d = i[:-1, :-1].ravel(), i[:-1, 1:].ravel(), i[1:, :-1].ravel(), i[1:, 1:].ravel()
    triangles = np.concatenate([np.column_stack([a, b, d]), np.column_stack([a, d, c])]).astype(np.uint32)
    normals = np.tile(np.float32([0, 0, 1]), (len(positions), 1))
    return Model("plane", (Part("plane", positions, triangles, normals, Material("flat", ks=ks, ns=32.0)),))


def _levels(model: Model) -> list[Level]:
    """The plane as the original and x4 (one midpoint subdivision: still flat), without the ladder's Hausdorff
    sampling (meshes.lod_ladder), which would take longer than the prediction."""
    from meshes.lod import midpoint_subdivide
    part = model.parts[0]
    finer = Model("plane", (Part("plane", *_as_part(midpoint_subdivide(part.positions, part.triangles, part.normals)),
                                 part.material),))
    return [Level(label, fraction, m, "original", m.triangle_count, m.triangle_count, 0.0, 0.0, 0.0)
            for label, fraction, m in (("original", 1.0, model), ("x4", 4.0, finer))]


def _as_part(made) -> tuple:
    positions, triangles, normals = made
    return positions.astype(np.float32), triangles.astype(np.uint32), normals.astype(np.float32)


#: Head-on from far away (a narrow field of view at 1000 radii): the view and light directions, and so N.H, are
#: the same over the whole plane.
HEAD_ON = Scene(views=(View(azimuth=0.0, elevation=0.0, distance=1000.0, fov=1.0, name="head-on"),))


def test_flat_faces_lit_head_on_predict_no_gap():
    model = _plane()
    doc = P.predict(_levels(model), HEAD_ON, [(64, 48)], ["1"], model)
    record = doc["sizes"][0]["per_sampling"][0]
    for level in record["levels"]:
        stats = level["views"][0]
        assert stats["turn_over_lobe"] == 0.0  # flat faces: no normal turns
        assert stats["blythe"] < 1e-9 and stats["integral"] < 1e-6
        for c in P.CANDIDATES[:2]:
            assert level["ssim"][c]["vertex"] == pytest.approx(level["ssim"][c]["fragment"], abs=1e-6)
    # per-vertex already matches at the coarsest level
    assert record["crossover"] == [1.0, 1.0, 1.0] and record["words"] == "at or below the coarsest level"
    assert P.prediction_words(record) == "predicted 1x [1, 1]"


def test_a_scene_without_specular_predicts_nothing_to_match():
    model = _plane()
    scene = Scene(materials={"flat": {"ks": [0.0, 0.0, 0.0]}})
    doc = P.predict(_levels(model)[:1], scene, [(64, 48)], ["1"], model)
    assert doc["sizes"] == [] and "Ks = 0 everywhere" in doc["nothing_to_match"]
    assert "nothing to match: no material of plane has a specular term" in P.text(doc)
    no_cs = Scene(coefficients=(1.0, 1.0, 0.0))
    assert "Cs is 0" in P.predict(_levels(model)[:1], no_cs, [(64, 48)], ["1"],
                                  model)["nothing_to_match"]


def test_crossover_between_two_levels_takes_the_gap_as_a_power_of_the_triangles():
    fractions, fragment = [0.25, 1.0, 4.0, 16.0], [0.99] * 4
    # gaps 0.03 at x4 and 0.002 at x16 (within the 0.005 tolerance): gap = 0.03 (f / 4)^-p with 4^p = 15, which is
    # 0.005 at f = 4 x 4^(log 6 / log 15)
    value, words = P.crossover(fractions, fragment, [0.2, 0.1, 0.03, 0.002], 0.99 - 0.005, spread=1.0)
    assert value[0] == pytest.approx(4 * 4 ** (math.log(6) / math.log(15))) and value[1] == value[0] == value[2]
    assert words == ""
    # a gap of 0 at x16: the SSIM linear in log triangles, (0.985 - 0.96) / (0.99 - 0.96) = 5/6 of the way
    value, _ = P.crossover(fractions, fragment, [0.2, 0.1, 0.03, 0.0], 0.985, spread=1.0)
    assert value[0] == pytest.approx(4 * 4 ** (5 / 6))
    # the interval: the gaps halved and doubled
    value, _ = P.crossover(fractions, fragment, [0.2, 0.1, 0.03, 0.002], 0.985, spread=2.0)
    assert value[1] == pytest.approx(4 * 4 ** (math.log(3) / math.log(15)))
    assert value[2] == pytest.approx(4 * 4 ** (math.log(12) / math.log(15)))
    value, words = P.crossover(fractions, fragment, [0.2, 0.1, 0.03, 0.02], 0.985)
    assert value is None and words.startswith("beyond the ladder: no level up to x16")
    assert P.prediction_words({"crossover": None, "words": words}) == "predicted: beyond the ladder"
    assert P.prediction_words({"crossover": [1.6, 1.2, 2.2]}) == "predicted 1.6x [1.2, 2.2]"


def test_cli_predict_bad_input_is_one_line_with_exit_2(capsys, tmp_path):
    with pytest.raises(SystemExit) as e:
        main(["predict", "--sizes", "10x10"])
    assert e.value.code == 2 and "--sizes" in capsys.readouterr().err
    assert main(["predict", "--model", str(tmp_path / "missing.obj")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("shadebench: error:") and len(err.strip().splitlines()) == 1


def test_cli_predict_writes_predict_json(capsys, tmp_path):
    assert main(["predict", "--model", "builtin:sphere:8", "--levels", "1,4", "--sizes", "64x36",
                 "--samples", "1,ssaa4", "--out", str(tmp_path), "-q"]) == 0
    out = capsys.readouterr().out
    assert "64x36 sampling 1 (match per-fragment at original):" in out and "crossover (integral):" in out
    doc = json.loads((tmp_path / "predict.json").read_text())
    assert doc["kind"] == "shadebench prediction" and doc["candidate"] == "integral"
    assert set(doc["constants"]) == {"scale", "dilution", "geometry_scale", "sampling_loss", "edge_scale", "spread",
                                    "match_tolerance"}
    size = doc["sizes"][0]
    assert (size["width"], size["height"]) == (64, 36)
    assert [r["sampling"] for r in size["per_sampling"]] == ["1", "ssaa4"]
    for record in size["per_sampling"]:
        assert record["level"] == "original" and set(record["candidates"]) == set(P.CANDIDATES)
        assert record["crossover"] is None or len(record["crossover"]) == 3
        assert [lv["lod"] for lv in record["levels"]] == ["original", "x4"]
        assert set(record["levels"][0]["ssim"]["integral"]) == {"vertex", "fragment"}


def _document_with(prediction) -> dict:
    """tests/data/results-v5.json (a stored run of schema 5, upgraded where read) with a `prediction` record."""
    from pathlib import Path
    doc = json.loads((Path(__file__).parent / "data" / "results-v5.json").read_text())
    return {**doc, "prediction": prediction}


def test_results_json_keeps_the_prediction_typed_and_refuses_a_malformed_one(tmp_path):
    from bench.results.document import read_document
    from bench.results.files import ShadebenchError
    record = P.prediction_record({"candidate": "integral", "sizes": [{"width": 64, "height": 36, "per_sampling": [
        {"sampling": "1", "level": "original", "crossover": [1.6, 1.2, 2.2], "words": ""},
        {"sampling": "msaa4", "level": "original", "crossover": None, "words": "beyond the ladder: no level"}]}]},
        0.5)
    results = read_document(_document_with(record.as_json()), tmp_path / "results.json")
    got = results.prediction
    assert got.candidate == "integral" and got.seconds == 0.5
    assert [c.crossover for c in got.crossovers] == [(1.6, 1.2, 2.2), None]
    assert P.prediction_words(got.crossovers[0].as_json()) == "predicted 1.6x [1.2, 2.2]"
    assert P.prediction_words(got.crossovers[1].as_json()) == "predicted: beyond the ladder"
    bad = record.as_json()
    bad["crossovers"][0]["crossover"] = [1.6, 1.2]
    with pytest.raises(ShadebenchError, match="prediction"):
        read_document(_document_with(bad), tmp_path / "results.json")


@pytest.mark.parametrize("crossing, predicted, most", [(2.71, 2.71, 2), (2.71, 2.5, 4), (2.71, 1.2, 5)])
def test_the_search_starts_from_the_predicted_crossover(crossing, predicted, most):
    """tests/test_sweep_plan.py's made-up accuracy curve crossing the goal at `crossing` times the original's, its
    search from the grid's bracket (original, x4) started at the two probes around a prediction
    (bench.sweep.search.predicted_probes): a right prediction ends it in two levels (a plain bisection takes 4
    here), a wrong one here at most one level more (two probes on one side of the crossing can cost two), and the
    bracket still holds the crossing."""
    from bench.results.document import PredictedCrossover, PredictionRecord
    from bench.sweep.search import SEARCH_PRECISION, bisect, predicted_probes
    goal = 0.95

    def measure(fraction):
        return f"x{fraction:g}", int(round(10000 * fraction)), goal + 0.02 * math.log(fraction / crossing)
    record = PredictionRecord("integral", 0.1, None, (PredictedCrossover(64, 36, "1", "original",
                                                                          (predicted, predicted, predicted), ""),))
    first = predicted_probes(record, 64, 36, "1")
    assert predicted_probes(record, 64, 36, "msaa4") == () and predicted_probes(None, 64, 36, "1") == ()
    tried, low, high = bisect(("original", 1.0, 10000), ("x4", 4.0, 40000), goal, measure, first)
    assert high[2] <= low[2] * SEARCH_PRECISION and low[2] / 10000 <= crossing <= high[2] / 10000
    assert len(tried) <= most
    plain, _, _ = bisect(("original", 1.0, 10000), ("x4", 4.0, 40000), goal, measure)
    assert len(plain) == 4
