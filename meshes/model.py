"""Model types: Material, Part and Model, frozen dataclasses over read-only numpy arrays."""
from __future__ import annotations

import hashlib
import warnings
from dataclasses import dataclass, field
from functools import cached_property
from typing import NamedTuple

import numpy as np

from bench.results.files import ShadebenchError

from . import tolerances as tol


class MeshError(ShadebenchError):
    """Bad mesh input. The message names the file or part, the field, and the fix."""


class MeshWarning(UserWarning):
    """A part or entry that was skipped, or data that was repaired; the message names it.

    kind and subject (optional) let a loader group many warnings of one kind into one line: kind says what
    happened ("has no triangles, skipped"), subject what it happened to (a part or entry name).
    """

    def __init__(self, message: str, kind: str = "", subject: str = ""):
        super().__init__(message)
        self.kind, self.subject = kind, subject


def _readonly(array: np.ndarray, dtype, shape_tail: tuple, what: str) -> np.ndarray:
    """Return a C-contiguous read-only copy of `array` as `dtype`, checking its trailing shape (the array itself
    where it is one already, over bytes nothing can change: a cache entry's)."""
    a = np.asarray(array)
    if a.ndim != 1 + len(shape_tail) or a.shape[1:] != shape_tail:
        raise MeshError(f"{what}: expected shape (n, {', '.join(map(str, shape_tail))}), got {a.shape}")
    if a.dtype == dtype and a.flags.c_contiguous and _over_bytes(a):
        return a  # it cannot change: no copy
    out = np.array(a, dtype=dtype, order="C", copy=True)
    out.setflags(write=False)
    return out


def _over_bytes(a: np.ndarray) -> bool:
    """Whether a is a read-only view of a bytes object's memory (as meshes.cache reads an entry), which nothing
    can write to."""
    base = a
    while isinstance(base, np.ndarray):
        base = base.base
    return isinstance(base, bytes) and not a.flags.writeable


