"""Hostile mesh input (issue 12): no crash, no silent lie, nothing lost. Small hand-made inputs, each with the
expected one-line error, warning or value."""
import json
import re
import warnings
import zipfile

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import meshes
from meshes import MeshError, MeshWarning, framing
from meshes.lod import hausdorff, lod_ladder
from meshes.normals import normals_and_valid

BALL = meshes.load("builtin:sphere:24").parts[0]  # 2256 triangles: decimated even at 2% (8 or more left)


def ball_json(name="ball", offset=0.0, scale=1.0, **extra):
    positions = BALL.positions.astype(np.float64) * scale + offset
    return {"alias": name, "vertices": positions.ravel().tolist(), "indices": BALL.triangles.ravel().tolist(),
            "Ks": [0.5, 0.5, 0.5], "Ns": 30, **extra}


def degenerate_json(n=200):
    """Every triangle [a, a, b]: a repeated index, no area (inside the ball's box, so the diagonal is the ball's)."""
    vertices = [v for i in range(n) for v in (i / n - 0.5, 0, 0, (i + 1) / n - 0.5, 0, 0)]
    return {"alias": "degen", "vertices": vertices, "indices": [j for i in range(n) for j in (2 * i, 2 * i, 2 * i + 1)]}


def coincident_json(n=200):
    return {"alias": "coinc", "vertices": [0.5, 0.5, 0.5] * (3 * n), "indices": list(range(3 * n))}


def write_folder(folder, parts):
    folder.mkdir()
    for i, p in enumerate(parts, 1):
        (folder / f"part{i}.json").write_text(json.dumps(p))
    return folder


# 1. Hausdorff on parts without area ------------------------------------------------------------------------
COINCIDENT = coincident_json()


@pytest.mark.parametrize("bad", [degenerate_json(), COINCIDENT], ids=["degenerate", "coincident"])
def test_lod_of_a_part_without_area_does_not_crash_and_says_what_it_left_out(tmp_path, bad):
    # Before: pymeshlab's get_hausdorff_distance segfaulted (exit 139) sampling a mesh of no area.
    # The coincident part alone is a model of no extent, refused where it is loaded (issue 29 item 9, below);
    # with a second such part elsewhere the model has an extent and still no area.
    elsewhere = {**bad, "alias": "elsewhere", "vertices": [-0.5] * len(bad["vertices"])}
    parts = [bad] if bad is not COINCIDENT else [bad, elsewhere]
    alone = meshes.load(write_folder(tmp_path / "alone", parts), use_cache=False)
    levels = lod_ladder(alone, (0.25, 4), use_cache=False)  # no original: 25% would be kept once as it (issue 36)
    assert [(lv.hausdorff_max, lv.hausdorff_mean) for lv in levels] == [(0.0, 0.0)] * 2
    named = ", ".join(repr(p["alias"]) for p in parts)
    assert f"hausdorff leaves out {len(parts)} part(s) with no area (every triangle degenerate): {named}" in \
        levels[0].note
    mixed = meshes.load(write_folder(tmp_path / "mixed", [ball_json(), bad]), use_cache=False)
    level, = lod_ladder(mixed, (0.25,), use_cache=False)
    # The ball alone measures the same: the area-less part is left out, not the measurement.
    ball = meshes.Model("b", mixed.parts[:1])
    assert level.hausdorff_max == pytest.approx(hausdorff(ball, meshes.Model("b", level.model.parts[:1]))[0],
                                                rel=0.05)
    assert 0 < level.hausdorff_max < 0.2


