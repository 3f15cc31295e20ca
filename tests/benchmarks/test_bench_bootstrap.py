"""The bootstrap of a median (bench.analysis.decisions.resampled_medians), the work of every decision: the medians
of DRAWS resampled rows, by sorting each row (row_medians, ours) against np.median's partition, at the sizes a
row holds (6 rounds, the least a decision takes, to a few hundred)."""
import numpy as np
import pytest

from bench.analysis import decisions


@pytest.fixture(scope="module", params=(6, 20, 100, 400))
def resampled(request):
    n = request.param
    x = np.random.default_rng(n).standard_normal(n)
    return x[np.random.default_rng(1).integers(0, n, size=(decisions.DRAWS, n))]


@pytest.mark.benchmark(group="bootstrap medians")
def test_medians_ours(benchmark, resampled):
    medians = benchmark(decisions.row_medians, resampled)
    assert np.array_equal(medians, np.median(resampled, axis=1))  # bit for bit


@pytest.mark.benchmark(group="bootstrap medians")
def test_medians_numpy(benchmark, resampled):
    assert benchmark(np.median, resampled, axis=1).shape == (decisions.DRAWS,)
