"""On-disk cache of meshed built-in shapes.

A mesh is stored as one ``.npz`` file named by the SHA-256 of everything that
determines it: the shape's name, all its parameters (exact float reprs), the
mesh size and order, the gmsh version and `FORMAT_VERSION`. Bump
`FORMAT_VERSION` whenever the geometry code or the stored layout changes, so
old files are never read as if they were current.

Location: the ``meshes`` sub-folder of `modalsuper.cache.cache_dir`. Files
are written atomically (`modalsuper.cache.atomic_path`); a file that cannot be
read back is reported with a `CacheWarning` and the mesh is rebuilt.
"""

from __future__ import annotations

import hashlib
import json
import logging
import warnings
from pathlib import Path
from typing import Callable

import numpy as np

from ... import cache as _cache
from ..body import Body
from ..validate import check_body
from ...errors import CacheWarning, InputError

__all__ = ["FORMAT_VERSION", "cache_dir", "cache_key", "cached_body", "save_body", "load_body"]

log = logging.getLogger(__name__)

#: Version of the geometry code and file layout; part of every cache key.
FORMAT_VERSION = 2



def cache_dir() -> Path:
    """The folder holding cached shape meshes: `modalsuper.cache.cache_dir` + ``meshes``."""
    return _cache.cache_dir(sub="meshes")


def cache_key(kind: str, params: dict, gmsh_version: str) -> str:
    """SHA-256 hex digest naming the mesh of shape `kind` with `params`.

    Parameters
    ----------
    kind : str
        Shape name, for example ``"horse"``.
    params : dict
        Every parameter that changes the mesh; values must be JSON-serialisable
        (floats are written with their exact repr).
    gmsh_version : str
        The gmsh version that meshes.

    Returns
    -------
    str
        64 hexadecimal characters.
    """
    payload = {"kind": kind, "params": params, "gmsh": gmsh_version, "format": FORMAT_VERSION}
    text = json.dumps(payload, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def save_body(path: Path, body: Body, meta: str = "") -> None:
    """Write `body` to `path` (``.npz``) atomically (`modalsuper.cache.atomic_path`)."""
    arrays = {"points": body.points, "cells": body.cells, "meta": np.array(meta)}
    for prefix, mapping in (("region", body.regions), ("landmark", body.landmarks),
                            ("node_set", body.node_sets)):
        for name, value in mapping.items():
            arrays[f"{prefix}/{name}"] = value
    with _cache.atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            np.savez(f, **arrays)


def load_body(path: Path, meta: str = "") -> Body:
    """Read a `Body` written by `save_body` and check it (`check_body`).

    Raises
    ------
    Exception
        Any error of reading, of a missing array, of a `meta` mismatch or of
        `check_body`: the caller treats it as a corrupted file.
    """
    with np.load(path, allow_pickle=False) as z:
        if str(z["meta"]) != meta:
            raise InputError("the stored parameters do not match the file name")
        groups = {"region": {}, "landmark": {}, "node_set": {}}
        for name in z.files:
            prefix, _, rest = name.partition("/")
            if rest:
                groups[prefix][rest] = z[name]
        body = Body(z["points"], z["cells"], regions=groups["region"],
                    landmarks=groups["landmark"], node_sets=groups["node_set"])
    return check_body(body)


def cached_body(kind: str, params: dict, build: Callable[[], Body], *, cache: bool,
                gmsh_version: Callable[[], str]) -> Body:
    """Return the cached mesh of (`kind`, `params`) or build, store and return it.

    Parameters
    ----------
    kind : str
        Shape name.
    params : dict
        All parameters that determine the mesh (JSON-serialisable).
    build : callable
        ``build() -> Body``, run on a cache miss (or with ``cache=False``).
    cache : bool
        False: always build, never read or write files.
    gmsh_version : callable
        Returns the gmsh version string (only called when caching).

    Returns
    -------
    Body
    """
    if not cache:
        return build()
    meta = json.dumps({"kind": kind, "params": params}, sort_keys=True)
    folder = _cache.usable_cache_dir(sub="meshes", write=False)
    if folder is None:  # an unusable cache location: warned once, meshed without the cache
        return build()
    path = folder / f"{kind}-{cache_key(kind, params, gmsh_version())}.npz"
    if path.exists():
        try:
            body = load_body(path, meta)
            log.debug("mesh cache hit: %s", path)
            return body
        except Exception as exc:  # noqa: BLE001 - any unreadable file is remeshed
            warnings.warn(
                f"cached mesh {path} is unreadable or corrupted ({type(exc).__name__}: {exc}); "
                "remeshing and overwriting it",
                CacheWarning,
                stacklevel=3,
            )
    body = build()
    try:
        save_body(path, body, meta)
    except OSError as exc:
        warnings.warn(f"could not write the mesh cache file {path}: {exc}", CacheWarning,
                      stacklevel=3)
    return body
