"""Shader programs from files under shading/glsl/, specialized by defines and cached by (files, defines)."""
from __future__ import annotations

import re
from contextlib import contextmanager
from pathlib import Path
from typing import Callable

from .errors import ShaderCompileError, ShadingError

GLSL_DIR = Path(__file__).parent / "glsl"
_INCLUDE = re.compile(r'^\s*#include\s+"([^"]+)"\s*$')
#: Shader source patches: name -> function(file name, expanded source) -> source, applied to every program
#: built while installed. The shipped code installs none; tests install them (tests/hooks.py) to plant a known
#: slowdown or bug and check that the gates catch it. A run records the names installed (results.json
#: test_switches) and a baseline refuses a run that had any. A patch must keep the source's line count.
_PATCHES: dict[str, Callable[[str, str], str]] = {}


@contextmanager
def source_patch(name: str, patch: Callable[[str, str], str]):
    """Install a source patch for the block (for tests)."""
    _PATCHES[name] = patch
    try:
        yield
    finally:
        _PATCHES.pop(name, None)


def installed_patches() -> list[str]:
    """The names of the source patches installed now (none outside tests)."""
    return sorted(_PATCHES)


def _expand(name: str, defines: dict | None) -> tuple[list[str], dict[int, tuple[str, int]]]:
    """Lines of glsl/NAME with defines after #version and includes expanded, and the map from each GL line
    number to (file, line in that file)."""
    path = GLSL_DIR / name
    if not path.is_file():
        raise ShadingError(f"no shader {name!r} under {GLSL_DIR}")
    lines = path.read_text().splitlines()
    if not lines or not lines[0].startswith("#version"):
        raise ShadingError(f"{path}: line 1 must be #version")
    out = [lines[0]]
    for key, value in sorted((defines or {}).items()):
        out.append(f"#define {key} {value}" if value is not None else f"#define {key}")
    # After the defines the compiler counts from 2 again, so a line of the file keeps its number. Includes are
    # counted on (drivers do not report #line's source-string number), and the map tells which file it was.
    out.append("#line 2")
    line_map = {1: (name, 1)}
    gl_line = 2
    for number, line in enumerate(lines[1:], 2):
        match = _INCLUDE.match(line)
        if match:
            included = match.group(1)
            if not (GLSL_DIR / included).is_file():
                raise ShadingError(f"{path}:{number}: included file {included!r} does not exist")
            for inner_number, inner in enumerate((GLSL_DIR / included).read_text().splitlines(), 1):
                out.append(inner)
                line_map[gl_line] = (included, inner_number)
                gl_line += 1
        else:
            out.append(line)
            line_map[gl_line] = (name, number)
            gl_line += 1
    return out, line_map


def preprocess(name: str, defines: dict | None = None) -> str:
    """The source of glsl/NAME, specialized by `defines` (inserted after #version), includes expanded."""
    return "\n".join(_expand(name, defines)[0]) + "\n"


def locate_errors(log: str, line_map: dict[int, tuple[str, int]]) -> str:
    """Rewrite a compiler log's locations (Mesa "0:L(C)", NVIDIA "0(L)") as "file:line"."""
    def where(line: int) -> str:
        file, number = line_map.get(line, ("?", line))
        return f"{file}:{number}"
    log = re.sub(r"\b\d+:(\d+)\((\d+)\)", lambda m: f"{where(int(m.group(1)))}:{m.group(2)}", log)
    return re.sub(r"\b\d+\((\d+)\)", lambda m: where(int(m.group(1))), log)


class ProgramCache:
    """Programs of one context, built once per (vertex file, fragment file, defines)."""

    def __init__(self, ctx):
        self.ctx = ctx
        self._programs: dict[tuple, object] = {}

    def get(self, vertex: str, fragment: str, defines: dict | None = None):
        key = (vertex, fragment, tuple(sorted((defines or {}).items())), tuple(installed_patches()))
        program = self._programs.get(key)
        if program is None:
            program = self._programs[key] = self._build(vertex, fragment, defines or {})
        return program

    def _build(self, vertex: str, fragment: str, defines: dict):
        (vs, vs_map), (fs, fs_map) = _expand(vertex, defines), _expand(fragment, defines)
        vs, fs = "\n".join(vs) + "\n", "\n".join(fs) + "\n"
        for patch in _PATCHES.values():
            vs, fs = patch(vertex, vs), patch(fragment, fs)
        try:
            return self.ctx.program(vertex_shader=vs, fragment_shader=fs)
        except Exception as e:  # moderngl.Error: the compiler's log
            log = str(e)
            failed, source, line_map = ((fragment, fs, fs_map) if "fragment_shader" in log else (vertex, vs, vs_map))
            raise ShaderCompileError(str(GLSL_DIR / failed), defines, source, locate_errors(log, line_map)) from None

    def release(self) -> None:
        for program in self._programs.values():
            program.release()
        self._programs.clear()
