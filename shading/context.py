"""The one owner of the headless OpenGL context (moderngl through EGL)."""
from __future__ import annotations

from .errors import ShadingError

INSTALL_HINT = "on Debian or Ubuntu: apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri"


class GLContext:
    """A headless OpenGL 3.3+ context through EGL: Mesa llvmpipe without a GPU, the vendor's EGL with one.

    Use as a context manager; everything made through it is released on exit. renderer, vendor and version
    hold GL_RENDERER, GL_VENDOR and GL_VERSION.
    """

    def __init__(self, backend: str = "egl"):
        import moderngl
        try:
            self.ctx = moderngl.create_standalone_context(backend=backend, require=330)
        except Exception as e:  # glcontext raises plain Exceptions for a missing library or device
            raise ShadingError(f"no OpenGL 3.3 context through {backend.upper()} ({e}); {INSTALL_HINT}") from None
        info = self.ctx.info
        self.renderer = str(info.get("GL_RENDERER", "unknown"))
        self.vendor = str(info.get("GL_VENDOR", "unknown"))
        self.version = str(info.get("GL_VERSION", "unknown"))
        self._released = False

    @property
    def fingerprint(self) -> dict:
        return {"gl_renderer": self.renderer, "gl_vendor": self.vendor, "gl_version": self.version}

    def finish(self) -> None:
        self.ctx.finish()

    def reset_state(self) -> None:
        """Back to the state the renderer expects: depth test on, no blending, no culling."""
        import moderngl
        self.ctx.enable_only(moderngl.DEPTH_TEST)
        self.ctx.front_face = "ccw"

    def release(self) -> None:
        if not self._released:
            self.ctx.release()
            self._released = True

    def __enter__(self) -> "GLContext":
        return self

    def __exit__(self, *exc) -> None:
        self.release()
