"""Bodies: tetrahedral meshes with regions and landmarks, their checks and I/O,
and the built-in parametric shapes (horse, camel, sphere, bar; gmsh is imported
only when a shape is built and is not in the cache)."""

from .body import TET10_EDGES, Body
from .io import MeshFileError, load_mesh, save
from .shapes import bar, camel, horse, sphere
from .structured import box_mesh
from .validate import (MeshError, check_body, coincident_tolerance, face_components,
                       find_coincident_nodes, merge_coincident_nodes, orient_cells)

__all__ = ["Body", "TET10_EDGES", "MeshError", "MeshFileError", "check_body", "face_components",
           "orient_cells", "find_coincident_nodes", "merge_coincident_nodes",
           "coincident_tolerance", "load_mesh", "save", "horse", "camel", "sphere", "bar",
           "box_mesh"]
