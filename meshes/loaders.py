"""Loading models: the multi-part JSON car format (.zip, folder, one file), trimesh formats, builtins.

Every problem in the data raises MeshError where it is read, naming the file (and zip entry), the field and
the fix. Empty or triangle-less parts are skipped with a warning that names them.
"""
from __future__ import annotations

import json
import re
import warnings
import zipfile
from pathlib import Path, PurePosixPath

import numpy as np

from . import cache
from . import tolerances as tol
from .model import Diagnostics, Material, MeshError, Model, Part
from .normals import normals_and_valid

TRIMESH_SUFFIXES = (".obj", ".ply", ".stl", ".gltf", ".glb", ".off")

#: Defaults for a JSON part that does not say, and for trimesh files without materials.
DEFAULT_MATERIAL = dict(ka=(0.0, 0.0, 0.0), kd=(0.8, 0.8, 0.8), ks=(0.0, 0.0, 0.0), ns=1.0, opacity=1.0)

_LOADER_VERSION = 1


class MeshWarning(UserWarning):
    """A part or entry that was skipped, or data that was repaired; the message names it."""


def _warn(message: str) -> None:
    warnings.warn(message, MeshWarning, stacklevel=3)


def _numbers(value, where: str, field: str, kind: str) -> np.ndarray:
    """A flat JSON list as a numpy array of `kind` ('float' or 'int'), checked element-wise."""
    if not isinstance(value, list):
        raise MeshError(f"{where}: field {field!r} must be a flat list of numbers, got {type(value).__name__}")
    try:
        a = np.asarray(value)
    except ValueError:
        raise MeshError(f"{where}: field {field!r} must be a flat list of numbers (it holds nested lists)") from None
    if a.size == 0:
        return np.zeros(0, dtype=np.float64 if kind == "float" else np.int64)
    if a.ndim != 1:
        raise MeshError(f"{where}: field {field!r} must be a flat list of numbers, got nesting of shape {a.shape}")
    allowed = "iuf" if kind == "float" else "iu"
    if a.dtype.kind not in allowed:
        bad = next((v for v in value if isinstance(v, bool) or not isinstance(v, (int, float))
                    or (kind == "int" and isinstance(v, float))), None)
        want = "numbers" if kind == "float" else "integers"
        raise MeshError(f"{where}: field {field!r} must hold only {want}; found {bad!r}")
    if len(a) % 3:
        raise MeshError(f"{where}: field {field!r} has length {len(a)}, not a multiple of 3 (x y z triples)")
    return a


def _material(obj: dict, where: str, name: str) -> Material:
    values = dict(DEFAULT_MATERIAL)
    for src, dst in (("Ka", "ka"), ("Kd", "kd"), ("Ks", "ks"), ("Ns", "ns"), ("d", "opacity")):
        if src in obj:
            values[dst] = obj[src]
    for src in ("Ka", "Kd", "Ks"):
        v = obj.get(src)
        if v is not None and (not isinstance(v, list) or len(v) != 3):
            raise MeshError(f"{where}: field {src!r} must be a list of 3 numbers, got {v!r}")
    try:
        return Material(name, **values)
    except MeshError as e:
        raise MeshError(f"{where}: {e}") from None


