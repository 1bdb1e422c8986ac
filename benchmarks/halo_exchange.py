"""Costs of the parallel layer per rank: decomposition, migration, halo plan, halo exchanges (host
records and Warp device records), and the halo size for Hilbert against Morton domains.

    mpiexec -n 4 python benchmarks/halo_exchange.py [--per-rank 20000] [--dimension 3] [--repeat 20]

Particles: a jittered lattice in a periodic unit box, N = per-rank x ranks (weak scaling), radius
for about 50 neighbours (cubic spline, eta = 1.2: 2 h with h = 1.2 spacing); each rank starts with
a non-spatial share; after the first migration the particles are displaced by 0.1 spacing and
migrated again (the steady-state migration). Times are the slowest rank's, median of the repeats.
"""

import argparse
import sys
import time
from pathlib import Path

import numpy as np


from warp_sph.parallel import (  # noqa: E402
    HaloExchanger,
    build_decomposition,
    build_halo_plan,
    exchange_host,
    migrate,
    world,
)
from warp_sph.initial_conditions import Domain  # noqa: E402


def timed(comm, repeat, fn):
    samples = []
    result = None
    for _ in range(repeat):
        comm.barrier()
        start = time.perf_counter()
        result = fn()
        samples.append(time.perf_counter() - start)
    return float(comm.allreduce(float(np.median(samples)), "max")), result


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--per-rank", type=int, default=20000)
    parser.add_argument("--dimension", type=int, default=3)
    parser.add_argument("--repeat", type=int, default=10)
    args = parser.parse_args()
    comm = world()
    d = args.dimension
    total = args.per_rank * comm.size
    side = int(round(total ** (1.0 / d)))
    spacing = 1.0 / side
    rng = np.random.default_rng(1)
    grid = np.stack(np.meshgrid(*[np.arange(side)] * d, indexing="ij"), axis=-1).reshape(-1, d)
    x = np.mod((grid + 0.5 + 0.1 * rng.standard_normal(grid.shape)) * spacing, 1.0)
    n = len(x)
    radius = 2.0 * 1.2 * spacing
    domain = Domain((0.0,) * d, (1.0,) * d, (True,) * d)
    mine = np.arange(n) % comm.size == comm.rank
    fields = {"position": x[mine], "velocity": rng.standard_normal((mine.sum(), d)), "mass": np.ones(mine.sum()),
              "entropy": np.ones(mine.sum()), "smoothing_length": np.full(mine.sum(), 1.2 * spacing),
              "particle_id": np.arange(n, dtype=np.int32)[mine]}
    rows = []
    t, decomposition = timed(comm, args.repeat, lambda: build_decomposition(comm, fields["position"], domain, radius))
    rows.append(("decomposition (bisection over keys)", t))
    owned = migrate(comm, decomposition, fields)
    shifted = dict(owned)
    shifted["position"] = np.mod(owned["position"] + 0.1 * spacing * rng.standard_normal(owned["position"].shape), 1.0)
    t, moved = timed(comm, args.repeat, lambda: migrate(comm, decomposition, shifted))
    leaving = int(comm.allreduce(int(np.count_nonzero(decomposition.rank_of(shifted["position"]) != comm.rank)), "sum"))
    rows.append((f"migration, all fields ({leaving} of {n} particles move)", t))
    t, plan = timed(comm, args.repeat, lambda: build_halo_plan(comm, decomposition, moved["position"], radius))
    rows.append(("halo plan", t))
    first = ["position", "velocity", "mass"]
    second = ["smoothing_length", "entropy", "mass"]  # stand-ins of density, pressure, sound speed
    t, _ = timed(comm, args.repeat, lambda: exchange_host(comm, plan, moved, first))
    rows.append(("exchange 1, host records (position, velocity, mass)", t))
    t, _ = timed(comm, args.repeat, lambda: exchange_host(comm, plan, moved, second))
    rows.append(("exchange 2, host records (3 scalars)", t))

    import warp as wp

    wp.config.quiet = True
    vec = {1: wp.types.vector(1, wp.float64), 2: wp.vec2d, 3: wp.vec3d}[d]
    capacity = plan.owned_count + plan.ghost_count
    arrays = {}
    for name, values in moved.items():
        full = np.zeros((capacity,) + values.shape[1:], dtype=values.dtype)
        full[: plan.owned_count] = values
        scalars = {np.dtype(np.float64): wp.float64, np.dtype(np.int32): wp.int32}
        dtype = vec if values.ndim == 2 else scalars[values.dtype]
        arrays[name] = wp.array(full, dtype=dtype, device="cpu")
    exchanger = HaloExchanger(comm, arrays, first, "cpu")
    exchanger.exchange(plan, arrays)  # compiles the gather kernels
    t, _ = timed(comm, args.repeat, lambda: exchanger.exchange(plan, arrays))
    rows.append(("exchange 1, Warp device records (CPU device)", t))

    ghosts = np.array(comm.allgather(plan.ghost_count))
    owned_counts = np.array(comm.allgather(plan.owned_count))
    morton = build_decomposition(comm, moved["position"], domain, radius, curve="morton")
    morton_owned = migrate(comm, morton, moved)
    morton_plan = build_halo_plan(comm, morton, morton_owned["position"], radius)
    morton_ghosts = np.array(comm.allgather(morton_plan.ghost_count))
    peers = np.array(comm.allgather(len(plan.peers)))
    if comm.rank == 0:
        print(f"{comm.size} ranks, {d}D, N = {n} ({n // comm.size} per rank), radius {radius:.4g} "
              f"(~{(4 / 3 * np.pi if d == 3 else np.pi if d == 2 else 2) * (radius / spacing) ** d:.0f} neighbours), "
              f"median of {args.repeat}, slowest rank")
        for label, seconds in rows:
            print(f"| {label} | {seconds * 1e3:.2f} ms |")
        print(f"ghosts per owned particle: Hilbert {ghosts.sum() / owned_counts.sum():.3f} "
              f"(per rank {ghosts.tolist()}, peers {peers.tolist()}), "
              f"Morton {morton_ghosts.sum() / owned_counts.sum():.3f}")


if __name__ == "__main__":
    main()
