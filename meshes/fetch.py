"""Fetching named models from their public source, verified file by file, and resolving their names."""
from __future__ import annotations

import hashlib
import http.client
import json
import os
import urllib.error
import urllib.request
from dataclasses import dataclass
from pathlib import Path

from reports.files import write_atomic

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
        digest, received, length = _receive(url, tmp, timeout)
        if length is not None and received != length:
            raise MeshError(f"{url}: download cut short ({received} of {length} bytes); run the fetch again")
        if digest != expected:
            raise MeshError(f"{url}: SHA-256 {digest[:16]}... does not match the expected "
                            f"{expected[:16]}...; the file changed or the download broke, run the fetch again")
        os.replace(tmp, target)
    finally:
        tmp.unlink(missing_ok=True)


def _receive(url: str, tmp: Path, timeout: float) -> tuple[str, int, int | None]:
    """Stream url into tmp: (SHA-256 hex digest, bytes received, the Content-Length promised or None).

    A network failure (refused, reset, timed out, an HTTP error status or a broken response) or a malformed URL
    is one MeshError naming the URL. An error writing tmp (a full disk, no permission) is the OSError itself: it
    names the file, and it is not the network's fault.
    """
    try:
        with urllib.request.urlopen(url, timeout=timeout) as response, open(tmp, "wb") as out:
            header = (response.headers.get("Content-Length") or "").strip()
            digest, received = hashlib.sha256(), 0
            for block in iter(lambda: response.read(1 << 16), b""):
                digest.update(block)
                out.write(block)
                received += len(block)
    except (urllib.error.URLError, http.client.HTTPException, ConnectionError, TimeoutError) as e:
        raise MeshError(f"{url}: download failed ({getattr(e, 'reason', None) or e}); check the network and "
                        "run the fetch again") from None
    except ValueError as e:  # urlopen's "unknown url type"
        raise MeshError(f"{url}: not a URL to download from ({e}); check --base-url") from None
    return digest.hexdigest(), received, int(header) if header.isdigit() else None


def fetch(name: str, dest: Path | None = None, *, base_url: str | None = None, timeout: float = 60.0,
          progress=None) -> Path:
    """Download a named model's files into dest (default data_dir()/name), verify each, and register the name.

    Files already present with the right SHA-256 are kept, so an interrupted fetch resumes. base_url
    overrides the source (a mirror, or a local server in tests). progress(i, n, filename) is called after each
    file (the CLI passes bench.progress.callback: meshes/ draws no progress of its own).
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

