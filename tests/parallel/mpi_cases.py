"""Cases of the parallel layer run on several MPI ranks (tests/parallel/test_parallel_mpi.py starts them):
`mpiexec -n P python tests/parallel/mpi_cases.py OUT.json [CASE ...]`; without mpiexec they run on one rank.

Each case returns this rank's failures (strings); the harness gathers them, so a case fails on
every rank alike and rank 0 writes {case: [failures]} to OUT.json. Every rank generates the same
global particle set from a seed and keeps a non-spatial share of it (id mod P), so the reference
(O(N^2) neighbour pairs, field values by particle_id) is known everywhere without communication.
The reference pair search is warp_sph.neighbours.brute_force_pairs's, vectorised to integer codes
(tests/parallel/test_parallel.py checks that the two agree).
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
import traceback
from pathlib import Path

import numpy as np

from warp_sph.parallel import (  # noqa: E402
    HaloExchanger,
    build_decomposition,
    build_halo_plan,
    exchange_host,
    imbalance,
    migrate,
    world,
)
from warp_sph.initial_conditions import Domain  # noqa: E402

LENGTHS = (1.0, 0.8, 0.6)
COUNTS = {1: 300, 2: 600, 3: 800}
RADII = {1: 0.03, 2: 0.08, 3: 0.15}


def global_particles(dimension: int, periodic: tuple[bool, ...], seed: int = 7, clustered: bool = True):
    """Positions (half uniform, half in a blob; open axes reach 0.1 beyond the box), masses, velocities."""
    rng = np.random.default_rng(seed + 10 * dimension + sum(p << i for i, p in enumerate(periodic)))
    n = COUNTS[dimension]
    lengths = np.array(LENGTHS[:dimension])
    x = rng.random((n, dimension)) * lengths
    if clustered:
        blob = n // 2
        x[:blob] = 0.3 * lengths + rng.normal(0.0, 0.08, (blob, dimension)) * lengths
    for axis in range(dimension):
        if periodic[axis]:
            x[:, axis] = np.mod(x[:, axis], lengths[axis])
        else:
            x[:, axis] = np.clip(x[:, axis], -0.1, lengths[axis] + 0.1)
    domain = Domain(tuple([0.0] * dimension), tuple(lengths.tolist()), tuple(periodic))
    masses = rng.random(n) + 0.5
    velocities = rng.normal(size=(n, dimension))
    return domain, x, masses, velocities, np.arange(n, dtype=np.int32)


def local_share(comm, arrays: dict) -> dict:
    n = len(arrays["particle_id"])
    keep = np.arange(n) % comm.size == comm.rank
    return {k: v[keep] for k, v in arrays.items()}


def check_ownership(comm, decomposition, owned: dict, truth: dict, failures: list, label: str):
    """Every particle on exactly one rank, on the owner of its cell, with its own field values."""
    ids = owned["particle_id"]
    everyone = np.concatenate(comm.allgather(ids))
    n = len(truth["particle_id"])
    if len(everyone) != n or len(np.unique(everyone)) != n:
        counts = np.bincount(everyone, minlength=n)
        failures.append(f"{label}: {len(everyone)} owned for {n} particles; missing {np.flatnonzero(counts == 0)[:5]}, "
                        f"duplicated {np.flatnonzero(counts > 1)[:5]}")
    wrong = np.flatnonzero(decomposition.rank_of(owned["position"]) != comm.rank)
    if len(wrong):
        failures.append(f"{label}: rank {comm.rank} holds {len(wrong)} particles of other domains")
    for name, values in owned.items():
        if not np.array_equal(values, truth[name][ids]):
            failures.append(f"{label}: field {name} changed in migration on rank {comm.rank}")


def pair_codes(domain, x: np.ndarray, ids: np.ndarray, radius: float, rows: int | None = None) -> np.ndarray:
    """Codes id_i * 2^31 + id_j of the ordered pairs (i among the first `rows` points, j any, ids
    different) closer than `radius` by the minimum image: the O(N^2) search of
    warp_sph.neighbours.brute_force_pairs, as integers (one occurrence per pair found)."""
    x = np.asarray(x, dtype=np.float64).reshape(len(ids), domain.dimension)
    rows = len(ids) if rows is None else rows
    d = domain.displacement_numpy(x[:rows, None, :], x[None, :, :])
    a, b = np.nonzero(((d**2).sum(axis=-1) < radius * radius) & (ids[:rows, None] != ids[None, :]))
    return ids[a].astype(np.int64) * (1 << 31) + ids[b]


def check_pairs(comm, domain, owned: dict, ghosts: dict, truth: np.ndarray, radius: float, failures: list, label: str):
    """The pairs (i owned, j owned or ghost) within the radius equal the O(N^2) pairs of i, once each.

    truth: pair_codes of all particles (ids = indices)."""
    ids = np.concatenate([owned["particle_id"], ghosts["particle_id"]]).astype(np.int64)
    x = np.concatenate([owned["position"], ghosts["position"]]).reshape(len(ids), domain.dimension)
    n_owned = len(owned["particle_id"])
    if len(np.unique(ids)) != len(ids):
        failures.append(f"{label}: rank {comm.rank} holds a particle twice among {n_owned} owned "
                        f"and {len(ids) - n_owned} ghosts")
    found, counts = np.unique(pair_codes(domain, x, ids, radius, n_owned), return_counts=True)
    expected = truth[np.isin(truth >> 31, owned["particle_id"])]
    missing = np.setdiff1d(expected, found)
    extra = np.setdiff1d(found, expected)
    twice = int(np.count_nonzero(counts > 1))
    if len(missing) or len(extra) or twice:
        example = [(int(c >> 31), int(c & ((1 << 31) - 1))) for c in missing[:3]]
        failures.append(f"{label}: rank {comm.rank}: {len(missing)} pairs missing (e.g. {example}), "
                        f"{len(extra)} extra, {twice} found twice, of {len(expected)}")
    return len(expected)


def halo_round_trip(comm, domain, x, masses, velocities, ids, radius, cell_size, failures, label, curve="hilbert"):
    truth = {"position": x, "mass": masses, "velocity": velocities, "particle_id": ids}
    start = local_share(comm, truth)
    decomposition = build_decomposition(comm, start["position"], domain, cell_size, curve=curve)
    owned = migrate(comm, decomposition, start)
    check_ownership(comm, decomposition, owned, truth, failures, label)
    plan = build_halo_plan(comm, decomposition, owned["position"], radius)
    ghosts = exchange_host(comm, plan, owned, ["position", "particle_id", "mass"])
    for name in ("position", "mass"):
        if not np.array_equal(ghosts[name], truth[name][ghosts["particle_id"]]):
            failures.append(f"{label}: ghost {name} differs from its owner's on rank {comm.rank}")
    check_pairs(comm, domain, owned, ghosts, reference_pairs(domain, x, radius), radius, failures, label)
    return decomposition, owned, plan


PERIODICITY = {
    1: [(False,), (True,)],
    2: [(False, False), (True, True), (True, False)],
    3: [(False, False, False), (True, True, True), (False, True, True)],
}


def case_halo_pairs(comm) -> list[str]:
    """1D/2D/3D, periodic, open and mixed axes, decomposition cells of 1, 1/2.3 and 2 radii."""
    failures = []
    for d in (1, 2, 3):
        for periodic in PERIODICITY[d]:
            domain, x, m, v, ids = global_particles(d, periodic)
            radius = RADII[d]
            factors = (1.0, 1 / 2.3, 2.0) if d < 3 else (1.0, 0.5)
            for factor in factors:
                label = f"{d}D periodic={periodic} cell={factor:.3g} R"
                halo_round_trip(comm, domain, x, m, v, ids, radius, factor * radius, failures, label)
    return failures


def case_morton_curve(comm) -> list[str]:
    failures = []
    domain, x, m, v, ids = global_particles(2, (True, False))
    halo_round_trip(comm, domain, x, m, v, ids, RADII[2], RADII[2], failures, "2D morton", curve="morton")
    return failures


def case_periodic_wrap(comm) -> list[str]:
    """Particles hugging the faces and corners of a periodic box: their pairs exist only across the
    faces, through the minimum image."""
    failures = []
    for d in (1, 2, 3):
        rng = np.random.default_rng(3 + d)
        n = 200
        lengths = np.array(LENGTHS[:d])
        radius = RADII[d]
        # Every particle within half a radius of a face.
        x = rng.random((n, d)) * 0.5 * radius
        flip = rng.random((n, d)) < 0.5
        x = np.where(flip, lengths - x - 1e-9, x)
        domain = Domain(tuple([0.0] * d), tuple(lengths.tolist()), tuple([True] * d))
        pairs = reference_pairs(domain, x, radius)
        i, j = pairs >> 31, pairs & ((1 << 31) - 1)
        across = int(np.count_nonzero(np.any(np.abs(x[i] - x[j]) > radius, axis=1)))
        if across == 0:
            failures.append(f"{d}D wrap: the set-up has no pair across a face")
        halo_round_trip(comm, domain, x, rng.random(n) + 1, rng.normal(size=(n, d)), np.arange(n, dtype=np.int32),
                        radius, radius, failures, f"{d}D periodic faces")
    return failures


def case_empty_domains(comm) -> list[str]:
    """All particles in one decomposition cell: one rank owns them, the others are empty; then
    particles move into rank 0's domain and the others empty out; halos still pair exactly."""
    failures = []
    d = 2
    rng = np.random.default_rng(11)
    radius = RADII[d]
    domain = Domain((0.0, 0.0), (1.0, 0.8), (True, False))
    n = 120
    x = 0.5 + rng.random((n, d)) * 0.2 * radius
    truth = {"position": x, "mass": rng.random(n) + 1, "particle_id": np.arange(n, dtype=np.int32)}
    start = local_share(comm, truth)
    decomposition = build_decomposition(comm, start["position"], domain, radius)
    owned = migrate(comm, decomposition, start)
    check_ownership(comm, decomposition, owned, truth, failures, "one cell")
    holders = sum(1 for c in comm.allgather(len(owned["particle_id"])) if c > 0)
    if holders != 1:
        failures.append(f"one cell: {holders} ranks hold particles, expected 1")
    plan = build_halo_plan(comm, decomposition, owned["position"], radius)
    ghosts = exchange_host(comm, plan, owned, ["position", "particle_id", "mass"])
    check_pairs(comm, domain, owned, ghosts, reference_pairs(domain, x, radius), radius, failures, "one cell")

    domain, x, m, v, ids = global_particles(d, (True, False))
    decomposition, owned, _ = halo_round_trip(comm, domain, x, m, v, ids, radius, radius, failures, "spread")
    # Every particle moves onto a position rank 0 owned: ranks 1 ... P-1 empty out.
    rank0 = np.concatenate(comm.allgather(owned["position"] if comm.rank == 0 else np.zeros((0, d))))
    if len(rank0) == 0:
        return failures + ["spread: rank 0 owns nothing"]
    moved = rank0[np.arange(len(x)) % len(rank0)] + 1e-7 * np.random.default_rng(5).random((len(x), d))
    moved = moved[np.argsort(decomposition.rank_of(moved), kind="stable")]
    keep = decomposition.rank_of(moved) == 0
    moved = moved[keep]
    truth = {"position": moved, "mass": m[: len(moved)], "particle_id": np.arange(len(moved), dtype=np.int32)}
    start = local_share(comm, truth)
    owned = migrate(comm, decomposition, start)
    check_ownership(comm, decomposition, owned, truth, failures, "emptied")
    if comm.rank > 0 and len(owned["particle_id"]):
        failures.append(f"emptied: rank {comm.rank} still holds {len(owned['particle_id'])} particles")
    plan = build_halo_plan(comm, decomposition, owned["position"], radius)
    ghosts = exchange_host(comm, plan, owned, ["position", "particle_id", "mass"])
    check_pairs(comm, domain, owned, ghosts, reference_pairs(domain, moved, radius), radius, failures, "emptied")
    if plan.ghost_count and comm.rank == 0:
        failures.append(f"emptied: rank 0 received {plan.ghost_count} ghosts from empty ranks")
    return failures


