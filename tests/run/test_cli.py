"""The `warp-sph` CLI end to end on the CPU: the run directory it writes, override precedence,
--overwrite/--no-output/--max-steps, `check`, `scenes`, and the non-finite guard (exit code 3)."""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import subprocess
import sys
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import pyvista as pv
import tomli_w
import warp as wp

from warp_sph.cli import EXIT_BAD_CONFIG, EXIT_NON_FINITE, main
from warp_sph.io.vtk import read_snapshot
from warp_sph.simulation import NonFiniteStateError, Simulation

REPO = Path(__file__).resolve().parents[2]
SOD = str(REPO / "configs" / "sod.toml")
SMALL = ["--set", "scene.resolution=100"]
SOD_ARGS = SMALL + ["--set", "time.t_end=0.02", "--set", "output.interval=0.005"]
SOD_TIMES = [0.0, 0.005, 0.01, 0.015, 0.02]
POINT_ARRAYS = ("density", "velocity", "pressure", "entropy", "internal_energy", "mass", "smoothing_length",
                "particle_id")


def run_cli(*argv: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(list(argv))
    return rc, out.getvalue(), err.getvalue()


def pvd_entries(run_dir: Path) -> list[tuple[float, str]]:
    root = ET.parse(run_dir / "sim.pvd").getroot()
    assert root.tag == "VTKFile" and root.get("type") == "Collection"
    return [(float(ds.get("timestep")), ds.get("file")) for ds in root.iter("DataSet")]


def totals_rows(run_dir: Path) -> list[dict[str, float]]:
    with open(run_dir / "totals.csv", newline="") as f:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]


def final_snapshot(run_dir: Path):
    _, rel = pvd_entries(run_dir)[-1]
    return read_snapshot(run_dir / rel)


@pytest.fixture(scope="module")
def sod_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("sod") / "run"
    rc, stdout, stderr = run_cli("run", SOD, "--out", str(out), *SOD_ARGS)
    assert rc == 0, stderr
    return out, stdout


@pytest.fixture(scope="module")
def metadata(sod_run):
    return json.loads((sod_run[0] / "metadata.json").read_text())


# --- the run directory ----------------------------------------------------------------------------


def test_run_writes_all_files(sod_run):
    out, stdout = sod_run
    for name in ("sim.pvd", "config.toml", "metadata.json", "totals.csv"):
        assert (out / name).is_file(), name
    assert len(list((out / "snapshots").glob("*.vtp"))) == len(SOD_TIMES)
    assert "finished" in stdout and "sim.pvd" in stdout


def test_pvd_lists_output_times_with_relative_paths(sod_run):
    out, _ = sod_run
    entries = pvd_entries(out)
    times = [t for t, _ in entries]
    assert len(times) == len(SOD_TIMES)
    for t, expected in zip(times, SOD_TIMES):
        assert abs(t - expected) <= 1e-12, times
    files = [f for _, f in entries]
    assert len(set(files)) == len(files)
    for f in files:
        assert not Path(f).is_absolute(), f
        assert (out / f).is_file(), f
    assert sorted(out / f for f in files) == sorted((out / "snapshots").glob("*.vtp"))


def test_snapshots_hold_every_field(sod_run, metadata):
    out, _ = sod_run
    n = metadata["particle_count"]
    assert n > 100  # 100 live particles per unit length plus the frozen buffers
    for t, rel in pvd_entries(out):
        mesh = pv.read(out / rel)
        assert mesh.n_points == n
        points = np.asarray(mesh.points)
        assert points.shape == (n, 3)
        assert np.all(points[:, 1:] == 0.0), "1D positions must be padded with y = z = 0"
        for name in POINT_ARRAYS:
            assert name in mesh.point_data, f"{rel} lacks {name}"
            values = np.asarray(mesh.point_data[name])
            assert len(values) == n
            assert np.all(np.isfinite(values)), name
        velocity = np.asarray(mesh.point_data["velocity"])
        assert velocity.shape == (n, 3)
        assert np.all(velocity[:, 1:] == 0.0)
        assert np.all(np.asarray(mesh.point_data["density"]) > 0)
        np.testing.assert_array_equal(np.asarray(mesh.point_data["particle_id"]), np.arange(n))
        np.testing.assert_allclose(np.asarray(mesh.point_data["mass"]), 1.0 / 100, rtol=1e-12)
        assert "TimeValue" in mesh.field_data
        assert float(np.asarray(mesh.field_data["TimeValue"])[0]) == t


