"""A child Python process for CPU work beside this one: `python -m bench.helper`, fed pickled calls of module-level
functions on its stdin, answering with pickled results on its stdout, in order.

A plain child rather than multiprocessing: spawn runs the parent's main script again in the child (a script
calling run_sweep without a __main__ guard would start a second sweep), fork copies GL and thread state.
"""
from __future__ import annotations

import os
import pickle
import subprocess
import sys
import threading
import traceback
from collections import deque
from concurrent.futures import Future
from pathlib import Path


class Helper:
    """One child process; submit(function, *args) returns a Future of function(*args) run there."""

    def __init__(self):
        self._process = subprocess.Popen([sys.executable, "-m", "bench.helper"], stdin=subprocess.PIPE,
                                         stdout=subprocess.PIPE, cwd=Path(__file__).resolve().parents[1])
        self._pending: deque = deque()
        self._lock = threading.Lock()
        self._reader = threading.Thread(target=self._collect, name="bench-helper-results", daemon=True)
        self._reader.start()

    def submit(self, function, *args) -> Future:
        future: Future = Future()
        with self._lock:
            self._pending.append(future)
            try:
                _send(self._process.stdin, (function, args))
            except OSError as e:
                self._pending.remove(future)
                future.set_exception(RuntimeError(f"the helper process has ended ({e})"))
        return future

    def _collect(self) -> None:
        while True:
            message = _receive(self._process.stdout)
            with self._lock:
                if message is None:  # the child ended: whatever is pending will not come
                    status = self._process.wait()
                    for future in self._pending:
                        future.set_exception(RuntimeError(f"the helper process ended (exit status {status}) "
                                                          "before finishing this work"))
                    self._pending.clear()
                    return
                future = self._pending.popleft()
            ok, value = message
            if ok:
                future.set_result(value)
            else:
                future.set_exception(value)

    def close(self) -> None:
        """Let the child finish what it was given, then end it."""
        try:
            self._process.stdin.close()
        except OSError:
            pass
        try:
            self._process.wait(timeout=120)
        except subprocess.TimeoutExpired:
            self._process.kill()
            self._process.wait()
        self._reader.join(timeout=5)
        self._process.stdout.close()


def _send(stream, obj) -> None:
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    stream.write(len(data).to_bytes(8, "little") + data)
    stream.flush()


def _receive(stream):
    head = stream.read(8)
    if len(head) < 8:
        return None
    return pickle.loads(stream.read(int.from_bytes(head, "little")))


def serve() -> None:
    """The child's loop: a call from stdin, (True, result) or (False, the exception) to stdout, until stdin
    closes. Anything the work prints goes to stderr, so that stdout carries results only."""
    results = os.fdopen(os.dup(sys.stdout.fileno()), "wb")
    os.dup2(sys.stderr.fileno(), sys.stdout.fileno())
    while (call := _receive(sys.stdin.buffer)) is not None:
        function, args = call
        try:
            message = (True, function(*args))
        except Exception as e:  # raised again in the parent, where the result is collected
            message = (False, e)
        try:
            _send(results, message)
        except Exception:  # an exception that does not pickle: send its traceback
            _send(results, (False, RuntimeError(traceback.format_exc())))


if __name__ == "__main__":
    serve()
