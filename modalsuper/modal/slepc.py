"""The modal basis on SLEPc/PETSc under MPI: ``ModalBasis.compute(model, solver="slepc")``.

The same problem as the serial path of `modalsuper.modal.basis` (the null
space H0 built from geometry, the elastic modes by shift-and-invert at the
same negative shift, M-orthogonalised against H0, a Rayleigh-Ritz step in the
computed space), solved by an existing distributed engine:

- **assembly in parallel**: the nodes are split into contiguous blocks, one
  per rank (rank r owns the DOFs ``3 * node + component`` of its block); a cell
  belongs to the rank that owns its first vertex. Each rank assembles its own
  cells (the model's assembler, on a sub-mesh of those cells) and adds them
  into PETSc ``MPIAIJ`` matrices preallocated exactly from the mesh; PETSc
  sends the rows of other ranks to them. No rank ever holds the global K or M.
- **eigen-solve**: SLEPc's Krylov-Schur for the generalized symmetric problem
  ``K x = lambda M x``, spectral transformation shift-and-invert at
  ``sigma < 0`` (``K - sigma M`` is positive definite), the factorisation by
  MUMPS (Cholesky) through PETSc, H0 passed as the deflation space
  (``EPS.setDeflationSpace``: every Krylov vector is kept M-orthogonal to it).
- **clean-up in parallel**: the M-orthogonalisation against H0 and the
  Rayleigh-Ritz step work on each rank's rows, with small Gram matrices summed
  over the ranks; then the basis is gathered to rank 0.

`compute_basis` is collective (every rank of ``PETSc.COMM_WORLD`` calls it); it
returns the `ModalBasis` on rank 0 and None on the others. The cache
(`modalsuper.modal.cache.get_basis` with ``solver="slepc"``) stores it exactly
as a serial basis (same HDF5 layout, the key of the serial basis plus the
solver name), written by rank 0.

petsc4py and slepc4py are imported only when this solver is asked for
(`import_slepc`); without them the request is one `SlepcUnavailableError`
that says how to install them. On Debian the packages are
``python3-petsc4py python3-slepc4py python3-mpi4py`` (PETSc 3.18 with MUMPS),
used from a virtual environment made with Debian's ``/usr/bin/python3
-m venv --system-site-packages`` (README, "Distributed").

A rigid insert (``u = T q``, `RigidInsert`) is supported: the reduced pencil
``(T^T K T, T^T M T)`` is formed by PETSc (PtAP) on the distributed matrices,
with q distributed like the DOFs it keeps (the insert's motions on the last
rank). `ModelSpec` (the command line's way to avoid the global matrices) is
for free bodies; a constrained model comes as an `FEModel`. Every rank holds
the body's mesh (points and cells, not the matrices) and, for an insert, the
sparse T (one entry per kept DOF).
"""

from __future__ import annotations

import glob
import logging
import resource
import sys
import time
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np
import scipy.linalg as sla

from .. import tolerances as tol
from ..conventions import MOTIONS
from ..errors import InputError, InputTypeError, ModalsuperError

__all__ = ["compute_basis", "import_slepc", "ModelSpec", "SlepcUnavailableError", "node_ranges",
           "INSTALL_HINT"]

log = logging.getLogger(__name__)

#: What the error for a missing petsc4py/slepc4py tells the user to do.
INSTALL_HINT = ('apt-get install python3-petsc4py python3-slepc4py python3-mpi4py, then a venv '
                'from /usr/bin/python3 with --system-site-packages (README, "Distributed")')

#: Where Debian puts petsc4py and slepc4py when no petsc-dev alternative links /usr/lib/petsc.
_DEBIAN_SITE = ("/usr/lib/petscdir/petsc*/*-real/lib/python3/dist-packages",
                "/usr/lib/slepcdir/slepc*/*-real/lib/python3/dist-packages")


class SlepcUnavailableError(ModalsuperError, ImportError):
    """``solver="slepc"`` is asked for and petsc4py, slepc4py or mpi4py cannot be imported."""


