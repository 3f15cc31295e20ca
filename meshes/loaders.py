"""Loading models: the multi-part JSON car format (.zip, folder, one file), trimesh formats, builtins.

Every problem in the data raises MeshError where it is read, naming the file (and zip entry), the field and
the fix. Empty or triangle-less parts are skipped with a warning that names them. Only regular files are read,
each once, within meshes.limits (bytes per file and per model, an archive's inflated total, the memory parsing
takes); the cache key is a digest of those bytes.
"""
from __future__ import annotations

import hashlib
import io
import json
import os
import re
import warnings
import zipfile
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

import numpy as np

from . import cache, limits
from . import tolerances as tol
from .model import Diagnostics, Material, MeshError, MeshWarning, Model, Part, conditioned, name_list
from .normals import normals_and_valid, split_corner_normals

TRIMESH_SUFFIXES = (".obj", ".ply", ".stl", ".gltf", ".glb", ".off")

#: Defaults for a JSON part that does not say, and for trimesh files without materials.
DEFAULT_MATERIAL = dict(ka=(0.0, 0.0, 0.0), kd=(0.8, 0.8, 0.8), ks=(0.0, 0.0, 0.0), ns=1.0, opacity=1.0)

_LOADER_VERSION = 4  # 2: positions re-centred and rescaled in float64 (Model.origin, Model.scale); 3: JSON
#                       numbers typed strictly (no strings or booleans), cache keyed by content; 4: a model of no
#                       extent refused (check_extent), so none is read back from an older entry


def _warn(message: str, kind: str = "", subject: str = "") -> None:
    """A MeshWarning; kind and subject let _grouped_warnings fold many of one kind into one line."""
    warnings.warn(MeshWarning(message, kind, subject), stacklevel=3)


def _grouped(caught, source) -> list[tuple[str, type]]:
    """The caught warnings' (message, category), those of one kind on several subjects folded into one line."""
    kinds: dict[str, list] = {}
    out: list = []
    for w in caught:
        kind = getattr(w.message, "kind", "")
        if not kind:
            out.append((str(w.message), w.category))
            continue
        if kind not in kinds:
            kinds[kind] = []
            out.append(kind)
        kinds[kind].append(w.message)
    lines = []
    for item in out:
        if isinstance(item, tuple):
            lines.append(item)
        elif len(kinds[item]) == 1:
            lines.append((str(kinds[item][0]), MeshWarning))
        else:
            subjects = [m.subject for m in kinds[item]]
            lines.append((f"{source}: {len(subjects)} parts or entries: {item}: {name_list(subjects)}", MeshWarning))
    return lines


@contextmanager
def _grouped_warnings(source):
    """Warnings of one kind about many parts come out as one line with the count and the first few names."""
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", MeshWarning)
            yield
    finally:  # also when the file turns out unusable: what was skipped on the way is said
        for message, category in _grouped(caught, source):
            warnings.warn(message, category, stacklevel=4)


#: The Python types json.loads gives a JSON number of each kind: bool is an int subclass, and refused.
_JSON_NUMBERS = {"float": {int, float}, "int": {int}}


