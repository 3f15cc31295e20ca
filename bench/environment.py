"""The environment a run happened in: GL, CPU, OS, Python and package versions, git commit."""
from __future__ import annotations

import os
import platform
import subprocess
from importlib import metadata
from pathlib import Path

PACKAGES = ("numpy", "moderngl", "trimesh", "pymeshlab", "fast-simplification", "meshoptimizer", "scikit-image",
            "pandas", "flip-evaluator", "matplotlib", "jinja2")


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def git_commit() -> str | None:
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=Path(__file__).resolve().parent, text=True,
                             capture_output=True, timeout=5)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None


def commit_time(commit: str) -> str | None:
    """When `commit` was made (committer date, ISO 8601), from the repository this shadebench runs from; None
    where there is no repository or it lacks the commit (a shallow clone, another fork)."""
    if not commit or commit.startswith("-"):
        return None
    try:
        out = subprocess.run(["git", "log", "-1", "--format=%cI", commit, "--"], cwd=Path(__file__).resolve().parent,
                             text=True, capture_output=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None if out.returncode == 0 else None


#: llvmpipe's rendering threads where the user has not chosen: with one, another process's burst on a shared
#: machine takes the spare core instead of stalling half of every frame (docs/MEASUREMENTS.md, LP_NUM_THREADS).
SOFTWARE_THREADS = "1"


def steady_software_rasterizer() -> None:
    """Before any GL context of the process: give llvmpipe one rendering thread unless LP_NUM_THREADS is set.
    GPU drivers ignore the variable. The value in use is recorded in the fingerprint."""
    os.environ.setdefault("LP_NUM_THREADS", SOFTWARE_THREADS)


def fingerprint(gl=None) -> dict:
    versions = {}
    for name in PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    env = {"cpu_model": cpu_model(), "cpu_count": os.cpu_count(), "os": platform.platform(),
           "python": platform.python_version(), "packages": versions, "git_commit": git_commit(),
           "lp_num_threads": os.environ.get("LP_NUM_THREADS")}
    if gl is not None:
        env.update(gl.fingerprint)
    return env
