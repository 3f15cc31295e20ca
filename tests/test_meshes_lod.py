"""The LOD ladder: welding, targets, fallback, normals after decimation and subdivision, geometric error, cache."""
import dataclasses

import numpy as np
import pytest

import meshes
from meshes import MeshError, MeshWarning, lod
from meshes import tolerances as tol
from meshes.lod import Recipe, compact, hausdorff, lod_ladder, midpoint_subdivide, weld
from meshes.procedural import sphere, torus


@pytest.fixture(scope="module")
def ball():
    return sphere(48)


@pytest.mark.parametrize("method", lod.DECIMATORS)
def test_ladder_orders_levels_and_reaches_targets(ball, method):
    # Each method on its own (no fallback) reaches targets on a closed sphere within the ladder's tolerance.
    levels = lod_ladder(ball, (4, 0.1, 1, 0.3), recipe=Recipe(method, fallback=False), use_cache=False)
    assert [lv.label for lv in levels] == ["10%", "30%", "original", "x4"]
    assert [lv.fraction for lv in levels] == [0.1, 0.3, 1.0, 4.0]
    for lv in levels:
        assert lv.off_target <= 0.05, (lv.label, lv.requested_triangles, lv.achieved_triangles)
        assert lv.fallback_parts == 0 and lv.fallback_method == "" and lv.note == ""
        assert [p.name for p in lv.model.parts] == [p.name for p in ball.parts]
        assert lv.model.parts[0].material == ball.parts[0].material
        assert np.isfinite(lv.model.parts[0].normals).all()
        # No vertex is left unused (meshoptimizer writes indices only; the ladder compacts).
        p = lv.model.parts[0]
        assert len(np.unique(p.triangles)) == p.vertex_count
    assert levels[0].method == method and levels[3].method == "midpoint"
    # Decimation moves the surface a little; the coarsest level moves it most.
    assert 0 < levels[1].hausdorff_max < levels[0].hausdorff_max < 0.05


def test_default_method_is_a_decimator_with_a_fallback():
    assert lod.DEFAULT_METHOD in lod.DECIMATORS
    assert lod.FALLBACK[lod.DEFAULT_METHOD] in lod.DECIMATORS
    assert lod.FALLBACK[lod.DEFAULT_METHOD] != lod.DEFAULT_METHOD


def _split_cube():
    """A unit cube with each face's 4 corners its own vertices (24, as for per-face normals), 12 triangles."""
    corners = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], np.float32)
    faces = [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]]
    positions = np.concatenate([corners[f] for f in faces])
    quads = np.arange(24).reshape(6, 4)
    triangles = np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])
    return positions, triangles


def test_weld_merges_a_split_cube_to_its_8_corners():
    positions, triangles = _split_cube()
    p, t = weld(positions, triangles)
    assert len(p) == 8 and len(t) == 12
    np.testing.assert_array_equal(p[t], positions[triangles])  # every corner still at its place
    assert len(np.unique(np.sort(t, axis=1), axis=0)) == 12


def test_weld_treats_signed_zeros_as_one_position_and_drops_collapsed_triangles():
    positions = np.array([[0, 0, 0], [-0.0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 0, 0]], np.float32)
    p, t = weld(positions, [[0, 2, 3], [1, 3, 2], [0, 2, 4]])  # the last has two corners at (1, 0, 0)
    assert len(p) == 3
    assert len(t) == 2 and set(t.ravel()) == {0, 1, 2}


def test_weld_names_the_bad_shape():
    with pytest.raises(MeshError, match=r"got \(4,\) and \(1, 3\)"):
        weld(np.zeros(4), [[0, 1, 2]])


def test_compact_drops_unused_vertices_exactly():
    positions = np.arange(15, dtype=np.float32).reshape(5, 3)
    p, t = compact(positions, [[4, 2, 0]])
    np.testing.assert_array_equal(p, positions[[0, 2, 4]])
    np.testing.assert_array_equal(t, [[2, 1, 0]])


