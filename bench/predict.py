"""The seed question predicted from the ladder's meshes and the scene alone, with no GL draw (issue 35).

Per level, view and picture size, each triangle's statistics (the turn of its vertex normals, the Blinn-Phong lobe
(N.H)^Ns at its vertices for the scene's lights, its projected size in pixels, its material's Ns and Ks) become a
predicted highlight SSIM per mode against the reference, and the predicted SSIMs along the ladder a predicted
crossover: how many times the triangles per-vertex needs to match per-fragment at the original. The method, its
fitted constants and how well it predicts are docs/PREDICTION.md's.

Three candidates predict per-vertex's loss against per-fragment at the same level, the gap (CANDIDATES):

- ``integral`` (the prediction's own): the integral over each triangle of per-fragment against interpolated
  shading, as SSIM sees it: at barycentric points of each triangle, both pictures treated as linear inside an SSIM
  window (Wang et al. 2004, doi:10.1109/TIP.2003.819861: a linear patch of gradient g has variance
  |g|^2 sigma^2 in a Gaussian window of width sigma), 1 - l(x, y) cs(x, y) of the two patches, weighted by
  projected area; a triangle smaller than the window is averaged with its neighbours.
- ``blythe``: Blythe and McReynolds' rule for Phong shading by adaptive tessellation (SIGGRAPH course notes),
  the specular term's spread across a triangle's vertices, max - min of Ks Li (N.H)^Ns, squared, over the
  highlight's pixels.
- ``geometric`` (the baseline): geometric error in pixels, blind to Ns and the light: each level's Hausdorff
  distance to the original plus the sagitta of its triangles (edge x turn / 8), projected.

Both modes share the sampling loss (from the borders and silhouettes one sample a pixel aliases) and a level's
geometry loss (its Hausdorff distance in pixels); a candidate's gap is its statistic times a fitted scale, diluted
by the sampling loss (PredictorFit: eight fitted constants in all, named below).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from meshes import Model, framing
from meshes.model import mean3, norm3
from shading.reference import Lights
from shading.scene import Scene, camera_for

from reports.pictures import LUMA  # the one luminance (Rec. 709) the pictures' SSIM is taken of

from .analysis.findings import MATCH_TOLERANCE  # per-vertex within it of per-fragment counts as a match
from .errors import BenchError

CANDIDATES = ("blythe", "integral", "geometric")
MODES = ("vertex", "fragment")

#: SSIM's constants (reports.pictures.ssim_map: K1 0.01, K2 0.03, data range 1) and its Gaussian window, pixels.
SSIM_C1 = 0.01 ** 2
SSIM_C2 = 0.03 ** 2
SSIM_SIGMA = 1.5
#: The highlight mask as bench.metrics.highlights makes it: specular luminance >= this fraction of the view's
#: peak, dilated by the SSIM window's half-width; no highlight below one 8-bit step.
HIGHLIGHT_FRACTION = 0.1
HIGHLIGHT_FLOOR = 1.0 / 255.0
SSIM_RADIUS = 5
#: Effective area (pixels^2) of the SSIM window, 1 / sum(w^2) of a unit Gaussian of width SSIM_SIGMA: the
#: pixels whose errors one window averages.
WINDOW_AREA = 4.0 * math.pi * SSIM_SIGMA ** 2
#: Barycentric points per triangle: the centroid and one near each corner (weights 2/3, 1/6, 1/6).
BARYCENTRIC = np.array([[1 / 3, 1 / 3, 1 / 3], [2 / 3, 1 / 6, 1 / 6], [1 / 6, 2 / 3, 1 / 6], [1 / 6, 1 / 6, 2 / 3]])
#: Least squares plane a + b1 x1 + b2 x2 through values at BARYCENTRIC (x1, x2 its weights of corners 1 and 2):
#: per-fragment's gradient over a triangle.
_PLANE_FIT = np.linalg.pinv(np.column_stack([np.ones(len(BARYCENTRIC)), BARYCENTRIC[:, 1], BARYCENTRIC[:, 2]]))
#: At most this many triangles of a level are evaluated a view (those near the highlight, then a seeded random
#: share of them, each weighted by how many it stands for): it bounds the seconds a level costs.
MAX_TRIANGLES = 20_000
#: Of a level with more triangles, PRESAMPLE x MAX_TRIANGLES are drawn at random and those near the highlight kept.
PRESAMPLE = 8
#: A point is hidden where the depth buffer (from the finest level) is nearer by more than this, in radii.
DEPTH_TOLERANCE = 0.03

# Fitted constants, each one number: docs/PREDICTION.md says on which runs, by which command, and how well
# (`python -m bench.studies predict --runs ...`, the fit on all its cells, rounded to 3 digits).
#: 1 - SSIM per unit of each candidate's statistic (the scale from statistic to predicted SSIM loss).
SCALE = {"blythe": 1.337, "integral": 1.556, "geometric": 0.0525}
#: The sampling loss at which the gap between the modes is halved: aliasing in both pictures hides part of
#: per-vertex's error from SSIM (its variance joins both patches' in cs), per candidate.
DILUTION = {"blythe": 0.159, "integral": 0.00399, "geometric": 0.00317}
#: The sampling loss of one sample a pixel per unit of edge_statistic (borders and silhouettes in the mask).
EDGE_SCALE = 4.02
#: Per-fragment's loss to the geometry of a level, per pixel of its geometric error (the baseline's statistic).
GEOMETRY_SCALE = 0.205
#: The loss to sampling of one shaded sample a pixel (either mode, at the original); SSAA with n shaded samples
#: divides it by n, MSAA with n samples by sqrt(n) (edges smoothed, shading once a pixel).
SAMPLING_LOSS = 0.0
#: The factor by which a level's measured gap between the modes strays from the predicted one (the geometric
#: standard deviation of their ratio in the study, docs/PREDICTION.md): the crossover's interval is where the
#: gaps divided and multiplied by it reach per-fragment.
SCALE_SPREAD = 1.99


class PredictError(BenchError):
    """Input the predictor cannot read (a level without triangles, a scene without views): one line."""


@dataclass(frozen=True, eq=False)
class Triangles:
    """A level's triangles seen from one view: per evaluated triangle, its statistics.

    weight : (m,) float, pixels^2 of the picture each triangle stands for (its projected area, times the number
      of triangles it represents, 0 where hidden or outside the picture)
    in_mask : (m, k) bool, whether each barycentric point is in the view's highlight mask
    turn : (m,) radians, the largest angle between two of its vertex normals
    lobe : (m, 3) float, (N.H)^Ns at its vertices, the largest over the lights
    ns, ks : (m,) the material's Ns and the luminance of its Ks
    area_px : (m,) its projected area, pixels^2
    blythe, integral, sagitta : (m,) its statistics: the spread of Ks Li (N.H)^Ns over its vertices; the mean over
      its points of 1 - l cs; edge x turn / 8 in pixels
    """

    weight: np.ndarray
    in_mask: np.ndarray
    turn: np.ndarray
    lobe: np.ndarray
    ns: np.ndarray
    ks: np.ndarray
    area_px: np.ndarray
    blythe: np.ndarray
    integral: np.ndarray
    sagitta: np.ndarray


@dataclass(frozen=True)
class ViewSetup:
    """What a view needs before any level: the camera, lights in view space, the highlight mask and depth buffer
    of the finest level, at one picture size. mask None: no highlight in this view (`reason` says why)."""

    view: int
    size: tuple
    modelview: np.ndarray
    projection: np.ndarray
    lights: Lights
    radius: float
    mask: np.ndarray | None
    depth: np.ndarray | None
    reason: str = ""
    attenuation: bool = False

    @property
    def mask_pixels(self) -> int:
        return 0 if self.mask is None else int(self.mask.sum())

    @cached_property
    def near(self) -> np.ndarray:
        """The mask dilated SSIM_RADIUS times more (by the 4-neighbour cross), where a triangle must have a corner
        to count; made once a view, for every level."""
        return dilate(self.mask, SSIM_RADIUS, square=False)


@dataclass(frozen=True)
class LevelPrediction:
    """One level at one size, sampling and view: predicted highlight SSIM per mode and candidate, and the
    statistics behind them. ssim[candidate] = (vertex, fragment)."""

    label: str
    fraction: float
    triangles: int
    view: int
    statistics: dict
    ssim: dict


@dataclass(frozen=True)
class Crossover:
    """The predicted crossover of one candidate: (estimate, low, high) in times the original's triangles, or None
    with `words` saying why (beyond the ladder, nothing to match)."""

    candidate: str
    value: tuple | None
    words: str


# Geometry of a level ------------------------------------------------------------------------------------------

def _materials(model: Model, scene: Scene) -> tuple[np.ndarray, ...]:
    """Per part (ka, kd, ks (p, 3), ns (p,)) with the scene's [materials.NAME] overrides applied."""
    rows = []
    for part in model.parts:
        m = part.material
        over = scene.materials.get(m.name, {})
        rows.append([over.get(k, getattr(m, k)) for k in ("ka", "kd", "ks")] + [over.get("ns", m.ns)])
    ka, kd, ks = (np.array([r[i] for r in rows], dtype=np.float64).reshape(-1, 3) for i in range(3))
    return ka, kd, ks, np.array([r[3] for r in rows], dtype=np.float64)


