"""`warp_sph.read_run`: a run directory as a time series (every snapshot with its time, the
fields, the box), where `pyvista.read` on the .pvd gives the first time step only."""

from __future__ import annotations

import contextlib
import io
import json
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from warp_sph.cli import main
from warp_sph.run_series import RunReadError, read_run
from warp_sph.io.vtk import read_snapshot
from warp_sph.initial_conditions import Domain

REPO = Path(__file__).resolve().parents[2]


def run_cli(*argv: str) -> None:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(list(argv))
    assert rc == 0, err.getvalue()


@pytest.fixture(scope="module")
def sod_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("read_sod") / "run"
    run_cli("run", str(REPO / "configs" / "sod.toml"), "--out", str(out), "--quiet", "--set", "scene.resolution=50",
            "--set", "time.t_end=0.02", "--set", "output.interval=0.005")
    return out


@pytest.fixture(scope="module")
def kh_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("read_kh") / "run"
    run_cli("run", str(REPO / "configs" / "kelvin_helmholtz.toml"), "--out", str(out), "--quiet",
            "--set", "scene.resolution=16", "--set", "output.interval=0.002", "--max-steps", "3")
    return out


def pvd_entries(run_dir: Path) -> list[tuple[float, str]]:
    return [(float(ds.get("timestep")), ds.get("file")) for ds in ET.parse(run_dir / "sim.pvd").getroot().iter("DataSet")]


def test_every_snapshot_with_its_time(sod_run):
    run = read_run(sod_run)
    entries = pvd_entries(sod_run)
    assert len(run) == len(entries) == 5
    np.testing.assert_array_equal(run.times, [t for t, _ in entries])
    assert run.times.tolist() == [0.0, 0.005, 0.01, 0.015, 0.02]
    snaps = list(run)
    assert [s.index for s in snaps] == list(range(5))
    for snap, (time, rel) in zip(snaps, entries):
        positions, data, file_time = read_snapshot(sod_run / rel)
        assert snap.time == time == file_time
        assert snap.positions.shape == (len(positions), 1)  # trimmed to the run's dimension
        np.testing.assert_array_equal(snap.positions[:, 0], positions[:, 0])
        assert set(snap.fields) == set(data)
        np.testing.assert_array_equal(snap["density"], data["density"])
        np.testing.assert_array_equal(snap["velocity"], data["velocity"][:, :1])
    # The run moves: later snapshots differ from the first (pv.read of the .pvd would show t = 0 only).
    assert not np.array_equal(snaps[0]["density"], snaps[-1]["density"])
    assert run[-1].time == 0.02 and [s.time for s in run[1:3]] == [0.005, 0.01]
    with pytest.raises(IndexError, match="5 snapshots"):
        run[5]


def test_what_the_run_is(sod_run):
    run = read_run(sod_run / "sim.pvd")  # the .pvd itself works too
    assert run.path == sod_run.absolute()
    assert run.dimension == 1 and run.scene_type == "riemann_1d"
    assert run.config is not None and run.config.scene_type == "riemann_1d" and run.config_error is None
    assert run.metadata["scene"] == "riemann_1d"
    totals = run.totals()
    np.testing.assert_array_equal(totals["time"], run.times)
    assert isinstance(run.domain, Domain) and run.domain.periodic == (False,)
    assert "riemann_1d" in repr(run) and "5 snapshots" in repr(run)
    dataset = run.dataset(-1)
    np.testing.assert_array_equal(np.asarray(dataset.point_data["density"]), run[-1]["density"])


def test_2d_run_and_the_box(kh_run, tmp_path):
    run = read_run(kh_run)
    assert run.dimension == 2 and len(run) >= 3
    snap = run[0]
    assert snap.positions.shape == (snap.particle_count, 2) and snap["velocity"].shape == (snap.particle_count, 2)
    assert run.domain == Domain((0.0, 0.0), (1.0, 1.0), (True, True))
    meta = json.loads((kh_run / "metadata.json").read_text())
    assert meta["domain"] == {"lower": [0.0, 0.0], "upper": [1.0, 1.0], "periodic": [True, True]}
    # A run written before metadata recorded the box: rebuilt from config.toml.
    old = tmp_path / "old"
    old.mkdir()
    for name in ("sim.pvd", "config.toml", "totals.csv"):
        (old / name).write_bytes((kh_run / name).read_bytes())
    (old / "snapshots").symlink_to(kh_run / "snapshots")
    (old / "metadata.json").write_text(json.dumps({k: v for k, v in meta.items() if k != "domain"}))
    rebuilt = read_run(old)
    assert rebuilt.domain == run.domain and rebuilt.dimension == 2
    # Without a usable config there is no box, but the snapshots still read.
    (old / "config.toml").write_text("[scene]\ntype = 'no_such_scene'\n[time]\nt_end = 1.0\n")
    broken = read_run(old)
    assert broken.config is None and "scene.type" in broken.config_error and broken.domain is None
    assert len(broken) == len(run) and broken[-1].time == run[-1].time


def test_not_a_run_directory(tmp_path, sod_run):
    with pytest.raises(RunReadError, match="does not exist"):
        read_run(tmp_path / "missing")
    with pytest.raises(RunReadError, match="no sim.pvd"):
        read_run(tmp_path)
    (tmp_path / "sim.pvd").write_text("<not xml")
    with pytest.raises(RunReadError, match="cannot read"):
        read_run(tmp_path)
    (tmp_path / "sim.pvd").write_text((sod_run / "sim.pvd").read_text())
    with pytest.raises(RunReadError, match="do not exist"):
        read_run(tmp_path)
