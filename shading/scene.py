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
    name = "front-left"                # how results and the report name it, once a scene (default: none;
                                       # an unnamed view is known by its index)

    [[lights]]                         # default: one white point light at the eye, as in the lab
    position = [0.0, 0.0, 0.0]         # view space (the eye is the origin) unless space = "world"
    space = "view"
    color = [1.0, 1.0, 1.0]
    intensity = 1.0

    [materials.NAME]                   # overrides for a material by name: ka, kd, ks, ns, opacity
    ks = [0.0, 0.0, 0.0]               # (a NAME the model lacks: see unknown_material_overrides)

    [regions]                          # default: DEFAULT_REGIONS, for car models; `all` is always there
    headlights = ["*headlight*", "*glassLight*"]   # name = list of case-insensitive globs over part names
    glass = ["*glass*"]

Every number must be finite (nan and inf are an error naming the key, and so is one beyond a GL float, 3.4e38),
and of the type shown (azimuth = "35" is an error, not a string angle). A [regions] table replaces the default
regions; `all = ["*"]` is added unless the file defines `all` itself. region_parts(scene, part_names) resolves
the patterns.
"""
from __future__ import annotations

import fnmatch
import math
import tomllib
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path

import numpy as np

from meshes import limits

from .errors import ShadingError


def _number(value, where: str) -> float:
    """value as a finite float; a string, a bool or nan/inf is a ShadingError naming `where`."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ShadingError(f"{where} must be a number, got {value!r} ({type(value).__name__}); write it without "
                           "quotes, e.g. 35.0")
    if not math.isfinite(value):
        raise ShadingError(f"{where} must be a finite number, got {value!r}")
    return float(value)


def _triple(value, where: str) -> tuple[float, float, float]:
    """value as 3 finite floats; anything else (a string, bools, nan) is a ShadingError naming `where`."""
    ok = isinstance(value, (list, tuple, np.ndarray)) and len(value) == 3 and all(
        not isinstance(v, (bool, str)) and isinstance(v, (int, float, np.integer, np.floating)) for v in value)
    if not ok or not np.isfinite(np.asarray(value, dtype=np.float64)).all():
        raise ShadingError(f"{where} must be a list of 3 numbers, all finite, got {value!r}")
    return tuple(float(v) for v in value)  # type: ignore[return-value]


@dataclass(frozen=True)
class View:
    """A camera orbiting the model's bounding sphere. Angles in degrees; distance in radii (> 1)."""

    azimuth: float = 35.0
    elevation: float = 12.0
    distance: float = 2.6
    fov: float = 30.0
    name: str = ""

    def __post_init__(self):
        where = f"view {self.name}" if isinstance(self.name, str) and self.name else "view"
        for key in ("azimuth", "elevation", "distance", "fov"):
            object.__setattr__(self, key, _number(getattr(self, key), f"{where}: {key}"))
        if not isinstance(self.name, str):
            raise ShadingError(f"view: name must be a string, got {self.name!r}")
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
        object.__setattr__(self, "intensity", _number(self.intensity, "light: intensity"))
        object.__setattr__(self, "position", _triple(self.position, "light: position"))
        object.__setattr__(self, "color", _triple(self.color, "light: color"))
        if self.space not in ("view", "world"):
            raise ShadingError(f"light: space must be 'view' or 'world', got {self.space!r}")
        if self.intensity < 0:
            raise ShadingError(f"light: intensity must be >= 0, got {self.intensity}")

    @property
    def radiance(self) -> np.ndarray:
        return np.asarray(self.color, dtype=np.float64) * self.intensity


DEFAULT_VIEWS = (View(35.0, 12.0, name="front-left"), View(0.0, 8.0, name="front"),
                 View(120.0, 20.0, name="rear-right"))

