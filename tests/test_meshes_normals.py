"""Vertex normals against exact answers, and their stability on degenerate and random meshes."""
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from meshes import normals_and_valid, split_creases, vertex_normals
from meshes import tolerances as tol
from meshes.procedural import sphere, torus, torus_exact_normals
from tests.quick import examples


def _mean_angle_deg(a, b):
    a = a / np.linalg.norm(a, axis=1, keepdims=True)
    b = b / np.linalg.norm(b, axis=1, keepdims=True)
    return float(np.degrees(np.arccos(np.clip((a * b).sum(1), -1, 1))).mean())


def test_sphere_normals_match_the_exact_ones():
    # Exact: a unit sphere's normal at p is p itself.
    part = sphere().parts[0]
    assert _mean_angle_deg(vertex_normals(part.positions, part.triangles), part.positions) < 0.1


def test_torus_normals_match_the_exact_ones():
    part = torus().parts[0]
    assert _mean_angle_deg(part.normals, torus_exact_normals(part.positions)) < 0.1


def test_single_triangle_normal_is_its_plane_normal():
    p = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float)
    n = vertex_normals(p, [[0, 1, 2]])
    np.testing.assert_array_equal(n, np.tile([0, 0, 1], (3, 1)))


def test_normals_are_area_weighted():
    # Two triangles at vertex 0: a big one in the z=0 plane (area 50) and a small one in the x=0 plane (area
    # 0.5). The area-weighted sum at vertex 0 is 100*z + 1*x (twice the areas), normalized.
    p = np.array([[0, 0, 0], [10, 0, 0], [0, 10, 0], [0, 1, 0], [0, 0, 1]], float)
    n = vertex_normals(p, [[0, 1, 2], [0, 3, 4]])
    expected = np.array([1.0, 0, 100.0]) / np.hypot(1, 100)
    np.testing.assert_allclose(n[0], expected, rtol=1e-6)


def test_degenerate_triangles_contribute_nothing():
    p = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [2, 0, 0]], float)
    good = vertex_normals(p, [[0, 1, 2]])
    # A repeated index and a collinear triangle (0, 1, 3 all on the x axis).
    n, valid, degenerate = normals_and_valid(p, [[0, 1, 2], [0, 0, 1], [0, 1, 3]])
    np.testing.assert_array_equal(n[:3], good[:3])
    assert degenerate == 2
    assert valid.tolist() == [True, True, True, False]


def test_isolated_vertex_gets_the_fallback_normal_and_is_counted():
    p = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [5, 5, 5]], float)
    n, valid, _ = normals_and_valid(p, [[0, 1, 2]])
    np.testing.assert_array_equal(n[3], tol.FALLBACK_NORMAL)
    assert not valid[3]


def test_cancelling_normals_fall_back():
    # The same triangle twice with opposite winding: the sums at its vertices cancel exactly.
    p = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float)
    n, valid, _ = normals_and_valid(p, [[0, 1, 2], [0, 2, 1]])
    assert not valid.any()
    assert np.isfinite(n).all()


def test_bad_shapes_are_clear_errors():
    with pytest.raises(ValueError, match=r"positions must be \(n, 3\), got \(4,\)"):
        vertex_normals(np.zeros(4), [[0, 1, 2]])
    with pytest.raises(ValueError, match="triangles index outside"):
        vertex_normals(np.zeros((3, 3)), [[0, 1, 3]])


def test_crease_split_of_a_cube_gives_face_normals():
    import trimesh
    box = trimesh.creation.box()
    p, t, n = split_creases(box.vertices, box.faces, 30.0)
    assert len(p) == 24  # 8 corners x 3 faces meeting at each
    assert len(np.unique(np.round(n, 6), axis=0)) == 6
    np.testing.assert_allclose(np.abs(n).max(axis=1), 1.0)
    p, t, n = split_creases(box.vertices, box.faces, 180.0)
    assert len(p) == 8
    np.testing.assert_allclose(n, vertex_normals(box.vertices, box.faces)[np.unique(box.faces)], atol=1e-6)


def _perturbed_icosphere():
    import trimesh
    mesh = trimesh.creation.icosphere(subdivisions=3)
    rng = np.random.default_rng(7)
    return mesh.vertices * rng.uniform(0.9, 1.1, (len(mesh.vertices), 1)), mesh.faces


def _torus():
    part = torus().parts[0]
    return part.positions, part.triangles


def test_a_regular_icosahedron_agrees_with_trimesh():
    # Every face is the same equilateral triangle, so trimesh's angle weighting and our area weighting give the
    # same sums; and both are the unit vertex positions (the icosahedron is inscribed in a sphere).
    import trimesh
    ico = trimesh.creation.icosahedron()
    ours = vertex_normals(ico.vertices, ico.faces)
    assert np.allclose(ours, trimesh.Trimesh(ico.vertices, ico.faces, process=False).vertex_normals, atol=1e-6)
    assert np.allclose(ours, ico.vertices / np.linalg.norm(ico.vertices, axis=1, keepdims=True), atol=1e-6)


@pytest.mark.parametrize("make", [_perturbed_icosphere, _torus], ids=["perturbed-icosphere", "torus"])
def test_normals_equal_trimeshs_weighted_by_area(make):
    # trimesh weights each face by its corner angle at the vertex; given each face's area as the weight instead,
    # its weighted_vertex_normals computes what ours claims to (test_normals_are_area_weighted) on any mesh
    # without degenerate faces.
    import trimesh
    positions, triangles = make()
    mesh = trimesh.Trimesh(positions, triangles, process=False)
    assert mesh.area_faces.min() > 1e-4 * mesh.area_faces.max(), "the comparison needs a mesh without slivers"
    by_area = trimesh.geometry.weighted_vertex_normals(len(positions), mesh.faces, mesh.face_normals,
                                                       np.repeat(mesh.area_faces[:, None], 3, axis=1))
    ours = vertex_normals(positions, triangles)
    assert ours.shape == by_area.shape == (len(positions), 3)
    assert np.allclose(ours, by_area, rtol=0, atol=2e-6)
    # The oracle sees the weighting: on these meshes trimesh's own (angle-weighted) normals differ from ours.
    assert not np.allclose(ours, mesh.vertex_normals, rtol=0, atol=2e-6)


finite = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False, width=32)


@settings(max_examples=examples(200), deadline=None)  # the quick command 20 (tests/quick.py)
@given(arrays(np.float64, st.tuples(st.integers(1, 12), st.just(3)), elements=finite), st.data())
def test_random_meshes_never_give_nan(positions, data):
    n = len(positions)
    triangles = data.draw(arrays(np.int64, st.tuples(st.integers(0, 20), st.just(3)),
                                 elements=st.integers(0, n - 1)))
    normals, valid, _ = normals_and_valid(positions, triangles)
    assert normals.shape == (n, 3) and normals.dtype == np.float32
    assert np.isfinite(normals).all()
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, rtol=1e-5)


@settings(max_examples=examples(100), deadline=None)
@given(st.floats(1e-30, 1e6), st.integers(0, 2))
def test_tiny_and_huge_scales_stay_finite(scale, axis):
    p = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 1e-9]], float) * scale
    p[:, axis] += 1e5  # far from the origin too
    normals = vertex_normals(p, [[0, 1, 2], [1, 3, 2], [0, 0, 3]])
    assert np.isfinite(normals).all()
