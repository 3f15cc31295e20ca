"""Procedural models: builtin:sphere and builtin:torus (exact normals known) and builtin:car (no files needed)."""
from __future__ import annotations

import numpy as np

from . import limits
from .model import Material, MeshError, Model, Part
from .normals import vertex_normals


def sphere_grid(surface, n_lat: int, n_lon: int) -> tuple[np.ndarray, np.ndarray]:
    """Tessellate a surface of sphere topology, `surface(lat, lon) -> (k, 3)`, lat in [-pi/2, pi/2].

    Rows of constant latitude strictly between the poles, plus one vertex at each pole, so no triangle is
    degenerate and the seam at lon = +-pi is welded. Returns (positions (n, 3) float64, triangles (m, 3) int64).
    """
    lat = np.linspace(-np.pi / 2, np.pi / 2, n_lat + 1)[1:-1]
    lon = np.linspace(-np.pi, np.pi, n_lon, endpoint=False)
    la, lo = np.meshgrid(lat, lon, indexing="ij")
    ring = surface(la.ravel(), lo.ravel())
    poles = surface(np.array([-np.pi / 2, np.pi / 2]), np.zeros(2))
    positions = np.concatenate([ring, poles])
    rows = n_lat - 1
    idx = np.arange(rows * n_lon).reshape(rows, n_lon)
    a, b = idx[:-1], np.roll(idx[:-1], -1, axis=1)
    c, d = idx[1:], np.roll(idx[1:], -1, axis=1)
    quads = np.concatenate([np.stack([a, b, d], -1).reshape(-1, 3), np.stack([a, d, c], -1).reshape(-1, 3)])
    south, north = rows * n_lon, rows * n_lon + 1
    first, last = idx[0], idx[-1]
    fan_s = np.stack([np.full(n_lon, south), np.roll(first, -1), first], -1)
    fan_n = np.stack([np.full(n_lon, north), last, np.roll(last, -1)], -1)
    # Reverse the corner order so that triangles wind counter-clockwise seen from outside.
    return positions, np.concatenate([quads, fan_s, fan_n])[:, ::-1]


def torus_grid(surface, nu: int, nv: int) -> tuple[np.ndarray, np.ndarray]:
    """Tessellate a surface of torus topology, `surface(u, v) -> (k, 3)`, u and v in [0, 2 pi), both welded."""
    u = np.linspace(0, 2 * np.pi, nu, endpoint=False)
    v = np.linspace(0, 2 * np.pi, nv, endpoint=False)
    uu, vv = np.meshgrid(u, v, indexing="ij")
    positions = surface(uu.ravel(), vv.ravel())
    idx = np.arange(nu * nv).reshape(nu, nv)
    a, b = idx, np.roll(idx, -1, axis=0)
    c, d = np.roll(idx, -1, axis=1), np.roll(np.roll(idx, -1, axis=0), -1, axis=1)
    triangles = np.concatenate([np.stack([a, b, d], -1).reshape(-1, 3), np.stack([a, d, c], -1).reshape(-1, 3)])
    return positions, triangles[:, ::-1]


def _spow(x, e):
    """Signed power, the superquadric's building block."""
    return np.sign(x) * np.abs(x) ** e


def superellipsoid(center, radii, e_lat: float = 1.0, e_lon: float = 1.0):
    """surface(lat, lon) of a superellipsoid; exponents 1 give an ellipsoid, smaller give a boxier shape."""
    cx, cy, cz = center
    rx, ry, rz = radii

    def surface(lat, lon):
        cl, sl = _spow(np.cos(lat), e_lat), _spow(np.sin(lat), e_lat)
        return np.column_stack([cx + rx * cl * _spow(np.cos(lon), e_lon), cy + ry * sl,
                                cz + rz * cl * _spow(np.sin(lon), e_lon)])
    return surface


