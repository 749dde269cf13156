"""The coupled floating frame against an independent code: Exudyn's ObjectFFRFreducedOrder.

A free P2 bar 1 x 0.1 x 0.05 m (E = 5 MPa, rho = 1000 kg/m^3, 6 elastic
modes, omega_1 = 23 rad/s) spinning about its long axis at a tenth of its first
frequency, with a small transverse spin, and hit at a corner by a 1 ms pulse
(the vibration then carries a good share of the angular momentum about the
low-inertia axis). Exudyn (tests/oracles/exudyn_ffrf.py) builds its reduced
FFRF body from the same M, K, nodes and modes and the same initial state, and
integrates its own equations (C++, rotation-vector Lie group node, DOPRI5 at
rtol 1e-10); modalsuper's coupled model is DOP853 at rtol 1e-10. Over 1 s:

- coupled vs Exudyn: orientation within 1e-8 rad, the corner velocity and the
  angular velocity within 1e-7 of their size (the integrators' tolerances);
- the decoupled closed form vs Exudyn: off by much more (over 1e3 times the
  coupled model's difference), its angular-velocity difference within a factor
  of three of `decoupling_error`'s estimate.

The benchmark (benchmarks/bench_floating_coupling.py) runs the longer cases.
"""

import numpy as np
import pytest

pytest.importorskip("exudyn")

from modalsuper.fem.model import FEModel, Material  # noqa: E402
from modalsuper.floating import floating_response  # noqa: E402
from modalsuper.geometry.structured import box_mesh  # noqa: E402
from modalsuper.loads import HalfSine, Load, PointForce  # noqa: E402
from modalsuper.modal.basis import ModalBasis  # noqa: E402
from tests.oracles.exudyn_ffrf import exudyn_floating  # noqa: E402


def _angle(Ra, Rb):
    """Angle of Ra^T Rb, rad: atan2 of its sine (the skew part) and cosine, accurate near 0."""
    D = np.einsum("tji,tjk->tik", Ra, Rb)
    s = 0.5 * np.linalg.norm(np.stack([D[:, 2, 1] - D[:, 1, 2], D[:, 0, 2] - D[:, 2, 0],
                                       D[:, 1, 0] - D[:, 0, 1]], axis=1), axis=1)
    return np.arctan2(s, (np.trace(D, axis1=1, axis2=2) - 1.0) / 2.0)


def test_bar_against_exudyn():
    model = FEModel.from_body(box_mesh(1.0, 0.1, 0.05, n=(8, 1, 1), order=2),
                              Material(E=5e6, nu=0.3, rho=1000.0))
    basis = ModalBasis.compute(model, n_modes=6)
    w1 = float(basis.omega[0])
    v0 = model.rigid_modes() @ [0.0, 0.0, 0.0, 0.1 * w1, 0.02 * w1, 0.0]
    corner = (1.0, 0.1, 0.05)
    load = Load.build(model, PointForce(corner), [0.0, 0.6, 0.8], HalfSine(0.0, 1e-3, impulse=0.1))
    cr = floating_response(basis, model, load, v0=v0, frame="floating-coupled")
    fr = cr.decoupled
    node = int(np.argmin(np.linalg.norm(model.body.points - corner, axis=1)))
    t = cr.t_start + np.linspace(0.0, 1.0, 11)
    ex = exudyn_floating(basis, model, fr, t, nodes=[node], rtol=1e-10, atol=1e-12)

    Rc, Oc = cr.orientation(t)
    vc = cr.at(model.body.points[[node]], t, "velocity")
    speed = np.abs(ex["velocity"]).max()
    print("coupled - Exudyn: orientation", _angle(Rc, ex["R"]).max(), "rad")
    assert _angle(Rc, ex["R"]).max() < 1e-8
    assert np.abs(vc - ex["velocity"]).max() < 1e-7 * speed
    assert np.abs(Oc - ex["omega"]).max() < 1e-7 * np.abs(ex["omega"]).max()

    Rd, Od = fr.orientation(t)
    gap_dec = _angle(Rd, ex["R"]).max()
    assert gap_dec > 1e3 * max(_angle(Rc, ex["R"]).max(), 1e-12)
    est = cr.coupling["angular_velocity_error"]
    actual = float(np.max(np.linalg.norm(Od - ex["omega"], axis=1)
                          / np.linalg.norm(ex["omega"], axis=1)))
    print("decoupled - Exudyn: orientation", gap_dec, "rad, angular velocity", actual,
          "relative; estimate", est)
    assert est / 3 < actual < 3 * est
