"""A results folder's claim, one for `run` and `suite`: DIR is locked while a command works in it (a second one
into it refuses), and a DIR that already holds a run (or a suite) is refused unless `resume` (finish it: refused
where what it holds differs from what is asked) or `force` (replace it: its outputs move to DIR/replaced-TIME/,
nothing is deleted)."""
from __future__ import annotations

from contextlib import contextmanager
from datetime import datetime
from pathlib import Path

from .errors import BenchError

#: The lock file in a claimed folder (flock'ed while the claim lives; released when the process ends).
LOCK = ".lock"


class Claim:
    """The lock on `folder` and what was asked of it: `index` is the file that says the folder holds a `what`
    ("run": results.json, "suite": suite.json); resume and force as given to claim()."""

    def __init__(self, folder: Path, index: str, what: str, *, resume: bool, force: bool, handle):
        self.folder, self.index, self.what = folder, index, what
        self.resume, self.force = resume, force
        self._handle = handle

    @property
    def holds(self) -> bool:
        """Whether the folder holds a run (or suite) now: its index file is there."""
        return (self.folder / self.index).exists()

    def check_same(self, before: dict, now: dict) -> None:
        """Refuse a --resume where a field of `now` (what is asked) differs from `before` (what the folder
        holds), naming the fields."""
        differ = [k for k in now if before.get(k) != now[k]]
        if differ:
            raise BenchError(f"{self.folder}: --resume of a different {self.what}: {', '.join(differ)} differ(s) "
                             "from the one in the folder; use another --out, or --force to replace it")

    def move_aside(self, names) -> Path:
        """Move the folder's entries named in `names` (and their NAME@MACHINE copies) into a new
        DIR/replaced-TIME/; returns it."""
        names = set(names)
        aside = aside_folder(self.folder)
        for entry in sorted(self.folder.iterdir()):
            if entry.name in names or entry.name.split("@")[0] in names:
                entry.rename(aside / entry.name)
        return aside

    def close(self) -> None:
        """Release the lock (also released when the process ends); closing twice is harmless."""
        if self._handle is not None:
            self._handle.close()
            self._handle = None


def claim(folder: Path, index: str, what: str, *, resume: bool = False, force: bool = False) -> Claim:
    """Lock DIR (made where it is missing) before any long work, refusing a folder another command holds, and
    one that holds a `what` (its `index` file is there) unless `resume` or `force`; both at once are refused."""
    if resume and force:
        raise BenchError(f"--resume keeps the {what} in --out and --force replaces it: give one of them")
    folder = Path(folder)
    existing = next((f for f in (folder, *folder.parents) if f.exists()), None)
    if existing is not None and not existing.is_dir():
        raise BenchError(f"--out {folder}: {existing} is a file, not a folder; give a folder for the {what} (made "
                         "where it is missing)")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise BenchError(f"--out {folder}: the folder cannot be made ({e.strerror or e}); give a folder this "
                         "process can write in") from None
    held = Claim(folder, index, what, resume=resume, force=force, handle=_lock(folder))
    if held.holds and not (resume or force):
        held.close()
        raise BenchError(f"{folder} already holds a {what}; --resume finishes it, --force replaces it (the old "
                         "files move to a replaced-TIME folder inside), or use another --out")
    return held


@contextmanager
def hold(folder: Path):
    """DIR's lock while a command that writes into an existing results folder works (report, gate): refused, as
    `run` refuses, where another command holds it, and where DIR is not a folder this process can write in (before
    any work). A folder that is not there is left to the command's own reading to name."""
    folder = Path(folder)
    if not folder.is_dir():
        yield
        return
    handle = _lock(folder)
    try:
        yield
    finally:
        handle.close()


def _lock(folder: Path):
    """An exclusive lock on DIR/.lock for this process, or a BenchError when another command holds it or DIR
    cannot be written."""
    import fcntl
    try:
        handle = open(folder / LOCK, "a+")
    except OSError as e:
        raise BenchError(f"cannot write {folder}: {e.strerror or e}; give a results folder this process can write "
                         "in (copy it elsewhere)") from None
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        handle.close()
        raise BenchError(f"{folder} is in use by another shadebench run; wait for it or use another --out") from None
    return handle


def aside_folder(folder: Path) -> Path:
    """A new, empty DIR/replaced-TIME/ (with -2, -3 ... where that exists) for outputs being replaced."""
    stamp = datetime.now().strftime('%Y%m%d-%H%M%S')
    aside = folder / f"replaced-{stamp}"
    n = 1
    while aside.exists():
        n += 1
        aside = folder / f"replaced-{stamp}-{n}"
    aside.mkdir()
    return aside


#: Every file a command writes into a run's folder (run, report, gate and gate --html's compare.html): the
#: folder's own, moved aside by run --force (bench.store).
RUN_OUTPUTS = ("results.json", "results.csv", "regions.csv", "answer.json", "report.html", "summary.md", "gate.json",
               "gate.md", "compare.html", "renders")
#: What a results folder owns (a run's, a suite's): no command writes one of these except into its own folder
#: (check_output). renders/ and what is inside it count as one.
RUN_FILES = (*RUN_OUTPUTS, LOCK, "suite.json")


def holds_results(folder: Path) -> bool:
    """Whether `folder` holds a run or a suite (its results.json, suite.json or lock is there)."""
    return any((folder / name).exists() for name in ("results.json", "suite.json", LOCK))


def check_output(path, inputs=(), *, own: Path | None = None) -> None:
    """Refuse (BenchError) to write `path` where it is one of the command's `inputs` (files, or folders whose
    files are inputs), or a file inside a results folder (its RUN_FILES, its renders/, any other), unless that
    folder is the command's `own` (gate writes gate.json into the run it gates). The one check every command that
    writes a file makes before any work (bench.cli applies it)."""
    target = Path(path).expanduser().absolute().resolve()
    if own is not None:  # as resolved as the folders it is compared with (gate --current LINK writes into LINK)
        own = Path(own).expanduser().absolute().resolve()
    if target.exists() and not target.is_file() and not target.is_dir():
        # A device, FIFO or socket: the atomic writer would rename a new file over it (/dev/null replaced).
        raise BenchError(f"{path} is not a regular file (a device, FIFO or socket): writing would replace it; "
                         "give the path of a file")
    for given in inputs:
        if given is None or str(given).startswith("builtin:"):
            continue
        source = Path(given).expanduser().absolute().resolve()
        inside = source.is_dir() and target.parent == source and target.name in RUN_FILES
        if target == source or inside:
            raise BenchError(f"{path} is an input of this command ({given}); writing it would replace what is "
                             "read: give another output path")
    for folder in (target.parent, *target.parents):
        if folder == own or not holds_results(folder):
            continue
        # Every file in a run's folder is its own commands' (run, report, gate): another command's page there
        # would replace one (gate --html's compare.html) or stay beside the next run after its --force. A folder
        # held by its lock alone (a run that has saved nothing yet; `.lock` is a common name) owns its RUN_FILES.
        index = any((folder / name).exists() for name in ("results.json", "suite.json"))
        owned = target.parent == folder and target.name in RUN_FILES
        if index or owned or (folder / "renders") in (target, *target.parents):
            raise BenchError(f"{path} is a file of the results in {folder} (its {target.relative_to(folder)}); a "
                             "run's folder holds only what its own commands write there: give a path outside it")