def torus_surface(center, major: float, minor: float, axis: str = "y"):
    """surface(u, v) of a torus around `axis` through `center`: u around the axis, v around the tube."""
    c = np.asarray(center, dtype=np.float64)

    def surface(u, v):
        ring = major + minor * np.cos(v)
        a, b, h = ring * np.cos(u), ring * np.sin(u), minor * np.sin(v)
        local = {"y": (a, h, b), "z": (a, b, h), "x": (h, a, b)}[axis]
        return np.column_stack(local) + c
    return surface


def _part(name, positions, triangles, material) -> Part:
    return Part(name, positions.astype(np.float32), triangles.astype(np.uint32),
                vertex_normals(positions, triangles), material)


def sphere(subdivisions: int = 64) -> Model:
    """Unit sphere at the origin; its exact normal at p is p. About 2*s*2s triangles for s = subdivisions."""
    p, t = sphere_grid(superellipsoid((0, 0, 0), (1, 1, 1)), subdivisions, 2 * subdivisions)
    shiny = Material("sphere", kd=(0.6, 0.6, 0.7), ks=(0.5, 0.5, 0.5), ns=64.0)
    return Model("builtin:sphere", (_part("sphere", p, t, shiny),))


def torus(major: float = 1.0, minor: float = 0.35, nu: int = 128, nv: int = 64) -> Model:
    """Torus around +Y; its exact normal at p is (p - c) / minor, c the nearest point on the major circle."""
    p, t = torus_grid(torus_surface((0, 0, 0), major, minor), nu, nv)
    shiny = Material("torus", kd=(0.7, 0.5, 0.3), ks=(0.6, 0.6, 0.6), ns=48.0)
    return Model("builtin:torus", (_part("torus", p, t, shiny),))


def torus_exact_normals(positions, major: float = 1.0, minor: float = 0.35) -> np.ndarray:
    """Exact unit normals of torus() at `positions` (n, 3)."""
    p = np.asarray(positions, dtype=np.float64)
    radial = p[:, [0, 2]] / np.linalg.norm(p[:, [0, 2]], axis=1, keepdims=True)
    c = np.column_stack([radial[:, 0] * major, np.zeros(len(p)), radial[:, 1] * major])
    return (p - c) / minor


def car(detail: int = 1) -> Model:
    """A stylised car, about 1.8 x 1.3 x 4.4 units, length along Z, up +Y, front at +Z (as nissan-gtr).

    detail : int >= 1, tessellation multiplier; 1 gives about 100k triangles.
    Parts: body (painted, Ns 60), glass (opacity 0.35), two headlights (Ns 800), two tail lights, four tyres
    (low Ks), four rims (metallic). Every surface is smooth and closed.
    """
    if detail < 1:
        raise MeshError(f"builtin:car: detail must be >= 1, got {detail}")
    k = int(detail)
    paint = Material("paint", kd=(0.55, 0.06, 0.05), ks=(0.6, 0.6, 0.6), ns=60.0)
    glass = Material("glass", kd=(0.05, 0.08, 0.1), ks=(0.9, 0.9, 0.9), ns=200.0, opacity=0.35)
    lamp = Material("headlight", kd=(0.8, 0.8, 0.75), ks=(1.0, 1.0, 1.0), ns=800.0)
    tail = Material("taillight", kd=(0.7, 0.02, 0.02), ks=(0.8, 0.8, 0.8), ns=300.0)
    rubber = Material("tyre", kd=(0.04, 0.04, 0.04), ks=(0.04, 0.04, 0.04), ns=4.0)
    chrome = Material("rim", kd=(0.3, 0.3, 0.32), ks=(0.9, 0.9, 0.9), ns=90.0)

    parts = [_part("body", *sphere_grid(superellipsoid((0, 0.55, 0), (2.2, 0.38, 0.9), 0.35, 0.3),
                                        120 * k, 240 * k), paint),
             _part("glass", *sphere_grid(superellipsoid((-0.15, 0.88, 0), (1.15, 0.36, 0.72), 0.6, 0.45),
                                         80 * k, 160 * k), glass)]
    for side, z in (("left", 0.55), ("right", -0.55)):
        parts.append(_part(f"headlight_{side}", *sphere_grid(
            superellipsoid((2.08, 0.62, z), (0.14, 0.08, 0.2)), 48 * k, 96 * k), lamp))
        parts.append(_part(f"taillight_{side}", *sphere_grid(
            superellipsoid((-2.15, 0.66, z), (0.08, 0.06, 0.18)), 24 * k, 48 * k), tail))
    for name, x in (("front", 1.35), ("rear", -1.35)):
        for side, z in (("left", 0.82), ("right", -0.82)):
            parts.append(_part(f"tyre_{name}_{side}",
                               *torus_grid(torus_surface((x, 0.34, z), 0.24, 0.11, axis="z"), 96 * k, 32 * k),
                               rubber))
            parts.append(_part(f"rim_{name}_{side}", *sphere_grid(
                superellipsoid((x, 0.34, z + np.sign(z) * 0.02), (0.22, 0.22, 0.06), 1.0, 1.0), 24 * k, 64 * k),
                chrome))
    # Built along X; turn it so that, like nissan-gtr, its length runs along Z with the front at +Z
    # (a rotation about +Y: x' = -z, z' = x).
    turn = np.array([[0, 0, -1], [0, 1, 0], [1, 0, 0]], dtype=np.float64)
    parts = [Part(p.name, p.positions @ turn.T, p.triangles, p.normals @ turn.T, p.material) for p in parts]
    return Model("builtin:car", tuple(parts))


