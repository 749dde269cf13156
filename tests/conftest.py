"""Fixtures shared by several test files: each body, model or basis is built once per session.

Bodies, models and bases are frozen values (transforms return new objects), so one object
shared by many tests is the same as one built in each of them, only cheaper.
"""

import pytest


@pytest.fixture(scope="session")
def coarse_horse():
    """The built-in P2 horse at ``h = 0.15`` (34 773 DOFs; needs gmsh)."""
    pytest.importorskip("gmsh", reason="the horse needs the optional gmsh extra")
    from modalsuper.geometry import horse

    return horse(h=0.15, order=2)