def test_pvd_reader_time_values(sod_run):
    out, _ = sod_run
    reader = pv.get_reader(str(out / "sim.pvd"))
    np.testing.assert_allclose(reader.time_values, SOD_TIMES, rtol=0, atol=1e-12)
    reader.set_active_time_value(SOD_TIMES[-1])
    mesh = reader.read()
    block = mesh[0] if isinstance(mesh, pv.MultiBlock) else mesh
    assert "density" in block.point_data


def test_metadata(sod_run, metadata):
    assert metadata["warp_version"] == wp.__version__
    assert metadata["device"] == "cpu"
    assert metadata["precision"] == "float64"
    assert metadata["scene"] == "riemann_1d"
    assert metadata["integrator"] == "rk2"
    assert "viscosity:monaghan_gingold" in metadata["compiled_terms"]


def test_totals_one_row_per_snapshot_mass_constant(sod_run):
    out, _ = sod_run
    rows = totals_rows(out)
    times = [t for t, _ in pvd_entries(out)]
    assert len(rows) == len(times)
    assert [r["time"] for r in rows] == times
    steps = [r["step"] for r in rows]
    assert steps[0] == 0 and all(a < b for a, b in zip(steps, steps[1:]))
    mass = rows[0]["mass"]
    assert mass > 0
    for r in rows:
        assert r["mass"] == pytest.approx(mass, rel=1e-12, abs=0)
        assert math.isfinite(r["total_energy"])


def test_config_toml_has_the_overrides(sod_run):
    out, _ = sod_run
    with open(SOD, "rb") as f:
        file_config = tomllib.load(f)
    assert file_config["time"]["t_end"] == 0.2 and file_config["scene"]["resolution"] == 400
    with open(out / "config.toml", "rb") as f:
        resolved = tomllib.load(f)
    assert resolved["time"]["t_end"] == 0.02
    assert resolved["output"]["interval"] == 0.005
    assert resolved["scene"]["resolution"] == 100
    assert resolved["scene"]["type"] == "riemann_1d"
    # Defaults are filled in, so the file is self-contained.
    assert resolved["physics"]["viscosity"]["epsilon"] == 0.01
    assert resolved["run"]["precision"] == "float64"
    assert pvd_entries(out)[-1][0] == pytest.approx(0.02, abs=1e-12)


def test_rerun_from_written_config_is_bitwise_identical(sod_run, tmp_path):
    out, _ = sod_run
    again = tmp_path / "again"
    rc, _, stderr = run_cli("run", str(out / "config.toml"), "--out", str(again), "--quiet")
    assert rc == 0, stderr
    assert [t for t, _ in pvd_entries(again)] == [t for t, _ in pvd_entries(out)]
    pos_a, data_a, t_a = final_snapshot(out)
    pos_b, data_b, t_b = final_snapshot(again)
    assert t_a == t_b
    np.testing.assert_array_equal(pos_a, pos_b)
    assert data_a.keys() == data_b.keys()
    for name in data_a:
        np.testing.assert_array_equal(data_a[name], data_b[name], err_msg=name)


# --- precedence ---------------------------------------------------------------------------------


def test_precision_flag_beats_set(tmp_path):
    out = tmp_path / "run"
    rc, _, stderr = run_cli("run", SOD, "--out", str(out), "--quiet", "--max-steps", "1", *SMALL,
                            "--precision", "float32", "--set", "run.precision=float64")
    assert rc == 0, stderr
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["precision"] == "float32"
    with open(out / "config.toml", "rb") as f:
        assert tomllib.load(f)["run"]["precision"] == "float32"
    _, data, _ = final_snapshot(out)
    assert data["density"].dtype == np.float32


# --- run directory handling ---------------------------------------------------------------------


