"""On-disk cache of expensive results, keyed by a content hash.

Location, first that is set: the ``cache_dir`` argument of the caller, the
environment variable ``MODALSUPER_CACHE_DIR``, the user cache folder
(``$XDG_CACHE_HOME/modalsuper``, by default ``~/.cache/modalsuper``;
``%LOCALAPPDATA%\\modalsuper\\Cache`` on Windows; ``~/Library/Caches/modalsuper``
on macOS). Sub-folders: ``meshes/`` (built-in shapes), ``bases/`` (modal bases). Files are written atomically (a temporary file in the
same folder, then `os.replace`), so a reader never sees half a file.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

__all__ = ["cache_dir", "content_hash", "atomic_path"]

ENV_VAR = "MODALSUPER_CACHE_DIR"


def cache_dir(path=None, *, sub: str = "") -> Path:
    """The cache folder (created if missing).

    Parameters
    ----------
    path : str or path-like, optional
        Explicit location; wins over the environment.
    sub : str, optional
        A sub-folder (``"meshes"``, ``"bases"``).
    """
    if path is None:
        path = os.environ.get(ENV_VAR)
    if path is None:
        path = _user_cache_dir()
    p = Path(path) / sub if sub else Path(path)
    p.mkdir(parents=True, exist_ok=True)
    return p


def _user_cache_dir() -> Path:
    """The platform's user cache folder for modalsuper."""
    home = Path.home()
    if sys.platform.startswith("win"):
        return Path(os.environ.get("LOCALAPPDATA", home / "AppData" / "Local")) / "modalsuper" / "Cache"
    if sys.platform == "darwin":
        return home / "Library" / "Caches" / "modalsuper"
    return Path(os.environ.get("XDG_CACHE_HOME") or home / ".cache") / "modalsuper"


def content_hash(*parts) -> str:
    """SHA-256 (hex, 32 characters) of arrays, numbers, strings and JSON-able values.

    Arrays contribute their dtype, shape and bytes (C order), also inside
    lists and dicts (there through the SHA-256 of their bytes, never their
    ``repr``, which numpy abbreviates above 1000 elements), so the same values
    always give the same key and any change of a value changes it.

    >>> import numpy as np
    >>> a = np.zeros(5000)
    >>> b = a.copy(); b[2500] = 1.0
    >>> content_hash([a]) != content_hash([b]), content_hash(a) != content_hash(b)
    (True, True)
    """
    h = hashlib.sha256()
    for part in parts:
        if isinstance(part, np.ndarray):
            a = np.ascontiguousarray(part)
            h.update(f"nd:{a.dtype.str}:{a.shape}".encode())
            h.update(a.tobytes())
        else:
            h.update(json.dumps(part, sort_keys=True, default=_json_part).encode())
        h.update(b"\x00")
    return h.hexdigest()[:32]


def _json_part(x):
    """JSON stand-in of a value json cannot encode: an array by its dtype, shape and digest."""
    if isinstance(x, np.ndarray):
        a = np.ascontiguousarray(x)
        return {"nd": a.dtype.str, "shape": list(a.shape),
                "sha256": hashlib.sha256(a.tobytes()).hexdigest()}
    if isinstance(x, np.generic):
        return x.item()
    return repr(x)


class atomic_path:
    """Context manager giving a temporary path that replaces `target` on success.

    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> with atomic_path(d / "x.txt") as tmp:
    ...     _ = tmp.write_text("ok")
    >>> (d / "x.txt").read_text()
    'ok'
    """

    def __init__(self, target):
        self.target = Path(target)

    def __enter__(self) -> Path:
        self.target.parent.mkdir(parents=True, exist_ok=True)
        fd, name = tempfile.mkstemp(prefix=self.target.name + ".", suffix=".tmp",
                                    dir=self.target.parent)
        os.close(fd)
        self.tmp = Path(name)
        return self.tmp

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            os.chmod(self.tmp, 0o644)  # mkstemp makes 0600; a shared cache should be readable
            os.replace(self.tmp, self.target)
        else:
            self.tmp.unlink(missing_ok=True)
        return False