# 2. The cache ------------------------------------------------------------------------------------------------
def test_a_cut_short_cache_entry_is_a_miss_that_is_named_and_rewritten(tmp_path, monkeypatch):
    monkeypatch.setenv("SHADEBENCH_CACHE", str(tmp_path / "cache"))
    model_file = tmp_path / "ball.json"
    model_file.write_text(json.dumps(ball_json()))
    first = meshes.load(model_file)
    lod_ladder(first, (0.5,))
    entries = sorted((tmp_path / "cache").rglob("*.npz"))
    assert [e.parent.name for e in entries] == ["lod", "models"]
    for entry in entries:
        entry.write_bytes(entry.read_bytes()[:100])
    with pytest.warns(MeshWarning) as record:
        again = meshes.load(model_file)
        level, = lod_ladder(again, (0.5,))
    text = " | ".join(str(w.message) for w in record)
    for entry in entries:
        assert f"cache entry {entry} is broken" in text
    assert again.content_hash == first.content_hash and level.achieved_triangles > 0
    with warnings.catch_warnings():
        warnings.simplefilter("error", MeshWarning)  # rewritten: read back without a word
        assert meshes.load(model_file).content_hash == first.content_hash
        lod_ladder(again, (0.5,))


def test_an_unwritable_cache_only_warns(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("SHADEBENCH_CACHE", str(blocker / "cache"))
    model_file = tmp_path / "ball.json"
    model_file.write_text(json.dumps(ball_json()))
    with pytest.warns(MeshWarning) as record:
        model = meshes.load(model_file)
        level, = lod_ladder(model, (0.5,))
    text = " | ".join(str(w.message) for w in record)
    assert text.count("cannot write the cache entry") == 2 and "/lod/" in text and "/models/" in text
    assert level.achieved_triangles > 0


# 3. One-line errors ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("source, message", [
    ("builtin:sphere:1", "builtin:sphere:1: detail must be >= 2"),
    # 16,000,000: limits.MAX_TRIANGLES's default; 2000: 4 * 2000**2 = 16M triangles, the largest sphere detail under it
    ("builtin:sphere:99999999", "over the 16,000,000 allowed (SHADEBENCH_MAX_TRIANGLES); give a detail of "
                                "at most 2000, or raise SHADEBENCH_MAX_TRIANGLES"),
    ("builtin:car:0", "builtin:car:0: detail must be >= 1"),
    ("builtin:torus:1", "builtin:torus:1: detail must be >= 3"),
])
def test_builtin_detail_out_of_range_is_refused_up_front(source, message):
    with pytest.raises(MeshError) as err:
        meshes.load(source)
    assert message in str(err.value)


def test_a_binary_file_named_obj_is_one_clear_error(tmp_path):
    f = tmp_path / "blob.obj"
    f.write_bytes(bytes(range(256)) * 4)
    with pytest.raises(MeshError, match=r"blob.obj: binary data \(a NUL byte at offset 0\), not a text OBJ"):
        meshes.load(f, use_cache=False)


def test_latin1_obj_loads(tmp_path):
    f = tmp_path / "tri.obj"
    f.write_bytes("# caf\xe9\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n".encode("latin-1"))
    assert meshes.load(f, use_cache=False).triangle_count == 1


OBJ = "mtllib c.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nv 2 0 0\nv 2 1 0\n" \
      "usemtl plastic\nf 1 2 3\nf 2 4 3\nusemtl red\nf 2 5 6\nf 2 6 4\n"
# Values as written in a real controller model's MTL (issue 12): trimesh's loader gave Kd 0.0901961 (8 bits),
# opacity 1.0 for d 0.5 and Ns 1.0 for Ns 0.
MTL = ("newmtl plastic\nKa 0 0 0\nKd 0.0911392 0.0911392 0.0911392\nKs 0.04 0.04 0.04\nNs 0\nd 0.5\n"
       "newmtl red\nKd 1 0 0 # a comment\nKs 0.5\nNs 20\nTr 0.25\nmap_Kd red.png\n")


def test_mtl_values_are_read_exactly_as_written(tmp_path):
    (tmp_path / "c.obj").write_text(OBJ)
    (tmp_path / "c.mtl").write_text(MTL)
    model = meshes.load(tmp_path / "c.obj", use_cache=False)
    by_name = {p.material.name: p.material for p in model.parts}
    plastic, red = by_name["plastic"], by_name["red"]
    assert plastic.kd == (0.0911392,) * 3 and plastic.ks == (0.04,) * 3
    assert plastic.ns == 0.0 and plastic.opacity == 0.5
    assert red.kd == (1.0, 0.0, 0.0) and red.ks == (0.5,) * 3 and red.ns == 20.0 and red.opacity == 0.75


