"""Bodies: tetrahedral meshes with regions and landmarks, their checks and I/O,
and the built-in parametric shapes (horse, camel, sphere, bar)."""

from .body import Body, TET10_EDGES
from .validate import MeshError, check_body, face_components, orient_cells

__all__ = ["Body", "TET10_EDGES", "MeshError", "check_body", "face_components", "orient_cells"]
from .shapes import bar, camel, horse, sphere  # noqa: E402,F401  (gmsh is imported lazily)