def extremes(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(a.min(axis=0), a.max(axis=0)) of a (n, k), taken column by column: numpy reduces each strided column much
    faster than the long axis of an (n, 3) array."""
    lo = np.array([a[:, j].min() for j in range(a.shape[1])], dtype=a.dtype)
    return lo, np.array([a[:, j].max() for j in range(a.shape[1])], dtype=a.dtype)


def norm3(v: np.ndarray) -> np.ndarray:
    """np.linalg.norm(v, axis=-1) of 3-vectors v (..., 3), written out: numpy's reduction adds a short last axis
    in turn, so this is the same sum in the same order (bit for bit), without the reduction's overhead."""
    return np.sqrt((v[..., 0] * v[..., 0] + v[..., 1] * v[..., 1]) + v[..., 2] * v[..., 2])


def mean3(corners: np.ndarray) -> np.ndarray:
    """corners.mean(axis=1) of triangles' corners (m, 3, 3), written out: the same sum in the same order and the
    same division, without the overhead of numpy's reduction over a short middle axis."""
    return (corners[:, 0] + corners[:, 1] + corners[:, 2]) / 3


def _short(value) -> str:
    """repr(value), cut at 40 characters (a 400-digit number is shown by its first digits and its length)."""
    text = repr(value)
    return text if len(text) <= 40 else f"{text[:30]}... ({len(text)} characters)"


def _real(value) -> float:
    """A number as float; a string ("32"), bytes or a boolean is not one (float() would take them)."""
    if isinstance(value, (str, bytes, bool, np.bool_)):
        raise TypeError(f"{type(value).__name__} is not a number")
    return float(value)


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
                triple = tuple(_real(v) for v in value)
            except (TypeError, ValueError, OverflowError):
                raise MeshError(f"material {self.name!r}: field {key!r} must be 3 numbers, got "
                                f"{_short(value)}") from None
            if len(triple) != 3 or not all(np.isfinite(triple)) or min(triple) < 0:
                raise MeshError(f"material {self.name!r}: field {key!r} must be 3 finite numbers >= 0, got "
                                f"{_short(value)}")
            object.__setattr__(self, key, triple)
        for key, low, high in (("ns", 0.0, np.inf), ("opacity", 0.0, 1.0)):
            value = getattr(self, key)
            try:
                number = _real(value)
            except OverflowError:
                raise MeshError(f"material {self.name!r}: field {key!r} is {_short(value)}, a number too large for "
                                "float64") from None
            except (TypeError, ValueError):
                raise MeshError(f"material {self.name!r}: field {key!r} must be a number, got "
                                f"{_short(value)}") from None
            if not (low <= number <= high) or not np.isfinite(number):
                raise MeshError(f"material {self.name!r}: field {key!r} must be in [{low}, {high}], got "
                                f"{_short(value)}")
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
        if tri.size and tri.dtype.kind == "i" and tri.min() < 0:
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
    """A named set of parts.

    bounds : (2, 3) float64, min and max corner of the positions; content_hash : hex sha256
    origin : (3,) float64 and scale : float > 0, how the positions map back to the file's units:
      source = positions * scale + origin. Loaders re-centre and rescale in float64 (see conditioned), so that
      a model far from the origin keeps its detail and the picture does not depend on the unit; a Model made
      by hand has origin 0 and scale 1.
    """

    name: str
    parts: tuple[Part, ...]
    diagnostics: Diagnostics = field(default_factory=Diagnostics)
    origin: np.ndarray = None  # type: ignore[assignment]
    scale: float = 1.0
    bounds: np.ndarray = field(init=False)

    def __post_init__(self):
        parts = tuple(self.parts)
        if not parts:
            raise MeshError(f"model {self.name!r}: no parts; give at least one part with triangles")
        object.__setattr__(self, "parts", parts)
        origin = np.zeros(3) if self.origin is None else np.array(self.origin, dtype=np.float64).reshape(3)
        if not np.isfinite(origin).all() or not (np.isfinite(self.scale) and self.scale > 0):
            raise MeshError(f"model {self.name!r}: origin {origin} and scale {self.scale} must be finite, scale > 0")
        origin.setflags(write=False)
        object.__setattr__(self, "origin", origin)
        object.__setattr__(self, "scale", float(self.scale))
        boxes = [extremes(p.positions) for p in parts if p.vertex_count]
        lo = np.min([b[0] for b in boxes], axis=0).astype(np.float64)
        hi = np.max([b[1] for b in boxes], axis=0).astype(np.float64)
        bounds = np.stack([lo, hi])
        bounds.setflags(write=False)
        object.__setattr__(self, "bounds", bounds)

    @cached_property
    def content_hash(self) -> str:
        """Hex sha256 of each part's name, material and arrays, computed when first asked for: a ladder's levels
        are compared by it only where their triangle counts agree (meshes.lod)."""
        digest = hashlib.sha256()
        for p in self.parts:
            digest.update(p.name.encode())
            digest.update(repr(p.material.key).encode())
            for a in (p.positions, p.triangles, p.normals):
                digest.update(a)  # C-contiguous (_readonly): its bytes, without a copy
        return digest.hexdigest()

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

    def to_source(self, points) -> np.ndarray:
        """Points (k, 3) in the model's positions' frame as (k, 3) float64 in the file's own units."""
        return np.asarray(points, dtype=np.float64) * self.scale + self.origin

    def to_local(self, points) -> np.ndarray:
        """Points (k, 3) in the file's units (world space) as (k, 3) float64 in the positions' frame."""
        return (np.asarray(points, dtype=np.float64) - self.origin) / self.scale

    @cached_property
    def frame(self) -> "Framing":
        """framing(self, warn=False), computed once."""
        return framing(self, warn=False)

    def merged(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """All parts as one mesh: (positions (n,3) float32, triangles (m,3) uint32, normals (n,3) float32)."""
        offsets = np.cumsum([0] + [p.vertex_count for p in self.parts])
        positions = np.concatenate([p.positions for p in self.parts])
        normals = np.concatenate([p.normals for p in self.parts])
        ends = np.cumsum([0] + [p.triangle_count for p in self.parts])
        triangles = np.empty((ends[-1], 3), dtype=np.uint32)
        for p, o, start, stop in zip(self.parts, offsets, ends[:-1], ends[1:]):
            np.add(p.triangles, np.uint32(o), out=triangles[start:stop])  # shifted in place: one pass
        return positions, triangles, normals


def conditioned(positions: list[np.ndarray]) -> tuple[list[np.ndarray], np.ndarray, float]:
    """Re-centre and rescale the positions of all parts of a model together, in float64.

    positions : list of (n_i, 3) float64, the file's units
    Returns (the same arrays minus origin, divided by scale; origin (3,) float64, the bounding-box centre;
    scale float, the power of two (exact) that brings the half diagonal into (0.5, 1], or 1 for a model with
    no extent). Done before anything is rounded to float32: a model 1e6 units from the origin keeps its
    detail, and one at 1e-9 scale meets the lighting's tolerances (shading/glsl/lighting.glsl) at unit size.
    """
    arrays = [np.asarray(p, dtype=np.float64).reshape(-1, 3) for p in positions]
    filled = [a for a in arrays if len(a)]
    if not filled:
        return arrays, np.zeros(3), 1.0
    lo = np.min([a.min(axis=0) for a in filled], axis=0)
    hi = np.max([a.max(axis=0) for a in filled], axis=0)
    origin = (lo + hi) / 2
    half = float(np.linalg.norm(hi - lo)) / 2
    scale = float(2.0 ** np.ceil(np.log2(half))) if half > 0 and np.isfinite(half) else 1.0
    return [(a - origin) / scale for a in arrays], origin, scale


class Framing(NamedTuple):
    """What the camera frames: a bounding sphere, and the parts left out of it.

    center : (3,) float64, in the positions' frame; radius : float, half the diagonal of the framed box
    outside_parts : names of the parts whose bounding box lies wholly outside the bulk of the model
    """

    center: np.ndarray
    radius: float
    outside_parts: tuple[str, ...]


def _weighted_quantiles(values: np.ndarray, weights: np.ndarray, qs) -> np.ndarray:
    """Quantiles qs of values (k,) under weights (k,) >= 0 (inverted cumulative distribution)."""
    order = np.argsort(values, kind="stable")
    cumulative = np.cumsum(weights[order])
    cumulative /= cumulative[-1]
    return values[order][np.minimum(np.searchsorted(cumulative, qs), len(values) - 1)]


def _bulk_box(model: Model) -> np.ndarray:
    """(2, 3) float64: per-axis FRAME_QUANTILE and 1 - FRAME_QUANTILE quantiles of the area-weighted surface
    (triangle centroids weighted by area; by count where the model has no area), widened by FRAME_MARGIN."""
    positions, triangles, _ = model.merged()
    corners = np.take(positions, triangles.ravel(), axis=0).astype(np.float64).reshape(-1, 3, 3)
    centroids = mean3(corners)
    area = norm3(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]))
    weights = area if area.sum() > 0 else np.ones(len(area))
    q = (tol.FRAME_QUANTILE, 1.0 - tol.FRAME_QUANTILE)
    box = np.array([_weighted_quantiles(centroids[:, k], weights, q) for k in range(3)]).T
    margin = tol.FRAME_MARGIN * float(np.linalg.norm(box[1] - box[0]))
    return box + np.array([[-margin], [margin]])