def _max_cell_weight(decomposition, x, weights):
    grid = decomposition.grid
    cells = grid.cell_coordinates(x)
    linear = np.zeros(len(x), dtype=np.int64)
    for a in range(grid.dimension - 1, -1, -1):
        linear = linear * grid.counts[a] + cells[:, a]
    _, inverse = np.unique(linear, return_inverse=True)
    return np.bincount(inverse.reshape(-1), weights=weights).max()


def case_rebalance(comm) -> list[str]:
    """Particles crowd into a corner: the old domains are out of balance; a new decomposition and one
    migration balance them to within one cell, every particle still held once with its fields."""
    failures = []
    for d, periodic in ((2, (True, True)), (3, (False, False, False))):
        domain, x, m, v, ids = global_particles(d, periodic, clustered=False)
        radius = RADII[d]
        decomposition, owned, _ = halo_round_trip(comm, domain, x, m, v, ids, radius, radius, failures, f"{d}D start")
        squeeze = np.array(LENGTHS[:d]) * 0.05 + (x - 0.0) * 0.3
        truth = {"position": squeeze, "mass": m, "velocity": v, "particle_id": ids}
        mine = owned["particle_id"]
        moved = {"position": squeeze[mine], "mass": owned["mass"], "velocity": owned["velocity"], "particle_id": mine}
        owned = migrate(comm, decomposition, moved)
        crowded = imbalance(comm, len(owned["particle_id"]))
        if comm.size > 1 and not crowded > 1.1:
            failures.append(f"{d}D: crowding left the imbalance at {crowded:.3f}; the case tests nothing")
        new = build_decomposition(comm, owned["position"], domain, radius)
        owned = migrate(comm, new, owned)
        check_ownership(comm, new, owned, truth, failures, f"{d}D rebalanced")
        counts = np.array(comm.allgather(len(owned["particle_id"])), dtype=float)
        limit = counts.mean() + _max_cell_weight(new, squeeze, np.ones(len(squeeze)))
        if counts.max() > limit:
            failures.append(f"{d}D rebalanced: loads {counts.tolist()} exceed mean + one cell = {limit}")
        if not np.array_equal(np.asarray(new.loads, dtype=float), counts):
            failures.append(f"{d}D: decomposition loads {new.loads.tolist()} differ from the counts {counts.tolist()}")
        plan = build_halo_plan(comm, new, owned["position"], radius)
        ghosts = exchange_host(comm, plan, owned, ["position", "particle_id"])
        check_pairs(comm, domain, owned, ghosts, reference_pairs(domain, squeeze, radius), radius, failures,
                    f"{d}D rebalanced")
    return failures


