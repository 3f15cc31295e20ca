"""Fetching named models from their public source, verified file by file, and resolving their names."""
from __future__ import annotations

import hashlib
import http.client
import json
import os
import signal
import threading
import urllib.error
import urllib.request
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

from bench.results.files import write_atomic

from . import limits
from .model import MeshError


class Entry(NamedTuple):
    """One file of a named model: its name, SHA-256 (hex) and size in bytes (None where the manifest has none)."""

    name: str
    sha256: str
    size: int | None


@dataclass(frozen=True)
class Source:
    """Where a named model comes from: a base URL, and the SHA-256 of each file (a manifest beside this code)."""

    name: str
    base_url: str
    manifest: str  # file name beside this module, lines "sha256  size  filename" (or "sha256  filename")

    def files(self) -> list[Entry]:
        """The manifest's entries, in its order."""
        out = []
        for line in (Path(__file__).parent / self.manifest).read_text().splitlines():
            words = line.split()
            if words:
                out.append(Entry(words[-1], words[0], int(words[1]) if len(words) == 3 else None))
        return out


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
        return Path(root).expanduser().absolute()  # a relative one names the same folder in every process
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


def _cap(size: int | None) -> int:
    """The most bytes a download may send: the manifest's size plus limits.DOWNLOAD_MARGIN_BYTES, or
    limits.MAX_FILE_BYTES where the manifest gives no size."""
    return size + limits.DOWNLOAD_MARGIN_BYTES if size is not None else int(limits.MAX_FILE_BYTES.value())


def _download(url: str, target: Path, entry: Entry, timeout: float) -> None:
    """Download url to target via a temporary file; verify length and SHA-256 before the file appears. The
    temporary file is deleted on every way out: an error, an interrupt, SIGTERM (see _terminate_as_interrupt)."""
    tmp = target.with_name(f".{target.name}.part")
    try:
        tmp.unlink(missing_ok=True)  # a stale one (a fetch killed by SIGKILL) or a FIFO put there is never opened
        digest, received, length = _receive(url, tmp, timeout, _cap(entry.size))
        if length is not None and received != length:
            raise MeshError(f"{url}: download cut short ({received} of {length} bytes); run the fetch again")
        if entry.size is not None and received != entry.size:
            raise MeshError(f"{url}: {received} bytes received where the manifest expects {entry.size}; the file "
                            "changed or the download broke, run the fetch again")
        if digest != entry.sha256:
            raise MeshError(f"{url}: SHA-256 {digest[:16]}... does not match the expected "
                            f"{entry.sha256[:16]}...; the file changed or the download broke, run the fetch again")
        os.replace(tmp, target)
    finally:
        tmp.unlink(missing_ok=True)


def _receive(url: str, tmp: Path, timeout: float, cap: int) -> tuple[str, int, int | None]:
    """Stream url into tmp, at most cap bytes: (SHA-256 hex digest, bytes received, the Content-Length promised
    or None). A server that promises or sends more than cap is refused (MeshError) as soon as it does.

    A network failure (refused, reset, timed out, an HTTP error status or a broken response) or a malformed URL
    is one MeshError naming the URL. An error writing tmp (a full disk, no permission) is the OSError itself: it
    names the file, and it is not the network's fault.
    """
    try:
        with urllib.request.urlopen(url, timeout=timeout) as response:
            header = (response.headers.get("Content-Length") or "").strip()
            length = int(header) if header.isdigit() else None
            if length is not None and length > cap:
                raise _too_long(url, f"promises {length} bytes", cap)
            digest, received = hashlib.sha256(), 0
            with open(tmp, "wb") as out:
                for block in iter(lambda: response.read(min(1 << 16, cap + 1 - received)), b""):
                    digest.update(block)
                    out.write(block)
                    received += len(block)
                    if received > cap:
                        raise _too_long(url, f"sent more than {cap} bytes", cap)
    except (urllib.error.URLError, http.client.HTTPException, ConnectionError, TimeoutError) as e:
        raise MeshError(f"{url}: download failed ({getattr(e, 'reason', None) or e}); check the network and "
                        "run the fetch again") from None
    except ValueError as e:  # urlopen's "unknown url type"; our own MeshError (a ValueError) passes as it is
        if isinstance(e, MeshError):
            raise
        raise MeshError(f"{url}: not a URL to download from ({e}); check --base-url") from None
    return digest.hexdigest(), received, length


def _too_long(url: str, what: str, cap: int) -> MeshError:
    return limits.LimitError(f"{url}: the server {what}, more than the {cap} bytes this file may have (its size in "
                             f"the manifest plus {limits.DOWNLOAD_MARGIN_BYTES} bytes, or "
                             f"{limits.MAX_FILE_BYTES.variable} where it gives none); stopped, check --base-url")


@contextmanager
def _terminate_as_interrupt():
    """While fetching, SIGTERM raises KeyboardInterrupt, so that the partial file is deleted (by default the
    signal ends the process at once, and leaves it). Only in the main thread, and only where SIGTERM still has
    its default action (a handler the caller installed is left alone). SIGKILL cannot be caught: the next
    fetch deletes what it left."""
    if threading.current_thread() is not threading.main_thread() or \
            signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL:
        yield
        return

    def interrupt(signum, frame):
        raise KeyboardInterrupt(f"signal {signum}")
    signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _sha256(path: Path) -> str:
    """The SHA-256 of a regular file (limits.open_regular: a FIFO or device there is refused, not read)."""
    digest = hashlib.sha256()
    with limits.open_regular(path) as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def fetch(name: str, dest: Path | None = None, *, base_url: str | None = None, timeout: float = 60.0,
          progress=None) -> Path:
    """Download a named model's files into dest (default data_dir()/name), verify each, and register the name.

    Files already present with the right SHA-256 are kept, so an interrupted fetch resumes. Each download
    stops at the size the manifest gives plus limits.DOWNLOAD_MARGIN_BYTES, and its partial file is deleted on
    every way out, SIGTERM included (which then raises KeyboardInterrupt). base_url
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
    with _terminate_as_interrupt():
        for i, entry in enumerate(files, 1):
            target = folder / entry.name
            if not (target.exists() and _sha256(target) == entry.sha256):
                _download(base + entry.name, target, entry, timeout)
            if progress is not None:
                progress(i, len(files), entry.name)
    _register(name, folder)
    return folder

