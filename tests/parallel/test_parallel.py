"""The parallel layer in one process: space-filling curves, the decomposition's cell grid and
splitters, record layouts, the serial communicator, mpi4py not imported without a launcher, and the
.pvtp index read back by VTK with every particle of every piece (an empty one included)."""

import itertools
import os
import subprocess
import sys

import numpy as np
import pytest
from conftest import REPO

from warp_sph.io.pvtp import array_descriptors, read_pvtp, write_pvtp
from warp_sph.io.vtk import write_snapshot
from warp_sph.parallel import RecordLayout, SerialComm, build_decomposition, build_halo_plan, needs_rebalance
from warp_sph.parallel.decomposition import CellGrid
from warp_sph.parallel.records import pack
from warp_sph.parallel.sfc import hilbert_keys, morton_keys
from warp_sph.initial_conditions import Domain


@pytest.mark.parametrize("dimension,bits", [(2, 1), (2, 3), (2, 5), (3, 1), (3, 2), (3, 4)])
def test_hilbert_is_a_continuous_bijection(dimension, bits):
    n = 1 << bits
    cells = np.array(list(itertools.product(range(n), repeat=dimension)))
    keys = hilbert_keys(cells, bits)
    assert sorted(keys.tolist()) == list(range(n**dimension))
    path = cells[np.argsort(keys)]
    # Consecutive keys are face neighbours: every contiguous key range is a connected set of cells.
    assert np.all(np.abs(np.diff(path, axis=0)).sum(axis=1) == 1)
    assert np.all(path[0] == 0)


def test_morton_interleaves_bits_and_jumps():
    cells = np.array([[0, 0], [1, 0], [0, 1], [1, 1], [2, 0], [3, 3]])
    assert morton_keys(cells, 2).tolist() == [0, 2, 1, 3, 8, 15]
    path = np.array(list(itertools.product(range(4), repeat=2)))[np.argsort(morton_keys(
        np.array(list(itertools.product(range(4), repeat=2))), 2))]
    assert np.abs(np.diff(path, axis=0)).sum(axis=1).max() > 1  # why Hilbert is the default


def test_curve_rejects_bad_cells():
    with pytest.raises(ValueError, match=r"\[0, 2\^2\)"):
        hilbert_keys(np.array([[4, 0]]), 2)
    with pytest.raises(ValueError, match="bits = 32"):
        hilbert_keys(np.array([[0, 0]]), 32)


def test_cell_grid_tiles_periodic_axes_and_clamps_open_ones():
    domain = Domain((0.0, -1.0), (1.0, 1.0), (True, False))
    x = np.array([[0.05, -0.5], [0.95, 0.5], [0.5, 0.0]])
    grid = CellGrid.build(SerialComm(), x, domain, cell_size=0.3)
    assert grid.counts[0] == 3 and grid.width[0] == pytest.approx(1 / 3)  # floor(1 / 0.3) cells tile the axis
    assert grid.lower[1] == -0.5 and grid.width[1] == 0.3 and grid.counts[1] == 4  # from the particles' extent
    far = np.array([[1.2, -7.0], [-0.1, 9.0]])
    cells = grid.cell_coordinates(far)
    assert cells.tolist() == [[0, 0], [2, 3]]  # wrapped on x, clamped to the edge cells on y


def test_serial_decomposition_owns_everything_and_plans_no_halo():
    comm = SerialComm()
    rng = np.random.default_rng(0)
    x = rng.random((100, 3))
    domain = Domain((0.0,) * 3, (1.0,) * 3, (True, False, True))
    decomposition = build_decomposition(comm, x, domain, 0.2)
    assert decomposition.splitters.tolist() == [0, decomposition.grid.key_end]
    assert np.all(decomposition.rank_of(x) == 0) and decomposition.loads.tolist() == [100]
    plan = build_halo_plan(comm, decomposition, x, 0.2)
    assert plan.ghost_count == 0 and plan.send_count == 0 and len(plan.peers) == 0
    assert not needs_rebalance(comm, 100.0)


def test_bad_inputs_name_the_value():
    comm = SerialComm()
    domain = Domain((0.0,), (1.0,), (False,))
    with pytest.raises(ValueError, match="curve = 'peano'"):
        build_decomposition(comm, np.zeros((3, 1)), domain, 0.1, curve="peano")
    with pytest.raises(ValueError, match="cell size = 0.0"):
        build_decomposition(comm, np.zeros((3, 1)), domain, 0.0)
    with pytest.raises(ValueError, match="expected 3"):
        build_decomposition(comm, np.zeros((3, 1)), domain, 0.1, weights=np.ones(2))
    with pytest.raises(ValueError, match="threshold = 0.5"):
        needs_rebalance(comm, 1.0, threshold=0.5)
    with pytest.raises(ValueError, match="op = 'prod'"):
        comm.allreduce(1, "prod")


