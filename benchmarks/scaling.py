"""Strong and weak scaling of a run over MPI ranks: time per step, split into compute, halo exchange,
migration (with the rebuild checks and plans) and reductions (the time step, the grid cap).

    mpiexec -n 4 python benchmarks/scaling.py                  # CPU ranks: 1, 2, 4
    mpiexec -n 8 python benchmarks/scaling.py --device cuda    # one GPU per rank: 1, 2, 4, 8

One launch measures every rank count P in 1, 2, 4, ... up to the launch's size (and the size
itself): the world is split, the first P ranks run and the others wait (sleeping, so that
oversubscribed CPU ranks do not steal the runners' cores). P = 1 is the one-process engine (no
parallel layer); "1 (layer)" runs the parallel layer on one rank, to show what it costs by itself.
Strong scaling keeps the particle count; weak scaling keeps the particles per rank (the box grows
with the lattice, so the spacing and h stay, and with them the cost per particle).

The scene is the 3D Sedov blast (configs/sedov_3d.toml: periodic, constant h, RK2 with viscosity);
--config and --set choose another. Each measurement takes --warmup steps first (compiling kernels,
the first plans), then times --steps steps; a column is the slowest rank's time per step. Needs
mpi4py (pip install -e ".[mpi]"); works without pyvista (nothing is written).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]

DEFAULTS = {"cpu": (20, 16), "cuda": (100, 64)}
"""Lattice particles per axis of the strong-scaling run and of the weak-scaling run per rank, by
device kind: 8000 / 4096 per rank on CPUs, 1e6 / 262144 per rank on GPUs."""


def rank_counts(size: int) -> list[int]:
    counts = [1]
    while counts[-1] * 2 <= size:
        counts.append(counts[-1] * 2)
    if counts[-1] != size:
        counts.append(size)
    return counts


def measure(comm, args, resolution: int, box_size: float, distributed: bool | None) -> dict:
    """One run on `comm`: the slowest rank's seconds per step, by part."""
    import warp as wp

    from warp_sph import Simulation

    overrides = [f"scene.resolution={resolution}", f"scene.box_size={box_size}", *args.set]
    if args.precision:
        overrides.append(f"run.precision={args.precision}")
    sim = Simulation.from_config(args.config, overrides=overrides, device=args.device, comm=comm,
                                 distributed=distributed)
    sim.step(args.warmup)
    wp.synchronize_device(sim.device)
    before = dict(sim.parallel.timers) if sim.parallel is not None else {}
    rebuilds = sim.parallel.rebuilds if sim.parallel is not None else 0
    start = time.perf_counter()
    sim.step(args.steps)
    wp.synchronize_device(sim.device)
    wall = time.perf_counter() - start
    parts = {key: (sim.parallel.timers[key] - before.get(key, 0.0)) if sim.parallel else 0.0
             for key in ("exchange", "migration", "reduction")}
    ghosts = sim.state.ghost_count / max(sim.state.owned_count, 1)
    local = np.array([wall, *parts.values(), ghosts], dtype=np.float64)
    slowest = comm.allreduce(local, "max")
    rebuilds = sim.parallel.rebuilds - rebuilds if sim.parallel is not None else 0
    per_step = slowest / args.steps
    return {"particles": sim.particle_total, "step": per_step[0], "exchange": per_step[1],
            "migration": per_step[2], "reduction": per_step[3], "ghosts_per_owned": slowest[4],
            "rebuilds": rebuilds, "device": str(sim.device), "device_name": sim.device.name}


def wait_for(request):
    """Sleep until a nonblocking barrier completes (no busy polling on oversubscribed cores)."""
    while not request.Test():
        time.sleep(0.005)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", default="cpu", help="cpu or cuda (each rank takes cuda:<node-local rank>)")
    parser.add_argument("--config", default=str(REPO / "configs" / "sedov_3d.toml"))
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="config overrides")
    parser.add_argument("--precision", choices=("float32", "float64"))
    parser.add_argument("--strong", type=int, help="lattice particles per axis of the strong-scaling run")
    parser.add_argument("--weak", type=int, help="lattice particles per axis per rank of the weak-scaling run")
    parser.add_argument("--steps", type=int, default=20)
    parser.add_argument("--warmup", type=int, default=5)
    parser.add_argument("--json", help="also write the rows to this file (rank 0)")
    args = parser.parse_args(argv)
    kind = "cuda" if args.device.startswith("cuda") else "cpu"
    strong = args.strong or DEFAULTS[kind][0]
    weak = args.weak or DEFAULTS[kind][1]

    from mpi4py import MPI

    from warp_sph.parallel.comm import MPIComm, install_abort_on_exception

    world = MPI.COMM_WORLD
    install_abort_on_exception(MPIComm(world))  # an error on one rank must not leave the others waiting
    size, rank = world.Get_size(), world.Get_rank()
    if args.device == "cuda":
        import warp as wp

        if not wp.is_cuda_available():
            raise SystemExit("--device cuda: no CUDA device is visible")
        args.device = f"cuda:{MPIComm(world).local_rank % wp.get_cuda_device_count()}"
    rows = []
    plan = [("strong", 1, True)] + [(mode, p, None) for mode in ("strong", "weak") for p in rank_counts(size)]
    for mode, ranks, distributed in plan:
        color = 0 if rank < ranks else MPI.UNDEFINED
        sub = world.Split(color, rank)
        if sub != MPI.COMM_NULL:  # the first `ranks` ranks: world rank 0 is the sub-communicator's rank 0
            cells = strong if mode == "strong" else max(2, round(weak * ranks ** (1.0 / 3.0)))
            box = 1.0 if mode == "strong" else cells / weak
            row = measure(MPIComm(sub), args, cells, box, distributed)
            row.update(mode=mode, ranks=ranks, layer=distributed is True or ranks > 1)
            rows.append(row)
            sub.Free()
        wait_for(world.Ibarrier())
    if rank != 0:
        return 0
    print_table(rows, size)
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    return 0


def print_table(rows, size: int):
    device = rows[0]["device"]
    name = rows[0]["device_name"]
    print(f"# {Path(__file__).name}: {size} ranks launched, device {device} ({name}) per rank; "
          f"ms per step (slowest rank)")
    print("| scaling | ranks | particles | per rank | ms/step | compute | halo exchange | migration | reductions | "
          "ghosts/owned | rebuilds | efficiency |")
    print("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    base = {mode: next(r for r in rows if r["mode"] == mode and r["ranks"] == 1 and not r["layer"])
            for mode in ("strong", "weak")}
    for r in rows:
        compute = r["step"] - r["exchange"] - r["migration"] - r["reduction"]
        t1 = base[r["mode"]]["step"]
        # Strong: T1 / (P TP); weak: T1 N_P / (TP N_1 P): per-particle work at equal efficiency.
        if r["mode"] == "strong":
            efficiency = t1 / (r["ranks"] * r["step"])
        else:
            efficiency = t1 * r["particles"] / (r["step"] * base["weak"]["particles"] * r["ranks"])
        label = "1 (layer)" if r["ranks"] == 1 and r["layer"] else str(r["ranks"])
        print(f"| {r['mode']} | {label} | {r['particles']} | {r['particles'] // r['ranks']} | {1e3 * r['step']:.2f} | "
              f"{1e3 * compute:.2f} | {1e3 * r['exchange']:.2f} | {1e3 * r['migration']:.2f} | "
              f"{1e3 * r['reduction']:.2f} | {r['ghosts_per_owned']:.2f} | {r['rebuilds']} | {efficiency:.2f} |")
    sys.stdout.flush()


if __name__ == "__main__":
    raise SystemExit(main())
