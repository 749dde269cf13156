"""Export of mode shapes for ParaView (VTU through meshio)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..cache import atomic_path
from ..errors import InputError

__all__ = ["write_modes_vtu"]


def write_modes_vtu(body, basis, path, *, rigid: bool = True) -> Path:
    """Write the mesh with every mode shape as point data.

    Parameters
    ----------
    body : Body
        The body the basis was computed on (``basis.phi`` has ``3 * n_points`` rows).
    basis : ModalBasis
    path : str or path-like
        A ``.vtu`` file.
    rigid : bool, optional
        Also write the columns of H0 (``rigid_<label>``).

    Returns
    -------
    Path

    Notes
    -----
    Elastic modes are named ``mode_001_0.70752Hz`` ... (number from 1, then
    the frequency in Hz to 6 digits: VTU keeps no field data through meshio,
    so the name carries it). In ParaView, "Warp By Vector" on a mode and an
    animation of the scale factor shows it moving.

    The arrays are written uncompressed (base64 binary): zlib shrank the
    demo's mode shapes by 9 % only (float64 mantissas do not compress) and
    took about 0.75 s of the 0.85 s a 100-mode file of 11 510 nodes costs to
    write (meshio, measured on the demo's body.vtu).
    """
    import meshio

    path = Path(path)
    if path.suffix.lower() != ".vtu":
        raise InputError(f"path must end in .vtu, got {str(path)!r}")
    n = body.n_points
    if basis.phi.shape[0] != 3 * n:
        raise InputError(
            f"the basis has {basis.phi.shape[0]} DOFs but the body has 3 * {n} = {3 * n}"
        )
    data = {}
    for k, (num, f) in enumerate(zip(basis.mode_numbers, basis.freq)):
        data[f"mode_{int(num):03d}_{f:.6g}Hz"] = basis.phi[:, k].reshape(n, 3)
    if rigid:
        for k, label in enumerate(basis.rigid_labels):
            data[f"rigid_{label}"] = basis.phi0[:, k].reshape(n, 3)
    ctype = "tetra" if body.order == 1 else "tetra10"
    mesh = meshio.Mesh(np.asarray(body.points), [(ctype, np.asarray(body.cells))], point_data=data)
    with atomic_path(path) as tmp:  # renamed into place when complete
        meshio.write(tmp, mesh, file_format="vtu", compression=None)
    return path
