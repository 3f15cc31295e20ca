"""A fixed calibration draw: the yardstick a run's frame times are divided by.

The time gate compares frame_ms / calibration_ms between runs, so the calibration must not change when the
code under test does: its geometry and shaders are written out here, apart from shading/glsl/ and the mesh
code. Changing anything below changes what baselines mean; bump VERSION when you do, and the gate will refuse
to compare frame_per_calibration across versions.
"""
from __future__ import annotations

import numpy as np

from .context import GLContext

VERSION = 1
DESCRIPTION = "a 32,768-triangle UV sphere 0.9 of the frame high, one Blinn-Phong light per fragment (fixed GLSL)"

_VERTEX = """#version 330
in vec3 in_position;
uniform float u_aspect;
out vec3 v_normal;
out vec3 v_position;
void main() {
    v_normal = in_position;
    v_position = in_position + vec3(0.0, 0.0, -3.0);  // view space, eye at the origin looking down -z
    gl_Position = vec4(0.9 * in_position.x / u_aspect, 0.9 * in_position.y, -0.5 * in_position.z, 1.0);
}
"""
_FRAGMENT = """#version 330
in vec3 v_normal;
in vec3 v_position;
out vec4 f_color;
void main() {
    vec3 n = normalize(v_normal);
    vec3 l = normalize(vec3(2.0, 3.0, 1.0) - v_position);
    vec3 v = normalize(-v_position);
    vec3 h = normalize(l + v);
    float d = max(dot(n, l), 0.0);
    float s = d > 0.0 ? pow(max(dot(n, h), 0.0), 48.0) : 0.0;
    f_color = vec4(vec3(0.08) + vec3(0.6, 0.3, 0.2) * d + vec3(0.5) * s, 1.0);
}
"""


def _sphere(rings: int = 128, segments: int = 128) -> tuple[np.ndarray, np.ndarray]:
    """Unit UV sphere: (rings+1)*(segments+1) vertices, 2*rings*segments triangles (poles included)."""
    theta = np.linspace(0.0, np.pi, rings + 1)
    phi = np.linspace(0.0, 2.0 * np.pi, segments + 1)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    positions = np.stack([np.sin(t) * np.cos(p), np.cos(t), np.sin(t) * np.sin(p)], axis=-1).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(rings), np.arange(segments), indexing="ij")
    a = (i * (segments + 1) + j).ravel()
    b, c, d = a + segments + 1, a + 1, a + segments + 2
    triangles = np.concatenate([np.stack([a, b, c], 1), np.stack([c, b, d], 1)])
    return positions.astype("f4"), triangles.astype("u4")


class Calibration:
    """The fixed draw at one size, in its own framebuffer. frame() draws it and waits for the GPU."""

    def __init__(self, gl: GLContext, size: tuple[int, int]):
        ctx = self.ctx = gl.ctx
        self.size = tuple(int(v) for v in size)
        positions, triangles = _sphere()
        self.triangles = len(triangles)
        self.program = ctx.program(vertex_shader=_VERTEX, fragment_shader=_FRAGMENT)
        self.program["u_aspect"].value = self.size[0] / self.size[1]
        self._vbo = ctx.buffer(positions.tobytes())
        self._ibo = ctx.buffer(triangles.tobytes())
        self._vao = ctx.vertex_array(self.program, [(self._vbo, "3f", "in_position")], index_buffer=self._ibo,
                                     index_element_size=4)
        self._color, self._depth = ctx.renderbuffer(self.size, 4), ctx.depth_renderbuffer(self.size)
        self.fbo = ctx.framebuffer(color_attachments=[self._color], depth_attachment=self._depth)

    def draw(self) -> None:
        import moderngl
        self.fbo.use()
        self.fbo.clear(0.0, 0.0, 0.0, 1.0, depth=1.0)
        self.ctx.enable_only(moderngl.DEPTH_TEST)
        self._vao.render(moderngl.TRIANGLES)

    def frame(self) -> None:
        self.draw()
        self.ctx.finish()

    def read(self) -> np.ndarray:
        """The picture as (height, width, 3) float32 in [0, 1], top row first (for looking at it)."""
        w, h = self.size
        data = np.frombuffer(self.fbo.read(components=3, dtype="f1"), dtype=np.uint8)
        return data.reshape(h, w, 3)[::-1].astype(np.float32) / 255.0

    def release(self) -> None:
        for obj in (self._vao, self._vbo, self._ibo, self.program, self.fbo, self._color, self._depth):
            obj.release()

    def __enter__(self) -> "Calibration":
        return self

    def __exit__(self, *exc) -> None:
        self.release()