def parse_part(data: bytes, where: str) -> tuple[Part, Diagnostics] | None:
    """One JSON part file's bytes as a Part and what its normals noticed, or None (with a warning) when it is
    empty or has no triangles."""
    if not data.strip():
        _warn(f"{where}: empty part file, skipped")
        return None
    try:
        obj = json.loads(data)
    except UnicodeDecodeError:
        raise MeshError(f"{where}: not UTF-8 text; the file is not a JSON part") from None
    except json.JSONDecodeError as e:
        raise MeshError(f"{where}: invalid JSON at line {e.lineno} column {e.colno} ({e.msg}); the file is "
                        "broken or cut short, fetch it again") from None
    if not isinstance(obj, dict):
        raise MeshError(f"{where}: a part must be a JSON object with 'vertices' and 'indices', got "
                        f"{type(obj).__name__}")
    for field in ("vertices", "indices"):
        if field not in obj:
            raise MeshError(f"{where}: missing field {field!r}; a part needs 'vertices' and 'indices'")
    vertices = _numbers(obj["vertices"], where, "vertices", "float").astype(np.float64).reshape(-1, 3)
    indices = _numbers(obj["indices"], where, "indices", "int").reshape(-1, 3)
    if not np.isfinite(vertices).all():
        bad = int(np.flatnonzero(~np.isfinite(vertices).all(axis=1))[0])
        raise MeshError(f"{where}: field 'vertices' holds NaN or inf (vertex {bad}); fix or remove that vertex")
    if indices.size:
        if indices.min() < 0:
            raise MeshError(f"{where}: field 'indices' holds a negative index {int(indices.min())}")
        if indices.max() >= len(vertices):
            raise MeshError(f"{where}: field 'indices' holds index {int(indices.max())} but there are only "
                            f"{len(vertices)} vertices")
    name = str(obj.get("alias", PurePosixPath(where.split(":")[-1]).stem))
    if len(indices) == 0:
        _warn(f"{where}: part {name!r} has no triangles, skipped")
        return None
    normals = None
    if "normals" in obj:
        given = _numbers(obj["normals"], where, "normals", "float").astype(np.float64).reshape(-1, 3)
        lengths = np.linalg.norm(given, axis=1) if len(given) else given
        if len(given) == len(vertices) and np.isfinite(given).all() and np.all(
                np.abs(lengths - 1.0) < tol.UNIT_NORMAL_TOL):
            normals = given
        else:
            _warn(f"{where}: field 'normals' is not one unit normal per vertex; computed them instead")
    material = _material(obj, where, name)
    computed, valid, degenerate = normals_and_valid(vertices, indices)
    part = Part(name, vertices, indices, computed if normals is None else normals, material)
    return part, Diagnostics(int((~valid).sum()), degenerate)


def _part_number(name: str) -> int | None:
    m = re.search(r"(\d+)\.json$", name)
    return int(m.group(1)) if m else None


def _natural_key(name: str):
    return [int(s) if s.isdigit() else s for s in re.split(r"(\d+)", name)]


def _zip_entries(path: Path) -> list[tuple[str, bytes]]:
    try:
        archive = zipfile.ZipFile(path)
    except zipfile.BadZipFile:
        raise MeshError(f"{path}: not a valid zip archive (cut short or not a zip); fetch it again") from None
    entries, total = [], 0
    with archive:
        for info in archive.infolist():
            name = info.filename
            pure = PurePosixPath(name.replace("\\", "/"))
            if pure.is_absolute() or ".." in pure.parts or re.match(r"^[A-Za-z]:", name):
                raise MeshError(f"{path}: entry {name!r} points outside the archive (zip-slip); refusing to read "
                                "it, rebuild the archive with relative paths")
            if info.is_dir():
                continue
            if not name.lower().endswith(".json") or pure.name.startswith("._") or "__MACOSX" in pure.parts:
                _warn(f"{path}: entry {name!r} is not a JSON part, skipped")
                continue
            ratio = info.file_size / max(info.compress_size, 1)
            if info.file_size > tol.MAX_ZIP_ENTRY_BYTES or (info.file_size > 1 << 20 and ratio > tol.MAX_ZIP_RATIO):
                raise MeshError(f"{path}: entry {name!r} would inflate to {info.file_size} bytes ({ratio:.0f}x); "
                                f"refusing (limit {tol.MAX_ZIP_ENTRY_BYTES} bytes, {tol.MAX_ZIP_RATIO:.0f}x)")
            try:
                with archive.open(info) as f:
                    data = f.read(tol.MAX_ZIP_ENTRY_BYTES + 1)
            except (zipfile.BadZipFile, EOFError, OSError) as e:
                raise MeshError(f"{path}: entry {name!r} cannot be read ({e}); the archive is damaged, fetch it "
                                "again") from None
            if len(data) > tol.MAX_ZIP_ENTRY_BYTES:
                raise MeshError(f"{path}: entry {name!r} inflates past {tol.MAX_ZIP_ENTRY_BYTES} bytes; refusing")
            total += len(data)
            if total > tol.MAX_ZIP_TOTAL_BYTES:
                raise MeshError(f"{path}: archive inflates past {tol.MAX_ZIP_TOTAL_BYTES} bytes; refusing")
            entries.append((f"{path.name}:{name}", data))
    return entries


