"""Hostile scenes and units (issue 12): one-line errors naming the key, regions from part names (issue 15), and
pictures that do not depend on where the model sits or on its unit."""
import json

import numpy as np
import pytest

import meshes
from shading import Scene, ShadingError, load_scene
from shading.scene import DEFAULT_REGIONS, region_parts, unknown_material_overrides


def test_constructors_refuse_strings_and_non_finite_numbers():
    from shading import Light, View
    with pytest.raises(ShadingError, match="view: azimuth must be a number"):
        View(azimuth="35")
    with pytest.raises(ShadingError, match="view front: elevation must be a finite number"):
        View(elevation=float("nan"), name="front")
    with pytest.raises(ShadingError, match="light: intensity must be a finite number"):
        Light(intensity=float("inf"))
    with pytest.raises(ShadingError, match="defaults: background must be a list of 3 numbers"):
        Scene(background=(0, float("nan"), 0))


def test_unknown_material_overrides_are_named(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text("[materials.paint]\nks = [0, 0, 0]\n[materials.typo]\nns = 3\n")
    scene = load_scene(f)
    car = meshes.load("builtin:car")
    assert unknown_material_overrides(scene, car.materials) == ["typo"]
    assert unknown_material_overrides(scene, ["paint", "typo"]) == []
    assert unknown_material_overrides(Scene(), car.materials) == []


def test_regions_from_a_file_replace_the_defaults_and_keep_all(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text('[regions]\nlamps = ["*LAMP*"]\nred = ["r?d", "nothing*"]\n')
    scene = load_scene(f)
    assert scene.regions == {"lamps": ("*LAMP*",), "red": ("r?d", "nothing*"), "all": ("*",)}
    # Two parts: matching is case-insensitive and over the whole name.
    regions, unmatched = region_parts(scene, ["Red", "headlamp_left"])
    assert regions == {"lamps": [1], "red": [0], "all": [0, 1]}
    assert unmatched == ["red: nothing*"]
    assert Scene().regions == DEFAULT_REGIONS and "all" in Scene().regions


def test_default_regions_on_the_builtin_car():
    car = meshes.load("builtin:car")
    names = [p.name for p in car.parts]
    regions, unmatched = region_parts(Scene(), names)
    by_name = {k: sorted(names[i] for i in v) for k, v in regions.items()}
    assert by_name["headlights"] == ["headlight_left", "headlight_right"]
    assert by_name["taillights"] == ["taillight_left", "taillight_right"]
    assert by_name["glass"] == ["glass"] and by_name["body"] == ["body"]
    assert len(by_name["wheels"]) == 8 and len(by_name["all"]) == len(names)
    assert unmatched == []  # default patterns for other naming conventions are not reported


@pytest.mark.slow
def test_default_regions_on_nissan_gtr(nissan):
    names = [p.name for p in nissan.parts]
    regions, unmatched = region_parts(Scene(), names)
    lights = [names[i] for i in regions["headlights"]]
    assert lights and all("headlight" in n.lower() or "glasslight" in n.lower() for n in lights)
    assert any("LIGHT-etc_Entity88_glassLight" in n for n in lights)
    assert any("_door-glass_" in names[i] for i in regions["glass"])
    assert any("tail-lamp" in names[i] for i in regions["taillights"])
    assert any(names[i].endswith("_roof_paint") for i in regions["body"])
    assert len(regions["all"]) == 178 and unmatched == []


def _ball_part(positions, name="ball"):
    ball = meshes.load("builtin:sphere:24").parts[0]
    return {"alias": name, "vertices": np.asarray(positions, dtype=np.float64).ravel().tolist(),
            "indices": ball.triangles.ravel().tolist(), "Kd": [0.6, 0.6, 0.7], "Ks": [0.5, 0.5, 0.5], "Ns": 64}


def test_far_and_tiny_models_render_as_the_untouched_one(tmp_path, gl):
    """Issue 12: a model translated by 1e7, or scaled by 1e-9, renders within SSIM 0.98 of the untouched model
    in both modes. Without re-centring in float64 the far one collapses to a few float32 steps; without
    conditioning the scale the tiny one falls under the lighting's LIGHTING_EPS and renders saturated."""
    from bench.metrics import ssim
    from shading import Renderer
    unit = meshes.load("builtin:sphere:24").parts[0].positions.astype(np.float64)
    files = {}
    for name, positions in (("unit", unit), ("far", unit + 1e7), ("tiny", unit * 1e-9)):
        files[name] = tmp_path / f"{name}.json"
        files[name].write_text(json.dumps(_ball_part(positions)))
    renderer = Renderer(gl, Scene(), (160, 90))
    pictures = {}
    for name, path in files.items():
        mesh = renderer.upload(meshes.load(path, use_cache=False))
        pictures[name] = {mode: renderer.render(mesh, mode, 0) for mode in ("vertex", "fragment")}
        mesh.release()
    for mode in ("vertex", "fragment"):
        assert pictures["unit"][mode].std() > 0.05  # something is drawn, not the background only
        for name in ("far", "tiny"):
            assert ssim(pictures["unit"][mode], pictures[name][mode]) >= 0.98, (name, mode)
    renderer.release()
