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
    ('[[views]]\nazimuth = "35"', "views[0]: view: azimuth must be a number, got '35' (str)"),
    ("materials = 5", "materials must be a table of [materials.NAME] tables"),
    ("[[views]]\nazimuth = nan", "views[0].azimuth is nan; every number in a scene must be finite"),
    ("[[views]]\nazimuth = inf", "views[0].azimuth is inf; every number in a scene must be finite"),
    ("[[lights]]\nposition = [0, -inf, 0]", "lights[0].position[1] is -inf"),
    ("[[lights]]\nintensity = nan", "lights[0].intensity is nan"),
    ("attenuation_distance = 0", "attenuation_distance must be > 0"),
    ("views = 3", "views must be an array of tables ([[views]] sections)"),
    ("coefficients = [1, true, 1]", "coefficients must be a list of 3 numbers"),
    ('[materials.m]\nks = "123"', "materials.m.ks must be a list of 3 numbers"),
    ("[materials.m]\nopacity = 2", "materials.m: material 'm': field 'opacity' must be in [0.0, 1.0]"),
    ("[materials]\nm = 1", "materials.m must be a table"),
    ("regions = 4", "regions must be a table of name = "),
    ('[regions]\nglass = "*glass*"', "regions.glass must be a non-empty list of name patterns"),
    ("[regions]\nglass = []", "regions.glass must be a non-empty list of name patterns"),
    ('[regions]\nglass = ["*glass*", 3]', "regions.glass: every pattern must be a non-empty string, got 3"),
    ('[regions]\n"" = ["*"]', "regions: a region name must be a non-empty string, got ''"),
])
def test_bad_scene_is_one_error_naming_file_and_key(tmp_path, text, message):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(ShadingError) as err:
        load_scene(f)
    assert message in str(err.value) and str(f) in str(err.value) and "\n" not in str(err.value)


def test_render_cli_with_a_scene(tmp_path, capsys):
    f = tmp_path / "s.toml"
    f.write_text("resolution = [64, 48]\n[[views]]\nazimuth = 0.0\n")
    out = tmp_path / "car.png"
    assert main(["render", "--model", "builtin:sphere:8", "--mode", "vertex", "--scene", str(f), "--out", str(out)]) == 0
    from PIL import Image
    assert Image.open(out).size == (64, 48)
    assert main(["render", "--mode", "fragment", "--scene", str(tmp_path / "none.toml"), "--out", str(out)]) == 2
    assert "cannot read the scene file" in capsys.readouterr().err
