"""The parallel layer on 1, 2 and 4 MPI ranks (CPU): halos and migration against an O(N^2)
neighbour list in 1D/2D/3D (periodic, open, mixed axes, particles hugging periodic faces), domains
that are or become empty, rebalancing, cost weights, the device halo exchange, the collectives and
parallel snapshots read back with VTK. The cases live in tests/parallel/mpi_cases.py; each rank count is one
`mpiexec` launch (one plain process for 1 rank: the serial stand-in communicator)."""

import json
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import REPO
from mpi_launch import launch_environment, mpiexec

CASES = Path(__file__).resolve().parent / "mpi_cases.py"
NAMES = ["collectives", "halo_pairs", "morton_curve", "periodic_wrap", "empty_domains", "rebalance", "cost_weights",
         "device_exchange", "parallel_snapshot"]


def run_cases(ranks: int, out: Path, timeout: float = 240.0) -> dict:
    command = [sys.executable, str(CASES), str(out)]
    if ranks > 1:
        launcher = mpiexec()
        if launcher is None:
            pytest.skip("no mpiexec: pip install -e \".[test]\" brings the mpich wheel")
        command = [launcher, "-n", str(ranks)] + command
    try:
        result = subprocess.run(command, capture_output=True, text=True, timeout=timeout, env=launch_environment(ranks),
                                cwd=REPO)
    except subprocess.TimeoutExpired as exc:
        pytest.fail(f"{ranks} ranks: no result after {timeout} s (a rank waits in a collective?):\n"
                    f"{(exc.stderr or b'')[-4000:]}")
    if result.returncode != 0 or not out.is_file():
        pytest.fail(f"{ranks} ranks: exit code {result.returncode}\n{result.stdout[-2000:]}\n{result.stderr[-4000:]}")
    return json.loads(out.read_text())


@pytest.fixture(scope="module", params=[1, 2, 4], ids=lambda p: f"{p}ranks")
def outcome(request, tmp_path_factory):
    ranks = request.param
    if ranks > 1:
        pytest.importorskip("mpi4py", reason="mpi4py is not installed: pip install -e \".[test]\" (or \".[mpi]\")")
    return run_cases(ranks, tmp_path_factory.mktemp(f"mpi{ranks}") / "results.json")


def test_ranks_and_communicator(outcome, request):
    ranks = request.node.callspec.params["outcome"]
    assert outcome["size"] == ranks
    # One process never imports mpi4py: the serial stand-in serves it.
    assert outcome["mpi"] is (ranks > 1)
    assert sorted(outcome["results"]) == sorted(NAMES)


@pytest.mark.parametrize("case", NAMES)
def test_case(outcome, case):
    failures = outcome["results"][case]
    assert not failures, "\n".join(failures)


def test_an_error_on_one_rank_stops_every_rank():
    pytest.importorskip("mpi4py", reason="mpi4py is not installed: pip install -e \".[test]\" (or \".[mpi]\")")
    launcher = mpiexec()
    if launcher is None:
        pytest.skip("no mpiexec: pip install -e \".[test]\" brings the mpich wheel")
    command = [launcher, "-n", "2", sys.executable, str(Path(__file__).resolve().parent / "mpi_abort.py")]
    try:
        result = subprocess.run(command, capture_output=True, text=True, timeout=60, cwd=REPO,
                                env=launch_environment(2))
    except subprocess.TimeoutExpired:
        pytest.fail("rank 0 still waits in its barrier 60 s after rank 1 failed")
    assert result.returncode != 0
    assert "rank 1 fails on purpose" in result.stderr
    assert "the barrier completed" not in result.stdout