#: Regions of a car from its parts' names (case-insensitive globs), for nissan-gtr's aliases
#: ("..._BODY_headlight-_...", "..._LIGHT-etc_glassLight", "..._LIGHT-etc_tail-lamp_..._redGlass",
#: "..._door-glass_...", "..._roof_paint", "..._Reifen1_rubber", "..._Felge1_rims") and builtin:car's part
#: names ("headlight_left", "glass", "taillight_left", "body", "tyre_front_left", "rim_front_left"). Several
#: patterns of one region serve different naming conventions, so a default pattern that matches nothing is
#: not reported while its region matches something (see region_parts). Regions may overlap.
DEFAULT_REGIONS = {
    "headlights": ("*headlight*", "*glassLight*"),
    "taillights": ("*taillight*", "*tail-lamp*", "*rear-lamp*"),
    "glass": ("*glass*",),
    "body": ("*paint*", "body"),
    "wheels": ("*tyre*", "*rim*", "*Reifen*", "*Felge*"),
    "all": ("*",),
}


def _check_regions(regions, where: str) -> dict[str, tuple[str, ...]]:
    """regions as {name: (pattern, ...)}, checked: a table of non-empty names to non-empty lists of strings."""
    if not isinstance(regions, dict):
        raise ShadingError(f"{where}: regions must be a table of name = [\"pattern\", ...], got {regions!r}")
    out = {}
    for name, patterns in regions.items():
        if not isinstance(name, str) or not name.strip():
            raise ShadingError(f"{where}: regions: a region name must be a non-empty string, got {name!r}")
        if isinstance(patterns, str) or not isinstance(patterns, (list, tuple)) or not patterns:
            raise ShadingError(f"{where}: regions.{name} must be a non-empty list of name patterns such as "
                               f"[\"*headlight*\"], got {patterns!r}")
        bad = [p for p in patterns if not isinstance(p, str) or not p]
        if bad:
            raise ShadingError(f"{where}: regions.{name}: every pattern must be a non-empty string, got {bad[0]!r}")
        out[name] = tuple(patterns)
    return out


def _check_view_names(views, where: str) -> None:
    """Refuse two views of one name (compared without case and surrounding spaces): results, the report and the
    answer name a view by it. Unnamed views (no name, or only spaces) are told apart by their index."""
    seen: dict[str, int] = {}
    for i, view in enumerate(views):
        key = view.name.strip().casefold()
        if key and key in seen:
            j = seen[key]
            raise ShadingError(f"{where}: views[{j}] ({views[j].name!r}) and views[{i}] ({view.name!r}) share one "
                               "name; give each view its own name, or leave `name` out (an unnamed view is known "
                               "by its index)")
        seen.setdefault(key, i)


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
    regions: dict = field(default_factory=lambda: dict(DEFAULT_REGIONS))

    def __post_init__(self):
        for key in ("coefficients", "ambient", "background"):
            object.__setattr__(self, key, _triple(getattr(self, key), f"{self.source}: {key}"))
        distance = _number(self.attenuation_distance, f"{self.source}: attenuation_distance")
        if not distance > 0:
            raise ShadingError(f"{self.source}: attenuation_distance must be > 0 (in bounding radii), got {distance}")
        object.__setattr__(self, "attenuation_distance", distance)
        object.__setattr__(self, "regions", _check_regions(self.regions, self.source))
        if not isinstance(self.materials, dict):
            raise ShadingError(f"{self.source}: materials must be a table of [materials.NAME] tables, got "
                               f"{self.materials!r}")
        if not self.views:
            raise ShadingError(f"{self.source}: a scene needs at least one view")
        _check_view_names(self.views, self.source)
        if not self.lights:
            raise ShadingError(f"{self.source}: a scene needs at least one light")
        w, h = self.resolution
        low, high = limits.MIN_PICTURE_SIDE, limits.MAX_FRAMEBUFFER_SIDE
        if not (low <= w <= high and low <= h <= high):
            raise ShadingError(f"{self.source}: resolution must be within {low}..{high} pixels a side, got {w}x{h}")

    def to_dict(self) -> dict:
        """A JSON-able description, for results files."""
        return asdict(self)

    def with_resolution(self, width: int, height: int) -> "Scene":
        return replace(self, resolution=(int(width), int(height)))


#: The largest float32: the GPU reads every scene number as one, so a larger one (finite to TOML) would be inf.
GL_FLOAT_MAX = float(np.finfo(np.float32).max)


