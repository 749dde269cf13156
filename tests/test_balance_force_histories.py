"""`balance` for a `ForceHistories` (the contact force of `solve_contact`).

A small free P2 box: one column reproduces a `Load` exactly, two columns with
their own histories balance energy with work and momentum with impulse, and a
response computed for another load is reported.
"""

import numpy as np
import pytest

from modalsuper import conservation as cons
from modalsuper.fem import FEModel, Material
from modalsuper.geometry.structured import box_mesh
from modalsuper.loads import ForceHistories, Load, PiecewiseLinear, PointForce
from modalsuper.modal import ModalBasis
from modalsuper.response.modal import modal_response

T = np.array([0.0, 0.004, 0.009, 0.015, 0.02])
G1 = np.array([0.0, 3.0, 5.0, 2.0, 0.0])
G2 = np.array([0.0, 0.0, 4.0, 6.0, 0.0])
TIMES = np.concatenate([[0.0, 0.01], np.linspace(0.02, 0.6, 15)])


@pytest.fixture(scope="module")
def free():
    model = FEModel.from_body(box_mesh(0.6, 0.3, 0.2, n=(3, 2, 2), order=2),
                              Material(E=1e6, nu=0.3, rho=1000.0))
    return model, ModalBasis.compute(model, n_modes=10)


def _F(model, point, direction):
    d = np.asarray(direction, float)
    return Load.build(model, PointForce(point), d / np.linalg.norm(d),
                      PiecewiseLinear(T, G1)).F


def _v0(model):
    return np.tile([0.1, -0.2, 0.05], model.n_dofs // 3)


def test_one_column_equals_load(free):
    model, basis = free
    F = _F(model, (0.5, 0.25, 0.15), (1.0, 0.6, -0.4))
    load = Load(F, PiecewiseLinear(T, G1))
    multi = ForceHistories(F[:, None], T, G1[None])
    b0 = cons.balance(model, basis, load, modal_response(basis, load, TIMES, v0=_v0(model),
                                                         model=model))
    b1 = cons.balance(model, basis, multi, modal_response(basis, multi, TIMES, v0=_v0(model),
                                                          model=model))
    assert b0.ok and b1.ok
    assert b1.t_start == b0.t_start and b1.t_end == b0.t_end
    np.testing.assert_allclose(b1.applied, b0.applied, rtol=1e-13, atol=1e-15)
    for name in ("energy", "energy_nodal", "momentum", "momentum_nodal"):
        np.testing.assert_allclose(getattr(b1, name), getattr(b0, name), rtol=1e-11,
                                   atol=1e-12 * np.abs(getattr(b0, name)).max())
    np.testing.assert_allclose(b1.energy_before, b0.energy_before, rtol=1e-14)
    np.testing.assert_allclose([b1.work.modal, b1.work.nodal], [b0.work.modal, b0.work.nodal],
                               rtol=1e-11)
    np.testing.assert_allclose(b1.work.per_mode, b0.work.per_mode, rtol=1e-9,
                               atol=1e-12 * abs(b0.work.modal))
    assert b1.work.n_points == b0.work.n_points
    assert abs(b0.work.modal) > 1e-3 * b0.energy_scale  # the load does work


def test_two_columns_balance(free):
    model, basis = free
    F = np.column_stack([_F(model, (0.5, 0.25, 0.15), (1.0, 0.6, -0.4)),
                         _F(model, (0.1, 0.05, 0.2), (-0.3, 1.0, 0.5))])
    load = ForceHistories(F, T, np.vstack([G1, G2]))
    r = modal_response(basis, load, TIMES, v0=_v0(model), model=model)
    b = cons.balance(model, basis, load, r)
    assert b.ok, b.summary()
    # applied impulse: R^T (F int f dt), both histories
    J = 0.5 * (np.vstack([G1, G2])[:, 1:] + np.vstack([G1, G2])[:, :-1]) @ np.diff(T)
    R = model.rigid_modes()
    np.testing.assert_allclose(b.applied, np.concatenate([R[:, :3].T @ (F @ J),
                                                          R[:, 3:].T @ (F @ J)]), rtol=1e-13)
    assert np.linalg.norm(b.applied[:3]) > 0.05  # ~0.078 N s
    change = b.momentum - b.momentum_before[:, None]
    np.testing.assert_allclose(change, np.repeat(b.applied[:, None], b.t.size, axis=1),
                               rtol=0, atol=1e-11 * b.momentum_scale * 10)
    np.testing.assert_allclose(b.energy, b.energy_before + b.work.modal,
                               rtol=0, atol=1e-11 * b.energy_scale)
    assert abs(b.work.modal - b.work.nodal) <= 1e-12 * b.energy_scale
    # the work is not the one of either column alone
    w1 = cons.applied_work(basis, ForceHistories(F[:, :1], T, G1[None]), r).modal
    assert abs(b.work.modal - w1) > 1e-3 * b.energy_scale


def test_planted_error_reported(free):
    model, basis = free
    F = np.column_stack([_F(model, (0.5, 0.25, 0.15), (1.0, 0.6, -0.4)),
                         _F(model, (0.1, 0.05, 0.2), (-0.3, 1.0, 0.5))])
    load = ForceHistories(F, T, np.vstack([G1, G2]))
    other = ForceHistories(F, T, np.vstack([G1, 2.0 * G2]))
    r_other = modal_response(basis, other, TIMES, v0=_v0(model), model=model)
    b = cons.balance(model, basis, load, r_other)
    assert not b.ok
    assert not (b.ok_momentum and b.ok_work)
    # a response computed for a Load, checked against a ForceHistories
    single = Load(F[:, 0], PiecewiseLinear(T, G1))
    r_load = modal_response(basis, single, TIMES, v0=_v0(model), model=model)
    with pytest.raises(ValueError, match="ForceHistories"):
        cons.balance(model, basis, ForceHistories(F[:, :1], T, G1[None]), r_load)
    with pytest.raises(ValueError, match="rows"):
        cons.balance(model, basis, ForceHistories(F[:-3], T, np.vstack([G1, G2])), r_other)
