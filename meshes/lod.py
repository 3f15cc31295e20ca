"""The LOD ladder: decimation below the original, subdivision above it, with each level's achieved error."""
from __future__ import annotations

import dataclasses
import functools
import importlib
import time
import warnings
from dataclasses import dataclass

import numpy as np

from . import cache, limits
from . import tolerances as tol
from .model import MeshError, MeshWarning, Model, Part, name_list
from .normals import face_cross, vertex_normals

DECIMATORS = ("meshoptimizer", "fast-simplification", "pymeshlab")
SUBDIVIDERS = ("midpoint", "loop")

#: The decimation method the CLI, the sweep and the ladder use unless told otherwise: with FALLBACK to pymeshlab
#: for the few parts that stall, as close to the targets as pymeshlab alone and several times faster
#: (docs/MEASUREMENTS.md, DEFAULT_METHOD).
DEFAULT_METHOD = "meshoptimizer"

#: Where a part stalls with a method (see tolerances.PART_STALL_REL), the method it is decimated with again.
#: pymeshlab reaches its targets, so it has none.
FALLBACK = {"meshoptimizer": "pymeshlab", "fast-simplification": "pymeshlab"}

#: The default ladder, as fractions of the original triangle count: four decimations, the original, and one
#: and two midpoint subdivisions (each multiplies the count by 4).
DEFAULT_LEVELS = (0.02, 0.05, 0.15, 0.4, 1.0, 4.0, 16.0)

_LOD_VERSION = 3  # 2: welded parts, meshoptimizer, per-part fallback, achieved labels; 3: area-less parts noted


@dataclass(frozen=True, eq=False)
class Level:
    """One rung of the ladder: a Model with the original's parts and materials, and how it was made.

    label : the requested fraction ("2%", "original", "x4"), or the achieved one where that is more than
      tolerances.LOD_TARGET_REL off the request (the note says why)
    fraction : requested triangles / original triangles
    method : the decimation method asked for, "original", the subdivision at a power of 4 above 1 ("midpoint"),
      or between them what was done ("midpoint x4, then decimated to x2.7")
    hausdorff_max, hausdorff_mean : symmetric Hausdorff distance to the original, as a fraction of the
      original's bounding-box diagonal (max of the two one-sided values; mean of the two one-sided means)
    kept_parts : parts too small to reach the target, kept whole
    fallback_parts : parts on which `method` stalled and `fallback_method` gave the closer result
    fallback_method : the method those parts fell back to, or '' where none did
    note : why the achieved count is off the request, which parts fell back, and whether a coarser level
      is closer to the original (hausdorff_max), or ''
    """

    label: str
    fraction: float
    model: Model
    method: str
    requested_triangles: int
    achieved_triangles: int
    seconds: float
    hausdorff_max: float
    hausdorff_mean: float
    kept_parts: int = 0
    note: str = ""
    fallback_parts: int = 0
    fallback_method: str = ""

    @property
    def vertices(self) -> int:
        return self.model.vertex_count

    @property
    def off_target(self) -> float:
        """Relative difference of the achieved from the requested triangle count."""
        return abs(self.achieved_triangles - self.requested_triangles) / max(self.requested_triangles, 1)

    def info(self) -> dict:
        """The level as a JSON-able dict (results files): its fields but the model, under the results' keys."""
        return {"lod": self.label, "fraction": self.fraction, "method": self.method,
                "requested_triangles": self.requested_triangles, "triangles": self.achieved_triangles,
                "vertices": self.vertices, "seconds": self.seconds, "hausdorff_max": self.hausdorff_max,
                "hausdorff_mean": self.hausdorff_mean, "kept_parts": self.kept_parts,
                "fallback_parts": self.fallback_parts, "fallback_method": self.fallback_method, "note": self.note}