@pytest.mark.parametrize("mtl, message", [
    ("newmtl a\nKd 0.5 x 0.5\n", "c.mtl line 2: Kd must be 1 or 3 number(s), got '0.5 x 0.5'"),
    ("Kd 0.5 0.5 0.5\n", "c.mtl line 1: Kd before any newmtl"),
    ("newmtl a\nd 2\n", "c.mtl: newmtl a: material 'a': field 'opacity' must be in [0.0, 1.0], got 2.0"),
])
def test_an_mtl_error_names_the_mtl_file(tmp_path, mtl, message):
    (tmp_path / "c.obj").write_text(OBJ)
    (tmp_path / "c.mtl").write_text(mtl)
    with pytest.raises(MeshError) as err:
        meshes.load(tmp_path / "c.obj", use_cache=False)
    assert message in str(err.value) and str(tmp_path / "c.mtl") in str(err.value)


# 5. Far from the origin, and tiny ----------------------------------------------------------------------------
def test_far_from_the_origin_keeps_every_distinct_position(tmp_path):
    # Issue 12: stored as float32 before re-centring, only 33 of 165 distinct x values survived at 1e6.
    near, far = tmp_path / "near.json", tmp_path / "far.json"
    near.write_text(json.dumps(ball_json()))
    far.write_text(json.dumps(ball_json(offset=1e6)))
    a, b = meshes.load(near, use_cache=False), meshes.load(far, use_cache=False)
    distinct = len(np.unique(a.parts[0].positions[:, 0].round(6)))  # to 1e-6: float64 at 1e6 keeps 1e-10
    assert distinct > 100 and len(np.unique(b.parts[0].positions[:, 0].round(6))) == distinct
    np.testing.assert_allclose(b.origin, a.origin + 1e6, rtol=0, atol=1e-9)
    np.testing.assert_allclose(b.parts[0].positions, a.parts[0].positions, atol=1e-6)
    np.testing.assert_allclose(b.to_source(b.parts[0].positions), BALL.positions + 1e6, atol=1e-6)


def test_scale_is_normalized_by_a_power_of_two_and_kept(tmp_path):
    f = tmp_path / "tiny.json"
    f.write_text(json.dumps(ball_json(scale=1e-9)))
    model = meshes.load(f, use_cache=False)
    # The ball's half diagonal is sqrt(3) * 1e-9; the scale brings it into (0.5, 1].
    assert model.scale == 2.0 ** np.ceil(np.log2(np.sqrt(3) * 1e-9))
    assert 0.5 < model.diagonal / 2 <= 1.0
    np.testing.assert_allclose(model.to_local(model.to_source(BALL.positions)), BALL.positions, atol=1e-12)


# Issue 29 item 9: a model of no extent is refused where it is loaded; flat ones and lines are kept
POINT = {"alias": "point", "vertices": [0.5, 0.5, 0.5] * 9, "indices": list(range(9))}


@pytest.mark.parametrize("command", [["render", "--mode", "vertex", "--size", "64x48"], ["lod"]])
def test_a_model_at_one_point_is_refused_at_the_command_line_naming_its_file(tmp_path, capsys, command):
    # Before: `render` drew it with numpy's "invalid value encountered in divide" (framing by a diagonal of 0)
    # and exited 0; `lod` printed a ladder of it.
    from bench.cli import main
    path = tmp_path / "point.json"
    path.write_text(json.dumps(POINT))
    out = ["--out", str(tmp_path / "p.png")] if command[0] == "render" else []
    assert main([command[0], "--model", str(path), *command[1:], *out]) == 2
    err = capsys.readouterr().err.splitlines()
    assert err == [f"shadebench: error: {path}: vertex positions: every vertex (9) of its 1 part(s) is at one point, "
                   "(0.5, 0.5, 0.5), so the model has no extent to frame or light (a bounding-box diagonal of 0); "
                   "give a model whose vertices are not all at one point"]
    assert not (tmp_path / "p.png").exists()