#: What the camera may frame: the bulk of the model ("body", the default), or every part ("all").
FRAMINGS = ("body", "all")


def framing(model: Model, *, frame: str = "body", warn: bool = True) -> Framing:
    """The bounding sphere the camera frames.

    frame : "body" (default) frames the parts whose bounding box meets the bulk box of the surface (see
      _bulk_box): a logo placed metres away or a light helper with little area is left out and named;
      "all" frames the whole bounding box (model.bounds), as before.
    warn : warn (MeshWarning, one line, the count and the first few names) when parts are left out.
    A model whose parts all lie outside the bulk box (it cannot happen for the box of its own surface, but
    a model without area could) is framed whole.
    """
    if frame not in FRAMINGS:
        raise MeshError(f"frame {frame!r}: choose 'body' (the bulk of the model) or 'all' (every part)")
    whole = Framing(model.bounds.mean(axis=0), 0.5 * model.diagonal, ())
    if frame == "all" or len(model.parts) == 1:
        return whole
    lo, hi = _bulk_box(model)
    boxes = [extremes(p.positions) for p in model.parts]
    inside = [bool(np.all(b_hi >= lo) and np.all(b_lo <= hi)) for b_lo, b_hi in boxes]
    if all(inside) or not any(inside):
        return whole
    kept_lo = np.min([b[0] for b, ok in zip(boxes, inside) if ok], axis=0).astype(np.float64)
    kept_hi = np.max([b[1] for b, ok in zip(boxes, inside) if ok], axis=0).astype(np.float64)
    outside = tuple(p.name for p, ok in zip(model.parts, inside) if not ok)
    if warn:
        warnings.warn(f"model {model.name!r}: framing the body, {len(outside)} part(s) far from the bulk of the "
                      f"surface left outside the view: {name_list(outside)} (frame 'all' frames every part)",
                      MeshWarning, stacklevel=2)
    return Framing((kept_lo + kept_hi) / 2, 0.5 * float(np.linalg.norm(kept_hi - kept_lo)), outside)


def name_list(names, shown: int = 5) -> str:
    """'a', 'b', 'c' and 4 more: the first few of many names, for a one-line message."""
    names = list(names)
    text = ", ".join(repr(n) for n in names[:shown])
    return text + (f" and {len(names) - shown} more" if len(names) > shown else "")
