"""Fetching named models from their public source, verified file by file, and resolving their names."""
from __future__ import annotations

import hashlib
import json
import os
import sys
import urllib.error
import urllib.request
from dataclasses import dataclass
from pathlib import Path

from .model import MeshError


@dataclass(frozen=True)
class Source:
    """Where a named model comes from: a base URL, and the SHA-256 of each file (a manifest beside this code)."""

    name: str
    base_url: str
    manifest: str  # file name beside this module, lines "sha256  filename"

    def files(self) -> list[tuple[str, str]]:
        text = (Path(__file__).parent / self.manifest).read_text()
        return [(name, digest) for digest, name in (line.split() for line in text.splitlines() if line.strip())]


SOURCES = {
    "nissan-gtr": Source(
        "nissan-gtr",
        "https://raw.githubusercontent.com/PacktPublishing/Real-Time-3D-Graphics-with-WebGL-2/"
        "6a86cecafe1f50e079869920490cc48f8b97b32d/common/models/nissan-gtr/",
        "nissan-gtr.sha256"),
}


def data_dir() -> Path:
    """$SHADEBENCH_DATA, else $XDG_DATA_HOME/shadebench, else ~/.local/share/shadebench."""
    root = os.environ.get("SHADEBENCH_DATA")
    if root:
        return Path(root)
    return Path(os.environ.get("XDG_DATA_HOME", Path.home() / ".local" / "share")) / "shadebench"


def _registry() -> Path:
    return data_dir() / "models.json"


def resolve_registered(name: str) -> Path | None:
    """The folder a fetched model name points to, or None when `name` is not a registered name."""
    if name not in SOURCES:
        return None
    try:
        folder = json.loads(_registry().read_text()).get(name)
    except (OSError, ValueError):
        folder = None
    if folder is None:
        raise MeshError(f"model {name!r} is not fetched yet; run `shadebench fetch {name}` first")
    return Path(folder)


def _register(name: str, folder: Path) -> None:
    from .cache import write_atomic
    try:
        table = json.loads(_registry().read_text())
    except (OSError, ValueError):
        table = {}
    table[name] = str(folder.resolve())
    write_atomic(_registry(), json.dumps(table, indent=2).encode())


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _download(url: str, target: Path, expected: str, timeout: float) -> None:
    """Download url to target via a temporary file; verify length and SHA-256 before the file appears."""
    tmp = target.with_name(f".{target.name}.part")
    try:
        with urllib.request.urlopen(url, timeout=timeout) as response, open(tmp, "wb") as out:
            length = response.headers.get("Content-Length")
            digest, received = hashlib.sha256(), 0
            for block in iter(lambda: response.read(1 << 16), b""):
                digest.update(block)
                out.write(block)
                received += len(block)
        if length is not None and received != int(length):
            raise MeshError(f"{url}: download cut short ({received} of {length} bytes); run the fetch again")
        if digest.hexdigest() != expected:
            raise MeshError(f"{url}: SHA-256 {digest.hexdigest()[:16]}... does not match the expected "
                            f"{expected[:16]}...; the file changed or the download broke, run the fetch again")
        os.replace(tmp, target)
    except (urllib.error.URLError, OSError, ValueError) as e:
        raise MeshError(f"{url}: download failed ({getattr(e, 'reason', e)}); check the network and run the "
                        "fetch again") from None
    finally:
        tmp.unlink(missing_ok=True)


def fetch(name: str, dest: Path | None = None, *, base_url: str | None = None, timeout: float = 60.0,
          progress=None) -> Path:
    """Download a named model's files into dest (default data_dir()/name), verify each, and register the name.

    Files already present with the right SHA-256 are kept, so an interrupted fetch resumes. base_url
    overrides the source (a mirror, or a local server in tests). progress(i, n, filename) is called per file.
    Returns the folder. Raises MeshError naming the file on a failed or mismatched download.
    """
    if name not in SOURCES:
        raise MeshError(f"unknown model {name!r} to fetch; choose one of {', '.join(SOURCES)}")
    source = SOURCES[name]
    folder = Path(dest) if dest is not None else data_dir() / name
    folder.mkdir(parents=True, exist_ok=True)
    base = (base_url or source.base_url).rstrip("/") + "/"
    files = source.files()
    for i, (filename, expected) in enumerate(files, 1):
        target = folder / filename
        if not (target.exists() and _sha256(target) == expected):
            _download(base + filename, target, expected, timeout)
        if progress is not None:
            progress(i, len(files), filename)
    _register(name, folder)
    return folder


def print_progress(i: int, n: int, filename: str) -> None:
    """A progress callback: a bar on a terminal, a line every 10% otherwise."""
    if sys.stderr.isatty():
        done = int(30 * i / n)
        sys.stderr.write(f"\r[{'#' * done}{'.' * (30 - done)}] {i}/{n} {filename:<14}")
        if i == n:
            sys.stderr.write("\n")
    elif i == n or i % max(1, n // 10) == 0:
        sys.stderr.write(f"fetched {i}/{n} files\n")
    sys.stderr.flush()
