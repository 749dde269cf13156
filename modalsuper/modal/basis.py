"""The modal basis: the null space H0 built from geometry and the elastic modes.

`ModalBasis.compute(model, n_modes=... | f_max=...)` is the one expensive step
of the method. Shapes are stored over the full DOFs of the model (``u = T q``
already applied), so loads and sensors never need to know about constraints:
``phi.T @ M @ phi = I`` with the full mass matrix ``M``.

Numbering: elastic modes are numbered from 1 (``mode_numbers``); rigid modes
are reported separately (``phi0``, ``rigid_labels``).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np
import scipy.linalg as sla
import scipy.sparse.linalg as spla

from .. import tolerances as tol
from .lanczos import block_lanczos
from ..linalg import factorize_spd

__all__ = ["ModalBasis", "ModalError", "rigid_basis", "effective_mass", "mode_positions",
           "m_orthonormalize", "SOLVERS"]

#: Eigen-solvers of `ModalBasis.compute` (``solver=``): this process, or SLEPc under MPI.
SOLVERS = ("serial", "slepc")

log = logging.getLogger(__name__)

#: Columns of the effective-mass table: translations and rotations about
#: the centre of mass.
from ..conventions import MOTIONS as DIRECTIONS  # noqa: E402
from ..errors import InputError, InputTypeError, ModalsuperError


class ModalError(ModalsuperError, ValueError):
    """The eigen-problem does not have the structure a free body must have."""


def m_orthonormalize(V, M, *, against=None):
    """M-orthonormal basis of span(V) (columns), M-orthogonal to `against`.

    Classical Gram-Schmidt against `against` (M-orthonormal), then Cholesky
    QR of the Gram matrix; a second pass only when the first found V far
    from that (coefficients against `against` or ``|G - I|`` above
    `tolerances.ORTHO_ONE_PASS`): for input already orthonormal to that level
    (Lanczos Ritz vectors) one pass leaves it orthonormal to rounding, and
    each pass costs a product with M. The columns keep their order: column j
    of the result lies in the span of the first j + 1 columns of V.

    Parameters
    ----------
    V : array_like, shape (n, k)
        Linearly independent columns.
    M : sparse or ndarray, shape (n, n)
        Symmetric positive definite mass matrix.
    against : ndarray, shape (n, r), optional
        M-orthonormal columns to be M-orthogonal to.

    Returns
    -------
    ndarray, shape (n, k)
        ``Q.T @ M @ Q = I`` (and ``against.T @ M @ Q = 0``) to rounding.

    Examples
    --------
    >>> import numpy as np
    >>> from modalsuper.modal.basis import m_orthonormalize
    >>> M = np.diag([1.0, 2.0, 3.0])
    >>> Q = m_orthonormalize(np.array([[1.0, 1.0], [1.0, 0.0], [0.0, 1.0]]), M)
    >>> np.allclose(Q.T @ M @ Q, np.eye(2))
    True
    """
    V = np.array(V, dtype=np.float64, copy=True)
    Ma = None if against is None or not against.shape[1] else M @ against
    for _ in range(2):
        MV = M @ V
        far = 0.0
        if Ma is not None:
            c = against.T @ MV
            V -= against @ c
            MV -= Ma @ c
            far = float(np.abs(c).max(initial=0.0))
        G = V.T @ MV
        G = 0.5 * (G + G.T)
        far = max(far, float(np.abs(G - np.eye(G.shape[0])).max(initial=0.0)))
        L = np.linalg.cholesky(G)
        V = sla.solve_triangular(L, V.T, lower=True, check_finite=False).T
        if far < tol.ORTHO_ONE_PASS:
            break
    return V


def mode_positions(basis, modes):
    """Positions (into ``basis.omega``) of elastic modes given by their numbers.

    The one lookup from mode numbers (``ModalBasis.mode_numbers``, from 1,
    kept under `ModalBasis.truncated` and `ModalBasis.band`) to columns of
    ``basis.phi``.

    Parameters
    ----------
    basis : ModalBasis
        Or any object with ``omega`` (and ``mode_numbers``; default 1..n).
    modes : sequence of int or None
        Elastic mode numbers, in the order wanted, no repeats; None: all.

    Returns
    -------
    ndarray of int64, shape (n_wanted,)

    Raises
    ------
    TypeError
        `modes` is not a 1-D sequence of integers.
    ValueError
        A mode number is repeated or not in the basis.

    Examples
    --------
    >>> import numpy as np
    >>> from types import SimpleNamespace
    >>> from modalsuper.modal.basis import mode_positions
    >>> basis = SimpleNamespace(omega=np.ones(3), mode_numbers=np.array([4, 5, 6]))
    >>> mode_positions(basis, [6, 4]).tolist(), mode_positions(basis, None).tolist()
    ([2, 0], [0, 1, 2])
    """
    n = basis.omega.size
    if modes is None:
        return np.arange(n)
    numbers = np.asarray(getattr(basis, "mode_numbers", np.arange(1, n + 1)))
    want = np.asarray(modes)
    if want.ndim != 1 or not np.issubdtype(want.dtype, np.integer):
        raise InputTypeError(f"modes must be a 1-D sequence of mode numbers (ints, from 1), "
                        f"got {modes!r}")
    if np.unique(want).size != want.size:
        raise InputError(f"modes has repeated mode numbers: {modes!r}")
    pos = {int(m): i for i, m in enumerate(numbers)}
    missing = [int(m) for m in want if int(m) not in pos]
    if missing:
        have = f"{int(numbers.min())}..{int(numbers.max())}" if n else "none"
        raise InputError(f"modes {missing[:5]} are not in the basis (mode numbers {have})")
    return np.array([pos[int(m)] for m in want], dtype=np.int64)


def rigid_basis(model):
    """M-orthonormal basis of the null space H0 left free by the model's constraints.

    Built from geometry: for a free body the three translations and three
    infinitesimal rotations about the centre of mass; for a constrained body
    only the motions the constraint leaves free.

    Parameters
    ----------
    model : FEModel

    Returns
    -------
    phi0 : ndarray, shape (n_dofs, n_rigid)
        Over the full DOFs; ``phi0.T @ M @ phi0 = I``.
    labels : tuple of str
        The motion each column started from (``"x"``, ..., ``"rz"``).
    """
    R, labels = model.rigid_modes_free()
    M = model.M
    # Orthonormalise in the order given: translations first, so the first
    # three columns stay pure translations (they are M-orthogonal to the
    # rotations about the centre of mass already).
    return m_orthonormalize(R, M), tuple(labels)


def effective_mass(model, phi):
    """Effective modal mass of each mode in x, y, z, rx, ry, rz, as fractions.

    For an M-orthonormal mode ``phi_k`` and a unit rigid motion ``r_d``
    (translation, or rotation about the centre of mass), the effective mass
    is ``(phi_k^T M r_d)^2``, divided by ``r_d^T M r_d`` (total mass, or the
    moment of inertia about that axis) so that all modes of a complete basis
    sum to 1.

    Parameters
    ----------
    model : FEModel
    phi : ndarray, shape (n_dofs, n)

    Returns
    -------
    ndarray, shape (n, 6)
    """
    R = model.rigid_modes()
    MR = model.M @ R
    gamma = phi.T @ MR
    return gamma**2 / np.einsum("ij,ij->j", R, MR)


def modes_up_to(solve, n_modes, f_max, max_modes):
    """The eigenpairs of `solve`: ``n_modes`` of them, or all up to `f_max` Hz.

    With `f_max`, ``solve(k)`` is called with k = 20, 40, ... (at most
    `max_modes`) until its largest eigenvalue passes ``(2 pi f_max)^2``, and
    the pairs above it are dropped. Shared by the serial eigen-solve and
    `modalsuper.modal.slepc`.

    Parameters
    ----------
    solve : callable
        ``solve(k) -> (vals (k,), vecs (n, k))``, eigenvalues ascending.
    n_modes : int or None
    f_max : float or None
        Used when `n_modes` is None, Hz.
    max_modes : int

    Returns
    -------
    vals, vecs

    Raises
    ------
    InputError
        `f_max` below the lowest elastic mode.
    """
    if n_modes is not None:
        return solve(int(n_modes))
    lam_max = (2 * np.pi * f_max) ** 2
    k = min(20, max_modes)
    while True:
        vals, vecs = solve(k)
        if vals[-1] > lam_max or k == max_modes:
            break
        k = min(2 * k, max_modes)
    keep = vals <= lam_max
    if not keep.any():
        raise InputError(
            f"f_max={f_max} Hz holds no elastic mode: the lowest is "
            f"{np.sqrt(max(vals[0], 0)) / (2 * np.pi):.6g} Hz"
        )
    return vals[keep], vecs[:, keep]

@dataclass(frozen=True, eq=False)
class ModalBasis:
    """Rigid and elastic modes of an `FEModel`.

    Attributes
    ----------
    omega : ndarray, shape (n_modes,)
        Elastic circular frequencies, rad/s, ascending.
    phi : ndarray, shape (n_dofs, n_modes)
        Elastic mode shapes over the full DOFs, M-orthonormal and
        M-orthogonal to ``phi0``.
    phi0 : ndarray, shape (n_dofs, n_rigid)
        M-orthonormal basis of H0.
    rigid_labels : tuple of str
        Motion each column of ``phi0`` was built from.
    mode_numbers : ndarray of int, shape (n_modes,)
        Elastic mode numbers, counted from 1 (they keep their numbers under
        `truncated` and `band`).
    info : dict
        Solver name, timings (s), tolerance, shift.
    """

    omega: np.ndarray
    phi: np.ndarray
    phi0: np.ndarray
    rigid_labels: tuple
    mode_numbers: np.ndarray
    info: dict = field(default_factory=dict)

    # -- construction ---------------------------------------------------------
    @classmethod
    def compute(cls, model, *, n_modes=None, f_max=None, tol_eig=0.0, shift_hz=None,
                progress=None, method="auto", solver="serial"):
        """Solve the free-free eigenproblem of `model`.

        Parameters
        ----------
        model : FEModel
        n_modes : int, optional
            Number of elastic modes (H0 always comes in addition).
        f_max : float, optional
            Instead of `n_modes`: every elastic mode up to `f_max` Hz.
        tol_eig : float, optional
            ARPACK relative tolerance (0: machine precision).
        shift_hz : float, optional
            The (negative) shift is ``sigma = -(2 pi shift_hz)^2``; by default
            a tenth of an estimate of the lowest elastic frequency.
        progress : callable, optional
            Called with a short message at each stage (factorisation,
            iterations).
        method : {"auto", "arpack", "block"}, optional
            Eigen-solver: ARPACK (one solve per Lanczos step), or the block
            Lanczos of `modalsuper.modal.lanczos` (one pass through the factor
            per block; ARPACK takes over if it does not converge). ``"auto"``:
            block from `tolerances.BLOCK_LANCZOS_MIN_DOFS` unknowns on, for at
            most `tolerances.BLOCK_LANCZOS_MAX_FRACTION` of them as modes.
        solver : {"serial", "slepc"}, optional
            ``"serial"``: this process (`method` chooses the Lanczos).
            ``"slepc"``: SLEPc's Krylov-Schur under MPI
            (`modalsuper.modal.slepc.compute_basis`, collective over the ranks
            of ``mpiexec``; `method` is not used). `model` may then be a
            `modalsuper.modal.slepc.ModelSpec` (a free body, no matrices).

        Returns
        -------
        ModalBasis or None
            None only with ``solver="slepc"`` on MPI ranks other than 0.
        """
        if (n_modes is None) == (f_max is None):
            raise InputError("give exactly one of n_modes and f_max")
        if solver not in SOLVERS:
            raise InputError(f"solver must be one of {SOLVERS}, got {solver!r}")
        if solver == "slepc":
            from .slepc import compute_basis

            return compute_basis(model.body, model.materials, model.material_index,
                                 assembler=model.assembler, constraint=model.constraint,
                                 n_modes=n_modes, f_max=f_max,
                                 tol_eig=tol_eig, shift_hz=shift_hz, progress=progress)
        if method not in ("auto", "arpack", "block"):
            raise InputError(f'method must be "auto", "arpack" or "block", got {method!r}')
        n_free = model.n_q
        phi0, labels = rigid_basis(model)
        n_rigid = phi0.shape[1]
        max_modes = n_free - n_rigid - 1
        if n_free <= tol.DENSE_MAX_DOFS:
            max_modes = n_free - n_rigid
        if n_modes is not None:
            if int(n_modes) != n_modes or n_modes < 1:
                raise InputError(f"n_modes must be a positive integer, got {n_modes!r}")
            if n_modes > max_modes:
                raise InputError(
                    f"n_modes={n_modes} is more than this model allows: it has {n_free} "
                    f"free DOFs, {n_rigid} rigid, so at most {max_modes} elastic modes "
                    "can be computed (use a finer mesh or fewer modes)"
                )
        else:
            if not np.isfinite(f_max) or f_max <= 0:
                raise InputError(f"f_max must be a positive frequency in Hz, got {f_max!r}")
        if shift_hz is not None and not (np.isfinite(shift_hz) and shift_hz > 0):
            raise InputError(f"shift_hz must be positive, got {shift_hz!r}")
        say = progress or (lambda msg: None)
        timings = {}
        t0 = time.perf_counter()
        K, M = model.reduced()
        # H0 in reduced coordinates (T has full column rank, T q = phi0)
        q0 = _reduced_rigid(model, phi0)
        timings["reduce"] = time.perf_counter() - t0

        check = K @ q0
        scale = abs(K).sum(axis=1).max() * np.abs(q0).max()
        if np.abs(check).max() > tol.NULL_SPACE_RTOL * scale:
            raise ModalError(
                "the geometric rigid motions are not in the null space of K "
                f"(|K r| / (|K| |r|) = {np.abs(check).max() / scale:.2e}); "
                "the stiffness matrix or the constraint is inconsistent"
            )

        lam_scale = float((K.diagonal() / M.diagonal()).max())
        if n_free <= tol.DENSE_MAX_DOFS:
            return cls._compute_dense(model, K, M, q0, phi0, labels, n_modes, f_max,
                                      lam_scale, timings)
        if shift_hz is None:
            sigma = -tol.SHIFT_FRACTION * _lowest_estimate(model, K, M, q0, lam_scale)
        else:
            sigma = -(2 * np.pi * shift_hz) ** 2
        say(f"factorising K - sigma M ({K.shape[0]} DOFs)")
        t0 = time.perf_counter()
        solver = factorize_spd(K - sigma * M)
        timings["factorize"] = time.perf_counter() - t0
        Mq0 = M @ q0

        n_solves = [0]
        info_extra = {}

        solve_time = [0.0]

        def op(x):
            t_s = time.perf_counter()
            y = solver.solve(x)
            solve_time[0] += time.perf_counter() - t_s
            n_solves[0] += 1
            if n_solves[0] % tol.PROGRESS_EVERY_SOLVES == 0:
                say(f"Lanczos: {n_solves[0]} solves")
            return y - q0 @ (Mq0.T @ y)

        OPinv = spla.LinearOperator(K.shape, matvec=op, dtype=np.float64)
        rng = np.random.default_rng(0)
        v0 = rng.standard_normal(K.shape[0])
        v0 -= q0 @ (Mq0.T @ v0)

        def solve(k):
            info_extra.pop("block_lanczos", None)  # the f_max loop may switch methods as k grows
            use_block = method == "block" or (
                method == "auto" and n_free >= tol.BLOCK_LANCZOS_MIN_DOFS
                and k <= tol.BLOCK_LANCZOS_MAX_FRACTION * n_free)
            if use_block:
                say(f"block Lanczos for {k} modes (blocks of {tol.BLOCK_LANCZOS_SIZE})")
                try:
                    vals, vecs, stats = block_lanczos(
                        solver.solve, M, k, sigma=sigma, deflate=q0, block=tol.BLOCK_LANCZOS_SIZE,
                        tol=tol.BLOCK_LANCZOS_RTOL, progress=say)
                    info_extra["block_lanczos"] = stats
                    return vals, vecs
                except RuntimeError as exc:  # did not converge in its dimension: ARPACK can
                    log.warning("%s; falling back to ARPACK", exc)
            say(f"Lanczos for {k} modes")
            ncv = min(max(2 * k + 1, k + 40), K.shape[0] - n_rigid)
            vals, vecs = spla.eigsh(K, k=k, M=M, sigma=sigma, which="LM", OPinv=OPinv,
                                    v0=v0, ncv=ncv, tol=tol_eig, mode="normal")
            order = np.argsort(vals)
            return vals[order], vecs[:, order]

        t0 = time.perf_counter()
        vals, vecs = modes_up_to(solve, n_modes, f_max, max_modes)
        timings["lanczos"] = time.perf_counter() - t0
        if "block_lanczos" not in info_extra:
            info_extra["arpack"] = {"n_solves": n_solves[0], "solve_s": solve_time[0]}
        kind = "block Lanczos" if "block_lanczos" in info_extra else "Lanczos (ARPACK)"
        solver_name = f"shift-invert {kind} + {solver.backend}"
        return cls._finish(model, K, M, q0, phi0, labels, vals, vecs, lam_scale, timings,
                           {"solver": solver_name, "sigma": float(sigma), "tol_eig": float(tol_eig),
                            **info_extra})

    @classmethod
    def dense(cls, model, K, M, q0, labels, *, n_modes=None, f_max=None, info=None):
        """Modes of a reduced pencil ``(K, M)`` by dense LAPACK eigh.

        The dense path of `compute` (which takes it up to
        `tolerances.DENSE_MAX_DOFS` free DOFs) for any mass matrix, with the
        same checks and clean-up (mechanism check, M-orthogonalisation
        against H0, Rayleigh-Ritz); `modalsuper.response.direct.semi_discrete_basis`
        uses it for every mode with the consistent or the lumped mass.
        Memory ``8 n_q^2`` bytes per matrix: small models only.

        Parameters
        ----------
        model : FEModel
            Supplies the constraint's T (shapes are expanded to the full DOFs).
        K, M : sparse matrix, shape (n_q, n_q)
            Reduced stiffness and mass (``model.reduced()``, or another mass).
        q0 : ndarray, shape (n_q, n_rigid)
            H0 in reduced coordinates, M-orthonormal for this `M`.
        labels : tuple of str
            The motion each column of `q0` was built from.
        n_modes : int, optional
            Keep the lowest `n_modes` elastic modes ...
        f_max : float, optional
            ... or those up to `f_max` Hz; by default all ``n_q - n_rigid``.
        info : dict, optional
            Entries for ``ModalBasis.info``, over the defaults.

        Returns
        -------
        ModalBasis
            ``phi0 = T q0`` and the elastic modes, M-orthonormal for `M`.
        """
        phi0 = q0 if model.T is None else np.asarray(model.T @ q0)
        lam_scale = float((K.diagonal() / M.diagonal()).max())
        return cls._compute_dense(model, K, M, q0, phi0, labels, n_modes, f_max, lam_scale, {},
                                  info)

    @classmethod
    def _compute_dense(cls, model, K, M, q0, phi0, labels, n_modes, f_max, lam_scale, timings,
                       info=None):
        """Small models: dense generalized eigh, then the same checks and clean-up."""
        t0 = time.perf_counter()
        w2, V = sla.eigh(K.toarray(), M.toarray())
        n_rigid = q0.shape[1]
        n_zero_all = int(np.sum(w2 < tol.ZERO_EIG_RTOL * lam_scale))
        if n_zero_all < n_rigid:
            raise ModalError(
                f"only {n_zero_all} near-zero eigenvalues for a {n_rigid}-dimensional null space")
        vals, vecs = w2[n_rigid:], V[:, n_rigid:]
        if n_modes is not None:
            vals, vecs = vals[:n_modes], vecs[:, :n_modes]
        elif f_max is not None:
            keep = vals <= (2 * np.pi * f_max) ** 2
            if not keep.any():
                raise InputError(
                    f"f_max={f_max} Hz holds no elastic mode: the lowest is "
                    f"{np.sqrt(max(vals[0], 0)) / (2 * np.pi):.6g} Hz")
            vals, vecs = vals[keep], vecs[:, keep]
        timings["dense_eigh"] = time.perf_counter() - t0
        return cls._finish(model, K, M, q0, phi0, labels, vals, vecs, lam_scale, timings,
                           {"solver": "dense eigh (LAPACK)", "sigma": 0.0, "tol_eig": 0.0,
                            **(info or {})})

    @classmethod
    def _finish(cls, model, K, M, q0, phi0, labels, vals, vecs, lam_scale, timings, info):
        """Mechanism check, M-orthogonalisation against H0, Rayleigh-Ritz, expansion."""
        n_rigid = q0.shape[1]
        n_free = K.shape[0]
        T = model.T
        n_zero = int(np.sum(vals < tol.ZERO_EIG_RTOL * lam_scale))
        if n_zero:
            raise ModalError(
                f"{n_zero} elastic eigenvalue(s) are near zero besides the {n_rigid}-dimensional "
                f"null space built from geometry (lowest {vals[0]:.3e} (rad/s)^2): the body has "
                f"{n_rigid + n_zero} zero-energy motions. Likely causes: a mesh in several pieces "
                "(each adds 6), or a constraint that leaves a mechanism"
            )
        t0 = time.perf_counter()
        vecs = m_orthonormalize(vecs, M, against=q0)
        Kv = K @ vecs
        Kr = vecs.T @ Kv
        # Rayleigh-Ritz in the computed space: diagonalises clusters exactly
        w2, Q = np.linalg.eigh(0.5 * (Kr + Kr.T))
        vecs = vecs @ Q
        omega = np.sqrt(np.maximum(w2, 0.0))
        phi = vecs if T is None else np.asarray(T @ vecs)
        timings["orthogonalize"] = time.perf_counter() - t0
        info = {**info, "timings_s": timings, "n_dofs": int(model.n_dofs), "n_q": int(n_free)}
        log.info("modal basis: %d elastic modes up to %.4g Hz, %s", omega.size,
                 omega[-1] / (2 * np.pi), info["solver"])
        return cls(omega=omega, phi=phi, phi0=phi0, rigid_labels=labels,
                   mode_numbers=np.arange(1, omega.size + 1), info=info)

    def __post_init__(self):
        for name in ("omega", "phi", "phi0", "mode_numbers"):
            a = np.array(getattr(self, name), copy=True)
            a.setflags(write=False)
            object.__setattr__(self, name, a)

    def __getstate__(self):
        """Pickled without `all_modes` (derived; formed again on first use)."""
        state = dict(self.__dict__)
        state.pop("all_modes", None)
        return state

    def __setstate__(self, state):
        """Unpickled (a basis sent between processes): its arrays read-only again."""
        self.__dict__.update(state)
        for name in ("omega", "phi", "phi0", "mode_numbers"):
            getattr(self, name).setflags(write=False)

    # -- views ------------------------------------------------------------------
    @cached_property
    def all_modes(self) -> np.ndarray:
        """H0 then the elastic modes, ``[phi0, phi]``: shape (n_dofs, n_rigid + n_modes).

        Read-only, formed once: the contact solver and the tumbling body need
        it at every contact (the demo horse's is 10 MB, 1.4 ms to form).
        """
        a = np.hstack([self.phi0, self.phi])
        a.setflags(write=False)
        return a

    @property
    def freq(self) -> np.ndarray:
        """Elastic frequencies in Hz, shape (n_modes,)."""
        return self.omega / (2 * np.pi)

    @property
    def n_modes(self) -> int:
        """Number of elastic modes."""
        return self.omega.size

    @property
    def n_rigid(self) -> int:
        """Dimension of H0."""
        return self.phi0.shape[1]

    def truncated(self, n: int) -> "ModalBasis":
        """The first `n` elastic modes (H0 kept)."""
        if int(n) != n or not 0 <= n <= self.n_modes:
            raise InputError(f"n must be an integer in 0..{self.n_modes}, got {n!r}")
        return self._select(slice(0, int(n)))

    def band(self, f_lo: float, f_hi: float) -> "ModalBasis":
        """Elastic modes with ``f_lo <= freq <= f_hi`` (Hz); H0 kept."""
        if not f_lo <= f_hi:
            raise InputError(f"band needs f_lo <= f_hi, got f_lo={f_lo!r}, f_hi={f_hi!r}")
        sel = np.flatnonzero((self.freq >= f_lo) & (self.freq <= f_hi))
        if sel.size == 0:
            raise InputError(
                f"the band [{f_lo}, {f_hi}] Hz holds no mode; modes span "
                f"{self.freq[0]:.6g}..{self.freq[-1]:.6g} Hz"
            )
        return self._select(sel)

    def _select(self, sel):
        return replace(self, omega=self.omega[sel], phi=self.phi[:, sel],
                       mode_numbers=self.mode_numbers[sel])

    def table(self, model=None):
        """Frequency table like the paper's Table 2 (a structured array).

        Fields: ``mode`` (from 1), ``freq_hz``, effective-mass fractions
        ``x, y, z, rx, ry, rz`` and their cumulative sums ``cum_x`` ...

        Parameters
        ----------
        model : FEModel, optional
            The model of the basis; without it the effective masses a SLEPc
            solve stored (``info["effective_mass"]``, computed on the
            distributed matrices) are used.
        """
        if model is not None:
            eff = effective_mass(model, self.phi)
        elif "effective_mass" in self.info:
            eff = np.asarray(self.info["effective_mass"], dtype=np.float64)
            eff = eff[np.asarray(self.mode_numbers) - 1]       # rows by mode number, from 1
        else:
            raise InputError("table() needs the model (the basis holds no effective masses)")
        cum = np.cumsum(eff, axis=0)
        dt = [("mode", int), ("freq_hz", float)] + [(d, float) for d in DIRECTIONS] + [
            ("cum_" + d, float) for d in DIRECTIONS]
        out = np.zeros(self.n_modes, dtype=dt)
        out["mode"], out["freq_hz"] = self.mode_numbers, self.freq
        for j, d in enumerate(DIRECTIONS):
            out[d], out["cum_" + d] = eff[:, j], cum[:, j]
        return out


def _reduced_rigid(model, phi0):
    """H0 in the reduced coordinates q (``T q0 = phi0``)."""
    if model.constraint is None:
        return phi0
    return model.constraint.restrict(model.body, phi0)


def _lowest_estimate(model, K, M, q0, lam_scale):
    """An upper bound of the lowest elastic eigenvalue, (rad/s)^2, from geometry.

    The Rayleigh quotient of a smooth non-rigid field (each displacement
    component a parabola in the normalised coordinates, M-orthogonalised
    against H0) bounds lambda_1 from above; the shift is a fraction
    `tolerances.SHIFT_FRACTION` of it, so that ``K - sigma M`` is positive
    definite and the lowest modes are near the shift.
    """
    x = np.asarray(model.body.points)
    x = (x - x.mean(axis=0)) / np.ptp(x, axis=0).max()
    u = np.column_stack([x[:, 1] ** 2 + x[:, 2] ** 2, x[:, 2] ** 2 + x[:, 0] ** 2,
                         x[:, 0] ** 2 + x[:, 1] ** 2]).ravel()
    T = model.T
    if T is not None:
        u = spla.spsolve((T.T @ T).tocsc(), T.T @ u)
    u = u - q0 @ ((M @ q0).T @ u)
    rq = float(u @ (K @ u)) / float(u @ (M @ u))
    return min(rq, lam_scale)
