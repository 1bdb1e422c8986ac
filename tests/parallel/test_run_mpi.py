"""`mpiexec -n P warp-sph run` end to end: the run directory of a parallel run (one .pvtp per
snapshot in the one .pvd, totals and metadata once, with the rank count) holds the particles of a
one-process run; a 2-rank checkpoint resumes on 1 and 4 ranks (to 1e-10 of an uninterrupted run)
and on 2 (bit for bit); a failure on one rank stops every rank and leaves readable files."""

from __future__ import annotations

import contextlib
import io
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import CONFIGS, REPO
from mpi_launch import launch_environment, mpiexec

from warp_sph import read_run
from warp_sph.cli import main

FAIL = Path(__file__).resolve().parent / "mpi_fail.py"
# Kelvin-Helmholtz: leapfrog, adaptive h, periodic 2D; checkpoints at every snapshot. The Balsara
# switch rather than the shipped Cullen-Dehnen: a Cullen-Dehnen run resumed on 2 ranks agrees with
# the uninterrupted one to ~3e-11, not bit for bit (open; one process is bit for bit,
# tests/run/test_checkpoint.py), and this module tests the bitwise resume machinery.
RUN = ["--quiet", "--precision", "float64", "--set", "scene.resolution=24", "--set", "time.t_end=0.04",
       "--set", "output.interval=0.01", "--set", "physics.viscosity.switch=balsara"]
FIELDS = ("density", "pressure", "velocity", "entropy", "smoothing_length", "internal_energy")

pytestmark = pytest.mark.skipif(mpiexec() is None, reason="no mpiexec: pip install -e \".[test]\" brings the mpich wheel")


def warp_sph(ranks: int, *argv: str, script=None, timeout: float = 180.0, env=None) -> subprocess.CompletedProcess:
    pytest.importorskip("mpi4py", reason="mpi4py is not installed: pip install -e \".[test]\"")
    program = [str(script)] if script else ["-m", "warp_sph"]
    command = [mpiexec(), "-n", str(ranks), sys.executable, *program, *argv]
    environment = launch_environment(ranks)
    environment.update(env or {})
    return subprocess.run(command, capture_output=True, text=True, timeout=timeout, cwd=REPO, env=environment)


def serial(*argv: str) -> int:
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        return main(list(argv))


def final(run_dir: Path):
    return read_run(run_dir)[-1]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """A 2-rank run stopped by --max-steps (its checkpoints), and uninterrupted 1- and 2-rank runs."""
    root = tmp_path_factory.mktemp("runs")
    config = str(CONFIGS / "kelvin_helmholtz.toml")
    out = {"stopped": root / "stopped", "two": root / "two", "one": root / "one"}
    result = warp_sph(2, "run", config, "--out", str(out["stopped"]), *RUN, "--max-steps", "14")
    assert result.returncode == 0, result.stderr[-3000:]
    # The uninterrupted 2-rank run goes through staging buffers (the path of GPUs without CUDA-aware
    # MPI): the same bytes, so the bitwise comparison below covers it too.
    result = warp_sph(2, "run", config, "--out", str(out["two"]), *RUN, env={"WARP_SPH_HALO_STAGED": "1"})
    assert result.returncode == 0, result.stderr[-3000:]
    assert serial("run", config, "--out", str(out["one"]), *RUN) == 0
    return out


