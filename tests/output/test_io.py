"""Tests for warp_sph.io: .vtp snapshots, .pvd collections and the run directory."""

from __future__ import annotations

import csv
import json
import os
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import pyvista as pv

from warp_sph.io import vtk as vtkio
from warp_sph.io.pvd import PvdCollection
from warp_sph.io.run_directory import RunDirectory
from warp_sph.io.vtk import read_snapshot, write_snapshot


def _fields(n: int, d: int, seed: int = 0) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    rng = np.random.default_rng(seed)
    pos = rng.standard_normal((n, d))
    data = {
        "density": rng.random(n),
        "velocity": rng.standard_normal((n, d)),
        "pressure": rng.random(n).astype(np.float32),
        "entropy": rng.random(n),
        "internal_energy": rng.random(n),
        "mass": np.full(n, 1.0 / 3.0),
        "smoothing_length": rng.random(n) + 0.1,
        "particle_id": np.arange(n, dtype=np.int64) * 7,
    }
    return pos, data


def _pvd_datasets(path: Path) -> list[tuple[float, str]]:
    root = ET.parse(path).getroot()
    assert root.tag == "VTKFile" and root.get("type") == "Collection"
    return [(float(ds.get("timestep")), ds.get("file")) for ds in root.find("Collection").iter("DataSet")]


# --- snapshots --------------------------------------------------------------


@pytest.mark.parametrize("d", [1, 2, 3])
def test_snapshot_round_trip(tmp_path, d):
    n = 17
    pos, data = _fields(n, d)
    t = 0.1 + 0.2  # not representable in short decimal form: checks exactness
    path = tmp_path / "snap.vtp"
    write_snapshot(path, pos, data, t)

    pos3, got, time = read_snapshot(path)
    assert time == t
    assert pos3.shape == (n, 3)
    np.testing.assert_array_equal(pos3[:, :d], pos)
    np.testing.assert_array_equal(pos3[:, d:], 0.0)

    assert set(got) == set(data)
    for name, values in data.items():
        if values.ndim == 2:
            assert got[name].shape == (n, 3), name
            np.testing.assert_array_equal(got[name][:, :d], values)
            np.testing.assert_array_equal(got[name][:, d:], 0.0)
        else:
            assert got[name].shape == (n,), name
            np.testing.assert_array_equal(got[name], values)
        assert got[name].dtype == values.dtype, name

    mesh = pv.read(path)
    assert mesh.n_verts == n  # one vertex cell per particle
    assert mesh.field_data["TimeValue"].dtype == np.float64
    assert list(mesh.field_data["TimeValue"]) == [t]
    # no temporary file left behind
    assert sorted(p.name for p in tmp_path.iterdir()) == ["snap.vtp"]


def test_snapshot_is_binary_and_compressed(tmp_path):
    pos, data = _fields(50, 3)
    path = tmp_path / "snap.vtp"
    write_snapshot(path, pos, data, 1.0)
    head = path.read_text(errors="replace")[:2000]
    assert 'format="ascii"' not in head
    assert "vtkZLibDataCompressor" in head


def test_snapshot_empty(tmp_path):
    pos, data = _fields(0, 2)
    path = tmp_path / "empty.vtp"
    write_snapshot(path, pos, data, 2.5)
    pos3, got, time = read_snapshot(path)
    assert pos3.shape == (0, 3)
    assert time == 2.5
    assert set(got) == set(data)
    assert got["velocity"].shape == (0, 3)
    assert got["density"].shape == (0,)


def test_snapshot_overwrite_is_atomic_on_failure(tmp_path, monkeypatch):
    pos, data = _fields(5, 3)
    path = tmp_path / "snap.vtp"
    write_snapshot(path, pos, data, 1.0)
    before = path.read_bytes()

    def boom(self, *a, **k):
        Path(a[0]).write_bytes(b"<trunc")  # simulate a partial write, then a crash
        raise RuntimeError("disk full")

    monkeypatch.setattr(pv.PolyData, "save", boom)
    with pytest.raises(RuntimeError, match="disk full"):
        write_snapshot(path, pos * 2, data, 2.0)
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["snap.vtp"]


