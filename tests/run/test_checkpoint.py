"""Checkpoints and restart: a run killed with SIGKILL and resumed with --resume ends bitwise equal to an
uninterrupted run (CPU), with every time once in sim.pvd and totals.csv; checkpoint round trips
(save, load into a fresh Simulation, step both) for rk2 with viscosity, leapfrog and adaptive h;
truncation after the checkpoint, a corrupt newest checkpoint, config checks and extending t_end."""

from __future__ import annotations

import contextlib
import csv
import io
import json
import os
import shutil
import signal
import subprocess
import sys
import time
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import pyvista as pv

from warp_sph.checkpoint import list_checkpoints, load_checkpoint, save_checkpoint
from warp_sph.cli import EXIT_BAD_CONFIG, main
from warp_sph.io.vtk import TMP_MARKER, read_snapshot
from warp_sph.simulation import Simulation

REPO = Path(__file__).resolve().parents[2]
KH = str(REPO / "configs" / "kelvin_helmholtz.toml")
SOD = str(REPO / "configs" / "sod.toml")
# 832 particles, rk2 with signal-velocity viscosity, float32; ~27 steps per output interval.
KH_ARGS = ["--device", "cpu", "--set", "scene.resolution=24", "--set", "time.t_end=0.5",
           "--set", "output.interval=0.05", "--set", "output.checkpoint_interval=0.1"]
SOD_ARGS = ["--device", "cpu", "--set", "scene.resolution=100", "--set", "time.t_end=0.02",
            "--set", "output.interval=0.004"]


