"""The error type of the shading package."""
from bench.results.files import ShadebenchError


class ShadingError(ShadebenchError):
    """Bad input to shading (a scene file, a matrix, a size) or no usable OpenGL; the message says the fix."""


class ShaderCompileError(ShadingError):
    """A shader failed to compile or link; carries the file, the defines and the numbered source."""

    def __init__(self, file: str, defines: dict, source: str, log: str):
        self.file, self.defines, self.source, self.log = file, dict(defines), source, log
        numbered = "\n".join(f"{i:4d}  {line}" for i, line in enumerate(source.splitlines(), 1))
        super().__init__(f"{file} with defines {self.defines} failed to compile: {log.strip()}\n{numbered}")
