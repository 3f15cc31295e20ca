"""Regions of a model from its part names: the pixels each covers in the reference, metrics per region, the
answer per region."""
import contextlib
import io
import json

import numpy as np
import pytest
from PIL import Image
from scipy.ndimage import binary_dilation

from bench.cli import main
from tests.typed import read_raw
from meshes.procedural import sphere


def part(name, center, radius, kd, ks=(0.6, 0.6, 0.6)):
    ball = sphere(24).parts[0]
    positions = ball.positions * radius + np.asarray(center, dtype=np.float32)
    return {"alias": name, "vertices": positions.ravel().tolist(), "indices": ball.triangles.ravel().tolist(),
            "Kd": list(kd), "Ks": list(ks), "Ns": 30}


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A red lamp and a blue body side by side, and a small part hidden inside the body; a region whose pattern
    matches nothing."""
    root = tmp_path_factory.mktemp("regions")
    model = root / "model"
    model.mkdir()
    parts = [part("front_lamp", (-1.2, 0, 0), 1.0, (1, 0, 0)), part("blue_body", (1.2, 0, 0), 1.0, (0, 0, 1)),
             part("inner_core", (1.2, 0, 0), 0.3, (0, 1, 0))]
    for i, p in enumerate(parts):
        (model / f"part{i}.json").write_text(json.dumps(p))
    scene = root / "scene.toml"
    scene.write_text('background = [0.0, 0.0, 0.0]\n[regions]\nlamp = ["*LAMP*"]\nbody = ["*body*"]\n'
                     'core = ["*core*"]\nghost = ["*nothing*"]\n')
    out = root / "out"
    argv = ["run", "--model", str(model), "--scene", str(scene), "--levels", "1,4", "--sizes", "96x64", "--no-search",
            "--samples", "1", "--rounds", "6", "--budget", "0.001", "--out", str(out)]
    err = io.StringIO()
    with contextlib.redirect_stderr(err):  # the CLI prints each warning as one line on stderr
        assert main(argv) == 0
    assert "warning: region pattern(s) matching no part of model: ghost: *nothing*" in err.getvalue()
    return out


def png_bytes(path):
    return np.asarray(Image.open(path).convert("RGB"), dtype=np.float64) / 255


def test_each_region_is_exactly_its_parts_pixels(run):
    doc = read_raw(run)
    assert {k: v["part_names"] for k, v in doc["regions"].items()} == {
        "lamp": ["front_lamp"], "body": ["blue_body"], "core": ["inner_core"], "ghost": [], "all":
        ["front_lamp", "blue_body", "inner_core"]}
    for view in range(3):
        reference = png_bytes(run / "renders" / f"reference_v{view}_96x64.png")
        lamp = png_bytes(run / "renders" / f"region-lamp_v{view}_96x64.png")[..., 0] > 0.5
        body = png_bytes(run / "renders" / f"region-body_v{view}_96x64.png")[..., 0] > 0.5
        red = reference[..., 0] > reference[..., 2]
        blue = reference[..., 2] > reference[..., 0]
        dark = reference.max(axis=2) < 0.02  # the silhouette lit at a grazing angle, as dark as the background
        assert lamp.sum() > 200 and body.sum() > 200
        # Inside a part every sample is that part's, so the region and the colour agree exactly; they may differ
        # only on the outline, where a pixel is shared with the background or the other part (a pixel half one
        # and half the other is in both regions: each covers at least half of it; a dim edge of the body behind
        # the bright lamp is still the body's).
        for mask, colour, other in ((lamp, red, body), (body, blue, lamp)):
            interior = colour & np.roll(colour, 1, 0) & np.roll(colour, -1, 0) & np.roll(colour, 1, 1) & \
                np.roll(colour, -1, 1)
            assert mask[interior].all() and not other[interior].any()
            near = binary_dilation(colour | dark, iterations=1)  # the outline: one pixel either way
            assert not (mask & ~near).any()


def test_region_metrics_and_the_hidden_region(run):
    rows = read_raw(run)["rows"]
    for r in rows:
        regions = r["regions"]
        assert regions["lamp"]["highlight_pixels"] > 0 and 0 < regions["lamp"]["ssim_highlight_ref"] <= 1
        assert regions["core"]["pixels"] == 0 and regions["core"]["ssim_highlight_ref"] is None
        assert regions["core"]["note"] == "region core is not visible in this view"
        assert regions["ghost"]["ssim_highlight_ref"] is None
        if r["mode"] == "fragment":
            assert regions["lamp"]["ssim_highlight_shading"] == 1.0
    csv = (run / "regions.csv").read_text().splitlines()
    assert csv[0].endswith("region,ssim_highlight_ref,ssim_highlight_shading,pixels,highlight_pixels,note")
    assert len(csv) == 1 + len(rows) * 5


def test_the_answer_per_region(run):
    answer = json.loads((run / "answer.json").read_text())
    regions = {r["region"]: r for r in answer["sizes"][0]["regions"]}
    assert set(regions) == {"lamp", "body", "core", "ghost", "all"}
    (lamp,) = regions["lamp"]["per_sampling"]
    assert lamp["sentence"].startswith("On the lamp, with 1 sample: ") and "per-fragment at " in lamp["sentence"]
    assert all(not t["reached"] and "no highlights to judge" in t["sentence"] for t in regions["core"]["targets"])
    assert any(s.startswith("On the lamp") for s in answer["region_sentences"])
    html = (run / "report.html").read_text()
    assert "Regions of the model" in html and "lamp outlined" in html


def test_each_default_view_is_drawn_from_its_own_side(tmp_path):
    # Issue 34's swapped view: two default views' angles exchanged (or a sweep drawing view i with another's
    # camera) passed every pytest test; only CI's gate against its baseline saw it. Four coloured balls on the
    # axes: red at +Z (the front), blue at -Z, green at +X, yellow at -X. A view at azimuth a (around +Y from +Z)
    # has the screen's right along (cos a, 0, -sin a), so the balls' left-to-right order on screen is, from the
    # angles the scene documents (shading.scene, DEFAULT_VIEWS): front-left (35 deg): yellow, red, blue, green;
    # front (0 deg): yellow, red, green, and blue behind red (the 8 deg elevation shows its top, above red, at
    # red's x); rear-right (120 deg): red, green, yellow, blue.
    model = tmp_path / "model"
    model.mkdir()
    balls = {"red": ((0, 0, 1), (1, 0, 0)), "blue": ((0, 0, -1), (0, 0, 1)), "green": ((1, 0, 0), (0, 1, 0)),
             "yellow": ((-1, 0, 0), (1, 1, 0))}
    for i, (name, (center, kd)) in enumerate(balls.items()):
        (model / f"part{i}.json").write_text(json.dumps(part(name, center, 0.35, kd, ks=(0.0, 0.0, 0.0))))
    out = tmp_path / "out"
    with contextlib.redirect_stderr(io.StringIO()):
        assert main(["run", "--model", str(model), "--levels", "1", "--sizes", "160x96", "--samples", "1",
                     "--rounds", "6", "--budget", "0.001", "--no-report", "--out", str(out)]) == 0
    expected = {0: ["yellow", "red", "blue", "green"], 1: ["yellow", "red", "green"],
                2: ["red", "green", "yellow", "blue"]}
    assert [v["name"] for v in read_raw(out)["scene"]["views"]] == ["front-left", "front", "rear-right"]
    for view, order in expected.items():
        rgb = png_bytes(out / "renders" / f"reference_v{view}_160x96.png")
        r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
        lit = rgb.max(axis=-1) > 0.15
        masks = {"red": lit & (g < 0.4 * r) & (b < 0.4 * r), "yellow": lit & (g > 0.6 * r) & (b < 0.4 * r),
                 "green": lit & (r < 0.4 * g) & (b < 0.4 * g), "blue": lit & (r < 0.4 * b) & (g < 0.4 * b)}
        seen = {name: np.nonzero(m)[1].mean() for name, m in masks.items() if m.sum() >= 20}
        where = (view, {k: round(v, 1) for k, v in seen.items()})
        assert sorted((c for c in seen if c in order), key=seen.get) == order, where
        if view == 1:  # blue straight behind red
            assert "blue" not in seen or abs(seen["blue"] - seen["red"]) < 3, where
