"""Property tests (hypothesis): the closed form is linear and time-shift invariant for any
modes, breakpoints and forces; `save` / `load_mesh` round-trip any body in every format.

Examples are drawn deterministically (``derandomize=True``) and nothing is written to a
hypothesis database, so the default run is reproducible and leaves no files behind.
"""

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from modalsuper.geometry.io import load_mesh, save  # noqa: E402
from modalsuper.geometry.structured import box_mesh  # noqa: E402
from modalsuper.loads import Load, Tabulated  # noqa: E402
from modalsuper.modal.basis import ModalBasis  # noqa: E402
from modalsuper.response.modal import modal_response  # noqa: E402

SETTINGS = dict(deadline=None, database=None, derandomize=True,
                suppress_health_check=[hypothesis.HealthCheck.too_slow])


# -- the closed form ------------------------------------------------------------------------
@st.composite
def systems(draw):
    """A basis of 1 rigid + 1..4 elastic modes (phi = identity, so p = F) and two forces on
    one set of breakpoints (jumps allowed: a repeated time)."""
    n = draw(st.integers(1, 4))
    omega = np.array(draw(st.lists(st.floats(1e-3, 3e3), min_size=n, max_size=n)))
    n_dofs = n + 1
    basis = ModalBasis(omega=omega, phi=np.eye(n_dofs)[:, 1:], phi0=np.eye(n_dofs)[:, :1],
                       rigid_labels=("x",), mode_numbers=np.arange(1, n + 1))
    k = draw(st.integers(2, 6))
    start = draw(st.floats(0.0, 1.0, allow_subnormal=False))
    steps = draw(st.lists(st.sampled_from([0.0, 1e-3, 0.01, 0.05, 0.2]), min_size=k - 1,
                          max_size=k - 1)
                 .filter(lambda s: sum(s) > 0 and all(a or b for a, b in zip(s, s[1:]))))
    tb = start + np.concatenate([[0.0], np.cumsum(steps)])
    values = st.lists(st.floats(-10.0, 10.0), min_size=k, max_size=k)
    f1, f2 = np.array(draw(values)), np.array(draw(values))
    F1 = np.array(draw(st.lists(st.floats(-2.0, 2.0), min_size=n_dofs, max_size=n_dofs)))
    F2 = np.array(draw(st.lists(st.floats(-2.0, 2.0), min_size=n_dofs, max_size=n_dofs)))
    # output times off the breakpoints (at a jump, a time shift's rounding could pick the
    # other side of it)
    t = np.sort(np.array(draw(st.lists(st.floats(0.0, 5.0), min_size=1, max_size=6)
                              .filter(lambda ts: min(abs(x - y) for x in ts for y in tb)
                                      > 1e-9))))
    return basis, tb, f1, f2, F1, F2, t


def _all(r):
    return np.concatenate([r.q, r.qd, r.qdd])


def _close(a, b, rtol):
    scale = max(np.abs(a).max(), np.abs(b).max(), 1e-300)
    return np.abs(a - b).max() <= rtol * scale


@settings(max_examples=40, **SETTINGS)
@given(systems(), st.floats(-3.0, 3.0), st.floats(-3.0, 3.0))
def test_closed_form_is_linear_in_the_load(system, a, b):
    basis, tb, f1, f2, F1, F2, t = system
    r1 = modal_response(basis, Load(F1, Tabulated(tb, f1)), t)
    r2 = modal_response(basis, Load(F2, Tabulated(tb, f2)), t)
    # linear in the history ...
    scaled = modal_response(basis, Load(F1, Tabulated(tb, a * f1)), t)
    assert _close(_all(scaled), a * _all(r1), 1e-12)
    # ... and in the distribution: a F1 + b F2 under one history
    r12 = modal_response(basis, Load(a * F1 + b * F2, Tabulated(tb, f1)), t)
    r1b = modal_response(basis, Load(F2, Tabulated(tb, f1)), t)
    assert _close(_all(r12), a * _all(r1) + b * _all(r1b), 1e-10)
    # initial conditions superpose with the load
    n = basis.omega.size + 1
    q0, v0 = np.linspace(-1, 1, n) * a, np.linspace(1, -1, n) * b
    ric = modal_response(basis, None, t, q_init=q0, qd_init=v0)
    rall = modal_response(basis, Load(F2, Tabulated(tb, f2)), t, q_init=q0, qd_init=v0)
    assert _close(_all(rall), _all(r2) + _all(ric), 1e-10)


