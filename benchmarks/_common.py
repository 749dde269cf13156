"""Helpers shared by the benchmark scripts: the machine line and CSV output."""

from __future__ import annotations

import csv
import os
import platform

import numpy as np


def machine() -> str:
    """One line describing the machine and the library versions."""
    import numba
    import scipy
    import skfem

    cpu = platform.processor() or "?"
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next(line.split(":", 1)[1].strip() for line in f if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return (f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, "
            f"numpy {np.__version__}, scipy {scipy.__version__}, scikit-fem "
            f"{getattr(skfem, '__version__', '?')}, numba {numba.__version__}")


def write_csv(rows, path) -> None:
    """Write a list of dicts (same keys) as CSV and say where."""
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    print(f"wrote {path}")