def case_cost_weights(comm) -> list[str]:
    """Weights 4 for x < 0.5 and 1 elsewhere: the weighted loads balance, not the counts."""
    failures = []
    domain, x, m, v, ids = global_particles(2, (True, True), clustered=False)
    weights_all = np.where(x[:, 0] < 0.5, 4.0, 1.0)
    truth = {"position": x, "particle_id": ids, "weight": weights_all}
    start = local_share(comm, truth)
    decomposition = build_decomposition(comm, start["position"], domain, RADII[2], weights=start["weight"])
    owned = migrate(comm, decomposition, start)
    check_ownership(comm, decomposition, owned, truth, failures, "weighted")
    loads = np.array(comm.allgather(float(owned["weight"].sum())))
    limit = loads.mean() + _max_cell_weight(decomposition, x, weights_all)
    if loads.max() > limit:
        failures.append(f"weighted loads {loads.tolist()} exceed mean + one cell = {limit}")
    counts = np.array(comm.allgather(len(owned["particle_id"])))
    if comm.size > 1 and counts.max() - counts.min() < 0.2 * counts.mean():
        failures.append(f"weighted: counts {counts.tolist()} are balanced as if the weights were ignored")
    return failures


def case_device_exchange(comm) -> list[str]:
    """HaloExchanger on Warp arrays (CPU device) writes the same ghosts as the host exchange, after
    the owned particles, for mixed field types (vec2d, float64, float32, int32); directly and through
    host staging buffers (the path of a GPU without CUDA-aware MPI)."""
    import warp as wp

    wp.config.quiet = True
    failures = []
    domain, x, m, v, ids = global_particles(2, (True, False))
    truth = {"position": x, "mass": m, "velocity": v, "particle_id": ids,
             "density": (m * 3).astype(np.float32)}
    start = local_share(comm, truth)
    decomposition = build_decomposition(comm, start["position"], domain, RADII[2])
    owned = migrate(comm, decomposition, start)
    plan = build_halo_plan(comm, decomposition, owned["position"], RADII[2])
    names = ["position", "mass", "particle_id", "density"]
    host = exchange_host(comm, plan, owned, names)
    n, g = plan.owned_count, plan.ghost_count
    types = {"position": wp.vec2d, "mass": wp.float64, "particle_id": wp.int32, "density": wp.float32,
             "velocity": wp.vec2d}
    for staged in (False, True):
        arrays = {}
        for name, dtype in types.items():
            values = np.asarray(owned[name])
            shape = (n + g + 3,) + values.shape[1:]
            full = np.full(shape, -1, dtype=values.dtype)
            full[:n] = values
            arrays[name] = wp.array(full, dtype=dtype, device="cpu")
        exchanger = HaloExchanger(comm, arrays, names, "cpu", staged=staged)
        how = "staged" if staged else "direct"
        if exchanger._buffer(None, 1).direct == staged:
            failures.append(f"device exchange: the {how} exchanger does not take the {how} path")
        for _ in range(2):  # the buffers are reused
            exchanger.exchange(plan, arrays)
        for name in names:
            got = arrays[name].numpy()
            if not np.array_equal(got[n : n + g], host[name]):
                failures.append(f"device exchange ({how}): ghosts of {name} differ from the host exchange on rank "
                                f"{comm.rank}")
            if not np.array_equal(got[:n], owned[name]) or not np.all(got[n + g :] == -1):
                failures.append(f"device exchange ({how}): {name} written outside the ghost range on rank {comm.rank}")
        if not np.all(arrays["velocity"].numpy()[n:] == -1):
            failures.append(f"device exchange ({how}): a field not in the list was written")
    return failures