def shown(value) -> str:
    """A JSON value as a message shows it: true/false named as booleans, strings as strings, a number too long
    to print by its first digits and its length; anything else its repr, cut at 40 characters."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return f"{str(value).lower()} (a JSON boolean)"
    if isinstance(value, str):
        return f"{value[:40]!r} (a string; write numbers without quotes)"
    if isinstance(value, int) and abs(value).bit_length() > 64:
        digits = str(abs(value))
        return f"{'-' if value < 0 else ''}{digits[:12]}... (a number of {len(digits)} digits)"
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _numbers(value, where: str, field: str, kind: str) -> np.ndarray:
    """A flat JSON list as a numpy array of `kind` ('float': float64, or 'int': int64), checked element-wise:
    only JSON numbers (no booleans, strings or nested lists), each within the dtype's range."""
    if not isinstance(value, list):
        raise MeshError(f"{where}: field {field!r} must be a flat list of numbers, got {type(value).__name__}")
    dtype = np.float64 if kind == "float" else np.int64
    if not value:
        return np.zeros(0, dtype=dtype)
    allowed = _JSON_NUMBERS[kind]
    types = set(map(type, value))
    if list in types:
        raise MeshError(f"{where}: field {field!r} must be a flat list of numbers (it holds nested lists)")
    if not types <= allowed:
        bad = next(v for v in value if type(v) not in allowed)
        want = "numbers" if kind == "float" else "integers"
        raise MeshError(f"{where}: field {field!r} must hold only {want}; found {shown(bad)}")
    try:
        a = np.array(value, dtype=dtype)
    except OverflowError:
        bad = next(v for v in value if type(v) is int and (abs(v).bit_length() > (1023 if kind == "float" else 63)))
        raise MeshError(f"{where}: field {field!r} holds {shown(bad)}, a number too large for "
                        f"{np.dtype(dtype).name}; fix or remove it") from None
    if len(a) % 3:
        raise MeshError(f"{where}: field {field!r} has length {len(a)}, not a multiple of 3 (x y z triples)")
    return a


def _json_number(value, where: str, field: str) -> float:
    """One JSON number of a material (Ns, d, one of Ka's three): a float, or one clear error."""
    if type(value) not in (int, float):
        raise MeshError(f"{where}: field {field!r} must be a number, got {shown(value)}")
    try:
        return float(value)
    except OverflowError:
        raise MeshError(f"{where}: field {field!r} holds {shown(value)}, a number too large for float64") from None


def _material(obj: dict, where: str, name: str) -> Material:
    values = dict(DEFAULT_MATERIAL)
    for src, dst in (("Ka", "ka"), ("Kd", "kd"), ("Ks", "ks")):
        if src not in obj:
            continue
        v = obj[src]
        if not isinstance(v, list) or len(v) != 3:
            raise MeshError(f"{where}: field {src!r} must be a list of 3 numbers, got {shown(v)}")
        values[dst] = tuple(_json_number(x, where, src) for x in v)
    for src, dst in (("Ns", "ns"), ("d", "opacity")):
        if src in obj:
            values[dst] = _json_number(obj[src], where, src)
    try:
        return Material(name, **values)
    except MeshError as e:
        raise MeshError(f"{where}: {e}") from None


@dataclass
class RawPart:
    """A part as read, before its positions are conditioned and rounded to float32.

    positions : (n, 3) float64, the file's units; triangles : (m, 3) int64
    normals : (n, 3) float64 unit normals from the file, or None to compute them
    """

    name: str
    positions: np.ndarray
    triangles: np.ndarray
    normals: np.ndarray | None
    material: Material


def _json_object(data: bytes, where: str):
    try:
        obj = json.loads(data)
    except UnicodeDecodeError:
        raise MeshError(f"{where}: not UTF-8 text; the file is not a JSON part") from None
    except json.JSONDecodeError as e:
        raise MeshError(f"{where}: invalid JSON at line {e.lineno} column {e.colno} ({e.msg}); the file is "
                        "broken or cut short, fetch it again") from None
    except RecursionError:
        raise MeshError(f"{where}: JSON nested too deeply; the file is not a JSON part") from None
    except ValueError as e:  # an integer of more digits than Python converts (sys.get_int_max_str_digits)
        raise MeshError(f"{where}: {e.args[0].split(':')[0]}, a number too long to be a coordinate; fix or "
                        "remove it") from None
    if not isinstance(obj, dict):
        raise MeshError(f"{where}: a part must be a JSON object with 'vertices' and 'indices', got "
                        f"{type(obj).__name__}")
    for field in ("vertices", "indices"):
        if field not in obj:
            raise MeshError(f"{where}: missing field {field!r}; a part needs 'vertices' and 'indices'")
    return obj


