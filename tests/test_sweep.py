"""``modalsuper sweep`` (issue 18, item 4): scene sweeps on Dask.

- the grid: assignments, their Cartesian product, the point's scene (a TOML round trip);
- the shared basis: a uniform change of E and rho is `scaled_basis` of the first solve
  (oracle: a fresh eigen-solve of the scaled model; frequencies to 1e-10 relative, the
  subspace to 1e-8, M-orthonormal for the new mass to 1e-12), and the planner solves once;
- the sweep itself (needs dask.distributed; skipped without it): a bar hitting a wall at three
  speeds on a LocalCluster of 2 workers, each point's results.h5 equal to what ``modalsuper
  run`` of that point's scene writes (every dataset and attribute but the timings and the
  start time; to 1e-12 of each array's scale), plus a point with a bad value that is a failed
  row while the others run.
"""

from __future__ import annotations

import csv
import json
import tomllib

import h5py
import numpy as np
import pytest

from modalsuper.errors import InputError
from modalsuper.fem.model import FEModel, Material
from modalsuper.geometry.io import save
from modalsuper.geometry.structured import box_mesh
from modalsuper.modal.basis import ModalBasis
from modalsuper.workflows import sweep as sw
from modalsuper.workflows.scene import Scene

WALL_SCENE = """
[body]
mesh = "bar.vtu"

[material]
E = 1.0e6
nu = 0.3
rho = 1000.0

[modes]
n_modes = 12

[load]
kind = "wall"
speed = 0.1
normal = [1.0, 0.0, 0.0]

[time]
t_end = 0.5
fs = 400.0

[motion]
frame = "linear"

[[sensors]]
name = "tip"
point = [1.0, 0.05, 0.05]
quantity = "velocity"
"""


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    d = tmp_path_factory.mktemp("sweep")
    save(box_mesh(1.0, 0.1, 0.1, n=(6, 1, 1), order=2), d / "bar.vtu")
    (d / "wall.toml").write_text(WALL_SCENE)
    return d


# -- the grid ------------------------------------------------------------------------------
def test_assignments_and_their_product():
    assert sw.parse_assignment("material.E=1e6, 2e6") == ("material.E", [1e6, 2e6])
    assert sw.parse_assignment("modes.n_modes=10,20")[1] == [10, 20]
    pts = sw.sweep_points([("load.speed", [0.1, 0.2]), ("material.E", [1, 2, 3])])
    assert len(pts) == 6 and pts[1] == {"load.speed": 0.1, "material.E": 2}
    for bad, match in [("load.speed", "must be KEY=V1,V2"), ("speed=1", "must be table.key"),
                       ("load.speed=1,,2", "without empty ones"), ("a..b=1", "table.key")]:
        with pytest.raises(InputError, match=match):
            sw.parse_assignment(bad)
    with pytest.raises(InputError, match="names a key more than once"):
        sw.sweep_points([("a.b", [1]), ("a.b", [2])])
    with pytest.raises(InputError, match="at least one --set"):
        sw.sweep_points([])


def test_point_scene_round_trips_through_toml(folder):
    data = tomllib.loads(WALL_SCENE)
    d = sw.point_scene_data(data, {"load.speed": 0.3, "body.insert.free": ["x"]},
                            base_dir=folder)
    assert data["load"]["speed"] == 0.1                     # the base is not changed
    assert d["load"]["speed"] == 0.3 and d["body"]["insert"] == {"free": ["x"]}
    assert d["body"]["mesh"] == str((folder / "bar.vtu").resolve())
    assert tomllib.loads(sw.dump_toml(d)) == d
    with pytest.raises(InputError, match=r"\[load.speed\] is not a table"):
        sw.point_scene_data(data, {"load.speed.x": 1.0})


