"""Vertex normals of triangle meshes: the lab's area-weighted sum of edge cross products, vectorized."""
from __future__ import annotations

import numpy as np

from . import tolerances as tol


def _as_mesh(positions, triangles, dtype=np.float64) -> tuple[np.ndarray, np.ndarray]:
    """Positions (as dtype; None keeps float32 or gives float64) and triangles as intp, shape-checked."""
    p = np.asarray(positions)
    if dtype is not None or p.dtype != np.float32:
        p = np.asarray(p, dtype=dtype or np.float64)
    t = np.asarray(triangles)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"positions must be (n, 3), got {p.shape}")
    if t.size == 0:
        t = t.reshape(0, 3)
    if t.ndim != 2 or t.shape[1] != 3:
        raise ValueError(f"triangles must be (m, 3), got {t.shape}")
    if t.size and (t.min() < 0 or t.max() >= len(p)):
        raise ValueError(f"triangles index outside 0..{len(p) - 1}: min {t.min()}, max {t.max()}")
    return p, t.astype(np.intp, copy=False)


#: Triangles per block in the face kernel: small enough that its temporaries are reused from the allocator
#: instead of being fresh pages (page faults cost more than the arithmetic on large arrays).
_BLOCK = 16384


def _face_terms(p: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per triangle: rows (cross x, y, z, |cross|) as (4, m) float64, zero where degenerate; valid (m,) bool."""
    m = len(t)
    x, y, z = (np.ascontiguousarray(p[:, k]) for k in range(3))
    t0, t1, t2 = (np.ascontiguousarray(t[:, k]) for k in range(3))
    terms = np.empty((4, m), dtype=p.dtype)
    valid = np.empty(m, dtype=bool)
    for s in range(0, m, _BLOCK):
        e = min(s + _BLOCK, m)
        a0, a1, a2 = t0[s:e], t1[s:e], t2[s:e]
        ax, ay, az = x[a0], y[a0], z[a0]
        ux, uy, uz = x[a1] - ax, y[a1] - ay, z[a1] - az
        vx, vy, vz = x[a2] - ax, y[a2] - ay, z[a2] - az
        cx, cy, cz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
        area2 = cx * cx + cy * cy + cz * cz
        wx, wy, wz = vx - ux, vy - uy, vz - uz
        edge2 = np.maximum(np.maximum(ux * ux + uy * uy + uz * uz, vx * vx + vy * vy + vz * vz),
                           wx * wx + wy * wy + wz * wz)
        ok = (area2 > (tol.DEGENERATE_AREA_REL * edge2) ** 2) & (edge2 > 0)
        valid[s:e] = ok
        terms[0, s:e], terms[1, s:e], terms[2, s:e] = cx * ok, cy * ok, cz * ok
        terms[3, s:e] = np.sqrt(area2) * ok
    return terms, valid


def face_cross(positions, triangles) -> tuple[np.ndarray, np.ndarray]:
    """Cross product of two edges of each triangle, and which triangles are not degenerate.

    positions : (n, 3) float
    triangles : (m, 3) int
    Returns (cross (m, 3) float64, twice the area times the unit normal; valid (m,) bool). A triangle is
    degenerate (repeated index, collinear or zero-size) when its area is negligible against its longest edge
    squared (tolerances.DEGENERATE_AREA_REL); its cross is set to zero.
    """
    terms, valid = _face_terms(*_as_mesh(positions, triangles))
    return terms[:3].T.copy(), valid


def _scatter_sum(index: np.ndarray, values: np.ndarray, length: int) -> np.ndarray:
    """Sum rows of values (k, d) into `length` bins by index (k,), with bincount (np.add.at is slow)."""
    return np.stack([np.bincount(index, weights=values[:, j], minlength=length) for j in range(values.shape[1])],
                    axis=1)


def _kernel_positions(positions) -> np.ndarray:
    """Positions as float32 for the face kernel, conditioned so the arithmetic neither loses nor overflows.

    float64 input is centred on its bounding box first (a model far from the origin keeps its detail);
    a model far smaller or larger than 1 is scaled by a power of two (exact), since |cross|^2 grows as the
    fourth power of its size. Normals do not change under either.
    """
    a = np.asarray(positions)
    if a.dtype != np.float32:
        a = np.asarray(a, dtype=np.float64)
        a = (a - (a.min(axis=0) + a.max(axis=0)) / 2).astype(np.float32) if len(a) else a.astype(np.float32)
    scale = float(np.abs(a).max()) if a.size else 0.0
    if scale > 0 and not 2.0 ** -16 < scale < 2.0 ** 16:
        a = a * np.float32(2.0 ** -np.frexp(scale)[1])
    return a


def normals_and_valid(positions, triangles) -> tuple[np.ndarray, np.ndarray, int]:
    """Area-weighted unit vertex normals, which vertices had a direction, and the degenerate triangle count.

    positions : (n, 3) float, model units
    triangles : (m, 3) int, indices into positions
    Returns (normals (n, 3) float32, unit; valid (n,) bool; degenerate int). A vertex with no valid triangle,
    or whose contributions cancel, gets tolerances.FALLBACK_NORMAL and valid False. No NaN or inf, ever.
    """
    import scipy.sparse

    p, t = _as_mesh(positions, triangles, dtype=None)
    n, m = len(p), len(t)
    terms, ok = _face_terms(_kernel_positions(p), t)
    # Each triangle adds its cross product (and its length) to its three corners. As a sparse (n, m) incidence
    # matrix in CSC form, column j holds triangle j's corners, so it is built without sorting, and one product
    # scatters all four rows in a single pass.
    incidence = scipy.sparse.csc_array((np.ones(3 * m, dtype=np.float32), t.ravel(), np.arange(0, 3 * m + 1, 3)),
                                       shape=(n, m))
    sums = incidence @ terms.T
    sx, sy, sz, magnitude = sums[:, 0], sums[:, 1], sums[:, 2], sums[:, 3]
    length = np.sqrt(sx * sx + sy * sy + sz * sz)
    # Relative test: contributions that cancel (a vertex between opposite faces) leave a sum much shorter than
    # the sum of their lengths.
    valid = (length > tol.ZERO_NORMAL) & (length > tol.CANCELLED_NORMAL_REL * magnitude)
    inverse = np.divide(np.float32(1.0), length, out=np.zeros(n, dtype=np.float32), where=valid)
    normals = sums[:, :3] * inverse[:, None]
    if not valid.all():
        normals[~valid] = tol.FALLBACK_NORMAL
    return normals.astype(np.float32, copy=False), valid, int(m - ok.sum())


def vertex_normals(positions, triangles) -> np.ndarray:
    """Unit vertex normals (n, 3) float32: each triangle's edge cross product summed per vertex, normalized.

    The lab's method: the cross product's length is twice the area, so the sum is area-weighted. Degenerate
    triangles contribute nothing; a vertex with no valid triangle gets tolerances.FALLBACK_NORMAL (see
    normals_and_valid to know which).
    """
    return normals_and_valid(positions, triangles)[0]


def split_creases(positions, triangles, crease_angle: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Split vertices on hard edges and compute their normals.

    positions : (n, 3) float; triangles : (m, 3) int
    crease_angle : degrees in (0, 180]. At each corner, the faces around its vertex whose normal is within
      this angle of the corner's face normal are averaged (area-weighted); corners of one vertex that end with
      different normals become different vertices. 180 gives the same result as vertex_normals.
    Returns (positions (k, 3) float32, triangles (m, 3) uint32, normals (k, 3) float32), k >= n used vertices.
    """
    if not 0.0 < float(crease_angle) <= 180.0:
        raise ValueError(f"crease_angle must be in (0, 180] degrees, got {crease_angle}")
    p, t = _as_mesh(positions, triangles)
    cross, _ = face_cross(p, t)
    flen = np.linalg.norm(cross, axis=1)
    unit = np.divide(cross, flen[:, None], out=np.zeros_like(cross), where=flen[:, None] > 0)
    corner_vertex = t.ravel()
    corner_face = np.repeat(np.arange(len(t)), 3)
    order = np.argsort(corner_vertex, kind="stable")
    counts = np.bincount(corner_vertex, minlength=len(p))
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    # Every ordered pair (i, j) of corners that share a vertex, as positions in `order`.
    sorted_vertex = corner_vertex[order]
    group = counts[sorted_vertex]
    i = np.repeat(np.arange(len(order)), group)
    offset = np.arange(len(i)) - np.repeat(np.cumsum(group) - group, group)
    j = starts[sorted_vertex][i] + offset
    fi, fj = corner_face[order[i]], corner_face[order[j]]
    smooth = np.einsum("ij,ij->i", unit[fi], unit[fj]) >= np.cos(np.radians(crease_angle)) - 1e-12
    summed = _scatter_sum(order[i][smooth], cross[fj[smooth]], len(corner_vertex))
    length = np.linalg.norm(summed, axis=1)
    corner_normal = np.empty_like(summed)
    corner_normal[:] = tol.FALLBACK_NORMAL
    good = length > tol.ZERO_NORMAL
    corner_normal[good] = summed[good] / length[good, None]
    # Corners of one vertex with the same normal (to 1e-6) share a new vertex.
    key = np.column_stack([corner_vertex, np.round(corner_normal * 1e6).astype(np.int64)])
    unique, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    new_positions = p[unique[:, 0]].astype(np.float32)
    new_normals = corner_normal[first].astype(np.float32)
    return new_positions, inverse.reshape(-1, 3).astype(np.uint32), new_normals


def split_corner_normals(positions, triangles, corner_normals) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vertices for normals given one per corner (per index), split where the corners of a vertex disagree.

    positions : (n, 3) float; triangles : (m, 3) int
    corner_normals : (3m, 3) float, unit, corner_normals[3i + k] belongs to triangles[i, k]
    Corners of one vertex whose normals agree within tolerances.CORNER_NORMAL_TOL share a vertex (the first
    corner's normal is kept); the others become new vertices at the same position.
    Returns (positions (k, 3) float64, triangles (m, 3) int64, normals (k, 3) float64), used vertices only.
    """
    p, t = _as_mesh(positions, triangles)
    c = np.asarray(corner_normals, dtype=np.float64)
    if c.shape != (t.size, 3):
        raise ValueError(f"corner_normals must be ({t.size}, 3), one per corner, got {c.shape}")
    key = np.column_stack([t.ravel(), np.round(c / tol.CORNER_NORMAL_TOL).astype(np.int64)])
    unique, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    return p[unique[:, 0]], inverse.reshape(-1, 3).astype(np.int64), c[first]
