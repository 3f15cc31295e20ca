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
@pytest.mark.parametrize("method", ["fast-simplification", "pymeshlab"])
def test_decimate(benchmark, method):
    car = meshes.load("builtin:car")
    levels = benchmark.pedantic(meshes.lod_ladder, args=(car, (0.1,)), kwargs={"method": method, "use_cache": False},
                                rounds=3)
    assert levels[0].off_target < 0.1