# -- the shared basis ---------------------------------------------------------------------
def test_scaled_basis_is_the_eigen_solve_of_the_scaled_model():
    body = box_mesh(1.0, 0.3, 0.2, n=(6, 2, 2), order=2)
    a, b = 2.5, 0.4
    m0 = FEModel.from_body(body, Material(1e6, 0.3, 1000.0))
    m1 = FEModel.from_body(body, Material(a * 1e6, 0.3, b * 1000.0))
    ref = ModalBasis.compute(m1, n_modes=15)                # the oracle: a new solve
    got = sw.scaled_basis(ModalBasis.compute(m0, n_modes=15), E_factor=a, rho_factor=b)
    assert np.max(np.abs(got.omega - ref.omega) / ref.omega) < 1e-10
    M = m1.M
    np.testing.assert_allclose(got.phi.T @ (M @ got.phi), np.eye(15), atol=1e-12)
    np.testing.assert_allclose(got.phi0.T @ (M @ got.phi0), np.eye(6), atol=1e-12)
    R = got.phi - ref.phi @ (ref.phi.T @ (M @ got.phi))
    assert np.sqrt(max(np.linalg.eigvalsh(R.T @ (M @ R)).max(), 0.0)) < 1e-8
    assert got.info["scaled"] == {"E_factor": a, "rho_factor": b,
                                  "from_solver": ref.info["solver"]}
    cut = sw.scaled_basis(got, E_factor=1.0, rho_factor=1.0, f_max=float(got.freq[4]))
    assert cut.n_modes == 5
    with pytest.raises(InputError, match="rho_factor must be a positive number, got -1"):
        sw.scaled_basis(got, E_factor=1.0, rho_factor=-1)


def test_planner_solves_once_per_body_and_scales_for_E_and_rho(folder, monkeypatch, tmp_path):
    calls = []
    real = ModalBasis.compute.__func__

    def counting(cls, model, **kw):
        calls.append(model.materials)
        return real(cls, model, **kw)

    monkeypatch.setattr(ModalBasis, "compute", classmethod(counting))
    base = tomllib.loads(WALL_SCENE)
    scenes = {}
    for i, pt in enumerate([{"material.E": 1e6}, {"material.E": 4e6, "material.rho": 2000.0},
                            {"material.E": 1e6, "load.speed": 0.3}]):
        scenes[i] = Scene.from_dict(sw.point_scene_data(base, pt, base_dir=folder))
    planned, failed = sw._bases(scenes, cache_dir=tmp_path, say=lambda m: None)
    assert not failed and len(calls) == 1                   # one eigen-solve for three points
    assert planned[0][1] == "computed" and planned[2][1] == "shared"
    assert planned[1][1].startswith("scaled (E x 4, rho x 2)")
    b0, b1 = planned[0][0][1], planned[1][0][1]
    np.testing.assert_allclose(b1.omega, np.sqrt(2.0) * b0.omega, rtol=1e-15)
    assert planned[1][0][0] != planned[0][0][0]             # stored under the scaled model's key


# -- the sweep on Dask ---------------------------------------------------------------------------
def _h5(path):
    """Every dataset and attribute of a results.h5, but timings and the start time."""
    out = {}
    with h5py.File(path, "r") as f:
        def visit(name, obj):
            if isinstance(obj, h5py.Dataset):
                out[name] = np.asarray(obj)
            for k, v in obj.attrs.items():
                out[f"{name}@{k}"] = v
        f.visititems(visit)
        for k, v in f.attrs.items():
            out[f"@{k}"] = v
    out.pop("@timings_s")
    info = json.loads(out.pop("@info"))
    for k in ("started_utc", "cache_hit"):
        info.pop(k)
    out["@info"] = info
    return out


def test_wall_sweep_on_a_local_cluster_matches_single_runs(folder, tmp_path, monkeypatch):
    pytest.importorskip("dask.distributed", reason="the sweep needs the 'distributed' extra")
    from modalsuper.cli.main import main

    monkeypatch.setenv("MODALSUPER_CACHE_DIR", str(tmp_path / "cache"))
    messages = []
    res = sw.run_sweep(folder / "wall.toml", ["load.speed=0.05,0.1,0.2,fast"], tmp_path / "out",
                       n_workers=2, progress=messages.append)
    rows = list(csv.DictReader(open(res.csv)))
    assert [r["load.speed"] for r in rows] == ["0.05", "0.1", "0.2", "fast"]
    assert [r["status"] for r in rows] == ["ok", "ok", "ok", "failed"] and res.n_failed == 1
    assert "[load] speed must be" in rows[3]["error"]
    assert sum(m.startswith("point ") and "/4 " in m for m in messages) == 4   # one per point
    assert [r["worker_eigensolve"] for r in rows[:3]] == ["False"] * 3
    assert [r["basis"] for r in rows[:3]] == ["computed", "shared", "shared"]
    for r in rows[:3]:
        assert int(r["n_episodes"]) >= 1 and float(r["tip.peak"]) > 0 and r["tip.modes"]
    # the contact scales with the speed: impulse and peak velocity in proportion
    imp = np.array([float(r["contact_impulse_Ns"]) for r in rows[:3]])
    np.testing.assert_allclose(imp / imp[0], [1.0, 2.0, 4.0], rtol=1e-9)
    for i, r in enumerate(rows[:3]):
        point = tmp_path / "out" / f"point-{i:04d}"
        single = tmp_path / f"single-{i}"
        assert main(["run", str(point / "scene.toml"), "--out", str(single), "--quiet"]) == 0
        a, b = _h5(point / "results.h5"), _h5(single / "results.h5")
        assert a.keys() == b.keys()
        for k in a:
            if isinstance(a[k], np.ndarray) and a[k].dtype.kind == "f":
                scale = max(float(np.abs(b[k]).max(initial=0.0)), 1e-300)
                np.testing.assert_allclose(a[k], b[k], rtol=0, atol=1e-12 * scale, err_msg=k)
            elif isinstance(a[k], np.ndarray):
                np.testing.assert_array_equal(a[k], b[k], err_msg=k)
            else:
                assert a[k] == b[k], k