def case_collectives(comm) -> list[str]:
    failures = []
    r, p = comm.rank, comm.size
    if comm.allreduce(r + 1, "sum") != p * (p + 1) // 2:
        failures.append("allreduce sum of ints")
    if comm.allreduce(float(r), "min") != 0.0 or comm.allreduce(float(r), "max") != p - 1:
        failures.append("allreduce min/max of floats")
    a = comm.allreduce(np.array([r, -r], dtype=np.int64), "max")
    if a.tolist() != [p - 1, 0]:
        failures.append(f"allreduce of arrays: {a}")
    dtype = np.dtype([("x", np.float64, (3,)), ("id", np.int32)])
    counts = np.array([(r + k) % 3 for k in range(p)], dtype=np.int64)
    send = np.zeros(int(counts.sum()), dtype=dtype)
    offset = 0
    for k in range(p):
        send["id"][offset : offset + counts[k]] = 1000 * r + k
        send["x"][offset : offset + counts[k]] = r + 0.5
        offset += counts[k]
    recv = comm.alltoallv(send, counts)
    expected = [1000 * s + r for s in range(p) for _ in range((s + r) % 3)]
    if recv["id"].tolist() != expected or not np.all(recv["x"][:, 0] == np.repeat(np.arange(p) + 0.5,
                                                                                   [(s + r) % 3 for s in range(p)])):
        failures.append(f"alltoallv on rank {r}: got {recv['id'].tolist()}, expected {expected}")
    return failures


