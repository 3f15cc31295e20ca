"""The on-disk cache: parsed models and LOD levels as .npz files keyed by content, written atomically."""
from __future__ import annotations

import hashlib
import io
import json
import math
import os
import re
import warnings
import zipfile
from pathlib import Path

import numpy as np

from bench.results.files import write_atomic

from .model import MeshWarning

#: Bump when what is cached changes meaning, so old entries are ignored rather than misread.
CACHE_VERSION = 1


def cache_dir() -> Path:
    """$SHADEBENCH_CACHE, else $XDG_CACHE_HOME/shadebench, else ~/.cache/shadebench."""
    root = os.environ.get("SHADEBENCH_CACHE")
    if root:
        return Path(root).expanduser().absolute()  # a relative one names the same folder in every process
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "shadebench"


def key(*parts) -> str:
    """A hex digest of the JSON form of `parts` and the cache version."""
    return hashlib.sha256(json.dumps([CACHE_VERSION, *parts], sort_keys=True, default=str).encode()).hexdigest()


def save_arrays(path: Path, meta: dict, arrays: dict[str, np.ndarray]) -> None:
    """Store arrays and a JSON-able meta dict in one uncompressed .npz (fast to read back)."""
    buffer = io.BytesIO()
    np.savez(buffer, __meta__=np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8), **arrays)
    write_atomic(path, buffer.getvalue())


def load_arrays(path: Path) -> tuple[dict, dict[str, np.ndarray]] | None:
    """Read what save_arrays wrote; None when absent, or when unreadable (cut short, not a zip, no meta): then
    with a MeshWarning naming the file, and the caller recomputes the entry and writes it again."""
    path = Path(path)
    if not path.is_file():
        return None
    try:
        arrays = _read_npz(path)
        meta = json.loads(arrays.pop("__meta__").tobytes().decode())
        if not isinstance(meta, dict):
            raise ValueError("its meta is not a JSON object")
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile) as e:
        broken(path, e)
        return None
    return meta, arrays


#: The version 1.0 header np.save writes for an array of numbers: its dtype, order and shape, read here without
#: np.lib.format's literal_eval, which costs more than reading a small part's arrays.
_PLAIN_NPY = re.compile(rb"\x93NUMPY\x01\x00..\{'descr': '([<>|][fiub]\d+)', 'fortran_order': (True|False), "
                        rb"'shape': \(([\d, ]*)\), \} *\n", re.DOTALL)


def _read_npz(path: Path) -> dict[str, np.ndarray]:
    """Every array of an .npz, each member read whole (zipfile checks its CRC) and viewed where it lies, not
    copied again: np.load reads a member 256 KiB at a time, slow for a ladder's large members."""
    with zipfile.ZipFile(path) as z:
        return {name.removesuffix(".npy"): _npy(z.read(name)) for name in z.namelist()}


def _npy(raw: bytes) -> np.ndarray:
    """The array of one .npy file's bytes: a plain one (_PLAIN_NPY) read-only over them, any other through
    np.lib.format (no pickled objects: ValueError)."""
    plain = _PLAIN_NPY.match(raw)
    if plain is None or plain.end() != 10 + int.from_bytes(raw[8:10], "little"):
        return np.lib.format.read_array(io.BytesIO(raw), allow_pickle=False)
    descr, fortran, dims = plain.groups()
    shape = tuple(int(d) for d in dims.split(b",") if d.strip())
    flat = np.frombuffer(raw, dtype=np.dtype(descr.decode()), count=math.prod(shape), offset=plain.end())
    return flat.reshape(shape[::-1]).T if fortran == b"True" else flat.reshape(shape)


def broken(path: Path, error: BaseException) -> None:
    """Warn that a cache entry cannot be used (it is recomputed and written again)."""
    warnings.warn(f"cache entry {path} is broken ({type(error).__name__}: {error}); ignoring it, recomputing "
                  "and writing it again", MeshWarning, stacklevel=3)


def save_or_warn(path: Path, write) -> None:
    """Call write(path); where the cache folder cannot be written (read-only, or under a regular file), warn
    once naming it instead of failing: the cache only makes the next run faster."""
    try:
        write(path)
    except OSError as e:
        warnings.warn(f"cannot write the cache entry {path} ({type(e).__name__}: {e}); results are unchanged, "
                      "the next run will not be faster (set SHADEBENCH_CACHE to a writable folder)",
                      MeshWarning, stacklevel=3)