def _given_normals(obj: dict, where: str, name: str, vertices, indices):
    """The part's own normals: (vertices, indices, normals) with normals one per vertex, or normals None
    (with a warning saying why) where the file's are unusable. One normal per corner (index) is accepted
    too: vertices are split where a vertex's corners disagree."""
    given = _numbers(obj["normals"], where, "normals", "float").astype(np.float64).reshape(-1, 3)
    unit = np.isfinite(given).all() and bool(np.all(np.abs(np.linalg.norm(given, axis=1) - 1.0)
                                                    < tol.UNIT_NORMAL_TOL))
    if len(given) == len(vertices) and unit:
        return vertices, indices, given
    per_corner = len(given) == indices.size and len(given) != len(vertices)
    if per_corner and unit:
        return split_corner_normals(vertices, indices, given)
    if per_corner:
        kind = "field 'normals' holds one normal per corner (index) but not all of unit length; computed them instead"
    else:
        kind = "field 'normals' is not one unit normal per vertex; computed them instead"
    _warn(f"{where}: {kind} ({len(given)} normals, {len(vertices)} vertices, {indices.size} corners)", kind, name)
    return vertices, indices, None


def parse_part(data: bytes, where: str) -> RawPart | None:
    """One JSON part file's bytes as a RawPart, or None (with a warning) when it is empty or has no triangles."""
    if not data.strip():
        _warn(f"{where}: empty part file, skipped", "empty part file, skipped", where)
        return None
    obj = _json_object(data, where)
    vertices = _numbers(obj["vertices"], where, "vertices", "float").astype(np.float64).reshape(-1, 3)
    indices = _numbers(obj["indices"], where, "indices", "int").astype(np.int64).reshape(-1, 3)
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
        _warn(f"{where}: part {name!r} has no triangles, skipped", "part has no triangles, skipped", name)
        return None
    normals = None
    if "normals" in obj:
        vertices, indices, normals = _given_normals(obj, where, name, vertices, indices)
    return RawPart(name, vertices, indices, normals, _material(obj, where, name))


def check_extent(raws: list[RawPart], source) -> None:
    """Refuse (MeshError naming `source`, the model's file or folder) a model of no extent: every vertex of every
    part at one point, a bounding-box diagonal of 0. Nothing can be framed, rescaled (model.conditioned) or lit
    there: the camera's distance and the scale would be 0 and every division by them NaN. A flat model (a
    plane) or a line has a diagonal and is kept; a line has no area and draws nothing, as issue 12's area-less
    parts do."""
    filled = [r.positions for r in raws if len(r.positions)]
    if not filled:
        return
    lo = np.min([p.min(axis=0) for p in filled], axis=0)
    hi = np.max([p.max(axis=0) for p in filled], axis=0)
    if np.all(hi == lo):
        count = sum(len(p) for p in filled)
        point = ", ".join(f"{v:g}" for v in lo)
        raise MeshError(f"{source}: vertex positions: every vertex ({count}) of its {len(raws)} part(s) is at one "
                        f"point, ({point}), so the model has no extent to frame or light (a bounding-box diagonal "
                        "of 0); give a model whose vertices are not all at one point")


def build_parts(raws: list[RawPart], source) -> tuple[list[Part], Diagnostics, np.ndarray, float]:
    """Parts from raw parts: positions conditioned together in float64 (model.conditioned), then float32;
    normals computed where the file gave none. Returns (parts, diagnostics, origin (3,), scale).
    A model of no extent is refused first (check_extent), naming `source`."""
    check_extent(raws, source)
    positions, origin, scale = conditioned([r.positions for r in raws])
    parts, isolated, degenerate = [], 0, 0
    for raw, p in zip(raws, positions):
        normals = raw.normals
        if normals is None:
            normals, valid, bad = normals_and_valid(p, raw.triangles)
            isolated += int((~valid).sum())
            degenerate += bad
        parts.append(Part(raw.name, p, raw.triangles, normals, raw.material))
    return parts, Diagnostics(isolated, degenerate), origin, scale


def _part_number(name: str) -> int | None:
    m = re.search(r"(\d+)\.json$", name)
    return int(m.group(1)) if m else None


def _natural_key(name: str):
    return [int(s) if s.isdigit() else s for s in re.split(r"(\d+)", name)]