def import_slepc():
    """Import and initialise petsc4py and slepc4py; return ``(PETSc, SLEPc)``.

    Debian's packages install them under ``/usr/lib/petscdir/...`` and rely
    on a ``/usr/lib/petsc`` link that only the ``petsc-dev`` package makes;
    when the plain import fails, those folders are tried.

    Returns
    -------
    PETSc, SLEPc : module
        ``petsc4py.PETSc`` and ``slepc4py.SLEPc``, initialised.

    Raises
    ------
    SlepcUnavailableError
        petsc4py, slepc4py or mpi4py is not installed (the message says how
        to install them).

    Examples
    --------
    >>> from modalsuper.modal.slepc import import_slepc, SlepcUnavailableError
    >>> try:
    ...     PETSc, SLEPc = import_slepc()
    ... except SlepcUnavailableError as exc:
    ...     PETSc = None
    """
    try:
        return _import()
    except ImportError:
        for pattern in _DEBIAN_SITE:
            for folder in sorted(glob.glob(pattern)):
                if folder not in sys.path:
                    sys.path.append(folder)
        try:
            return _import()
        except ImportError as exc:
            raise SlepcUnavailableError(
                f'solver="slepc" needs petsc4py, slepc4py and mpi4py ({exc}): '
                + INSTALL_HINT) from None


def _import():
    import petsc4py
    import slepc4py
    import mpi4py  # noqa: F401  (PETSc's communicators as mpi4py ones: gather, allreduce)

    petsc4py.init([])
    slepc4py.init([])
    from petsc4py import PETSc
    from slepc4py import SLEPc

    return PETSc, SLEPc


def node_ranges(n_nodes: int, n_ranks: int) -> np.ndarray:
    """Contiguous blocks of nodes, one per rank: rank r owns ``[b[r], b[r + 1])``.

    Parameters
    ----------
    n_nodes, n_ranks : int

    Returns
    -------
    ndarray of int64, shape (n_ranks + 1,)

    Examples
    --------
    >>> from modalsuper.modal.slepc import node_ranges
    >>> node_ranges(10, 3).tolist()
    [0, 3, 6, 10]
    """
    if int(n_ranks) != n_ranks or n_ranks < 1:
        raise InputError(f"n_ranks must be a positive integer, got {n_ranks!r}")
    if int(n_nodes) != n_nodes or n_nodes < n_ranks:
        raise InputError(f"n_nodes must be an integer >= n_ranks={n_ranks}, got {n_nodes!r}")
    return (np.arange(n_ranks + 1, dtype=np.int64) * int(n_nodes)) // int(n_ranks)


@dataclass(frozen=True, eq=False)
class ModelSpec:
    """What determines a free body's FE model, without its matrices.

    The attributes of `FEModel` that `ModalBasis.compute(..., solver="slepc")`
    and the cache key (`modalsuper.modal.cache.basis_key`) read: a command run
    under ``mpiexec`` builds this on every rank instead of an `FEModel`, so
    that no rank assembles the global matrices.

    Attributes
    ----------
    body : Body
    materials : mapping of str to Material
        As `FEModel.materials` (a single Material under ``"*"``).
    material_index : ndarray of int, shape (n_cells,)
    assembler : str
    constraint : None
        Always None (free bodies only).
    """

    body: object
    materials: object
    material_index: np.ndarray
    assembler: str = "numba"
    constraint: object = None

    @classmethod
    def from_body(cls, body, material, *, assembler="numba"):
        """The spec of ``FEModel.from_body(body, material, assembler=assembler)``.

        Parameters
        ----------
        body : Body
        material : Material
            One material for the whole body.
        assembler : {"numba", "skfem"}, optional

        Returns
        -------
        ModelSpec

        Examples
        --------
        >>> from modalsuper.fem.model import Material
        >>> from modalsuper.geometry.structured import box_mesh
        >>> from modalsuper.modal.slepc import ModelSpec
        >>> spec = ModelSpec.from_body(box_mesh(1.0, 0.5, 0.5, n=1), Material(1e6, 0.3, 1e3))
        >>> list(spec.materials), spec.material_index.tolist()[:3]
        (['*'], [0, 0, 0])
        """
        from ..fem.model import ASSEMBLERS, Material, WHOLE_BODY

        if not isinstance(material, Material):
            raise InputTypeError(f"material must be a Material, got {type(material).__name__}")
        if assembler not in ASSEMBLERS:
            raise InputError(f"assembler must be one of {ASSEMBLERS}, got {assembler!r}")
        index = np.zeros(body.n_cells, dtype=np.int64)
        index.setflags(write=False)
        return cls(body=body, materials=MappingProxyType({WHOLE_BODY: material}),
                   material_index=index, assembler=assembler)


