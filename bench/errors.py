"""The error type of the harness, and the one rule for which errors are the user's (one line, exit 2) and which
are bugs (a traceback, exit 1); bench.cli and any other entry point apply it."""
from __future__ import annotations

import errno

from bench.results.files import ShadebenchError

#: OSErrors about the user's files or machine, not bugs: a missing or unreadable file, a folder where a file was
#: meant (or the other way), a file in the way, a full disk, a quota, a read-only file system, a loop of links, a
#: file name longer than the file system takes.
USER_OS_ERRORS = (FileNotFoundError, PermissionError, IsADirectoryError, NotADirectoryError, FileExistsError)
USER_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.ELOOP, errno.ENAMETOOLONG})


class BenchError(ShadebenchError):
    """Bad input to the harness (arguments, pictures, results files, baselines); the message says the fix."""


def is_user_error(error: BaseException) -> bool:
    """Bad input (a ShadebenchError: each package's own, raised where data enters) or a problem with the user's
    files or machine (USER_OS_ERRORS, USER_ERRNOS): one line and exit 2. Anything else, a plain ValueError from
    deep inside a library included, is a bug."""
    return isinstance(error, (ShadebenchError, *USER_OS_ERRORS)) or \
        (isinstance(error, OSError) and error.errno in USER_ERRNOS)


def one_line(error: BaseException) -> str:
    """The error as one line: an OSError as 'FILE: reason', anything else its message with whitespace folded."""
    if isinstance(error, OSError) and error.strerror:
        where = f"{error.filename}: " if error.filename is not None else ""
        where += f"{error.filename2}: " if error.filename2 is not None else ""
        return f"{where}{error.strerror}"
    return " ".join(str(error).split())