def _json_infos(path: Path, archive: zipfile.ZipFile) -> list[zipfile.ZipInfo]:
    """The archive's JSON entries: zip-slip refused, other entries skipped with a warning, each entry held to
    limits.MAX_FILE_BYTES and (over limits.ZIP_RATIO_FLOOR_BYTES) to limits.MAX_ZIP_RATIO as it declares."""
    infos = []
    for info in archive.infolist():
        name = info.filename
        pure = PurePosixPath(name.replace("\\", "/"))
        if pure.is_absolute() or ".." in pure.parts or re.match(r"^[A-Za-z]:", name):
            raise MeshError(f"{path}: entry {name!r} points outside the archive (zip-slip); refusing to read "
                            "it, rebuild the archive with relative paths")
        if info.is_dir():
            continue
        if not name.lower().endswith(".json") or pure.name.startswith("._") or "__MACOSX" in pure.parts:
            _warn(f"{path}: entry {name!r} is not a JSON part, skipped", "entry is not a JSON part, skipped", name)
            continue
        fix = "rebuild the archive with smaller entries"
        if info.file_size > limits.MAX_FILE_BYTES.value():
            raise limits.MAX_FILE_BYTES.refuse(f"{path}: entry {name!r} would inflate to", info.file_size, fix)
        ratio = info.file_size / max(info.compress_size, 1)
        if info.file_size > limits.ZIP_RATIO_FLOOR_BYTES and ratio > limits.MAX_ZIP_RATIO.value():
            raise limits.MAX_ZIP_RATIO.refuse(f"{path}: entry {name!r} would inflate to {info.file_size} bytes "
                                              "from its compressed size, a ratio of", ratio, fix)
        infos.append(info)
    return infos


def _inflate(path: Path, archive: zipfile.ZipFile, info: zipfile.ZipInfo) -> bytes:
    """One entry's bytes, at most the size it declares (zipfile stops there and checks the CRC)."""
    try:
        with archive.open(info) as f:
            data = f.read(info.file_size + 1)
    except (zipfile.BadZipFile, EOFError, OSError, NotImplementedError, RuntimeError) as e:
        raise MeshError(f"{path}: entry {info.filename!r} cannot be read ({e}); the archive is damaged, fetch it "
                        "again") from None
    if len(data) > info.file_size:  # zipfile bounds the read by the declared size; never trust it alone
        raise MeshError(f"{path}: entry {info.filename!r} inflates past the {info.file_size} bytes it declares; "
                        "the archive is damaged, fetch it again")
    return data


def _zip_entries(path: Path, data: bytes) -> list[tuple[str, bytes]]:
    """The JSON entries of the zip archive whose bytes are `data`, as (where, bytes): their total inflated size
    checked against the limits (limits.check_archive) before any is inflated."""
    try:
        archive = zipfile.ZipFile(io.BytesIO(data))
    except (zipfile.BadZipFile, EOFError, ValueError):
        raise MeshError(f"{path}: not a valid zip archive (cut short or not a zip); fetch it again") from None
    with archive:
        infos = _json_infos(path, archive)
        limits.check_archive(str(path), sum(i.file_size for i in infos), sum(i.compress_size for i in infos))
        return [(f"{path.name}:{info.filename}", _inflate(path, archive, info)) for info in infos]


def _from_parts(name: str, entries: list[tuple[str, bytes]], source: Path) -> Model:
    entries = sorted(entries, key=lambda e: _natural_key(e[0]))
    raws, skipped = [], []
    for where, data in entries:
        raw = parse_part(data, where)
        if raw is None:
            skipped.append(where)
        else:
            raws.append(raw)
    numbers = sorted(n for n in (_part_number(w) for w, _ in entries) if n is not None)
    gaps = tuple(sorted(set(range(numbers[0], numbers[-1] + 1)) - set(numbers))) if numbers else ()
    if gaps:
        shown = ", ".join(f"part{g}.json" for g in gaps[:10]) + (" ..." if len(gaps) > 10 else "")
        _warn(f"{source}: part numbering has {len(gaps)} gap(s): {shown} missing")
    if not raws:
        raise MeshError(f"{source}: no usable part (found {len(entries)} JSON file(s), none with triangles); "
                        "point to a folder or archive of partN.json files")
    parts, found, origin, scale = build_parts(raws, source)
    diagnostics = Diagnostics(found.isolated_vertices, found.degenerate_triangles, tuple(skipped), gaps)
    return Model(name, tuple(_name_materials(parts)), diagnostics, origin, scale)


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
    """Map a trimesh material to the lab's Phong terms; see docs/METHOD.md, "Models and materials"."""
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