# -- the parallel pieces --------------------------------------------------------------
class _Dist:
    """Row-distributed dense blocks (this rank's rows) and PETSc products on them."""

    def __init__(self, PETSc, comm, n_loc, n):
        self.PETSc, self.comm, self.mpi = PETSc, comm, comm.tompi4py()
        self.n_loc, self.n = n_loc, n
        self.x = PETSc.Vec().createMPI((n_loc, n), comm=comm)
        self.y = self.x.duplicate()

    def vec(self, a):
        """A new PETSc vector holding the local rows `a`."""
        v = self.x.duplicate()
        v.getArray()[:] = a
        return v

    def mult(self, A, X):
        """``A @ X`` for the local rows X (n_loc, k), column by column."""
        out = np.empty_like(X)
        xa = self.x.getArray()
        for j in range(X.shape[1]):
            xa[:] = X[:, j]
            A.mult(self.x, self.y)
            out[:, j] = self.y.getArray()
        return out

    def gram(self, X, Y):
        """``X.T @ Y`` over all ranks."""
        return self.mpi.allreduce(np.ascontiguousarray(X.T @ Y))

    def amax(self, x):
        return self.mpi.allreduce(float(np.abs(x).max(initial=0.0)), op=_mpi_max())

    def m_orthonormalize(self, V, M, against=None, MA=None):
        """`modalsuper.modal.basis.m_orthonormalize` on distributed rows (same steps)."""
        V = np.array(V, dtype=np.float64, copy=True)
        for _ in range(2):
            MV = self.mult(M, V)
            far = 0.0
            if against is not None:
                c = self.gram(against, MV)
                V -= against @ c
                MV -= MA @ c
                far = float(np.abs(c).max(initial=0.0))
            G = self.gram(V, MV)
            G = 0.5 * (G + G.T)
            far = max(far, float(np.abs(G - np.eye(G.shape[0])).max(initial=0.0)))
            L = np.linalg.cholesky(G)
            V = sla.solve_triangular(L, V.T, lower=True, check_finite=False).T
            if far < tol.ORTHO_ONE_PASS:
                break
        return V


def _mpi_max():
    from mpi4py import MPI

    return MPI.MAX


