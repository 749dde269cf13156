"""Independent references for the torque-free rotation (`modalsuper.floating.rotation`).

- `integrate`: Euler's equations ``J W' = -W x (J W)`` in the body axes of the
  reference frame (the full tensor, never diagonalised) and the quaternion
  kinematics ``q' = q (0, W) / 2``, integrated with DOP853
  (`scipy.integrate.solve_ivp`), R from the normalised quaternion. Shares no
  code and no formula with the closed form.
- `body_motion_mp`: the Euler–Poinsot solution evaluated in mpmath at `dps`
  digits from the exact values of the float64 inputs: the body angular velocity
  from `mpmath.ellipfun`, the initial phase from `mpmath.ellipf`, the
  precession angle about L from `mpmath.ellippi` (its own quasi-periodic
  continuation in the amplitude). The reference for the elliptic pieces at
  parameters as close to the separatrix as one likes.
- `rotation_angle`: the angle of ``Ra^T Rb`` (accurate for small angles).
"""

from __future__ import annotations

import mpmath as mp
import numpy as np
from scipy.integrate import solve_ivp


def _rhs(J, Jinv):
    (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = np.asarray(J, float).tolist()
    (b00, b01, b02), (b10, b11, b12), (b20, b21, b22) = np.asarray(Jinv, float).tolist()

    def f(t, y):
        qw, qx, qy, qz, wx, wy, wz = y
        lx = a00 * wx + a01 * wy + a02 * wz
        ly = a10 * wx + a11 * wy + a12 * wz
        lz = a20 * wx + a21 * wy + a22 * wz
        cx, cy, cz = ly * wz - lz * wy, lz * wx - lx * wz, lx * wy - ly * wx  # (J W) x W
        return [0.5 * (-qx * wx - qy * wy - qz * wz), 0.5 * (qw * wx + qy * wz - qz * wy),
                0.5 * (qw * wy + qz * wx - qx * wz), 0.5 * (qw * wz + qx * wy - qy * wx),
                b00 * cx + b01 * cy + b02 * cz, b10 * cx + b11 * cy + b12 * cz,
                b20 * cx + b21 * cy + b22 * cz]
    return f


def quaternion_matrix(q):
    """Rotation matrices (n, 3, 3) of quaternions (n, 4), scalar first (normalised here)."""
    q = np.asarray(q, float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    rows = [[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]]
    return np.stack([np.stack(row, -1) for row in rows], -2)


def matrix_quaternion(R):
    """A unit quaternion (scalar first) of the rotation matrix R (3, 3)."""
    from scipy.spatial.transform import Rotation
    x, y, z, w = Rotation.from_matrix(R).as_quat()
    return np.array([w, x, y, z])


def integrate(inertia, omega0, R0, t_eval, rtol=1e-12, atol=1e-14):
    """DOP853 reference: (R (n_t, 3, 3), omega in the inertial frame (n_t, 3), nfev).

    `t_eval` must be monotonic and start at 0 (it may decrease: backward in time).
    """
    J = np.asarray(inertia, float)
    R0 = np.asarray(R0, float)
    y0 = np.concatenate([matrix_quaternion(R0), R0.T @ np.asarray(omega0, float)])
    sol = solve_ivp(_rhs(J, np.linalg.inv(J)), (t_eval[0], t_eval[-1]), y0, method="DOP853",
                    rtol=rtol, atol=atol, t_eval=t_eval)
    assert sol.success, sol.message
    R = quaternion_matrix(sol.y[:4].T)
    return R, np.einsum("tij,tj->ti", R, sol.y[4:].T), sol.nfev


def rotation_angle(Ra, Rb):
    """Angle (rad) of the rotation Ra^T Rb, from ||Ra - Rb||_F = 2 sqrt(2) sin(angle / 2)."""
    d = np.linalg.norm(np.asarray(Ra) - np.asarray(Rb), axis=(-2, -1))
    return 2.0 * np.arcsin(np.minimum(d / (2.0 * np.sqrt(2.0)), 1.0))


def am_mp(u, m):
    """Jacobi's amplitude am(u | m), continuous in u (mpmath); gd(u) at m = 1."""
    if m == 1:
        return mp.atan(mp.sinh(u))
    K = mp.ellipk(m)
    j = mp.nint(u / (2 * K))
    r = u - 2 * K * j
    return j * mp.pi + mp.atan2(mp.ellipfun("sn", r, m=m), mp.ellipfun("cn", r, m=m))


def body_motion_mp(moments, w0, t, dps=40):
    """(w (n_t, 3) in the principal axes, psi (n_t,)) of the Euler–Poinsot solution, in mpmath.

    `moments` ascending and distinct, `w0` the initial body angular velocity in
    the principal axes (not on the separatrix); psi is the precession angle of
    the polhode axis (3 when ``L^2 > 2 E I_2``, else 1) about L since t = 0.
    """
    with mp.workdps(dps):
        I1, I2, I3 = (mp.mpf(float(x)) for x in moments)
        w = [mp.mpf(float(x)) for x in w0]
        E2 = I1 * w[0] ** 2 + I2 * w[1] ** 2 + I3 * w[2] ** 2
        L2 = (I1 * w[0]) ** 2 + (I2 * w[1]) ** 2 + (I3 * w[2]) ** 2
        Lnorm = mp.sqrt(L2)
        I = [I1, I2, I3]
        c, a = (2, 0) if L2 > E2 * I2 else (0, 2)
        Ic, Ia = I[c], I[a]
        Aa = mp.sqrt(abs(E2 * Ic - L2) / (Ia * abs(Ic - Ia)))
        A2 = mp.sqrt(abs(E2 * Ic - L2) / (I2 * abs(Ic - I2)))
        Ac = mp.sqrt(abs(E2 * Ia - L2) / (Ic * abs(Ic - Ia)))
        lam = mp.sqrt(abs(Ic - I2) * abs(E2 * Ia - L2) / (I1 * I2 * I3))
        m = abs(I2 - Ia) * abs(E2 * Ic - L2) / (abs(Ic - I2) * abs(E2 * Ia - L2))
        n = -Ic * abs(I2 - Ia) / (Ia * abs(Ic - I2))
        s = 1 if w[c] > 0 else -1
        am0 = mp.atan2(s * w[1] / A2, w[a] / Aa)
        u0 = mp.ellipf(am0, m)
        pi0 = mp.ellippi(n, am0, m)
        ws, psis = [], []
        for tk in np.atleast_1d(t):
            u = lam * mp.mpf(float(tk)) + u0
            sn, cn, dn = (mp.ellipfun(f, u, m=m) for f in ("sn", "cn", "dn"))
            wk = [None] * 3
            wk[a], wk[1], wk[c] = Aa * cn, s * A2 * sn, s * Ac * dn
            ws.append([float(x) for x in wk])
            pi = mp.ellippi(n, am_mp(u, m), m)
            psis.append(float(Lnorm * mp.mpf(float(tk)) / Ic
                              + Lnorm * (1 / Ia - 1 / Ic) / lam * (pi - pi0)))
        return np.array(ws), np.array(psis)