def _mtl_numbers(values: list[str], count: tuple[int, ...], where: str, key: str) -> list[float]:
    try:
        numbers = [float(v) for v in values]
    except ValueError:
        numbers = []
    if len(numbers) not in count:
        want = " or ".join(map(str, count))
        raise MeshError(f"{where}: {key} must be {want} number(s), got {' '.join(values)!r}; only plain r g b "
                        "colours and numbers are read (no spectral or xyz forms)")
    return numbers


def parse_mtl(text: str, where: str) -> dict[str, Material]:
    """The Phong terms of each newmtl block of an MTL file's text, exactly as written.

    Reads Ka, Kd, Ks (r [g b]: one number means grey), Ns, d (opacity) and Tr (1 - opacity, where no d is
    given); other statements (maps, illum, Ni, Ke) are ignored. Missing terms take DEFAULT_MATERIAL's values.
    where names the file in errors (MeshError with the line and the material).
    """
    blocks: dict[str, dict] = {}
    current = None
    for number, line in enumerate(text.splitlines(), 1):
        words = line.split("#", 1)[0].split()
        if not words:
            continue
        key, values, at = words[0].lower(), words[1:], f"{where} line {number}"
        if key == "newmtl":
            current = blocks.setdefault(" ".join(values) or f"material{len(blocks)}", {})
        elif key in ("ka", "kd", "ks", "ns", "d", "tr"):
            if current is None:
                raise MeshError(f"{at}: {words[0]} before any newmtl; start each material with 'newmtl NAME'")
            if key in ("ka", "kd", "ks"):
                rgb = _mtl_numbers(values, (1, 3), at, words[0])
                current[key] = tuple(rgb * 3 if len(rgb) == 1 else rgb)
            else:
                current[key] = _mtl_numbers(values[-1:], (1,), at, words[0])[0]
    out = {}
    for name, block in blocks.items():
        values = dict(DEFAULT_MATERIAL)
        values.update({k: block[k] for k in ("ka", "kd", "ks", "ns") if k in block})
        if "d" in block or "tr" in block:
            values["opacity"] = block["d"] if "d" in block else 1.0 - block["tr"]
        try:
            out[name] = Material(name, **values)
        except MeshError as e:
            raise MeshError(f"{where}: newmtl {name}: {e}") from None
    return out


def _obj_text(path: Path, data: bytes) -> str:
    """An OBJ or OFF file's text from its bytes; binary data is refused, non-UTF-8 text read as Latin-1."""
    nul = data.find(b"\0")
    if nul >= 0:
        raise MeshError(f"{path}: binary data (a NUL byte at offset {nul}), not a text {path.suffix[1:].upper()} "
                        "file; give a text file, or the file's real suffix (.stl, .ply, .glb)")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        return data.decode("latin-1")


def _obj_zero_index(path: Path, text: str) -> None:
    """Refuse an OBJ face that indexes vertex 0: OBJ counts from 1 (negative indices count back from the end), and
    trimesh read `f 0 1 2` as a triangle of the vertex before the first."""
    for number, line in enumerate(text.splitlines(), 1):
        if line.startswith("f ") or line.startswith("f\t"):
            for corner in line[1:].split("#", 1)[0].split():
                if corner.split("/", 1)[0] in ("0", "+0", "-0"):
                    raise MeshError(f"{path}: line {number}: face index 0 ({line.strip()[:60]!r}); OBJ indices "
                                    "start at 1 (or count back from -1): give 1-based indices")