def weld(positions, triangles) -> tuple[np.ndarray, np.ndarray]:
    """Merge vertices at exactly the same position, and drop the triangles that merging collapses.

    positions : (n, 3) float; triangles : (m, 3) int
    Split vertices (a seam carrying two normals or texture coordinates) stop decimators from collapsing
    across the seam; welded, the part is one surface. -0.0 and 0.0 are the same position. Unreferenced
    vertices are kept. Triangles with two corners at one position had zero area and are dropped.
    Returns (positions (k, 3) float32, k <= n, in sorted order; triangles (m', 3) uint32, m' <= m).
    """
    p = np.asarray(positions, dtype=np.float32)
    t = np.asarray(triangles, dtype=np.int64)
    if p.ndim != 2 or p.shape[1] != 3 or t.ndim != 2 or t.shape[1] != 3:
        raise MeshError(f"weld: expected positions (n, 3) and triangles (m, 3), got {p.shape} and {t.shape}")
    unique, inverse = np.unique(p + np.float32(0.0), axis=0, return_inverse=True)
    t = inverse.reshape(-1)[t]
    whole = (t[:, 0] != t[:, 1]) & (t[:, 1] != t[:, 2]) & (t[:, 2] != t[:, 0])
    return unique.astype(np.float32), t[whole].astype(np.uint32)


def compact(positions, triangles) -> tuple[np.ndarray, np.ndarray]:
    """Drop vertices no triangle uses and renumber: (positions (k, 3) float32, triangles (m, 3) uint32)."""
    p = np.asarray(positions, dtype=np.float32)
    t = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    used, inverse = np.unique(t.reshape(-1), return_inverse=True)
    return p[used], inverse.reshape(-1, 3).astype(np.uint32)


def _import(module: str, package: str):
    """Import a decimation backend, or say how to install it."""
    try:
        return importlib.import_module(module)
    except ImportError:
        raise MeshError(f"decimation method {package!r} needs the {package} package: "
                        f"pip install {package} (or choose another --method)") from None


def decimate_meshoptimizer(positions, triangles, target: int) -> tuple[np.ndarray, np.ndarray]:
    """Quadric edge collapse with meshoptimizer's simplify to at most about `target` triangles.

    target_error is tolerances.MESHOPT_TARGET_ERROR (no error bound), so only the count and meshoptimizer's
    topology rules stop it; borders may collapse along themselves (no SIMPLIFY_LOCK_BORDER), and no component
    is removed (no SIMPLIFY_PRUNE, which overshoots below the target). Unused vertices are dropped after.
    """
    meshoptimizer = _import("meshoptimizer", "meshoptimizer")
    points = np.ascontiguousarray(positions, dtype=np.float32)
    indices = np.ascontiguousarray(triangles, dtype=np.uint32).reshape(-1)
    destination = np.empty_like(indices)
    count = meshoptimizer.simplify(destination, indices, points, target_index_count=3 * int(target),
                                   target_error=tol.MESHOPT_TARGET_ERROR)
    return compact(points, destination[:count])


def decimate_fast_simplification(positions, triangles, target: int) -> tuple[np.ndarray, np.ndarray]:
    """Quadric decimation with fast-simplification to about `target` triangles. Arrays in, arrays out."""
    fast_simplification = _import("fast_simplification", "fast-simplification")
    reduction = 1.0 - target / len(triangles)
    points, faces = fast_simplification.simplify(np.asarray(positions, dtype=np.float32),
                                                 np.asarray(triangles, dtype=np.int64), reduction)
    return points, faces


def decimate_pymeshlab(positions, triangles, target: int) -> tuple[np.ndarray, np.ndarray]:
    """Quadric edge collapse with pymeshlab to `target` triangles, keeping normals from flipping."""
    pymeshlab = _import("pymeshlab", "pymeshlab")
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(np.asarray(positions, dtype=np.float64), np.asarray(triangles, dtype=np.int32)))
    ms.meshing_decimation_quadric_edge_collapse(targetfacenum=int(target), preservenormal=True, qualitythr=0.3)
    m = ms.current_mesh()
    return m.vertex_matrix(), m.face_matrix()


_DECIMATE = {"meshoptimizer": decimate_meshoptimizer, "fast-simplification": decimate_fast_simplification,
             "pymeshlab": decimate_pymeshlab}

#: How a level between powers of 4 is decimated, for its method, its note and its cache key.
BETWEEN_DECIMATION = ("meshoptimizer", "simplifyWithAttributes", "original vertices locked", "normals",
                      tol.NORMAL_ATTRIBUTE_WEIGHT)


