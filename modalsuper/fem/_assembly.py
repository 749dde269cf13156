"""Quadrature rules and the numba assembly kernels of the stiffness and mass.

Private module: the public entry point is `modalsuper.fem.model.FEModel.from_body`.
The kernels take contiguous float64 / int64 arrays and never validate.

Quadrature on the reference tetrahedron (0,0,0), (1,0,0), (0,1,0), (0,0,1)
---------------------------------------------------------------------------
`tet_rule(degree)` returns a rule exact for polynomials of total degree
``degree``, with positive weights summing to 1/6:

- degree 1: the centroid (1 point);
- degree 2: the symmetric 4-point rule, barycentrics (a, b, b, b) with
  a = (5 + 3 sqrt 5) / 20, b = (5 - sqrt 5) / 20;
- degree >= 3: the Stroud conical-product rule with
  ``k = ceil((degree + 1) / 2)`` Gauss-Jacobi points per direction
  (``k**3`` points; degree 7 -> 64 points).

(scikit-fem's own tetrahedral rules are not used: its ``intorder`` 5 to 9
rules are exact only to degree ``intorder - 1``.)

Which rule integrates what (`RULE_DEGREES`)
-------------------------------------------
- straight cells, stiffness: degree 0 for P1 (constant gradients; the
  centroid), degree 2 for P2 (gradients linear, products quadratic): exact;
- straight cells, mass: the reference mass matrix ``int N_a N_b`` is computed
  once with a degree-2 (P1) or degree-4 (P2) rule, exactly, and scaled by
  ``rho detJ``;
- curved P2 cells (edge nodes off the edge midpoints): ``detJ`` is cubic and
  ``N_a N_b`` quartic, so the mass needs degree 7; the stiffness integrand is
  rational and no finite rule is exact: the same degree-7 rule is used.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp
from scipy.special import roots_jacobi

from .._numba import NJIT, njit
from ..geometry.shape_functions import dshape, shape
from ..errors import InputError

__all__ = [
    "tet_rule",
    "RULE_DEGREES",
    "reference_tables",
    "node_graph",
    "dof_patterns",
    "assemble_csr_data",
    "cell_mass_moments",
    "skfem_mesh",
    "assemble_skfem",
]

#: Degree of exactness of the rule used for each integral, per element order.
RULE_DEGREES = {
    1: {"stiffness": 1, "mass": 2, "curved": 7},
    2: {"stiffness": 2, "mass": 4, "curved": 7},
}


def tet_rule(degree: int):
    """Quadrature rule on the reference tetrahedron, exact to total degree `degree`.

    Parameters
    ----------
    degree : int
        Polynomial degree integrated exactly (>= 0).

    Returns
    -------
    xi : ndarray, shape (n_points, 3)
        Reference coordinates.
    w : ndarray, shape (n_points,)
        Positive weights, summing to 1/6 (the reference volume).
    """
    degree = int(degree)
    if degree < 0:
        raise InputError(f"degree must be >= 0, got {degree}")
    if degree <= 1:
        return np.full((1, 3), 0.25), np.array([1.0 / 6.0])
    if degree == 2:
        a, b = (5.0 + 3.0 * math.sqrt(5.0)) / 20.0, (5.0 - math.sqrt(5.0)) / 20.0
        bary = np.full((4, 4), b)
        np.fill_diagonal(bary, a)
        return bary[:, 1:].copy(), np.full(4, 1.0 / 24.0)
    k = (degree + 2) // 2
    tu, wu = roots_jacobi(k, 2.0, 0.0)  # weight (1 - t)^2
    tv, wv = roots_jacobi(k, 1.0, 0.0)  # weight (1 - t)
    tw, ww = roots_jacobi(k, 0.0, 0.0)  # Gauss-Legendre
    u, v, s = (1.0 + tu) / 2.0, (1.0 + tv) / 2.0, (1.0 + tw) / 2.0
    wu, wv, ww = wu / 8.0, wv / 4.0, ww / 2.0
    U, V, S = np.meshgrid(u, v, s, indexing="ij")
    W = (wu[:, None, None] * wv[None, :, None] * ww[None, None, :]).ravel()
    U, V, S = U.ravel(), V.ravel(), S.ravel()
    xi = np.column_stack([U, V * (1.0 - U), S * (1.0 - U) * (1.0 - V)])
    return xi, W


def reference_tables(order: int):
    """Tabulated shape functions for the kernels of element order 1 or 2.

    Returns
    -------
    dict
        ``wK (nK,), dNK (nK, nn, 3)``: stiffness rule of straight cells;
        ``Mref (nn, nn)``: exact reference mass ``int N_a N_b``;
        ``wC (nC,), NC (nC, nn), dNC (nC, nn, 3)``: rule of curved cells.
    """
    deg = RULE_DEGREES[order]
    xk, wk = tet_rule(deg["stiffness"])
    xm, wm = tet_rule(deg["mass"])
    xc, wc = tet_rule(deg["curved"])
    Nm = shape(order, xm)
    Mref = np.einsum("q,qa,qb->ab", wm, Nm, Nm)
    return {
        "wK": wk,
        "dNK": np.ascontiguousarray(np.stack([dshape(order, x) for x in xk])),
        "Mref": np.ascontiguousarray(0.5 * (Mref + Mref.T)),  # bitwise symmetric
        "wC": wc,
        "NC": np.ascontiguousarray(shape(order, xc)),
        "dNC": np.ascontiguousarray(np.stack([dshape(order, x) for x in xc])),
    }


# -- sparsity pattern --------------------------------------------------------
@njit(**NJIT)
def node_graph(cells, n_nodes):
    """Node adjacency of a mesh as CSR (sorted columns, diagonal included).

    Parameters
    ----------
    cells : int64 (n_cells, nn)
    n_nodes : int

    Returns
    -------
    indptr : int64 (n_nodes + 1,)
    indices : int64 (nnz,)
    """
    m, nn = cells.shape
    cnt = np.zeros(n_nodes + 1, dtype=np.int64)
    for c in range(m):
        for a in range(nn):
            cnt[cells[c, a] + 1] += 1
    n2c_ptr = np.cumsum(cnt)
    n2c = np.empty(n2c_ptr[-1], dtype=np.int64)
    fill = n2c_ptr[:-1].copy()
    for c in range(m):
        for a in range(nn):
            i = cells[c, a]
            n2c[fill[i]] = c
            fill[i] += 1
    marker = np.full(n_nodes, -1, dtype=np.int64)
    deg = np.zeros(n_nodes + 1, dtype=np.int64)
    for i in range(n_nodes):
        for p in range(n2c_ptr[i], n2c_ptr[i + 1]):
            c = n2c[p]
            for b in range(nn):
                j = cells[c, b]
                if marker[j] != i:
                    marker[j] = i
                    deg[i + 1] += 1
    indptr = np.cumsum(deg)
    indices = np.empty(indptr[-1], dtype=np.int64)
    marker[:] = -1
    for i in range(n_nodes):
        q = indptr[i]
        for p in range(n2c_ptr[i], n2c_ptr[i + 1]):
            c = n2c[p]
            for b in range(nn):
                j = cells[c, b]
                if marker[j] != i:
                    marker[j] = i
                    indices[q] = j
                    q += 1
        indices[indptr[i]:indptr[i + 1]] = np.sort(indices[indptr[i]:indptr[i + 1]])
    return indptr, indices


@njit(**NJIT)
def dof_patterns(node_ptr, node_idx):
    """CSR patterns of K (3x3 blocks) and M (component-diagonal) from the node graph.

    DOF ``3 * node + component``. Row ``3a+i`` of K holds the columns
    ``3b+j`` for every neighbour b of a and j = 0, 1, 2; row ``3a+i`` of M
    holds ``3b+i`` only (the mass does not couple components).

    Returns
    -------
    K_indptr, K_indices, M_indptr, M_indices : int64 arrays
    """
    n = node_ptr.size - 1
    nnz = node_ptr[-1]
    K_indptr = np.empty(3 * n + 1, dtype=np.int64)
    M_indptr = np.empty(3 * n + 1, dtype=np.int64)
    K_indices = np.empty(9 * nnz, dtype=np.int64)
    M_indices = np.empty(3 * nnz, dtype=np.int64)
    for a in range(n):
        s, d = node_ptr[a], node_ptr[a + 1] - node_ptr[a]
        for i in range(3):
            kb = 9 * s + 3 * i * d
            mb = 3 * s + i * d
            K_indptr[3 * a + i] = kb
            M_indptr[3 * a + i] = mb
            for p in range(d):
                col = 3 * node_idx[s + p]
                for j in range(3):
                    K_indices[kb + 3 * p + j] = col + j
                M_indices[mb + p] = col + i
    K_indptr[3 * n] = 9 * nnz
    M_indptr[3 * n] = 3 * nnz
    return K_indptr, K_indices, M_indptr, M_indices


# -- element kernels -----------------------------------------------------------
@njit(**NJIT)
def _inv3(J, Jinv):
    """Inverse of a 3x3 matrix into Jinv; returns the determinant."""
    a, b, c = J[0, 0], J[0, 1], J[0, 2]
    d, e, f = J[1, 0], J[1, 1], J[1, 2]
    g, h, k = J[2, 0], J[2, 1], J[2, 2]
    A, B, C = e * k - f * h, f * g - d * k, d * h - e * g
    det = a * A + b * B + c * C
    r = 1.0 / det
    Jinv[0, 0], Jinv[1, 0], Jinv[2, 0] = A * r, B * r, C * r
    Jinv[0, 1] = (c * h - b * k) * r
    Jinv[1, 1] = (a * k - c * g) * r
    Jinv[2, 1] = (b * g - a * h) * r
    Jinv[0, 2] = (b * f - c * e) * r
    Jinv[1, 2] = (c * d - a * f) * r
    Jinv[2, 2] = (a * e - b * d) * r
    return det


@njit(**NJIT)
def _add_stiffness(Ke, G, nn, wdet, lam, mu):
    """Ke[3a+i, 3b+j] += wdet (lam G_ai G_bj + mu (G_aj G_bi + d_ij G_a.G_b)), upper part."""
    for a in range(nn):
        for b in range(a, nn):
            gab = G[a, 0] * G[b, 0] + G[a, 1] * G[b, 1] + G[a, 2] * G[b, 2]
            for i in range(3):
                j0 = i if a == b else 0
                for j in range(j0, 3):
                    v = lam * G[a, i] * G[b, j] + mu * G[a, j] * G[b, i]
                    if i == j:
                        v += mu * gab
                    Ke[3 * a + i, 3 * b + j] += wdet * v


@njit(**NJIT)
def _gradients(dN, Jinv, G, nn):
    """Physical gradients G[a, i] = sum_k dN[a, k] Jinv[k, i]."""
    for a in range(nn):
        for i in range(3):
            G[a, i] = dN[a, 0] * Jinv[0, i] + dN[a, 1] * Jinv[1, i] + dN[a, 2] * Jinv[2, i]


@njit(**NJIT)
def assemble_csr_data(points, cells, curved, lam, mu, rho, wK, dNK, Mref, wC, NC, dNC,
                      node_ptr, node_idx, K_data, M_data, det_min):
    """Add every cell's stiffness and mass into CSR data arrays (in place).

    Parameters
    ----------
    points : float64 (n_nodes, 3)
    cells : int64 (n_cells, nn)
    curved : bool (n_cells,)
        True: integrate with the curved-cell rule (wC, NC, dNC) and the
        isoparametric Jacobian; False: the vertex Jacobian, wK/dNK and Mref.
    lam, mu, rho : float64 (n_cells,)
        Lame parameters (Pa) and density (kg/m^3) per cell.
    node_ptr, node_idx : int64
        Node graph from `node_graph`; the data layout is `dof_patterns`'.
    K_data : float64 (9 nnz,), M_data : float64 (3 nnz,)
        Zero-initialised outputs.
    det_min : float64 (n_cells,)
        Output: the smallest Jacobian determinant met in each cell.
    """
    m, nn = cells.shape
    nd = 3 * nn
    X = np.empty((nn, 3))
    J = np.empty((3, 3))
    Jinv = np.empty((3, 3))
    G = np.empty((nn, 3))
    Ke = np.empty((nd, nd))
    Me = np.empty((nn, nn))
    pos = np.empty(nn * nn, dtype=np.int64)
    for c in range(m):
        for a in range(nn):
            for i in range(3):
                X[a, i] = points[cells[c, a], i]
        Ke[:, :] = 0.0
        if not curved[c]:
            for i in range(3):
                for k in range(3):
                    J[i, k] = X[k + 1, i] - X[0, i]
            det = _inv3(J, Jinv)
            det_min[c] = det
            for q in range(wK.size):
                _gradients(dNK[q], Jinv, G, nn)
                _add_stiffness(Ke, G, nn, wK[q] * det, lam[c], mu[c])
            s = rho[c] * det
            for a in range(nn):
                for b in range(nn):
                    Me[a, b] = s * Mref[a, b]
        else:
            Me[:, :] = 0.0
            dmin = np.inf
            for q in range(wC.size):
                for i in range(3):
                    for k in range(3):
                        v = 0.0
                        for a in range(nn):
                            v += X[a, i] * dNC[q, a, k]
                        J[i, k] = v
                det = _inv3(J, Jinv)
                dmin = min(dmin, det)
                _gradients(dNC[q], Jinv, G, nn)
                wdet = wC[q] * det
                _add_stiffness(Ke, G, nn, wdet, lam[c], mu[c])
                s = rho[c] * wdet
                for a in range(nn):
                    for b in range(a, nn):
                        Me[a, b] += s * NC[q, a] * NC[q, b]
            for a in range(nn):
                for b in range(a):
                    Me[a, b] = Me[b, a]
            det_min[c] = dmin
        for r in range(nd):
            for t in range(r):
                Ke[r, t] = Ke[t, r]
        # positions of the node pairs in the node graph
        for a in range(nn):
            na = cells[c, a]
            s0 = node_ptr[na]
            for b in range(nn):
                nb = cells[c, b]
                p = s0
                while node_idx[p] != nb:
                    p += 1
                pos[a * nn + b] = p - s0
        for a in range(nn):
            na = cells[c, a]
            s0 = node_ptr[na]
            d = node_ptr[na + 1] - s0
            for b in range(nn):
                p = pos[a * nn + b]
                me = Me[a, b]
                for i in range(3):
                    kb = 9 * s0 + 3 * i * d + 3 * p
                    for j in range(3):
                        K_data[kb + j] += Ke[3 * a + i, 3 * b + j]
                    M_data[3 * s0 + i * d + p] += me


# -- Jacobian determinants at quadrature points ------------------------------------
def jacobian_dets(X, dN):
    """``det(dx/dxi)`` of every cell at every quadrature point, shape (m, Q).

    Parameters
    ----------
    X : ndarray, shape (m, nn, 3)
        Node coordinates of m cells.
    dN : ndarray, shape (Q, nn, 3)
        Shape-function derivatives at the Q points, ``dN[q, a, k] = d N_a / d xi_k``.

    Returns
    -------
    ndarray, shape (m, Q)

    The Jacobians come from one matrix product and their determinants from the
    cofactor expansion: ``np.einsum`` over (m, Q, 3, 3) followed by
    ``np.linalg.det`` took five times as long on the demo horse (4764 curved
    cells, 64 points), and the two agree to rounding (7e-15 relative there).

    Examples
    --------
    >>> import numpy as np
    >>> from modalsuper.geometry.shape_functions import dshape
    >>> X = np.array([[[0, 0, 0], [2, 0, 0], [0, 1, 0], [0, 0, 1]]], dtype=float)
    >>> jacobian_dets(X, dshape(1, np.zeros(3))[None]).tolist()
    [[2.0]]
    """
    m, nn, _ = X.shape
    n_q = dN.shape[0]
    J = (np.ascontiguousarray(X.transpose(0, 2, 1)).reshape(3 * m, nn)
         @ np.ascontiguousarray(dN.transpose(1, 0, 2)).reshape(nn, 3 * n_q)).reshape(m, 3, n_q, 3)
    (a, b, c), (d, e, f), (g, h, i) = [[J[:, r, :, k] for k in range(3)] for r in range(3)]
    return a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)


# -- mass moments (independent of both assemblers) -------------------------------
def cell_mass_moments(points, cells, rho, curved):
    """Mass and first moment of every cell, integrated exactly.

    Parameters
    ----------
    points : ndarray, shape (n_nodes, 3)
    cells : ndarray of int, shape (n_cells, 4) or (n_cells, 10)
    rho : ndarray, shape (n_cells,)
        Density per cell, kg/m^3.
    curved : ndarray of bool, shape (n_cells,)

    Returns
    -------
    mass : ndarray, shape (n_cells,)
        kg.
    moment : ndarray, shape (n_cells, 3)
        ``int rho x dV`` per cell, kg m.
    """
    points, cells = np.asarray(points, dtype=np.float64), np.asarray(cells)
    v = points[cells[:, :4]]
    det = np.einsum("ij,ij->i", v[:, 1] - v[:, 0], np.cross(v[:, 2] - v[:, 0], v[:, 3] - v[:, 0]))
    mass = rho * det / 6.0
    moment = mass[:, None] * v.mean(axis=1)
    if np.any(curved):
        order = 1 if cells.shape[1] == 4 else 2
        xi, w = tet_rule(RULE_DEGREES[order]["curved"])
        N = shape(order, xi)  # (Q, nn)
        dN = np.stack([dshape(order, x) for x in xi])  # (Q, nn, 3)
        X = points[cells[curved]]  # (mc, nn, 3)
        wdet = w * jacobian_dets(X, dN)  # (mc, Q)
        x = np.einsum("qa,mai->mqi", N, X)
        mass[curved] = rho[curved] * wdet.sum(axis=1)
        moment[curved] = rho[curved, None] * np.einsum("mq,mqi->mi", wdet, x)
    return mass, moment


# -- the scikit-fem reference assembler --------------------------------------------
def skfem_mesh(body):
    """A scikit-fem mesh of `body` and the map from skfem's scalar nodes to ours.

    skfem numbers the vertices first (here: our vertex nodes in increasing
    order) and then one node per mesh edge (``mesh.edges`` order); our edge
    node of local edge e of cell c sits on skfem edge ``mesh.t2e[e, c]``
    (both use the edge order (01), (12), (02), (03), (13), (23)).

    Returns
    -------
    mesh : skfem.MeshTet1 or skfem.MeshTet2
    node_of : ndarray of int, shape (n_points,)
        ``node_of[s]`` is our node at skfem scalar node s.
    """
    from skfem import MeshTet1, MeshTet2

    cells, points = body.cells, body.points
    vert = np.unique(cells[:, :4])
    vmap = np.full(body.n_points, -1, dtype=np.int64)
    vmap[vert] = np.arange(vert.size)
    t = np.ascontiguousarray(vmap[cells[:, :4]].T)
    p = np.ascontiguousarray(points[vert].T)
    mesh = MeshTet1(p, t)
    if body.order == 1:
        return mesh, vert
    t2e = mesh.t2e  # (6, n_cells)
    edge_node = np.full(mesh.edges.shape[1], -1, dtype=np.int64)
    edge_node[t2e.T.ravel()] = cells[:, 4:].ravel()
    if np.any(edge_node[t2e.T] != cells[:, 4:]):
        raise InputError("edge nodes are not shared consistently between the cells of an edge")
    mesh2 = MeshTet2(np.hstack([p, points[edge_node].T]), t)
    return mesh2, np.concatenate([vert, edge_node])


def assemble_skfem(body, lam, mu, rho, curved, parts=("K", "M")):
    """K and M with scikit-fem on the same quadrature rules as the numba kernels.

    Parameters
    ----------
    body : Body
    lam, mu, rho : ndarray, shape (n_cells,)
        Lamé parameters (Pa) and density (kg/m³) per cell.
    curved : ndarray of bool, shape (n_cells,)
    parts : tuple of {"K", "M"}, optional
        Which matrices to assemble (benchmarks time them separately).

    Returns
    -------
    K, M : scipy.sparse.csr_matrix, shape (n_dofs, n_dofs), or None if not asked
        In our DOF order ``3 * node + component``.
    """
    from skfem import Basis, BilinearForm, ElementTetP1, ElementTetP2, ElementVector
    from skfem.assembly import Dofs
    from skfem import asm as skasm
    from skfem.helpers import ddot, dot, sym_grad, trace

    @BilinearForm
    def stiffness(u, v, w):
        eu, ev = sym_grad(u), sym_grad(v)
        return w["lam"] * trace(eu) * trace(ev) + 2.0 * w["mu"] * ddot(eu, ev)

    @BilinearForm
    def mass(u, v, w):
        return w["rho"] * dot(u, v)

    mesh, node_of = skfem_mesh(body)
    if node_of.size != body.n_points or np.unique(node_of).size != body.n_points:
        raise InputError("every node must be a vertex or an edge node of some cell")
    if not np.array_equal(mesh.doflocs.T, body.points[node_of]):
        raise RuntimeError("internal error: skfem node locations do not match the body nodes")
    elem = ElementVector(ElementTetP1() if body.order == 1 else ElementTetP2())
    dofs = Dofs(mesh, elem)
    # skfem DOF -> our DOF, once and explicitly: vector component i of skfem node s
    ours = np.empty(3 * body.n_points, dtype=np.int64)
    nv = dofs.nodal_dofs.shape[1]
    for i in range(3):
        ours[dofs.nodal_dofs[i]] = 3 * node_of[:nv] + i
        if body.order == 2:
            ours[dofs.edge_dofs[i]] = 3 * node_of[nv:] + i
    deg = RULE_DEGREES[body.order]
    groups = [(np.flatnonzero(~curved), deg["stiffness"], deg["mass"]),
              (np.flatnonzero(curved), deg["curved"], deg["curved"])]
    mats = []
    for form, key, params in ((stiffness, 0, ("lam", "mu")), (mass, 1, ("rho",))):
        if ("K", "M")[key] not in parts:
            mats.append(None)
            continue
        total = None
        for cells, dK, dM in groups:
            if cells.size == 0:
                continue
            xi, w = tet_rule(dK if key == 0 else dM)
            basis = Basis(mesh, elem, elements=cells, quadrature=(xi.T.copy(), w), dofs=dofs)
            kw = {name: np.repeat({"lam": lam, "mu": mu, "rho": rho}[name][cells, None],
                                  w.size, axis=1) for name in params}
            A = skasm(form, basis, **kw)
            total = A if total is None else total + A
        mats.append(total)
    n = 3 * body.n_points
    out = []
    for A in mats:
        if A is None:
            out.append(None)
            continue
        A = A.tocoo()
        B = sp.csr_matrix((A.data, (ours[A.row], ours[A.col])), shape=(n, n))
        out.append(0.5 * (B + B.T).tocsr())
    return out[0], out[1]