def _mtl_names(path: Path, text: str) -> list[str]:
    """The MTL file names an OBJ's mtllib lines give (one name with spaces where that file exists)."""
    names = []
    for line in text.splitlines():
        if line.startswith("mtllib"):
            rest = line[len("mtllib"):].split("#", 1)[0].strip()
            names += [rest] if (path.parent / rest).exists() else rest.split()
    return names


def _inside(folder: Path, name: str) -> Path | None:
    """The file a glTF names (as trimesh's FilePathResolver finds it), inside folder, or None."""
    root = folder.resolve()
    for candidate in (name.strip(), name.strip().lstrip("/"), os.path.basename(name)):
        found = (root / candidate).resolve()
        if found.is_relative_to(root) and found.exists():
            return found
    return None


def _referenced(path: Path, data: bytes, budget: limits.ReadBudget) -> dict[str, bytes]:
    """The bytes of the files a mesh file names and the model depends on, by the name it gives: an OBJ's MTL
    files, a glTF's buffers (textures are not read: no material here uses them). Absent ones are left out."""
    suffix, out = path.suffix.lower(), {}
    if suffix == ".obj":
        for name in _mtl_names(path, _obj_text(path, data)):
            if (path.parent / name).exists():
                out[name] = budget.read(path.parent / name)
    elif suffix == ".gltf":
        try:
            buffers = json.loads(data).get("buffers") or []
            uris = [b["uri"] for b in buffers if isinstance(b.get("uri"), str) and "base64," not in b["uri"]]
        except (ValueError, AttributeError, TypeError):
            uris = []  # trimesh says what is wrong with the file
        for uri in uris:
            found = _inside(path.parent, uri)
            if found is not None:
                out[uri] = budget.read(found)
    return out


@dataclass
class Inputs:
    """The bytes a model is made from, each file read once within the limits (meshes.limits): for the cache
    key (digest) and for parsing, so that what is parsed is what was keyed.

    files : (name, bytes) of what the model is read from, in order: a folder's .json parts, one .json part,
      the zip archive (as stored; its entries inflate when parsed, counted then), or the mesh file
    referenced : the files the mesh file names, by the name it gives (an OBJ's MTL files, a glTF's buffers)
    budget : the model's byte budget (limits.MAX_MODEL_BYTES), still counting
    """

    files: list[tuple[str, bytes]]
    referenced: dict[str, bytes]
    budget: limits.ReadBudget

    def digest(self) -> str:
        """SHA-256 over every input file's name, length and bytes (docs/MEASUREMENTS.md, Model cache key)."""
        digest = hashlib.sha256()
        for name, data in [*self.files, *sorted(self.referenced.items())]:
            digest.update(f"{name}\0{len(data)}\0".encode())
            digest.update(data)
        return digest.hexdigest()


def read_inputs(path: Path) -> Inputs:
    """Read the files of the model at path (a folder, a .zip, a .json or a mesh file): only regular files, each
    within limits.MAX_FILE_BYTES and all within limits.MAX_MODEL_BYTES. Raises MeshError (LimitError) naming
    the file, for an unknown file type too."""
    budget = limits.ReadBudget(path)
    if path.is_dir():
        return Inputs([(f"{path.name}/{f.name}", budget.read(f)) for f in sorted(path.glob("*.json"))], {}, budget)
    suffix = path.suffix.lower()
    if suffix == ".zip":
        return Inputs([(path.name, limits.read_regular(path))], {}, budget)
    if suffix == ".json" or suffix in TRIMESH_SUFFIXES:
        data = budget.read(path)
        return Inputs([(path.name, data)], _referenced(path, data, budget), budget)
    raise MeshError(f"{path}: unknown file type {path.suffix!r}; give a .zip or folder of JSON parts, a .json "
                    f"part, one of {', '.join(TRIMESH_SUFFIXES)}, or builtin:car")


