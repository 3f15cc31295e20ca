"""shadebench shading: the GL context, shader programs, scenes, the renderer and the float64 reference."""
