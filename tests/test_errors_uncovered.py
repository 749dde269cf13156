"""User errors of docs/errors.md that no other test raised: each bad input, its class and message.

One case per catalogue entry (issue 16, item 7). Each case is the smallest input that reaches the
check; the scene cases start from the example scene (`modalsuper.workflows.scene.EXAMPLE`), which is
valid, and break one key.
"""

import copy
import sys

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

import numpy as np
import pytest

from modalsuper.errors import InputError, InputTypeError
from modalsuper.geometry.body import Body, MeshError
from modalsuper.workflows.scene import EXAMPLE, Scene, SceneError


def _example():
    return tomllib.loads(EXAMPLE)


def _set(path, value):
    """A change of the example scene: ``path`` = value (``None`` deletes the key)."""
    def change(d):
        *head, last = path
        for k in head:
            d = d[k]
        if value is None:
            del d[last]
        else:
            d[last] = value
    return change


def _mesh_body(d):
    d["body"] = {"mesh": "bar.vtu"}


def _both(*changes):
    def change(d):
        for c in changes:
            c(d)
    return change


@pytest.mark.parametrize("change, match", [
    (_set(("body",), {"shape": "bar", "L": "long"}), r"\[body\] L must be a number, got 'long'"),
    (_set(("body", "merge_nodes"), True), r"merge_nodes = true applies to a mesh file"),
    (_both(_mesh_body, _set(("body", "mesh"), 3)), r"\[body\] mesh must be a string path, got 3"),
    (_both(_mesh_body, _set(("body", "L"), 1.0)),
     r"unknown key\(s\) \['L'\] in \[body\] with mesh = \.\.\.; shape parameters only apply"),
    (_set(("body", "insert"), {"box": [[0, 0, 0]]}),
     r"\[body.insert\] box must be \[\[x0, y0, z0\], \[x1, y1, z1\]\], got \[\[0, 0, 0\]\]"),
    (_set(("body", "insert"), {"box": [[0, 0, 0], [1, 1, 1]], "free": [1]}),
     r"\[body.insert\] free must be an array of motion names from \[.*\], got \[1\]"),
    (_set(("body", "insert"), 5), r"\[body.insert\] must be a table, got int"),
    (_set(("modes", "n_modes"), 0), r"\[modes\] n_modes must be positive, got 0"),
    (_set(("modes", "f_cut"), -1.0), r"\[modes\] f_cut must be >= 0, got -1.0"),
    (_set(("load",), {"point": [0, 0, 0]}), r"missing required key 'kind' in \[load\]"),
    (_set(("load", "history"), [[0.0, 0.0], [1.0, 1.0]]),
     r"\[load\] history = \[\[t, f\], \.\.\.\] excludes shape, duration, impulse and peak"),
    (_both(*[_set(("load", k), None) for k in ("shape", "duration", "impulse")],
           _set(("load", "history"), [[0.0, 1.0, 2.0]])),
     r"\[load\] history must be an array of \[t, f\] pairs, got \[\[0.0, 1.0, 2.0\]\]"),
    (_both(*[_set(("load", k), None) for k in ("shape", "duration", "impulse")],
           _set(("load", "history"), [])),
     r"\[load\] history must hold at least two \[t, f\] pairs, got \[\]"),
    (_set(("load", "duration"), None), r"missing required key 'duration' in \[load\] \(kind"),
    (_set(("motion",), {"frame": "spinning"}), r"\[motion\] frame must be one of \[.*\], got 'spinning'"),
    (_both(_set(("motion",), {"frame": "floating"}),
           _set(("body", "insert"), {"box": [[0, 0, 0], [0.1, 0.1, 0.1]]})),
     r"\[motion\] frame = 'floating' needs a free body, but \[body.insert\] constrains it"),
    (_both(_set(("motion",), {"frame": "floating-coupled"}),
           _set(("load",), {"kind": "wall", "speed": 1.0})),
     r"frame = 'floating-coupled' is not available with \[load\] kind = \"wall\""),
    (_set(("time", "times"), [0.0, 1.0]), r"\[time\] times = \[\.\.\.\] excludes t_end and fs"),
    (_both(_set(("time",), {"times": []})),
     r"\[time\] times must be a non-empty array of numbers, got \[\]"),
    (_set(("time", "fs"), -1.0), r"\[time\] fs must be positive, got -1.0"),
    (_set(("sensors",), []), r"\[\[sensors\]\] is empty: a scene needs at least one sensor"),
    (_set(("load", "direction"), [1.0, 0.0]),
     r"\[load\] direction must be an array of 3 numbers, got \[1.0, 0.0\]"),
    (_set(("load", "point"), None), r"\[load\] needs exactly one of \['point', 'landmark', 'node_set'\]"),
])
def test_scene_errors_of_the_catalogue(tmp_path, change, match):
    d = _example()
    change(d)
    with pytest.raises(SceneError, match=match):
        Scene.from_dict(d, base_dir=tmp_path)


def test_a_scene_that_is_not_toml(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text("[body\nshape = 'bar'\n")
    with pytest.raises(SceneError, match=r"s.toml: not valid TOML: "):
        Scene.from_toml(path)


def test_the_example_scene_is_valid(tmp_path):
    """The cases above each break a scene that is valid before the change."""
    scene = Scene.from_dict(copy.deepcopy(_example()), base_dir=tmp_path)
    assert scene.body["shape"] == "bar"