@pytest.mark.parametrize(
    "positions, point_data, name",
    [
        (np.zeros((4, 4)), {}, "positions"),
        (np.zeros(4), {}, "positions"),
        (np.zeros((4, 2)), {"density": np.zeros(3)}, "density"),
        (np.zeros((4, 2)), {"velocity": np.zeros((4, 3))}, "velocity"),
        (np.zeros((4, 3)), {"velocity": np.zeros((4, 3, 1))}, "velocity"),
        (np.zeros((4, 3)), {"density": np.zeros(4), "pressure": np.zeros((5,))}, "pressure"),
    ],
)
def test_snapshot_bad_shapes(tmp_path, positions, point_data, name):
    path = tmp_path / "bad.vtp"
    with pytest.raises(ValueError, match=name):
        write_snapshot(path, positions, point_data, 0.0)
    assert not path.exists()


# --- pvd ------------------------------------------------------------------


def test_pvd_add_relative_and_parseable(tmp_path):
    pvd = PvdCollection(tmp_path / "sim.pvd")
    (tmp_path / "snaps").mkdir()
    times = [0.0, 0.1, 0.30000000000000004, 1e-300 + 1.0, 2.5]
    pos, data = _fields(3, 2)
    for i, t in enumerate(times):
        snap = tmp_path / "snaps" / f"s{i}.vtp"
        write_snapshot(snap, pos, data, t)
        pvd.add(t, snap)
        ds = _pvd_datasets(tmp_path / "sim.pvd")  # parseable after every add
        assert [t_ for t_, _ in ds] == times[: i + 1]
    for t, f in ds:
        assert not os.path.isabs(f)
        assert f.startswith("snaps/")
        assert (tmp_path / f).is_file()
    assert pvd.entries() == ds
    root = ET.parse(tmp_path / "sim.pvd").getroot()
    first = root.find("Collection").find("DataSet")
    assert first.get("group") == "" and first.get("part") == "0"


def test_pvd_rejects_non_increasing_time(tmp_path):
    pvd = PvdCollection(tmp_path / "sim.pvd")
    pvd.add(1.0, tmp_path / "a.vtp")
    with pytest.raises(ValueError, match="truncate_after"):
        pvd.add(1.0, tmp_path / "b.vtp")
    assert len(_pvd_datasets(tmp_path / "sim.pvd")) == 1


def test_pvd_load_round_trip_and_truncate(tmp_path):
    path = tmp_path / "sim.pvd"
    pvd = PvdCollection(path)
    times = [0.0, 0.1, 0.2, 1.0 / 3.0, 0.7]
    for i, t in enumerate(times):
        pvd.add(t, tmp_path / "snapshots" / f"snapshot_{i:05d}.vtp")

    loaded = PvdCollection.load(path)
    assert loaded.entries() == pvd.entries()
    assert [t for t, _ in loaded.entries()] == times

    loaded.truncate_after(0.2)
    assert [t for t, _ in loaded.entries()] == [0.0, 0.1, 0.2]
    assert [t for t, _ in _pvd_datasets(path)] == [0.0, 0.1, 0.2]
    # resuming after truncation appends again
    loaded.add(0.25, tmp_path / "snapshots" / "snapshot_00003.vtp")
    assert [t for t, _ in PvdCollection.load(path).entries()] == [0.0, 0.1, 0.2, 0.25]
    assert PvdCollection.load(path).entries()[-1][1] == "snapshots/snapshot_00003.vtp"


# --- run directory -------------------------------------------------------------