def _assemble(PETSc, comm, body, materials, index, assembler, nodes, say):
    """K and M as PETSc MPIAIJ matrices, each rank adding its own cells' contributions."""
    from ..fem.model import FEModel
    from ..geometry.body import Body

    rank, size = comm.getRank(), comm.getSize()
    lo, hi = int(nodes[rank]), int(nodes[rank + 1])
    cells = np.asarray(body.cells)
    n = 3 * body.n_points
    n_loc = 3 * (hi - lo)
    owner_node = np.searchsorted(nodes, np.arange(body.n_points), side="right") - 1
    mine = owner_node[cells[:, 0]] == rank
    # exact preallocation of my rows: the node graph of every cell that touches my nodes
    touch = np.any((cells >= lo) & (cells < hi), axis=1)
    tc = cells[touch]
    nn = tc.shape[1]
    a = np.repeat(tc, nn, axis=1).ravel()
    b = np.tile(tc, (1, nn)).ravel()
    keep = (a >= lo) & (a < hi)
    pairs = np.unique(a[keep] * np.int64(body.n_points) + b[keep])
    pa, pb = pairs // body.n_points, pairs % body.n_points
    local = (pb >= lo) & (pb < hi)
    d_nz = np.bincount(pa[local] - lo, minlength=hi - lo) * 3
    o_nz = np.bincount(pa[~local] - lo, minlength=hi - lo) * 3
    d_nnz = np.repeat(d_nz, 3).astype(PETSc.IntType)
    o_nnz = np.repeat(o_nz, 3).astype(PETSc.IntType)
    del a, b, keep, pairs, pa, pb, local, tc

    mats = []
    for _ in range(2):
        A = PETSc.Mat().createAIJ(((n_loc, n), (n_loc, n)), nnz=(d_nnz, o_nnz), comm=comm)
        A.setOption(PETSc.Mat.Option.NEW_NONZERO_ALLOCATION_ERR, True)
        mats.append(A)
    K, M = mats
    my_cells = np.flatnonzero(mine)
    if my_cells.size:
        used, inv = np.unique(cells[my_cells], return_inverse=True)
        sub_cells = inv.reshape(my_cells.size, -1)
        mats_list, idx = list(materials.values()), np.asarray(index, dtype=np.int64)
        sub_idx = idx[my_cells]
        present = np.unique(sub_idx)
        if len(mats_list) == 1:
            sub = Body(body.points[used], sub_cells)
            material = mats_list[0]
        else:
            names = list(materials)
            regions = {names[k]: np.flatnonzero(sub_idx == k) for k in present}
            sub = Body(body.points[used], sub_cells, regions=regions)
            material = {names[k]: mats_list[k] for k in present}
        say(f"rank {rank}: assembling {my_cells.size} of {cells.shape[0]} cells")
        sub_model = FEModel.from_body(sub, material, assembler=assembler)
        gdof = (3 * used[:, None] + np.arange(3)).ravel().astype(PETSc.IntType)
        for A, S in ((K, sub_model.K), (M, sub_model.M)):
            S = S.tocsr()
            cols = gdof[S.indices]
            for r in range(S.shape[0]):
                s, e = S.indptr[r], S.indptr[r + 1]
                A.setValues(gdof[r], cols[s:e], S.data[s:e], addv=PETSc.InsertMode.ADD_VALUES)
        del sub_model
    for A in (K, M):
        A.assemble()
        A.setOption(PETSc.Mat.Option.SYMMETRIC, True)
    return K, M, n_loc


def _center(dist, M, points_loc):
    """The centre of mass from M (as `FEModel.center_of_mass`), from this rank's rows."""
    e = np.zeros(dist.n_loc)
    e[0::3] = 1.0
    Me = dist.mult(M, e[:, None])[:, 0]
    m = dist.mpi.allreduce(float(e @ Me))
    return np.array([dist.mpi.allreduce(float(Me[0::3] @ points_loc[:, k]))
                     for k in range(3)]) / m