@functools.lru_cache(maxsize=1)
def _simplify_with_attributes():
    """meshopt_simplifyWithAttributes of the meshoptimizer package's library, bound with its C signature.

    The package's own simplify_with_attributes (0.2.30a0) declares no argtypes for that function, so ctypes
    refuses its float target_error ("Don't know how to convert parameter 13") and would pass the sizes as C ints;
    this binds the same symbol with meshoptimizer.h's signature (destination, indices, index_count, positions,
    vertex_count, positions stride, attributes, attributes stride, weights, attribute_count, vertex_lock,
    target_index_count, target_error, options, result_error), the one the package's wrapper passes."""
    import ctypes
    import inspect
    meshoptimizer = _import("meshoptimizer", "meshoptimizer")
    wrapper = getattr(meshoptimizer, "simplify_with_attributes", None)
    if wrapper is None or "vertex_lock" not in inspect.signature(wrapper).parameters:
        raise MeshError("levels between powers of 4 (x2.7) need meshoptimizer's simplify_with_attributes with "
                        "vertex_lock: pip install -U meshoptimizer")
    from meshoptimizer._loader import lib
    floats, uints, size = ctypes.POINTER(ctypes.c_float), ctypes.POINTER(ctypes.c_uint), ctypes.c_size_t
    signature = ctypes.CFUNCTYPE(size, uints, uints, size, floats, size, size, floats, size, floats, size,
                                 ctypes.POINTER(ctypes.c_ubyte), size, ctypes.c_float, ctypes.c_uint, floats)
    return signature(("meshopt_simplifyWithAttributes", lib))