def test_run_directory_refuses_non_empty(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    (run / "notes.txt").write_text("mine")
    with pytest.raises(FileExistsError) as exc:
        RunDirectory(run)
    msg = str(exc.value)
    assert str(run) in msg
    assert "--overwrite" in msg and "--out" in msg


def test_run_directory_empty_existing_and_new_ok(tmp_path):
    (tmp_path / "empty").mkdir()
    assert RunDirectory(tmp_path / "empty").path == tmp_path / "empty"
    rd = RunDirectory(tmp_path / "a" / "b")
    assert rd.path.is_dir()
    assert rd.pvd_path == tmp_path / "a" / "b" / "sim.pvd"


def test_run_directory_overwrite_keeps_user_files(tmp_path):
    run = tmp_path / "run"
    rd = RunDirectory(run)
    pos, data = _fields(4, 3)
    rd.write_snapshot(0, 0.0, pos, data)
    rd.write_snapshot(1, 0.5, pos, data)
    rd.write_config({"a": 1})
    rd.write_metadata({"device": "cpu"})
    rd.append_totals({"time": 0.0, "mass": 1.0})
    (run / "notes.txt").write_text("mine")
    (run / "plots").mkdir()
    (run / "plots" / "density_00000.png").write_bytes(b"png")  # `warp-sph plot` pictures of the old run
    (run / "plots" / "density.gif").write_bytes(b"gif")
    (run / "plots" / "caption.md").write_text("mine in plots/")
    (run / "snapshots" / "keep.txt").write_text("mine too")

    rd2 = RunDirectory(run, overwrite=True)
    remaining = sorted(str(p.relative_to(run)) for p in run.rglob("*"))
    assert remaining == ["notes.txt", "plots", "plots/caption.md", "snapshots", "snapshots/keep.txt"]
    assert rd2.pvd.entries() == []

    (run / "snapshots" / "keep.txt").unlink()
    (run / "plots" / "caption.md").unlink()
    RunDirectory(run, overwrite=True)
    assert not (run / "snapshots").exists()  # emptied snapshots/ and plots/ folders are removed
    assert not (run / "plots").exists()


def test_run_directory_snapshots_and_pvd_reader(tmp_path):
    rd = RunDirectory(tmp_path / "run")
    n = 6
    times = [0.0, 0.125, 0.1 + 0.2]
    for i, t in enumerate(times):
        pos, data = _fields(n, 2, seed=i)
        p = rd.write_snapshot(i, t, pos, data)
        assert p == rd.path / "snapshots" / f"snapshot_{i:05d}.vtp"
        assert p.is_file()
    assert [f for _, f in _pvd_datasets(rd.pvd_path)] == [
        f"snapshots/snapshot_{i:05d}.vtp" for i in range(len(times))
    ]

    reader = pv.get_reader(str(rd.pvd_path))
    assert list(reader.time_values) == times
    for i, t in enumerate(times):
        reader.set_active_time_value(t)
        mesh = reader.read()
        block = mesh[0] if isinstance(mesh, pv.MultiBlock) else mesh
        assert block.n_points == n
        _, data = _fields(n, 2, seed=i)
        assert set(data) <= set(block.point_data.keys())
        np.testing.assert_array_equal(block.point_data["density"], data["density"])
        np.testing.assert_array_equal(block.point_data["velocity"][:, :2], data["velocity"])


def test_totals_csv(tmp_path):
    rd = RunDirectory(tmp_path / "run")
    path = rd.path / "totals.csv"
    rows = [
        {"time": 0.0, "mass": 1.0 / 3.0, "energy": 1e-17, "step": 0},
        {"time": 0.1, "mass": 0.1 + 0.2, "energy": 2.0, "step": 10},
        {"energy": 3.0, "step": 20, "time": 0.2, "mass": 1.0},  # key order may differ
    ]
    for i, row in enumerate(rows):
        rd.append_totals(row)
        with open(path, newline="") as f:
            got = list(csv.DictReader(f))
        assert len(got) == i + 1
        arr = np.genfromtxt(path, delimiter=",", names=True)
        assert np.atleast_1d(arr).shape == (i + 1,)
        for r_got, r_in in zip(got, rows[: i + 1]):
            for k, v in r_in.items():
                assert float(r_got[k]) == v  # exact: repr precision
    assert path.read_text().splitlines()[0] == "time,mass,energy,step"
    assert path.read_text().splitlines()[1].split(",")[3] == "0"  # ints stay ints

    with pytest.raises(ValueError, match="missing"):
        rd.append_totals({"time": 0.3, "mass": 1.0, "energy": 3.0})
    with pytest.raises(ValueError, match="unexpected"):
        rd.append_totals({"time": 0.3, "mass": 1.0, "energy": 3.0, "step": 1, "x": 2.0})
    assert len(path.read_text().splitlines()) == 1 + len(rows)


def test_config_toml_round_trip(tmp_path):
    rd = RunDirectory(tmp_path / "run")
    config = {
        "name": "sod",
        "dim": 1,
        "gamma": 1.4,
        "t_end": 0.1 + 0.2,
        "periodic": False,
        "box": [0.0, 1.0],
        "kernel": {"type": "wendland_c2", "eta": 1.2},
    }
    path = rd.write_config(config)
    assert path == rd.path / "config.toml"
    with open(path, "rb") as f:
        assert tomllib.load(f) == config


def test_metadata(tmp_path, monkeypatch):
    rd = RunDirectory(tmp_path / "run")
    path = rd.write_metadata({"warp_version": "1.2.3", "device": "cuda:0", "precision": "float32", "n": np.int64(5)})
    meta = json.loads(path.read_text())
    assert meta["warp_version"] == "1.2.3"
    assert meta["device"] == "cuda:0" and meta["precision"] == "float32" and meta["n"] == 5
    assert isinstance(meta["warp_sph_version"], str) and meta["warp_sph_version"]
    assert meta["created"].endswith("+00:00")
    assert "git_revision" in meta
    assert meta["git_revision"] is None or len(meta["git_revision"]) == 40


def test_metadata_git_revision_never_raises(tmp_path, monkeypatch):
    rd = RunDirectory(tmp_path / "run")
    # Outside any git repository
    nogit = tmp_path / "nogit"
    nogit.mkdir()
    monkeypatch.chdir(nogit)
    monkeypatch.setenv("GIT_CEILING_DIRECTORIES", str(tmp_path))
    assert json.loads(rd.write_metadata({}).read_text())["git_revision"] is None
    # git not installed
    monkeypatch.setenv("PATH", str(nogit))
    assert json.loads(rd.write_metadata({}).read_text())["git_revision"] is None


def test_metadata_git_revision_in_repo(tmp_path, monkeypatch):
    import shutil
    import subprocess

    if shutil.which("git") is None:
        pytest.skip("git not installed")
    repo = tmp_path / "repo"
    repo.mkdir()
    env = {**os.environ, "GIT_AUTHOR_NAME": "t", "GIT_AUTHOR_EMAIL": "t@t", "GIT_COMMITTER_NAME": "t",
           "GIT_COMMITTER_EMAIL": "t@t"}
    subprocess.run(["git", "init", "-q"], cwd=repo, check=True, env=env)
    subprocess.run(["git", "commit", "-q", "--allow-empty", "-m", "x"], cwd=repo, check=True, env=env)
    head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=repo, check=True, capture_output=True, text=True)
    monkeypatch.chdir(repo)
    rd = RunDirectory(tmp_path / "run")
    assert json.loads(rd.write_metadata({}).read_text())["git_revision"] == head.stdout.strip()


def test_atomic_output_leaves_no_temp_on_error(tmp_path):
    target = tmp_path / "x.json"
    target.write_text("old")
    with pytest.raises(RuntimeError):
        with vtkio.atomic_output(target) as tmp:
            tmp.write_text("new, partial")
            raise RuntimeError
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["x.json"]
