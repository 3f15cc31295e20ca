"""Scenes: camera views orbiting the model, lights, coefficients, options; loadable from TOML.

A scene file (every key optional; the defaults are the values below):

    resolution = [1280, 720]
    background = [0.08, 0.08, 0.1]
    coefficients = [1.0, 1.0, 1.0]     # Ca, Cd, Cs
    ambient = [0.0, 0.0, 0.0]          # La; the lab's Ia = Li*Ka uses the light's own colour: set it to that
    attenuation = false                # Li / d^2
    attenuation_distance = 1.0         # with attenuation, Li is scaled by this^2 times the bounding radius^2
    two_sided = true                   # light back faces of open parts with the flipped normal

    [[views]]                          # default: three views, see DEFAULT_VIEWS
    azimuth = 35.0                     # degrees around +Y from +Z (the front)
    elevation = 12.0                   # degrees above the horizon
    distance = 2.6                     # in bounding-sphere radii from the centre
    fov = 30.0                         # vertical field of view, degrees

    [[lights]]                         # default: one white point light at the eye, as in the lab
    position = [0.0, 0.0, 0.0]         # view space (the eye is the origin) unless space = "world"
    space = "view"
    color = [1.0, 1.0, 1.0]
    intensity = 1.0

    [materials.NAME]                   # overrides for a material by name: ka, kd, ks, ns, opacity
    ks = [0.0, 0.0, 0.0]
"""
from __future__ import annotations

import tomllib
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path

import numpy as np

from .errors import ShadingError


@dataclass(frozen=True)
class View:
    """A camera orbiting the model's bounding sphere. Angles in degrees; distance in radii (> 1)."""

    azimuth: float = 35.0
    elevation: float = 12.0
    distance: float = 2.6
    fov: float = 30.0
    name: str = ""

    def __post_init__(self):
        if not 1.0 < self.distance < 1e4:
            raise ShadingError(f"view {self.name or self.azimuth}: distance must be in (1, 1e4) radii, got "
                               f"{self.distance}")
        if not 1.0 <= self.fov <= 170.0:
            raise ShadingError(f"view: fov must be in [1, 170] degrees, got {self.fov}")
        if not -89.9 <= self.elevation <= 89.9:
            raise ShadingError(f"view: elevation must be in [-89.9, 89.9] degrees, got {self.elevation}")


@dataclass(frozen=True)
class Light:
    """A point light. position in view space (eye at the origin) or world space; colour times intensity is Li."""

    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    color: tuple[float, float, float] = (1.0, 1.0, 1.0)
    intensity: float = 1.0
    space: str = "view"

    def __post_init__(self):
        if self.space not in ("view", "world"):
            raise ShadingError(f"light: space must be 'view' or 'world', got {self.space!r}")
        if self.intensity < 0:
            raise ShadingError(f"light: intensity must be >= 0, got {self.intensity}")

    @property
    def radiance(self) -> np.ndarray:
        return np.asarray(self.color, dtype=np.float64) * self.intensity


DEFAULT_VIEWS = (View(35.0, 12.0, name="front-left"), View(0.0, 8.0, name="front"),
                 View(120.0, 20.0, name="rear-right"))


@dataclass(frozen=True)
class Scene:
    views: tuple[View, ...] = DEFAULT_VIEWS
    lights: tuple[Light, ...] = (Light(),)
    coefficients: tuple[float, float, float] = (1.0, 1.0, 1.0)
    ambient: tuple[float, float, float] = (0.0, 0.0, 0.0)
    attenuation: bool = False
    attenuation_distance: float = 1.0
    two_sided: bool = True
    resolution: tuple[int, int] = (1280, 720)
    background: tuple[float, float, float] = (0.08, 0.08, 0.1)
    materials: dict = field(default_factory=dict)
    source: str = "defaults"

    def __post_init__(self):
        if not self.views:
            raise ShadingError(f"{self.source}: a scene needs at least one view")
        if not self.lights:
            raise ShadingError(f"{self.source}: a scene needs at least one light")
        w, h = self.resolution
        if not (16 <= w <= 16384 and 16 <= h <= 16384):
            raise ShadingError(f"{self.source}: resolution must be within 16..16384 pixels a side, got {w}x{h}")

    def to_dict(self) -> dict:
        """A JSON-able description, for results files."""
        return asdict(self)

    def with_resolution(self, width: int, height: int) -> "Scene":
        return replace(self, resolution=(int(width), int(height)))


def _triple(value, where: str) -> tuple[float, float, float]:
    try:
        t = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        t = ()
    if len(t) != 3 or not np.isfinite(t).all():
        raise ShadingError(f"{where} must be a list of 3 numbers, got {value!r}")
    return t  # type: ignore[return-value]


