"""What float64 arithmetic can deliver in the balance: a-posteriori rounding bounds.

`balance` compares energies and momenta computed by two routes. The modal
route (``1/2 sum qd^2 + 1/2 sum omega^2 q^2``, ``Gamma qd``) is a short sum of
squares and is accurate to a few ulps of its value, whatever the mesh and the
time. The nodal route is not: the fields ``u = phi0 c_r + Phi c_e`` carry a
rounding of a few ulps of the *summands*, which after a long time are
dominated by the rigid drift (``c_r`` grows like t while the elastic part
stays bounded), and ``1/2 u_e^T K u_e`` then multiplies that rounding by K; a
thin plate or a sliver cell makes ``|K|`` (entrywise) much larger than K's
action on a smooth field, so ``|u|^T |K| |u|`` is much larger than
``u^T K u``. Both are measured here on the very fields the balance uses, with
the standard forward-error bounds of sums, dot products and sparse products
(Higham, *Accuracy and Stability of Numerical Algorithms*, 2nd ed., sec. 3.1)
in their probabilistic form (``sqrt(k) eps`` for k terms, independent errors
adding as a 2-norm; Higham and Mary 2019) times `tolerances.ROUNDING_SAFETY`, so a tolerance built from them scales with the
times, the conditioning of M and K in the fields, and the number of modes.

The phase of the modal kernels is computed in double-double and reduced
exactly (`modalsuper.response._kernels`), and q and qd of one mode share it,
so the modal energy of a mode does not see a phase error at all; the size of
the phase uncertainty of a float time, ``eps omega_max t``, is reported by
`balance` for information and enters no tolerance.

>>> import numpy as np
>>> g = rounding_unit(100)
>>> bool(np.isclose(g, 10 * np.finfo(float).eps * 4.0))  # sqrt(100) eps * safety 4
True
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp

from .. import tolerances as tol

__all__ = ["rounding_unit", "nodal_rounding"]

EPS = float(np.finfo(np.float64).eps)


def rounding_unit(k) -> float:
    """Relative rounding of a sum or dot product of `k` float64 terms (probabilistic bound).

    Parameters
    ----------
    k : int
        Number of terms (>= 1).

    Returns
    -------
    float
        ``ROUNDING_SAFETY * sqrt(k) * eps``: the sum's error over the sum of
        the terms' magnitudes.
    """
    return tol.ROUNDING_SAFETY * math.sqrt(max(int(k), 1)) * EPS


def _max_row_nnz(A) -> int:
    A = sp.csr_matrix(A)
    return int(np.diff(A.indptr).max(initial=1))


def nodal_rounding(model, phi0, phi, Cq, Cv):
    """Rounding bounds of the nodal route's energy and momenta, per field.

    Parameters
    ----------
    model : FEModel
    phi0 : ndarray, shape (n_dofs, n_rigid)
        M-orthonormal rigid modes (``ModalBasis.phi0``).
    phi : ndarray, shape (n_dofs, n_el)
        The elastic mode shapes of the fields.
    Cq, Cv : ndarray, shape (n_rigid + n_el, k)
        Modal displacement and velocity coefficients of k fields
        (``u = phi0 Cq[:r] + phi Cq[r:]``, likewise v).

    Returns
    -------
    dict
        Arrays of shape (k,): ``"stiffness"`` (J, the rounding of ``1/2 u_e^T
        K u_e`` from the entrywise size of K against the field,
        ``|u_e|^T |K| |u_e|``), ``"mass"`` (J, the same for ``1/2 v^T M v``),
        ``"fields"`` (J, the rounding of the fields themselves, the sums over
        the modes and the removal of the rigid part, times K u_e and M v: the
        term that grows with the rigid drift), ``"energy"`` (J, the sum of the
        three) and ``"momentum"`` (shape (6, k), kg m/s and kg m^2/s, for
        ``R^T M v``).
    """
    r = phi0.shape[1]
    n_dofs = phi0.shape[0]
    M, K = model.M, model.K
    absM, absK = abs(M), abs(K)
    g_sum = rounding_unit(r + phi.shape[1])
    g_dot = rounding_unit(n_dofs)
    g_K, g_M = rounding_unit(_max_row_nnz(K)), rounding_unit(_max_row_nnz(M))
    aphi0, aphi = np.abs(phi0), np.abs(phi)

    def build(C):
        x = phi0 @ C[:r] + phi @ C[r:]
        mag = aphi0 @ np.abs(C[:r]) + aphi @ np.abs(C[r:])
        return x, g_sum * mag

    u, du = build(Cq)
    v, dv = build(Cv)
    Mu = M @ u
    ue = u - phi0 @ (phi0.T @ Mu)
    du = du + g_dot * (aphi0 @ (aphi0.T @ (absM @ np.abs(u)))) + g_sum * np.abs(u)
    Kue, Mv = K @ ue, M @ v
    aue, av = np.abs(ue), np.abs(v)

    def dot(a, b):
        return np.einsum("ik,ik->k", a, b)

    stiffness = 0.5 * (g_K * dot(aue, absK @ aue) + g_dot * dot(aue, np.abs(Kue)))
    mass = 0.5 * (g_M * dot(av, absM @ av) + g_dot * dot(av, np.abs(Mv)))
    # the fields' rounding errors are independent from DOF to DOF: their products with
    # K u_e and M v add like a random walk (2-norm), the probabilistic model of g_sum
    fields = (np.sqrt(dot(Kue**2, du**2)) + 0.5 * dot(du, absK @ du)
              + np.sqrt(dot(Mv**2, dv**2)) + 0.5 * dot(dv, absM @ dv))
    R = model.rigid_modes()
    aMR = np.abs(np.asarray(M @ R))
    momentum = (g_dot * (aMR.T @ av) + np.sqrt((aMR**2).T @ dv**2)
                + g_M * (np.abs(R).T @ (absM @ av)))
    return {"stiffness": stiffness, "mass": mass, "fields": fields,
            "energy": stiffness + mass + fields, "momentum": momentum}