def _obj_materials(path: Path, text: str, referenced: dict[str, bytes]) -> dict[str, Material]:
    """The materials of every MTL file an OBJ names (mtllib), read exactly (parse_mtl); a missing one warns."""
    out: dict[str, Material] = {}
    for name in _mtl_names(path, text):
        mtl = path.parent / name
        if name not in referenced:
            _warn(f"{path}: MTL file {mtl} (mtllib) is absent; its materials take the default values")
            continue
        out.update(parse_mtl(referenced[name].decode("utf-8", errors="replace"), str(mtl)))
    return out


def _resolver(path: Path, material_names, inputs: Inputs):
    """A trimesh resolver that reads only what read_inputs read or, for other names inside the model's folder
    (textures), regular files within the limits; for an OBJ it hands the loader a clean MTL naming our
    materials (their values come from parse_mtl): trimesh drops every material of an MTL it cannot parse."""
    import trimesh
    obj = path.suffix.lower() == ".obj"

    class Bounded(trimesh.resolvers.FilePathResolver):
        def get(self, name):
            name = str(name)
            if obj and name.lower().endswith(".mtl"):
                return "".join(f"newmtl {n}\nKd 0.8 0.8 0.8\n" for n in material_names).encode()
            if name in inputs.referenced:
                return inputs.referenced[name]
            found = _inside(path.parent, name)
            if found is None:
                raise FileNotFoundError(name)
            return inputs.budget.read(found)
    return Bounded(str(path))


def _trimesh_scene(path: Path, data: bytes, resolver):
    """The trimesh scene of a mesh file's bytes. A library trimesh needs and cannot import is a packaging bug,
    raised as it is (pyproject.toml declares what the listed formats need); our own limits pass through."""
    import trimesh
    try:
        return trimesh.load(io.BytesIO(data), file_type=path.suffix[1:].lower(), force="scene", resolver=resolver)
    except (ImportError, MeshError):
        raise
    except Exception as e:  # trimesh raises many types for broken files
        raise MeshError(f"{path}: cannot be read as {path.suffix[1:].upper()} ({type(e).__name__}: {e})") from None


def _load_trimesh(path: Path, inputs: Inputs) -> Model:
    import trimesh
    data = inputs.files[0][1]
    text = _obj_text(path, data) if path.suffix.lower() in (".obj", ".off") else None
    if path.suffix.lower() == ".obj":
        _obj_zero_index(path, text)
    mtl = _obj_materials(path, text, inputs.referenced) if path.suffix.lower() == ".obj" else {}
    scene = _trimesh_scene(path, data if text is None else text.encode("utf-8"), _resolver(path, list(mtl), inputs))
    raws = []
    for node in scene.graph.nodes_geometry:
        transform, geometry_name = scene.graph[node]
        geometry = scene.geometry[geometry_name]
        if not isinstance(geometry, trimesh.Trimesh) or len(geometry.faces) == 0:
            _warn(f"{path}: geometry {geometry_name!r} has no triangles, skipped", "geometry has no triangles, "
                  "skipped", str(geometry_name))
            continue
        positions = trimesh.transform_points(np.asarray(geometry.vertices, dtype=np.float64), transform)
        if not np.isfinite(positions).all():
            raise MeshError(f"{path}: geometry {geometry_name!r} has NaN or inf vertex positions")
        name = getattr(getattr(geometry.visual, "material", None), "name", None)
        material = mtl.get(name) if name in mtl else _material_from_trimesh(geometry.visual, str(geometry_name))
        raws.append(RawPart(str(node), positions, np.asarray(geometry.faces, dtype=np.int64), None, material))
    if not raws:
        raise MeshError(f"{path}: no triangles in the file; give a mesh with faces")
    parts, diagnostics, origin, scale = build_parts(raws, path)
    return Model(path.name, tuple(parts), diagnostics, origin, scale)


def _cache_key(path: Path, inputs: Inputs) -> str:
    """The model's cache key: the loader's version, the path (names in the model and its messages come from
    it) and the digest of every byte read (not names, sizes and times: an edit that keeps them is seen)."""
    return cache.key("model", _LOADER_VERSION, str(path.resolve()), inputs.digest())


