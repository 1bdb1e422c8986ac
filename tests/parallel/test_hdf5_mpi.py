"""HDF5 snapshots of a run on 2 processes (`mpiexec -n 2 warp-sph run ... output.formats = ["vtk",
"hdf5"]`): rank 0 gathers the particles into one file per snapshot, which yt reads as the file of a
one-process run (the same ids in the same order, the same density to round-off)."""

from __future__ import annotations

import contextlib
import io
import subprocess
import sys

import numpy as np
import pytest
from conftest import CONFIGS, REPO
from mpi_launch import launch_environment, mpiexec

from warp_sph.cli import main

RUN = ["--quiet", "--set", "scene.resolution=50", "--set", "time.t_end=0.02", "--set", "output.interval=0.01",
       "--set", 'output.formats=["vtk", "hdf5"]']

pytestmark = pytest.mark.skipif(mpiexec() is None, reason="no mpiexec: pip install -e \".[test]\" brings the mpich wheel")


def test_a_two_rank_run_writes_one_hdf5_file_per_snapshot(tmp_path):
    pytest.importorskip("mpi4py", reason="mpi4py is not installed: pip install -e \".[test]\"")
    pytest.importorskip("h5py")
    yt = pytest.importorskip("yt")
    yt.set_log_level(40)
    config = str(CONFIGS / "sod.toml")
    two, one = tmp_path / "two", tmp_path / "one"
    command = [mpiexec(), "-n", "2", sys.executable, "-m", "warp_sph", "run", config, "--out", str(two), *RUN]
    result = subprocess.run(command, capture_output=True, text=True, timeout=300, cwd=REPO,
                            env=launch_environment(2))
    assert result.returncode == 0, result.stderr[-3000:]
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        assert main(["run", config, "--out", str(one), *RUN]) == 0
    assert sorted(p.name for p in (two / "snapshots").glob("*.hdf5")) == [f"snapshot_{i:05d}.hdf5" for i in range(3)]
    parallel = yt.load(str(two / "snapshots" / "snapshot_00002.hdf5"))
    serial = yt.load(str(one / "snapshots" / "snapshot_00002.hdf5"))
    a, b = parallel.all_data(), serial.all_data()
    assert float(parallel.current_time) == float(serial.current_time) == pytest.approx(0.02)
    np.testing.assert_array_equal(a["PartType0", "ParticleIDs"].v, b["PartType0", "ParticleIDs"].v)
    np.testing.assert_allclose(a["PartType0", "Densities"].v, b["PartType0", "Densities"].v, rtol=1e-12)
    np.testing.assert_allclose(a["PartType0", "Coordinates"].v, b["PartType0", "Coordinates"].v, rtol=0, atol=1e-12)