def _non_finite(data, where: str) -> None:
    """Refuse nan and inf anywhere in the parsed TOML, and a number beyond GL_FLOAT_MAX (inf on the GPU), naming the
    key (TOML allows them; a scene does not)."""
    items = data.items() if isinstance(data, dict) else enumerate(data) if isinstance(data, list) else ()
    for key, value in items:
        at = f"{where}[{key}]" if isinstance(data, list) else f"{where}.{key}" if where else str(key)
        if isinstance(value, float) and not math.isfinite(value):
            raise ShadingError(f"{at} is {value}; every number in a scene must be finite")
        if isinstance(value, (int, float)) and not isinstance(value, bool) and abs(value) > GL_FLOAT_MAX:
            raise ShadingError(f"{at} is {value:g}, beyond a GL float (at most {GL_FLOAT_MAX:.2g} either way), where "
                               "it would be inf; every number in a scene must be finite as the GPU reads it")
        _non_finite(value, at)


def read_toml(path: Path, what: str, error: type[Exception] = ShadingError) -> dict:
    """A TOML file (a scene file, a suite file: `what`), or `error` naming the file and what is wrong. Only a
    regular file is read, and at most meshes.limits.MAX_FILE_BYTES of it (a FIFO or /dev/zero is refused, not
    waited on or read without end)."""
    from meshes import MeshError
    from meshes.limits import read_regular
    try:
        data = read_regular(path)
    except OSError as e:
        raise error(f"{path}: cannot read the {what} file ({e.strerror or e})") from None
    except MeshError as e:  # meshes.limits.LimitError: not a regular file, or too large
        raise error(f"cannot read the {what} file: {e}") from None
    try:
        return tomllib.loads(data.decode("utf-8"))
    except UnicodeDecodeError:
        raise error(f"{path}: not UTF-8 text; a {what} file is TOML text") from None
    except tomllib.TOMLDecodeError as e:
        raise error(f"{path}: invalid TOML ({e})") from None


def load_scene(path) -> Scene:
    """A Scene from a TOML file (see the module docstring); unknown keys, wrong types and non-finite numbers
    are an error naming the file and the key. The path is made absolute where it enters (a relative one is taken
    from the working folder), so that the scene's `source` names the same file from any process."""
    path = Path(path).expanduser().absolute()
    data = read_toml(path, "scene")
    known = {f.name for f in fields(Scene)} - {"source"}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ShadingError(f"{path}: unknown key(s) {', '.join(unknown)}; known keys are {', '.join(sorted(known))}")
    try:
        _non_finite(data, "")
    except ShadingError as e:
        raise ShadingError(f"{path}: {e}") from None
    try:
        kwargs = _scene_values(data, path)
    except (TypeError, ValueError) as e:
        if isinstance(e, ShadingError):
            raise
        raise ShadingError(f"{path}: {e}") from None
    return Scene(**kwargs)


def _scene_values(data: dict, path: Path) -> dict:
    """The Scene keyword arguments of a parsed scene file, each checked where it is read."""
    kwargs: dict = {"source": str(path)}
    for key in ("coefficients", "ambient", "background"):
        if key in data:
            kwargs[key] = _triple(data[key], f"{path}: {key}")
    for key in ("attenuation", "two_sided"):
        if key in data:
            if not isinstance(data[key], bool):
                raise ShadingError(f"{path}: {key} must be true or false, got {data[key]!r}")
            kwargs[key] = data[key]
    if "attenuation_distance" in data:
        kwargs["attenuation_distance"] = _number(data["attenuation_distance"], f"{path}: attenuation_distance")
    if "resolution" in data:
        r = data["resolution"]
        if not (isinstance(r, list) and len(r) == 2 and all(isinstance(v, int) and not isinstance(v, bool)
                                                            for v in r)):
            raise ShadingError(f"{path}: resolution must be [width, height] in pixels, got {r!r}")
        kwargs["resolution"] = tuple(r)
    if "views" in data:
        kwargs["views"] = tuple(_make(View, _keys(v, View, f"{path}: views[{i}]"), f"{path}: views[{i}]")
                                for i, v in enumerate(_tables(data["views"], f"{path}: views", "[[views]]")))
    if "lights" in data:
        kwargs["lights"] = tuple(_make(Light, _keys(v, Light, f"{path}: lights[{i}]"), f"{path}: lights[{i}]")
                                 for i, v in enumerate(_tables(data["lights"], f"{path}: lights", "[[lights]]")))
    if "materials" in data:
        kwargs["materials"] = _material_overrides(data["materials"], path)
    if "regions" in data:
        regions = _check_regions(data["regions"], str(path))
        kwargs["regions"] = regions if "all" in regions else {**regions, "all": ("*",)}
    return kwargs


