"""`wall_return`: the first return of a tumbling body to the wall.

Oracles: the rigid support function of a box (its lowest corner) solved with
brentq, and, with vibration, the gaps of every boundary node evaluated
independently through `FloatingResponse.at` on a fine grid.
"""

import numpy as np
import pytest
from scipy.optimize import brentq

from modalsuper.contact import RigidWall
from modalsuper.errors import InputError, InputTypeError
from modalsuper.fem.model import FEModel, Material
from modalsuper.floating import floating_response
from modalsuper.floating.recontact import WallReturn, wall_return
from modalsuper.geometry.structured import box_mesh
from modalsuper.geometry.validate import boundary_nodes
from modalsuper.modal.basis import ModalBasis

A, B = 0.2, 1.0  # box A (x, toward the wall) x B (y) x A (z)


@pytest.fixture(scope="module")
def box():
    model = FEModel.from_body(box_mesh(A, B, A, n=(1, 4, 1), order=2),
                              Material(E=1e7, nu=0.3, rho=1000.0))
    return model, ModalBasis.compute(model, n_modes=6)


def _rigid_gap(gap, speed, spin):
    """Gap of the lowest corner of the box receding at `speed` and spinning about z."""
    return lambda t: (gap + A / 2 + speed * t
                      - (A / 2 * np.cos(spin * t) + B / 2 * np.abs(np.sin(spin * t))))


@pytest.mark.parametrize("gap, speed, spin", [(0.1, 0.05, 1.0), (0.02, 0.3, 2.0),
                                              (0.3, 0.01, 0.5)])
def test_rigid_return_time_against_the_support_function(box, gap, speed, spin):
    model, basis = box
    fr = floating_response(basis, model, v0=model.rigid_modes() @ [speed, 0, 0, 0, 0, spin])
    back = wall_return(fr, RigidWall(0.1, gap=gap), t_end=20.0)
    g = _rigid_gap(gap, speed, spin)
    t_ref = brentq(g, 0.0, np.pi / (2 * spin))
    assert back.time == pytest.approx(t_ref, abs=1e-8)
    assert back.time == pytest.approx(brentq(lambda t: g(t) - back.tolerance, 0.0, t_ref),
                                      abs=1e-9)  # the bisection width tolerance / V (V > 1 m/s)
    # the node is a corner of the box's long side, at the wall
    X = model.body.points[back.node]
    assert abs(X[1] - (0.0 if spin > 0 else B)) < 1e-12 or abs(X[1] - B) < 1e-12
    assert abs(back.min_gap) <= 2 * back.tolerance


def test_a_grazing_return_is_not_stepped_over(box):
    # choose the speed so that the gap dips below zero by only 1e-6 m, for a few ms
    model, basis = box
    gap, spin = 0.1, 1.0
    t_min = lambda v: brentq(lambda t: v - (-A / 2 * spin * np.sin(spin * t)  # noqa: E731
                                            + B / 2 * spin * np.cos(spin * t)), 0.0, 1.5)
    depth = lambda v: _rigid_gap(gap, v, spin)(t_min(v))  # noqa: E731
    v = brentq(lambda v: depth(v) + 1e-6, 0.1, 0.45)
    fr = floating_response(basis, model, v0=model.rigid_modes() @ [v, 0, 0, 0, 0, spin])
    back = wall_return(fr, RigidWall(0.1, gap=gap), t_end=20.0)
    g = _rigid_gap(gap, v, spin)
    # the touch is a gap of `tolerance`: at this shallow slope 1e-6 s before the zero of g
    assert back.time == pytest.approx(brentq(lambda t: g(t) - back.tolerance, 0.0, t_min(v)),
                                      abs=1e-8)
    # a body that just misses (by 1e-6 m) does not return
    v2 = brentq(lambda v: depth(v) - 1e-6, 0.1, 0.45)
    fr2 = floating_response(basis, model, v0=model.rigid_modes() @ [v2, 0, 0, 0, 0, spin])
    miss = wall_return(fr2, RigidWall(0.1, gap=gap), t_end=20.0)
    assert miss.time is None and 0 < miss.min_gap < 2e-6
    assert "no boundary node returns" in miss.note


def test_no_return_when_receding_without_spin(box):
    model, basis = box
    fr = floating_response(basis, model, v0=model.rigid_modes() @ [0.1, 0, 0, 0, 0, 0])
    back = wall_return(fr, RigidWall(0.1, gap=0.0), t_end=1e3)
    assert back.time is None and back.node is None
    assert back.t_lift_off > 0.0 and back.n_evaluations < 200  # geometric steps as it recedes
    assert back.to_dict()["time"] is None


def test_a_corner_driven_into_the_wall_at_the_start_is_a_return(box):
    # in contact at t = 0 (gap 0) while a corner moves into the wall: it returns at once
    model, basis = box
    fr = floating_response(basis, model, v0=model.rigid_modes() @ [0.01, 0, 0, 0, 0, 1.0])
    back = wall_return(fr, RigidWall(0.1, gap=0.0), t_end=5.0)
    assert back.time is not None and back.time < 1e-6


def test_with_vibration_against_the_independent_field(box):
    model, basis = box
    rng = np.random.default_rng(3)
    v0 = (model.rigid_modes() @ [0.05, 0, 0, 0, 0, 1.0]
          + 0.02 * basis.phi @ rng.standard_normal(basis.n_modes))  # the modes ring
    fr = floating_response(basis, model, v0=v0)
    wall = RigidWall(0.1, gap=0.1)
    back = wall_return(fr, wall, t_end=10.0)
    nb = boundary_nodes(model.body.cells)
    d = wall.plane_offset(model.body, nb)
    X = model.body.points[nb]
    t = np.linspace(fr.t_start, back.time + 0.01, 3001)
    g = ((X[:, :, None] + fr.at(X, t)) * wall.normal[None, :, None]).sum(axis=1) - d
    g_min = g.min(axis=0)
    first = t[np.argmax(g_min <= 0)]
    assert np.all(g_min[t < back.time - 1e-6] > 0)
    assert abs(first - back.time) <= np.diff(t)[0]
    # the vibration moves the return: the rigid-only time differs
    t_rigid = brentq(_rigid_gap(0.1, 0.05, 1.0), 0.0, np.pi / 2)
    assert abs(back.time - t_rigid) > 1e-6


@pytest.mark.parametrize("kwargs, error, match", [
    (dict(t_end=0.0), InputError, "t_end must be after"),
    (dict(t_end=float("nan")), InputError, "t_end"),
    (dict(t_end=1.0, wall="wall"), InputTypeError, "wall must be a RigidWall"),
    (dict(t_end=1.0, fr=3), InputTypeError, "fr must be a FloatingResponse"),
])
def test_bad_inputs(box, kwargs, error, match):
    model, basis = box
    fr = floating_response(basis, model, v0=model.rigid_modes() @ [0.05, 0, 0, 0, 0, 1.0])
    args = dict(fr=fr, wall=RigidWall(0.1))
    args.update(kwargs)
    with pytest.raises(error, match=match):
        wall_return(args.pop("fr"), args.pop("wall"), **args)


def test_wall_return_is_frozen_record():
    r = WallReturn(1.0, 3, 0.0, 2.0, 0.0, 1e-9, 10)
    assert "node 3 returns to the wall at t = 1 s" in r.note
    with pytest.raises(AttributeError):
        r.time = 2.0
