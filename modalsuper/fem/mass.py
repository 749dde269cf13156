"""Mass matrices: the consistent mass of `FEModel` and its diagonal (lumped) form.

The consistent mass ``M`` is assembled with the stiffness (`FEModel.M`, in
`modalsuper.fem.model`). `lumped_mass(model)` gives the diagonal lumped mass
of the nodal DOFs, which the explicit central-difference scheme of
`modalsuper.response.direct` integrates by default:

- P1: row sums of M (positive: ``rho V / 4`` per vertex).
- P2: the HRZ (Hinton-Rock-Zienkiewicz) lumping, element by element: the
  diagonal of the cell's consistent mass matrix scaled to the cell's mass,
  ``m_i = m_e M_e,ii / sum_j M_e,jj``. Row sums would give zero or negative
  vertex masses on 10-node tetrahedra (the vertex row sum of a straight cell
  is ``-rho V / 20``); HRZ masses are positive and keep every cell's mass (so
  the total mass and the centre of mass of the lumped matrix are those of
  the consistent one; the rotational inertia is not). On straight cells the
  diagonals come from the exact reference mass matrix, on curved cells from
  the degree-7 rule used for M.
"""

from __future__ import annotations

import numpy as np

from . import _assembly as asm
from ..geometry.shape_functions import dshape, shape
from ..errors import InputError

__all__ = ["lumped_mass"]


def _cell_rho(model):
    mats = list(model.materials.values())
    return np.array([m.rho for m in mats])[np.asarray(model.material_index)]


def lumped_mass(model) -> np.ndarray:
    """The diagonal lumped mass of the nodal DOFs.

    Row sums of M for P1; HRZ lumping, cell by cell, for P2 (module
    docstring).

    Parameters
    ----------
    model : FEModel

    Returns
    -------
    ndarray, shape (n_dofs,)
        Positive masses, kg, the same for the three components of a node;
        they sum to three times the total mass.

    Examples
    --------
    >>> from modalsuper.fem.mass import lumped_mass
    >>> from modalsuper.fem.model import FEModel, Material
    >>> from modalsuper.geometry.structured import box_mesh
    >>> model = FEModel.from_body(box_mesh(1.0, 1.0, 1.0, n=1, order=2),
    ...                           Material(E=1e6, nu=0.3, rho=1000.0))
    >>> m = lumped_mass(model)
    >>> round(float(m[0::3].sum()), 9), bool(m.min() > 0)
    (1000.0, True)
    """
    body = model.body
    if body.order == 1:
        d = np.asarray(model.M.sum(axis=1)).ravel()
    else:
        cells = np.asarray(body.cells)
        rho = _cell_rho(model)
        curved = np.asarray(model.curved) if model.curved is not None else np.zeros(
            body.n_cells, bool)
        mass, _ = asm.cell_mass_moments(body.points, cells, rho, curved)
        v = body.points[cells[:, :4]]
        det = np.einsum("ij,ij->i", v[:, 1] - v[:, 0],
                        np.cross(v[:, 2] - v[:, 0], v[:, 3] - v[:, 0]))
        Mref = asm.reference_tables(2)["Mref"]
        diag = (rho * det)[:, None] * np.diag(Mref)[None, :]  # (n_cells, 10)
        if np.any(curved):
            xi, w = asm.tet_rule(asm.RULE_DEGREES[2]["curved"])
            N = shape(2, xi)
            dN = np.stack([dshape(2, x) for x in xi])
            wdet = w * asm.jacobian_dets(body.points[cells[curved]], dN)
            diag[curved] = rho[curved, None] * np.einsum("mq,qa->ma", wdet, N * N)
        share = diag * (mass / diag.sum(axis=1))[:, None]
        nodal = np.zeros(body.n_points)
        np.add.at(nodal, cells.ravel(), share.ravel())
        d = np.repeat(nodal, 3)
    if not np.all(d > 0):
        raise InputError(f"lumped mass has {int(np.sum(d <= 0))} non-positive entries")
    return d