BUILTINS = {"car": car, "sphere": sphere, "torus": torus}

#: Per builtin: the smallest detail that makes a closed surface, and the triangle count at a detail.
_DETAIL = {"car": (1, lambda k: 141_216 * k * k), "sphere": (2, lambda s: 4 * s * s),
           "torus": (3, lambda v: 4 * v * v)}


def _largest(low: int, fits) -> int:
    """The largest k >= low with fits(k), for a fits that holds up to some k and not after (bisection)."""
    high = low
    while fits(2 * high):
        high *= 2
    top = 2 * high  # fits(high), not fits(top)
    while top - high > 1:
        mid = (high + top) // 2
        high, top = (mid, top) if fits(mid) else (high, mid)
    return high


def _check_detail(name: str, base: str, value: int) -> None:
    """Refuse a detail too small to make the surface, or so large it would not fit in memory, up front."""
    low, triangles = _DETAIL[base]
    if value < low:
        raise MeshError(f"builtin:{name}: detail must be >= {low} (fewer cannot close the surface), got {value}")
    count = triangles(value)
    most = limits.MAX_TRIANGLES.value()
    if count > most:
        high = _largest(low, lambda k: triangles(k) <= most)
        raise MeshError(f"builtin:{name}: detail {value} makes about {count:.3g} triangles, over the "
                        f"{int(most):,} allowed ({limits.MAX_TRIANGLES.variable}); give a detail of at most {high}, "
                        f"or raise {limits.MAX_TRIANGLES.variable}")


def builtin(name: str) -> Model:
    """builtin:NAME or builtin:NAME:DETAIL (an int: subdivisions for sphere, detail for car, tube segments for
    torus), refused when too small for the surface or over limits.MAX_TRIANGLES."""
    base, _, arg = name.partition(":")
    if base not in BUILTINS:
        raise MeshError(f"unknown builtin model {name!r}; choose one of "
                        + ", ".join(f"builtin:{n}" for n in BUILTINS))
    if not arg:
        return BUILTINS[base]()
    try:
        value = int(arg)
    except ValueError:
        raise MeshError(f"builtin:{name}: the detail after the second ':' must be an integer, got {arg!r}") from None
    _check_detail(name, base, value)
    if base == "torus":
        return torus(nu=value * 2, nv=value)
    return BUILTINS[base](value)
