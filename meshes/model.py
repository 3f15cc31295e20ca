"""Model types: Material, Part and Model, frozen dataclasses over read-only numpy arrays."""
from __future__ import annotations

import hashlib
from dataclasses import dataclass, field

import numpy as np


class MeshError(ValueError):
    """Bad mesh input. The message names the file or part, the field, and the fix."""


def _readonly(array: np.ndarray, dtype, shape_tail: tuple, what: str) -> np.ndarray:
    """Return a C-contiguous read-only copy of `array` as `dtype`, checking its trailing shape."""
    a = np.asarray(array)
    if a.ndim != 1 + len(shape_tail) or a.shape[1:] != shape_tail:
        raise MeshError(f"{what}: expected shape (n, {', '.join(map(str, shape_tail))}), got {a.shape}")
    out = np.array(a, dtype=dtype, order="C", copy=True)
    out.setflags(write=False)
    return out


@dataclass(frozen=True)
class Material:
    """Phong material of the lab: ambient, diffuse and specular reflectance, exponent and opacity.

    ka, kd, ks : (3,) float, each in [0, 1] (values above 1 are allowed, they brighten)
    ns : float >= 0, specular exponent (0 makes the specular term constant, see shading/glsl/lighting.glsl)
    opacity : float in [0, 1], 1 is opaque
    """

    name: str
    ka: tuple[float, float, float] = (0.0, 0.0, 0.0)
    kd: tuple[float, float, float] = (0.8, 0.8, 0.8)
    ks: tuple[float, float, float] = (0.0, 0.0, 0.0)
    ns: float = 1.0
    opacity: float = 1.0

    def __post_init__(self):
        for key in ("ka", "kd", "ks"):
            value = getattr(self, key)
            try:
                triple = tuple(float(v) for v in value)
            except (TypeError, ValueError):
                raise MeshError(f"material {self.name!r}: field {key!r} must be 3 numbers, got {value!r}") from None
            if len(triple) != 3 or not all(np.isfinite(triple)) or min(triple) < 0:
                raise MeshError(f"material {self.name!r}: field {key!r} must be 3 finite numbers >= 0, got {value!r}")
            object.__setattr__(self, key, triple)
        for key, low, high in (("ns", 0.0, np.inf), ("opacity", 0.0, 1.0)):
            value = getattr(self, key)
            try:
                number = float(value)
            except (TypeError, ValueError):
                raise MeshError(f"material {self.name!r}: field {key!r} must be a number, got {value!r}") from None
            if not (low <= number <= high) or not np.isfinite(number):
                raise MeshError(f"material {self.name!r}: field {key!r} must be in [{low}, {high}], got {value!r}")
            object.__setattr__(self, key, number)

    @property
    def key(self) -> tuple:
        """The values that make two materials the same, whatever their names."""
        return (self.ka, self.kd, self.ks, self.ns, self.opacity)

    @property
    def translucent(self) -> bool:
        return self.opacity < 1.0


@dataclass(frozen=True, eq=False)
class Part:
    """One mesh with one material.

    positions : (n, 3) float32, model units
    triangles : (m, 3) uint32, indices into positions
    normals : (n, 3) float32, unit length
    """

    name: str
    positions: np.ndarray
    triangles: np.ndarray
    normals: np.ndarray
    material: Material

    def __post_init__(self):
        what = f"part {self.name!r}"
        positions = _readonly(self.positions, np.float32, (3,), f"{what}: field 'positions'")
        normals = _readonly(self.normals, np.float32, (3,), f"{what}: field 'normals'")
        tri = np.asarray(self.triangles)
        if tri.size and tri.dtype.kind not in "iu":
            raise MeshError(f"{what}: field 'triangles' must hold integers, got dtype {tri.dtype}")
        if tri.size and tri.min() < 0:
            raise MeshError(f"{what}: field 'triangles' has a negative index {int(tri.min())}")
        triangles = _readonly(tri.reshape(-1, 3) if tri.size == 0 else tri, np.uint32, (3,), f"{what}: field 'triangles'")
        if len(normals) != len(positions):
            raise MeshError(f"{what}: {len(normals)} normals for {len(positions)} positions; pass one normal a vertex")
        if triangles.size and int(triangles.max()) >= len(positions):
            raise MeshError(
                f"{what}: field 'triangles' has index {int(triangles.max())} but only {len(positions)} positions"
            )
        if not np.isfinite(positions).all():
            raise MeshError(f"{what}: field 'positions' holds NaN or inf")
        if not np.isfinite(normals).all():
            raise MeshError(f"{what}: field 'normals' holds NaN or inf")
        object.__setattr__(self, "positions", positions)
        object.__setattr__(self, "normals", normals)
        object.__setattr__(self, "triangles", triangles)

    @property
    def vertex_count(self) -> int:
        return len(self.positions)

    @property
    def triangle_count(self) -> int:
        return len(self.triangles)


@dataclass(frozen=True)
class Diagnostics:
    """What loading and normal computation noticed: counted, not fatal."""

    isolated_vertices: int = 0      # vertices with no valid triangle; they got tolerances.FALLBACK_NORMAL
    degenerate_triangles: int = 0   # zero-area triangles, skipped when summing normals
    skipped_parts: tuple[str, ...] = ()   # empty or triangle-less parts, with the reason
    numbering_gaps: tuple[int, ...] = ()  # missing part numbers in a partN.json series


@dataclass(frozen=True, eq=False)
class Model:
    """A named set of parts. bounds : (2, 3) float64, min and max corner; content_hash : hex sha256."""

    name: str
    parts: tuple[Part, ...]
    diagnostics: Diagnostics = field(default_factory=Diagnostics)
    bounds: np.ndarray = field(init=False)
    content_hash: str = field(init=False)

    def __post_init__(self):
        parts = tuple(self.parts)
        if not parts:
            raise MeshError(f"model {self.name!r}: no parts; give at least one part with triangles")
        object.__setattr__(self, "parts", parts)
        lo = np.min([p.positions.min(axis=0) for p in parts if p.vertex_count], axis=0).astype(np.float64)
        hi = np.max([p.positions.max(axis=0) for p in parts if p.vertex_count], axis=0).astype(np.float64)
        bounds = np.stack([lo, hi])
        bounds.setflags(write=False)
        object.__setattr__(self, "bounds", bounds)
        digest = hashlib.sha256()
        for p in parts:
            digest.update(p.name.encode())
            digest.update(repr(p.material.key).encode())
            for a in (p.positions, p.triangles, p.normals):
                digest.update(a.tobytes())
        object.__setattr__(self, "content_hash", digest.hexdigest())

    @property
    def vertex_count(self) -> int:
        return sum(p.vertex_count for p in self.parts)

    @property
    def triangle_count(self) -> int:
        return sum(p.triangle_count for p in self.parts)

    @property
    def diagonal(self) -> float:
        return float(np.linalg.norm(self.bounds[1] - self.bounds[0]))

    @property
    def materials(self) -> tuple[Material, ...]:
        """Distinct materials (by value), in order of first use."""
        seen: dict[tuple, Material] = {}
        for p in self.parts:
            seen.setdefault(p.material.key, p.material)
        return tuple(seen.values())

    def merged(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """All parts as one mesh: (positions (n,3) float32, triangles (m,3) uint32, normals (n,3) float32)."""
        offsets = np.cumsum([0] + [p.vertex_count for p in self.parts])
        positions = np.concatenate([p.positions for p in self.parts])
        normals = np.concatenate([p.normals for p in self.parts])
        triangles = np.concatenate([p.triangles + np.uint32(o) for p, o in zip(self.parts, offsets)])
        return positions, triangles, normals
