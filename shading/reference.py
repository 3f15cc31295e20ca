"""The lighting equation of shading/glsl/lighting.glsl in NumPy float64, with the same guards.

Used to check the GL per-fragment picture pixel by pixel (from a G-buffer pass) and as documentation of the
exact equation: I = Ca*La*Ka + sum over lights [n.l > 0] (Cd*Li*Kd*(n.l) + Cs*Li*Ks*max(n.h, 0)^Ns),
h = normalize(l + v), v = normalize(-p), Li divided by max(d^2, MIN_D2) with attenuation.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

LIGHTING_EPS = 1e-12  # as in lighting.glsl
MIN_D2 = 1e-6


def safe_normalize(v: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    """Unit rows of v (k, 3), or the matching rows of fallback where a row has no direction."""
    v = np.asarray(v, dtype=np.float64)
    len2 = np.einsum("ij,ij->i", v, v)
    ok = len2 > LIGHTING_EPS
    out = np.broadcast_to(np.asarray(fallback, dtype=np.float64), v.shape).copy()
    out[ok] = v[ok] / np.sqrt(len2[ok])[:, None]
    return out


def specular_power(x: np.ndarray, ns: np.ndarray) -> np.ndarray:
    """max(x, 0)^ns with 0^0 = 1 and no power of a negative base."""
    x, ns = np.broadcast_arrays(np.asarray(x, np.float64), np.asarray(ns, np.float64))
    out = np.zeros_like(x)
    out[ns <= 0] = 1.0
    pos = (ns > 0) & (x > 0)
    out[pos] = np.power(x[pos], ns[pos])
    return out


def fragment_normal(position, raw_normal, facing, two_sided: bool) -> np.ndarray:
    """What fragment_lit.frag does to the interpolated normal: renormalize (face the eye if zero), flip backs."""
    toward_eye = safe_normalize(-np.asarray(position, np.float64), np.array([0.0, 0.0, 1.0]))
    n = safe_normalize(raw_normal, toward_eye)
    if two_sided:
        n = np.where(np.asarray(facing)[:, None] < 0, -n, n)
    return n


@dataclass(frozen=True)
class Surface:
    """The material at each shaded point: ka, kd, ks (k, 3) or (3,); ns (k,) or scalar."""

    ka: object
    kd: object
    ks: object
    ns: object


@dataclass(frozen=True)
class Lights:
    """The scene's lights in view space: positions (L, 3), colours (L, 3) Li (after any attenuation scaling), the
    ambient colour and the (ambient, diffuse, specular) coefficients."""

    positions: object
    colors: object
    ambient: tuple = (0, 0, 0)
    coefficients: tuple = (1, 1, 1)


def shade(position, normal, surface: Surface, lights: Lights, effects=None) -> np.ndarray:
    """Lit colour (k, 3) float64, unclamped.

    position : (k, 3) view space; normal : (k, 3) unit, facing the lit side
    surface : the material at each point; lights : the scene's lights (view space)
    effects : shading.effects.Effects, or None for every term except attenuation
    """
    from .effects import Effects
    fx = effects or Effects(ambient=True, diffuse=True, specular=True)
    p = np.asarray(position, dtype=np.float64)
    n = np.asarray(normal, dtype=np.float64)
    ka, kd, ks, ns = surface.ka, surface.kd, surface.ks, surface.ns
    light_positions, light_colors, ambient = lights.positions, lights.colors, lights.ambient
    ca, cd, cs = lights.coefficients
    color = np.zeros_like(p)
    if fx.ambient:
        color += ca * np.asarray(ambient, np.float64) * np.asarray(ka, np.float64)
    if not (fx.diffuse or fx.specular):
        return color
    v = safe_normalize(-p, n)
    for lp, lc in zip(np.asarray(light_positions, np.float64), np.asarray(light_colors, np.float64)):
        to_light = lp - p
        d2 = np.einsum("ij,ij->i", to_light, to_light)
        l = safe_normalize(to_light, n)
        li = np.broadcast_to(lc, p.shape)
        if fx.attenuation:
            li = li / np.maximum(d2, MIN_D2)[:, None]
        ndotl = np.einsum("ij,ij->i", n, l)
        lit = (ndotl > 0)[:, None]
        if fx.diffuse:
            color += np.where(lit, cd * li * np.asarray(kd, np.float64) * ndotl[:, None], 0.0)
        if fx.specular:
            h = safe_normalize(l + v, n)
            s = specular_power(np.einsum("ij,ij->i", n, h), ns)
            color += np.where(lit, cs * li * np.asarray(ks, np.float64) * s[:, None], 0.0)
    return color