class _Insert:
    """The rigid insert ``u = T q`` on distributed rows (q layout of `RigidInsert`).

    q's non-insert DOFs keep the order of the DOFs, so rank r owns the q rows of its own
    non-insert DOFs; the last rank also owns the insert's free motions (the last q rows).
    """

    def __init__(self, PETSc, comm, body, constraint, nodes):
        rank, size = comm.getRank(), comm.getSize()
        lo, hi = int(nodes[rank]), int(nodes[rank + 1])
        self.T = constraint.transformation(body)            # (n_dofs, n_q), sparse, all ranks
        self.n_q = self.T.shape[1]
        slave = np.zeros(body.n_points, dtype=bool)
        slave[constraint.nodes(body)] = True
        self.n_el = 3 * int((~slave).sum())
        q_lo = 3 * int((~slave[:lo]).sum())
        q_hi = 3 * int((~slave[:hi]).sum()) + (self.n_q - self.n_el if rank == size - 1 else 0)
        self.q_lo, self.nq_loc, self.last = q_lo, q_hi - q_lo, rank == size - 1
        self.free_rows = np.repeat(~slave[lo:hi], 3)          # my DOFs that are q rows
        T_loc = self.T[3 * lo:3 * hi].tocsr()
        self.Ti_loc = T_loc[:, self.n_el:]
        Ti = self.T[:, self.n_el:]
        self.TiTi = (Ti.T @ Ti).toarray()
        cols = T_loc.indices
        diag = (cols >= q_lo) & (cols < q_hi)
        row = np.repeat(np.arange(T_loc.shape[0]), np.diff(T_loc.indptr))
        d_nnz = np.bincount(row[diag], minlength=T_loc.shape[0]).astype(PETSc.IntType)
        o_nnz = np.bincount(row[~diag], minlength=T_loc.shape[0]).astype(PETSc.IntType)
        n_loc = 3 * (hi - lo)
        Tp = PETSc.Mat().createAIJ(((n_loc, 3 * body.n_points), (self.nq_loc, self.n_q)),
                                   nnz=(d_nnz, o_nnz), comm=comm)
        Tp.setOption(PETSc.Mat.Option.NEW_NONZERO_ALLOCATION_ERR, True)
        idx = cols.astype(PETSc.IntType)
        for r in range(T_loc.shape[0]):
            a, b = T_loc.indptr[r], T_loc.indptr[r + 1]
            Tp.setValues(3 * lo + r, idx[a:b], T_loc.data[a:b])
        Tp.assemble()
        self.Tp = Tp

    def restrict(self, dist, U):
        """q of this rank's rows of nodal fields U (n_loc, k) the insert can follow
        (`RigidInsert.restrict`: least squares, exact for such fields)."""
        rhs = dist.gram(self.Ti_loc.toarray() if self.Ti_loc.shape[0] else
                        np.zeros((0, self.Ti_loc.shape[1])), U)
        q_rb = np.linalg.solve(self.TiTi, rhs)
        parts = [U[self.free_rows]] + ([q_rb] if self.last else [])
        return np.vstack(parts)

    def expand(self, Vq):
        """``T @ Vq`` on this rank's DOF rows, for q rows Vq (nq_loc, k)."""
        xq, yu = self.Tp.createVecs()
        out = np.empty((yu.getLocalSize(), Vq.shape[1]))
        for j in range(Vq.shape[1]):
            xq.getArray()[:] = Vq[:, j]
            self.Tp.mult(xq, yu)
            out[:, j] = yu.getArray()
        return out


def _rigid_fields(points, c):
    """(3 n, 6) unit translations and infinitesimal rotations about c, for this rank's nodes.

    The columns of `FEModel.rigid_modes` (x, y, z, rx, ry, rz), built from the owned points
    only: the global field is never formed.
    """
    n = points.shape[0]
    d = points - c
    R = np.zeros((n, 3, 6))
    for k in range(3):
        R[:, k, k] = 1.0
    R[:, 1, 3], R[:, 2, 3] = -d[:, 2], d[:, 1]
    R[:, 0, 4], R[:, 2, 4] = d[:, 2], -d[:, 0]
    R[:, 0, 5], R[:, 1, 5] = -d[:, 1], d[:, 0]
    return R.reshape(3 * n, 6)


