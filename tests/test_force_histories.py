"""ForceHistories: several nodal distributions with their own piecewise-linear histories.

Oracles: a single column equals the separable `Load` with the same history (an
independent code path through the shared-row kernel); two columns equal the sum
of the two separable responses (linearity); and a hand-derivable rigid case.
"""

import numpy as np
import pytest
import scipy.sparse as sp

from modalsuper.loads import ForceHistories, Load, PiecewiseLinear
from modalsuper.modal.basis import ModalBasis
from modalsuper.response.modal import modal_response, observe


def _basis(n_dofs=6, n_modes=4, seed=1):
    rng = np.random.default_rng(seed)
    Q, _ = np.linalg.qr(rng.standard_normal((n_dofs, n_dofs)))
    return ModalBasis(omega=np.array([0.7, 2.0, 5.0, 40.0])[:n_modes], phi=Q[:, 1:1 + n_modes],
                      phi0=Q[:, :1], rigid_labels=("x",), mode_numbers=np.arange(1, n_modes + 1))


T = np.array([0.0, 0.1, 0.25, 0.3, 0.5])
G1 = np.array([0.0, 2.0, 1.0, 3.0, 0.0])
G2 = np.array([0.0, -1.0, 4.0, 0.0, 0.0])


def test_one_column_equals_the_separable_load():
    basis = _basis()
    F = np.array([0.3, -1.0, 0.0, 2.0, 0.5, 0.0])
    t = np.linspace(0.0, 2.0, 37)
    a = modal_response(basis, Load(F, PiecewiseLinear(T, G1)), t)
    b = modal_response(basis, ForceHistories(F[:, None], T, G1[None, :]), t)
    for x, y in ((a.q, b.q), (a.qd, b.qd), (a.qdd, b.qdd)):
        np.testing.assert_allclose(y, x, rtol=0, atol=1e-13 * np.abs(x).max())


def test_two_columns_are_the_sum_of_two_loads_in_both_paths():
    basis = _basis()
    F1 = np.array([0.3, -1.0, 0.0, 2.0, 0.5, 0.0])
    F2 = np.array([0.0, 0.4, 1.0, 0.0, -0.5, 0.2])
    load = ForceHistories(sp.csc_matrix(np.column_stack([F1, F2])), T, np.vstack([G1, G2]))
    t = np.linspace(0.0, 2.0, 41)
    ref = (modal_response(basis, Load(F1, PiecewiseLinear(T, G1)), t).qd
           + modal_response(basis, Load(F2, PiecewiseLinear(T, G2)), t).qd)
    got = modal_response(basis, load, t).qd
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-13 * np.abs(ref).max())
    C = np.eye(6)
    obs = observe(basis, load, C, 0.0, 0.05, 41, "velocity")
    full = np.hstack([basis.phi0, basis.phi]) @ ref
    np.testing.assert_allclose(obs.y, full, rtol=0, atol=1e-12 * np.abs(full).max())


def test_rigid_velocity_is_the_impulse_and_values_interpolate():
    basis = _basis()
    F = np.column_stack([basis.phi0[:, 0], basis.phi0[:, 0]])  # pushes H0 only
    load = ForceHistories(F, T, np.vstack([G1, G2]))
    J = np.trapezoid(G1, T) + np.trapezoid(G2, T)
    r = modal_response(basis, load, [1.0])
    assert r.qd[0, 0] == pytest.approx(J, rel=1e-14)
    np.testing.assert_allclose(load.history_impulses(), [np.trapezoid(G1, T), np.trapezoid(G2, T)])
    np.testing.assert_allclose(load.value(0.05), F @ np.array([1.0, -0.5]))
    assert not np.any(load.value(0.5)) and not np.any(load.value(-0.1))


@pytest.mark.parametrize("kwargs, match", [
    (dict(t=[0.0, 0.2, 0.1]), "t must be non-decreasing, got t\\[1\\]=0.2"),
    (dict(t=[-0.1, 0.0, 0.1]), "start at t >= 0 .*got t\\[0\\]=-0.1"),
    (dict(t=[0.0]), "at least 2 times"),
    (dict(f=np.zeros((2, 4))), "shape \\(n_c, K\\) = \\(2, 3\\), got \\(2, 4\\)"),
    (dict(f=np.array([[0.0, np.nan, 0.0], [0.0, 0.0, 0.0]])), "f must be finite"),
    (dict(F=np.full((3, 2), np.inf)), "F must be finite"),
])
def test_bad_inputs_name_the_parameter(kwargs, match):
    args = dict(F=np.ones((3, 2)), t=[0.0, 0.1, 0.2], f=np.zeros((2, 3)))
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        ForceHistories(**args)


def test_wrong_size_for_the_basis():
    with pytest.raises(ValueError, match="load.F has 3 rows, the basis 6 DOFs"):
        modal_response(_basis(), ForceHistories(np.ones((3, 1)), T, G1[None]), [0.0])
