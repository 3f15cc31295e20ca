"""What a suite runs on a Dask worker: the worker's one GL context, the LOD ladder task and the slice task.

A slice is one model at one size and sampling: every level x view x mode, run by bench.sweep.run_sweep with
resume=True into DIR/<model>/tasks/<W>x<H>-<sampling>/<machine>/, where <machine> names the worker's host and
GL fingerprint (machine_slug). A worker killed mid-slice loses only the case it was timing: Dask reruns the task,
and on the same machine the rerun resumes from the rows already written; on another machine it starts that
machine's own folder, so rows of two machines never share one. Every attempt appends a start record, and an end
or error record, to the slice's attempts.jsonl.
"""
from __future__ import annotations

import contextlib
import hashlib
import json
import os
import re
import socket
import time
import traceback
import uuid
import warnings
from dataclasses import replace
from datetime import datetime, timezone
from pathlib import Path

#: The worker process's GL context, made at its first slice and kept for the process's life.
_GL = None
ATTEMPTS = "attempts.jsonl"
MACHINE = "machine.json"
LOG = "log.txt"


@contextlib.contextmanager
def worker_gl():
    """The process's one GLContext, current on this thread inside the block.

    moderngl's EGL contexts are current per thread, and a Dask worker may run its next task on another thread
    of its pool: the context is made current on no thread after it is made, and each task enters it (and leaves
    it) on its own thread. GL state is reset for each task."""
    global _GL
    if _GL is None:
        from shading import GLContext
        gl = GLContext()
        gl.ctx.__exit__(None, None, None)  # not current on the making thread: any thread may enter it
        _GL = gl
    with _GL.ctx:
        _GL.reset_state()
        yield _GL


def machine_of(gl) -> dict:
    """The machine a row was timed on: host name and the environment fingerprint (GL renderer, vendor and
    version, CPU, OS, Python, packages, commit), with a slug to name its folders by."""
    from ..environment import fingerprint
    env = fingerprint(gl)
    host = socket.gethostname()
    digest = hashlib.sha256(json.dumps({"host": host, **env}, sort_keys=True, default=str).encode()).hexdigest()
    return {"host": host, "slug": machine_slug(host, env.get("gl_renderer", ""), digest), "environment": env}


def machine_slug(host: str, renderer: str, digest: str) -> str:
    """'box-llvmpipe-llvm-15-0-6-256-bits-1a2b3c4d': the host, the renderer's words, 8 hex of the fingerprint."""
    def words(text: str, n: int) -> str:
        return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-")[:n].strip("-") or "unknown"
    return f"{words(host, 24)}-{words(renderer, 32)}-{digest[:8]}"


def worker_identity() -> dict:
    """This worker's address, name and host (outside a Dask worker: the process id)."""
    try:
        from distributed import get_worker
        worker = get_worker()
        address, name = worker.address, str(worker.name)
    except (ImportError, ValueError):
        address = name = f"local-{os.getpid()}"
    return {"worker": address, "name": name, "host": socket.gethostname(), "pid": os.getpid()}


def append_attempt(folder: Path, record: dict) -> None:
    """One JSON line in folder/attempts.jsonl, written with one append (a killed worker leaves whole lines)."""
    folder.mkdir(parents=True, exist_ok=True)
    line = json.dumps({**record, "time": datetime.now(timezone.utc).isoformat(timespec="seconds")}) + "\n"
    with open(folder / ATTEMPTS, "a") as f:
        f.write(line)


def read_attempts(folder: Path) -> list[dict]:
    """The records of folder/attempts.jsonl; a torn last line (a worker killed while writing) is skipped."""
    try:
        lines = (Path(folder) / ATTEMPTS).read_text().splitlines()
    except FileNotFoundError:
        return []
    out = []
    for line in lines:
        try:
            out.append(json.loads(line))
        except ValueError:
            continue
    return out


def build_ladder(task: dict) -> dict:
    """The ladder task: load the model and build its LOD ladder into the cache the slices read (task['cache']);
    returns the suite's name of the model, the model's own name (in case keys), its content hash, the levels
    (label, triangles) and the warnings raised."""
    import meshes
    os.environ["SHADEBENCH_CACHE"] = task["cache"]
    started = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("default")
        config = task["config"]
        model = meshes.load(config.model)
        levels = meshes.lod_ladder(model, config.levels, recipe=meshes.Recipe(config.method))
    return {"model": task["model"], "model_name": model.name, "model_hash": model.content_hash, **worker_identity(),
            "levels": [{"lod": lv.label, "triangles": lv.achieved_triangles} for lv in levels],
            "seconds": time.perf_counter() - started, "warnings": _messages(caught)}


def run_slice(task: dict, ladder: dict) -> dict:
    """The slice task (submitted with resources={'GPU': 1}, after its model's ladder): run_sweep of one model at
    one size and sampling with the worker's GL context, resuming what an earlier attempt wrote on this machine.
    Returns the slice, its model, the machine, the worker, the seconds it took and the warnings raised."""
    os.environ["SHADEBENCH_CACHE"] = task["cache"]
    folder = Path(task["folder"])
    who = worker_identity()
    attempt = {"run": task["run"], "phase": task["config"].phase, "attempt": uuid.uuid4().hex[:12], **who}
    append_attempt(folder, {"event": "start", **attempt})
    started = time.perf_counter()
    try:
        with worker_gl() as gl:
            machine = machine_of(gl)
            out = folder / machine["slug"]
            _write_machine(out, machine)
            with _captured(out / LOG) as caught:
                _sweep(task, out, {"worker": who["worker"], "host": who["host"], "machine": machine["slug"],
                                   "gl_renderer": gl.renderer, "gl_version": gl.version, "suite_run": task["run"]},
                       gl)
    except Exception as e:
        append_attempt(folder, {"event": "error", **attempt, "error": f"{type(e).__name__}: {e}",
                                "seconds": time.perf_counter() - started})
        raise
    append_attempt(folder, {"event": "end", **attempt, "machine": machine["slug"],
                            "seconds": time.perf_counter() - started})
    return {"slice": task["slice"], "model": task["model"], "machine": machine["slug"], **who,
            "seconds": time.perf_counter() - started, "warnings": _messages(caught)}


def _sweep(task: dict, out: Path, tags: dict, gl) -> None:
    """run_sweep of the slice's RunConfig into `out`, resuming; every row tagged with its worker and machine."""
    from ..sweep import run_sweep
    run_sweep(replace(task["config"], out=out, row_tags=tuple(tags.items())), gl=gl)


def _write_machine(out: Path, machine: dict) -> None:
    from bench.results.files import write_atomic
    if not (out / MACHINE).exists():
        write_atomic(out / MACHINE, (json.dumps(machine, indent=1, default=str) + "\n").encode())


@contextlib.contextmanager
def _captured(log: Path):
    """The sweep's output (progress lines, its log, tracebacks) appended to `log`; warnings recorded, and
    written there too, to be returned to the client, which shows each once."""
    log.parent.mkdir(parents=True, exist_ok=True)
    with open(log, "a") as stream, contextlib.redirect_stdout(stream), contextlib.redirect_stderr(stream), \
            warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("default")
        stream.write(f"--- {datetime.now(timezone.utc).isoformat(timespec='seconds')} pid {os.getpid()}\n")
        try:
            yield caught
        except Exception:
            stream.write(traceback.format_exc())
            raise
        finally:
            for message in _messages(caught):
                stream.write(f"warning: {message}\n")


def _messages(caught) -> list[str]:
    return list(dict.fromkeys(str(w.message) for w in caught))
