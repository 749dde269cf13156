"""Energy, linear and angular momentum of nodal fields and of modal coordinates.

Each quantity by two independent routes:

1. **modal**, from the coordinates of a `ModalResponse` (cheap):
   ``E = 1/2 sum qd^2 + 1/2 sum omega^2 q^2`` (the basis is M-orthonormal) and
   ``[P; L] = Gamma qd`` with the modal momentum coefficients ``Gamma = R^T M
   [phi0, phi]`` (`momentum_coefficients`, `modal_energy`, `modal_momentum`);
2. **nodal**, from fields (`kinetic_energy`, `strain_energy`, `total_energy`,
   `linear_momentum`, `angular_momentum`):
   ``E = 1/2 v^T M v + 1/2 u_e^T K u_e`` (``u_e``: u with its H0 part removed by
   M-projection before K is applied, so that rounding of K times a large rigid
   drift does not swamp the strain energy) and ``[P; L] = R^T M v``.

Here R (n_dofs, 6) are the unit rigid motions of `FEModel.rigid_modes`
(`rigid_motions`): translations along x, y, z and infinitesimal rotations
``e_k x (x - c)`` about the centre of mass c. With the consistent mass,
``R^T M v`` is exactly ``int rho u' dx`` (kg m/s) and ``int rho (x - c) x u'
dx`` (kg m^2/s, the linearised angular momentum of Theorem 5: reference
positions, not the displaced ones), because the rigid fields are in the
finite-element space.
"""

from __future__ import annotations

from typing import Tuple

import numpy as np

from ..modal.basis import mode_positions, rigid_basis
from ..errors import InputError

__all__ = ["kinetic_energy", "strain_energy", "total_energy", "linear_momentum",
           "angular_momentum", "momentum_coefficients", "modal_energy", "modal_momentum",
           "rigid_motions", "modal_coordinates"]


# -- nodal quantities ---------------------------------------------------------------------
def _field(model, x, name):
    x = np.asarray(x, dtype=np.float64)
    if x.ndim not in (1, 2) or x.shape[0] != model.n_dofs:
        raise InputError(f"{name} must be a nodal field of shape ({model.n_dofs},) or "
                         f"({model.n_dofs}, k), got {x.shape}")
    if not np.all(np.isfinite(x)):
        raise InputError(f"{name} must be finite")
    return x


def _quadratic(A, x):
    """``x^T A x`` per column (float for a 1-D x)."""
    Ax = A @ x
    if x.ndim == 1:
        return float(x @ Ax)
    return np.einsum("ik,ik->k", x, Ax)


def kinetic_energy(model, v):
    """Kinetic energy ``1/2 v^T M v`` of nodal velocities.

    Parameters
    ----------
    model : FEModel
    v : array_like, shape (n_dofs,) or (n_dofs, k)
        Nodal velocity, m/s (one field per column).

    Returns
    -------
    float or ndarray, shape (k,)
        J.
    """
    v = _field(model, v, "v")
    return 0.5 * _quadratic(model.M, v)


def strain_energy(model, u, phi0=None):
    """Strain energy ``1/2 u_e^T K u_e`` of nodal displacements.

    ``u_e = u - phi0 phi0^T M u`` is u without its rigid part (K annihilates
    it exactly, but K times a large rigid drift would leave rounding of order
    ``eps |K| |u_rigid|^2`` that can exceed the strain energy itself).

    Parameters
    ----------
    model : FEModel
    u : array_like, shape (n_dofs,) or (n_dofs, k)
        Nodal displacement, m.
    phi0 : ndarray, shape (n_dofs, n_rigid), optional
        M-orthonormal rigid motions to remove (``ModalBasis.phi0``); default:
        the free rigid motions of the model (`modalsuper.modal.basis.rigid_basis`).

    Returns
    -------
    float or ndarray, shape (k,)
        J.
    """
    u = _field(model, u, "u")
    if phi0 is None:
        phi0 = rigid_basis(model)[0]
    phi0 = np.asarray(phi0, dtype=np.float64)
    if phi0.ndim != 2 or phi0.shape[0] != model.n_dofs:
        raise InputError(f"phi0 must have shape ({model.n_dofs}, n_rigid), got {phi0.shape}")
    ue = u - phi0 @ (phi0.T @ (model.M @ u))
    return 0.5 * _quadratic(model.K, ue)


def total_energy(model, u, v, phi0=None):
    """Kinetic plus strain energy of nodal fields, J (see `kinetic_energy`, `strain_energy`).

    Parameters
    ----------
    model : FEModel
    u, v : array_like, shape (n_dofs,) or (n_dofs, k)
        Displacement (m) and velocity (m/s).
    phi0 : ndarray, shape (n_dofs, n_rigid), optional
        As in `strain_energy`.

    Returns
    -------
    float or ndarray, shape (k,)
        J.
    """
    return kinetic_energy(model, v) + strain_energy(model, u, phi0)


