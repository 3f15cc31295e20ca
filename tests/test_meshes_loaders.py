"""Loaders: the JSON part format and its bad inputs, trimesh formats, builtins, the cache."""
import json
import zipfile

import numpy as np
import pytest

import meshes
from meshes import MeshError, MeshWarning

TRI = {"alias": "tri", "vertices": [0, 0, 0, 1, 0, 0, 0, 1, 0], "indices": [0, 1, 2],
       "Ka": [0, 0, 0], "Kd": [0.5, 0.5, 0.5], "Ks": [0.2, 0.2, 0.2], "Ns": 10, "d": 1.0}


def part(**changes):
    obj = dict(TRI)
    obj.update(changes)
    return {k: v for k, v in obj.items() if v is not None}


def write_zip(path, entries: dict):
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        for name, data in entries.items():
            z.writestr(name, data if isinstance(data, (bytes, str)) else json.dumps(data))
    return path


def load_fresh(path):
    return meshes.load(path, use_cache=False)


def test_folder_of_parts_loads_in_numeric_order(tmp_path):
    for i in (1, 2, 10):
        (tmp_path / f"part{i}.json").write_text(json.dumps(part(alias=f"p{i}")))
    model = load_fresh(tmp_path)
    assert [p.name for p in model.parts] == ["p1", "p2", "p10"]


def test_zip_archive_loads_with_materials(tmp_path):
    z = write_zip(tmp_path / "car.zip", {"part1.json": part(), "part2.json": part(Kd=[1, 0, 0], d=0.5)})
    model = load_fresh(z)
    assert model.name == "car" and len(model.parts) == 2
    assert model.parts[1].material.kd == (1.0, 0.0, 0.0) and model.parts[1].material.opacity == 0.5
    assert len(model.materials) == 2
    assert model.parts[0].positions.dtype == np.float32 and model.parts[0].triangles.dtype == np.uint32


def test_one_part_file_loads(tmp_path):
    f = tmp_path / "part7.json"
    f.write_text(json.dumps(part()))
    model = load_fresh(f)
    assert model.triangle_count == 1
    np.testing.assert_array_equal(model.parts[0].normals, [[0, 0, 1]] * 3)


def test_valid_normals_key_is_used_and_invalid_is_replaced(tmp_path):
    given = [1, 0, 0] * 3
    f = tmp_path / "a.json"
    f.write_text(json.dumps(part(normals=given)))
    np.testing.assert_array_equal(load_fresh(f).parts[0].normals, [[1, 0, 0]] * 3)
    f.write_text(json.dumps(part(normals=[0, 0, 0] * 3)))
    with pytest.warns(MeshWarning, match="field 'normals' is not one unit normal per vertex"):
        np.testing.assert_array_equal(load_fresh(f).parts[0].normals, [[0, 0, 1]] * 3)