def _peak_rss_mb() -> float:
    """Peak resident memory of this process, MB (Linux: ru_maxrss in kB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def compute_basis(body, materials, material_index=None, *, assembler="numba", constraint=None,
                  n_modes=None, f_max=None, tol_eig=0.0, shift_hz=None, progress=None):
    """Rigid and elastic modes of a body with SLEPc under MPI (collective).

    The H0 of the serial path (`rigid_basis`: the rigid motions the constraint
    leaves free, about the centre of mass, M-orthonormal) is built from
    geometry on each rank's rows and passed to SLEPc as the deflation space.

    Every rank of ``PETSc.COMM_WORLD`` calls it with the same arguments
    (``mpiexec -n N``; one process is a communicator of one rank).

    Parameters
    ----------
    body : Body
        The mesh (every rank holds it; the matrices are distributed).
    materials : Material or mapping of str to Material
        One material, or the model's ``materials`` (name -> Material, in the
        order of `material_index`).
    material_index : ndarray of int, shape (n_cells,), optional
        Index of each cell's material in ``list(materials.values())``
        (`FEModel.material_index`); required with a mapping.
    assembler : {"numba", "skfem"}, optional
        The assembler of each rank's cells (`FEModel.from_body`).
    constraint : RigidInsert, optional
        A rigid insert with its reference point resolved (`FEModel.constraint`):
        the reduced pencil ``(T^T K T, T^T M T)`` is formed by PETSc (PtAP) on
        the distributed matrices, ``u = T q`` expanded in parallel.
    n_modes : int, optional
        Number of elastic modes ...
    f_max : float, optional
        ... or every elastic mode up to `f_max` Hz.
    tol_eig : float, optional
        SLEPc's relative residual tolerance (0: `tolerances.SLEPC_RTOL`).
    shift_hz : float, optional
        The shift is ``sigma = -(2 pi shift_hz)^2``; by default the serial
        path's: `tolerances.SHIFT_FRACTION` of a Rayleigh-quotient bound of
        the lowest elastic eigenvalue (computed here in parallel).
    progress : callable, optional
        Called on rank 0 with a short message at each stage.

    Returns
    -------
    ModalBasis or None
        On rank 0 the basis (``phi`` and ``phi0`` over all DOFs, as the
        serial path returns it; ``info["ranks"]`` has each rank's DOFs, cells,
        timings and peak memory, ``info["effective_mass"]`` the effective-mass
        fractions of every mode, shape (n_modes, 6), so that
        `ModalBasis.table` needs no model); None on the other ranks.

    Raises
    ------
    SlepcUnavailableError
        petsc4py or slepc4py is missing.
    InputError
        `n_modes`, `f_max` or `shift_hz` is not valid, or there are fewer
        nodes than ranks.
    ModalError
        SLEPc did not converge, or the body has zero-energy motions besides H0.
    """
    from ..fem.model import Material, WHOLE_BODY
    from .basis import ModalBasis, ModalError, modes_up_to

    if (n_modes is None) == (f_max is None):
        raise InputError("give exactly one of n_modes and f_max")
    if isinstance(materials, Material):
        materials = MappingProxyType({WHOLE_BODY: materials})
        material_index = np.zeros(body.n_cells, dtype=np.int64)
    elif material_index is None:
        raise InputError("material_index is needed with a mapping of materials "
                         "(FEModel.material_index)")
    n_dofs = 3 * body.n_points
    n_rigid = 6 if constraint is None else len(constraint.free)
    n_q = n_dofs if constraint is None else n_dofs - 3 * constraint.nodes(body).size + n_rigid
    max_modes = n_q - n_rigid - 1
    if n_modes is not None:
        if int(n_modes) != n_modes or n_modes < 1:
            raise InputError(f"n_modes must be a positive integer, got {n_modes!r}")
        if n_modes > max_modes:
            raise InputError(f"n_modes={n_modes} is more than this model allows: it has "
                             f"{n_q} free DOFs, {n_rigid} rigid, so at most {max_modes} elastic "
                             "modes can be computed with SLEPc")
    elif not np.isfinite(f_max) or f_max <= 0:
        raise InputError(f"f_max must be a positive frequency in Hz, got {f_max!r}")
    if shift_hz is not None and not shift_hz > 0:
        raise InputError(f"shift_hz must be positive, got {shift_hz!r}")
    PETSc, SLEPc = import_slepc()
    comm = PETSc.COMM_WORLD
    rank, size = comm.getRank(), comm.getSize()
    say = (progress or (lambda msg: None)) if rank == 0 else (lambda msg: None)
    nodes = node_ranges(body.n_points, size)
    timings = {}

    t0 = time.perf_counter()
    K, M, n_loc = _assemble(PETSc, comm, body, materials, material_index, assembler, nodes, say)
    timings["assemble"] = time.perf_counter() - t0
    dist = _Dist(PETSc, comm, n_loc, n_dofs)
    lo, hi = int(nodes[rank]), int(nodes[rank + 1])
    points_loc = np.asarray(body.points[lo:hi])

    t0 = time.perf_counter()
    c = _center(dist, M, points_loc)
    R6 = _rigid_fields(points_loc, c)        # unit rigid motions (effective masses)
    Mf = M                                   # the full mass (H0, effective masses)
    if constraint is None:
        ins, dq = None, dist                 # q = u
        phi0 = q0 = dist.m_orthonormalize(R6, M)
        labels = tuple(MOTIONS)
    else:                                    # the reduced pencil, by PETSc on the ranks
        say(f"reducing to the rigid insert (free {' '.join(constraint.free)})")
        ins = _Insert(PETSc, comm, body, constraint, nodes)
        phi0 = dist.m_orthonormalize(R6 @ constraint.rigid_coefficients(c), M)
        Kfull = K
        K, M = K.PtAP(ins.Tp), M.PtAP(ins.Tp)
        Kfull.destroy()
        dq = _Dist(PETSc, comm, ins.nq_loc, ins.n_q)
        q0 = ins.restrict(dist, phi0)
        labels = tuple(constraint.free)
    timings["reduce"] = time.perf_counter() - t0
    Mq0 = dq.mult(M, q0)
    # the null-space check and the eigenvalue scale of the serial path
    Kq0 = dq.mult(K, q0)
    ai, aj, av = K.getValuesCSR()
    row_abs = np.add.reduceat(np.abs(av), ai[:-1]) if av.size else np.zeros(0)
    scale = dq.amax(row_abs) * dq.amax(q0)
    if dq.amax(Kq0) > tol.NULL_SPACE_RTOL * scale:
        raise ModalError("the geometric rigid motions are not in the null space of K "
                         f"(|K r| / (|K| |r|) = {dq.amax(Kq0) / scale:.2e}); "
                         "the stiffness matrix is inconsistent")
    del ai, aj, av, row_abs, Kq0
    dK, dM = K.getDiagonal().getArray(), M.getDiagonal().getArray()
    lam_scale = dq.amax(dK / dM)
    if shift_hz is None:
        x = np.asarray(body.points)
        mean, ext = x.mean(axis=0), np.ptp(x, axis=0).max()
        xl = (points_loc - mean) / ext
        u = np.column_stack([xl[:, 1] ** 2 + xl[:, 2] ** 2, xl[:, 2] ** 2 + xl[:, 0] ** 2,
                             xl[:, 0] ** 2 + xl[:, 1] ** 2]).ravel()
        if ins is not None:                  # as the serial path: (T^T T)^-1 T^T u
            u = ins.restrict(dist, u[:, None])[:, 0]
        u = u - q0 @ dq.gram(Mq0, u[:, None])[:, 0]
        Ku, Mu = dq.mult(K, u[:, None])[:, 0], dq.mult(M, u[:, None])[:, 0]
        rq = dq.mpi.allreduce(float(u @ Ku)) / dq.mpi.allreduce(float(u @ Mu))
        sigma = -tol.SHIFT_FRACTION * min(rq, lam_scale)
    else:
        sigma = -(2 * np.pi * shift_hz) ** 2
    timings["rigid"] = time.perf_counter() - t0

    rtol = float(tol_eig) if tol_eig > 0 else tol.SLEPC_RTOL
    eps = SLEPc.EPS().create(comm)
    eps.setOperators(K, M)
    eps.setProblemType(SLEPc.EPS.ProblemType.GHEP)
    eps.setType(SLEPc.EPS.Type.KRYLOVSCHUR)
    eps.setWhichEigenpairs(SLEPc.EPS.Which.TARGET_MAGNITUDE)
    eps.setTarget(sigma)
    st = eps.getST()
    st.setType(SLEPc.ST.Type.SINVERT)
    st.setShift(sigma)
    ksp = st.getKSP()
    ksp.setType(PETSc.KSP.Type.PREONLY)
    pc = ksp.getPC()
    pc.setType(PETSc.PC.Type.CHOLESKY)
    pc.setFactorSolverType("mumps")
    eps.setTolerances(rtol, tol.SLEPC_MAX_IT)
    deflation = [dq.vec(q0[:, j]) for j in range(q0.shape[1])]
    eps.setDeflationSpace(deflation)
    eps.setFromOptions()

    def solve(k):
        eps.setDimensions(nev=k, ncv=min(max(2 * k + 1, k + 40), n_q - n_rigid))
        say(f"SLEPc Krylov-Schur, shift-invert at sigma = {sigma:.6g} (rad/s)^2, MUMPS: "
            f"{k} modes, {size} rank(s), {n_dofs} DOFs")
        eps.solve()
        nconv = eps.getConverged()
        if nconv < k:
            raise ModalError(f"SLEPc converged {nconv} of {k} eigenpairs in "
                             f"{eps.getIterationNumber()} restarts (tolerance {rtol:g})")
        vals = np.array([eps.getEigenvalue(i).real for i in range(nconv)])
        order = np.argsort(vals)[:k]
        V = np.empty((dq.n_loc, k))
        vr = K.createVecRight()
        for j, i in enumerate(order):
            eps.getEigenvector(int(i), vr)
            V[:, j] = vr.getArray()
        return vals[order], V

    t0 = time.perf_counter()
    vals, V = modes_up_to(solve, n_modes, f_max, max_modes)
    timings["slepc"] = time.perf_counter() - t0
    eps_info = {"iterations": int(eps.getIterationNumber()), "n_converged": int(eps.getConverged()),
                "tol": rtol, "ncv": int(eps.getDimensions()[1])}
    eps.destroy()

    # the serial path's clean-up (ModalBasis._finish), on distributed rows
    n_zero = int(np.sum(vals < tol.ZERO_EIG_RTOL * lam_scale))
    if n_zero:
        raise ModalError(
            f"{n_zero} elastic eigenvalue(s) are near zero besides the {n_rigid}-dimensional "
            f"null space built from geometry (lowest {vals[0]:.3e} (rad/s)^2): the body has "
            f"{n_rigid + n_zero} zero-energy motions. Likely causes: a mesh in several pieces "
            "(each adds 6)")
    t0 = time.perf_counter()
    V = dq.m_orthonormalize(V, M, against=q0, MA=Mq0)
    Kr = dq.gram(V, dq.mult(K, V))
    w2, Q = np.linalg.eigh(0.5 * (Kr + Kr.T))
    V = V @ Q
    omega = np.sqrt(np.maximum(w2, 0.0))
    # effective masses (`modalsuper.modal.basis.effective_mass`), here where M is distributed
    phi = V if ins is None else ins.expand(V)
    MR = dist.mult(Mf, R6)
    eff = dist.gram(phi, MR) ** 2 / np.diag(dist.gram(R6, MR))
    timings["orthogonalize"] = time.perf_counter() - t0
    for A in (K, M) if ins is None else (K, M, Mf, ins.Tp):
        A.destroy()

    t0 = time.perf_counter()
    mpi = dist.mpi
    parts = mpi.gather(phi, root=0)
    parts0 = mpi.gather(phi0, root=0)
    timings["gather"] = time.perf_counter() - t0
    me = {"rank": rank, "n_dofs": n_loc, "n_cells": int(np.sum(
        (np.searchsorted(nodes, body.cells[:, 0], side="right") - 1) == rank)),
        "timings_s": timings, "peak_rss_mb": _peak_rss_mb()}
    ranks = mpi.gather(me, root=0)
    if rank != 0:
        return None
    phi, phi0 = np.vstack(parts), np.vstack(parts0)

    info = {"solver": f"SLEPc Krylov-Schur shift-invert + MUMPS Cholesky ({size} MPI rank"
                      f"{'s' if size > 1 else ''})",
            "sigma": float(sigma), "tol_eig": float(tol_eig), "slepc": eps_info,
            "n_ranks": size, "ranks": ranks, "effective_mass": eff.tolist(),
            "timings_s": {k: max(r["timings_s"][k] for r in ranks) for k in timings},
            "n_dofs": int(n_dofs), "n_q": int(n_q)}
    log.info("modal basis: %d elastic modes up to %.4g Hz, %s", omega.size,
             omega[-1] / (2 * np.pi), info["solver"])
    return ModalBasis(omega=omega, phi=phi, phi0=phi0, rigid_labels=labels,
                      mode_numbers=np.arange(1, omega.size + 1), info=info)