def run_cli(*argv: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(list(argv))
    return rc, out.getvalue(), err.getvalue()


def pvd_entries(run_dir: Path) -> list[tuple[float, str]]:
    root = ET.parse(run_dir / "sim.pvd").getroot()
    return [(float(ds.get("timestep")), ds.get("file")) for ds in root.iter("DataSet")]


def totals_rows(run_dir: Path) -> list[dict[str, str]]:
    with open(run_dir / "totals.csv", newline="") as f:
        return list(csv.DictReader(f))


def assert_same_output(run: Path, reference: Path):
    """Every snapshot field bitwise equal, the same times once each, the same totals rows."""
    entries, expected = pvd_entries(run), pvd_entries(reference)
    times = [t for t, _ in entries]
    assert times == [t for t, _ in expected]
    assert all(a < b for a, b in zip(times, times[1:])), times
    assert [f for _, f in entries] == [f for _, f in expected]
    assert sorted(run / f for _, f in entries) == sorted((run / "snapshots").glob("*.vtp"))
    for (t, rel), (_, rel_ref) in zip(entries, expected):
        pos, data, t_file = read_snapshot(run / rel)
        pos_ref, data_ref, _ = read_snapshot(reference / rel_ref)
        assert t_file == t
        np.testing.assert_array_equal(pos, pos_ref, err_msg=rel)
        assert data.keys() == data_ref.keys()
        for name in data:
            assert data[name].dtype == data_ref[name].dtype
            np.testing.assert_array_equal(data[name], data_ref[name], err_msg=f"{rel} {name}")
    rows = totals_rows(run)
    assert [float(r["time"]) for r in rows] == times, "totals.csv needs one row per snapshot time"
    assert rows == totals_rows(reference)


def assert_readable(run: Path):
    reader = pv.get_reader(str(run / "sim.pvd"))
    assert len(reader.time_values) == len(pvd_entries(run))
    tomllib.loads((run / "config.toml").read_text())
    json.loads((run / "metadata.json").read_text())
    checkpoints = list_checkpoints(run)
    assert 1 <= len(checkpoints) <= 2
    for _, path in checkpoints:
        load_checkpoint(path)
    assert not [p for p in run.rglob("*") if TMP_MARKER in p.name], "temporary files left behind"


# --- kill and resume -----------------------------------------------------------------------------


@pytest.mark.slow
def test_sigkill_then_resume_is_bitwise_identical(tmp_path):
    reference = tmp_path / "reference"
    rc, _, stderr = run_cli("run", KH, "--out", str(reference), "--quiet", *KH_ARGS)
    assert rc == 0, stderr

    run = tmp_path / "killed"
    log = open(tmp_path / "killed.log", "w")
    proc = subprocess.Popen([sys.executable, "-m", "warp_sph", "run", KH, "--out", str(run), *KH_ARGS],
                            cwd=REPO, stdout=log, stderr=subprocess.STDOUT, env=os.environ.copy())
    second = run / "checkpoints" / "checkpoint_00001.npz"  # at t = 0.2, after snapshot 4
    deadline = time.monotonic() + 120
    try:
        # Kill once the second checkpoint is on disk and a snapshot past it is listed: resuming must
        # then drop that snapshot from sim.pvd and totals.csv.
        while time.monotonic() < deadline and proc.poll() is None:
            if second.is_file() and (run / "sim.pvd").is_file() and len(pvd_entries(run)) > 5:
                break
            time.sleep(0.002)
        assert proc.poll() is None, "the run ended before it could be killed: " + (tmp_path / "killed.log").read_text()
        proc.send_signal(signal.SIGKILL)
        assert proc.wait(timeout=30) == -signal.SIGKILL
    finally:
        if proc.poll() is None:
            proc.kill()
        log.close()
    listed_at_kill = len(pvd_entries(run))
    assert 5 < listed_at_kill < len(pvd_entries(reference))
    newest = load_checkpoint(list_checkpoints(run)[-1][1])
    assert 0.0 < newest.time < 0.5

    # The original command line plus --resume (the same resolved config) continues the run.
    rc, stdout, stderr = run_cli("run", KH, *KH_ARGS, "--resume", str(run), "--quiet")
    assert rc == 0, stderr
    assert "resumed from checkpoint_" in stdout
    assert_same_output(run, reference)
    assert_readable(run)
    resumes = json.loads((run / "metadata.json").read_text())["resumes"]
    assert len(resumes) == 1 and resumes[0]["time"] == newest.time


# --- truncation, corrupt checkpoints, config checks ----------------------------------------------------


@pytest.fixture(scope="module")
def sod_reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("sod") / "reference"
    rc, _, stderr = run_cli("run", SOD, "--out", str(out), "--quiet", *SOD_ARGS)
    assert rc == 0, stderr
    return out


def test_resume_cuts_output_after_the_checkpoint(sod_reference, tmp_path):
    """The newest checkpoint is corrupt: the one before it is used, and everything written after it
    (snapshots, pvd entries, totals rows, a torn row, temporaries) goes."""
    run = tmp_path / "run"
    shutil.copytree(sod_reference, run)
    checkpoints = list_checkpoints(run)
    assert len(checkpoints) == 2
    (previous_index, previous), (_, newest) = checkpoints
    newest.write_bytes(b"not a checkpoint")
    with open(run / "totals.csv", "a") as f:
        f.write("0.0")  # a row torn by a kill mid-append
    (run / "snapshots" / f".snapshot_00099.vtp{TMP_MARKER}dead.vtp").write_bytes(b"partial")
    at = load_checkpoint(previous)
    assert at.time < pvd_entries(sod_reference)[-1][0]

    rc, stdout, stderr = run_cli("run", str(run / "config.toml"), "--resume", str(run))
    assert rc == 0, stderr
    assert "skipping checkpoint" in stderr and newest.name in stderr
    # Only the snapshots after the checkpoint are logged again.
    logged = [line for line in stdout.splitlines() if line.startswith("snapshot")]
    assert len(logged) == len([t for t, _ in pvd_entries(sod_reference) if t > at.time])
    assert f"resumed from {previous.name}" in stdout
    assert_same_output(run, sod_reference)
    assert_readable(run)
    # The corrupt checkpoint was replaced by a good one of the same number.
    assert [i for i, _ in list_checkpoints(run)] == [previous_index, previous_index + 1]
    assert load_checkpoint(newest).time == pvd_entries(run)[-1][0]


def test_resume_checks_the_config(sod_reference, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(sod_reference, run)
    before = (run / "sim.pvd").read_bytes()
    rc, _, stderr = run_cli("run", SOD, "--resume", str(run), *SOD_ARGS, "--set", "eos.gamma=1.5")
    assert rc == EXIT_BAD_CONFIG
    assert "eos.gamma" in stderr and "config.toml" in stderr
    rc, _, stderr = run_cli("run", SOD, "--resume", str(run), *SOD_ARGS, "--set", "time.t_end=0.001")
    assert rc == EXIT_BAD_CONFIG and "time.t_end" in stderr
    rc, _, stderr = run_cli("run", SOD, "--resume", str(run), "--overwrite", *SOD_ARGS)
    assert rc == EXIT_BAD_CONFIG and "--overwrite" in stderr
    rc, _, stderr = run_cli("run", SOD, "--resume", str(tmp_path / "nothing"), *SOD_ARGS)
    assert rc == EXIT_BAD_CONFIG and "not a run directory" in stderr
    assert (run / "sim.pvd").read_bytes() == before, "a refused resume must not touch the run"


KH_SHORT = ["--device", "cpu", "--set", "scene.resolution=24", "--set", "output.interval=0.025",
            "--set", "run.check_interval=4"]


@pytest.fixture(scope="module")
def kh_reference(tmp_path_factory):
    """KH to t = 0.1, snapshots every 0.025 (10-30 steps each, in batches of 4)."""
    out = tmp_path_factory.mktemp("kh") / "reference"
    rc, _, stderr = run_cli("run", KH, "--out", str(out), "--quiet", *KH_SHORT, "--set", "time.t_end=0.1")
    assert rc == 0, stderr
    return out


def test_wall_clock_checkpoints_between_snapshots(kh_reference, tmp_path):
    """Checkpoints by wall time fall between batches inside an output interval; they change nothing, and
    resuming from one (with other checkpoint settings) still ends bitwise equal."""
    run = tmp_path / "run"
    rc, _, stderr = run_cli("run", KH, "--out", str(run), "--quiet", *KH_SHORT, "--set", "time.t_end=0.1",
                            "--set", "output.checkpoint_interval=0", "--set", "output.checkpoint_wall_seconds=1e-9")
    assert rc == 0, stderr
    assert_same_output(run, kh_reference)
    (_, mid), (_, last) = list_checkpoints(run)
    snapshot_times = [t for t, _ in pvd_entries(run)]
    at = load_checkpoint(mid)
    assert at.time not in snapshot_times and load_checkpoint(last).time == 0.1
    last.unlink()
    rc, stdout, stderr = run_cli("run", str(run / "config.toml"), "--resume", str(run), "--quiet",
                                 "--set", "output.checkpoint_wall_seconds=1000")
    assert rc == 0, stderr
    assert f"resumed from {mid.name} at t = {at.time:.6g}" in stdout
    assert_same_output(run, kh_reference)
    assert_readable(run)


def test_resume_extends_a_finished_run(kh_reference, tmp_path):
    """A finished run resumed with a later t_end equals a run made that long in one go."""
    whole, extended = kh_reference, tmp_path / "extended"
    args = KH_SHORT
    rc, _, stderr = run_cli("run", KH, "--out", str(extended), "--quiet", *args, "--set", "time.t_end=0.05")
    assert rc == 0, stderr
    rc, stdout, stderr = run_cli("run", str(extended / "config.toml"), "--resume", str(extended), "--quiet",
                                 "--set", "time.t_end=0.1")
    assert rc == 0, stderr
    assert "finished: t = 0.1 " in stdout
    assert_same_output(extended, whole)
    with open(extended / "config.toml", "rb") as f:
        assert tomllib.load(f)["time"]["t_end"] == 0.1
    # Resuming a finished run again does nothing and writes nothing new.
    pvd = (extended / "sim.pvd").read_bytes()
    rc, stdout, stderr = run_cli("run", str(extended / "config.toml"), "--resume", str(extended), "--quiet")
    assert rc == 0, stderr
    assert (extended / "sim.pvd").read_bytes() == pvd


def test_resume_extends_a_shock_tube(sod_reference, tmp_path):
    """riemann_1d lays its tube out by time.t_end (the distance a signal travels by then): a finished Sod
    run resumed to a later t_end continues the checkpoint's particles in the tube it was set up with
    (today: refused, "checkpoint particle_count = 401 does not match this simulation's 428"), and so
    does a second extension of the extended run."""
    run = tmp_path / "run"
    shutil.copytree(sod_reference, run)
    particles = json.loads((run / "metadata.json").read_text())["particle_count"]
    for t_end in ("0.03", "0.04"):
        rc, stdout, stderr = run_cli("run", str(run / "config.toml"), "--resume", str(run), "--quiet",
                                     "--set", f"time.t_end={t_end}")
        assert rc == 0, stderr
        assert f"finished: t = {t_end} " in stdout and f"{particles} particles" in stdout
        assert "set up as the run was, for time.t_end = 0.02" in stderr
        meta = json.loads((run / "metadata.json").read_text())
        assert meta["status"] == "finished" and meta["particle_count"] == particles
        assert meta["time"] == float(t_end) and meta["t_end"] == float(t_end)
    assert pvd_entries(run)[-1][0] == 0.04
    assert_readable(run)


# --- checkpoint round trip -------------------------------------------------------------------------


ROUND_TRIP = {
    # rk2 with viscosity; the checkpoint falls between sorts with stale derived fields.
    "rk2_viscous": (KH, ["scene.resolution=24"]),
    # leapfrog with viscosity: the first half-kick reads acceleration and entropy_rate.
    "leapfrog_viscous": (KH, ["scene.resolution=24", "integrator.scheme=leapfrog"]),
    # adaptive h (omega, the grid's h cap) with a time-dependent viscosity alpha, rk2; sensitive to
    # the sort cadence, the derived-fields flag and the h cap (each left out breaks bitwise equality).
    "adaptive_h": (KH, ["scene.resolution=24", "smoothing.h_mode=adaptive",
                        "physics.viscosity.switch=morris_monaghan"]),
}


@pytest.mark.parametrize("case", list(ROUND_TRIP))
def test_checkpoint_round_trip(case, tmp_path):
    config, overrides = ROUND_TRIP[case]
    a = Simulation.from_config(config, overrides=overrides, device="cpu")
    a.step(13)
    a.advance_to(a.time + 7.5 * a.dt)  # ends off the step grid, between batches
    path = save_checkpoint(tmp_path / "checkpoint_00000.npz", a, {"snapshots": 0})

    b = Simulation.from_config(config, overrides=overrides, device="cpu")
    before = b.state_dict()
    loaded = load_checkpoint(path)
    assert not np.array_equal(before["arrays"]["state/position"], loaded.state["arrays"]["state/position"])
    b.load_state_dict(loaded.state)
    assert (b.time, b.dt, b.step_count) == (a.time, a.dt, a.step_count)
    assert b.solver.h_cap == a.solver.h_cap

    for sim in (a, b):
        sim.step(30)  # crosses a sort (every 25 launched steps)
        sim.advance_to(sim.time + 10.0 * sim.dt)
    sa, sb = a.state_dict(), b.state_dict()
    assert sa["scalars"] == sb["scalars"]
    assert sa["arrays"].keys() == sb["arrays"].keys()
    for name in sa["arrays"]:
        np.testing.assert_array_equal(sa["arrays"][name], sb["arrays"][name], err_msg=name)
    for name in ("density", "pressure", "internal_energy"):
        np.testing.assert_array_equal(a.get(name), b.get(name), err_msg=name)


def test_checkpoint_refuses_another_layout(tmp_path):
    a = Simulation.from_config(SOD, overrides=["scene.resolution=100"], device="cpu")
    path = save_checkpoint(tmp_path / "c.npz", a)
    b = Simulation.from_config(SOD, overrides=["scene.resolution=120"], device="cpu")
    with pytest.raises(ValueError, match="particle_count"):
        b.load_state_dict(load_checkpoint(path).state)
