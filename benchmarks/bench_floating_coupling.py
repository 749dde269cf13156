"""The floating frame's three models against each other: decoupled closed form, coupled FFRF, Exudyn.

Small free P2 bodies (rho = 1000 kg/m^3, nu = 0.3), set spinning by a rigid
initial velocity and hit at a corner by a 1 ms half-sine pulse, then force-free:

- ``bar_10`` / ``bar_100``: a bar 1 x 0.1 x 0.05 m (E = 5 MPa, 21 modes)
  spinning about its long axis at 1/10 and 1/100 of its first frequency (plus a
  transverse component of 1/5 of that), over 2 s;
- ``box_mid``: a box 1 x 0.4 x 0.3 m (E = 1 MPa, 12 modes) spinning at 2 rad/s
  about its intermediate axis with a 2.5 % perturbation, over 5 s;
- ``bar_ref``: the issue's reference case, the bar spinning mostly about its
  long axis at Omega/omega_1 = 0.066 and hit at a corner (0.1 N s), over 10 s;
  ``bar_ref_hard`` the same hit ten times harder (1 N s).

For each: modalsuper's coupled model (`floating_response(frame="floating-coupled")`,
DOP853 rtol 1e-10), Exudyn's ObjectFFRFreducedOrder from the same M, K, modes
and initial state (tests/oracles/exudyn_ffrf.py, DOPRI5 rtol 1e-10, atol
1e-12) and the decoupled closed form. Reported: the orientation difference
(rad) coupled - Exudyn and decoupled - Exudyn at 1 s and the end, the largest
relative difference of the corner velocity and of the angular velocity
(decoupled against Exudyn), the decoupled model's estimates
(``omega_ratio``, ``vibration_angular_momentum``, ``angular_velocity_error``)
and the CPU times.

    python benchmarks/bench_floating_coupling.py [--quick]

Writes ``bench_floating_coupling.csv`` and ``floating_coupling.png`` beside this file.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from _common import machine, write_csv  # noqa: E402

from modalsuper.fem.model import FEModel, Material  # noqa: E402
from modalsuper.floating import floating_response  # noqa: E402
from modalsuper.geometry.structured import box_mesh  # noqa: E402
from modalsuper.loads import HalfSine, Load, PointForce  # noqa: E402
from modalsuper.modal.basis import ModalBasis  # noqa: E402
from tests.oracles.exudyn_ffrf import exudyn_floating  # noqa: E402


def _angle(Ra, Rb):
    D = np.einsum("tji,tjk->tik", Ra, Rb)
    s = 0.5 * np.linalg.norm(np.stack([D[:, 2, 1] - D[:, 1, 2], D[:, 0, 2] - D[:, 2, 0],
                                       D[:, 1, 0] - D[:, 0, 1]], axis=1), axis=1)
    return np.arctan2(s, (np.trace(D, axis1=1, axis2=2) - 1.0) / 2.0)


def _bar(n_modes):
    model = FEModel.from_body(box_mesh(1.0, 0.1, 0.05, n=(10, 1, 1), order=2),
                              Material(E=5e6, nu=0.3, rho=1000.0))
    return model, ModalBasis.compute(model, n_modes=n_modes)


def _box(n_modes):
    model = FEModel.from_body(box_mesh(1.0, 0.4, 0.3, n=(4, 2, 2), order=2),
                              Material(E=1e6, nu=0.3, rho=1000.0))
    return model, ModalBasis.compute(model, n_modes=n_modes)


CASES = {
    # name: (body, n_modes, spin (rad/s, body axes) as a function of omega_1, corner, impulse N s, span s)
    "bar_10": (_bar, 21, lambda w1: [0.1 * w1, 0.02 * w1, 0.0], (1.0, 0.1, 0.05), 0.1, 2.0),
    "bar_100": (_bar, 21, lambda w1: [0.01 * w1, 0.002 * w1, 0.0], (1.0, 0.1, 0.05), 0.01, 2.0),
    "box_mid": (_box, 12, lambda w1: [0.05, 2.0, 0.05], (1.0, 0.4, 0.3), 5.0, 5.0),
    "bar_ref": (_bar, 21, lambda w1: [0.066 * w1, 0.01 * w1, 0.005 * w1], (1.0, 0.1, 0.05), 0.1,
                10.0),
    "bar_ref_hard": (_bar, 21, lambda w1: [0.066 * w1, 0.01 * w1, 0.005 * w1], (1.0, 0.1, 0.05),
                     1.0, 10.0),
}


def run_case(name, quick=False):
    make, n_modes, spin, corner, impulse, span = CASES[name]
    if quick:
        span = min(span, 1.0)
    model, basis = make(n_modes)
    w1 = float(basis.omega[0])
    v0 = model.rigid_modes() @ np.concatenate([np.zeros(3), spin(w1)])
    load = Load.build(model, PointForce(corner), [0.0, 0.6, 0.8],
                      HalfSine(0.0, 1e-3, impulse=impulse))
    cpu = time.process_time()
    cr = floating_response(basis, model, load, v0=v0, frame="floating-coupled")
    fr = cr.decoupled
    t = cr.t_start + np.linspace(0.0, span, 101)
    Rc, Oc = cr.orientation(t)
    node = int(np.argmin(np.linalg.norm(model.body.points - corner, axis=1)))
    vc = cr.at(model.body.points[[node]], t, "velocity")[0]
    cpu_coupled = time.process_time() - cpu
    ex = exudyn_floating(basis, model, fr, t, nodes=[node], rtol=1e-10, atol=1e-12)
    Rd, Od = fr.orientation(t)
    vd = fr.at(model.body.points[[node]], t, "velocity")[0]
    ve = ex["velocity"][0]
    a_ce, a_de = _angle(Rc, ex["R"]), _angle(Rd, ex["R"])
    i1 = int(np.argmin(np.abs(t - cr.t_start - 1.0)))
    speed = np.linalg.norm(ve, axis=0)
    c = cr.coupling
    row = dict(case=name, n_modes=n_modes, omega_1=w1, span_s=span,
               omega_ratio=c["omega_ratio"], vibration_share=c["vibration_angular_momentum"],
               omega_error_estimate=c["angular_velocity_error"],
               coupled_exudyn_rad_1s=a_ce[i1], coupled_exudyn_rad_end=a_ce[-1],
               coupled_exudyn_rad_max=a_ce.max(),
               coupled_exudyn_velocity=float(np.max(np.linalg.norm(vc - ve, axis=0)) / speed.max()),
               decoupled_exudyn_rad_1s=a_de[i1], decoupled_exudyn_rad_end=a_de[-1],
               decoupled_exudyn_velocity_max=float(np.max(np.linalg.norm(vd - ve, axis=0) / speed)),
               decoupled_exudyn_omega_max=float(np.max(np.linalg.norm(Od - ex["omega"], axis=1)
                                                       / np.linalg.norm(ex["omega"], axis=1))),
               vibration_share_coupled=float(np.max(np.linalg.norm(
                   cr.vibration_angular_momentum(t), axis=1))
                   / np.linalg.norm(cr.angular_momentum(t[:1])[0])),
               cpu_coupled_s=cpu_coupled, cpu_exudyn_s=ex["cpu"], coupled_steps=cr.rotation.n_steps)
    curves = dict(t=t - cr.t_start, a_ce=a_ce, a_de=a_de,
                  v_de=np.linalg.norm(vd - ve, axis=0) / speed)
    return row, curves


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="1 s per case")
    p.add_argument("--cases", nargs="*", default=list(CASES))
    args = p.parse_args(argv)
    print(machine())
    rows, curves = [], {}
    for name in args.cases:
        row, cur = run_case(name, args.quick)
        rows.append(row)
        curves[name] = cur
        print(", ".join(f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}"
                        for k, v in row.items()), flush=True)
    write_csv(rows, HERE / "bench_floating_coupling.csv")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for (name, cur), color in zip(curves.items(), ["C0", "C1", "C2", "C3", "C4"]):
        axes[0].semilogy(cur["t"], np.maximum(cur["a_de"], 1e-16), color=color,
                         label=f"{name}: decoupled - Exudyn")
        axes[0].semilogy(cur["t"], np.maximum(cur["a_ce"], 1e-16), color=color, ls=":",
                         label=f"{name}: coupled - Exudyn")
        axes[1].semilogy(cur["t"], np.maximum(cur["v_de"], 1e-16), color=color, label=name)
    axes[0].set(xlabel="t - t_start (s)", ylabel="orientation difference (rad)")
    axes[1].set(xlabel="t - t_start (s)",
                ylabel="|v_decoupled - v_Exudyn| / |v_Exudyn| at the corner")
    axes[0].legend(fontsize=7)
    axes[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(HERE / "floating_coupling.png", dpi=120)
    print(f"wrote {HERE / 'floating_coupling.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