def test_existing_directory_needs_overwrite(tmp_path):
    out = tmp_path / "run"
    rc, _, stderr = run_cli("run", SOD, "--out", str(out), "--quiet", "--max-steps", "1", *SMALL)
    assert rc == 0, stderr
    (out / "notes.txt").write_text("keep me")
    before = (out / "sim.pvd").read_bytes()

    rc, _, stderr = run_cli("run", SOD, "--out", str(out), "--quiet", "--max-steps", "2", *SMALL)
    assert rc == EXIT_BAD_CONFIG
    assert "--overwrite" in stderr
    assert (out / "sim.pvd").read_bytes() == before

    rc, _, stderr = run_cli("run", SOD, "--out", str(out), "--quiet", "--max-steps", "2", *SMALL, "--overwrite")
    assert rc == 0, stderr
    assert (out / "notes.txt").read_text() == "keep me"
    assert totals_rows(out)[-1]["step"] == 2
    listed = sorted(out / f for _, f in pvd_entries(out))
    assert listed == sorted((out / "snapshots").glob("*.vtp")), "stale snapshots survived --overwrite"


@pytest.mark.parametrize("with_out", [True, False], ids=["--out", "default-dir"])
def test_no_output_writes_nothing(tmp_path, monkeypatch, with_out):
    monkeypatch.chdir(tmp_path)
    args = ["run", SOD, "--no-output", "--max-steps", "2", *SMALL]
    if with_out:
        args += ["--out", str(tmp_path / "run")]
    rc, stdout, stderr = run_cli(*args)
    assert rc == 0, stderr
    assert list(tmp_path.iterdir()) == []
    assert "output:" not in stdout


def test_max_steps_stops_early_with_final_snapshot(tmp_path):
    out = tmp_path / "run"
    # The file's own times (t_end 0.2, interval 0.02): two steps end before the first output time.
    rc, stdout, stderr = run_cli("run", SOD, "--out", str(out), "--max-steps", "2", *SMALL)
    assert rc == 0, stderr
    assert "stopped at --max-steps" in stdout
    entries = pvd_entries(out)
    assert len(entries) == 2
    t_final = entries[-1][0]
    assert 0.0 < t_final < 0.02
    _, data, t = read_snapshot(out / entries[-1][1])
    assert t == t_final and np.all(np.isfinite(data["density"]))
    rows = totals_rows(out)
    assert [r["step"] for r in rows] == [0, 2]


def test_max_steps_ending_on_an_output_time(tmp_path):
    """Here every step ends on an output time, so step 2 reaches t = 0.01 exactly when --max-steps stops
    the run: the final snapshot is the t = 0.01 one, written once, and the run exits 0."""
    out = tmp_path / "run"
    # The seed's scheme: its uniform h makes dt longer than the output interval.
    rc, stdout, stderr = run_cli("run", SOD, "--out", str(out), "--max-steps", "2", *SOD_ARGS, "--set", "smoothing.h_mode=uniform", "--set", "smoothing.eta=1.2", "--set", "physics.viscosity.switch=none", "--set", "physics.viscosity.alpha=1.0")
    assert rc == 0, stderr
    assert "stopped at --max-steps" in stdout
    times = [t for t, _ in pvd_entries(out)]
    assert times == pytest.approx([0.0, 0.005, 0.01], abs=1e-12)
    assert len(list((out / "snapshots").glob("*.vtp"))) == 3
    assert len(totals_rows(out)) == 3


# --- check and scenes ---------------------------------------------------------------------------


def _compiled_terms(stdout: str) -> list[str]:
    line = next(l for l in stdout.splitlines() if l.startswith("# compiled terms"))
    return [t.strip() for t in line.removeprefix("# compiled terms").split(",")]


def _field(stdout: str, name: str) -> str:
    line = next(l for l in stdout.splitlines() if l.startswith(f"# {name} "))
    return line.removeprefix(f"# {name}").strip()


def test_check_prints_resolved_config_and_plan(capsys, tmp_path, monkeypatch, metadata):
    monkeypatch.chdir(tmp_path)
    rc = main(["check", SOD, *SOD_ARGS])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    # The "# ..." lines are TOML comments: the whole output is the resolved config.
    resolved = tomllib.loads(captured.out)
    assert resolved["scene"]["resolution"] == 100
    assert resolved["time"]["t_end"] == 0.02
    assert resolved["physics"]["viscosity"]["model"] == "monaghan_gingold"
    assert int(_field(captured.out, "particles")) == metadata["particle_count"]
    assert _field(captured.out, "integrator") == "rk2"
    terms = _compiled_terms(captured.out)
    assert "viscosity:monaghan_gingold" in terms and "viscous_entropy_rate" in terms
    assert "density_summation" in terms and "pressure_force" in terms
    assert list(tmp_path.iterdir()) == [], "check must not write anything"


