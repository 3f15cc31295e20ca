"""Test hooks: shader source patches that plant a known slowdown or a known bug (shading.programs.source_patch),
so that tests can check that the gates catch them. The shipped code carries no test-only switch; a run made
while a patch is installed records its name (results.json test_switches.patches) and cannot become a baseline."""
from __future__ import annotations

from contextlib import contextmanager

from shading.programs import source_patch

_SHADE = "    f_color = vec4(shade(v_position, n), u_opacity);"


def _slow_loop(extra: int) -> str:
    # `extra` more evaluations of the lighting a fragment, each on its own nudged normal so that the compiler
    # cannot hoist them out of the loop; the picture stays the same to far below one 8-bit step. One line, so
    # that the compiler's line numbers still match the file's.
    return (f"    {{ vec3 acc = vec3(0.0); for (int i = 0; i < {extra}; ++i) acc += shade(v_position, "
            f"normalize(n + vec3(float(i) * 1e-4))); n = normalize(n + acc * 1e-12); }}")


@contextmanager
def slow_fragment(extra: int):
    """The per-fragment shader does `extra` more lighting evaluations a fragment."""
    def patch(name: str, source: str) -> str:
        if name != "fragment_lit.frag":
            return source
        assert _SHADE in source, "fragment_lit.frag changed: update tests/hooks.py"
        return source.replace(_SHADE, _slow_loop(extra) + " " + _SHADE.strip())
    with source_patch(f"slow_fragment({extra})", patch):
        yield


@contextmanager
def wrong_normal_matrix():
    """Both lit vertex shaders use the normal matrix transposed (the inverse instead of the inverse-transpose
    of the model-view), a classic bug."""
    def patch(name: str, source: str) -> str:
        if name not in ("vertex_lit.vert", "fragment_lit.vert"):
            return source
        assert "u_normal_matrix * in_normal" in source, f"{name} changed: update tests/hooks.py"
        return source.replace("u_normal_matrix * in_normal", "transpose(u_normal_matrix) * in_normal")
    with source_patch("wrong_normal_matrix", patch):
        yield
