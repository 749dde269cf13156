"""The one place that talks to gmsh: lazy import, a quiet session, model → `Body`.

gmsh is GPL-licensed and an optional extra (``pip install "modalsuper[shapes]"``),
so nothing here imports it at module import time: `import_gmsh` does, on first
use, and turns a failure into `GmshUnavailableError` with the fix in the message.

`session` initialises gmsh quietly and deterministically (no terminal output,
no user configuration files, one thread, a fixed random seed) and always
cleans up: it finalizes gmsh if it initialised it, otherwise it removes its own
model and restores every option it changed, so a caller's gmsh session survives.

`model_to_body` converts the 3-D elements of the current gmsh model to a
checked `Body` (compact node numbering, VTK node order, positive orientation,
physical volume groups as regions).
"""

from __future__ import annotations

import contextlib
import importlib
import importlib.metadata
import logging

import numpy as np

from .body import TET10_EDGES, Body
from .validate import MeshError, check_body, orient_cells

__all__ = [
    "GmshUnavailableError",
    "import_gmsh",
    "gmsh_version",
    "session",
    "model_to_body",
    "GMSH_TO_VTK_TET10",
    "DEBIAN_PACKAGES",
    "straighten_bad_p2",
    "P2_JACOBIAN_THRESHOLD",
]

log = logging.getLogger(__name__)

#: Debian/Ubuntu packages that the gmsh wheel's shared library needs on a bare machine.
DEBIAN_PACKAGES = (
    "libglu1-mesa",
    "libgl1",
    "libxrender1",
    "libxcursor1",
    "libxft2",
    "libxinerama1",
    "libgomp1",
)

#: gmsh type 11 (10-node tetrahedron) lists its edge nodes on the edges
#: (01), (12), (20), (30), (32), (31); VTK wants (01), (12), (02), (03), (13), (23),
#: so the last two are swapped (the same permutation meshio uses).
GMSH_TO_VTK_TET10 = np.array([0, 1, 2, 3, 4, 5, 6, 7, 9, 8])

_TET4, _TET10 = 4, 11  # gmsh element type numbers

from ..tolerances import P2_JACOBIAN_THRESHOLD  # noqa: E402 (defined in tolerances.py)
from ..errors import ModalsuperError

#: Options set by `session` (name → value). One thread and a fixed seed make
#: meshes reproducible; no terminal output keeps library code quiet.
_SESSION_OPTIONS = {
    "General.Terminal": 0,
    "General.Verbosity": 2,
    "General.NumThreads": 1,
    "Mesh.MaxNumThreads1D": 1,
    "Mesh.MaxNumThreads2D": 1,
    "Mesh.MaxNumThreads3D": 1,
    "Mesh.RandomSeed": 1,
}


class GmshUnavailableError(ModalsuperError, ImportError):
    """gmsh (the optional extra ``shapes``) cannot be imported; the message says how to fix it."""


_gmsh_module = None


def _install_hint(exc: BaseException) -> str:
    msg = (
        "the built-in shapes need gmsh, an optional dependency: "
        'pip install "modalsuper[shapes]"'
    )
    text = str(exc)
    shared_lib = isinstance(exc, OSError) or any(
        s in text for s in (".so", "shared object", "shared librar", "cannot open", "DLL", "dylib")
    )
    if shared_lib:
        msg += (
            f". gmsh is installed but its shared library failed to load ({text}); on a bare "
            "Debian/Ubuntu machine install the system libraries it needs: "
            f"apt-get install {' '.join(DEBIAN_PACKAGES)}"
        )
    else:
        msg += f" (import failed with: {type(exc).__name__}: {text})"
    return msg


def import_gmsh():
    """Import and return the gmsh module, once.

    Returns
    -------
    module
        The ``gmsh`` Python module.

    Raises
    ------
    GmshUnavailableError
        If gmsh is not installed (the message says ``pip install
        "modalsuper[shapes]"``) or its shared library cannot be loaded (the
        message also names the Debian packages to ``apt-get install``).
    """
    global _gmsh_module
    if _gmsh_module is None:
        try:
            _gmsh_module = importlib.import_module("gmsh")
        except (ImportError, OSError) as exc:
            raise GmshUnavailableError(_install_hint(exc)) from exc
    return _gmsh_module


