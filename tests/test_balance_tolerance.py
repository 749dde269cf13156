"""`balance` tolerances that know the arithmetic (issue 16, item 6).

Four correct responses that the fixed 1e-12 tolerances called FAIL: times 1e6 s and 1e8 s after
the pulse (the rigid drift swamps the nodal fields' rounding), a 1e-4 m thick plate and a sliver
cell (|K| entrywise much larger than K's action on the fields). Oracle: the modal route (a sum of
squares, exact to a few ulps at any time) and the fixed tolerance of the old check, which each
case exceeds (so the case is a real reproduction); the new tolerance (base + a-posteriori rounding
bound, `modalsuper.conservation.rounding`) must pass them, and a response really wrong by 1e-6
(relative; elastic coordinates or a rigid velocity) must still FAIL at each setting.
"""

from dataclasses import replace

import numpy as np
import pytest

from modalsuper import conservation as cons
from modalsuper import tolerances as tol
from modalsuper.conservation.rounding import nodal_rounding, rounding_unit
from modalsuper.fem.model import FEModel, Material
from modalsuper.geometry import Body
from modalsuper.geometry.body import TET10_EDGES
from modalsuper.geometry.structured import box_mesh
from modalsuper.loads import HalfSine, Load, PointForce
from modalsuper.modal.basis import ModalBasis
from modalsuper.response.modal import modal_response

MAT = Material(E=1.0e6, nu=0.3, rho=1000.0)
DIRECTION = np.array([1.0, 0.6, -0.4]) / np.linalg.norm([1.0, 0.6, -0.4])
N_MODES = 30


def _bar():
    return box_mesh(1.0, 0.3, 0.2, n=(3, 1, 1), order=2)


def _plate():
    return box_mesh(0.01, 0.01, 1e-4, n=(3, 3, 1), order=2)


def _sliver():
    """The bar with the grid vertex (1/3, 0, 0) moved to x = 1e-5: the cells of the first
    hexahedron that hold it become slivers; edge nodes stay at the edge midpoints."""
    body = _bar()
    p = body.points.copy()
    (i,) = np.flatnonzero((np.abs(p[:, 0] - 1 / 3) < 1e-12) & (p[:, 1] == 0) & (p[:, 2] == 0))
    p[i, 0] = 1e-5
    c = body.cells
    p[c[:, 4:]] = 0.5 * (p[c[:, TET10_EDGES[:, 0]]] + p[c[:, TET10_EDGES[:, 1]]])
    return Body(p, c)


#: name -> (body, point of the force, pulse duration s, checked times after t = 0, s)
CASES = {
    "t = 1e6 s": (_bar, (0.8, 0.22, 0.13), 0.02, [0.03, 1.0, 1e6 / 3, 1e6]),
    "t = 1e8 s": (_bar, (0.8, 0.22, 0.13), 0.02, [0.03, 1.0, 1e8 / 3, 1e8]),
    "1e-4 m plate": (_plate, (0.008, 0.0062, 0.6e-4), 2e-4, [3e-4, 2e-3, 2e-2]),
    "sliver cell": (_sliver, (0.8, 0.22, 0.13), 0.02, [0.03, 0.2, 2.0]),
}


@pytest.fixture(scope="module", params=list(CASES))
def case(request):
    make, point, duration, times = CASES[request.param]
    model = FEModel.from_body(make(), MAT)
    basis = ModalBasis.compute(model, n_modes=N_MODES)
    load = Load.build(model, PointForce(point), DIRECTION,
                      HalfSine(start=0.0, duration=duration, impulse=1.0))
    r = modal_response(basis, load, np.array([0.0] + times))
    return request.param, model, basis, load, r


def test_correct_response_passes_where_the_fixed_tolerance_failed(case):
    name, model, basis, load, r = case
    b = cons.balance(model, basis, load, r)
    # a real reproduction: the old fixed tolerance calls the nodal route's rounding a FAIL
    assert b.energy_drift > tol.BALANCE_ENERGY_RTOL or b.route_error > tol.BALANCE_ROUTE_RTOL, (
        name, b.energy_drift, b.route_error)
    assert b.ok, (name, b.summary())
    # the modal route is exact to a few ulps at every setting: it alone keeps the fixed size
    parts = b.bound_parts
    assert parts["drift_modal"] <= tol.BALANCE_ENERGY_RTOL
    assert b.tolerances["energy_modal"] <= 1.1 * tol.BALANCE_ENERGY_RTOL
    # the nodal route's error lies within its bound, and the bound is not vacuous
    assert parts["drift_nodal"] <= b.tolerances["energy_nodal"]
    assert b.tolerances["energy_nodal"] < 1e-3
    # the text output names the tolerance used and its parts
    text = b.summary()
    assert "tolerance = base 1e-12 + arithmetic bound" in text and "FAIL" not in text
    assert f"({r.omega_all.size} modes)" in text


def _scaled(r, name, rows, factor):
    a = np.array(getattr(r, name))
    a[rows, -1] *= factor
    return replace(r, **{name: a})


def test_a_response_wrong_by_1e_6_still_fails(case):
    name, model, basis, load, r = case
    elastic = np.arange(basis.n_rigid, r.q.shape[0])
    bad_q = cons.balance(model, basis, load, _scaled(r, "q", elastic, 1 + 1e-6))
    assert not bad_q.ok_energy and not bad_q.ok, (name, bad_q.summary())
    bad_v = cons.balance(model, basis, load, _scaled(r, "qd", [1], 1 + 1e-6))  # rigid y
    assert not bad_v.ok_momentum and not bad_v.ok, (name, bad_v.summary())


def test_the_nodal_bound_grows_with_the_rigid_drift():
    """The part of the bound that carries the long times: proportional to the rigid
    coefficients once they dominate (the fields' rounding is a few ulps of the drift)."""
    model = FEModel.from_body(_bar(), MAT)
    basis = ModalBasis.compute(model, n_modes=10)
    n = basis.n_rigid + basis.n_modes
    c = np.zeros((n, 2))
    c[6:, :] = 1e-3
    c[0, 0], c[0, 1] = 1e3, 1e5
    out = nodal_rounding(model, basis.phi0, basis.phi, c, np.zeros_like(c))
    assert 50 < out["fields"][1] / out["fields"][0] < 200
    assert out["mass"][1] == 0.0 and np.all(out["energy"] >= out["fields"])
    assert rounding_unit(400) == pytest.approx(2 * rounding_unit(100))
