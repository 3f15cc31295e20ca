"""Tests that time frames run alone when the suite runs on several workers (pytest-xdist, README "Tests").

A test marked `alone` asserts on measured frame times (the same code twice within noise, a slowed fragment shader
caught): another worker's test drawing beside it would be timed in its frames. Each worker takes a lock around
every test: a shared one for ordinary tests, an exclusive one for `alone` tests, behind a turnstile, so that an
`alone` test waiting for the room stops new tests from entering it and waits only for the tests already running.
The locks are flock(2) on files in a folder of the run (`run_folder`), named by the id every worker of one xdist
run shares (PYTEST_XDIST_TESTRUNUID, which the controller sets and whose folder it removes at the end); without
xdist there is one process and nothing to lock.

`shared_once` makes a session fixture's files once a run for all workers (the six real runs): the first worker to
ask makes them in the run's folder, holding its lock; the others wait for it and read them.
"""
from __future__ import annotations

import fcntl
import os
import shutil
import tempfile
import uuid
from contextlib import contextmanager
from pathlib import Path

import pytest

MARK = "alone"


_UID = pytest.StashKey[str]()


def _folder(uid: str) -> Path:
    return Path(tempfile.gettempdir()) / f"shadebench-tests-{uid}"


def run_folder() -> Path | None:
    """The folder every worker of this xdist run shares; None outside an xdist worker."""
    uid = os.environ.get("PYTEST_XDIST_TESTRUNUID")
    if not uid or not os.environ.get("PYTEST_XDIST_WORKER"):
        return None
    folder = _folder(uid)
    folder.mkdir(exist_ok=True)
    return folder


def controller_configure(config) -> None:
    """On the xdist controller: choose the run's id (xdist hands it to every worker), so that its folder can be
    removed at the end."""
    if os.environ.get("PYTEST_XDIST_WORKER") or getattr(config.option, "numprocesses", None) in (None, 0):
        return
    if getattr(config.option, "testrunuid", None) is None:
        config.option.testrunuid = uuid.uuid4().hex
    config.stash[_UID] = config.option.testrunuid


def controller_unconfigure(config) -> None:
    uid = config.stash.get(_UID, None)
    if uid is not None:
        shutil.rmtree(_folder(uid), ignore_errors=True)


class Room:
    """The lock of one worker: enter(alone) before a test, leave() after it."""

    def __init__(self, folder: Path):
        self._turnstile = open(folder / "turnstile.lock", "a+")
        self._room = open(folder / "room.lock", "a+")

    def enter(self, alone: bool) -> None:
        fcntl.flock(self._turnstile, fcntl.LOCK_EX)
        try:
            fcntl.flock(self._room, fcntl.LOCK_EX if alone else fcntl.LOCK_SH)
        finally:
            fcntl.flock(self._turnstile, fcntl.LOCK_UN)

    def leave(self) -> None:
        fcntl.flock(self._room, fcntl.LOCK_UN)


@contextmanager
def shared_once(name: str, fallback: Path):
    """(folder, made): the folder of `name` this run's workers share and whether its files are made already (a
    file `made` in it); the caller makes them where not, then touches `made`. Held under the folder's lock, so
    one worker makes them and the others wait. Outside xdist: `fallback`, not made."""
    root = run_folder()
    if root is None:
        yield fallback, False
        return
    folder = root / name
    folder.mkdir(exist_ok=True)
    with open(root / f"{name}.lock", "a+") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            yield folder, (folder / "made").exists()
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)