def gmsh_version() -> str:
    """The installed gmsh version, read from package metadata when possible.

    Reading the metadata avoids loading gmsh's shared library, so a cache hit
    of a built-in shape needs no gmsh at all.

    Returns
    -------
    str
        For example ``"4.15.2"``.

    Raises
    ------
    GmshUnavailableError
        If gmsh is neither in the package metadata nor importable.
    """
    for dist in ("gmsh", "gmsh-dev"):
        try:
            return importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            pass
    return str(import_gmsh().__version__)


#: Option values to restore, one dict per active `session` that did not
#: initialise gmsh itself (the caller's gmsh session must survive ours).
_restore_stack: list = []


@contextlib.contextmanager
def session(name: str = "modalsuper"):
    """A quiet, single-threaded, seeded gmsh session holding one fresh model.

    Parameters
    ----------
    name : str
        Name of the gmsh model that is created (and made current).

    Yields
    ------
    module
        The ``gmsh`` module, with the new model current.

    Notes
    -----
    If gmsh was not initialised, it is initialised without reading user
    configuration files (a ``~/.gmshrc`` cannot change the meshes) and is
    always finalized on exit, also after an exception. If the caller already
    runs gmsh, only this session's model is removed and every option set
    through this session (`set_options`) gets its previous value back; the
    caller's other option values then also apply to the meshing (the mesh
    cache cannot see them).
    """
    gmsh = import_gmsh()
    owner = not gmsh.isInitialized()
    previous_model = None
    if owner:
        gmsh.initialize(readConfigFiles=False, interruptible=False)
    else:
        with contextlib.suppress(Exception):
            previous_model = gmsh.model.getCurrent()
        _restore_stack.append({})
    try:
        for key, value in _SESSION_OPTIONS.items():
            with contextlib.suppress(Exception):  # an option missing from an older gmsh
                set_options(gmsh, {key: value})
        gmsh.model.add(name)
        gmsh.model.setCurrent(name)
        yield gmsh
    finally:
        if owner:
            gmsh.finalize()
        else:
            saved = _restore_stack.pop()
            with contextlib.suppress(Exception):
                gmsh.model.setCurrent(name)
                gmsh.model.remove()
            for key, value in saved.items():
                with contextlib.suppress(Exception):
                    gmsh.option.setNumber(key, value)
            if previous_model:
                with contextlib.suppress(Exception):
                    gmsh.model.setCurrent(previous_model)


def set_options(gmsh, options: dict) -> None:
    """Set gmsh numeric options (name → number), remembering old values for `session`."""
    saved = _restore_stack[-1] if _restore_stack else None
    for key, value in options.items():
        if saved is not None and key not in saved:
            saved[key] = gmsh.option.getNumber(key)
        gmsh.option.setNumber(key, float(value))


# -- model -> Body ---------------------------------------------------------------
def _check_edge_nodes(points, cells) -> None:
    """Raise `MeshError` unless the edge nodes sit on their VTK edges.

    Curved boundary edges move single nodes far from the chord midpoint, so the
    test is statistical: for each of the six edge slots, the median distance
    from the node to its edge's midpoint must be below 10 % of the edge
    length (a wrong permutation puts it about half an edge away).
    """
    x = points[cells]
    va, vb = x[:, TET10_EDGES[:, 0]], x[:, TET10_EDGES[:, 1]]  # (m, 6, 3)
    off = np.linalg.norm(x[:, 4:] - (va + vb) / 2, axis=-1)
    rel = off / np.linalg.norm(vb - va, axis=-1)
    med = np.median(rel, axis=0)
    if np.any(med > 0.1):
        raise MeshError(
            f"10-node edge nodes are off their VTK edges (median offset / edge length per "
            f"slot {np.round(med, 3).tolist()}): the gmsh -> VTK node permutation is wrong"
        )


