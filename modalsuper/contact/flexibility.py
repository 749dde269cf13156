"""Inertia-relief flexibility at the contact DOFs, and the residual of the omitted modes.

For a free (or partly free) body K is singular; its elastic flexibility is the
inertia-relief inverse ``G_e = sum over all elastic modes phi phi^T / omega^2``
(the static response to a load balanced by the rigid-body inertia, taken
M-orthogonal to H0). The contact step keeps N modes dynamic; the static
part of the others is the residual flexibility

    R = B^T (G_e - Phi_N Omega_N^-2 Phi_N^T) B,

with B the contact directions at the candidate nodes (n_dofs x n_c). Without
R the modal contact is unstable for every N and step (DESIGN.md, rule 6).

`contact_flexibility` computes ``G_c = B^T G_e B`` with one sparse Cholesky
factorisation of K with n_rigid DOFs pinned: the pinned DOFs are picked by a
column-pivoted QR of H0's rows (so H0 restricted to them is invertible and
the supports are statically determinate), the load is first balanced
(``f - M phi0 phi0^T f``, zero reactions), the solution then made
M-orthogonal to H0. With a rigid insert everything is done in the reduced
coordinates q (``u = T q``). `residual_flexibility` subtracts the kept modes.

``G_c`` depends only on the model and the contact directions, not on the
basis: with ``cache=True`` it is stored under ``<cache>/contact/<key>.npz``
(the key hashes the mesh, the materials, the constraint and B), so a second
collision of the same body with the same wall does no factorisation. Each
file holds its key, `FORMAT_VERSION` and a checksum of every array
(`modalsuper.cache.content_hash`, by name): a damaged, truncated, forged or
misnamed file is reported with a `CacheWarning`, computed again and replaced;
an unusable cache location warns once and runs uncached
(`modalsuper.cache.usable_cache_dir`). In
memory, the factorisation of K is kept per model (`_MEMO_SIZE` models, dropped
with the model): a tumbling body's contacts, each with its own normal and
candidates, then cost one solve per candidate, not a factorisation each.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

import logging
import warnings
import weakref
import zipfile

from .. import tolerances as tol
from ..cache import atomic_path, content_hash, usable_cache_dir
from ..linalg import factorize_spd
from ..errors import CacheWarning, ModalsuperError

log = logging.getLogger(__name__)

#: Bump when the meaning or the layout of a stored flexibility changes (2: one ``.npz``
#: with its key, version and a checksum, instead of a bare ``.npy``).
FORMAT_VERSION = 2

__all__ = ["contact_flexibility", "residual_flexibility", "ResidualFlexibilityError"]


class ResidualFlexibilityError(ModalsuperError, ValueError):
    """The residual flexibility is not positive semi-definite (a basis that does
    not belong to the model, or modes that are not M-orthonormal)."""


def contact_flexibility(model, B, *, backend=None, cache=False, cache_dir=None) -> np.ndarray:
    """Inertia-relief elastic flexibility at the contact directions, ``B^T G_e B``.

    Parameters
    ----------
    model : FEModel
        Free body or with a rigid insert.
    B : sparse or ndarray, shape (n_dofs, n_c)
        Contact directions (unit normal at each candidate node's DOFs).
    backend : str, optional
        Sparse Cholesky backend (`modalsuper.linalg.factorize_spd`).
    cache : bool, optional
        Read and write the on-disk cache (module docstring).
    cache_dir : str or path-like, optional
        Cache root (default `modalsuper.cache.cache_dir`).

    Returns
    -------
    ndarray, shape (n_c, n_c)
        Symmetric positive semi-definite, m/N.

    Warns
    -----
    CacheWarning
        A cache file that fails its checks (it is computed again and
        replaced), a file that cannot be written, or an unusable cache location
        (once).
    """
    B = sp.csc_matrix(B, dtype=np.float64)
    if not cache:
        return _compute(model, B, backend)
    from ..modal.cache import model_fingerprint

    B.sort_indices()
    key = content_hash("contact-flexibility", FORMAT_VERSION, model.body.points,
                       model.body.cells, model_fingerprint(model), B.indptr, B.indices, B.data)
    folder = usable_cache_dir(cache_dir, sub="contact")
    if folder is None:   # an unusable location: warned once, computed without the cache
        return _compute(model, B, backend)
    path = folder / f"{key}.npz"
    if path.is_file():
        try:
            return _read(path, key, B.shape[1])
        except ValueError as exc:
            warnings.warn(f"contact-flexibility cache file {path} is not usable ({exc}); "
                          "computing it again and replacing it", CacheWarning, stacklevel=2)
    Gc = _compute(model, B, backend)
    try:
        with atomic_path(path) as tmp:
            with open(tmp, "wb") as fh:
                np.savez(fh, **_arrays(key, Gc))
    except OSError as exc:
        warnings.warn(f"contact-flexibility cache file {path} could not be written ({exc}); "
                      "the flexibility is not cached", CacheWarning, stacklevel=2)
    return Gc


def _checksum(arrays) -> str:
    return content_hash("contact-flexibility-file", *(x for name in sorted(arrays)
                                                      for x in (name, arrays[name])))


def _arrays(key, Gc):
    out = {"key": np.array(key), "format_version": np.array(FORMAT_VERSION), "Gc": Gc}
    out["checksum"] = np.array(_checksum(out))
    return out


def _read(path, key, n_c):
    """The stored ``G_c`` of `key`, or ValueError saying what is wrong with the file."""
    try:
        with np.load(path, allow_pickle=False) as f:
            arrays = {k: f[k] for k in f.files}
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile) as exc:
        raise ValueError(f"unreadable ({type(exc).__name__}: {exc})") from None
    stored = str(arrays.pop("checksum", ""))
    if stored != _checksum(arrays):
        raise ValueError("its checksum does not match its contents")
    if "key" not in arrays or "format_version" not in arrays or "Gc" not in arrays:
        raise ValueError("it lacks its key, version or flexibility")
    if int(arrays["format_version"]) != FORMAT_VERSION or str(arrays["key"]) != key:
        raise ValueError("it belongs to another key or version")
    Gc = arrays["Gc"]
    if Gc.dtype != np.float64 or Gc.shape != (n_c, n_c) or not np.all(np.isfinite(Gc)):
        raise ValueError(f"its flexibility has shape {Gc.shape} and dtype {Gc.dtype}, not "
                         f"({n_c}, {n_c}) finite float64")
    return Gc


#: Factorisations kept in memory, per model (`_prepared`): a tumbling body's contacts differ
#: in normal and candidates, not in K. One model: the demo horse's factor holds 60-160 MB.
_MEMO_SIZE = 1
_MEMO = {}


def _prepared(model, backend):
    """The pinned factorisation of K and the H0 pieces of `model`, memoised in memory.

    Keyed by the model object (dropped when it is garbage-collected) and the
    backend; at most `_MEMO_SIZE` models are kept.
    """
    key = (id(model), backend)
    hit = _MEMO.get(key)
    if hit is not None and hit[0]() is model:
        return hit[1]
    K, M = model.reduced()
    R0 = np.asarray(model.rigid_modes_reduced(), dtype=np.float64)
    n_q, n_r = R0.shape
    # M-orthonormal H0 in q
    G = R0.T @ (M @ R0)
    L = sla.cholesky(0.5 * (G + G.T), lower=True)
    phi0 = sla.solve_triangular(L, R0.T, lower=True).T
    # pinned DOFs: H0 restricted to them is invertible
    _, _, piv = sla.qr(phi0.T, mode="economic", pivoting=True)
    pinned = np.sort(piv[:n_r])
    free = np.setdiff1d(np.arange(n_q), pinned)
    Mphi0 = np.asarray(M @ phi0)
    fac = factorize_spd(K[free][:, free].tocsc(), backend=backend)
    prep = (n_q, phi0, free, Mphi0, fac)
    while len(_MEMO) >= _MEMO_SIZE:
        _MEMO.pop(next(iter(_MEMO)))
    _MEMO[key] = (weakref.ref(model), prep)
    weakref.finalize(model, _MEMO.pop, key, None)
    return prep


def _compute(model, B, backend):
    n_q, phi0, free, Mphi0, fac = _prepared(model, backend)
    Br_sp = (model.T.T @ B).tocsc() if model.T is not None else B
    Br = Br_sp.toarray()
    F = Br - Mphi0 @ (phi0.T @ Br)          # balanced: no reactions at the pins
    X = np.zeros((n_q, Br.shape[1]))
    X[free] = fac.solve(np.ascontiguousarray(F[free]))
    X -= phi0 @ (Mphi0.T @ X)               # M-orthogonal to H0
    Gc = np.asarray(Br_sp.T @ X)            # B is sparse: only the rows it touches
    return 0.5 * (Gc + Gc.T)


def residual_flexibility(Gc, Wc_el, omega, *, return_max=False):
    """``Gc - Wc_el diag(omega^-2) Wc_el^T``, checked PSD and cleaned of rounding.

    Parameters
    ----------
    Gc : ndarray, shape (n_c, n_c)
        `contact_flexibility`, m/N.
    Wc_el : ndarray, shape (n_c, N)
        The kept elastic modes at the contact directions (``B^T phi``).
    omega : ndarray, shape (N,)
        Their circular frequencies, rad/s (> 0).
    return_max : bool, optional
        Also return the largest eigenvalue of the result (m/N), known from
        its eigen-decomposition.

    Returns
    -------
    ndarray, shape (n_c, n_c)
        Symmetric PSD, m/N (with `return_max`: ``(R, largest eigenvalue)``).

    Raises
    ------
    ResidualFlexibilityError
        An eigenvalue below ``-RESIDUAL_PSD_RTOL`` times the largest of Gc.
    """
    R = Gc - (Wc_el / omega**2) @ Wc_el.T
    R = 0.5 * (R + R.T)
    lam, V = np.linalg.eigh(R)
    scale = max(float(np.abs(np.linalg.eigvalsh(Gc)).max()) if Gc.size else 0.0, 1e-300)
    if lam.size and lam.min() < -tol.RESIDUAL_PSD_RTOL * scale:
        raise ResidualFlexibilityError(
            f"the residual flexibility has an eigenvalue {lam.min():.3e} m/N, below "
            f"-{tol.RESIDUAL_PSD_RTOL:g} of the flexibility's largest {scale:.3e} m/N: the "
            "modes do not belong to this model (or are not M-orthonormal)")
    lam = np.maximum(lam, 0.0)
    R = (V * lam) @ V.T
    if return_max:
        return R, float(lam.max()) if lam.size else 0.0
    return R