def _save_model(path: Path, model: Model, messages: list[str]) -> None:
    arrays = {}
    meta = {"name": model.name, "warnings": messages, "parts": [], "origin": model.origin.tolist(),
            "scale": model.scale,
            "diagnostics": [model.diagnostics.isolated_vertices, model.diagnostics.degenerate_triangles,
                            list(model.diagnostics.skipped_parts), list(model.diagnostics.numbering_gaps)]}
    for i, p in enumerate(model.parts):
        m = p.material
        meta["parts"].append([p.name, m.name, m.ka, m.kd, m.ks, m.ns, m.opacity])
        arrays[f"p{i}"], arrays[f"t{i}"], arrays[f"n{i}"] = p.positions, p.triangles, p.normals
    cache.save_arrays(path, meta, arrays)


def _cached_model(path: Path) -> Model | None:
    """The model stored at path, or None when absent or broken (then with a warning naming the file)."""
    loaded = cache.load_arrays(path)
    if loaded is None:
        return None
    meta, arrays = loaded
    try:
        parts = tuple(Part(name, arrays[f"p{i}"], arrays[f"t{i}"], arrays[f"n{i}"],
                           Material(mname, tuple(ka), tuple(kd), tuple(ks), ns, op))
                      for i, (name, mname, ka, kd, ks, ns, op) in enumerate(meta["parts"]))
        iso, deg, skipped, gaps = meta["diagnostics"]
        model = Model(meta["name"], parts, Diagnostics(iso, deg, tuple(skipped), tuple(gaps)), meta["origin"],
                      meta["scale"])
        messages = [str(m) for m in meta["warnings"]]
    except (KeyError, TypeError, ValueError) as e:  # MeshError is a ValueError
        cache.broken(path, e)
        return None
    for message in messages:
        _warn(message)
    return model


def _load_path(path: Path, inputs: Inputs) -> Model:
    with _grouped_warnings(path):
        return _read_path(path, inputs)


def _read_path(path: Path, inputs: Inputs) -> Model:
    """The model parsed from what read_inputs read at path, after checking that parsing fits in memory."""
    if path.suffix.lower() == ".zip" and not path.is_dir():
        return _from_parts(path.stem, _zip_entries(path, inputs.files[0][1]), path)
    limits.check_model_memory(str(path), inputs.budget.used)
    if path.is_dir():
        return _from_parts(path.name, inputs.files, path)
    if path.suffix.lower() == ".json":
        return _from_parts(path.stem, inputs.files, path)
    return _load_trimesh(path, inputs)


def load(source, *, use_cache: bool = True) -> Model:
    """Load a model from `source`.

    source : str or Path. 'builtin:car' | 'builtin:sphere' | 'builtin:torus' (optionally ':DETAIL');
      a registered name ('nissan-gtr', after `shadebench fetch nissan-gtr`); a .zip archive or folder of
      partN.json files, one .json part; or an OBJ, PLY, STL, glTF/GLB or OFF file.
    use_cache : reuse the parsed model from the on-disk cache (meshes.cache), keyed by the digest of every byte
      the model is read from (read_inputs), so any edit is seen whatever it does to sizes and times.
    Only regular files are read, within meshes.limits (bytes per file and per model, archives inflated, the
    memory parsing takes). Raises MeshError (limits.LimitError for a limit) for bad input; skipped parts and
    repaired fields are reported as MeshWarning.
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
    inputs = read_inputs(path)
    if not use_cache:
        return _load_path(path, inputs)
    entry = cache.cache_dir() / "models" / f"{_cache_key(path, inputs)}.npz"
    model = _cached_model(entry)
    if model is not None:
        return model
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", MeshWarning)
        model = _load_path(path, inputs)
    messages = [str(w.message) for w in caught if issubclass(w.category, MeshWarning)]
    for w in caught:
        warnings.warn(w.message, w.category, stacklevel=2)
    cache.save_or_warn(entry, lambda at: _save_model(at, model, messages))
    return model