def test_without_dask_the_sweep_says_how_to_install(folder, tmp_path, monkeypatch, capsys):
    import sys

    from modalsuper.cli.main import main

    monkeypatch.setitem(sys.modules, "dask.distributed", None)     # import fails as if absent
    with pytest.raises(sw.DaskUnavailableError, match=r'pip install "modalsuper\[distributed\]"'):
        sw.run_sweep(folder / "wall.toml", ["load.speed=0.1"], tmp_path / "o")
    rc = main(["sweep", str(folder / "wall.toml"), "--set", "load.speed=0.1", "--out",
               str(tmp_path / "o")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "modalsuper[distributed]" in err[0]
    assert not (tmp_path / "o").exists()                   # refused before anything is written


def test_bad_sweep_arguments_are_refused_before_any_run(folder, tmp_path):
    pytest.importorskip("dask.distributed", reason="the sweep needs the 'distributed' extra")
    with pytest.raises(InputError, match="n_workers must be a positive integer, got 0"):
        sw.run_sweep(folder / "wall.toml", ["load.speed=0.1"], tmp_path / "o", n_workers=0)
    (tmp_path / "file").write_text("")
    with pytest.raises(InputError, match="is a file, not a folder"):
        sw.run_sweep(folder / "wall.toml", ["load.speed=0.1"], tmp_path / "file")


def test_a_scheduler_address_and_workers_without_the_clients_cache(folder, tmp_path,
                                                                    monkeypatch):
    """The cluster path: Client(address); the worker's cache is its own and empty, so its
    cache hit proves the basis was shipped, not found on a shared disk."""
    pytest.importorskip("dask.distributed", reason="the sweep needs the 'distributed' extra")
    from dask.distributed import LocalCluster

    monkeypatch.setenv("MODALSUPER_CACHE_DIR", str(tmp_path / "client-cache"))
    worker_cache = tmp_path / "worker-cache"
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None,
                      env={"MODALSUPER_CACHE_DIR": str(worker_cache)}) as cluster:
        res = sw.run_sweep(folder / "wall.toml", ["load.speed=0.1"], tmp_path / "out",
                           scheduler=cluster.scheduler_address)
    (row,) = res.rows
    assert row["status"] == "ok", row
    assert row["worker_eigensolve"] is False
    assert len(list((worker_cache / "bases").glob("*.h5"))) == 1


def test_cli_bad_assignment_is_one_line_exit_2(folder, tmp_path, capsys):
    pytest.importorskip("dask.distributed", reason="the sweep needs the 'distributed' extra")
    from modalsuper.cli.main import main

    rc = main(["sweep", str(folder / "wall.toml"), "--set", "speed=0.1", "--out",
               str(tmp_path / "o")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "--set key must be table.key" in err[0]
    assert not (tmp_path / "o").exists()


def test_a_sweep_with_failed_points_exits_3_not_the_bug_code(monkeypatch, capsys):
    from types import SimpleNamespace

    from modalsuper.cli import sweep as cli_sweep
    from modalsuper.cli.main import main
    from modalsuper.workflows import sweep as wf_sweep

    def ran(scene, assignments, out, **kwargs):
        return SimpleNamespace(rows=[{}, {}], n_failed=n_failed, csv=out / "sweep.csv")

    monkeypatch.setattr(wf_sweep, "run_sweep", ran)
    for n_failed, code in ((1, cli_sweep.EXIT_POINTS_FAILED), (0, 0)):
        assert main(["sweep", "bar-tap", "--set", "load.impulse=1,2", "--out", "o"]) == code
    assert cli_sweep.EXIT_POINTS_FAILED == 3
    assert "2 point(s), 0 failed" in capsys.readouterr().out