def decimate_keeping_normals(positions, triangles, normals, target: int,
                             locked: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Edge collapse to about `target` triangles that keeps a subset of the vertices with their own normals.

    positions : (n, 3) float, model units; triangles : (m, 3) int; normals : (n, 3) float, unit
    locked : the first `locked` vertices stay (the original's, which subdivision puts first), default none
    meshoptimizer's simplifyWithAttributes returns indices into the vertices given, so every vertex kept keeps
    its position and normal exactly (none is recomputed: on a midpoint subdivision, which is piecewise flat,
    recomputed normals would be faceted). The normals are its attributes, weighted by
    tolerances.NORMAL_ATTRIBUTE_WEIGHT, so it keeps the vertices where the normal varies most. No error bound
    (tolerances.MESHOPT_TARGET_ERROR), borders not locked, vertices at one position with different normals
    collapse as seams. Returns (positions (k, 3) float32, triangles (m', 3) uint32, normals (k, 3) float32),
    the vertices no triangle uses dropped.
    """
    import ctypes
    p = np.ascontiguousarray(positions, dtype=np.float32)
    nrm = np.ascontiguousarray(normals, dtype=np.float32)
    indices = np.ascontiguousarray(triangles, dtype=np.uint32).reshape(-1)
    destination = np.empty_like(indices)
    weights = np.full(3, tol.NORMAL_ATTRIBUTE_WEIGHT, dtype=np.float32)
    lock = np.zeros(len(p), dtype=np.uint8)
    lock[:locked] = 1
    floats, uints = ctypes.POINTER(ctypes.c_float), ctypes.POINTER(ctypes.c_uint)
    count = _simplify_with_attributes()(
        destination.ctypes.data_as(uints), indices.ctypes.data_as(uints), indices.size, p.ctypes.data_as(floats),
        len(p), p.strides[0], nrm.ctypes.data_as(floats), nrm.strides[0], weights.ctypes.data_as(floats),
        len(weights), lock.ctypes.data_as(ctypes.POINTER(ctypes.c_ubyte)), 3 * int(target), tol.MESHOPT_TARGET_ERROR,
        0, None)
    used, inverse = np.unique(destination[:count], return_inverse=True)
    return p[used], inverse.reshape(-1, 3).astype(np.uint32), nrm[used]


def midpoint_subdivide(positions, triangles, normals) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Split every triangle into four at its edge midpoints; geometry unchanged, sampling four times finer.

    positions : (n, 3) float; triangles : (m, 3) int; normals : (n, 3) float, unit
    Each new vertex's normal is its two parents' normals averaged and renormalized, i.e. the direction that
    per-fragment interpolation sees there (where the parents are opposite, the first parent's normal).
    Returns (positions (n + e, 3) float32, triangles (4m, 3) uint32, normals (n + e, 3) float32), e edges.
    """
    p = np.asarray(positions, dtype=np.float64)
    nrm = np.asarray(normals, dtype=np.float64)
    t = np.asarray(triangles, dtype=np.int64)
    n, m = len(p), len(t)
    edges = np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1)
    unique, inverse = np.unique(edges[:, 0] * n + edges[:, 1], return_inverse=True)
    a, b = unique // n, unique % n
    mid_normal = nrm[a] + nrm[b]
    length = np.linalg.norm(mid_normal, axis=1, keepdims=True)
    mid_normal = np.where(length > tol.ZERO_NORMAL, mid_normal / np.maximum(length, tol.ZERO_NORMAL), nrm[a])
    mid = n + inverse.reshape(3, m).T  # columns: midpoints of edges 01, 12, 20
    m01, m12, m20 = mid[:, 0], mid[:, 1], mid[:, 2]
    v0, v1, v2 = t[:, 0], t[:, 1], t[:, 2]
    faces = np.concatenate([np.stack([v0, m01, m20], 1), np.stack([v1, m12, m01], 1),
                            np.stack([v2, m20, m12], 1), np.stack([m01, m12, m20], 1)])
    return (np.concatenate([p, (p[a] + p[b]) / 2]).astype(np.float32), faces.astype(np.uint32),
            np.concatenate([nrm, mid_normal]).astype(np.float32))


def loop_subdivide(positions, triangles) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One step of Loop subdivision (trimesh); the surface moves, so normals are recomputed."""
    from trimesh.remesh import subdivide_loop
    p, t = subdivide_loop(np.asarray(positions, dtype=np.float64), np.asarray(triangles, dtype=np.int64))
    return p.astype(np.float32), t.astype(np.uint32), vertex_normals(p, t)


def arealess_parts(model: Model) -> list[int]:
    """Indices of the parts with no triangle of non-zero area (all degenerate, or all vertices coincide)."""
    return [i for i, p in enumerate(model.parts) if not face_cross(p.positions, p.triangles)[1].any()]


def hausdorff(a: Model, b: Model, samples: int = 200_000) -> tuple[float, float]:
    """Symmetric Hausdorff distance between two models, (max, mean), as fractions of a's diagonal.

    pymeshlab samples one mesh and measures to the other; its default keeps only samples within 50% of the
    diagonal and is one-sided, so both directions are measured with maxdist set past the whole diagonal.
    Parts without area on either side (arealess_parts) are left out of both, part by part: pymeshlab crashes
    (SIGSEGV) sampling a mesh of no area. Where nothing with area is left, or a has no extent, (0.0, 0.0).
    """
    skip = set(arealess_parts(a)) | set(arealess_parts(b))
    keep = [i for i in range(len(a.parts)) if i not in skip]
    diagonal = a.diagonal
    if not keep or not diagonal > 0:
        return 0.0, 0.0
    if skip:
        a = Model(a.name, tuple(a.parts[i] for i in keep))
        b = Model(b.name, tuple(b.parts[i] for i in keep))
    return _hausdorff(a, b, diagonal, samples)


def _hausdorff(a: Model, b: Model, diagonal: float, samples: int) -> tuple[float, float]:
    import pymeshlab
    pa, ta, _ = a.merged()
    pb, tb, _ = b.merged()
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(pa.astype(np.float64), ta.astype(np.int32)))
    ms.add_mesh(pymeshlab.Mesh(pb.astype(np.float64), tb.astype(np.int32)))
    results = [ms.get_hausdorff_distance(sampledmesh=s, targetmesh=1 - s, samplevert=True, sampleface=True,
                                         samplenum=samples, maxdist=pymeshlab.PureValue(4.0 * diagonal))
               for s in (0, 1)]
    return (max(r["max"] for r in results) / diagonal, float(np.mean([r["mean"] for r in results])) / diagonal)


def _steps(fraction: float) -> int:
    """Subdivision steps of a level above 1: those of the power of 4 at or above it (x4 for 2.7, x16 for 5)."""
    return int(np.ceil(np.log(fraction) / np.log(4.0) - 1e-9))


def _between(fraction: float) -> bool:
    """Whether a level above 1 lies between powers of 4 (it is subdivided, then decimated)."""
    return fraction > 1 and abs(4.0 ** _steps(fraction) - fraction) > 1e-9 * fraction


def _subdivided_method(fraction: float, subdivision: str) -> str:
    """A level above 1's method: 'midpoint' at a power of 4, 'midpoint x4, then decimated to x2.7' between."""
    if not _between(fraction):
        return subdivision
    return f"{subdivision} x{4 ** _steps(fraction)}, then decimated to {level_label(fraction)}"


def level_label(fraction: float, digits: int = 6) -> str:
    """A requested level as a label: '2%', 'original', 'x4', 'x2.7' (to `digits` significant digits)."""
    if fraction == 1.0:
        return "original"
    return f"{fraction * 100:.{digits}g}%" if fraction < 1 else f"x{fraction:.{digits}g}"


def _budget(model: Model, fraction: float) -> list[int | None]:
    """Per-part triangle targets summing to about fraction * total; None keeps a part that is too small.

    Too small: under tolerances.MIN_PART_TRIANGLES at min(fraction, WHOLE_PART_FRACTION), so the same parts
    stay whole all along a ladder whose levels are at or above that fraction.
    """
    counts = np.array([p.triangle_count for p in model.parts], dtype=np.float64)
    total = fraction * counts.sum()
    small = counts * min(fraction, tol.WHOLE_PART_FRACTION) < tol.MIN_PART_TRIANGLES
    remaining = max(total - counts[small].sum(), 0.0)
    scale = remaining / counts[~small].sum() if (~small).any() else 0.0
    return [None if s else max(tol.MIN_PART_TRIANGLES, int(round(c * scale))) for c, s in zip(counts, small)]


def _stalled(achieved: int, target: int) -> bool:
    """Whether a part's decimation ended off its target by more than the tolerances allow."""
    return abs(achieved - target) > max(tol.PART_STALL_REL * target, tol.PART_STALL_ABS)


def _decimate_part(positions, triangles, target: int, method: str, fallback: str | None):
    """Decimate one welded part with `method`; where it stalls, with `fallback` too, keeping the closer result.

    Returns (positions (k, 3) float, triangles (m, 3) int, fell_back bool).
    """
    p, t = _DECIMATE[method](positions, triangles, target)
    if fallback is None or not _stalled(len(t), target):
        return p, t, False
    p2, t2 = _DECIMATE[fallback](positions, triangles, target)
    if len(t2) and abs(len(t2) - target) < abs(len(t) - target):
        return p2, t2, True
    return p, t, False


def _decimated(model: Model, fraction: float, method: str, fallback: str | None) -> tuple[list[Part], int, int]:
    """Each part welded and decimated to its budget: (parts, parts kept whole, parts that fell back)."""
    parts, kept, fell_back = [], 0, 0
    for part, target in zip(model.parts, _budget(model, fraction)):
        if target is None or target >= part.triangle_count:
            parts.append(part)
            kept += target is None
            continue
        p, t = weld(part.positions, part.triangles)
        if len(t) > target:
            p, t, fell = _decimate_part(p, t, target, method, fallback)
            fell_back += fell
        if len(t) == 0:
            parts.append(part)
            kept += 1
            continue
        p, t = compact(p, t)
        parts.append(Part(part.name, p, t, vertex_normals(p, t), part.material))
    return parts, kept, fell_back


def _subdivided(model: Model, fraction: float, method: str) -> list[Part]:
    """Each part subdivided to the power of 4 at or above `fraction` (_steps); between powers, decimated to its
    share of `fraction` keeping the original's vertices and the subdivided normals of every vertex that stays
    (decimate_keeping_normals): the level is the original and the midpoints that matter most."""
    parts = []
    for part in model.parts:
        p, t, n = part.positions, part.triangles, part.normals
        for _ in range(_steps(fraction)):
            p, t, n = midpoint_subdivide(p, t, n) if method == "midpoint" else loop_subdivide(p, t)
        target = int(round(fraction * part.triangle_count))
        if _between(fraction) and target < len(t):
            p, t, n = decimate_keeping_normals(p, t, n, target, locked=part.vertex_count)
        parts.append(Part(part.name, p, t, n, part.material))
    return parts


def _target_note(model: Model, level: Level, fallback: str | None) -> str:
    """Which parts fell back, and where the level is off its request by more than LOD_TARGET_REL, why."""
    reasons = []
    if level.fallback_parts:
        reasons.append(f"{level.fallback_parts} part(s) stalled with {level.method} and fell back to "
                       f"{level.fallback_method}")
    if level.fraction == 1 or level.off_target <= tol.LOD_TARGET_REL:
        return "; ".join(reasons)
    if level.fraction > 1:  # between powers of 4: the decimation of the subdivided level stopped short
        reasons.append(f"asked for {level_label(level.fraction)} ({level.requested_triangles} triangles), labelled "
                       f"by what it reached; {BETWEEN_DECIMATION[0]} stopped at {level.achieved_triangles} triangles "
                       f"decimating {level.method.split(',')[0]}")
        return "; ".join(reasons)
    budget = _budget(model, level.fraction)
    whole = sum(p.triangle_count for p, t in zip(model.parts, budget) if t is None)
    floor = whole + sum(min(t, p.triangle_count) for p, t in zip(model.parts, budget) if t is not None)
    reasons.append(f"asked for {level_label(level.fraction)} ({level.requested_triangles} triangles), labelled by "
                   f"what it reached")
    if level.kept_parts:
        reasons.append(f"{level.kept_parts} part(s) kept whole ({whole} triangles)")
    if floor > (1 + tol.LOD_TARGET_REL) * level.requested_triangles:
        reasons.append(f"the floor is {floor} triangles: parts under {tol.MIN_PART_TRIANGLES} triangles at "
                       f"{level_label(min(level.fraction, tol.WHOLE_PART_FRACTION))} are kept whole and no other part "
                       f"goes below {tol.MIN_PART_TRIANGLES}")
        return "; ".join(reasons)
    reasons.append(f"{level.method} stopped at {level.achieved_triangles} triangles")
    if level.method == "fast-simplification":
        reasons.append("fast-simplification does not collapse open boundary edges")
    reasons.append(f"the fallback to {fallback} got no closer" if fallback else
                   "no fallback was used; the default method with its fallback gets closer")
    return "; ".join(reasons)


def _build_level(model: Model, fraction: float, method: str, fallback: str | None, subdivision: str) -> Level:
    """Make one level (decimated, the original, or subdivided), measure its error and say what it missed."""
    start = time.perf_counter()
    kept = fell_back = 0
    if fraction < 1:
        parts, kept, fell_back = _decimated(model, fraction, method, fallback)
    elif fraction > 1:
        parts = _subdivided(model, fraction, subdivision)
    else:
        parts = list(model.parts)
    made = Model(model.name, tuple(parts), model.diagnostics, model.origin, model.scale)
    seconds = time.perf_counter() - start
    h_max, h_mean = (0.0, 0.0) if fraction == 1.0 else hausdorff(model, made)
    used = "original" if fraction == 1.0 else (method if fraction < 1 else _subdivided_method(fraction, subdivision))
    level = Level(level_label(fraction), fraction, made, used, int(round(fraction * model.triangle_count)),
                  made.triangle_count, seconds, h_max, h_mean, kept, "", fell_back,
                  fallback if fell_back else "")
    label = level.label
    if fraction != 1.0 and level.off_target > tol.LOD_TARGET_REL:
        label = _reached_label(level, model.triangle_count)
    note = _target_note(model, level, fallback)
    skipped = sorted(set(arealess_parts(model)) | set(arealess_parts(made))) if fraction != 1.0 else []
    if skipped:
        note = "; ".join(filter(None, [note, f"hausdorff leaves out {len(skipped)} part(s) with no area (every "
                                             f"triangle degenerate): {name_list(model.parts[i].name for i in skipped)}"]))
    return dataclasses.replace(level, label=label, note=note)


def _check_monotone(levels: list[Level]) -> list[Level]:
    """The levels, with a note on each decimated level further from the original than a coarser one."""
    out = []
    for i, level in enumerate(levels):
        closer = [c for c in levels[:i] if c.fraction < 1 and c.hausdorff_max < level.hausdorff_max]
        if level.fraction < 1 and closer:
            c = min(closer, key=lambda lv: lv.hausdorff_max)
            text = (f"hausdorff_max {level.hausdorff_max:.2e} is larger than the coarser {c.label} level's "
                    f"{c.hausdorff_max:.2e}")
            if c.kept_parts > level.kept_parts:
                text += (f" (that level keeps {c.kept_parts - level.kept_parts} more small part(s) whole, which "
                         "this one decimates)")
            level = dataclasses.replace(level, note="; ".join(filter(None, [level.note, text])))
        out.append(level)
    return out


def _reached_label(level: Level, original: int, digits: int = 2) -> str:
    """The label of a level by the fraction it reached, to `digits` significant digits: '3.1%', 'x2.6'."""
    ratio = level.achieved_triangles / max(original, 1)
    return f"{float(f'{100 * ratio:.{digits}g}'):g}%" if level.fraction < 1 else f"x{float(f'{ratio:.{digits}g}'):g}"


def _words(labels: list[str]) -> str:
    """'5% and 25%', '5%, 25% and original'."""
    return labels[0] if len(labels) == 1 else f"{', '.join(labels[:-1])} and {labels[-1]}"


def _kept_once(model: Model, same: list[Level]) -> Level:
    """One level for levels that came out the same, the original where it is one of them (the ladder's point of
    reference), else the first (the coarsest asked for): its note names the others, and a warning names all."""
    kept = next((lv for lv in same if lv.fraction == 1.0), same[0])
    asked = [level_label(lv.fraction) for lv in same]
    held = (f"all {kept.achieved_triangles:,} triangles" if kept.achieved_triangles == model.triangle_count
            else f"the same {kept.achieved_triangles:,} triangles")
    both = "both" if len(same) == 2 else "all"
    warnings.warn(f"levels {_words(asked)} of model {model.name!r} {both} hold {held}: kept once, as {kept.label}",
                  MeshWarning, stacklevel=4)
    others = [level_label(lv.fraction) for lv in same if lv is not kept]
    note = f"also asked for as {_words(others)}, which came out the same"
    return dataclasses.replace(kept, note="; ".join(filter(None, [kept.note, note])))


def _distinct(model: Model, levels: list[Level]) -> list[Level]:
    """The levels with those that came out the same kept once (_kept_once), and no two sharing a label.

    The same: one mesh (content hash), as levels below 1 whose parts are all kept whole are (the original's own
    mesh: kept once, as the original, which the answer compares every level with), or one label and one
    triangle count below or above the original. Levels of different counts that share a label (both labelled by
    what they reached, to 2 digits) are labelled to more digits until they differ."""
    def same(a: Level, b: Level) -> bool:  # one mesh has one triangle count: the hash is read only where they agree
        one_mesh = a.model.triangle_count == b.model.triangle_count and a.model.content_hash == b.model.content_hash
        return one_mesh or (
            1.0 not in (a.fraction, b.fraction) and (a.label, a.achieved_triangles) == (b.label, b.achieved_triangles))
    groups: dict = {}
    for level in levels:
        key = next((k for k, g in groups.items() if same(g[0], level)), None)
        groups.setdefault(level if key is None else key, []).append(level)
    out = [group[0] if len(group) == 1 else _kept_once(model, group) for group in groups.values()]
    requested = [lv.label == level_label(lv.fraction) for lv in out]
    for digits in range(3, 18):  # 17 significant digits tell any two float64 apart
        labels = [lv.label for lv in out]
        for i in [i for i, lv in enumerate(out) if labels.count(lv.label) > 1]:
            lv = out[i]
            more = (level_label(lv.fraction, max(digits, 6)) if requested[i]
                    else _reached_label(lv, model.triangle_count, digits))
            out[i] = dataclasses.replace(lv, label=more)
    return out


_META = tuple(f.name for f in dataclasses.fields(Level) if f.name != "model")


def _save(path, level: Level) -> None:
    meta = {k: getattr(level, k) for k in _META}
    arrays = {}
    for i, p in enumerate(level.model.parts):
        arrays[f"p{i}"], arrays[f"t{i}"], arrays[f"n{i}"] = p.positions, p.triangles, p.normals
    cache.save_arrays(path, meta, arrays)


def _load(path, model: Model) -> Level | None:
    """The level stored at path, or None when absent or broken (then with a warning naming the file)."""
    loaded = cache.load_arrays(path)
    if loaded is None:
        return None
    meta, arrays = loaded
    try:
        parts = tuple(Part(p.name, arrays[f"p{i}"], arrays[f"t{i}"], arrays[f"n{i}"], p.material)
                      for i, p in enumerate(model.parts))
        return Level(model=Model(model.name, parts, model.diagnostics, model.origin, model.scale), **meta)
    except (KeyError, TypeError, ValueError) as e:  # MeshError is a ValueError
        cache.broken(path, e)
        return None


def _check_levels(targets) -> list[float]:
    out = []
    for f in targets:
        if isinstance(f, bool):
            raise MeshError(f"LOD level {f!r} is not a number; give fractions of the original such as 0.1 or 4")
        try:
            f = float(f)
        except (TypeError, ValueError, OverflowError):
            raise MeshError(f"LOD level {str(f)[:40]!r} is not a number; give fractions of the original such as "
                            "0.1 or 4") from None
        if not np.isfinite(f):
            raise MeshError(f"LOD level {f} is not a finite number; give fractions of the original such as 0.1 "
                            "or 4")
        if not 0.0 < f:
            raise MeshError(f"LOD level {f} must be > 0 (a fraction of the original triangle count)")
        out.append(f)
    if not out:
        raise MeshError("no LOD level given; give fractions of the original triangle count such as 0.05,0.25,1,4")
    repeats = sorted({f for f in out if out.count(f) > 1})
    if repeats:  # e.g. "5%,0.05": a label and a fraction of one level
        warnings.warn(f"a level given more than once runs once: {', '.join(f'{f:g}' for f in repeats)}",
                      MeshWarning, stacklevel=3)
    return sorted(set(out))


@dataclass(frozen=True)
class Recipe:
    """How the levels of a ladder are made: below the original decimated with `method` (one of DECIMATORS),
    where it stalls on a part with FALLBACK[method] too, keeping the closer result (counted in
    Level.fallback_parts; `fallback` False keeps the method's own), and above it subdivided with `subdivision`
    (one of SUBDIVIDERS)."""

    method: str = DEFAULT_METHOD
    fallback: bool = True
    subdivision: str = "midpoint"


def lod_ladder(model: Model, levels=DEFAULT_LEVELS, *, recipe: Recipe = Recipe(), use_cache: bool = True,
               progress=None) -> list[Level]:
    """Levels of `model` from coarse to fine, one per fraction of its triangle count in `levels`.

    levels : fractions; below 1 weld each part's coincident vertices and decimate it (recipe.method, with its
      fallback unless recipe.fallback is False), 1 is the original, above 1 subdivide (recipe.subdivision) to
      the power of 4 at or above the level, and between powers of 4 (x2.7) decimate that to the level keeping
      the normals of the vertices that stay (decimate_keeping_normals). After decimation below 1 and Loop
      subdivision normals are recomputed; after midpoint subdivision they are interpolated (midpoint_subdivide).
      Levels that come out the same are kept once, with a warning, and no two levels share a label.
    use_cache : reuse levels stored on disk under the model's content hash and these parameters.
    progress(i, n, label) : called after each level.
    Subdivided levels over limits.MAX_TRIANGLES, or that would not fit in free memory together
    (limits.check_ladder), are refused before any level is made.
    A decimated level further from the original (hausdorff_max) than a coarser one says so in its note.
    """
    method, subdivision = recipe.method, recipe.subdivision
    if method not in DECIMATORS:
        raise MeshError(f"unknown decimation method {method!r}; choose one of {', '.join(DECIMATORS)}")
    if subdivision not in SUBDIVIDERS:
        raise MeshError(f"unknown subdivision {subdivision!r}; choose one of {', '.join(SUBDIVIDERS)}")
    fractions = _check_levels(levels)
    subdivided = [f for f in fractions if f > 1]
    limits.check_ladder(f"model {model.name!r} at LOD level(s) {', '.join(level_label(f) for f in subdivided)}",
                        model.triangle_count, max(p.triangle_count for p in model.parts),
                        [_steps(f) for f in subdivided], subdivision)
    to = FALLBACK.get(method) if recipe.fallback else None
    levels = []
    for i, fraction in enumerate(fractions, 1):
        used = ("original", None) if fraction == 1.0 else ((method, to) if fraction < 1 else (subdivision, None))
        used += BETWEEN_DECIMATION if _between(fraction) else ()
        name = cache.key("lod", _LOD_VERSION, model.content_hash, fraction, *used)
        entry = cache.cache_dir() / "lod" / f"{name}.npz"
        level = _load(entry, model) if use_cache else None
        if level is None:
            level = _build_level(model, fraction, method, to, subdivision)
            if use_cache:
                cache.save_or_warn(entry, lambda at, made=level: _save(at, made))
        levels.append(level)
        if progress is not None:
            progress(i, len(fractions), level.label)
    return _check_monotone(_distinct(model, levels))
