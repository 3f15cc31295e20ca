"""The LOD ladder: targets, normals after decimation and subdivision, geometric error, the cache."""
import numpy as np
import pytest

import meshes
from meshes import MeshError, lod
from meshes.lod import hausdorff, lod_ladder, midpoint_subdivide
from meshes.procedural import sphere, torus


@pytest.fixture(scope="module")
def ball():
    return sphere(48)


@pytest.mark.parametrize("method", ["fast-simplification", "pymeshlab"])
def test_ladder_orders_levels_and_reaches_targets(ball, method):
    levels = lod_ladder(ball, (4, 0.1, 1, 0.3), method=method, use_cache=False)
    assert [lv.label for lv in levels] == ["10%", "30%", "original", "x4"]
    assert [lv.fraction for lv in levels] == [0.1, 0.3, 1.0, 4.0]
    for lv in levels:
        assert lv.off_target <= 0.10, (lv.label, lv.requested_triangles, lv.achieved_triangles)
        assert [p.name for p in lv.model.parts] == [p.name for p in ball.parts]
        assert lv.model.parts[0].material == ball.parts[0].material
        assert np.isfinite(lv.model.parts[0].normals).all()
    assert levels[0].method == method and levels[3].method == "midpoint"
    # Decimation moves the surface a little; the coarsest level moves it most.
    assert 0 < levels[1].hausdorff_max < levels[0].hausdorff_max < 0.05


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
    loop, = lod_ladder(model, (4,), subdivision="loop", use_cache=False)
    assert mid.hausdorff_max < 1e-6
    assert loop.hausdorff_max > 1e-3  # Loop smooths toward the limit surface
    lp = loop.model.parts[0]
    np.testing.assert_allclose(lp.normals, meshes.vertex_normals(lp.positions, lp.triangles), atol=1e-6)


def test_hausdorff_of_a_scaled_sphere_is_the_radius_difference():
    # Exact: a sphere of radius 1 against one of radius 1.1 is 0.1 apart everywhere (up to tessellation);
    # the diagonal of the unit sphere's bounding box is 2*sqrt(3).
    a = sphere(64)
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
    first = lod_ladder(ball, (0.25, 4))

    def fail(*args, **kwargs):
        raise AssertionError("recomputed a cached level")
    monkeypatch.setitem(lod._DECIMATE, "fast-simplification", fail)
    monkeypatch.setattr(lod, "midpoint_subdivide", fail)
    second = lod_ladder(ball, (0.25, 4))
    for a, b in zip(first, second):
        assert a.model.content_hash == b.model.content_hash
        assert (a.achieved_triangles, a.hausdorff_max, a.seconds) == (b.achieved_triangles, b.hausdorff_max, b.seconds)


@pytest.mark.parametrize("targets, message", [((0,), "must be > 0"), ((3,), "give 4, 16 or 64"),
                                               (("a",), "is not a number")])
def test_bad_targets(ball, targets, message):
    with pytest.raises(MeshError, match=message):
        lod_ladder(ball, targets)


def test_bad_method(ball):
    with pytest.raises(MeshError, match="unknown decimation method 'quadric'"):
        lod_ladder(ball, (0.5,), method="quadric")