def rigid_motions(model):
    """The six unit rigid motions about the centre of mass, and M times them.

    Parameters
    ----------
    model : FEModel

    Returns
    -------
    R, MR : ndarray, shape (n_dofs, 6)
        `FEModel.rigid_modes` (translations x, y, z in m per m, rotations
        rx, ry, rz about the centre of mass in m per rad) and ``M @ R``.
    """
    R = model.rigid_modes()
    return R, np.asarray(model.M @ R)


def _momenta(model, v):
    """``R^T M v``, (6,) or (6, k)."""
    return rigid_motions(model)[1].T @ v


def linear_momentum(model, v):
    """Linear momentum ``int rho u' dx = R_t^T M v`` of nodal velocities.

    Parameters
    ----------
    model : FEModel
    v : array_like, shape (n_dofs,) or (n_dofs, k)
        Nodal velocity, m/s.

    Returns
    -------
    ndarray, shape (3,) or (3, k)
        x, y, z components, kg m/s.

    Examples
    --------
    >>> import numpy as np
    >>> from modalsuper.conservation import linear_momentum
    >>> from modalsuper.fem.model import FEModel, Material
    >>> from modalsuper.geometry.structured import box_mesh
    >>> model = FEModel.from_body(box_mesh(1.0, 0.5, 0.5, n=2, order=2),
    ...                           Material(E=1e6, nu=0.3, rho=1000.0))
    >>> v = np.zeros(model.n_dofs); v[0::3] = 2.0
    >>> np.round(linear_momentum(model, v), 9).tolist()  # 250 kg at 2 m/s
    [500.0, 0.0, 0.0]
    """
    return _momenta(model, _field(model, v, "v"))[:3]


def angular_momentum(model, v):
    """Angular momentum about the centre of mass, linearised (Theorem 5).

    ``int rho (x - c) x u' dx = R_rot^T M v`` with x the reference positions
    and c `FEModel.center_of_mass`.

    Parameters
    ----------
    model : FEModel
    v : array_like, shape (n_dofs,) or (n_dofs, k)
        Nodal velocity, m/s.

    Returns
    -------
    ndarray, shape (3,) or (3, k)
        x, y, z components, kg m^2/s.
    """
    return _momenta(model, _field(model, v, "v"))[3:]


# -- modal quantities -------------------------------------------------------------------------
def momentum_coefficients(model, basis, modes=None) -> np.ndarray:
    """Modal momentum coefficients ``Gamma = R^T M [phi0, phi]``.

    ``Gamma @ qd`` is the linear and angular momentum of modal velocities qd
    (rigid rows first, as in `ModalResponse`). For a free body the elastic
    columns vanish (to rounding): elastic modes are M-orthogonal to the rigid
    motions. Under a rigid insert they carry the momentum of the held
    directions.

    Parameters
    ----------
    model : FEModel
    basis : ModalBasis
    modes : sequence of int, optional
        Elastic mode numbers (from 1), in the order of the response rows;
        all by default.

    Returns
    -------
    ndarray, shape (6, n_rigid + n_modes)
        Rows x, y, z in kg^1/2, rows rx, ry, rz in kg^1/2 m.
    """
    MR = rigid_motions(model)[1]
    pos = mode_positions(basis, modes)
    return np.hstack([MR.T @ basis.phi0, MR.T @ basis.phi[:, pos]])


def modal_energy(response) -> Tuple[np.ndarray, np.ndarray]:
    """Kinetic and strain energy from modal coordinates.

    ``1/2 sum_i qd_i^2`` and ``1/2 sum_i omega_i^2 q_i^2`` over all rows (the
    rigid rows have omega = 0 and no strain energy).

    Parameters
    ----------
    response : ModalResponse
        With q and qd computed.

    Returns
    -------
    kinetic, strain : ndarray, shape (n_t,)
        J.
    """
    q, qd = modal_coordinates(response)
    w2 = (response.omega_all**2)[:, None]
    return 0.5 * np.einsum("it,it->t", qd, qd), 0.5 * np.einsum("it,it->t", w2 * q, q)


def modal_momentum(model, response) -> np.ndarray:
    """Linear and angular momentum from modal velocities, ``Gamma qd``.

    Parameters
    ----------
    model : FEModel
    response : ModalResponse
        With qd computed.

    Returns
    -------
    ndarray, shape (6, n_t)
        Rows x, y, z (kg m/s) and rx, ry, rz about the centre of mass (kg m^2/s).
    """
    if response.qd is None:
        raise InputError("the response needs qd: pass derivatives including 1 to modal_response")
    return response.modal_rows(rigid_motions(model)[1].T) @ response.qd


def modal_coordinates(response):
    """The modal coordinates ``q`` and velocities ``qd`` of a response, checked.

    Parameters
    ----------
    response : ModalResponse

    Returns
    -------
    q, qd : ndarray, shape (n_rigid + n_modes, n_t)

    Raises
    ------
    ValueError
        The response was computed without one of them.
    """
    if response.q is None or response.qd is None:
        raise InputError("the response needs q and qd: pass derivatives including 0 and 1 "
                         "to modal_response")
    return response.q, response.qd