def specular_words(model: Model, scene: Scene) -> str:
    """Why nothing is to be matched (no specular term anywhere), or '' where some material has one."""
    if scene.coefficients[2] == 0:
        return "the scene's specular coefficient Cs is 0: no highlight, so no highlight accuracy to match"
    _, _, ks, _ = _materials(model, scene)
    if not (ks > 0).any():
        return (f"no material of {model.name} has a specular term (Ks = 0 everywhere, with the scene's overrides): "
                "no highlight, so no highlight accuracy to match")
    if all(light.intensity == 0 or not any(light.color) for light in scene.lights):
        return "every light of the scene is black (intensity or colour 0): no highlight to match"
    return ""


def _mesh(model: Model) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(positions (n, 3) float32, triangles (m, 3) uint32, normals (n, 3) float32, part index (m,)): as stored,
    made float64 where a view reads them (LevelMesh.corners), not whole."""
    positions, triangles, normals = model.merged()
    part = np.repeat(np.arange(len(model.parts)), [p.triangle_count for p in model.parts])
    return positions, triangles, normals, part


def normal_turn(normals, triangles) -> np.ndarray:
    """The largest angle (radians) between two of each triangle's vertex normals.

    normals : (n, 3) float, unit; triangles : (m, 3) int. Returns (m,) float64 in [0, pi].
    """
    n = np.asarray(normals, dtype=np.float64)[np.asarray(triangles)]
    n = n / np.maximum(norm3(n)[..., None], 1e-300)
    cos = np.stack([np.einsum("ij,ij->i", n[:, a], n[:, b]) for a, b in ((0, 1), (1, 2), (2, 0))], axis=1)
    return np.arccos(np.clip(cos.min(axis=1), -1.0, 1.0))


def lobe_halfwidth(ns) -> np.ndarray:
    """The angle (radians) at which (cos t)^Ns falls to half, about sqrt(2 ln 2 / Ns) for large Ns."""
    ns = np.maximum(np.asarray(ns, dtype=np.float64), 1e-9)
    return np.arccos(np.clip(0.5 ** (1.0 / ns), -1.0, 1.0))


def toksvig_exponent(ns, mean_normal_length) -> np.ndarray:
    """Toksvig (2004): the exponent Ns / (1 + Ns (1/|n| - 1)) of a lobe widened by normals whose average is |n|."""
    length = np.clip(np.asarray(mean_normal_length, dtype=np.float64), 1e-9, 1.0)
    ns = np.asarray(ns, dtype=np.float64)
    return ns / (1.0 + ns * (1.0 / length - 1.0))


# Camera, lights and the finest level's mask ---------------------------------------------------------------------

def _rows(points: np.ndarray, m: np.ndarray, rows: int = 3) -> np.ndarray:
    """points (k, 3) times the first `rows` rows of m's 3x3 block, plus its translation where m is 4x4: written
    out per component (six times faster than a (k, 3) @ (3, 3) product here)."""
    x, y, z = points[:, 0], points[:, 1], points[:, 2]
    shift = m[:rows, 3] if m.shape[1] == 4 else np.zeros(rows)
    return np.column_stack([m[i, 0] * x + m[i, 1] * y + m[i, 2] * z + shift[i] for i in range(rows)])


def _to_view(setup_modelview: np.ndarray, positions: np.ndarray) -> np.ndarray:
    return _rows(positions, setup_modelview)


def _project(setup: ViewSetup, p_view: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pixel coordinates (k, 2), x right and y down, and whether each point is in front of the eye."""
    w, h = setup.size
    clip = _rows(p_view, setup.projection, rows=2)
    depth = -p_view[:, 2]
    front = depth > 1e-9
    ndc = clip / np.where(front, depth, 1.0)[:, None]
    return np.column_stack([(ndc[:, 0] + 1) * 0.5 * w, (1 - ndc[:, 1]) * 0.5 * h]), front