def _soup(model):
    """The model with every triangle given its own three vertices, as split JSON parts are at their seams."""
    part = model.parts[0]
    p = part.positions[part.triangles.reshape(-1)]
    t = np.arange(len(p)).reshape(-1, 3)
    soup = meshes.Part(part.name, p, t, part.normals[part.triangles.reshape(-1)], part.material)
    return meshes.Model(model.name, (soup,))


@pytest.mark.parametrize("method", lod.DECIMATORS)
def test_every_method_is_handed_the_welded_part(ball, method, monkeypatch):
    # The sphere split into a triangle soup welds back to exactly the sphere's vertices and triangles.
    seen = []

    def record(p, t, target):
        seen.append((len(p), len(t), target))
        return p, t
    monkeypatch.setitem(lod._DECIMATE, method, record)
    level, = lod_ladder(_soup(ball), (0.2,), recipe=Recipe(method, fallback=False), use_cache=False)
    assert seen == [(ball.vertex_count, ball.triangle_count, round(0.2 * ball.triangle_count))]
    assert level.vertices == ball.vertex_count
    p = level.model.parts[0]
    np.testing.assert_allclose(p.normals, meshes.vertex_normals(p.positions, p.triangles), atol=1e-6)


@pytest.mark.parametrize("method", ["meshoptimizer", "fast-simplification"])
def test_split_vertices_are_welded_before_decimating(ball, method):
    # Unwelded, a triangle soup has only border edges: meshoptimizer does not collapse it, fast-simplification
    # keeps its split vertices; welded it is the sphere.
    soup = _soup(ball)
    assert soup.parts[0].vertex_count == 3 * ball.triangle_count
    level, = lod_ladder(soup, (0.2,), recipe=Recipe(method, fallback=False), use_cache=False)
    assert level.off_target <= 0.05, (level.requested_triangles, level.achieved_triangles)
    assert level.vertices < ball.vertex_count


def _stall(positions, triangles, target):
    return positions, triangles  # a decimator that does nothing: every part stalls


def test_a_stalled_part_falls_back_and_is_recorded(ball, monkeypatch):
    monkeypatch.setitem(lod._DECIMATE, "meshoptimizer", _stall)
    level, = lod_ladder(ball, (0.2,), recipe=Recipe("meshoptimizer"), use_cache=False)
    assert (level.fallback_parts, level.fallback_method) == (1, "pymeshlab")
    assert level.off_target <= 0.05 and level.label == "20%"
    assert "1 part(s) stalled with meshoptimizer and fell back to pymeshlab" in level.note
    assert level.info()["fallback_parts"] == 1 and level.info()["fallback_method"] == "pymeshlab"


def test_without_fallback_a_stalled_level_is_labelled_by_what_it_reached(ball, monkeypatch):
    monkeypatch.setitem(lod._DECIMATE, "meshoptimizer", _stall)
    level, = lod_ladder(ball, (0.2,), recipe=Recipe("meshoptimizer", fallback=False), use_cache=False)
    assert level.fallback_parts == 0 and level.fallback_method == ""
    assert level.achieved_triangles == ball.triangle_count  # the sphere is welded already: nothing dropped
    assert level.label == "100%" and level.fraction == 0.2
    assert "asked for 20%" in level.note and f"meshoptimizer stopped at {ball.triangle_count}" in level.note


def test_a_fallback_that_gets_no_closer_is_not_used(ball, monkeypatch):
    monkeypatch.setitem(lod._DECIMATE, "meshoptimizer", _stall)
    monkeypatch.setitem(lod._DECIMATE, "pymeshlab", _stall)
    level, = lod_ladder(ball, (0.2,), recipe=Recipe("meshoptimizer"), use_cache=False)
    assert level.fallback_parts == 0
    assert "the fallback to pymeshlab got no closer" in level.note


def test_a_floor_of_parts_kept_whole_is_named():
    # 224 triangles at 2% is 4.5, under the 8-triangle minimum: the part is kept and the note says it is the floor.
    small = sphere(8)
    level, = lod_ladder(small, (0.02,), use_cache=False)
    assert level.kept_parts == 1 and level.achieved_triangles == 224 and level.label == "100%"
    assert "the floor is 224 triangles" in level.note and "1 part(s) kept whole (224 triangles)" in level.note


