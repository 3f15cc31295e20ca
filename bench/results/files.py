"""What every package shares about files and errors: the error base of bad input, and the one atomic writer.

Every package imports it (docs/DESIGN.md, Packages); bench/__init__ and bench/results/__init__ are docstrings only,
so importing this module costs nothing more than itself (standard library only). Keep it that way: no numpy,
pandas or other package here.
"""
from __future__ import annotations

import os
import tempfile
from pathlib import Path


class ShadebenchError(ValueError):
    """A user error: bad input, whose message names the file, the field and the fix. The CLI prints it as one
    line and exits 2. Each package has its own subclass (MeshError, ShadingError, BenchError, ResultsError);
    anything that is not one of them (a plain ValueError from deep inside a library) is a bug."""


def write_atomic(path, data: bytes) -> None:
    """Write bytes to path through a temporary file in the same folder, so a reader never sees half a file.

    The parent folder is made where missing. The file gets the mode the umask gives an ordinary new file
    (mkstemp's own is 0600, unreadable to others). When writing fails (a full disk) the temporary file is
    removed again and the error propagates; an existing file at path is then left as it was.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except OSError as e:
        Path(tmp).unlink(missing_ok=True)
        if e.filename is None:  # a full disk, a quota: os.write names no file, so name the one being written
            raise type(e)(e.errno, e.strerror, str(path)) from None
        raise
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
