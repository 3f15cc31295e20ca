"""Shared fixtures: a private cache and data folder per session, the car from ../shared, small meshes."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
NISSAN_ZIP = REPO.parent / "shared" / "meshes" / "nissan-gtr.zip"

# Set before any test imports the packages, so no test reads or writes the user's own cache.
if "SHADEBENCH_CACHE" not in os.environ or os.environ.get("CI") != "true":
    import tempfile
    _tmp = Path(tempfile.mkdtemp(prefix="shadebench-tests-"))
    os.environ["SHADEBENCH_CACHE"] = str(_tmp / "cache")
    os.environ["SHADEBENCH_DATA"] = str(_tmp / "data")


@pytest.hookimpl(tryfirst=True)
def pytest_configure(config):
    """Benchmarks run once, untimed, in the ordinary test run, and timed with `pytest --benchmark-only` (or
    --benchmark-enable). A --benchmark-disable in addopts would refuse --benchmark-only, hence this hook."""
    if not (config.getoption("benchmark_only", False) or config.getoption("benchmark_enable", False)):
        config.option.benchmark_disable = True
    from tests import quick
    quick.FULL = runs_slow_tests(config)
    quick.load_profile(quick.FULL)


def runs_slow_tests(config) -> bool:
    """Whether this run's -m selects tests marked slow (no -m, or CI's "slow or not slow": yes; the quick
    command's 'not slow': no)."""
    expr = config.getoption("markexpr", "") or ""
    if not expr.strip():
        return True
    from _pytest.mark.expression import Expression
    return bool(Expression.compile(expr).evaluate(lambda name, **kwargs: name == "slow"))


@pytest.fixture(scope="session")
def nissan_zip() -> Path:
    """The lab's car; tests that need it are skipped, with the reason, where ../shared is absent."""
    if not NISSAN_ZIP.exists():
        pytest.skip(f"the car is not here: {NISSAN_ZIP} is absent (it ships in ../shared beside the repo)")
    return NISSAN_ZIP


@pytest.fixture(scope="session")
def nissan(nissan_zip):
    import meshes
    return meshes.load(nissan_zip)


#: The default method's nissan-gtr ladder that meshes' slow test checks and the decimation benchmark builds.
NISSAN_LADDER = (0.02, 0.05, 0.15, 0.4)


@pytest.fixture(scope="session")
def nissan_ladder(nissan):
    """The default method's ladder of nissan-gtr at NISSAN_LADDER, built once a session, uncached (no cache entry
    read or written: the decimation and the Hausdorff measurement of each level run), shared by the tests that read
    it (built twice, it took a minute of CI's full run)."""
    import meshes
    return meshes.lod_ladder(nissan, NISSAN_LADDER, use_cache=False)


@pytest.fixture(scope="session")
def gl():
    """The one GL context of the test session (llvmpipe here)."""
    from shading import GLContext
    with GLContext() as context:
        yield context


@pytest.fixture
def ctx_gl(gl):
    """The session's context with GL state reset for this test."""
    gl.reset_state()
    return gl


def save_png(path, image):
    """Write a (h, w, 3) float picture as PNG (for looking at what a test saw)."""
    import numpy as np
    from PIL import Image
    Image.fromarray((np.clip(image, 0, 1) * 255).round().astype("uint8")).save(path)


@pytest.fixture(scope="session")
def real_runs(tmp_path_factory):
    """Six real quick sweeps of builtin:car, the third and fourth with a slower fragment shader (tests/real_runs.py),
    shared by compare's and history's slow tests."""
    from tests.real_runs import six_runs
    return six_runs(tmp_path_factory.mktemp("real-runs"))