def _tables(value, where: str, form: str) -> list:
    if not isinstance(value, list):
        raise ShadingError(f"{where} must be an array of tables ({form} sections), got {value!r}")
    return value


def _material_overrides(value, path: Path) -> dict:
    """[materials.NAME] tables, each key checked as meshes.Material checks it (ranges included)."""
    from meshes import Material, MeshError
    if not isinstance(value, dict):
        raise ShadingError(f"{path}: materials must be a table of [materials.NAME] tables (overrides of ka, kd, "
                           f"ks, ns, opacity), got {value!r}")
    allowed = {"ka", "kd", "ks", "ns", "opacity"}
    out = {}
    for name, override in value.items():
        if not isinstance(override, dict):
            raise ShadingError(f"{path}: materials.{name} must be a table such as [materials.{name}] ks = [0, 0, 0], "
                               f"got {override!r}")
        bad = sorted(set(override) - allowed)
        if bad:
            raise ShadingError(f"{path}: materials.{name}: unknown key(s) {', '.join(bad)}; use "
                               f"{', '.join(sorted(allowed))}")
        for key in sorted(set(override) & {"ka", "kd", "ks"}):
            _triple(override[key], f"{path}: materials.{name}.{key}")
        for key in sorted(set(override) & {"ns", "opacity"}):
            _number(override[key], f"{path}: materials.{name}.{key}")
        try:
            Material(name, **override)
        except MeshError as e:
            raise ShadingError(f"{path}: materials.{name}: {e}") from None
        out[name] = dict(override)
    return out


def unknown_material_overrides(scene: Scene, materials) -> list[str]:
    """Names of the scene's [materials.NAME] overrides that no material of the model carries (a typo, or a
    scene meant for another model): the caller warns once, naming them. materials : iterable of
    meshes.Material or of names."""
    names = {getattr(m, "name", m) for m in materials}
    return sorted(set(scene.materials) - names)


def region_parts(scene: Scene, part_names) -> tuple[dict[str, list[int]], list[str]]:
    """The parts of each of the scene's regions, and the patterns that matched no part.

    part_names : sequence of str, the model's part names in order
    Returns ({region: sorted part indices}, in the scene's order; unmatched patterns as "region: pattern").
    A pattern is a case-insensitive glob (fnmatch: *, ?, [seq]) over the whole name. A pattern of a default
    region (DEFAULT_REGIONS, unchanged) is reported only when its whole region matched nothing, since the
    defaults carry patterns for several naming conventions. The caller warns once, naming them.
    """
    names = [str(n).lower() for n in part_names]
    regions, unmatched = {}, []
    for region, patterns in scene.regions.items():
        hits = {pattern: [i for i, n in enumerate(names) if fnmatch.fnmatchcase(n, pattern.lower())]
                for pattern in patterns}
        regions[region] = sorted(set().union(*hits.values()))
        default = DEFAULT_REGIONS.get(region) == tuple(patterns)
        if not (default and regions[region]):
            unmatched += [f"{region}: {p}" for p, found in hits.items() if not found]
    return regions, unmatched


def regions_warning(scene: Scene, model_name: str, parts: dict, unmatched: list[str]) -> str | None:
    """The one warning about regions that match nothing on a model, or None.

    parts, unmatched : what region_parts returned. With the default regions (DEFAULT_REGIONS, as the default
    scene has them), a model that has none of a car's part names (builtin:sphere) is told so once, briefly,
    and a model that has some is told which default regions it lacks; a scene's own regions name each pattern
    that matched no part."""
    if scene.regions == DEFAULT_REGIONS:
        empty = [name for name in DEFAULT_REGIONS if name != "all" and not parts.get(name)]
        if len(empty) == len(DEFAULT_REGIONS) - 1:
            return (f"{model_name} has none of the default regions (a car's part names); only `all` is measured "
                    "(a scene file's [regions] names its parts)")
        return f"{model_name} has no part of the default region(s) {', '.join(empty)}" if empty else None
    if unmatched:
        return f"region pattern(s) matching no part of {model_name}: {', '.join(unmatched)}"
    return None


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
