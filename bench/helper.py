"""A child Python process for CPU work beside this one: `python -m bench.helper`, fed pickled calls of module-level
functions on its stdin, answering with pickled results on its stdout, in order.

A plain child rather than multiprocessing: spawn runs the parent's main script again in the child (a script
calling run_sweep without a __main__ guard would start a second sweep), fork copies GL and thread state.

The child works in the parent's working folder, so a relative path means the same file in both, and imports this
checkout's packages whatever that folder holds (`python -P`, the checkout first on PYTHONPATH). It ends quietly
when the parent does: on the end of its input, on a result it can no longer send, and it leaves Ctrl-C to the
parent (which closes its input).
"""
from __future__ import annotations

import os
import pickle
import signal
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
        self._process = subprocess.Popen([sys.executable, "-P", "-m", "bench.helper"], stdin=subprocess.PIPE,
                                         stdout=subprocess.PIPE, env=child_environment(),  # in this working folder
                                         process_group=0)  # a terminal's Ctrl-C goes to the parent only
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


def child_environment() -> dict:
    """This process's environment with the checkout that holds this module first on PYTHONPATH: the child
    (started with -P, which keeps its working folder off sys.path) imports the same packages as its parent."""
    root = str(Path(__file__).resolve().parents[1])
    paths = [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p and p != root]
    return {**os.environ, "PYTHONPATH": os.pathsep.join([root, *paths])}


def _send(stream, obj) -> None:
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    stream.write(len(data).to_bytes(8, "little") + data)
    stream.flush()


def _receive(stream):
    """The next message, or None at the end of the stream (a message cut short by the sender's end included)."""
    head = stream.read(8)
    if len(head) < 8:
        return None
    size = int.from_bytes(head, "little")
    body = stream.read(size)
    return pickle.loads(body) if len(body) == size else None


def serve() -> None:
    """The child's loop: a call from stdin, (True, result) or (False, the exception) to stdout, until stdin
    closes. Anything the work prints goes to stderr, so that stdout carries results only. Once the parent is
    gone (its end of stdout closed), the child exits at once and quietly."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the parent too; it closes our stdin
    results = os.fdopen(os.dup(sys.stdout.fileno()), "wb")
    os.dup2(sys.stderr.fileno(), sys.stdout.fileno())
    try:
        while (call := _receive(sys.stdin.buffer)) is not None:
            _answer(results, call)
    except (BrokenPipeError, ConnectionResetError):
        os._exit(0)  # the parent has gone: nothing to send results to, and no traceback to print
    results.close()


def _answer(results, call) -> None:
    function, args = call
    try:
        message = (True, function(*args))
    except Exception as e:  # raised again in the parent, where the result is collected
        message = (False, e)
    try:
        _send(results, message)
    except (BrokenPipeError, ConnectionResetError):
        raise
    except Exception:  # an exception that does not pickle: send its traceback
        _send(results, (False, RuntimeError(traceback.format_exc())))


if __name__ == "__main__":
    serve()
