"""SSIM, the metric every case computes four times (pair, highlights, and each mode against the reference)."""
import numpy as np
import pytest

from bench import metrics


@pytest.fixture(scope="module")
def pictures():
    rng = np.random.default_rng(3)
    a = rng.random((360, 640, 3))
    b = np.clip(a + 0.05 * rng.standard_normal(a.shape), 0, 1)
    return a, b


@pytest.mark.benchmark(group="ssim 640x360")
def test_ssim_map(benchmark, pictures):
    a, b = pictures
    full = benchmark(metrics.ssim_map, a, b)
    assert full.shape == (360, 640) and 0 < full.mean() < 1
    assert metrics.ssim(a, a) == pytest.approx(1.0, abs=1e-12)  # a picture against itself: exactly 1