@pytest.mark.parametrize("data, message", [
    ('{"vertices": [0, 0', r"part1.json: invalid JSON at line 1 column \d+"),
    ("[1, 2, 3]", r"part1.json: a part must be a JSON object"),
    (json.dumps(part(vertices=None)), r"part1.json: missing field 'vertices'"),
    (json.dumps(part(indices=None)), r"part1.json: missing field 'indices'"),
    (json.dumps(part(vertices=[0, 0, 0, 1])), r"field 'vertices' has length 4, not a multiple of 3"),
    (json.dumps(part(indices=[0, 1])), r"field 'indices' has length 2, not a multiple of 3"),
    (json.dumps(part(indices=[0, 1, 3])), r"field 'indices' holds index 3 but there are only 3 vertices"),
    (json.dumps(part(indices=[0, -1, 2])), r"field 'indices' holds a negative index -1"),
    (json.dumps(part(vertices=[0, 0, 0, 1, 0, 0, 0, 1e400, 0])), r"field 'vertices' holds NaN or inf \(vertex 2\)"),
    ('{"vertices": [0, 0, 0, 1, 0, 0, 0, NaN, 0], "indices": [0, 1, 2]}', r"field 'vertices' holds NaN or inf"),
    (json.dumps(part(vertices=[0, 0, 0, 1, "x", 0, 0, 1, 0])), r"field 'vertices' must hold only numbers; found 'x'"),
    (json.dumps(part(indices=[0, 1.5, 2])), r"field 'indices' must hold only integers; found 1.5"),
    (json.dumps(part(vertices="0 0 0")), r"field 'vertices' must be a flat list of numbers, got str"),
    (json.dumps(part(Kd=[1, 2])), r"field 'Kd' must be a list of 3 numbers"),
    (json.dumps(part(Ns="shiny")), r"field 'Ns' must be a number"),
])
def test_bad_part_is_one_clear_error_naming_file_and_field(tmp_path, data, message):
    z = write_zip(tmp_path / "bad.zip", {"part1.json": data})
    with pytest.raises(MeshError, match=message) as err:
        load_fresh(z)
    assert "bad.zip" in str(err.value)


def test_empty_and_triangleless_parts_are_skipped_with_a_named_warning(tmp_path):
    z = write_zip(tmp_path / "c.zip", {"part1.json": part(), "part2.json": "", "part3.json": part(indices=[])})
    with pytest.warns(MeshWarning) as record:
        model = load_fresh(z)
    text = " | ".join(str(w.message) for w in record)
    assert "c.zip:part2.json: empty part file, skipped" in text
    assert "c.zip:part3.json: part 'tri' has no triangles, skipped" in text
    assert len(model.parts) == 1
    assert model.diagnostics.skipped_parts == ("c.zip:part2.json", "c.zip:part3.json")


def test_gap_in_numbering_is_reported_not_fatal(tmp_path):
    z = write_zip(tmp_path / "g.zip", {"part1.json": part(), "part4.json": part()})
    with pytest.warns(MeshWarning, match=r"numbering has 2 gap\(s\): part2.json, part3.json missing"):
        model = load_fresh(z)
    assert model.diagnostics.numbering_gaps == (2, 3)


@pytest.mark.parametrize("name", ["../evil.json", "/abs/part1.json", "a/../../part1.json"])
def test_zip_slip_is_refused(tmp_path, name):
    z = write_zip(tmp_path / "slip.zip", {"part1.json": part(), name: part()})
    with pytest.raises(MeshError, match="points outside the archive \\(zip-slip\\)"):
        load_fresh(z)


def test_zip_bomb_is_refused(tmp_path, monkeypatch):
    monkeypatch.setenv("SHADEBENCH_MAX_FILE_BYTES", str(1 << 20))
    bomb = b'{"vertices": [' + b"0," * (1 << 20) + b"0]}"
    z = write_zip(tmp_path / "bomb.zip", {"part1.json": bomb})
    with pytest.raises(MeshError, match="would inflate to"):
        load_fresh(z)


