"""Progress on long work, the one implementation: a tqdm bar on a terminal; one plain line per step where the
stream is not a terminal or $CI is set (a bar's carriage returns garble a CI log); nothing once set_quiet(True)
(the CLI's --quiet). meshes/ may not import bench/, so its long functions take a progress(i, n, name) callback,
which callback() makes from a Progress."""
from __future__ import annotations

import os
import sys
import time

_quiet = False


def set_quiet(quiet: bool = True) -> None:
    """Silence every Progress (quiet=True) or let them write again (False); the CLI sets it per command."""
    global _quiet
    _quiet = bool(quiet)


def is_quiet() -> bool:
    return _quiet


def add_quiet_option(parser) -> None:
    """--quiet (-q) on an argparse parser; the CLI passes its value to set_quiet before the command runs."""
    parser.add_argument("--quiet", "-q", action="store_true",
                        help="no progress (a bar on a terminal, a line a step otherwise); results, warnings and "
                             "errors still print")


def in_ci() -> bool:
    """$CI set to anything but '', '0' or 'false' (GitHub Actions, GitLab and most others set CI=true)."""
    return os.environ.get("CI", "").strip().lower() not in ("", "0", "false")


class Progress:
    """Counts `total` steps of `label` on `stream` (default sys.stderr); step(message) after each.

    lines : on a stream that is not a terminal, write at most this many lines, evenly spread, the last step's
    always among them (None: one a step).
    """

    def __init__(self, total: int, label: str, stream=None, *, lines: int | None = None):
        self.total, self.label, self.done = max(int(total), 1), label, 0
        self.stream = stream if stream is not None else sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)()) and not in_ci()
        self.lines = lines
        self.start = time.perf_counter()
        self._bar = None  # made at the first step, so no bar shows for work that never starts

    def step(self, message: str = "") -> None:
        self.done += 1
        if _quiet:
            return
        if self.tty:
            if self.done <= self.total:  # past the total (more steps than promised) the closed bar stays as it is
                self._bar_step(message)
        elif self._line_due():
            elapsed = time.perf_counter() - self.start
            self.stream.write(f"{self.label} {self.done}/{self.total} ({elapsed:.0f}s) {message}".rstrip() + "\n")
            self.stream.flush()

    def _line_due(self) -> bool:
        if self.lines is None or self.done >= self.total:
            return True
        return self.done * self.lines // self.total > (self.done - 1) * self.lines // self.total

    def _bar_step(self, message: str) -> None:
        from tqdm import tqdm
        if self._bar is None:
            self._bar = tqdm(total=self.total, desc=self.label, file=self.stream, leave=True, dynamic_ncols=True,
                             mininterval=0, unit="step")
            # Made at the first step, it counts its time from this Progress's start (the first step's work).
            self._bar.start_t -= time.perf_counter() - self.start
            self._bar.last_print_t = self._bar.start_t
        self._bar.set_postfix_str(message[:50], refresh=False)
        self._bar.update(1)
        if self.done >= self.total:
            self.close()

    def close(self) -> None:
        """End the bar (a newline after it); idempotent, and called by the last step."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None


def callback(label: str, stream=None, *, lines: int | None = None):
    """A progress(i, n, name) callback for meshes' long functions (fetch, lod_ladder): a Progress of n steps,
    made at the first call, that steps with `name` as its message."""
    bar = None

    def report(i: int, n: int, name: str) -> None:
        nonlocal bar
        if bar is None:
            bar = Progress(n, label, stream, lines=lines)
        bar.step(str(name))
    return report
