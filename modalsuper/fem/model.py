"""Materials and the finite-element model: stiffness K, mass M, constraints.

DOF layout (fixed for the whole package)
----------------------------------------
``dof = 3 * node + component``: the x, y, z displacements of a node are
consecutive (interleaved), nodes in `Body` point order. ``n_dofs =
3 * body.n_points``. Displacements in metres, K in N/m, M in kg.

Elements and quadrature
-----------------------
Isoparametric P1 (4-node) or P2 (10-node) tetrahedra: a P2 cell whose edge
nodes are off the edge midpoints (a curved cell, relative tolerance
`STRAIGHT_EDGE_RTOL`) uses its actual edge-node coordinates in the
geometric map. The rules are in `modalsuper.fem._assembly` (`RULE_DEGREES`):

- M is exact: reference mass matrix (degree 2 for P1, 4 for P2) scaled by
  ``rho detJ`` on straight cells; a degree-7 rule on curved cells
  (``detJ`` cubic times ``N_a N_b`` quartic);
- K is exact on straight cells (centroid for P1, degree 2 for P2); on curved
  cells the integrand is rational and the degree-7 rule is used.

Two assemblers produce the same matrices (to rounding): ``"numba"`` (the
default, kernels in `modalsuper.fem._assembly`) and ``"skfem"`` (scikit-fem, the
independent reference).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from functools import cached_property
from numbers import Real
from types import MappingProxyType
from typing import Mapping, Optional

import numpy as np
import scipy.sparse as sp

from . import _assembly as asm
from .constraints import MOTIONS, RigidInsert
from ..geometry.body import TET10_EDGES, Body
from ..geometry.shape_functions import dshape

__all__ = ["Material", "FEModel", "LockingWarning", "curved_cells", "STRAIGHT_EDGE_RTOL", "ASSEMBLERS"]

from ..tolerances import STRAIGHT_EDGE_RTOL  # noqa: E402 (defined in tolerances.py)

from ..tolerances import LOCKING_NU  # noqa: E402 (defined in tolerances.py)
from ..errors import InputError, InputKeyError, InputTypeError, ModalsuperWarning

#: Names accepted by ``FEModel.from_body(..., assembler=...)``.
ASSEMBLERS = ("numba", "skfem")

#: Key under which a single Material is stored in ``FEModel.materials``.
WHOLE_BODY = "*"


class LockingWarning(ModalsuperWarning):
    """A nearly incompressible material, for which P1 elements lock."""


# -- Material -------------------------------------------------------------------
@dataclass(frozen=True)
class Material:
    """A homogeneous isotropic linear-elastic material.

    Parameters
    ----------
    E : float
        Young's modulus, Pa (> 0).
    nu : float
        Poisson's ratio (-1 < nu < 0.5). Above 0.45, `FEModel.from_body`
        issues a `LockingWarning` worded for the element order it assembles:
        linear (P1) tetrahedra lock volumetrically and come out far too
        stiff (use P2); P2 locks much less but still stiffens as nu -> 0.5.
    rho : float
        Density, kg/m³ (> 0).

    Examples
    --------
    >>> from modalsuper.fem.model import Material
    >>> steel = Material(E=210e9, nu=0.3, rho=7850.0)
    >>> round(steel.c_bar, 1), round(steel.mu / 1e9, 3)
    (5172.2, 80.769)
    """

    E: float
    nu: float
    rho: float

    def __post_init__(self):
        for name, lo, hi, rng, unit in (
            ("E", 0.0, math.inf, "E > 0", " Pa"),
            ("nu", -1.0, 0.5, "-1 < nu < 0.5", ""),
            ("rho", 0.0, math.inf, "rho > 0", " kg/m^3"),
        ):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, Real):
                raise InputTypeError(f"Material {name} must be a real number, got {value!r}")
            value = float(value)
            if not (math.isfinite(value) and lo < value < hi):
                raise InputError(
                    f"Material {name}={value!r}{unit} is invalid: need finite {rng}"
                )
            object.__setattr__(self, name, value)

    @property
    def lam(self) -> float:
        """First Lamé parameter, Pa."""
        return self.E * self.nu / ((1.0 + self.nu) * (1.0 - 2.0 * self.nu))

    @property
    def mu(self) -> float:
        """Shear modulus (second Lamé parameter), Pa."""
        return self.E / (2.0 * (1.0 + self.nu))

    @property
    def c_p(self) -> float:
        """Pressure (longitudinal) wave speed ``sqrt((lam + 2 mu) / rho)``, m/s."""
        return math.sqrt((self.lam + 2.0 * self.mu) / self.rho)

    @property
    def c_s(self) -> float:
        """Shear wave speed ``sqrt(mu / rho)``, m/s."""
        return math.sqrt(self.mu / self.rho)

    @property
    def c_bar(self) -> float:
        """Bar wave speed ``sqrt(E / rho)``, m/s."""
        return math.sqrt(self.E / self.rho)


# -- helpers ----------------------------------------------------------------------
def curved_cells(body: Body) -> np.ndarray:
    """Mask of the P2 cells with an edge node off its edge midpoint.

    Returns
    -------
    ndarray of bool, shape (n_cells,)
        All False for P1 bodies. Tolerance: `STRAIGHT_EDGE_RTOL`.
    """
    if body.order == 1:
        return np.zeros(body.n_cells, dtype=bool)
    X = body.points[body.cells]
    a, b = X[:, TET10_EDGES[:, 0]], X[:, TET10_EDGES[:, 1]]
    dev = np.linalg.norm(X[:, 4:] - 0.5 * (a + b), axis=2).max(axis=1)
    h = np.linalg.norm(b - a, axis=2).max(axis=1)
    return dev > STRAIGHT_EDGE_RTOL * h


def _cell_materials(body, material):
    """(materials mapping, index per cell) from a Material or a region map."""
    if isinstance(material, Material):
        return MappingProxyType({WHOLE_BODY: material}), np.zeros(body.n_cells, np.int64)
    if not isinstance(material, Mapping) or not material:
        raise InputTypeError(
            "material must be a Material or a non-empty mapping region name -> Material, "
            f"got {type(material).__name__}"
        )
    count = np.zeros(body.n_cells, dtype=np.int64)
    index = np.full(body.n_cells, -1, dtype=np.int64)
    for k, (name, mat) in enumerate(material.items()):
        if not isinstance(mat, Material):
            raise InputTypeError(f"material[{name!r}] must be a Material, got {type(mat).__name__}")
        if name not in body.regions:
            raise InputKeyError(f"material names region {name!r}; the body has {sorted(body.regions)}")
        cells = body.regions[name]
        count[cells] += 1
        index[cells] = k
    n0, n2 = int((count == 0).sum()), int((count > 1).sum())
    if n0 or n2:
        raise InputError(
            f"the material map must cover every cell exactly once: {n0} cell(s) uncovered, "
            f"{n2} covered more than once (regions {list(material)})"
        )
    return MappingProxyType(dict(material)), index


def _warn_locking(materials, order):
    """A `LockingWarning` for each material with nu > LOCKING_NU, worded for the element order."""
    for name, mat in materials.items():
        if mat.nu <= LOCKING_NU:
            continue
        where = "" if name == WHOLE_BODY else f" (region {name!r})"
        if order == 1:
            advice = ("linear (P1) tetrahedra suffer volumetric locking (far too stiff): "
                      "use order 2")
        else:
            advice = ("quadratic (P2) tetrahedra lock far less than P1 but still stiffen as "
                      "nu -> 0.5: check the frequencies under mesh refinement; nu close to 0.5 "
                      "needs a mixed (u-p) formulation, which modalsuper does not provide")
        warnings.warn(f"Material nu={mat.nu}{where} > {LOCKING_NU}: nearly incompressible; "
                      + advice, LockingWarning, stacklevel=3)


def _check_geometry(body, curved):
    """Raise unless all nodes are used and every Jacobian is positive."""
    used = np.zeros(body.n_points, dtype=bool)
    used[body.cells.ravel()] = True
    if not used.all():
        raise InputError(
            f"{int((~used).sum())} orphan node(s) belong to no cell (first: node "
            f"{int(np.flatnonzero(~used)[0])}); they would have no stiffness or mass"
        )
    bad = body.signed_volumes() <= 0
    if np.any(curved):
        xi, _ = asm.tet_rule(asm.RULE_DEGREES[2]["curved"])
        dN = np.stack([dshape(2, x) for x in xi])
        bad[curved] |= asm.jacobian_dets(body.points[body.cells[curved]], dN).min(axis=1) <= 0
    if bad.any():
        raise InputError(
            f"{int(bad.sum())} cell(s) are inverted or degenerate (Jacobian <= 0; first: "
            f"cell {int(np.flatnonzero(bad)[0])}); orient_cells() fixes straight ones"
        )


def _prepare(body, material, assembler):
    """Checked inputs of an assembly: (materials, index, lam, mu, rho, curved), per cell."""
    if not isinstance(body, Body):
        raise InputTypeError(f"body must be a Body, got {type(body).__name__}")
    if assembler not in ASSEMBLERS:
        raise InputError(f"assembler must be one of {ASSEMBLERS}, got {assembler!r}")
    materials, index = _cell_materials(body, material)
    mats = list(materials.values())
    lam = np.array([m.lam for m in mats])[index]
    mu = np.array([m.mu for m in mats])[index]
    rho = np.array([m.rho for m in mats])[index]
    curved = curved_cells(body)
    _check_geometry(body, curved)
    _warn_locking(materials, body.order)
    return materials, index, lam, mu, rho, curved


def _assemble(body, prep, assembler):
    """K and M (CSR) of checked inputs (`_prepare`)."""
    _, _, lam, mu, rho, curved = prep
    if assembler == "numba":
        return _assemble_numba(body, lam, mu, rho, curved)
    return asm.assemble_skfem(body, lam, mu, rho, curved)


def _freeze(A):
    A = sp.csr_matrix(A)
    A.sort_indices()
    for arr in (A.data, A.indices, A.indptr):
        arr.setflags(write=False)
    return A


def _unpickle_model(body, K, M, materials, material_index, constraint, T, curved, assembler,
                    cache_hit=None):
    """The `FEModel` of `FEModel.__reduce__`: its maps and arrays read-only as built."""
    for a in (material_index, curved):
        if a is not None:
            a.setflags(write=False)
    model = FEModel(body=body, K=_freeze(K), M=_freeze(M),
                    materials=MappingProxyType(materials), material_index=material_index,
                    constraint=constraint, T=None if T is None else _freeze(T), curved=curved,
                    assembler=assembler)
    if cache_hit is not None:
        model._cache["model_cache_hit"] = cache_hit
    return model


def _assemble_numba(body, lam, mu, rho, curved):
    tab = asm.reference_tables(body.order)
    cells = np.ascontiguousarray(body.cells, dtype=np.int64)
    node_ptr, node_idx = asm.node_graph(cells, body.n_points)
    Kp, Ki, Mp, Mi = asm.dof_patterns(node_ptr, node_idx)
    K_data, M_data = np.zeros(Ki.size), np.zeros(Mi.size)
    asm.assemble_csr_data(
        np.ascontiguousarray(body.points), cells, curved, lam, mu, rho,
        tab["wK"], tab["dNK"], tab["Mref"], tab["wC"], tab["NC"], tab["dNC"],
        node_ptr, node_idx, K_data, M_data, np.empty(body.n_cells),
    )
    n = 3 * body.n_points
    idx = np.int32 if Ki.size < 2**31 - 1 else np.int64
    K = sp.csr_matrix((K_data, Ki.astype(idx), Kp.astype(idx)), shape=(n, n))
    M = sp.csr_matrix((M_data, Mi.astype(idx), Mp.astype(idx)), shape=(n, n))
    K.has_sorted_indices = M.has_sorted_indices = True
    return K, M


@dataclass(frozen=True, eq=False)
class FEModel:
    """Stiffness and mass of a tetrahedral elastic body, with optional rigid insert.

    Build with `FEModel.from_body`. All attributes are read-only (the sparse
    matrices' arrays too).

    Attributes
    ----------
    body : Body
    K, M : scipy.sparse.csr_matrix, shape (n_dofs, n_dofs)
        Symmetric stiffness (N/m) and consistent mass (kg), DOF
        ``3 * node + component`` (module docstring).
    materials : mapping of str to Material
        Region name -> Material; a single Material is stored under ``"*"``.
    material_index : ndarray of int, shape (n_cells,)
        Index of each cell's material in ``list(materials.values())``.
    constraint : RigidInsert or None
        The rigid insert, with its reference point resolved.
    T : scipy.sparse.csr_matrix, shape (n_dofs, n_q), or None
        ``u = T q``; None for a free body (then q = u).
    curved : ndarray of bool, shape (n_cells,)
        Cells integrated with the curved-cell rule.
    assembler : str
        ``"numba"`` or ``"skfem"``.
    """

    body: Body
    K: sp.csr_matrix
    M: sp.csr_matrix
    materials: Mapping[str, Material]
    material_index: np.ndarray
    constraint: Optional[RigidInsert] = None
    T: Optional[sp.csr_matrix] = None
    curved: Optional[np.ndarray] = None
    assembler: str = "numba"
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    @classmethod
    def from_body(cls, body: Body, material, *, constraint=None, assembler: str = "numba"):
        """Assemble K and M of `body` and apply the constraints.

        Parameters
        ----------
        body : Body
            P1 or P2, positively oriented, no orphan nodes.
        material : Material or mapping of str to Material
            One material, or region name -> Material covering every cell
            exactly once.
        constraint : RigidInsert or None, optional
            A rigid insert (master-slave ``u = T q``); None for a free body.
        assembler : {"numba", "skfem"}, optional

        Returns
        -------
        FEModel

        Examples
        --------
        >>> from modalsuper.fem.model import FEModel, Material
        >>> from modalsuper.geometry.structured import box_mesh
        >>> model = FEModel.from_body(box_mesh(1.0, 0.5, 0.5, n=2, order=2),
        ...                           Material(E=1e6, nu=0.3, rho=1000.0))
        >>> model.n_dofs, round(model.total_mass, 9)
        (375, 250.0)
        """
        prep = _prepare(body, material, assembler)
        K, M = _assemble(body, prep, assembler)
        return cls._finish(body, prep, K, M, constraint, assembler)

    @classmethod
    def _finish(cls, body, prep, K, M, constraint, assembler, moments=None):
        """The model of assembled K and M: the constraint resolved, everything frozen.

        `moments` is ``cell_mass_moments`` of the body when already known (a cache).
        """
        materials, index, _, _, rho, curved = prep
        insert, T = constraint, None
        if isinstance(insert, (list, tuple)):
            if len(insert) > 1:
                raise NotImplementedError("one RigidInsert per model is supported")
            insert = insert[0] if insert else None
        constraint = None
        if insert is not None:
            if not isinstance(insert, RigidInsert):
                raise InputTypeError(
                    f"constraint must be a RigidInsert or None, got {type(insert).__name__}"
                )
            mass, moment = (asm.cell_mass_moments(body.points, body.cells, rho, curved)
                            if moments is None else moments)
            constraint = insert.resolved(body, mass, moment)
            T = _freeze(constraint.transformation(body))
        curved.setflags(write=False)
        index.setflags(write=False)
        return cls(body=body, K=_freeze(K), M=_freeze(M), materials=materials,
                   material_index=index, constraint=constraint, T=T, curved=curved,
                   assembler=assembler)

    def __reduce__(self):
        """Pickled without its cache of derived matrices (whether K and M came from the
        model cache is kept: `modalsuper.fem.cache.model_cache_hit`); the copy is frozen again.

        So a model can be sent to another process (the demo computes its two
        variants side by side); the read-only materials map and the read-only
        arrays, which pickle would store as a plain dict and writeable arrays,
        are restored by `_unpickle_model`.
        """
        return (_unpickle_model, (self.body, self.K, self.M, dict(self.materials),
                                  self.material_index, self.constraint, self.T, self.curved,
                                  self.assembler,
                                  self._cache.get("model_cache_hit")))

    # -- sizes and rigid-body data ------------------------------------------------
    @property
    def n_dofs(self) -> int:
        """Number of nodal DOFs, ``3 * body.n_points``."""
        return 3 * self.body.n_points

    @property
    def n_q(self) -> int:
        """Number of reduced coordinates q (``n_dofs`` for a free body)."""
        return self.n_dofs if self.T is None else self.T.shape[1]

    @cached_property
    def _mass_moments(self):
        e = np.zeros(self.n_dofs)
        e[0::3] = 1.0
        Me = self.M @ e  # x-component "row sums", block diagonal mass
        m = float(e @ Me)
        c = np.array([Me[0::3] @ self.body.points[:, k] for k in range(3)]) / m
        return m, c

    @property
    def total_mass(self) -> float:
        """Total mass ``sum over one component of M``, kg."""
        return self._mass_moments[0]

    @property
    def center_of_mass(self) -> np.ndarray:
        """Centre of mass from M, shape (3,), m."""
        return self._mass_moments[1].copy()

    def rigid_modes(self) -> np.ndarray:
        """The six rigid motions of the free body, nodal values.

        Returns
        -------
        ndarray, shape (n_dofs, 6)
            Columns x, y, z (unit translations, m) and rx, ry, rz (unit
            infinitesimal rotations ``e_k x (x - c)`` about the centre of mass
            c, m per rad). Not normalised. Independent of constraints.
        """
        return _rigid_fields(self.body.points, self.center_of_mass)

    def rigid_modes_free(self):
        """The rigid motions of the whole body that the constraint leaves free.

        Returns
        -------
        R : ndarray, shape (n_dofs, n_rigid)
            Nodal values. Free body: `rigid_modes` (n_rigid = 6). With a rigid
            insert: one column per free motion of the insert, the whole-body
            rigid motion whose insert motion is that unit motion about the
            insert's reference point (translations are plain translations;
            a rotation ``rk`` turns about the axis through the reference).
        labels : tuple of str
            The motion of each column (``"x"`` ... ``"rz"``).
        """
        if self.constraint is None:
            return self.rigid_modes(), MOTIONS
        c = self.center_of_mass
        C = self.constraint.rigid_coefficients(c)
        return _rigid_fields(self.body.points, c) @ C, self.constraint.free

    def rigid_modes_reduced(self) -> np.ndarray:
        """`rigid_modes_free` in the reduced coordinates q (``T q = R``).

        Returns
        -------
        ndarray, shape (n_q, n_rigid)
            The null space H0 of the reduced stiffness ``T^T K T``, not
            normalised; for the paper's x-only block one column, the x
            translation of the whole body.
        """
        R, _ = self.rigid_modes_free()
        if self.constraint is None:
            return R
        return self.constraint.restrict(self.body, R, self.T)

    # -- reduced system ------------------------------------------------------------
    def reduced(self):
        """The reduced stiffness and mass ``(T^T K T, T^T M T)``.

        Returns
        -------
        K_r, M_r : scipy.sparse.csr_matrix, shape (n_q, n_q)
            Symmetric; ``(K, M)`` themselves for a free body.
        """
        if self.T is None:
            return self.K, self.M
        if "reduced" not in self._cache:
            T, Tt = self.T, self.T.T.tocsr()
            out = []
            for A in (self.K, self.M):
                Ar = Tt @ (A @ T)
                out.append(_freeze(0.5 * (Ar + Ar.T)))
            self._cache["reduced"] = tuple(out)
        return self._cache["reduced"]

    def expand(self, q) -> np.ndarray:
        """Nodal displacements ``u = T q``.

        Parameters
        ----------
        q : array_like, shape (n_q,) or (n_q, k)
            Reduced coordinates (m for DOFs and translations, rad for rotations).

        Returns
        -------
        ndarray, shape (n_dofs,) or (n_dofs, k)
            Displacements, m.
        """
        q = np.asarray(q, dtype=np.float64)
        if q.ndim not in (1, 2) or q.shape[0] != self.n_q:
            raise InputError(f"q must have shape ({self.n_q},) or ({self.n_q}, k), got {q.shape}")
        return q.copy() if self.T is None else np.asarray(self.T @ q)

    def __repr__(self) -> str:
        c = "free" if self.constraint is None else repr(self.constraint)
        return (f"FEModel(P{self.body.order}, n_dofs={self.n_dofs}, n_q={self.n_q}, "
                f"materials={list(self.materials)}, {c}, assembler={self.assembler!r})")


def _rigid_fields(points, c):
    """(n_dofs, 6) translations and rotations about c."""
    n = points.shape[0]
    d = points - c
    R = np.zeros((n, 3, 6))
    for k in range(3):
        R[:, k, k] = 1.0
    R[:, 1, 3], R[:, 2, 3] = -d[:, 2], d[:, 1]  # e_x x d
    R[:, 0, 4], R[:, 2, 4] = d[:, 2], -d[:, 0]  # e_y x d
    R[:, 0, 5], R[:, 1, 5] = -d[:, 1], d[:, 0]  # e_z x d
    return R.reshape(3 * n, 6)