def _from_parts(name: str, entries: list[tuple[str, bytes]], source: Path) -> Model:
    entries = sorted(entries, key=lambda e: _natural_key(e[0]))
    parts, skipped, isolated, degenerate = [], [], 0, 0
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", MeshWarning)
        for where, data in entries:
            parsed = parse_part(data, where)
            if parsed is None:
                skipped.append(where)
                continue
            parts.append(parsed[0])
            isolated += parsed[1].isolated_vertices
            degenerate += parsed[1].degenerate_triangles
    for w in caught:
        warnings.warn(w.message, w.category, stacklevel=4)
    numbers = sorted(n for n in (_part_number(w) for w, _ in entries) if n is not None)
    gaps = tuple(sorted(set(range(numbers[0], numbers[-1] + 1)) - set(numbers))) if numbers else ()
    if gaps:
        shown = ", ".join(f"part{g}.json" for g in gaps[:10]) + (" ..." if len(gaps) > 10 else "")
        _warn(f"{source}: part numbering has {len(gaps)} gap(s): {shown} missing")
    if not parts:
        raise MeshError(f"{source}: no usable part (found {len(entries)} JSON file(s), none with triangles); "
                        "point to a folder or archive of partN.json files")
    parts = _name_materials(parts)
    return Model(name, tuple(parts), Diagnostics(isolated, degenerate, tuple(skipped), gaps))


def _name_materials(parts: list[Part]) -> list[Part]:
    """JSON parts carry material values but no material names: name each distinct one mtl00, mtl01, ..."""
    names: dict[tuple, str] = {}
    out = []
    for p in parts:
        label = names.setdefault(p.material.key, f"mtl{len(names):02d}")
        m = p.material
        out.append(Part(p.name, p.positions, p.triangles, p.normals,
                        Material(label, m.ka, m.kd, m.ks, m.ns, m.opacity)))
    return out


def _material_from_trimesh(visual, name: str) -> Material:
    """Map a trimesh material to the lab's Phong terms; see README "Materials from other formats"."""
    mat = getattr(visual, "material", None)
    if mat is None:
        return Material(name, **DEFAULT_MATERIAL)
    if hasattr(mat, "baseColorFactor"):  # glTF PBR: a documented Blinn-Phong approximation
        base = np.asarray(mat.baseColorFactor if mat.baseColorFactor is not None else [255] * 4, dtype=float)
        base = base / 255.0 if base.max() > 1.0 else base
        metal = float(mat.metallicFactor if mat.metallicFactor is not None else 1.0)
        rough = float(mat.roughnessFactor if mat.roughnessFactor is not None else 1.0)
        ks = 0.04 * (1 - metal) + base[:3] * metal
        ns = float(np.clip(2.0 / max(rough, 1e-2) ** 4 - 2.0, 1.0, 1e4))
        alpha = float(base[3]) if getattr(mat, "alphaMode", None) == "BLEND" else 1.0
        return Material(getattr(mat, "name", None) or name, (0, 0, 0), tuple(base[:3] * (1 - metal)), tuple(ks),
                        ns, alpha)

    def rgb(v, default):
        if v is None:
            return default
        a = np.asarray(v, dtype=float).ravel()
        return tuple((a[:3] / 255.0) if a.max() > 1.0 else a[:3])

    diffuse = np.asarray(getattr(mat, "diffuse", [204, 204, 204, 255]), dtype=float).ravel()
    opacity = float(diffuse[3] / 255.0) if diffuse.size == 4 and diffuse.max() > 1.0 else 1.0
    return Material(getattr(mat, "name", None) or name, rgb(getattr(mat, "ambient", None), (0.0, 0.0, 0.0)),
                    rgb(diffuse, (0.8, 0.8, 0.8)), rgb(getattr(mat, "specular", None), (0.0, 0.0, 0.0)),
                    float(getattr(mat, "glossiness", None) or 1.0), opacity)


def _load_trimesh(path: Path) -> Model:
    import trimesh
    try:
        scene = trimesh.load(str(path), force="scene")
    except Exception as e:  # trimesh raises many types for broken files
        raise MeshError(f"{path}: cannot be read as {path.suffix[1:].upper()} ({type(e).__name__}: {e})") from None
    parts = []
    for node in scene.graph.nodes_geometry:
        transform, geometry_name = scene.graph[node]
        geometry = scene.geometry[geometry_name]
        if not isinstance(geometry, trimesh.Trimesh) or len(geometry.faces) == 0:
            _warn(f"{path}: geometry {geometry_name!r} has no triangles, skipped")
            continue
        positions = trimesh.transform_points(np.asarray(geometry.vertices, dtype=np.float64), transform)
        triangles = np.asarray(geometry.faces)
        if not np.isfinite(positions).all():
            raise MeshError(f"{path}: geometry {geometry_name!r} has NaN or inf vertex positions")
        normals, _, _ = normals_and_valid(positions, triangles)
        parts.append(Part(str(node), positions, triangles, normals,
                          _material_from_trimesh(geometry.visual, str(geometry_name))))
    if not parts:
        raise MeshError(f"{path}: no triangles in the file; give a mesh with faces")
    return Model(path.name, tuple(parts))