def load_scene(path) -> Scene:
    """A Scene from a TOML file (see the module docstring); unknown keys are an error naming them."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except OSError as e:
        raise ShadingError(f"{path}: cannot read the scene file ({e.strerror})") from None
    except tomllib.TOMLDecodeError as e:
        raise ShadingError(f"{path}: invalid TOML ({e})") from None
    known = {f.name for f in fields(Scene)} - {"source"}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ShadingError(f"{path}: unknown key(s) {', '.join(unknown)}; known keys are {', '.join(sorted(known))}")
    kwargs: dict = {"source": str(path)}
    try:
        for key in ("coefficients", "ambient", "background"):
            if key in data:
                kwargs[key] = _triple(data[key], f"{path}: {key}")
        for key in ("attenuation", "two_sided"):
            if key in data:
                if not isinstance(data[key], bool):
                    raise ShadingError(f"{path}: {key} must be true or false, got {data[key]!r}")
                kwargs[key] = data[key]
        if "attenuation_distance" in data:
            kwargs["attenuation_distance"] = float(data["attenuation_distance"])
        if "resolution" in data:
            r = data["resolution"]
            if not (isinstance(r, list) and len(r) == 2 and all(isinstance(v, int) for v in r)):
                raise ShadingError(f"{path}: resolution must be [width, height] in pixels, got {r!r}")
            kwargs["resolution"] = tuple(r)
        if "views" in data:
            kwargs["views"] = tuple(_make(View, _keys(v, View, f"{path}: views[{i}]"), f"{path}: views[{i}]")
                                    for i, v in enumerate(data["views"]))
        if "lights" in data:
            lights = []
            for i, v in enumerate(data["lights"]):
                v = _keys(v, Light, f"{path}: lights[{i}]")
                for key in ("position", "color"):
                    if key in v:
                        v[key] = _triple(v[key], f"{path}: lights[{i}].{key}")
                lights.append(_make(Light, v, f"{path}: lights[{i}]"))
            kwargs["lights"] = tuple(lights)
        if "materials" in data:
            allowed = {"ka", "kd", "ks", "ns", "opacity"}
            for name, override in data["materials"].items():
                bad = sorted(set(override) - allowed)
                if bad:
                    raise ShadingError(f"{path}: materials.{name}: unknown key(s) {', '.join(bad)}; use "
                                       f"{', '.join(sorted(allowed))}")
            kwargs["materials"] = {k: dict(v) for k, v in data["materials"].items()}
    except (TypeError, ValueError) as e:
        if isinstance(e, ShadingError):
            raise
        raise ShadingError(f"{path}: {e}") from None
    return Scene(**kwargs)


def _make(cls, values: dict, where: str):
    """cls(**values), with a constructor's error prefixed by where it came from."""
    try:
        return cls(**values)
    except ShadingError as e:
        raise ShadingError(f"{where}: {e}") from None


def _keys(table, cls, where: str) -> dict:
    if not isinstance(table, dict):
        raise ShadingError(f"{where} must be a table")
    allowed = {f.name for f in fields(cls)}
    bad = sorted(set(table) - allowed)
    if bad:
        raise ShadingError(f"{where}: unknown key(s) {', '.join(bad)}; use {', '.join(sorted(allowed))}")
    return dict(table)


# Camera math, float64 on the CPU.

def look_at(eye, target, up=(0.0, 1.0, 0.0)) -> np.ndarray:
    """World-to-view (4, 4) float64: the eye at the origin looking down -Z, up +Y."""
    eye, target, up = (np.asarray(v, dtype=np.float64) for v in (eye, target, up))
    f = target - eye
    f /= np.linalg.norm(f)
    s = np.cross(f, up)
    if np.linalg.norm(s) < 1e-9:  # looking straight along up
        s = np.cross(f, (0.0, 0.0, 1.0))
    s /= np.linalg.norm(s)
    u = np.cross(s, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = s, u, -f
    m[:3, 3] = -m[:3, :3] @ eye
    return m


def perspective(fov_deg: float, aspect: float, near: float, far: float) -> np.ndarray:
    """OpenGL projection (4, 4) float64."""
    f = 1.0 / np.tan(np.radians(fov_deg) / 2.0)
    m = np.zeros((4, 4))
    m[0, 0], m[1, 1] = f / aspect, f
    m[2, 2], m[2, 3] = (far + near) / (near - far), 2.0 * far * near / (near - far)
    m[3, 2] = -1.0
    return m


@dataclass(frozen=True)
class Camera:
    view: np.ndarray        # (4, 4) world to view
    projection: np.ndarray  # (4, 4)
    near: float
    far: float
    eye: np.ndarray         # (3,) world


def camera_for(view: View, center, radius: float, aspect: float) -> Camera:
    """The camera of `view` around a bounding sphere; near and far hug the sphere (no wasted depth range)."""
    center = np.asarray(center, dtype=np.float64)
    az, el = np.radians(view.azimuth), np.radians(view.elevation)
    direction = np.array([np.cos(el) * np.sin(az), np.sin(el), np.cos(el) * np.cos(az)])
    distance = view.distance * radius
    eye = center + distance * direction
    far = distance + radius * 1.01
    near = max(distance - radius * 1.01, far * 1e-3)
    return Camera(look_at(eye, center), perspective(view.fov, aspect, near, far), near, far, eye)