def test_parts_too_small_for_2_percent_stay_whole_at_every_level(ball):
    # 224 triangles: 4.5 at 2%, so kept whole at 40% too (89.6 would otherwise be its target there).
    model = meshes.Model("m", ball.parts + (dataclasses.replace(sphere(8).parts[0], name="small"),))
    levels = lod_ladder(model, (0.02, 0.4), use_cache=False)
    assert [lv.kept_parts for lv in levels] == [1, 1]
    assert [lv.model.parts[1].triangle_count for lv in levels] == [224, 224]
    assert levels[1].off_target <= 0.05  # the big part takes the budget


def _level(ball, fraction, h_max, kept=0, note=""):
    return lod.Level(lod.level_label(fraction), fraction, ball, "meshoptimizer", 1, 1, 0.0, h_max, h_max / 10, kept,
                     note)


def test_a_finer_level_further_from_the_original_says_so(ball):
    levels = [_level(ball, 0.02, 0.03, kept=5), _level(ball, 0.05, 0.02), _level(ball, 0.15, 0.025, note="x"),
              _level(ball, 0.4, 0.01), _level(ball, 1.0, 0.0), _level(ball, 4.0, 0.04)]
    checked = lod._check_monotone(levels)
    assert [lv.note for lv in checked[:2]] == ["", ""]
    assert checked[2].note == "x; hausdorff_max 2.50e-02 is larger than the coarser 5% level's 2.00e-02"
    assert checked[3].note == "" and checked[4].note == ""
    assert checked[5].note == ""  # subdivided levels are not decimated levels
    finer = lod._check_monotone([_level(ball, 0.02, 0.01, kept=3), _level(ball, 0.05, 0.02, kept=1)])[1]
    assert finer.note == ("hausdorff_max 2.00e-02 is larger than the coarser 2% level's 1.00e-02 "
                          "(that level keeps 2 more small part(s) whole, which this one decimates)")


def _reached(fraction, achieved, mesh, label=None):
    """A level of a model of 10,000 triangles asked for `fraction` that reached `achieved` triangles, as `mesh`."""
    return lod.Level(label or lod.level_label(fraction), fraction, mesh, "meshoptimizer", round(fraction * 10_000),
                     achieved, 0.0, 0.0, 0.0)


def test_levels_that_share_a_label_are_told_apart_or_kept_once():
    # Issue 29 item 9: no two levels of a ladder share a label (a label is a case key).
    original = type("Original", (), {"name": "m", "triangle_count": 10_000})()
    a, b, c = sphere(4), sphere(5), sphere(6)  # three different meshes
    # Both labelled by what they reached (2 digits, "3.1%"): told apart by one digit more.
    levels = lod._distinct(original, [_reached(0.02, 310, a, "3.1%"), _reached(0.025, 314, b, "3.1%")])
    assert [lv.label for lv in levels] == ["3.1%", "3.14%"]
    # One labelled by its request keeps it; the other, labelled by what it reached, takes more digits.
    levels = lod._distinct(original, [_reached(0.02, 312, a, "3.1%"), _reached(0.031, 310, b)])
    assert [lv.label for lv in levels] == ["3.12%", "3.1%"]
    # One label and one count: the same level, kept once (the first), with a warning naming both requests.
    with pytest.warns(MeshWarning, match=r"^levels 2% and 3.1% of model 'm' both hold the same 310 triangles: kept "
                                         r"once, as 3.1%$"):
        levels = lod._distinct(original, [_reached(0.02, 310, a, "3.1%"), _reached(0.031, 310, b),
                                          _reached(0.5, 5000, c)])
    assert [(lv.label, lv.fraction) for lv in levels] == [("3.1%", 0.02), ("50%", 0.5)]
    assert levels[0].note == "also asked for as 3.1%, which came out the same"