def _lights(scene: Scene, camera, center: np.ndarray, model: Model) -> Lights:
    """The scene's lights in view space, as shading.renderer's setup makes them."""
    positions, colors = [], []
    eye_distance = float(np.linalg.norm(camera.eye - center))
    for light in scene.lights:
        p = np.asarray(light.position, dtype=np.float64)
        if light.space != "view":
            p = (camera.view @ np.append(model.to_local(p[None])[0], 1.0))[:3]
        positions.append(p)
        li = light.radiance
        if scene.attenuation:
            li = li * (scene.attenuation_distance * eye_distance) ** 2
        colors.append(li)
    return Lights(np.array(positions), np.array(colors), scene.ambient, scene.coefficients)


def _shade_rgb(p, n, mat, lights: Lights, attenuation: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """The lab's shading (k, 3), unclamped, and its specular part (k, 3), at points p (k, 3) with unit normals n
    facing the lit side: the equation and guards of shading.reference.shade (and so of lighting.glsl), written
    for speed; both from one pass over the lights."""
    ka, kd, ks, ns = mat
    ca, cd, cs = lights.coefficients
    color = ca * np.asarray(lights.ambient) * ka
    specular = np.zeros_like(p)
    distance = np.sqrt(np.einsum("ij,ij->i", p, p))
    v = -p / np.maximum(distance, 1e-300)[:, None]
    for position, radiance in zip(np.asarray(lights.positions, float), np.asarray(lights.colors, float)):
        to_light = position - p
        d2 = np.einsum("ij,ij->i", to_light, to_light)
        l_dir = to_light / np.sqrt(np.maximum(d2, 1e-300))[:, None]
        li = radiance / np.maximum(d2, 1e-6)[:, None] if attenuation else radiance
        ndotl = np.einsum("ij,ij->i", n, l_dir)
        h = l_dir + v
        h /= np.maximum(norm3(h), 1e-150)[:, None]
        nh = np.einsum("ij,ij->i", n, h)
        spec = np.where(ns <= 0, 1.0, np.power(np.maximum(nh, 1e-300), np.maximum(ns, 0)) * (nh > 0))
        shine = cs * ks * spec[:, None]
        color += np.where((ndotl > 0)[:, None], li * (cd * kd * ndotl[:, None] + shine), 0.0)
        specular += np.where((ndotl > 0)[:, None], li * shine, 0.0)
    return color, specular


def _shade_lum(p, n, mat, lights: Lights, attenuation: bool = False) -> np.ndarray:
    """Luminance of the lab's shading at points p (k, 3) with unit normals n, clamped per channel to [0, 1]."""
    return np.clip(_shade_rgb(p, n, mat, lights, attenuation)[0], 0.0, 1.0) @ LUMA


def _specular_lum(p, n, mat, lights: Lights, attenuation: bool = False) -> np.ndarray:
    return _shade_rgb(p, n, mat, lights, attenuation)[1] @ LUMA


def _facing_normals(corners, normals, two_sided: bool) -> np.ndarray:
    """Unit vertex normals (m, 3, 3) of each triangle, flipped where the triangle faces away from the eye and the
    scene lights back faces (two-sided, as the shaders do by gl_FrontFacing)."""
    n = normals / np.maximum(norm3(normals)[..., None], 1e-300)
    if not two_sided:
        return n
    face = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    away = np.einsum("ij,ij->i", face, -mean3(corners)) < 0
    return np.where(away[:, None, None], -n, n)


@dataclass(frozen=True, eq=False)
class LevelMesh:
    """A level's merged mesh and per-triangle materials, read once for every view. hausdorff : its mean distance
    to the original, a fraction of the original's bounding-box diagonal."""

    label: str
    fraction: float
    triangle_count: int
    positions: np.ndarray
    triangles: np.ndarray
    normals: np.ndarray
    part: np.ndarray
    materials: tuple
    hausdorff: float = 0.0

    def corners(self, tri: np.ndarray) -> np.ndarray:
        """(3 len(tri), 3) float64: the positions of triangles tri's corners, three a triangle (np.take: faster
        than fancy indexing at gathering rows of a large array)."""
        return np.take(self.positions, np.take(self.triangles, tri, axis=0).ravel(), axis=0).astype(np.float64)

    def corner_normals(self, tri: np.ndarray) -> np.ndarray:
        """(3 len(tri), 3) float64: the vertex normals at triangles tri's corners."""
        return np.take(self.normals, np.take(self.triangles, tri, axis=0).ravel(), axis=0).astype(np.float64)


def level_mesh(model: Model, scene: Scene, *, label: str = "original", fraction: float = 1.0,
               hausdorff: float = 0.0) -> LevelMesh:
    """The mesh of one level (a meshes.Level's model, or any Model) as the predictor reads it."""
    if model.triangle_count == 0:
        raise PredictError(f"{model.name} level {label}: no triangles to predict from")
    positions, triangles, normals, part = _mesh(model)
    return LevelMesh(label, float(fraction), int(model.triangle_count), positions, triangles, normals, part,
                     _materials(model, scene), float(hausdorff))


def _choose(mesh: LevelMesh, limit: int, rng, keep=None) -> tuple[np.ndarray, float]:
    """Indices of the triangles evaluated (those where `keep`, then at most `limit` of them at random) and how
    many triangles each stands for."""
    count = len(mesh.triangles)
    if keep is None and count > limit:  # rng.choice draws from a count as from arange(count): not made
        return np.sort(rng.choice(count, size=limit, replace=False)), count / limit
    chosen = np.arange(count) if keep is None else np.flatnonzero(keep)
    if len(chosen) <= limit:
        return chosen, 1.0
    return np.sort(rng.choice(chosen, size=limit, replace=False)), len(chosen) / limit


def _material_at(mesh: LevelMesh, tri: np.ndarray, repeat: int) -> tuple:
    """Per point materials (ka, kd, ks (k, 3), ns (k,)) of triangles `tri`, each repeated `repeat` times."""
    part = np.repeat(np.take(mesh.part, tri), repeat)
    return tuple(np.take(m, part, axis=0) for m in mesh.materials)


def _pixels(setup: ViewSetup, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Integer pixel (row, column) of view-space points (k, 3), and which of them are in the picture."""
    xy, front = _project(setup, points)
    w, h = setup.size
    col, row = np.floor(xy[:, 0]).astype(np.int64), np.floor(xy[:, 1]).astype(np.int64)
    inside = front & (col >= 0) & (col < w) & (row >= 0) & (row < h)
    return np.column_stack([np.clip(row, 0, h - 1), np.clip(col, 0, w - 1)]), inside


def view_setup(finest: LevelMesh, scene: Scene, view: int, size, frame: tuple, model: Model) -> ViewSetup:
    """The camera and lights of `view` at `size` (frame: the original's (center, radius), as the sweep frames
    every level), and the finest level's highlight mask and depth buffer (the reference's), from its points."""
    center, radius = frame
    camera = camera_for(scene.views[view], center, radius, size[0] / size[1])
    lights = _lights(scene, camera, np.asarray(center, dtype=np.float64), model)
    setup = ViewSetup(view, tuple(size), camera.view, camera.projection, lights, float(radius), None, None,
                      attenuation=bool(scene.attenuation))
    tri, _ = _choose(finest, 2 * MAX_TRIANGLES, np.random.default_rng(view))
    corners = _to_view(camera.view, finest.corners(tri)).reshape(-1, 3, 3)
    normals = _facing_normals(corners, _rows(finest.corner_normals(tri), camera.view[:3, :3]).reshape(-1, 3, 3),
                              scene.two_sided)
    points = (BARYCENTRIC @ corners).reshape(-1, 3)
    n = (BARYCENTRIC @ normals).reshape(-1, 3)
    n /= np.maximum(norm3(n)[..., None], 1e-300)
    pix, inside = _pixels(setup, points)
    w, h = size
    depth = np.full((h, w), np.inf)
    np.minimum.at(depth, (pix[inside, 0], pix[inside, 1]), -points[inside, 2])
    depth = _with_neighbours(_with_neighbours(depth, 0, np.minimum), 1, np.minimum)  # 3x3 minimum
    spec = _specular_lum(points, n, _material_at(finest, tri, len(BARYCENTRIC)), lights, scene.attenuation)
    seen = inside & (-points[:, 2] <= depth[pix[:, 0], pix[:, 1]] + DEPTH_TOLERANCE * radius)
    peak = float(spec[seen].max()) if seen.any() else 0.0
    if not peak >= HIGHLIGHT_FLOOR:
        return _replace(setup, depth=depth, reason=f"no highlight in view {view}: the brightest specular "
                        f"luminance {peak:.4f} is below one 8-bit step")
    strong = np.zeros((h, w), dtype=bool)
    hot = seen & (spec >= HIGHLIGHT_FRACTION * peak)
    strong[pix[hot, 0], pix[hot, 1]] = True
    return _replace(setup, mask=dilate(strong, SSIM_RADIUS, square=True), depth=depth)


def _with_neighbours(a: np.ndarray, axis: int, op) -> np.ndarray:
    """op (np.minimum, np.logical_or) of each pixel of a (h, w) and its two neighbours along axis; a pixel on the
    border has one (scipy.ndimage's filters at size 3, and binary dilation with nothing outside the picture)."""
    out = a.copy()
    if axis == 0:
        op(out[1:], a[:-1], out=out[1:])
        op(out[:-1], a[1:], out=out[:-1])
    else:
        op(out[:, 1:], a[:, :-1], out=out[:, 1:])
        op(out[:, :-1], a[:, 1:], out=out[:, :-1])
    return out


def dilate(mask: np.ndarray, steps: int, *, square: bool) -> np.ndarray:
    """mask (h, w) bool dilated `steps` times by the 3x3 square (square: a (2 steps + 1)^2 square in all) or the
    cross of the 4 neighbours, nothing outside the picture: scipy.ndimage.binary_dilation's, written with
    shifts (without scipy's import)."""
    out = mask
    for _ in range(steps):
        rows = _with_neighbours(out, 0, np.logical_or)
        out = _with_neighbours(rows, 1, np.logical_or) if square else rows | _with_neighbours(out, 1, np.logical_or)
    return out


def _replace(setup: ViewSetup, **changes) -> ViewSetup:
    from dataclasses import replace
    return replace(setup, **changes)


def _near_mask(mesh: LevelMesh, setup: ViewSetup, tri: np.ndarray) -> np.ndarray:
    """(len(tri),) bool: which of triangles `tri` have a corner in the (twice dilated) highlight mask, the only
    ones that can count."""
    pix, inside = _pixels(setup, _to_view(setup.modelview, mesh.corners(tri)))
    return (inside & setup.near[pix[:, 0], pix[:, 1]]).reshape(-1, 3).any(axis=1)


def _evaluated(mesh: LevelMesh, setup: ViewSetup, rng, limit: int) -> tuple[np.ndarray, float]:
    """The triangles evaluated in a view and how many each stands for: all of a level of at most `limit`; of a
    larger one, a seeded random PRESAMPLE x limit of them, those near the highlight, at most `limit` of those."""
    count = len(mesh.triangles)
    if count <= limit:
        return np.arange(count), 1.0
    first = np.sort(rng.choice(count, size=min(count, PRESAMPLE * limit), replace=False))
    near = first[_near_mask(mesh, setup, first)]
    if len(near) <= limit:
        return near, count / len(first)
    return np.sort(rng.choice(near, size=limit, replace=False)), count / len(first) * len(near) / limit


def _screen_gradient(q: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Screen gradients (m, k, 2) from derivatives d (m, k, 2) along barycentric b1, b2 of triangles with pixel
    corners q (m, 3, 2): x = q0 + J (b1, b2), so d = J^T g; and which triangles have a usable J."""
    jac = np.stack([q[:, 1] - q[:, 0], q[:, 2] - q[:, 0]], axis=2)  # (m, 2, 2), columns the edges
    det = jac[:, 0, 0] * jac[:, 1, 1] - jac[:, 0, 1] * jac[:, 1, 0]
    ok = np.abs(det) > 1e-9
    inv_t = np.zeros_like(jac)  # J^-T
    safe = np.where(ok, det, 1.0)
    inv_t[:, 0, 0], inv_t[:, 1, 1] = jac[:, 1, 1] / safe, jac[:, 0, 0] / safe
    inv_t[:, 0, 1], inv_t[:, 1, 0] = -jac[:, 1, 0] / safe, -jac[:, 0, 1] / safe
    return d @ inv_t.transpose(0, 2, 1), ok


def _fragment_at(corners, normals, bary, mat, setup: ViewSetup) -> np.ndarray:
    """Per-fragment luminance (m, k) at barycentric points bary (k, 3) of each triangle."""
    p = (bary @ corners)
    n = (bary @ normals)
    n /= np.maximum(norm3(n)[..., None], 1e-300)
    m, k = p.shape[:2]
    return _shade_lum(p.reshape(-1, 3), n.reshape(-1, 3), mat, setup.lights, setup.attenuation).reshape(m, k)


def ssim_of_patches(mu_f, mu_v, g_f, g_v) -> np.ndarray:
    """SSIM's l * cs of two linear patches: means mu (..,), screen gradients g (.., 2) in luminance a pixel.

    In a Gaussian window of width SSIM_SIGMA a linear patch of gradient g has variance |g|^2 sigma^2, and two
    have covariance g_f . g_v sigma^2 (Wang et al. 2004, eq. 13, with population moments)."""
    s2 = SSIM_SIGMA ** 2
    luminance = (2 * mu_f * mu_v + SSIM_C1) / (mu_f ** 2 + mu_v ** 2 + SSIM_C1)
    var_f, var_v = s2 * (g_f ** 2).sum(-1), s2 * (g_v ** 2).sum(-1)
    contrast_structure = (2 * s2 * (g_f * g_v).sum(-1) + SSIM_C2) / (var_f + var_v + SSIM_C2)
    return luminance * contrast_structure


def _integral(i_f, i_v, g_f, g_v, area_px) -> np.ndarray:
    """Per point 1 - l cs of per-fragment against per-vertex (m, k). A triangle smaller than the SSIM window is
    averaged with its neighbours: its value error counts as its mean, its gradient error by the share
    area / WINDOW_AREA of the window it fills (their signs alternate from triangle to triangle)."""
    share = np.clip(area_px / WINDOW_AREA, 0.0, 1.0)[:, None]
    error = i_v - i_f
    mu_v = i_f + share * error + (1 - share) * error.mean(axis=1, keepdims=True)
    g_v_seen = g_f + np.sqrt(share)[..., None] * (g_v - g_f)
    return 1.0 - ssim_of_patches(i_f, np.clip(mu_v, 0, 1), g_f, g_v_seen)


def evaluate(mesh: LevelMesh, setup: ViewSetup, scene: Scene, rng, limit: int = MAX_TRIANGLES) -> Triangles:
    """Each (chosen) triangle's statistics in one view (see Triangles)."""
    tri, stands_for = _evaluated(mesh, setup, rng, limit)
    rot = setup.modelview[:3, :3]
    corners = _to_view(setup.modelview, mesh.corners(tri)).reshape(-1, 3, 3)
    normals = _facing_normals(corners, _rows(mesh.corner_normals(tri), rot).reshape(-1, 3, 3), scene.two_sided)
    k = len(BARYCENTRIC)
    q = _project(setup, corners.reshape(-1, 3))[0].reshape(-1, 3, 2)
    e1, e2 = q[:, 1] - q[:, 0], q[:, 2] - q[:, 0]
    area_px = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    mat_v, mat_p = _material_at(mesh, tri, 3), _material_at(mesh, tri, k)
    rgb_v, spec_v = _shade_rgb(corners.reshape(-1, 3), normals.reshape(-1, 3), mat_v, setup.lights,
                               setup.attenuation)
    rgb_v = rgb_v.reshape(-1, 3, 3)
    i_v = np.clip(BARYCENTRIC @ rgb_v, 0, 1) @ LUMA
    i_f = _fragment_at(corners, normals, BARYCENTRIC, mat_p, setup)
    plane = i_f @ _PLANE_FIT.T  # (m, 3): value, d/db1, d/db2 of the plane through the points
    g_f, ok = _screen_gradient(q, np.repeat(plane[:, None, 1:], k, axis=1))
    corner_lum = np.clip(rgb_v, 0, 1) @ LUMA
    g_v, _ = _screen_gradient(q, np.repeat((corner_lum[:, 1:] - corner_lum[:, :1])[:, None], k, axis=1))
    points = (BARYCENTRIC @ corners).reshape(-1, 3)
    pix, inside = _pixels(setup, points)
    seen = inside & (-points[:, 2] <= setup.depth[pix[:, 0], pix[:, 1]] + DEPTH_TOLERANCE * setup.radius)
    in_mask = (seen & setup.mask[pix[:, 0], pix[:, 1]]).reshape(-1, k)
    spec = np.minimum(spec_v @ LUMA, 1.0).reshape(-1, 3)
    edge = np.linalg.norm(q - np.roll(q, 1, axis=1), axis=2).max(axis=1)
    turn = normal_turn(normals.reshape(-1, 3), np.arange(3 * len(tri)).reshape(-1, 3))
    return Triangles(weight=np.where(ok, area_px * stands_for, 0.0), in_mask=in_mask, turn=turn,
                     lobe=_lobe(corners, normals, mat_v[3].reshape(-1, 3), setup.lights),
                     ns=mesh.materials[3][mesh.part[tri]], ks=mesh.materials[2][mesh.part[tri]] @ LUMA,
                     area_px=area_px, blythe=spec.max(axis=1) - spec.min(axis=1),
                     integral=_integral(i_f, i_v, g_f, g_v, area_px), sagitta=edge * turn / 8.0)


def _lobe(corners, normals, ns, lights: Lights) -> np.ndarray:
    """(N.H)^Ns (m, 3) at each corner, the largest over the lights (0 where N.L <= 0)."""
    best = np.zeros(corners.shape[:2])
    v = -corners / np.maximum(norm3(corners)[..., None], 1e-300)
    for position in np.asarray(lights.positions, dtype=np.float64):
        to_light = position - corners
        l_dir = to_light / np.maximum(norm3(to_light)[..., None], 1e-300)
        h = l_dir + v
        h /= np.maximum(norm3(h)[..., None], 1e-300)
        lit = np.einsum("mvj,mvj->mv", normals, l_dir) > 0
        nh = np.clip(np.einsum("mvj,mvj->mv", normals, h), 0, 1)
        best = np.maximum(best, np.where(lit, nh ** ns, 0.0))
    return best


def level_statistics(t: Triangles, setup: ViewSetup, hausdorff_px: float) -> dict:
    """The candidates' statistics of one level in one view: sums over the highlight mask's points, per mask pixel
    (pixels of the mask no triangle covers, the background, count as no error), and the mean ratio of the normal
    turn to the lobe's half-width there."""
    k = t.in_mask.shape[1]
    w = (t.weight / k)[:, None] * t.in_mask  # pixels^2 each point stands for, in the mask
    pixels = max(setup.mask_pixels, 1)
    per_triangle = w.sum(axis=1)
    covered = float(per_triangle.sum())
    ratio = t.turn / lobe_halfwidth(t.ns)
    return {"mask_pixels": setup.mask_pixels, "covered_pixels": covered,
            "blythe": float((per_triangle * t.blythe ** 2).sum() / pixels),
            "integral": float((w * t.integral).sum() / pixels),
            "geometric": float((per_triangle * t.sagitta).sum() / pixels) + hausdorff_px,
            "hausdorff_px": hausdorff_px,
            "turn_over_lobe": float((per_triangle * ratio).sum() / covered) if covered > 0 else math.nan,
            "triangle_px": float((per_triangle * t.area_px).sum() / covered) if covered > 0 else math.nan}


@dataclass(frozen=True)
class PredictorFit:
    """The fitted constants a prediction uses (defaults: this module's, docs/PREDICTION.md)."""

    scale: dict = field(default_factory=lambda: dict(SCALE))
    dilution: dict = field(default_factory=lambda: dict(DILUTION))
    geometry_scale: float = GEOMETRY_SCALE
    sampling_loss: float = SAMPLING_LOSS
    edge_scale: float = EDGE_SCALE
    spread: float = SCALE_SPREAD

    def as_json(self) -> dict:
        return {"scale": dict(self.scale), "dilution": dict(self.dilution), "geometry_scale": self.geometry_scale,
                "sampling_loss": self.sampling_loss, "edge_scale": self.edge_scale, "spread": self.spread}


def sampling_share(sampling: str) -> float:
    """The share of one sample's sampling loss a sampling keeps: 1 at one sample a pixel, 1/n for SSAA with n
    shaded samples, 1/sqrt(n) for MSAA (edges smoothed, shading once a pixel)."""
    from shading.sampling import parse_samplings
    s = parse_samplings([sampling])[0]
    return 1.0 / s.samples if s.kind == "ssaa" else 1.0 / math.sqrt(s.samples)


def predicted_ssim(statistics: dict, sampling: str, fit: PredictorFit | None = None) -> dict:
    """{candidate: (vertex, fragment)} highlight SSIM against the reference of one level and view.

    The sampling loss of both modes is share x (sampling_loss + edge_scale x edges) (sampling_share; edges:
    edge_statistic), fragment = 1 - sampling loss - geometry_scale x Hausdorff pixels, and per-vertex loses the
    candidate's gap scale x statistic more, diluted by the sampling noise both pictures carry:
    vertex = fragment - gap / (1 + sampling loss / dilution)."""
    fit = fit or PredictorFit()
    loss = sampling_share(sampling) * (fit.sampling_loss + fit.edge_scale * statistics.get("edges", 0.0))
    fragment = 1.0 - loss - fit.geometry_scale * statistics["hausdorff_px"]
    vertex = {c: fragment - fit.scale[c] * statistics[c] / (1.0 + loss / fit.dilution[c]) for c in CANDIDATES}
    return {c: (min(max(vertex[c], 0.0), 1.0), min(max(fragment, 0.0), 1.0)) for c in CANDIDATES}


def pixels_per_unit(scene: Scene, view: int, size, radius: float) -> float:
    """Pixels a unit of length covers at the framed centre: height / (2 tan(fov/2) distance)."""
    v = scene.views[view]
    return size[1] / (2.0 * math.tan(math.radians(v.fov) / 2.0) * v.distance * radius)


def crossover(fractions, fragment, gap, goal: float, spread: float = SCALE_SPREAD) -> tuple[tuple | None, str]:
    """Where per-vertex's SSIMs along the ladder (fractions ascending; per-vertex = fragment - gap at each level)
    reach `goal`: (estimate, low, high) in times the original's triangles, interpolated between the cheapest
    level that reaches it and the finest below that does not (_reach); low and high where
    the gaps divided and multiplied by `spread` reach it (high: the finest level where they do not). None with
    the words where no level reaches it."""
    fragment, gap = np.asarray(fragment, dtype=float), np.asarray(gap, dtype=float)
    est = _reach(fractions, fragment, gap, goal)
    if est is None:
        return None, (f"beyond the ladder: no level up to x{fractions[-1]:g} is predicted to reach per-fragment's "
                      f"{goal + MATCH_TOLERANCE:.3f}")
    low = _reach(fractions, fragment, gap / spread, goal)
    high = _reach(fractions, fragment, gap * spread, goal)
    value = (est, est if low is None else min(low, est), fractions[-1] if high is None else max(high, est))
    return value, "at or below the coarsest level" if est <= fractions[0] else ""


def _reach(fractions, fragment, gap, goal: float) -> float | None:
    """The fraction where per-vertex (fragment - gap) first reaches `goal`, between the cheapest level that
    reaches it and the finest below that does not: there the gap is taken as a power of the triangle count
    (a straight line in log gap against log triangles, as a gap of triangles smaller than the lobe falls), else
    (a gap of 0, or no room under per-fragment) the SSIM linear in log triangles, as the sweep's search reads it."""
    values = fragment - gap
    match = [i for i, v in enumerate(values) if v >= goal]
    if not match:
        return None
    i = match[0]
    below = [j for j in range(i) if values[j] < goal]
    if not below:
        return float(fractions[i])
    j = below[-1]
    lo, hi = math.log(fractions[j]), math.log(fractions[i])
    room = fragment[i] - goal
    if gap[i] > 0 and gap[j] > gap[i] and room > 0:
        share = math.log(gap[j] / room) / math.log(gap[j] / gap[i])
    else:
        share = (goal - values[j]) / (values[i] - values[j]) if values[i] > values[j] else 1.0
    return float(math.exp(lo + min(max(share, 0.0), 1.0) * (hi - lo)))


def prediction_words(record: dict | None, candidate: str = "integral") -> str:
    """A prediction record's crossover in words: 'predicted 1.6x [1.2, 2.2]', 'predicted: beyond the ladder',
    or '' where there is none. record : one sampling's entry of predict.json (or results.json's prediction)."""
    if not record:
        return ""
    entry = record.get("candidates", {}).get(candidate, record) if candidate else record
    value = entry.get("crossover")
    if value is None:
        words = entry.get("words") or record.get("words") or ""
        return f"predicted: {words.split(':')[0]}" if words else ""
    estimate, low, high = value
    return f"predicted {estimate:.3g}x [{low:.3g}, {high:.3g}]"


def _original_index(fractions) -> int:
    """The level the seed question starts from: the original, or the level nearest it (bench.analysis.findings)."""
    return int(np.argmin([abs(math.log(f)) for f in fractions]))


def mesh_edges(mesh: LevelMesh) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each edge of the index mesh once: (corners (e, 2) int, first triangle (e,), second triangle (e,) or -1 on
    a border). A border is the mesh's own edge, a part's, or a crease where the normals are split."""
    tris = mesh.triangles.astype(np.int64)
    ends = tris.ravel(), np.roll(tris, -1, axis=1).ravel()
    pairs = np.stack([np.minimum(*ends), np.maximum(*ends)], axis=1)  # each edge's two corners, in order
    owner = np.repeat(np.arange(len(tris)), 3)
    key = pairs[:, 0] * (int(pairs.max()) + 1) + pairs[:, 1]
    order = np.argsort(key, kind="stable")
    key, pairs, owner = key[order], np.take(pairs, order, axis=0), owner[order]
    first = np.concatenate([[True], key[1:] != key[:-1]])
    starts = np.flatnonzero(first)
    second = np.full(len(starts), -1)
    shared = np.flatnonzero(~first)  # the second triangle of an edge follows its first
    second[np.searchsorted(starts, shared, side="right") - 1] = owner[shared]
    return pairs[starts], owner[starts], second


def edge_statistic(mesh: LevelMesh, edges: tuple, setup: ViewSetup) -> float:
    """Discontinuities that one sample a pixel aliases, in the highlight mask: the length in pixels of the
    borders and silhouettes (edges whose two triangles face apart) of `mesh`, each weighted by the squared
    luminance of per-vertex shading at its ends, per mask pixel."""
    corners, first, second = edges
    p_view = _to_view(setup.modelview, mesh.positions.astype(np.float64))
    at = np.take(p_view, mesh.triangles.ravel(), axis=0).reshape(-1, 3, 3)  # gathered once
    face = np.cross(at[:, 1] - at[:, 0], at[:, 2] - at[:, 0])
    facing = np.einsum("ij,ij->i", face, -mean3(at)) > 0
    apart = (second < 0) | (facing[first] != facing[np.maximum(second, 0)])
    ends = corners[apart]
    xy, front = _project(setup, p_view.reshape(-1, 3))
    length = np.linalg.norm(xy[ends[:, 0]] - xy[ends[:, 1]], axis=1)
    middle = 0.5 * (p_view[ends[:, 0]] + p_view[ends[:, 1]])
    pix, inside = _pixels(setup, middle)
    seen = inside & (-middle[:, 2] <= setup.depth[pix[:, 0], pix[:, 1]] + DEPTH_TOLERANCE * setup.radius)
    seen &= setup.mask[pix[:, 0], pix[:, 1]] & front[ends].all(axis=1)
    if not seen.any():
        return 0.0
    ends, length = ends[seen], np.minimum(length[seen], max(setup.size))
    tri = first[apart][seen]
    normals = _rows(mesh.normals[ends].reshape(-1, 3).astype(np.float64), setup.modelview[:3, :3]).reshape(-1, 2, 3)
    normals /= np.maximum(norm3(normals)[..., None], 1e-300)
    lum = np.stack([_shade_lum(p_view[ends[:, i]], normals[:, i], tuple(m[mesh.part[tri]] for m in mesh.materials),
                               setup.lights, setup.attenuation) for i in (0, 1)], axis=1)
    return float((length * (lum ** 2).mean(axis=1)).sum() / max(setup.mask_pixels, 1))


def size_statistics(meshes_: list[LevelMesh], scene: Scene, size, model: Model, frame: tuple,
                    diagonal: float) -> tuple[list[list[dict | None]], list[str]]:
    """Per level, per view, the statistics (None where the view has no highlight), and the views' reasons. The
    edge statistic (edge_statistic) is the original's (or the level nearest it), for every level of a view."""
    rng = np.random.default_rng(0)
    out: list[list[dict | None]] = [[] for _ in meshes_]
    reasons = []
    base = meshes_[_original_index([m.fraction for m in meshes_])]
    edges = mesh_edges(base)
    for view in range(len(scene.views)):
        setup = view_setup(meshes_[-1], scene, view, size, frame, model)
        reasons.append(setup.reason)
        px = pixels_per_unit(scene, view, size, frame[1]) * diagonal
        along = 0.0 if setup.mask is None else edge_statistic(base, edges, setup)
        for i, mesh in enumerate(meshes_):
            out[i].append(None if setup.mask is None else
                          {**level_statistics(evaluate(mesh, setup, scene, rng), setup, mesh.hausdorff * px),
                           "edges": along})
    return out, reasons


def sampling_record(meshes_, stats, sampling: str, fit: PredictorFit | None = None) -> dict:
    """One sampling at one size: each level's predicted SSIMs (mean over the views with highlights, and each
    view's) and each candidate's crossover. meshes_ : LevelMesh (or anything with label, fraction and
    triangle_count) per level, coarse to fine; stats : size_statistics' per level, per view."""
    fractions = [m.fraction for m in meshes_]
    levels, means = [], {c: [] for c in CANDIDATES}
    for mesh, per_view in zip(meshes_, stats):
        views = [predicted_ssim(s, sampling, fit) if s is not None else None for s in per_view]
        seen = [v for v in views if v is not None]
        mean = {c: tuple(float(np.mean([v[c][i] for v in seen])) for i in (0, 1)) for c in CANDIDATES}
        for c in CANDIDATES:
            means[c].append(mean[c])
        levels.append({"lod": mesh.label, "fraction": mesh.fraction, "triangles": mesh.triangle_count,
                       "ssim": {c: {"vertex": mean[c][0], "fragment": mean[c][1]} for c in CANDIDATES},
                       "views": [None if s is None else {**s, "ssim": {c: list(v[c]) for c in CANDIDATES}}
                                 for s, v in zip(per_view, views)]})
    at = _original_index(fractions)
    candidates = {}
    for c in CANDIDATES:
        goal = means[c][at][1] - MATCH_TOLERANCE
        value, words = crossover(fractions, [m[1] for m in means[c]], [m[1] - m[0] for m in means[c]], goal,
                                 (fit or PredictorFit()).spread)
        candidates[c] = {"crossover": None if value is None else list(value), "words": words}
    return {"sampling": sampling, "level": meshes_[at].label, **candidates[BEST],
            "candidates": candidates, "levels": levels}


#: The candidate whose crossover is the prediction's own (predict.json's top-level `crossover`).
BEST = "integral"


def predict(levels, scene: Scene, sizes, samplings, model: Model, *, frame="body") -> dict:
    """The prediction document (predict.json) for a ladder (meshes.Level, coarse to fine; the finest stands for
    the reference) of `model`, at each size (width, height) and sampling name. frame : what the views frame, a
    meshes.FRAMINGS name or the (center, radius) the sweep frames every level by."""
    if not levels:
        raise PredictError("no level to predict; give --levels")
    doc = {"kind": "shadebench prediction", "model": model.name, "scene": scene.source, "candidate": BEST,
           "constants": constants(), "sizes": []}
    why = specular_words(model, scene)
    if why:
        return {**doc, "nothing_to_match": why}
    framed = framing(model, frame=frame, warn=False) if isinstance(frame, str) else tuple(frame)
    meshes_ = [level_mesh(lv.model, scene, label=lv.label, fraction=lv.fraction, hausdorff=lv.hausdorff_mean)
               for lv in levels]
    for size in sizes:
        stats, reasons = size_statistics(meshes_, scene, size, model, framed[:2], model.diagonal)
        entry = {"width": int(size[0]), "height": int(size[1]), "views": [r or "" for r in reasons]}
        if all(reasons):
            entry.update(nothing_to_match="; ".join(reasons), per_sampling=[])
        else:
            entry["per_sampling"] = [sampling_record(meshes_, stats, s) for s in samplings]
        doc["sizes"].append(entry)
    return doc


def constants() -> dict:
    """The fitted constants the prediction used (docs/PREDICTION.md)."""
    return {**PredictorFit().as_json(), "match_tolerance": MATCH_TOLERANCE}


def text(doc: dict) -> str:
    """The prediction as lines for a terminal: per size and sampling, each level's SSIMs and the crossover."""
    lines = [f"{doc['model']}: predicted highlight SSIM against the reference (no GL draw; candidate {BEST}, "
             f"blythe and the geometric baseline beside it)"]
    if doc.get("nothing_to_match"):
        return "\n".join(lines + [f"nothing to match: {doc['nothing_to_match']}"])
    for size in doc["sizes"]:
        if size.get("nothing_to_match"):
            lines.append(f"{size['width']}x{size['height']}: nothing to match: {size['nothing_to_match']}")
        for rec in size["per_sampling"]:
            lines.append(f"{size['width']}x{size['height']} sampling {rec['sampling']} (match per-fragment at "
                         f"{rec['level']}):")
            lines.append("  level        triangles  vertex  fragment  | blythe vertex  geometric vertex  "
                         "turn/lobe (per view)")
            for lv in rec["levels"]:
                s = lv["ssim"]
                ratios = " ".join("-" if v is None else f"{v['turn_over_lobe']:.2f}" for v in lv["views"])
                lines.append(f"  {lv['lod']:<11} {lv['triangles']:>10}  {s[BEST]['vertex']:.4f}  "
                             f"{s[BEST]['fragment']:.4f}    | {s['blythe']['vertex']:.4f}         "
                             f"{s['geometric']['vertex']:.4f}            {ratios}")
            for c in CANDIDATES:
                got = rec["candidates"][c]
                words = prediction_words(got, None) or "-"
                extra = f" ({got['words']})" if got["words"] and got["crossover"] is not None else ""
                lines.append(f"  crossover ({c}): {words}{extra}")
    return "\n".join(lines)


def prediction_record(doc: dict, seconds: float):
    """The prediction document as results.json keeps it (bench.results.document.PredictionRecord): per size and
    sampling the best candidate's crossover and words."""
    from .results.document import PredictedCrossover, PredictionRecord
    crossovers = tuple(PredictedCrossover(size["width"], size["height"], rec["sampling"], rec["level"],
                                          None if rec["crossover"] is None else tuple(rec["crossover"]),
                                          rec["words"])
                       for size in doc["sizes"] for rec in size["per_sampling"])
    return PredictionRecord(doc["candidate"], float(seconds), doc.get("nothing_to_match"), crossovers)
