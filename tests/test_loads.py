"""Tests of `modalsuper.loads`: histories, interpolants, spatial parts, the wall impact."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from modalsuper import tolerances as tol
from modalsuper.fem.model import FEModel, Material
from modalsuper.geometry.body import Body
from modalsuper.geometry.structured import box_mesh
from modalsuper.loads import (SHAPES, HalfSine, Haversine, Hertz, Load, NodeSetForce,
                              OutsideBodyError, PatchTraction, PiecewiseLinear, PointForce,
                              Rectangle, Tabulated, Triangle, WallImpact, direction_vector,
                              history)

PULSES = (Rectangle, HalfSine, Hertz, Haversine, Triangle)
MAT = Material(E=1e7, nu=0.3, rho=1000.0)


# -- histories ----------------------------------------------------------------------------
@pytest.mark.parametrize("cls", PULSES)
def test_impulse_is_exact(cls):
    g = cls(start=0.25, duration=3e-3, peak=7.0)
    num, err = quad(lambda t: float(g.value(t)), g.start, g.end, epsabs=0, epsrel=1e-13,
                    limit=200)
    assert abs(g.impulse - num) <= 1e-12 * abs(num)
    h = cls(start=0.25, duration=3e-3, impulse=g.impulse)
    assert math.isclose(h.peak, 7.0, rel_tol=1e-15)


@pytest.mark.parametrize("cls", PULSES)
def test_interpolant_error_below_its_bound(cls):
    g = cls(start=0.1, duration=1e-3, impulse=-2.0)
    pl = g.piecewise_linear()
    assert pl.max_error <= tol.PL_MAX_ERROR
    t = np.linspace(g.start - 1e-5, g.end + 1e-5, 400_001)
    measured = np.abs(g.value(t) - pl.value(t)).max() / abs(g.peak)
    assert measured <= pl.max_error + 4e-15  # rounding of the two evaluations
    assert pl.impulse_error <= 1e-14 and abs(pl.impulse - g.impulse) <= 1e-14 * 2.0
    if cls in (Rectangle, Triangle):
        assert pl.max_error == 0.0 and pl.n_segments <= 2
    loose = g.piecewise_linear(max_error=1e-3)
    assert loose.max_error <= 1e-3 and loose.n_segments <= pl.n_segments


@pytest.mark.parametrize("cls", (HalfSine, Hertz, Haversine))
def test_uniform_interpolant_reports_its_error(cls):
    g = cls(start=0.0, duration=1.0, peak=1.0)
    pl = g.piecewise_linear(n_segments=37)
    assert pl.n_segments == 37
    t = np.linspace(0.0, 1.0, 300_001)
    measured = np.abs(g.value(t) - pl.value(t)).max()
    assert measured <= pl.max_error + 1e-15
    assert pl.max_error <= 1.01 * measured + 1e-15  # the report is the true error
    assert abs(pl.impulse - g.impulse) <= 1e-15


def test_right_continuity_and_support():
    g = Rectangle(start=1.0, duration=2.0, peak=3.0)
    assert g.value(1.0) == 3.0 and g.value(3.0) == 0.0 and g.value(0.999) == 0.0
    pl = g.piecewise_linear()
    assert pl.value(1.0) == 3.0 and pl.value(3.0) == 0.0 and pl.value(2.9) == 3.0


def test_pulse_validation():
    with pytest.raises(TypeError, match="exactly one of impulse"):
        HalfSine(0.0, 1.0)
    with pytest.raises(ValueError, match=r"duration must be > 0 s, got -1"):
        HalfSine(0.0, -1.0, peak=1.0)
    with pytest.raises(ValueError, match="start must be finite"):
        HalfSine(float("inf"), 1.0, peak=1.0)
    with pytest.raises(ValueError, match="disagree"):
        HalfSine(0.0, 1.0, peak=1.0, impulse=5.0)
    with pytest.raises(ValueError, match="shape must be one of"):
        history("square", 0.0, 1.0, peak=1.0)
    with pytest.raises(ValueError, match="n_segments must be a positive integer, got 0"):
        HalfSine(0.0, 1.0, peak=1.0).piecewise_linear(n_segments=0)
    with pytest.raises(TypeError, match="at most one"):
        HalfSine(0.0, 1.0, peak=1.0).piecewise_linear(max_error=1e-3, n_segments=3)
    # replace that keeps duration is consistent, shifted/scaled work
    g = HalfSine(0.0, 1.0, peak=2.0)
    assert g.shifted(0.5).start == 0.5 and g.scaled(-2.0).peak == -4.0
    assert history("hertz", 0.0, 1.0, impulse=1.0).impulse == 1.0


def test_tabulated_and_jumps():
    g = Tabulated([0.0, 1.0, 1.0, 3.0], [0.0, 2.0, 4.0, 0.0])
    assert g.impulse == 1.0 + 4.0 and g.peak == 4.0
    assert g.value(1.0) == 4.0 and g.value(0.5) == 1.0 and g.value(3.0) == 0.0
    assert g.start == 0.0 and g.duration == 3.0
    s = Tabulated([0.0, 1.0, 1.0, 3.0], [0.0, 2.0, 4.0, 0.0], impulse=10.0)
    assert math.isclose(s.impulse, 10.0) and math.isclose(s.peak, 8.0)
    assert g.piecewise_linear().impulse_error == 0.0
    with pytest.raises(ValueError, match=r"times must be non-decreasing, but times\[2\]=0.5"):
        Tabulated([0.0, 1.0, 0.5], [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="three equal consecutive times"):
        Tabulated([0.0, 1.0, 1.0, 1.0, 2.0], [1.0, 2.0, 3.0, 4.0, 5.0])
    with pytest.raises(ValueError, match="values must be finite"):
        Tabulated([0.0, 1.0], [1.0, float("nan")])
    with pytest.raises(ValueError, match="same length"):
        Tabulated([0.0, 1.0], [1.0])
    with pytest.raises(ValueError, match="spans no time"):
        PiecewiseLinear([1.0, 1.0], [1.0, 2.0])


# -- geometry -----------------------------------------------------------------------------------
def _curved_box():
    """A P2 box whose edge nodes are moved off the edge midpoints (curved cells)."""
    body = box_mesh(1.0, 0.6, 0.5, n=(3, 2, 2), order=2)
    X = body.points.copy()
    rng = np.random.default_rng(0)
    edge_nodes = np.unique(body.cells[:, 4:])
    X[edge_nodes] += 0.02 * rng.uniform(-1, 1, (edge_nodes.size, 3))
    return Body(X, body.cells, node_sets={"end": np.flatnonzero(body.points[:, 0] == 0.0)})


@pytest.mark.parametrize("order", [1, 2, "curved"])
def test_point_force_is_consistent(order):
    body = _curved_box() if order == "curved" else box_mesh(1.0, 0.6, 0.5, n=(3, 2, 2),
                                                            order=order)
    rng = np.random.default_rng(1)
    d = direction_vector(rng.standard_normal(3))
    o = np.array([0.3, -1.0, 2.0])
    for x in rng.uniform([0.05, 0.05, 0.05], [0.95, 0.55, 0.45], (5, 3)):
        F = PointForce(x).force_vector(body, d).reshape(-1, 3)
        assert np.allclose(F.sum(axis=0), d, atol=1e-14)
        moment = np.cross(body.points - o, F).sum(axis=0)
        assert np.allclose(moment, np.cross(x - o, d), atol=1e-13)
        assert np.count_nonzero(np.abs(F).sum(axis=1)) <= body.cells.shape[1]


def test_point_force_is_the_transpose_of_the_interpolation_rows():
    from modalsuper.geometry.locate import interpolation_matrix

    body = _curved_box()
    x = np.array([0.41, 0.33, 0.12])
    d = direction_vector((1.0, -2.0, 0.5))
    A = interpolation_matrix(body, x[None])
    assert np.allclose(PointForce(x).force_vector(body, d), A.T @ d, rtol=0, atol=1e-15)


def test_point_outside_is_an_error_with_its_distance():
    body = box_mesh(1.0, 1.0, 1.0, n=2, order=2)
    with pytest.raises(OutsideBodyError, match=r"outside the body: .* 0.25 m from the surface"):
        PointForce((1.25, 0.5, 0.5)).weights(body)
    with pytest.raises(ValueError, match="3 finite coordinates"):
        PointForce((0.0, 1.0))


def test_direction_validation():
    with pytest.raises(ValueError, match="non-zero"):
        direction_vector((0, 0, 0))
    with pytest.raises(ValueError, match="3 finite numbers"):
        direction_vector((1, np.nan, 0))


def _bar(order=2):
    body = box_mesh(1.0, 0.2, 0.3, n=(4, 2, 2), order=order)
    return body.with_node_sets(wall_patch=np.flatnonzero(body.points[:, 0] == 0.0))


@pytest.mark.parametrize("order", [1, 2])
def test_patch_traction(order):
    body = _bar(order)
    pt = PatchTraction("wall_patch")
    assert math.isclose(pt.area(body), 0.2 * 0.3, rel_tol=1e-14)
    F = pt.force_vector(body, (1, 0, 0)).reshape(-1, 3)
    assert np.allclose(F.sum(axis=0), [1, 0, 0], atol=1e-15)
    assert np.all(F[body.points[:, 0] > 0] == 0)
    # uniform traction: resultant through the centroid of the face
    c = np.array([0.0, 0.1, 0.15])
    assert np.allclose(np.cross(body.points - c, F).sum(axis=0), 0, atol=1e-15)
    if order == 2:  # consistent loads of flat 6-node faces: corners carry nothing
        corners = np.unique(body.cells[:, :4])
        on = body.node_sets["wall_patch"]
        assert np.allclose(F[np.intersect1d(corners, on), 0], 0, atol=1e-16)


def test_patch_traction_on_a_curved_patch_sums_to_one():
    body = _curved_box()
    F = PatchTraction("end").force_vector(body, (0, 0, 1)).reshape(-1, 3)
    assert np.allclose(F.sum(axis=0), [0, 0, 1], atol=1e-14)


def test_node_set_force():
    body = _bar(2)
    face = body.node_sets["wall_patch"]
    w = NodeSetForce("wall_patch").weights(body)
    assert math.isclose(w.sum(), 1.0, rel_tol=1e-14)
    assert np.all(w[np.setdiff1d(np.arange(body.n_points), face)] == 0)
    # symmetric set on a symmetric face: resultant at the face centre
    assert np.allclose(w @ body.points, [0.0, 0.1, 0.15], atol=1e-14)
    assert np.allclose(NodeSetForce(face).weights(body), w)
    corners = np.intersect1d(np.unique(body.cells[:, :4]), face)
    with pytest.raises(ValueError, match="no surface weight"):
        NodeSetForce(corners[:1]).weights(body)
    with pytest.raises(KeyError, match="no node set 'nope'"):
        NodeSetForce("nope").weights(body)
    with pytest.raises(ValueError, match="node indices must be in"):
        NodeSetForce([10**6]).weights(body)


def test_load_build_and_validation():
    body = _bar(2)
    g = HalfSine(0.0, 1e-3, impulse=1.0)
    load = Load.build(body, PatchTraction(), (2, 0, 0), g)
    assert load.n_dofs == 3 * body.n_points and math.isclose(load.F.sum(), 1.0)
    assert np.allclose(load.value(5e-4), load.F * g.value(5e-4))
    assert load.scaled(2.0).history.impulse == 2.0
    assert load.shifted(1.0).history.start == 1.0
    with pytest.raises(TypeError, match="history must be"):
        Load(load.F, "half-sine")
    with pytest.raises(ValueError, match="finite 1-D"):
        Load(np.full(3, np.inf), g)


# -- wall impact -------------------------------------------------------------------------------
def test_wall_impact_build():
    model = FEModel.from_body(_bar(2), MAT)
    wi = WallImpact(speed=2.0, restitution=0.5)
    load, v0 = wi.build(model)
    m = model.total_mass
    assert math.isclose(load.history.impulse, 1.5 * m * 2.0, rel_tol=1e-15)
    assert math.isclose(load.history.duration, 2 * 1.0 / MAT.c_bar, rel_tol=1e-15)
    assert isinstance(load.history, SHAPES["half-sine"])
    assert np.allclose(load.F.reshape(-1, 3).sum(axis=0), [1, 0, 0])
    assert np.all(v0[0::3] == -2.0) and not v0[1::3].any() and not v0[2::3].any()
    load2, _ = WallImpact(1.0, duration=1e-3, shape="hertz").build(model)
    assert isinstance(load2.history, Hertz) and load2.history.duration == 1e-3


def test_wall_impact_validation():
    with pytest.raises(ValueError, match=r"speed must be > 0 m/s, got -1"):
        WallImpact(-1.0)
    with pytest.raises(ValueError, match=r"restitution must be in \[0, 1\], got 1.5"):
        WallImpact(1.0, restitution=1.5)
    with pytest.raises(ValueError, match="shape must be one of"):
        WallImpact(1.0, shape="square")
    with pytest.raises(ValueError, match="duration must be > 0"):
        WallImpact(1.0, duration=0.0)
    model = FEModel.from_body(box_mesh(1.0, 0.2, 0.2, n=1, order=1), MAT)
    with pytest.raises(KeyError, match="'wall_patch' is not a node set"):
        WallImpact(1.0).build(model)