def test_levels_below_the_floor_are_kept_once_as_the_original():
    # 224 triangles: under 8 at 2%, so 2%, 5% and 25% keep the part whole: each is the original's mesh, kept once
    # with the original, as the original (issue 36: a "100%" beside "original" was drawn twice and compared).
    small = sphere(8)
    with pytest.warns(MeshWarning, match=r"^levels 2%, 5%, 25% and original of model 'builtin:sphere' all hold all "
                                         r"224 triangles: kept once, as original$"):
        levels = lod_ladder(small, (0.02, 0.05, 0.25, 1), use_cache=False)
    assert [(lv.label, lv.fraction) for lv in levels] == [("original", 1.0)]
    assert levels[0].note == "also asked for as 2%, 5% and 25%, which came out the same"
    assert levels[0].model.content_hash == small.content_hash
    # Without the original among them, the first is kept, labelled by what it reached.
    with pytest.warns(MeshWarning, match=r"kept once, as 100%$"):
        assert [lv.label for lv in lod_ladder(small, (0.02, 0.05), use_cache=False)] == ["100%"]


def test_level_info_has_the_results_keys(ball):
    info = _level(ball, 0.05, 0.02).info()
    assert list(info) == ["lod", "fraction", "method", "requested_triangles", "triangles", "vertices", "seconds",
                          "hausdorff_max", "hausdorff_mean", "kept_parts", "fallback_parts", "fallback_method",
                          "note"]
    assert (info["lod"], info["vertices"], info["hausdorff_mean"]) == ("5%", ball.vertex_count, 0.002)


def test_decimated_normals_are_recomputed_from_the_new_geometry(ball):
    level = lod_ladder(ball, (0.2,), use_cache=False)[0]
    p = level.model.parts[0]
    np.testing.assert_allclose(p.normals, meshes.vertex_normals(p.positions, p.triangles), atol=1e-6)


def test_midpoint_subdivision_keeps_geometry_and_interpolates_normals():
    p = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float)
    n = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    positions, triangles, normals = midpoint_subdivide(p, [[0, 1, 2]], n)
    assert len(triangles) == 4 and len(positions) == 6
    # The midpoint of edge (0, 1) is at (0.5, 0, 0) with normal normalize(n0 + n1) = (1, 1, 0)/sqrt 2.
    i = int(np.flatnonzero((np.abs(positions - [0.5, 0, 0]) < 1e-7).all(1))[0])
    np.testing.assert_allclose(normals[i], np.array([1, 1, 0]) / np.sqrt(2), atol=1e-7)
    # Every new triangle lies in the original plane z = 0, and the area is unchanged (0.5).
    assert np.all(positions[:, 2] == 0)
    a = positions[triangles]
    area = 0.5 * np.linalg.norm(np.cross(a[:, 1] - a[:, 0], a[:, 2] - a[:, 0]), axis=1).sum()
    assert area == pytest.approx(0.5)


def test_midpoint_of_opposite_normals_is_finite():
    p = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float)
    n = np.array([[0, 0, 1], [0, 0, -1], [0, 0, 1]], float)
    _, _, normals = midpoint_subdivide(p, [[0, 1, 2]], n)
    assert np.isfinite(normals).all()
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1, atol=1e-6)


def test_midpoint_level_has_zero_error_and_loop_moves_the_surface():
    model = torus(nu=32, nv=16)
    mid, = lod_ladder(model, (4,), use_cache=False)
    loop, = lod_ladder(model, (4,), recipe=Recipe(subdivision="loop"), use_cache=False)
    assert mid.hausdorff_max < 1e-6
    assert loop.hausdorff_max > 1e-3  # Loop smooths toward the limit surface
    lp = loop.model.parts[0]
    np.testing.assert_allclose(lp.normals, meshes.vertex_normals(lp.positions, lp.triangles), atol=1e-6)


