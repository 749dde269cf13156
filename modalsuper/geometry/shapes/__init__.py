"""Built-in parametric shapes meshed with gmsh's OpenCASCADE kernel.

`horse` and `camel` are quadrupeds (nose toward −x, z up, left side at −y,
feet on z = 0) with the paper's six sensor landmarks and a wall contact
patch; `sphere` and `bar` are simple bodies with known volumes and
frequencies, for tests. gmsh (an optional GPL extra, ``pip install
"modalsuper[shapes]"``) is imported only when a mesh is built; a cached mesh
loads without it. Meshes are cached on disk (see
`modalsuper.geometry.shapes._cache`).
"""

from .._gmsh import GmshUnavailableError
from .camel import CAMEL_PARAMETERS, CAMEL_INSERT_BOX, camel
from .horse import DEFAULT_INSERT_BOX, HORSE_PARAMETERS, horse
from .primitives import bar, sphere
from ._cad import LANDMARKS

#: The landmarks and node sets of the body each built-in shape returns: known
#: before meshing, so a scene naming another one is refused before any work.
SHAPE_LANDMARKS = {"horse": LANDMARKS, "camel": LANDMARKS, "sphere": (), "bar": ()}
SHAPE_NODE_SETS = {"horse": ("wall_patch",), "camel": ("wall_patch",), "sphere": ("wall_patch",),
                   "bar": ("wall_patch",)}

__all__ = [
    "horse",
    "camel",
    "sphere",
    "bar",
    "DEFAULT_INSERT_BOX",
    "CAMEL_INSERT_BOX",
    "HORSE_PARAMETERS",
    "CAMEL_PARAMETERS",
    "GmshUnavailableError",
    "SHAPE_LANDMARKS",
    "SHAPE_NODE_SETS",
]