def test_parallel_run_directory(runs):
    run_dir = runs["two"]
    metadata = json.loads((run_dir / "metadata.json").read_text())
    assert metadata["ranks"] == 2 and metadata["devices"] == ["cpu", "cpu"]
    run, reference = read_run(run_dir), read_run(runs["one"])
    assert [Path(f).suffix for f in run.files] == [".pvtp"] * len(run)
    assert len(run) == len(reference) >= 5 and np.array_equal(run.times, reference.times)
    for index in (0, -1):
        snap, ref = run[index], reference[index]
        # The same particles (read_run orders the pieces' particles by id), the same arrays.
        assert np.array_equal(snap["particle_id"], ref["particle_id"]) and sorted(snap.fields) == sorted(ref.fields)
        for name in FIELDS:
            assert np.abs(snap[name] - ref[name]).max() <= 1e-10 * np.abs(ref[name]).max(), (index, name)
        # Minimum image: a particle on a periodic face may sit on either side of it.
        assert np.abs(run.domain.displacement_numpy(snap.positions, ref.positions)).max() <= 1e-12
    for piece in sorted((run_dir / "snapshots" / "snapshot_00000").iterdir()):
        assert piece.name in ("piece_00000.vtp", "piece_00001.vtp")
    # VTK's parallel reader (XMLPPolyDataReader, what ParaView uses for .pvtp) as pyvista PolyData.
    mesh, serial_mesh = run.dataset(-1), reference.dataset(-1)
    assert mesh.n_points == mesh.n_cells == serial_mesh.n_points
    assert sorted(mesh.point_data.keys()) == sorted(serial_mesh.point_data.keys())
    assert float(mesh.field_data["TimeValue"][0]) == run.times[-1]
    totals, expected = run.totals(), reference.totals()
    assert list(totals) == list(expected) and len(totals["time"]) == len(expected["time"])
    for key in totals:
        assert np.allclose(totals[key], expected[key], rtol=1e-12, atol=1e-14), key
    # Checkpoints: a folder of pieces with its manifest.
    checkpoints = sorted((run_dir / "checkpoints").iterdir())
    assert checkpoints and all((c / "manifest.json").is_file() for c in checkpoints)
    assert sorted(p.name for p in checkpoints[-1].iterdir()) == ["manifest.json", "rank_00000.npz", "rank_00001.npz"]


@pytest.mark.parametrize("ranks", [1, 2, 4])
def test_resume_a_two_rank_checkpoint(runs, ranks, tmp_path):
    run_dir = tmp_path / "resumed"
    shutil.copytree(runs["stopped"], run_dir)
    stopped = read_run(run_dir)
    assert stopped.times[-1] < 0.04 and json.loads((run_dir / "metadata.json").read_text())["ranks"] == 2
    # As if killed before the end: drop the checkpoint --max-steps wrote at its end, which can be at a
    # host check the uninterrupted run does not have (the grid adapts at host checks).
    checkpoints = sorted((run_dir / "checkpoints").iterdir())
    assert len(checkpoints) == 2
    shutil.rmtree(checkpoints[-1])
    argv = ("run", str(run_dir / "config.toml"), "--resume", str(run_dir), "--quiet")
    if ranks == 1:
        assert serial(*argv) == 0
    else:
        result = warp_sph(ranks, *argv)
        assert result.returncode == 0, result.stderr[-3000:]
    resumed = read_run(run_dir)
    assert resumed.times[-1] == 0.04 and len(set(resumed.times)) == len(resumed.times)
    assert len(resumed.totals()["time"]) == len(resumed)
    metadata = json.loads((run_dir / "metadata.json").read_text())
    assert metadata["ranks"] == ranks and len(metadata["resumes"]) == 1
    end = final(run_dir)
    if ranks == 2:  # the same decomposition, plan and order: the uninterrupted run, bit for bit
        reference = final(runs["two"])
        for name in FIELDS:
            assert np.array_equal(end[name], reference[name]), name
        assert np.array_equal(end.positions, reference.positions)
    else:
        reference = final(runs["one"])
        for name in FIELDS:
            assert np.abs(end[name] - reference[name]).max() <= 1e-10 * np.abs(reference[name]).max(), name
    assert end.time == reference.time and np.array_equal(end["particle_id"], reference["particle_id"])


def test_resume_a_one_process_checkpoint_on_two_ranks(runs, tmp_path):
    run_dir = tmp_path / "resumed"
    shutil.copytree(runs["one"], run_dir)
    result = warp_sph(2, "run", str(run_dir / "config.toml"), "--resume", str(run_dir), "--quiet",
                      "--set", "time.t_end=0.05")
    assert result.returncode == 0, result.stderr[-3000:]
    run = read_run(run_dir)
    assert run.times[-1] == 0.05 and Path(run.files[-1]).suffix == ".pvtp" and Path(run.files[0]).suffix == ".vtp"
    end, start = run[-1], run[0]
    assert np.array_equal(end["particle_id"], start["particle_id"]) and np.isfinite(end["density"]).all()
    assert json.loads((run_dir / "metadata.json").read_text())["ranks"] == 2


