"""HDF5 snapshots (output.formats = ["vtk", "hdf5"], warp_sph.io.hdf5) opened by yt as they are: the
particle count, the fields against the .vtp of the same snapshot, the time and the units metadata.

yt and h5py come with the test extra (CI installs it); without them the yt tests skip."""

from __future__ import annotations

import contextlib
import io
from pathlib import Path

import numpy as np
import pytest

from warp_sph import schedules
from warp_sph.cli import EXIT_BAD_CONFIG, main
from warp_sph.io.run_directory import RunDirectory
from warp_sph.io.vtk import read_snapshot
from warp_sph.schedules import OutputConfig
from warp_sph.schema import ConfigError, parse

REPO = Path(__file__).resolve().parents[2]
SOD = str(REPO / "configs" / "sod.toml")
SOD_ARGS = ["--set", "scene.resolution=50", "--set", "time.t_end=0.02", "--set", "output.interval=0.01",
            "--set", 'output.formats=["vtk", "hdf5"]']


def run_cli(*argv: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(list(argv))
    return rc, out.getvalue(), err.getvalue()


def load_yt(path: Path):
    yt = pytest.importorskip("yt")
    yt.set_log_level(40)
    return yt.load(str(path))


@pytest.fixture(scope="module")
def sod_run(tmp_path_factory):
    pytest.importorskip("h5py")
    out = tmp_path_factory.mktemp("sod_hdf5") / "run"
    rc, stdout, stderr = run_cli("run", SOD, "--out", str(out), *SOD_ARGS)
    assert rc == 0, stderr
    return out, stdout


def test_each_snapshot_has_an_hdf5_file_next_to_its_vtp(sod_run):
    out, stdout = sod_run
    snapshots = out / "snapshots"
    assert sorted(p.name for p in snapshots.glob("*.hdf5")) == [f"snapshot_{i:05d}.hdf5" for i in range(3)]
    assert sorted(p.stem for p in snapshots.glob("*.vtp")) == sorted(p.stem for p in snapshots.glob("*.hdf5"))
    assert not list(snapshots.glob(".*"))  # no temporary file left behind
    assert "snapshots/snapshot_00000.hdf5 .. snapshot_00002.hdf5 (3 files)" in stdout


def test_yt_opens_the_snapshot_with_the_fields_and_time_of_the_vtp(sod_run):
    out, _ = sod_run
    ds = load_yt(out / "snapshots" / "snapshot_00002.hdf5")
    assert type(ds).__name__ == "SwiftDataset"
    positions, point_data, time = read_snapshot(out / "snapshots" / "snapshot_00002.vtp")
    assert time == pytest.approx(0.02)
    assert float(ds.current_time.to("code_time")) == pytest.approx(time, rel=1e-12)
    assert ds.cosmological_simulation == 0

    ad = ds.all_data()
    density = ad["PartType0", "Densities"]
    assert len(density) == len(positions) == int(ds.parameters["header"]["NumPart_Total"][0])
    assert str(density.units) == "code_mass/code_length**3"
    np.testing.assert_array_equal(density.v, point_data["density"])
    np.testing.assert_array_equal(ad["PartType0", "ParticleIDs"].v, point_data["particle_id"])
    for swift, ours in (("Mass", "mass"), ("Pressures", "pressure"), ("InternalEnergies", "internal_energy"),
                        ("Entropies", "entropy"), ("SmoothingLengths", "smoothing_length")):
        np.testing.assert_array_equal(ad["PartType0", swift].v, point_data[ours], err_msg=swift)
    np.testing.assert_array_equal(ad["PartType0", "Velocities"].v, point_data["velocity"])  # padded alike
    # yt's own field names point at the same data.
    np.testing.assert_array_equal(ad["gas", "density"].v, point_data["density"])

    # Coordinates start at the box's lower corner (SWIFT's box is [0, BoxSize)); padded axes sit mid-box.
    header = ds.parameters["header"]
    coordinates = ad["PartType0", "Coordinates"].v
    np.testing.assert_allclose(coordinates[:, 0] + header["BoxLower"][0], positions[:, 0], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(coordinates[:, 1:], 0.5)
    assert (coordinates >= 0).all() and (coordinates <= ds.domain_right_edge.v).all()
    assert int(ds.parameters["hydro"]["Dimension"][0]) == 1


def test_the_file_says_its_units_are_code_units(sod_run):
    out, _ = sod_run
    ds = load_yt(out / "snapshots" / "snapshot_00000.hdf5")
    # One code unit each, written as 1 cgs unit: yt's code units are cm, g, s.
    assert float(ds.length_unit.to("cm")) == 1.0
    assert float(ds.mass_unit.to("g")) == 1.0
    assert float(ds.time_unit.to("s")) == 1.0
    import h5py

    with h5py.File(out / "snapshots" / "snapshot_00000.hdf5", "r") as f:
        assert "code units" in f["Units"].attrs["Note"].decode()
        assert f["Code"].attrs["Code"] == b"warp_sph"
        assert float(f["HydroScheme"].attrs["Adiabatic index"][0]) == 1.4
        assert float(f["HydroScheme"].attrs["Kernel gamma"][0]) == 2.0  # cubic spline: support 2h
        assert f["Parameters"].attrs["scene:type"] == b"riemann_1d"
        density = f["PartType0/Densities"]
        assert (density.attrs["U_M exponent"][0], density.attrs["U_L exponent"][0]) == (1.0, -3.0)


def test_a_2d_snapshot_opens_in_yt(tmp_path):
    pytest.importorskip("h5py")
    from warp_sph.io.hdf5 import write_snapshot

    rng = np.random.default_rng(1)
    positions = rng.uniform(-1.0, 1.0, size=(64, 2))
    fields = {"velocity": rng.normal(size=(64, 2)), "density": rng.uniform(1, 2, 64), "mass": np.full(64, 0.1),
              "smoothing_length": np.full(64, 0.2), "particle_id": np.arange(64)}
    path = write_snapshot(tmp_path / "snapshot_00000.hdf5", positions, fields, 0.25, lower=(-1.0, -1.0),
                          upper=(1.0, 1.0), periodic=(True, True), gamma=5 / 3)
    ds = load_yt(path)
    assert float(ds.current_time) == 0.25
    np.testing.assert_array_equal(ds.domain_right_edge.v, [2.0, 2.0, 1.0])
    assert all(ds.periodicity)
    ad = ds.all_data()
    np.testing.assert_allclose(ad["PartType0", "Coordinates"].v[:, :2] - 1.0, positions, atol=1e-15)
    velocities = ad["PartType0", "Velocities"].v
    np.testing.assert_array_equal(velocities[:, :2], fields["velocity"])
    np.testing.assert_array_equal(velocities[:, 2], 0.0)


def test_overwrite_removes_old_hdf5_snapshots(tmp_path):
    old = tmp_path / "run" / "snapshots"
    old.mkdir(parents=True)
    (old / "snapshot_00007.hdf5").write_bytes(b"old")
    (old / "notes.txt").write_text("mine")
    RunDirectory(tmp_path / "run", overwrite=True)
    assert sorted(p.name for p in old.iterdir()) == ["notes.txt"]


@pytest.mark.parametrize("formats, message", [
    (["vtk", "hdf6"], "config key 'output.formats' = ['vtk', 'hdf6']: 'hdf6' is not a snapshot format: each "
                      "must be one of 'vtk', 'hdf5'"),
    (["hdf5"], "config key 'output.formats' = ['hdf5']: must include 'vtk'"),
    (["vtk", "vtk"], "config key 'output.formats' = ['vtk', 'vtk']: each format at most once"),
    ("hdf5", "config key 'output.formats' = 'hdf5': expected a list of strings"),
])
def test_bad_formats_name_the_key_the_value_and_what_is_allowed(formats, message):
    with pytest.raises(ConfigError) as err:
        parse(OutputConfig, {"formats": formats}, "output")
    assert str(err.value).startswith(message)


def test_hdf5_without_h5py_is_refused_before_the_run(monkeypatch, tmp_path):
    monkeypatch.setattr(schedules, "_h5py_installed", lambda: False)
    assert parse(OutputConfig, {}, "output").formats == ("vtk",)  # the default needs no h5py
    rc, _, stderr = run_cli("run", SOD, "--out", str(tmp_path / "run"), *SOD_ARGS)
    assert rc == EXIT_BAD_CONFIG
    assert "config key 'output.formats' = ['vtk', 'hdf5']: 'hdf5' needs h5py, which is not installed" in stderr
    assert not (tmp_path / "run").exists()