def test_parts_that_all_collapse_to_one_point_are_refused_as_a_model(tmp_path):
    # Two parts (a folder), each degenerate to the same point; an OBJ of one point; the file or folder is named.
    folder = write_folder(tmp_path / "points", [POINT, {**POINT, "alias": "again"}])
    with pytest.raises(MeshError, match=rf"^{folder}: vertex positions: every vertex \(18\) of its 2 part\(s\) is "
                                        r"at one point, \(0.5, 0.5, 0.5\)"):
        meshes.load(folder, use_cache=False)
    obj = tmp_path / "point.obj"
    obj.write_text("v 1e6 2 3\nv 1e6 2 3\nv 1e6 2 3\nf 1 2 3\n")
    with pytest.raises(MeshError, match=rf"^{obj}: vertex positions: every vertex \(1\) of its 1 part\(s\) is at one "
                                        r"point, \(1e\+06, 2, 3\)"):
        meshes.load(obj, use_cache=False)


@pytest.mark.parametrize("vertices, indices", [
    ([0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0], [0, 1, 2, 0, 2, 3]),  # a flat square: a plane is a model
    ([0, 0, 0, 1, 0, 0, 2, 0, 0], [0, 1, 2]),  # a line: an extent, no area (draws nothing)
], ids=["plane", "line"])
def test_a_flat_model_or_a_line_is_kept_and_draws_without_warnings(tmp_path, capsys, vertices, indices):
    from bench.cli import main
    path = tmp_path / "flat.json"
    path.write_text(json.dumps({"alias": "flat", "vertices": vertices, "indices": indices}))
    assert main(["render", "--model", str(path), "--mode", "fragment", "--size", "64x48",
                 "--out", str(tmp_path / "f.png")]) == 0
    assert capsys.readouterr().err == "" and (tmp_path / "f.png").exists()


# 6. Per-corner normals and grouped warnings ------------------------------------------------------------------
ROOF = {"alias": "roof", "vertices": [0, 0, 0, 1, 0, 0, 1, 1, 1, 0, 1, 1, 2, 0, 0, 2, 1, 1],
        "indices": [0, 1, 2, 0, 2, 3, 1, 4, 5, 1, 5, 2]}


def test_per_corner_normals_are_used_and_split_where_corners_disagree(tmp_path):
    left = [0, -0.7071067811865476, 0.7071067811865476]
    right = [0.7071067811865476, 0, 0.7071067811865476]
    corners = [left] * 6 + [right] * 6  # two flat faces meeting at the edge of vertices 1 and 2
    f = tmp_path / "roof.json"
    f.write_text(json.dumps({**ROOF, "normals": [c for n in corners for c in n]}))
    with warnings.catch_warnings():
        warnings.simplefilter("error", MeshWarning)
        part = meshes.load(f, use_cache=False).parts[0]
    assert part.vertex_count == 8  # six vertices, the two on the crease split in two
    assert part.triangle_count == 4
    corner_normals = part.normals[part.triangles.ravel()]
    np.testing.assert_allclose(corner_normals, np.array(corners, dtype=np.float32), atol=1e-7)


def test_per_corner_normals_not_unit_say_why_they_are_not_used(tmp_path):
    f = tmp_path / "roof.json"
    f.write_text(json.dumps({**ROOF, "normals": [0, 0, 2] * 12}))
    with pytest.warns(MeshWarning, match=r"one normal per corner \(index\) but not all of unit length; computed"):
        assert meshes.load(f, use_cache=False).parts[0].vertex_count == 6


def test_many_parts_with_one_problem_give_one_line(tmp_path):
    parts = {f"part{i}.json": {**ROOF, "alias": f"p{i}", "normals": [1, 0, 0]} for i in range(1, 13)}
    with zipfile.ZipFile(tmp_path / "many.zip", "w") as z:
        for name, data in parts.items():
            z.writestr(name, json.dumps(data))
    with pytest.warns(MeshWarning) as record:
        meshes.load(tmp_path / "many.zip", use_cache=False)
    lines = [str(w.message) for w in record if "normals" in str(w.message)]
    assert lines == [f"{tmp_path / 'many.zip'}: 12 parts or entries: field 'normals' is not one unit normal per "
                     "vertex; computed them instead: 'p1', 'p2', 'p3', 'p4', 'p5' and 7 more"]