def _cache_key(path: Path) -> str:
    files = [path] if path.is_file() else sorted(path.glob("*.json"))
    stamp = [(f.name, f.stat().st_size, f.stat().st_mtime_ns) for f in files]
    return cache.key("model", _LOADER_VERSION, str(path.resolve()), stamp)


def _save_model(path: Path, model: Model, messages: list[str]) -> None:
    arrays = {}
    meta = {"name": model.name, "warnings": messages, "parts": [],
            "diagnostics": [model.diagnostics.isolated_vertices, model.diagnostics.degenerate_triangles,
                            list(model.diagnostics.skipped_parts), list(model.diagnostics.numbering_gaps)]}
    for i, p in enumerate(model.parts):
        m = p.material
        meta["parts"].append([p.name, m.name, m.ka, m.kd, m.ks, m.ns, m.opacity])
        arrays[f"p{i}"], arrays[f"t{i}"], arrays[f"n{i}"] = p.positions, p.triangles, p.normals
    cache.save_arrays(path, meta, arrays)


def _cached_model(path: Path) -> Model | None:
    loaded = cache.load_arrays(path)
    if loaded is None:
        return None
    meta, arrays = loaded
    parts = tuple(Part(name, arrays[f"p{i}"], arrays[f"t{i}"], arrays[f"n{i}"],
                       Material(mname, tuple(ka), tuple(kd), tuple(ks), ns, op))
                  for i, (name, mname, ka, kd, ks, ns, op) in enumerate(meta["parts"]))
    iso, deg, skipped, gaps = meta["diagnostics"]
    for message in meta["warnings"]:
        _warn(message)
    return Model(meta["name"], parts, Diagnostics(iso, deg, tuple(skipped), tuple(gaps)))


def _load_path(path: Path) -> Model:
    if path.is_dir():
        files = sorted(path.glob("*.json"))
        return _from_parts(path.name, [(f"{path.name}/{f.name}", f.read_bytes()) for f in files], path)
    suffix = path.suffix.lower()
    if suffix == ".zip":
        return _from_parts(path.stem, _zip_entries(path), path)
    if suffix == ".json":
        return _from_parts(path.stem, [(path.name, path.read_bytes())], path)
    if suffix in TRIMESH_SUFFIXES:
        return _load_trimesh(path)
    raise MeshError(f"{path}: unknown file type {path.suffix!r}; give a .zip or folder of JSON parts, a .json "
                    f"part, one of {', '.join(TRIMESH_SUFFIXES)}, or builtin:car")


def load(source, *, use_cache: bool = True) -> Model:
    """Load a model from `source`.

    source : str or Path. 'builtin:car' | 'builtin:sphere' | 'builtin:torus' (optionally ':DETAIL');
      a registered name ('nissan-gtr', after `shadebench fetch nissan-gtr`); a .zip archive or folder of
      partN.json files, one .json part; or an OBJ, PLY, STL, glTF/GLB or OFF file.
    use_cache : reuse the parsed model from the on-disk cache (meshes.cache) when the files are unchanged.
    Raises MeshError for bad input; skipped parts and repaired fields are reported as MeshWarning.
    """
    text = str(source)
    if text.startswith("builtin:"):
        from .procedural import builtin
        return builtin(text[len("builtin:"):])
    from .fetch import resolve_registered
    path = resolve_registered(text) or Path(text).expanduser()
    if not path.exists():
        raise MeshError(f"{path}: no such file or folder; give a model path, a fetched name such as nissan-gtr "
                        "(see `shadebench fetch`), or builtin:car")
    if not use_cache:
        return _load_path(path)
    entry = cache.cache_dir() / "models" / f"{_cache_key(path)}.npz"
    model = _cached_model(entry)
    if model is not None:
        return model
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", MeshWarning)
        model = _load_path(path)
    messages = [str(w.message) for w in caught if issubclass(w.category, MeshWarning)]
    for w in caught:
        warnings.warn(w.message, w.category, stacklevel=2)
    try:
        _save_model(entry, model, messages)
    except OSError as e:
        _warn(f"cannot write the model cache {entry} ({e}); loading will not be faster next time")
    return model