def test_check_without_viscosity_table(capsys, tmp_path):
    with open(SOD, "rb") as f:
        data = tomllib.load(f)
    del data["physics"]
    # auto picks leapfrog without viscosity, unless the integral gradient's entropy rate asks for RK2.
    data["smoothing"]["gradient"] = "kernel"
    cfg = tmp_path / "inviscid.toml"
    cfg.write_text(tomli_w.dumps(data))
    rc = main(["check", str(cfg), *SMALL])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    assert "viscosity" not in tomllib.loads(captured.out).get("physics", {})
    assert _field(captured.out, "integrator") == "leapfrog"
    terms = _compiled_terms(captured.out)
    assert not any("viscosity" in t or "viscous" in t for t in terms), terms
    assert "density_summation" in terms


def test_scenes_lists_scene_types(capsys):
    assert main(["scenes"]) == 0
    names = [line.split()[0] for line in capsys.readouterr().out.splitlines() if line.strip()]
    from warp_sph.scenes import SCENES

    assert names == list(SCENES)
    assert {"riemann_1d", "kelvin_helmholtz", "sedov"} <= set(names)


def test_module_entry_point():
    res = subprocess.run([sys.executable, "-m", "warp_sph", "scenes"], cwd=REPO, capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 0, res.stderr
    names = [line.split()[0] for line in res.stdout.splitlines() if line.strip()]
    assert "riemann_1d" in names and "kelvin_helmholtz" in names


# --- the non-finite guard -----------------------------------------------------------------------


def test_from_arrays_non_finite_raises_naming_particle_and_step():
    n = 64
    x = (np.arange(n) + 0.5) / n
    sim = Simulation.from_arrays(
        x.reshape(-1, 1), 0.5 * np.sin(2 * np.pi * x).reshape(-1, 1), np.full(n, 1.0 / n), np.ones(n), 1.8 / n,
        box_lower=[0.0], box_upper=[1.0], periodic=[True], fixed_dt=1e200, precision="float64",
        integrator="leapfrog", device="cpu",
    )
    sim.check_finite()  # the initial state is fine
    with pytest.raises(NonFiniteStateError) as info:
        sim.step(3)
    err = info.value
    assert 0 <= err.particle_id < n
    assert err.step >= 1
    message = str(err)
    assert f"step {err.step}" in message
    assert f"particle_id={err.particle_id}" in message
    assert "non-finite" in message


def test_cli_non_finite_run_exits_3_and_keeps_snapshots(tmp_path):
    out = tmp_path / "run"
    # A 1e30 pressure jump stepped with dt = 1 (CFL ~ 1e15) overflows in the second step with the
    # kernel gradient (with the integral gradient already in the first, leaving one snapshot).
    rc, _, stderr = run_cli(
        "run", SOD, "--out", str(out), "--quiet", *SMALL, "--set", "scene.left.pressure=1e30",
        "--set", "time.t_end=4", "--set", "time.dt=1", "--set", "output.interval=1",
        "--set", "smoothing.gradient=kernel",
    )
    assert rc == EXIT_NON_FINITE, stderr
    assert "run stopped" in stderr and "non-finite" in stderr and "particle_id=" in stderr
    entries = pvd_entries(out)
    assert 2 <= len(entries) < 5
    assert [t for t, _ in entries] == [float(k) for k in range(len(entries))]
    # Every snapshot written is listed, readable and finite; the bad state was never written.
    assert sorted(out / f for _, f in entries) == sorted((out / "snapshots").glob("*.vtp"))
    for t, rel in entries:
        pos, data, t_file = read_snapshot(out / rel)
        assert t_file == t
        assert np.all(np.isfinite(pos))
        for name in ("density", "velocity", "pressure", "entropy"):
            assert np.all(np.isfinite(data[name])), (rel, name)
    assert len(totals_rows(out)) == len(entries)
    assert (out / "config.toml").is_file() and (out / "metadata.json").is_file()