@settings(max_examples=40, **SETTINGS)
@given(systems(), st.sampled_from([0.125, 0.5, 1.0, 3.0, 0.3, 1.7]))
def test_closed_form_is_time_shift_invariant(system, shift):
    """From rest, a load shifted by s seen at t + s is the load seen at t (rigid part too)."""
    basis, tb, f1, _, F1, _, t = system
    g = Tabulated(tb, f1)
    r0 = modal_response(basis, Load(F1, g), t)
    r1 = modal_response(basis, Load(F1, g.shifted(shift)), t + shift)
    # the shifted times are rounded: a phase error of omega * ulp(t + shift) at most
    assert _close(_all(r1), _all(r0), 1e-9)


# -- mesh round trips -------------------------------------------------------------------------
FORMATS = [("m.msh", {}), ("m22.msh", {"msh_version": "2.2"}),
           ("m22b.msh", {"msh_version": "2.2", "binary": True}), ("m.vtu", {}), ("m.inp", {}),
           ("m.xdmf", {})]


@st.composite
def bodies(draw):
    order = draw(st.sampled_from([1, 2]))
    n = tuple(draw(st.lists(st.integers(1, 2), min_size=3, max_size=3)))
    size = draw(st.lists(st.floats(0.05, 20.0), min_size=3, max_size=3))
    origin = draw(st.lists(st.floats(-1e3, 1e3), min_size=3, max_size=3))
    body = box_mesh(*size, n=n, order=order, origin=origin)
    # move every node a little (arbitrary float bits, orientation kept)
    jitter = draw(st.floats(0.0, 0.02)) * min(s / k for s, k in zip(size, n))
    rng = np.random.default_rng(draw(st.integers(0, 2**31)))
    points = body.points + jitter * rng.uniform(-1, 1, body.points.shape)
    n_reg = draw(st.integers(0, 3))
    labels = rng.integers(0, max(n_reg, 1), body.n_cells)
    regions = {f"r{k}": np.flatnonzero(labels == k) for k in range(n_reg)}
    regions = {k: v for k, v in regions.items() if v.size}
    lo, hi = points.min(axis=0), points.max(axis=0)
    landmarks = {f"l{k}": lo + rng.random(3) * (hi - lo) for k in range(draw(st.integers(0, 2)))}
    node_sets = {f"s{k}": rng.choice(body.n_points, draw(st.integers(1, 5)), replace=False)
                 for k in range(draw(st.integers(0, 2)))}
    return type(body)(points, body.cells, regions, landmarks, node_sets)


@settings(max_examples=30, **SETTINGS)
@given(bodies(), st.sampled_from(FORMATS))
def test_save_load_mesh_round_trip(tmp_path_factory, body, fmt):
    name, kwargs = fmt
    path = save(body, tmp_path_factory.mktemp("rt") / name, **kwargs)
    r = load_mesh(path)
    np.testing.assert_array_equal(r.points, body.points)
    np.testing.assert_array_equal(r.cells, body.cells)
    assert r.order == body.order
    assert set(r.regions) == set(body.regions)
    for k, v in body.regions.items():
        np.testing.assert_array_equal(r.regions[k], v)
    assert set(r.landmarks) == set(body.landmarks) and set(r.node_sets) == set(body.node_sets)
    for k, v in body.landmarks.items():
        np.testing.assert_array_equal(r.landmarks[k], v)
    for k, v in body.node_sets.items():
        np.testing.assert_array_equal(r.node_sets[k], v)