def straighten_bad_p2(points, cells, threshold: float = P2_JACOBIAN_THRESHOLD):
    """Move the edge nodes of badly curved 10-node cells back to their edge midpoints.

    Curving boundary edges onto the CAD surfaces can invert cells at concave
    creases (where two primitives meet). Each pass finds the cells whose
    Jacobian ratio is below `threshold` and puts all six of their edge nodes
    at the midpoints of their vertices; a straight cell has ratio 1, so the
    passes end. Only those few cells lose their curved boundary.

    Parameters
    ----------
    points : ndarray, shape (n_points, 3)
    cells : ndarray of int, shape (n_cells, 10), VTK order, positively oriented
    threshold : float
        Smallest acceptable Jacobian ratio.

    Returns
    -------
    points : ndarray, shape (n_points, 3)
        A copy with the moved edge nodes.
    n_cells : int
        How many cells were straightened (over all passes).
    """
    from .validate import p2_jacobian_min

    points = np.array(points, dtype=np.float64, copy=True)
    cells = np.asarray(cells)
    done = np.zeros(cells.shape[0], dtype=bool)
    candidates = np.arange(cells.shape[0])
    for _ in range(50):
        jmin = p2_jacobian_min(points, cells[candidates])
        bad = candidates[jmin < threshold]
        bad = bad[~done[bad]]
        if bad.size == 0:
            break
        done[bad] = True
        c = cells[bad]
        for k, (i, j) in enumerate(TET10_EDGES):
            points[c[:, 4 + k]] = 0.5 * (points[c[:, i]] + points[c[:, j]])
        # re-check every cell that shares a node with a straightened one
        touched = np.zeros(points.shape[0], dtype=bool)
        touched[c[:, 4:].ravel()] = True
        candidates = np.flatnonzero(touched[cells].any(axis=1))
    return points, int(done.sum())


def model_to_body(gmsh) -> Body:
    """Convert the 3-D mesh of the current gmsh model to a checked `Body`.

    Parameters
    ----------
    gmsh : module
        The gmsh module, inside `session`, after ``gmsh.model.mesh.generate(3)``.

    Returns
    -------
    Body
        Points (n_points, 3) in metres (only nodes used by tetrahedra,
        numbered compactly in gmsh's order), cells (n_cells, 4) or
        (n_cells, 10) in VTK order and positively oriented, and the physical
        volume groups as `regions`. 10-node cells whose Jacobian ratio is
        below `P2_JACOBIAN_THRESHOLD` are straightened
        (`straighten_bad_p2`). Passed through `check_body`.

    Raises
    ------
    MeshError
        If there are no tetrahedra, orders are mixed, edge nodes are not on
        their edges, or `check_body` fails.
    """
    groups = {}
    for dim, ptag in gmsh.model.getPhysicalGroups(3):
        name = gmsh.model.getPhysicalName(dim, ptag) or f"volume_{ptag}"
        groups[name] = [int(t) for t in gmsh.model.getEntitiesForPhysicalGroup(dim, ptag)]

    blocks, entity_of_block = [], []
    for _, vtag in gmsh.model.getEntities(3):
        types, _, node_tags = gmsh.model.mesh.getElements(3, vtag)
        for etype, nt in zip(types, node_tags):
            if etype not in (_TET4, _TET10):
                raise MeshError(
                    f"volume {vtag} holds gmsh element type {etype}; only tetrahedra "
                    "(type 4) and 10-node tetrahedra (type 11) are supported"
                )
            nn = 4 if etype == _TET4 else 10
            blocks.append(np.asarray(nt, dtype=np.int64).reshape(-1, nn))
            entity_of_block.append(vtag)
    if not blocks:
        raise MeshError("the gmsh model has no tetrahedra: was mesh.generate(3) run?")
    widths = {b.shape[1] for b in blocks}
    if len(widths) != 1:
        raise MeshError("the gmsh model mixes 4- and 10-node tetrahedra")
    raw = np.concatenate(blocks)
    entity = np.concatenate([np.full(b.shape[0], t) for b, t in zip(blocks, entity_of_block)])
    if raw.shape[1] == 10:
        raw = raw[:, GMSH_TO_VTK_TET10]

    tags, coords, _ = gmsh.model.mesh.getNodes()
    tags = np.asarray(tags, dtype=np.int64)
    coords = np.asarray(coords, dtype=np.float64).reshape(-1, 3)
    order = np.argsort(tags)
    tags, coords = tags[order], coords[order]
    used = np.unique(raw)
    pos = np.searchsorted(tags, used)
    if np.any(pos >= tags.size) or np.any(tags[np.minimum(pos, tags.size - 1)] != used):
        raise MeshError("a tetrahedron references a node tag that gmsh did not return")
    points = coords[pos]
    cells = np.searchsorted(used, raw)
    if cells.shape[1] == 10:
        _check_edge_nodes(points, cells)
    cells, n_flipped = orient_cells(points, cells)
    if n_flipped:
        log.debug("flipped %d negatively oriented cells", n_flipped)
    if cells.shape[1] == 10:
        points, n_straight = straighten_bad_p2(points, cells)
        if n_straight:
            log.info("straightened %d badly curved 10-node cells", n_straight)
    regions = {
        name: np.flatnonzero(np.isin(entity, vtags)) for name, vtags in groups.items()
    }
    return check_body(Body(points, cells, regions=regions))