@pytest.mark.parametrize("ranks", [2, 4])
def test_an_exception_on_one_rank_stops_every_rank(ranks, tmp_path):
    out = tmp_path / "run"
    start = time.perf_counter()
    result = warp_sph(ranks, "raise", "6", "--", "run", str(CONFIGS / "kelvin_helmholtz.toml"), "--out", str(out),
                      *RUN, script=FAIL, timeout=120.0)
    assert result.returncode != 0 and time.perf_counter() - start < 120.0
    assert f"rank {ranks - 1} fails on purpose" in result.stderr
    # Everything written before the failure reads back: the .pvd and each snapshot it lists.
    run = read_run(out)
    assert len(run) >= 1 and run[-1].particle_count == run[0].particle_count
    assert json.loads((out / "metadata.json").read_text())["ranks"] == ranks


def test_overwrite_removes_a_parallel_run(runs, tmp_path):
    """--overwrite replaces a parallel run by a serial one: no .pvtp, piece or checkpoint folder stays."""
    run_dir = tmp_path / "run"
    shutil.copytree(runs["two"], run_dir)
    (run_dir / "notes.txt").write_text("mine")
    assert serial("run", str(CONFIGS / "kelvin_helmholtz.toml"), "--out", str(run_dir), *RUN, "--max-steps", "2",
                  "--overwrite") == 0
    left = sorted(str(p.relative_to(run_dir)) for p in run_dir.rglob("*"))
    assert not [p for p in left if p.endswith(".pvtp") or "piece_" in p or "rank_" in p], left
    assert all(Path(f).suffix == ".vtp" for f in read_run(run_dir).files)
    assert (run_dir / "notes.txt").read_text() == "mine"
    assert json.loads((run_dir / "metadata.json").read_text())["ranks"] == 1


def test_plot_draws_a_parallel_run(runs, tmp_path):
    pytest.importorskip("matplotlib")
    assert serial("plot", str(runs["two"]), "--snapshots", "last", "--pixels", "64", "--out", str(tmp_path)) == 0
    pictures = sorted(p.name for p in tmp_path.iterdir())
    assert "density_00004.png" in pictures and "kh_mode.png" in pictures and "totals.png" in pictures, pictures


def test_nan_on_one_rank_stops_every_rank_with_exit_code_3(tmp_path):
    out = tmp_path / "run"
    result = warp_sph(2, "nan", "6", "--", "run", str(CONFIGS / "kelvin_helmholtz.toml"), "--out", str(out),
                      *RUN, script=FAIL, timeout=120.0)
    assert result.returncode == 3, result.stderr[-3000:]
    # Every rank raised the same error; only rank 0 reports it.
    assert result.stderr.count("warp-sph: run stopped: non-finite") == 1, result.stderr
    metadata = json.loads((out / "metadata.json").read_text())
    assert "non-finite" in metadata["failed"] and metadata["last_good_step"] < 16
    run = read_run(out)
    last = run[-1]
    assert last.time == metadata["last_good_time"] and np.isfinite(last["velocity"]).all()
    assert last.particle_count == run[0].particle_count


@pytest.mark.parametrize("cadence", [None, "0.007"])
def test_two_ranks_step_as_one_process_at_any_output_cadence(cadence, tmp_path):
    """Leapfrog after a snapshot: the output's evaluation must not change the next step's dt or kick
    (the kick inputs are put back on several processes too), so two ranks stand at the time of one
    process after the same steps and hold its fields to round-off, whatever the cadence."""
    config = str(CONFIGS / "kelvin_helmholtz.toml")
    argv = ["--quiet", "--set", "scene.resolution=32", "--max-steps", "66"] + (
        [] if cadence is None else ["--set", f"output.interval={cadence}"])
    one, two = tmp_path / "one", tmp_path / "two"
    assert serial("run", config, "--out", str(one), *argv) == 0
    result = warp_sph(2, "run", config, "--out", str(two), *argv)
    assert result.returncode == 0, result.stderr[-3000:]
    a, b = final(one), final(two)
    assert len(read_run(one)) == len(read_run(two))
    assert abs(a.time - b.time) <= 1e-14 * a.time, (a.time, b.time)
    for name in FIELDS:
        assert np.abs(a[name] - b[name]).max() <= 1e-12 * np.abs(a[name]).max(), name
