"""The phase-1 prototype (warp_sph.parallel.prototype) runs scenes on 2 and 4 MPI ranks through the
unchanged HydroSolver, with migration, halo exchanges before each sweep and a skin; its fields equal
one process's Simulation to round-off, and its conserved totals too. Sod: constant h, frozen buffers,
RK2; Sedov 2D: periodic box, adaptive h (the h cap agreed by all ranks, h and Omega in the second
exchange)."""

import subprocess
import sys

import numpy as np
import pytest
from conftest import CONFIGS, REPO
from mpi_launch import launch_environment, mpiexec

from warp_sph import Simulation

pytest.importorskip("mpi4py", reason="mpi4py is not installed: pip install -e \".[test]\" (or \".[mpi]\")")

RUNS = {
    "sod": ("sod.toml", [], 150),
    "sedov_2d": ("sedov_2d.toml", ["scene.resolution=24", "run.precision=float64"], 50),
}


def serial_fields(config, overrides, steps):
    sim = Simulation.from_config(CONFIGS / config, overrides=overrides, device="cpu")
    for _ in range(steps):  # the prototype adapts the grid after every step
        sim.step()
    return sim, {k: sim.get(k) for k in ("position", "velocity", "entropy", "density", "pressure")}


# Sedov on 2 ranks only: it covers adaptive h; 4 oversubscribed ranks would add 15 s.
@pytest.mark.parametrize("scene,ranks", [("sod", 2), ("sod", 4), ("sedov_2d", 2)])
def test_prototype_matches_one_process(scene, ranks, tmp_path):
    launcher = mpiexec()
    if launcher is None:
        pytest.skip("no mpiexec: pip install -e \".[test]\" brings the mpich wheel")
    config, overrides, steps = RUNS[scene]
    out = tmp_path / "result.npz"
    command = [launcher, "-n", str(ranks), sys.executable, "-m", "warp_sph.parallel.prototype", str(CONFIGS / config),
               "--steps", str(steps), "--out", str(out), "--snapshot", str(tmp_path / "snapshots")]
    for item in overrides:
        command += ["--set", item]
    result = subprocess.run(command, capture_output=True, text=True, timeout=300, cwd=REPO,
                            env=launch_environment(ranks))
    assert result.returncode == 0, result.stderr[-4000:]
    got = np.load(out)
    assert int(got["rebuilds"]) > 1  # particles crossed domains: migration and new plans happened
    counts = got["counts"]
    assert len(counts) == ranks and counts[:, 1].sum() > 0  # ghosts were exchanged
    sim, ref = serial_fields(config, overrides, steps)
    assert float(got["time"]) == pytest.approx(sim.time, rel=1e-12)
    for name, values in ref.items():
        scale = np.abs(values).max()
        error = np.abs(got[name].reshape(values.shape) - values).max() / scale
        assert error < 1e-10, f"{name}: max relative difference {error:.3g} from one process"
    totals = sim.totals()
    assert float(got["total_mass"]) == pytest.approx(totals["mass"], rel=1e-13)
    assert float(got["total_total_energy"]) == pytest.approx(totals["total_energy"], rel=1e-12)
    # The parallel snapshot holds every particle once.
    from warp_sph.io.pvtp import read_pvtp

    _, data, time = read_pvtp(tmp_path / "snapshots" / "snapshot_00000.pvtp")
    assert sorted(data["particle_id"].tolist()) == list(range(len(ref["density"])))
    assert time == pytest.approx(sim.time, rel=1e-12)