def test_hausdorff_of_a_scaled_sphere_is_the_radius_difference():
    # Exact: a sphere of radius 1 against one of radius 1.1 is 0.1 apart everywhere (up to tessellation);
    # the diagonal of the unit sphere's bounding box is 2*sqrt(3). 32 segments (3,968 triangles): the faceted
    # spheres' mean distance is as close to 0.1 as 64 segments' for the 2% asked, in under half the time.
    a = sphere(32)
    p = a.parts[0]
    b = meshes.Model("b", (meshes.Part("s", p.positions * 1.1, p.triangles, p.normals, p.material),))
    h_max, h_mean = hausdorff(a, b)
    assert h_max == pytest.approx(0.1 / (2 * np.sqrt(3)), rel=0.02)
    assert h_mean == pytest.approx(0.1 / (2 * np.sqrt(3)), rel=0.02)


def test_small_parts_are_kept_and_counted(ball):
    tiny = meshes.Part("tiny", [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], [[0, 1, 2], [0, 2, 3], [0, 3, 1]],
                       np.tile([0, 0, 1.0], (4, 1)), meshes.Material("m"))
    model = meshes.Model("m", ball.parts + (tiny,))
    level, = lod_ladder(model, (0.1,), use_cache=False)
    assert level.kept_parts == 1
    assert level.model.parts[1].triangle_count == 3


def test_second_ladder_comes_from_the_cache(ball, monkeypatch):
    monkeypatch.setitem(lod._DECIMATE, lod.DEFAULT_METHOD, _stall)  # so the fallback fields are not zero
    first = lod_ladder(ball, (0.25, 4))
    assert first[0].fallback_parts == 1

    def fail(*args, **kwargs):
        raise AssertionError("recomputed a cached level")
    for method in lod.DECIMATORS:
        monkeypatch.setitem(lod._DECIMATE, method, fail)
    monkeypatch.setattr(lod, "midpoint_subdivide", fail)
    second = lod_ladder(ball, (0.25, 4))
    for a, b in zip(first, second):
        assert a.model.content_hash == b.model.content_hash
        assert a.info() == b.info()
        assert [getattr(a, f) for f in lod._META] == [getattr(b, f) for f in lod._META]
    # Without the fallback it is another entry, not the one above.
    with pytest.raises(AssertionError, match="recomputed a cached level"):
        lod_ladder(ball, (0.25,), recipe=Recipe(fallback=False))


@pytest.mark.parametrize("targets, message", [((0,), "must be > 0"), (("a",), "is not a number")])
def test_bad_targets(ball, targets, message):
    with pytest.raises(MeshError, match=message):
        lod_ladder(ball, targets)


def test_bad_method(ball):
    with pytest.raises(MeshError, match="unknown decimation method 'quadric'"):
        lod_ladder(ball, (0.5,), recipe=Recipe("quadric"))


# Levels between powers of 4 (issue 27 item 4) -------------------------------------------------------------------
#: Lights at the eye (directional, so the half vector is the light): the 6 faces and 8 corners of a cube.
EYE_LIGHTS = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]]
                      + [[x, y, z] for x in (1, -1) for y in (1, -1) for z in (1, -1)], float)
EYE_LIGHTS /= np.linalg.norm(EYE_LIGHTS, axis=1, keepdims=True)


def _blinn(cosine):
    """builtin:sphere's material lit at the eye: kd 0.6 (n.l) + ks 0.5 (n.h)^64, h = l."""
    c = np.maximum(cosine, 0.0)
    return 0.6 * c + 0.5 * c ** 64


def _fibonacci(n: int) -> np.ndarray:
    """n unit directions spread evenly over the sphere (the Fibonacci lattice), (n, 3) float64."""
    i = np.arange(n) + 0.5
    z = 1 - 2 * i / n
    phi = np.pi * (1 + 5 ** 0.5) * i
    return np.column_stack([np.sqrt(1 - z * z) * np.cos(phi), np.sqrt(1 - z * z) * np.sin(phi), z])