def case_parallel_snapshot(comm) -> list[str]:
    """Each rank writes its piece (rank 1 none), rank 0 the .pvtp and the .pvd; VTK's reader sees
    every particle once with its values."""
    from warp_sph.io.pvd import PvdCollection
    from warp_sph.io.pvtp import read_pvtp
    from warp_sph.parallel.output import write_parallel_snapshot

    failures = []
    base = comm.bcast(tempfile.mkdtemp(prefix="warp_sph_pvtp_") if comm.rank == 0 else None)
    n = 50
    rng = np.random.default_rng(2)
    x = rng.random((n, 2))
    density = rng.random(n)
    velocity = rng.normal(size=(n, 2))
    ids = np.arange(n, dtype=np.int32)
    mine = np.arange(n) % comm.size == comm.rank
    if comm.size > 1 and comm.rank == 1:
        mine[:] = False
    if comm.size > 1 and comm.rank == 0:
        mine |= np.arange(n) % comm.size == 1
    pvd = PvdCollection(Path(base) / "sim.pvd") if comm.rank == 0 else None
    for k, t in enumerate((0.0, 0.25)):
        write_parallel_snapshot(comm, Path(base) / "snapshots", k, t, x[mine],
                                {"density": density[mine] + t, "velocity": velocity[mine], "particle_id": ids[mine],
                                 "frozen": np.zeros(mine.sum(), dtype=bool)}, pvd=pvd)
    if comm.rank == 0:
        entries = pvd.entries()
        relative = all(f.endswith(".pvtp") and not f.startswith("/") for _, f in entries)
        if [t for t, _ in entries] != [0.0, 0.25] or not relative:
            failures.append(f"pvd entries {entries}")
        for t, rel in entries:
            pos, data, time = read_pvtp(Path(base) / rel)
            order = np.argsort(data["particle_id"])
            if sorted(data["particle_id"].tolist()) != ids.tolist():
                failures.append(f"{rel}: particle ids {sorted(data['particle_id'].tolist())[:10]} ...")
                continue
            if not (np.array_equal(pos[order, :2], x) and np.all(pos[:, 2] == 0)
                    and np.array_equal(data["density"][order], density + t)
                    and np.array_equal(data["velocity"][order, :2], velocity) and time == t):
                failures.append(f"{rel}: values differ from what the ranks wrote")
            if data["frozen"].dtype != np.uint8 or data["velocity"].shape != (n, 3):
                failures.append(f"{rel}: types {data['frozen'].dtype}, {data['velocity'].shape}")
    comm.barrier()
    return failures


def reference_pairs(domain, x, radius) -> np.ndarray:
    return pair_codes(domain, x, np.arange(len(x), dtype=np.int64), radius)


CASES = {name[5:]: fn for name, fn in globals().items() if name.startswith("case_")}


def main(argv: list[str]) -> int:
    out = Path(argv[0])
    names = argv[1:] or list(CASES)
    comm = world()
    results, seconds = {}, {}
    for name in names:
        start = time.perf_counter()
        try:
            failures = CASES[name](comm)
        except Exception:  # reported, not raised: the other ranks may be past every collective
            failures = [f"rank {comm.rank} raised:\n{traceback.format_exc()}"]
            # Printed at once: if the other ranks wait in a collective, the launch times out and the
            # test shows this.
            print(failures[0], file=sys.stderr, flush=True)
        gathered = comm.allgather(failures)
        results[name] = [f for rank_failures in gathered for f in rank_failures]
        seconds[name] = round(time.perf_counter() - start, 3)
    if comm.rank == 0:
        out.write_text(json.dumps({"size": comm.size, "mpi": comm.is_mpi, "results": results, "seconds": seconds},
                                  indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
