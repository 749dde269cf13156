"""A free sphere against Lamb's analytic frequencies (oracle: tests/oracles/lamb.py).

Curved P2 elements give eigenvalue errors of order h^4; the frequency table
must show the multiplicities 2l + 1 of the sphere.
"""

import numpy as np
import pytest

from modalsuper.fem.model import FEModel, Material
from modalsuper.modal.basis import ModalBasis

from .oracles.lamb import expand, lamb_frequencies

pytest.importorskip("gmsh")
pytestmark = pytest.mark.gmsh

E, NU, RHO, R = 1.0e6, 0.3, 1000.0, 1.0
N = 30


def _sphere_modes(h):
    from modalsuper.geometry.shapes import sphere

    model = FEModel.from_body(sphere(R, h=h, order=2), Material(E, NU, RHO))
    return model, ModalBasis.compute(model, n_modes=N + 3)


@pytest.fixture(scope="module")
def reference():
    return expand(lamb_frequencies(R, E, NU, RHO, n=N + 10))


def test_first_30_modes_within_1e_3_at_about_30k_dofs(reference):
    model, basis = _sphere_modes(0.16)
    assert 20_000 < model.n_dofs < 45_000
    err = np.abs(basis.freq[:N] / reference[:N] - 1)
    assert err.max() < 1e-3, err
    # the multiplicities: the first multiplet is the torsional l=2 (5 modes),
    # separated from the spheroidal l=2 (5 modes) by a gap much larger than
    # the splitting the mesh causes inside each multiplet
    f = basis.freq
    split = (f[4] - f[0]) / f[0]
    gap = (f[5] - f[4]) / f[4]
    assert split < 2e-3 and gap > 0.03


@pytest.mark.slow
def test_convergence_rate_is_fourth_order(reference):
    hs = np.array([0.3, 0.22, 0.16])
    errs = []
    for h in hs:
        model, basis = _sphere_modes(h)
        errs.append(np.sqrt(np.mean((basis.freq[:N] / reference[:N] - 1) ** 2)))
    slope = np.polyfit(np.log(hs), np.log(errs), 1)[0]
    assert slope > 3.5, (hs, errs, slope)