# 7. Framing the body -----------------------------------------------------------------------------------------
def test_framing_leaves_a_far_small_part_out_and_names_it():
    car = meshes.load("builtin:car")
    alone = framing(car)
    np.testing.assert_allclose(alone.center, car.bounds.mean(axis=0))
    assert alone.radius == pytest.approx(car.diagonal / 2) and alone.outside_parts == ()
    stray = BALL.positions * 0.1 + car.bounds.mean(axis=0) + [10 * car.diagonal, 0, 0]
    logo = meshes.Part("logo", stray, BALL.triangles, BALL.normals, BALL.material)
    with_logo = meshes.Model("car+logo", car.parts + (logo,))
    with pytest.warns(MeshWarning, match=r"1 part\(s\) far from the bulk of the surface left outside the view: "
                                         r"'logo'"):
        framed = framing(with_logo)
    # Within 10% of the car alone (issue 12), in the car's radius; the whole box is 5.5 times larger.
    assert np.linalg.norm(framed.center - alone.center) < 0.1 * alone.radius
    assert framed.radius == pytest.approx(alone.radius, rel=0.1)
    assert framed.outside_parts == ("logo",)
    everything = framing(with_logo, frame="all")
    assert everything.radius == pytest.approx(with_logo.diagonal / 2) and everything.radius > 5 * alone.radius
    with pytest.raises(MeshError, match="frame 'some': choose 'body'"):
        framing(car, frame="some")


@pytest.mark.slow
def test_framing_keeps_every_part_of_nissan_gtr(nissan):
    framed = framing(nissan, warn=False)
    assert framed.outside_parts == () and framed.radius == pytest.approx(nissan.diagonal / 2)


# 8. Property-based: random small meshes never crash and never give NaN ---------------------------------------
coordinate = st.sampled_from([0.0, 1.0, -1.0, 0.5, 1e-9, 1e6, 3.0])
small_mesh = st.integers(1, 6).flatmap(lambda n: st.tuples(
    st.lists(st.tuples(coordinate, coordinate, coordinate), min_size=n, max_size=n),
    st.lists(st.tuples(*[st.integers(0, n - 1)] * 3), min_size=1, max_size=8)))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(small_mesh, st.floats(-1e7, 1e7), st.sampled_from([1e-9, 1.0, 1e6]))
def test_normals_of_random_meshes_are_unit_and_finite(mesh, offset, scale):
    vertices, triangles = mesh
    p = np.asarray(vertices, dtype=np.float64) * scale + offset
    normals, valid, degenerate = normals_and_valid(p, triangles)
    assert np.isfinite(normals).all()
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-5)
    assert 0 <= degenerate <= len(triangles) and valid.shape == (len(p),)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                  HealthCheck.function_scoped_fixture])
@given(small_mesh, st.floats(-1e7, 1e7), st.booleans())
def test_random_json_parts_load_without_nan(tmp_path, mesh, offset, with_normals):
    vertices, triangles = mesh
    obj = {"alias": "r", "vertices": [c + offset for v in vertices for c in v],
           "indices": [i for t in triangles for i in t]}
    if with_normals:
        obj["normals"] = [0.0, 0.0, 1.0] * len(triangles) * 3  # one per corner
    f = tmp_path / "r.json"
    f.write_text(json.dumps(obj))
    corners = {tuple(obj["vertices"][3 * i:3 * i + 3]) for i in obj["indices"]}
    if len(corners) == 1:  # every corner at one point: no extent, unless an unused vertex lies elsewhere (issue 29)
        try:
            meshes.load(f, use_cache=False)
        except MeshError as e:
            assert re.search(r"is at one point, .*\(a bounding-box diagonal of 0\)", str(e)), e
            return
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MeshWarning)
        model = meshes.load(f, use_cache=False)
    part = model.parts[0]
    assert np.isfinite(part.positions).all() and np.isfinite(part.normals).all()
    assert np.isfinite(model.origin).all() and model.scale > 0
    np.testing.assert_allclose(np.linalg.norm(part.normals, axis=1), 1.0, atol=1e-5)
    f = framing(model, warn=False)
    assert np.isfinite(f.center).all() and np.isfinite(f.radius)
