"""Hot paths of meshes/: normals (ours against trimesh, same arrays, same run), loading, decimation."""
import numpy as np
import pytest

import meshes


@pytest.mark.benchmark(group="vertex_normals nissan-gtr")
def test_vertex_normals_ours(benchmark, nissan_arrays):
    positions, triangles, _ = nissan_arrays
    normals = benchmark(meshes.vertex_normals, positions, triangles)
    assert normals.shape == positions.shape and np.isfinite(normals).all()


@pytest.mark.benchmark(group="vertex_normals nissan-gtr")
def test_vertex_normals_trimesh(benchmark, nissan_arrays):
    import trimesh
    positions, triangles, _ = nissan_arrays

    def trimesh_normals():
        return trimesh.Trimesh(positions, triangles, process=False).vertex_normals
    normals = benchmark(trimesh_normals)
    assert normals.shape == positions.shape


@pytest.mark.benchmark(group="load nissan-gtr.zip")
def test_load_parse(benchmark, nissan_zip):
    model = benchmark.pedantic(meshes.load, args=(nissan_zip,), kwargs={"use_cache": False}, rounds=3)
    assert model.triangle_count == 639_446


@pytest.mark.benchmark(group="load nissan-gtr.zip")
def test_load_cached_ours(benchmark, nissan_zip):
    meshes.load(nissan_zip)  # fill the cache
    model = benchmark.pedantic(meshes.load, args=(nissan_zip,), rounds=5)
    assert model.triangle_count == 639_446


@pytest.mark.benchmark(group="decimate 10% builtin:car")
@pytest.mark.parametrize("method", meshes.lod.DECIMATORS)
def test_decimate(benchmark, method):
    car = meshes.load("builtin:car")
    levels = benchmark.pedantic(meshes.lod_ladder, args=(car, (0.1,)), kwargs={"recipe": meshes.Recipe(method), "use_cache": False},
                                rounds=3)
    assert levels[0].off_target < 0.05


#: (method, fallback): each method on its own, and the default with its per-part fallback.
LADDER_METHODS = [("meshoptimizer", False), ("meshoptimizer", True), ("fast-simplification", False),
                  ("pymeshlab", False)]


@pytest.mark.slow
@pytest.mark.benchmark(group="decimate ladder nissan-gtr")
@pytest.mark.parametrize("method, fallback", LADDER_METHODS, ids=[f"{m}{'+fallback' * f}" for m, f in LADDER_METHODS])
def test_decimate_ladder_nissan(benchmark, nissan, method, fallback, request):
    """The 2/5/15/40% ladder, uncached, one round (each level's time, off-target and error go to extra_info;
    the timed ladder includes the Hausdorff measurement of each level, as a user's ladder does). The methods other
    than the default run only where benchmarks are timed (--benchmark-only): in the ordinary run they took 70 s of
    CI's 30 minutes, and the default method's ladder is what the sweep builds."""
    if benchmark.disabled and method != "meshoptimizer":
        pytest.skip(f"{method}'s nissan-gtr ladder is timed with --benchmark-only (70 s of CI's full run otherwise)")
    if benchmark.disabled and meshes.Recipe(method, fallback=fallback) == meshes.Recipe():
        # Untimed, the default recipe's ladder is the session's (tests/conftest.py nissan_ladder: the same call).
        levels = request.getfixturevalue("nissan_ladder")
    else:
        levels = benchmark.pedantic(meshes.lod_ladder, args=(nissan, (0.02, 0.05, 0.15, 0.4)),
                                    kwargs={"recipe": meshes.Recipe(method, fallback=fallback), "use_cache": False},
                                    rounds=1)
    for lv in levels:
        benchmark.extra_info[f"{lv.fraction:g}"] = {
            "off": round(lv.achieved_triangles / lv.requested_triangles - 1, 4), "decimate_seconds": lv.seconds,
            "hausdorff_max": lv.hausdorff_max, "fallback_parts": lv.fallback_parts, "note": lv.note}
    assert [lv.fraction for lv in levels] == [0.02, 0.05, 0.15, 0.4]
    assert all(lv.achieved_triangles >= 0.95 * lv.requested_triangles for lv in levels)
    if fallback or method == "pymeshlab":
        assert all(lv.off_target <= 0.05 for lv in levels), [lv.note for lv in levels]
    else:
        assert all(lv.fallback_parts == 0 for lv in levels)


@pytest.mark.slow
@pytest.mark.benchmark(group="level between powers of 4 nissan-gtr")
@pytest.mark.parametrize("fraction", [2.0, 2.7])
def test_between_level_nissan(benchmark, nissan, fraction):
    """A level between x1 and x4 built (the x4 midpoint subdivision decimated keeping its normals), uncached, three
    rounds, without the Hausdorff measurement a ladder adds; its triangles within the ladder's tolerance."""
    parts = benchmark.pedantic(meshes.lod._subdivided, args=(nissan, fraction, "midpoint"), rounds=3)
    made = sum(p.triangle_count for p in parts)
    benchmark.extra_info["off"] = round(made / (fraction * nissan.triangle_count) - 1, 5)
    assert abs(made - fraction * nissan.triangle_count) <= 0.05 * fraction * nissan.triangle_count