def _crossing(part, directions):
    """For each unit direction, the triangle of `part` (star-shaped around the origin, as the sphere's levels are)
    that its ray from the origin crosses, and the barycentric coordinates there: (triangles (s,), (s, 3))."""
    from scipy.spatial import cKDTree
    p, t = part.positions.astype(np.float64), part.triangles.astype(np.int64)
    centres = p[t].mean(axis=1)
    _, near = cKDTree(centres / np.linalg.norm(centres, axis=1, keepdims=True)).query(directions, k=32)
    a, b, c = (p[t[near, i]] for i in range(3))
    d = np.repeat(directions[:, None], near.shape[1], axis=1)
    det = np.einsum("skx,skx->sk", a, np.cross(b, c))  # Cramer's rule: d = wa a + wb b + wc c
    w = np.stack([np.einsum("skx,skx->sk", d, np.cross(b, c)), np.einsum("skx,skx->sk", a, np.cross(d, c)),
                  np.einsum("skx,skx->sk", a, np.cross(b, d))], axis=-1) / np.where(det > 0, det, 1)[..., None]
    inside = (det > 0) & (w >= -1e-9).all(axis=-1)
    assert inside.any(axis=1).all(), "a ray crossed none of its 32 nearest triangles"
    rows, first = np.arange(len(directions)), inside.argmax(axis=1)
    return near[rows, first], w[rows, first] / w[rows, first].sum(axis=1, keepdims=True)


def per_vertex_error(level, original, normals=None, samples: int = 20_000) -> float:
    """RMS, over `samples` directions and EYE_LIGHTS, of a level's per-vertex shading (lit at its vertices with
    `normals`, default its own, the colour interpolated) against the original's per-fragment shading (its normals
    interpolated and renormalized, lit there): the two pictures the sweep compares, without GL."""
    directions = _fibonacci(samples)
    ot, ow = _crossing(original, directions)
    fragment = np.einsum("sk,skx->sx", ow, original.normals.astype(np.float64)[original.triangles[ot]])
    fragment /= np.linalg.norm(fragment, axis=1, keepdims=True)
    lt, lw = _crossing(level, directions)
    n = (level.normals if normals is None else normals).astype(np.float64)
    squares = [np.mean((np.einsum("sk,sk->s", lw, _blinn(n @ light)[level.triangles[lt]])
                        - _blinn(fragment @ light)) ** 2) for light in EYE_LIGHTS]
    return float(np.sqrt(np.mean(squares)))


@pytest.fixture(scope="module")
def between():
    """builtin:sphere:24 (2208 triangles) and its levels 1, x2, x2.7, x3.5, x4."""
    ball = sphere(24)
    return ball, lod_ladder(ball, (1, 2.0, 2.7, 3.5, 4), use_cache=False)


def test_a_level_between_powers_of_4_is_the_x4_level_decimated_keeping_its_normals(between):
    ball, levels = between
    x4 = levels[-1].model.parts[0]
    x4_vertices = set(map(tuple, np.hstack([x4.positions, x4.normals])))
    for level, f in zip(levels[1:4], (2.0, 2.7, 3.5)):
        assert (level.label, level.fraction, level.note) == (f"x{f:g}", f, "")
        assert level.method == f"midpoint x4, then decimated to x{f:g}"
        assert level.requested_triangles == round(f * ball.triangle_count)
        assert level.off_target <= tol.LOD_TARGET_REL, (level.label, level.achieved_triangles)
        part = level.model.parts[0]
        # Every vertex is one of x4's with its normal, exactly (indices into x4's vertices, compacted) ...
        assert set(map(tuple, np.hstack([part.positions, part.normals]))) <= x4_vertices
        # ... and those normals are the interpolated ones, not recomputed from the piecewise-flat geometry.
        assert not np.allclose(part.normals, meshes.vertex_normals(part.positions, part.triangles), atol=1e-3)
        # Decimating x4 moves the surface a little where a midpoint goes across an edge of the original
        # (measured: 9.6e-4, 6.2e-4, 2.6e-4 of the diagonal; x4 itself: 0), and keeps every original vertex.
        assert level.hausdorff_max < 2e-3
        original = ball.parts[0]
        assert set(map(tuple, np.hstack([original.positions, original.normals]))) <= \
            set(map(tuple, np.hstack([part.positions, part.normals])))
    assert [lv.method for lv in (levels[0], levels[-1])] == ["original", "midpoint"]


