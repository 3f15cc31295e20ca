"""The LOD ladder: decimation below the original, subdivision above it, with each level's achieved error."""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from . import cache
from . import tolerances as tol
from .model import Material, MeshError, Model, Part
from .normals import vertex_normals

DECIMATORS = ("fast-simplification", "pymeshlab")
SUBDIVIDERS = ("midpoint", "loop")

#: The default ladder, as fractions of the original triangle count: four decimations, the original, and one
#: and two midpoint subdivisions (each multiplies the count by 4).
DEFAULT_TARGETS = (0.02, 0.05, 0.15, 0.4, 1.0, 4.0, 16.0)

_LOD_VERSION = 1


@dataclass(frozen=True, eq=False)
class Level:
    """One rung of the ladder: a Model with the original's parts and materials, and how it was made.

    fraction : requested triangles / original triangles
    hausdorff_max, hausdorff_mean : symmetric Hausdorff distance to the original, as a fraction of the
      original's bounding-box diagonal (max of the two one-sided values; mean of the two one-sided means)
    kept_parts : parts too small to reach the target, kept whole
    note : why the achieved count is more than 10% off the request, or ''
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

    @property
    def vertices(self) -> int:
        return self.model.vertex_count

    @property
    def off_target(self) -> float:
        """Relative difference of the achieved from the requested triangle count."""
        return abs(self.achieved_triangles - self.requested_triangles) / max(self.requested_triangles, 1)


def decimate_fast_simplification(positions, triangles, target: int) -> tuple[np.ndarray, np.ndarray]:
    """Quadric decimation with fast-simplification to about `target` triangles. Arrays in, arrays out."""
    import fast_simplification
    reduction = 1.0 - target / len(triangles)
    points, faces = fast_simplification.simplify(np.asarray(positions, dtype=np.float32),
                                                 np.asarray(triangles, dtype=np.int64), reduction)
    return points, faces


def decimate_pymeshlab(positions, triangles, target: int) -> tuple[np.ndarray, np.ndarray]:
    """Quadric edge collapse with pymeshlab to `target` triangles, keeping normals from flipping."""
    import pymeshlab
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(np.asarray(positions, dtype=np.float64), np.asarray(triangles, dtype=np.int32)))
    ms.meshing_decimation_quadric_edge_collapse(targetfacenum=int(target), preservenormal=True, qualitythr=0.3)
    m = ms.current_mesh()
    return m.vertex_matrix(), m.face_matrix()


_DECIMATE = {"fast-simplification": decimate_fast_simplification, "pymeshlab": decimate_pymeshlab}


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


def hausdorff(a: Model, b: Model, samples: int = 200_000) -> tuple[float, float]:
    """Symmetric Hausdorff distance between two models, (max, mean), as fractions of a's diagonal.

    pymeshlab samples one mesh and measures to the other; its default keeps only samples within 50% of the
    diagonal and is one-sided, so both directions are measured with maxdist set past the whole diagonal.
    """
    import pymeshlab
    pa, ta, _ = a.merged()
    pb, tb, _ = b.merged()
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(pa.astype(np.float64), ta.astype(np.int32)))
    ms.add_mesh(pymeshlab.Mesh(pb.astype(np.float64), tb.astype(np.int32)))
    diagonal = a.diagonal
    results = [ms.get_hausdorff_distance(sampledmesh=s, targetmesh=1 - s, samplevert=True, sampleface=True,
                                         samplenum=samples, maxdist=pymeshlab.PureValue(4.0 * diagonal))
               for s in (0, 1)]
    return (max(r["max"] for r in results) / diagonal, float(np.mean([r["mean"] for r in results])) / diagonal)


def _label(fraction: float) -> str:
    if fraction == 1.0:
        return "original"
    return f"{fraction * 100:g}%" if fraction < 1 else f"x{fraction:g}"


def _budget(model: Model, fraction: float) -> list[int | None]:
    """Per-part triangle targets summing to about fraction * total; None keeps a part that is too small."""
    counts = np.array([p.triangle_count for p in model.parts], dtype=np.float64)
    total = fraction * counts.sum()
    small = counts * fraction < tol.MIN_PART_TRIANGLES
    remaining = max(total - counts[small].sum(), 0.0)
    scale = remaining / counts[~small].sum() if (~small).any() else 0.0
    return [None if s else max(tol.MIN_PART_TRIANGLES, int(round(c * scale))) for c, s in zip(counts, small)]


def _decimated(model: Model, fraction: float, method: str) -> tuple[list[Part], int]:
    parts, kept = [], 0
    for part, target in zip(model.parts, _budget(model, fraction)):
        if target is None or target >= part.triangle_count:
            parts.append(part)
            kept += target is None
            continue
        p, t = _DECIMATE[method](part.positions, part.triangles, target)
        if len(t) == 0:
            parts.append(part)
            kept += 1
            continue
        parts.append(Part(part.name, p, t, vertex_normals(p, t), part.material))
    return parts, kept


def _subdivided(model: Model, steps: int, method: str) -> list[Part]:
    parts = []
    for part in model.parts:
        p, t, n = part.positions, part.triangles, part.normals
        for _ in range(steps):
            p, t, n = midpoint_subdivide(p, t, n) if method == "midpoint" else loop_subdivide(p, t)
        parts.append(Part(part.name, p, t, n, part.material))
    return parts


def _save(path, level: Level) -> None:
    meta = {k: getattr(level, k) for k in ("label", "fraction", "method", "requested_triangles",
                                            "achieved_triangles", "seconds", "hausdorff_max", "hausdorff_mean",
                                            "kept_parts", "note")}
    arrays = {}
    for i, p in enumerate(level.model.parts):
        arrays[f"p{i}"], arrays[f"t{i}"], arrays[f"n{i}"] = p.positions, p.triangles, p.normals
    cache.save_arrays(path, meta, arrays)


def _load(path, model: Model) -> Level | None:
    loaded = cache.load_arrays(path)
    if loaded is None:
        return None
    meta, arrays = loaded
    parts = tuple(Part(p.name, arrays[f"p{i}"], arrays[f"t{i}"], arrays[f"n{i}"], p.material)
                  for i, p in enumerate(model.parts))
    return Level(model=Model(model.name, parts, model.diagnostics), **meta)


def _check_targets(targets) -> list[float]:
    out = []
    for f in targets:
        try:
            f = float(f)
        except (TypeError, ValueError):
            raise MeshError(f"LOD target {f!r} is not a number; give fractions of the original such as 0.1 or 4")
        if not 0.0 < f:
            raise MeshError(f"LOD target {f} must be > 0 (a fraction of the original triangle count)")
        if f > 1.0:
            steps = np.log(f) / np.log(4.0)
            if abs(steps - round(steps)) > 1e-9:
                raise MeshError(f"LOD target {f:g}: above 1 each subdivision multiplies triangles by 4, so give "
                                "4, 16 or 64")
        out.append(f)
    return sorted(set(out))


def lod_ladder(model: Model, targets=DEFAULT_TARGETS, *, method: str = "fast-simplification",
               subdivision: str = "midpoint", use_cache: bool = True, progress=None) -> list[Level]:
    """Levels of `model` from coarse to fine, one per target fraction of its triangle count.

    targets : fractions; below 1 decimate with `method` (one of DECIMATORS), 1 is the original, above 1 must be
      powers of 4 and subdivide with `subdivision` (one of SUBDIVIDERS). After decimation and Loop subdivision
      normals are recomputed; after midpoint subdivision they are interpolated (see midpoint_subdivide).
    use_cache : reuse levels stored on disk under the model's content hash and these parameters.
    progress(i, n, label) : called after each level.
    """
    if method not in DECIMATORS:
        raise MeshError(f"unknown decimation method {method!r}; choose one of {', '.join(DECIMATORS)}")
    if subdivision not in SUBDIVIDERS:
        raise MeshError(f"unknown subdivision {subdivision!r}; choose one of {', '.join(SUBDIVIDERS)}")
    fractions = _check_targets(targets)
    levels = []
    for i, fraction in enumerate(fractions, 1):
        label = _label(fraction)
        used = "original" if fraction == 1.0 else (method if fraction < 1 else subdivision)
        entry = cache.cache_dir() / "lod" / f"{cache.key('lod', _LOD_VERSION, model.content_hash, fraction, used)}.npz"
        level = _load(entry, model) if use_cache else None
        if level is None:
            start = time.perf_counter()
            kept = 0
            if fraction < 1:
                parts, kept = _decimated(model, fraction, method)
            elif fraction > 1:
                parts = _subdivided(model, int(round(np.log(fraction) / np.log(4.0))), subdivision)
            else:
                parts = list(model.parts)
            made = Model(model.name, tuple(parts), model.diagnostics)
            seconds = time.perf_counter() - start
            h_max, h_mean = (0.0, 0.0) if fraction == 1.0 else hausdorff(model, made)
            requested = int(round(fraction * model.triangle_count))
            level = Level(label, fraction, made, used, requested, made.triangle_count, seconds, h_max, h_mean,
                          kept, "")
            if level.off_target > 0.10:
                reasons = []
                if kept:
                    small = sum(p.triangle_count for p, t in zip(model.parts, _budget(model, fraction)) if t is None)
                    reasons.append(f"{kept} small part(s) kept whole ({small} triangles)")
                if fraction < 1 and method == "fast-simplification":
                    reasons.append(f"fast-simplification stopped at {made.triangle_count} triangles: it does not "
                                   "collapse open boundary edges; --method pymeshlab gets closer")
                elif fraction < 1:
                    reasons.append(f"{method} stopped at {made.triangle_count} triangles")
                object.__setattr__(level, "note", "; ".join(reasons))
            if use_cache:
                _save(entry, level)
        levels.append(level)
        if progress is not None:
            progress(i, len(fractions), label)
    return levels