def test_record_layout_aligns_fields_and_round_trips():
    arrays = {"particle_id": np.arange(5, dtype=np.int32), "position": np.random.default_rng(1).random((5, 3)),
              "density": np.linspace(1, 2, 5).astype(np.float32), "mass": np.ones(5)}
    layout = RecordLayout.from_arrays(arrays, ["particle_id", "position", "density", "mass"])
    assert layout.itemsize == 8 * 4 + 4 + 4  # 3 + 1 float64, then the 4-byte fields: no padding
    assert all(layout.offsets[name] % np.dtype(arrays[name].dtype).itemsize == 0 for name in arrays)
    records = pack(layout, arrays, [4, 0, 2])
    assert records["particle_id"].tolist() == [4, 0, 2]
    assert np.array_equal(records["position"], arrays["position"][[4, 0, 2]])
    assert records.dtype["density"] == np.float32
    with pytest.raises(KeyError, match="'velocity'"):
        RecordLayout.from_arrays(arrays, ["velocity"])


def test_one_process_does_not_import_mpi4py():
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PMI_", "OMPI_", "PMIX_", "SLURM_", "MPI_"))}
    code = ("import sys; from warp_sph.parallel import world; c = world(); "
            "print(type(c).__name__, c.size, 'mpi4py' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=REPO, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["SerialComm", "1", "False"]


def test_pvtp_lists_pieces_and_vtk_reads_every_particle(tmp_path):
    rng = np.random.default_rng(4)
    pieces, positions, ids = [], [], []
    for rank, count in enumerate([7, 0, 4]):  # rank 1 has no particle
        x = rng.random((count, 2))
        data = {"density": rng.random(count), "velocity": rng.normal(size=(count, 2)),
                "particle_id": np.arange(count, dtype=np.int32) + 100 * rank, "frozen": np.ones(count, dtype=bool)}
        path = tmp_path / "snapshot_00003" / f"piece_{rank:05d}.vtp"
        path.parent.mkdir(exist_ok=True)
        write_snapshot(path, x, data, 0.125)
        pieces.append(path)
        positions.append(x)
        ids.append(data["particle_id"])
    index = write_pvtp(tmp_path / "snapshot_00003.pvtp", pieces, array_descriptors(x, data))
    text = index.read_text()
    assert 'Source="snapshot_00003/piece_00001.vtp"' in text  # relative: the run directory can move
    assert '<PDataArray type="Float64" Name="velocity" NumberOfComponents="3"' in text
    points, point_data, time = read_pvtp(index)
    assert time == 0.125
    assert point_data["particle_id"].tolist() == np.concatenate(ids).tolist()
    assert np.array_equal(points[:, :2], np.concatenate(positions)) and np.all(points[:, 2] == 0)
    assert point_data["velocity"].shape == (11, 3) and point_data["frozen"].dtype == np.uint8
    with pytest.raises(ValueError, match=r"\.pvtp"):
        write_pvtp(tmp_path / "x.vtp", pieces, array_descriptors(x, data))


def test_mpi_cases_reference_pairs_equal_the_package_brute_force():
    """tests/parallel/mpi_cases.py checks halos against integer pair codes; they are exactly
    warp_sph.neighbours.brute_force_pairs on a periodic and an open box."""
    from mpi_cases import reference_pairs

    from warp_sph.neighbours import brute_force_pairs

    rng = np.random.default_rng(9)
    for periodic in ((True, False), (False, False)):
        domain = Domain((0.0, 0.0), (1.0, 0.8), periodic)
        x = rng.random((150, 2)) * [1.0, 0.8]
        codes = reference_pairs(domain, x, 0.15)
        assert len(codes) > 100
        assert {(int(c >> 31), int(c & (2**31 - 1))) for c in codes} == brute_force_pairs(domain, x, 0.15)


def test_device_selection_without_gpus_is_the_cpu():
    import warp as wp

    from warp_sph.parallel import select_device

    if wp.is_cuda_available():
        assert select_device(SerialComm()) == "cuda:0"
    else:
        assert select_device(SerialComm()) == "cpu"
