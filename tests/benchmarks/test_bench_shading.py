"""One frame per mode: our renderer against a minimal raw moderngl loop over the same buffers and program."""
import moderngl
import numpy as np
import pytest

import meshes
from shading import Renderer, Scene

SIZE = (1280, 720)


@pytest.fixture(scope="module")
def setup(gl):
    renderer = Renderer(gl, Scene(), SIZE)
    mesh = renderer.upload(meshes.load("builtin:car"))
    yield renderer, mesh
    mesh.release()
    renderer.release()


def raw_frame(renderer, mesh, program, uniforms, vaos, materials):
    """The least a frame can be: bind, clear, write uniforms, one render per material, finish."""
    ctx = renderer.ctx
    renderer.fbo.use()
    renderer.fbo.clear(0.08, 0.08, 0.1, 1.0, depth=1.0)
    ctx.enable_only(moderngl.DEPTH_TEST)
    for name, data in uniforms.items():
        program[name].write(data)
    for vao, (values, count) in zip(vaos, materials):
        for name, value in values:
            program[name].value = value
        vao.render(moderngl.TRIANGLES, vertices=count)
    ctx.finish()


@pytest.mark.parametrize("mode", ["vertex", "fragment"])
@pytest.mark.benchmark(group="frame builtin:car 1280x720 (opaque)")
def test_frame_raw(benchmark, setup, mode):
    renderer, mesh = setup
    fx = renderer.effects(mesh).without("blend")
    program = renderer.program(mode, fx)
    uniforms = {k: v for k, v in renderer.setup(mesh, 0).uniforms.items() if k in program}
    vaos = [mesh.vao(program, g) for g in mesh.groups]
    materials = [([(n, v) for n, v in (("u_kd", g.material.kd), ("u_ks", g.material.ks), ("u_ns", g.material.ns),
                                       ("u_opacity", g.material.opacity)) if n in program], g.count)
                 for g in mesh.groups]
    benchmark(raw_frame, renderer, mesh, program, uniforms, vaos, materials)
    # The raw loop draws the same frame as ours, to the last bit: the benchmark compares like with like.
    w, h = SIZE
    raw = np.frombuffer(renderer.fbo.read(components=3), dtype=np.uint8).reshape(h, w, 3)[::-1].copy()
    renderer.draw(mesh, mode, 0, effects=fx)
    assert raw.max() > 50 and np.array_equal(raw, renderer.read_u8(mode))


@pytest.mark.parametrize("mode", ["vertex", "fragment"])
@pytest.mark.benchmark(group="frame builtin:car 1280x720 (opaque)")
def test_frame_ours(benchmark, setup, mode):
    renderer, mesh = setup
    fx = renderer.effects(mesh).without("blend")

    def frame():
        renderer.draw(mesh, mode, 0, effects=fx)
        renderer.finish()
    benchmark(frame)
    assert renderer.last_draw_calls == len(mesh.groups)
    image = renderer.read()
    assert np.isfinite(image).all() and image.max() > 0.2
