"""shadebench meshes: model types, loaders and validation, normals, LOD ladder, procedural models, cache, and the
limits on what is read and allocated (meshes.limits)."""
from .limits import LimitError
from .loaders import load, parse_mtl
from .lod import Level, Recipe, lod_ladder
from .model import (FRAMINGS, Diagnostics, Framing, Material, MeshError, MeshWarning, Model, Part, conditioned,
                    framing)
from .normals import normals_and_valid, split_corner_normals, split_creases, vertex_normals

__all__ = ["FRAMINGS", "Diagnostics", "Framing", "Level", "LimitError", "Material", "MeshError", "MeshWarning", "Model", "Part",
           "Recipe", "conditioned", "framing", "load", "lod_ladder", "normals_and_valid", "parse_mtl", "split_corner_normals",
           "split_creases", "vertex_normals"]