def test_per_vertex_shading_between_powers_of_4_lies_between_x1_and_x4(between):
    # Measured here (per_vertex_error, 20,000 directions): 1, x2, x2.7, x3.5, x4 = 0.004056, 0.002176, 0.001438,
    # 0.001148, 0.001144. With the normals recomputed from each level's geometry instead (faceted: the midpoint
    # subdivision is piecewise flat): 0.003838, 0.002804, 0.002089, 0.001951 from x2 to x4.
    ball, levels = between
    original = ball.parts[0]
    errors = [per_vertex_error(lv.model.parts[0], original) for lv in levels]
    assert errors[0] > errors[1] > errors[2] > errors[3] >= errors[4] * 0.999, errors
    x27 = levels[2].model.parts[0]
    faceted = meshes.vertex_normals(x27.positions, x27.triangles)
    assert per_vertex_error(x27, original, faceted) > 1.5 * errors[2]


def test_a_level_between_powers_of_4_is_cached_under_its_recipe(between, monkeypatch):
    ball, _ = between
    first, = lod_ladder(ball, (2.7,))

    def fail(*args, **kwargs):
        raise AssertionError("recomputed a cached level")
    monkeypatch.setattr(lod, "decimate_keeping_normals", fail)
    second, = lod_ladder(ball, (2.7,))
    assert second.model.content_hash == first.model.content_hash and second.info() == first.info()
    # Another weight for the normals is another recipe: not the entry above.
    monkeypatch.setattr(lod, "BETWEEN_DECIMATION", lod.BETWEEN_DECIMATION[:-1] + (1.0,))
    with pytest.raises(AssertionError, match="recomputed a cached level"):
        lod_ladder(ball, (2.7,))


def test_a_level_between_powers_of_4_that_stalls_is_labelled_by_what_it_reached(monkeypatch):
    monkeypatch.setattr(lod, "decimate_keeping_normals", lambda p, t, n, target, locked: (p, t, n))  # stalls
    level, = lod_ladder(sphere(8), (2.7,), use_cache=False)
    assert (level.label, level.fraction, level.achieved_triangles) == ("x4", 2.7, 896)
    assert level.note == ("asked for x2.7 (605 triangles), labelled by what it reached; meshoptimizer stopped at 896 "
                          "triangles decimating midpoint x4")


def test_a_level_between_powers_of_4_is_held_to_the_limits_of_the_power_above_it(monkeypatch):
    # x5 is made from x16: 224 x 16 = 3,584 triangles are made on the way, over a limit of 3,000.
    monkeypatch.setenv("SHADEBENCH_MAX_TRIANGLES", "3000")
    with pytest.raises(MeshError, match=r"^model 'builtin:sphere' at LOD level\(s\) x5: 224 triangles x 4\^2 make "
                                        r"3,584, over the limit of 3,000"):
        lod_ladder(sphere(8), (5,), use_cache=False)
    level, = lod_ladder(sphere(8), (3,), use_cache=False)  # made from x4: 896
    assert level.method == "midpoint x4, then decimated to x3" and level.achieved_triangles == 672


@pytest.mark.slow
def test_nissan_default_ladder_hits_its_targets_and_error_falls(nissan_ladder):
    levels = nissan_ladder  # lod_ladder(nissan, (0.02, 0.05, 0.15, 0.4), use_cache=False), once a session
    assert [lv.fraction for lv in levels] == [0.02, 0.05, 0.15, 0.4]
    assert [lv.method for lv in levels] == [lod.DEFAULT_METHOD] * 4
    for lv in levels:
        assert lv.off_target <= 0.05 or "the floor is" in lv.note, (lv.label, lv.achieved_triangles, lv.note)
    for coarse, fine in zip(levels, levels[1:]):
        if fine.hausdorff_max > coarse.hausdorff_max:
            assert "is larger than the coarser" in fine.note, (fine.label, fine.hausdorff_max, coarse.hausdorff_max)
    assert levels[0].hausdorff_max < 0.05  # the 2% level stays within 5% of the diagonal
