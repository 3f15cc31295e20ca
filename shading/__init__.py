"""shadebench shading: the GL context, shader programs, scenes, the renderer and the float64 reference."""
from .context import GLContext
from .effects import Effects, effects_for
from .errors import ShaderCompileError, ShadingError
from .renderer import MODES, GPUMesh, Renderer
from .scene import Light, Scene, View, load_scene

__all__ = ["Effects", "GLContext", "GPUMesh", "Light", "MODES", "Renderer", "Scene", "ShaderCompileError",
           "ShadingError", "View", "effects_for", "load_scene"]
