"""The free horse's spectra in the inertial frame: which peaks only the rotation explains.

Usage::

    MODALSUPER_CACHE_DIR=/tmp/mscache /work/venv/bin/python benchmarks/bench_rotating_spectra.py
    ... bench_rotating_spectra.py --record 1000 --csv out.csv

The demo's free horse (`modalsuper.workflows.demo.QUICK`: h, material, 30
modes, the wall speed) hits the rigid wall (`solve_contact`); after the contact
it moves in the floating frame (`floating_response`: the torque-free rotation
and the elastic modes in the body frame). The six paper sensors record the
inertial velocity at the demo's sampling rate over ``--record`` seconds after
the contact. `identify` runs twice on the same signals: with the elastic line
spectrum (`line_spectrum`: what the linear theory predicts) and with the
rotating sensor's spectrum (`rotating_line_spectrum`: rotation lines, mode
lines and sidebands). Per sensor it prints the peaks, precision and recall,
the share of each label (count and energy), and the peaks only the rotation
explains; the CSV has one row per sensor and spectrum.
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
import warnings

import numpy as np

from modalsuper import spectra as S
from modalsuper.contact import RigidWall, solve_contact
from modalsuper.fem.model import FEModel, Material
from modalsuper.floating import floating_response
from modalsuper.geometry.shapes import horse
from modalsuper.modal import get_basis
from modalsuper.sensors import SensorSet, paper_sensors
from modalsuper.workflows.demo import QUICK, sampling_plan


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--record", type=float, default=120.0, help="record length after the "
                    "contact, s (default 120, the quick demo's)")
    ap.add_argument("--csv", default=None, help="write the rows here")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    c = QUICK
    body = horse(h=c.h, order=c.order, insert=None)
    model = FEModel.from_body(body, Material(E=c.E, nu=c.nu, rho=c.rho))
    basis = get_basis(model, n_modes=c.n_modes)
    contact = solve_contact(basis, RigidWall(c.speed), model, t_end=c.t_max)
    fr = floating_response(basis, model, contact.load, v0=contact.v0)
    rf = S.rotation_fourier(fr.rotation)
    print(f"setup {time.perf_counter() - t0:.1f} s; {fr.note}")
    print(f"rotation: regime {rf.regime}, f_body = {rf.f_body:.5g} Hz, f_prec = "
          f"{rf.f_prec:.5g} Hz, f_prec - f_body = {rf.f_prec - rf.f_body:.5g} Hz; "
          f"{rf.freq.size} Fourier terms from {rf.n_samples} samples per period")
    fs = sampling_plan(basis.freq, t_max=c.t_max, pulse=fr.t_start)["fs"]
    n = int(round(args.record * fs))
    sset = SensorSet.from_body(body, paper_sensors("velocity"))
    t1 = time.perf_counter()
    signals = fr.at(sset, fr.t_start + np.arange(n) / fs)
    zeros = np.zeros(basis.n_rigid)
    plain = S.line_spectrum(basis, (np.concatenate([zeros, fr.q_start]),
                                    np.concatenate([zeros, fr.qd_start])), sset)
    rotating = S.rotating_line_spectrum(fr, basis, sset)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        results = {"line_spectrum": S.identify(signals, basis, plain),
                   "rotating_line_spectrum": S.identify(signals, basis, rotating)}
    for w in caught:
        print(f"warning: {w.message}")
    print(f"record {args.record:g} s at {fs:g} Hz ({n} samples); signals and spectra "
          f"{time.perf_counter() - t1:.1f} s")
    rows = []
    for spectrum, res in results.items():
        print(f"\nidentify with {spectrum}:")
        for name, r in res.items():
            cnt, en = r.shares["count"], r.shares["energy"]
            rows.append(dict(spectrum=spectrum, sensor=name, n_peaks=len(r.peaks_hz),
                             precision=r.precision, recall=r.recall,
                             **{f"count_{k}": cnt[k] for k in S.PEAK_KINDS},
                             **{f"energy_{k}": en[k] for k in S.PEAK_KINDS}))
            print(f"  {name:12s} {len(r.peaks_hz):3d} peaks, precision {r.precision:.3f}, "
                  f"recall {r.recall:.3f}; count " +
                  ", ".join(f"{k} {cnt[k]:.2f}" for k in S.PEAK_KINDS) + "; energy " +
                  ", ".join(f"{k} {en[k]:.2f}" for k in S.PEAK_KINDS))
            if spectrum == "rotating_line_spectrum":
                only = [f"{p:.4g} Hz ({lb.text})" for p, lb in zip(r.peaks_hz, r.labels)
                        if lb.kind in ("rotation", "sideband")]
                print("      only the rotation explains: " + (", ".join(only) or "none"))
        tot = res.shares()
        print(f"  all sensors: {tot['n_peaks']} peaks; count " +
              ", ".join(f"{k} {tot['count'][k]:.3f}" for k in S.PEAK_KINDS) + "; energy " +
              ", ".join(f"{k} {tot['energy'][k]:.3f}" for k in S.PEAK_KINDS))
    if args.csv:
        with open(args.csv, "w", newline="") as fh:
            wr = csv.DictWriter(fh, fieldnames=list(rows[0]))
            wr.writeheader()
            wr.writerows(rows)
    print(f"\ntotal {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