def test_cut_short_archive_is_a_clear_error(tmp_path):
    z = write_zip(tmp_path / "cut.zip", {"part1.json": part()})
    data = z.read_bytes()
    z.write_bytes(data[: len(data) // 2])
    with pytest.raises(MeshError, match="not a valid zip archive"):
        load_fresh(z)


def test_archive_with_no_usable_part(tmp_path):
    z = write_zip(tmp_path / "none.zip", {"part1.json": "", "readme.txt": "hello"})
    with pytest.warns(MeshWarning, match="'readme.txt' is not a JSON part, skipped"), \
            pytest.raises(MeshError, match="no usable part"):
        load_fresh(z)


def test_unknown_file_type_and_missing_file(tmp_path):
    (tmp_path / "model.xyz").write_text("x")
    with pytest.raises(MeshError, match="unknown file type '.xyz'"):
        meshes.load(tmp_path / "model.xyz")
    with pytest.raises(MeshError, match="no such file or folder"):
        meshes.load(tmp_path / "nothing.zip")


@pytest.mark.parametrize("suffix", [".obj", ".ply", ".stl", ".glb", ".gltf", ".off"])
def test_trimesh_formats_load(tmp_path, suffix):
    import trimesh
    mesh = trimesh.creation.icosphere(subdivisions=2)
    mesh.visual = trimesh.visual.TextureVisuals(material=trimesh.visual.material.SimpleMaterial(
        diffuse=[200, 100, 50, 255], specular=[128, 128, 128, 255], glossiness=32.0))
    path = tmp_path / f"ball{suffix}"
    mesh.export(path)
    model = load_fresh(path)
    assert model.triangle_count == len(mesh.faces)
    assert np.isfinite(model.parts[0].normals).all()
    # The normals are the mesh's own: the icosphere's exact normals are its unit positions.
    p = model.parts[0]
    cos = (p.normals * p.positions).sum(1) / np.linalg.norm(p.positions, axis=1)
    assert cos.min() > 0.98
    if suffix == ".obj":  # OBJ+MTL carries the Phong terms
        m = p.material
        np.testing.assert_allclose(m.kd, (200 / 255, 100 / 255, 50 / 255), atol=1e-3)
        np.testing.assert_allclose(m.ks, (128 / 255,) * 3, atol=1e-3)
        assert m.ns == pytest.approx(32.0)


def test_builtins():
    car = meshes.load("builtin:car")
    assert len(car.parts) >= 5 and 50_000 <= car.triangle_count <= 200_000
    by_name = {p.name: p.material for p in car.parts}
    assert by_name["glass"].opacity < 1
    assert by_name["headlight_left"].ns >= 500 and by_name["tyre_front_left"].ks[0] < 0.1
    assert len(car.materials) >= 4
    assert meshes.load("builtin:sphere").parts[0].triangle_count > 0
    with pytest.raises(MeshError, match="unknown builtin model 'cube'"):
        meshes.load("builtin:cube")


def test_model_types_check_shapes_and_are_read_only():
    m = meshes.Material("m")
    with pytest.raises(MeshError, match=r"field 'positions': expected shape \(n, 3\), got \(4,\)"):
        meshes.Part("p", np.zeros(4), np.zeros((0, 3), int), np.zeros((0, 3)), m)
    p = meshes.Part("p", np.zeros((3, 3)), [[0, 1, 2]], np.tile([0, 0, 1.0], (3, 1)), m)
    with pytest.raises(ValueError):
        p.positions[0, 0] = 1.0
    with pytest.raises(MeshError, match="field 'opacity' must be in"):
        meshes.Material("m", opacity=2.0)


def test_cache_returns_the_same_model_and_replays_warnings(tmp_path):
    z = write_zip(tmp_path / "w.zip", {"part1.json": part(), "part3.json": part()})
    with pytest.warns(MeshWarning, match="gap"):
        first = meshes.load(z)
    with pytest.warns(MeshWarning, match="gap"):
        second = meshes.load(z)
    assert first.content_hash == second.content_hash


@pytest.mark.slow
def test_nissan_gtr_counts_and_materials(nissan):
    assert len(nissan.parts) == 178
    assert nissan.vertex_count == 430_290
    assert nissan.triangle_count == 639_446
    # From NOTICE.md: Ka is all zeros, Ns 96.08 everywhere, glass parts have opacity below 1.
    assert all(p.material.ka == (0, 0, 0) for p in nissan.parts)
    assert {round(p.material.ns, 2) for p in nissan.parts} == {96.08}
    assert sum(p.material.opacity < 1 for p in nissan.parts) == 9
    assert nissan.parts[0].name.startswith("Mesh.011_SKYLINE_GTR")  # part1.json's alias
    assert np.isfinite(nissan.parts[0].normals).all()
