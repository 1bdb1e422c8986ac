"""The Simulation on 2 and 4 MPI ranks gives the answers of one process: Sod (300 RK2 steps, frozen
buffers; and with a time-dependent alpha and conductivity), a 2D Sedov blast and Kelvin-Helmholtz
(adaptive h, periodic, the Balsara switch's gradients across the halo), Rayleigh-Taylor (frozen
walls, external gravity), and the polytrope under self-gravity by direct summation and by the tree
over all ranks' particles. Every field of every particle agrees to 1e-10 relative (max |difference|
over max |value|), the conserved totals to round-off, the particle set is the same, and every rank
took part. Each launch is one `mpiexec` of tests/parallel/mpi_engine.py; the one-process reference
runs here, in the test process."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO
from mpi_engine import CASES, FIELDS, run_case
from mpi_launch import launch_environment, mpiexec

from warp_sph.parallel import SerialComm

SCRIPT = Path(__file__).resolve().parent / "mpi_engine.py"
LAUNCHES = {"sod_sedov": ("sod", "sod_switches", "sedov_2d"),
            "kh_gravity": ("kelvin_helmholtz", "rayleigh_taylor", "polytrope_direct", "polytrope_tree")}
FIELD_TOLERANCE = 1e-10
TOTAL_TOLERANCE = 1e-12

pytestmark = pytest.mark.skipif(mpiexec() is None, reason="no mpiexec: pip install -e \".[test]\" brings the mpich wheel")


def launch(ranks: int, cases, out: Path, timeout: float = 240.0) -> dict:
    pytest.importorskip("mpi4py", reason="mpi4py is not installed: pip install -e \".[test]\"")
    command = [mpiexec(), "-n", str(ranks), sys.executable, str(SCRIPT), str(out), *cases]
    try:
        result = subprocess.run(command, capture_output=True, text=True, timeout=timeout, cwd=REPO,
                                env=launch_environment(ranks))
    except subprocess.TimeoutExpired as exc:
        pytest.fail(f"{ranks} ranks: no result after {timeout} s:\n{(exc.stderr or b'')[-4000:]}")
    if result.returncode != 0 or not out.is_file():
        pytest.fail(f"{ranks} ranks: exit code {result.returncode}\n{result.stdout[-2000:]}\n{result.stderr[-4000:]}")
    with np.load(out) as data:
        return {key: data[key] for key in data.files}


@pytest.fixture(scope="module")
def serial():
    """The one-process runs (computed once, on first use)."""
    cache = {}

    def get(case):
        if case not in cache:
            cache[case] = run_case(case, SerialComm(), str(REPO))
        return cache[case]

    return get


@pytest.fixture(scope="module", params=[(r, name) for r in (2, 4) for name in LAUNCHES],
                ids=lambda p: f"{p[0]}ranks-{p[1]}")
def parallel(request, tmp_path_factory):
    ranks, name = request.param
    return ranks, LAUNCHES[name], launch(ranks, LAUNCHES[name], tmp_path_factory.mktemp(f"engine{ranks}") / "out.npz")


def test_fields_agree_with_one_process(parallel, serial):
    ranks, cases, result = parallel
    assert int(result["ranks"]) == ranks
    failures = []
    for case in cases:
        reference = serial(case)
        assert int(result[f"{case}/steps"]) == int(reference["steps"]) == CASES[case][2]
        assert np.array_equal(result[f"{case}/particle_id"], reference["particle_id"])
        for name in FIELDS:
            a, b = reference[name], result[f"{case}/{name}"]
            change = a - b
            if name == "position":  # a particle on a periodic face may sit on either side of it
                length, periodic = reference["box_length"], reference["periodic"]
                change = np.where(periodic, change - length * np.round(change / length), change)
            difference = float(np.abs(change).max() / np.abs(a).max())
            if not difference <= FIELD_TOLERANCE:
                failures.append(f"{case} on {ranks} ranks: {name} differs by {difference:.3g} (relative)")
        # dt is the global minimum of the same per-particle limits: the clocks agree to round-off.
        assert float(result[f"{case}/time"]) == pytest.approx(float(reference["time"]), rel=1e-12)
    assert not failures, "\n".join(failures)


def test_conserved_totals_agree_to_round_off(parallel, serial):
    ranks, cases, result = parallel
    for case in cases:
        reference = serial(case)
        keys = [k for k in reference if k.startswith("total_")]
        assert keys and all(f"{case}/{k}" in result for k in keys)
        energy = sum(abs(float(reference[k])) for k in ("total_kinetic_energy", "total_thermal_energy",
                                                        "total_potential_energy") if k in reference)
        momentum = np.sqrt(2.0 * float(reference["total_mass"]) * float(reference["total_kinetic_energy"]))
        for key in keys:
            scale = {"total_mass": float(reference["total_mass"])}.get(key, momentum if "momentum" in key else energy)
            difference = abs(float(result[f"{case}/{key}"]) - float(reference[key]))
            assert difference <= TOTAL_TOLERANCE * scale, (case, ranks, key, difference, scale)


def test_every_rank_owns_particles_and_ghosts(parallel):
    """The decomposition really spread the particles: no rank sat idle, and halos were exchanged."""
    ranks, cases, result = parallel
    for case in cases:
        owned, ghosts = result[f"{case}/owned"], result[f"{case}/ghosts"]
        assert len(owned) == ranks and owned.min() > 0 and ghosts.min() > 0, (case, owned, ghosts)
        assert int(owned.sum()) == len(result[f"{case}/particle_id"])
        # Balanced by counts: within the threshold of a rebalance (1.1) plus one cell's worth.
        assert owned.max() / owned.mean() < 1.6, (case, owned)
    if "sod" in cases:  # the gas moves: particles migrated and plans were rebuilt again and again
        assert int(result["sod/rebuilds"]) > 10
