"""shadebench meshes: model types, loaders and validation, normals, LOD ladder, procedural models, cache."""
from .loaders import MeshWarning, load
from .lod import Level, lod_ladder
from .model import Diagnostics, Material, MeshError, Model, Part
from .normals import normals_and_valid, split_creases, vertex_normals

__all__ = ["Diagnostics", "Level", "Material", "MeshError", "MeshWarning", "Model", "Part", "load", "lod_ladder",
           "normals_and_valid", "split_creases", "vertex_normals"]
