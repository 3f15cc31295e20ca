"""Scene files: documented defaults, every key read, and clear errors naming the file and the key."""
import pytest

from bench.cli import main
from shading import Scene, ShadingError, load_scene


def test_scene_file_overrides_defaults(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text("""
resolution = [320, 200]
coefficients = [0.5, 1.0, 2.0]
ambient = [0.1, 0.1, 0.1]
attenuation = true
two_sided = false
[[views]]
azimuth = 90.0
elevation = 5.0
[[lights]]
position = [1.0, 2.0, 3.0]
space = "world"
intensity = 2.0
[materials.mtl00]
ks = [0.0, 0.0, 0.0]
""")
    s = load_scene(f)
    assert s.resolution == (320, 200) and s.coefficients == (0.5, 1.0, 2.0) and s.attenuation and not s.two_sided
    assert len(s.views) == 1 and s.views[0].azimuth == 90.0 and s.views[0].distance == Scene().views[0].distance
    assert s.lights[0].space == "world" and tuple(s.lights[0].radiance) == (2.0, 2.0, 2.0)
    assert s.materials == {"mtl00": {"ks": [0.0, 0.0, 0.0]}}
    assert s.source == str(f)


@pytest.mark.parametrize("text, message", [
    ("colour = 1", "unknown key(s) colour"),
    ("resolution = [10]", "resolution must be [width, height]"),
    ("coefficients = [1, 2]", "coefficients must be a list of 3 numbers"),
    ("[[views]]\ndistance = 0.5", "distance must be in (1, 1e4)"),
    ("[[lights]]\nspace = 'model'", "space must be 'view' or 'world'"),
    ("[materials.m]\nshine = 3", "materials.m: unknown key(s) shine"),
    ("resolution = [", "invalid TOML"),
])
def test_bad_scene_is_a_clear_error(tmp_path, text, message):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(ShadingError, match=message.replace("(", r"\(").replace(")", r"\)").replace("[", r"\[")
                       .replace("]", r"\]")) as err:
        load_scene(f)
    assert "bad.toml" in str(err.value)


def test_render_cli_with_a_scene(tmp_path, capsys):
    f = tmp_path / "s.toml"
    f.write_text("resolution = [64, 48]\n[[views]]\nazimuth = 0.0\n")
    out = tmp_path / "car.png"
    assert main(["render", "--model", "builtin:sphere:8", "--mode", "vertex", "--scene", str(f), "--out", str(out)]) == 0
    from PIL import Image
    assert Image.open(out).size == (64, 48)
    assert main(["render", "--mode", "fragment", "--scene", str(tmp_path / "none.toml"), "--out", str(out)]) == 2
    assert "cannot read the scene file" in capsys.readouterr().err
