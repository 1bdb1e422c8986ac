"""GPU throughput of the full warp_sph hydro step, against baselines measured in the same process.

    python benchmarks/throughput.py [--device cuda:0] [--sizes 1e4,1e5,1e6,4e6,1.6e7] [--out DIR]

Problem: a 3D periodic unit box of ideal gas (gamma = 5/3, rho = 1, P = 1) on a lattice perturbed by
10% of the spacing, with random velocities (0.1 of the sound speed), so viscosity and the entropy
equation are active. M4 cubic spline, eta = 1.2 (about 58 neighbours), signal-velocity viscosity,
leapfrog KDK (one force evaluation a step), CFL time step, cell reordering every 25 steps.

For every (N, precision, h mode): cold start (construction + first step, compilation included), the
median ms per warm step, particle-steps/s, neighbour-pair evaluations/s (both sweeps), the time of
each stage, the device memory per particle (from Warp's allocator), and ratios against
  - "no graph": the same run launching every kernel from Python (no graph replay; CUDA only);
  - "2 / 3 cells/radius": neighbour-grid cells half / a third of the interaction radius (CUDA only);
  - "naive": warp_sph with its optimisations off (particles in random memory order, never
    reordered, the host synchronising after every step);
  - Warp's bundled example_sph step (grid build, density, forces, bounds, kick, drift) at the same N,
    at the example's own spacing (= its query radius: a handful of neighbours) and at a spacing that
    gives it about as many neighbours as warp_sph (fair per-pair comparison).
Prints a markdown table last; rows are also written as JSON lines to --out as they are measured.
Runs without pyvista.
"""

import argparse
import json
import math
import statistics
import time
from pathlib import Path

import numpy as np
import warp as wp


from warp_sph import Simulation  # noqa: E402
from warp_sph.neighbours import grid_point_function  # noqa: E402
from warp_sph.precision import grid_vector_type, vector_type  # noqa: E402
from warp_sph.space import space_functions  # noqa: E402

GAMMA = 5.0 / 3.0


def initial_box(count: int, seed: int = 1, shuffle: bool = False):
    side = max(2, round(count ** (1.0 / 3.0)))
    spacing = 1.0 / side
    axis = (np.arange(side) + 0.5) * spacing
    x = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1).reshape(-1, 3)
    rng = np.random.default_rng(seed)
    x = (x + 0.1 * spacing * rng.standard_normal(x.shape)) % 1.0
    c = math.sqrt(GAMMA)
    v = 0.1 * c * rng.standard_normal(x.shape)
    if shuffle:
        order = rng.permutation(len(x))
        x, v = x[order], v[order]
    n = len(x)
    return x, v, np.full(n, 1.0 / n), np.full(n, 1.0), 1.2 * spacing


def memory_in_use(device) -> int | None:
    if not device.is_cuda:
        return None
    try:
        return int(wp.get_mempool_used_mem_current(device))
    except Exception:
        return int(device.total_memory - device.free_memory)


def build(count, precision, h_mode, device, naive=False, graph="auto", cells_per_radius=1):
    x, v, m, A, h = initial_box(count, shuffle=naive)
    return Simulation.from_arrays(
        x, v, m, A, h, box_lower=[0, 0, 0], box_upper=[1, 1, 1], periodic=[True] * 3, gamma=GAMMA,
        viscosity={"model": "signal_velocity", "alpha": 1.0, "beta": 3.0}, integrator="leapfrog", precision=precision,
        sort_interval=0 if naive else 25, check_interval=1 if naive else 16, adaptive_h=h_mode == "adaptive",
        graph="off" if naive else graph, grid_cells_per_radius=cells_per_radius, device=device,
    )


def timed(fn, repeats=3):
    samples = []
    for _ in range(repeats):
        wp.synchronize()
        t0 = time.perf_counter()
        fn()
        wp.synchronize()
        samples.append(time.perf_counter() - t0)
    return statistics.median(samples)


def count_pairs(sim) -> tuple[int, int]:
    """Ordered neighbour pairs (i != j, r < 2 max(h_i, h_j)) the force sweep evaluates, and the
    candidates the grid query hands out (every j visited, i included)."""
    spec = sim.spec
    vec = vector_type(3, spec.precision)
    grid_vec = grid_vector_type(spec.precision)
    grid_point = grid_point_function(3, spec.precision)
    displacement, _ = space_functions(3, spec.precision, spec.periodic)
    scalar = wp.float32 if spec.precision == "float32" else wp.float64
    params = sim.solver.params.core

    @wp.kernel(module="unique", enable_backward=False)
    def pairs(grid: wp.uint64, x: wp.array(dtype=vec), h: wp.array(dtype=scalar), box: vec, radius: scalar,
              lower: grid_vec, scale: grid_vec, total: wp.array(dtype=wp.int64)):
        i = wp.tid()
        q = wp.hash_grid_query(grid, grid_point(x[i], lower, scale), radius)
        c = wp.int64(0)
        visited = wp.int64(0)
        for j in q:
            visited += wp.int64(1)
            if j != i:
                r = wp.length(displacement(x[i], x[j], box))
                if r < scalar(2.0) * wp.max(h[i], h[j]):
                    c += wp.int64(1)
        wp.atomic_add(total, 0, c)
        wp.atomic_add(total, 1, visited)

    total = wp.zeros(2, dtype=wp.int64, device=sim.device)
    sim.solver.update_neighbours(sim.state)
    wp.launch(pairs, dim=sim.state.particle_count,
              inputs=[sim.solver.grid.id, sim.state.position, sim.state.smoothing_length, params.box_length,
                      params.query_radius, params.grid_lower, params.grid_scale], outputs=[total], device=sim.device)
    counts = total.numpy()
    return int(counts[0]), int(counts[1])


# Operation counts for the floor (estimates from the generated kernels, 3D, M4, float32; a sqrt or
# division counted as one): a candidate's distance test (minimum image, r^2, compare) and the work of
# an accepted pair in the density sweep (kernel value, sums) and the force sweep (kernel gradient,
# pressure and viscosity terms, entropy rate, signal velocity).
FLOPS_PER_CANDIDATE = 15
FLOPS_PER_DENSITY_PAIR = 20
FLOPS_PER_FORCE_PAIR = 60
# Fewest bytes a step must move per particle (float32): each sweep and update reads its inputs once
# and writes its outputs once (density 36, forces 64, kick-drift 72, kick 48, dt 8, grid build ~40).
BYTES_PER_PARTICLE_STEP = 268


def measure_ceilings(device) -> dict:
    """Device-to-device copy bandwidth and float32 FMA rate, measured here (for the floor)."""
    if not device.is_cuda:
        return {}
    n = 1 << 28  # 1 GiB of float32 per array
    a = wp.ones(n, dtype=wp.float32, device=device)
    b = wp.empty(n, dtype=wp.float32, device=device)
    wp.copy(b, a)
    copy_s = timed(lambda: wp.copy(b, a), 5)
    del a, b

    @wp.kernel(module="unique", enable_backward=False)
    def fma_loop(out: wp.array(dtype=wp.float32), iterations: int):
        i = wp.tid()
        x0 = wp.float32(i) * 1.0e-9
        x1 = x0 + 1.0
        x2 = x0 + 2.0
        x3 = x0 + 3.0
        for _ in range(iterations):
            x0 = x0 * 0.999 + 0.5
            x1 = x1 * 0.999 + 0.5
            x2 = x2 * 0.999 + 0.5
            x3 = x3 * 0.999 + 0.5
        out[i] = x0 + x1 + x2 + x3

    threads, iterations = 1 << 22, 4096
    out = wp.empty(threads, dtype=wp.float32, device=device)
    wp.launch(fma_loop, dim=threads, inputs=[out, iterations], device=device)
    fma_s = timed(lambda: wp.launch(fma_loop, dim=threads, inputs=[out, iterations], device=device), 5)
    return {"copy_bytes_per_s": 2 * 4 * n / copy_s, "fp32_flops_per_s": 8 * threads * iterations / fma_s}


def floor_per_particle_step(row: dict, ceilings: dict) -> dict:
    """Seconds per particle-step that arithmetic and memory traffic need at the measured ceilings."""
    pairs, candidates = row["neighbours_per_particle"], row["candidates_per_particle"]
    flops = 2 * candidates * FLOPS_PER_CANDIDATE + pairs * (FLOPS_PER_DENSITY_PAIR + FLOPS_PER_FORCE_PAIR)
    compute = flops / ceilings["fp32_flops_per_s"]
    memory = BYTES_PER_PARTICLE_STEP / ceilings["copy_bytes_per_s"]
    return {"flops_per_particle_step": flops, "compute_floor_s": compute, "memory_floor_s": memory,
            "floor_particle_steps_per_s": 1.0 / max(compute, memory)}


def stage_times(sim, repeats=5):
    s, solver, integ = sim.state, sim.solver, sim.integrator
    out = {
        "grid_build": timed(lambda: solver.update_neighbours(s), repeats),
        "density": timed(lambda: solver.compute_density(s), repeats),
        "forces": timed(lambda: solver.compute_forces(s), repeats),
        "time_step": timed(integ._choose_time_step, repeats),
        "sort_per_call": timed(lambda: solver.sort_particles(s, integ._sort_scratch), repeats),
    }
    return {k: 1e3 * v for k, v in out.items()}


def measure_warp_sph(count, precision, h_mode, device, steps, graph="auto", cells_per_radius=1):
    mem_before = memory_in_use(device)
    t0 = time.perf_counter()
    sim = build(count, precision, h_mode, device, graph=graph, cells_per_radius=cells_per_radius)
    sim.step(1)
    wp.synchronize()
    cold = time.perf_counter() - t0
    mem = memory_in_use(device)
    per_step = timed(lambda: sim.step(steps)) / steps
    n = sim.state.particle_count
    pairs, candidates = count_pairs(sim)
    stages = stage_times(sim)
    row = {
        "code": ("warp_sph" if sim.integrator.use_graph else "warp_sph (no graph)")
        + ("" if cells_per_radius == 1 else f" ({cells_per_radius} cells/radius)"), "precision": precision, "h_mode": h_mode, "particles": n, "cold_start_s": cold,
        "ms_per_step": 1e3 * per_step, "particle_steps_per_s": n / per_step,
        "neighbours_per_particle": pairs / n, "candidates_per_particle": candidates / n,
        "pair_evaluations_per_s": 2 * pairs / per_step,
        "bytes_per_particle": None if mem is None or mem_before is None else (mem - mem_before) / n,
        "stages_ms": stages,
    }
    del sim
    return row


def measure_naive(count, precision, device, steps):
    sim = build(count, precision, "uniform", device, naive=True)
    sim.step(1)
    per_step = timed(lambda: [sim.step(1) for _ in range(steps)]) / steps
    return {"code": "warp_sph naive", "precision": precision, "particles": sim.state.particle_count,
            "ms_per_step": 1e3 * per_step, "particle_steps_per_s": sim.state.particle_count / per_step}


def measure_example_sph(count, device, steps, neighbours_like_warp_sph):
    """Warp's example_sph kernels, one step as in Example.step, on `count` particles in a box."""
    from warp.examples.core import example_sph as ex

    h = 0.1  # the example's smoothing_length is its query radius
    spacing = h / 2.4 if neighbours_like_warp_sph else h
    side = max(2, round(count ** (1.0 / 3.0)))
    width = side * spacing
    rng = np.random.default_rng(2)
    axis = (np.arange(side) + 0.5) * spacing
    x = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1).reshape(-1, 3)
    x += 0.001 * spacing * rng.standard_normal(x.shape)
    n = len(x)
    with wp.ScopedDevice(device):
        px = wp.array(x, dtype=wp.vec3)
        pv = wp.zeros(n, dtype=wp.vec3)
        rho = wp.zeros(n, dtype=float)
        acc = wp.zeros(n, dtype=wp.vec3)
        cells = max(1, int(width / h))
        grid = wp.HashGrid(cells, cells, cells)
        mass = 0.01 * h**3
        dens_norm = (315.0 * mass) / (64.0 * np.pi * h**9)
        pres_norm = -(45.0 * mass) / (np.pi * h**6)
        visc_norm = (45.0 * 0.1 * mass) / (np.pi * h**6)
        dt = 0.01 * h

        def step():
            grid.build(px, h)
            wp.launch(ex.compute_density, dim=n, inputs=[grid.id, px, rho, dens_norm, h])
            wp.launch(ex.get_acceleration, dim=n,
                      inputs=[grid.id, px, pv, rho, acc, 10.0, 1.0, 0.0, pres_norm, visc_norm, h])
            wp.launch(ex.apply_bounds, dim=n, inputs=[px, pv, -0.95, width, width, width])
            wp.launch(ex.kick, dim=n, inputs=[pv, acc, dt])
            wp.launch(ex.drift, dim=n, inputs=[px, pv, dt])

        step()
        per_step = timed(lambda: [step() for _ in range(steps)]) / steps

        @wp.kernel
        def count_within(grid: wp.uint64, x: wp.array(dtype=wp.vec3), r: float, total: wp.array(dtype=wp.int64)):
            i = wp.tid()
            c = wp.int64(0)
            for j in wp.hash_grid_query(grid, x[i], r):
                if j != i and wp.length(x[i] - x[j]) < r:
                    c += wp.int64(1)
            wp.atomic_add(total, 0, c)

        total = wp.zeros(1, dtype=wp.int64)
        grid.build(px, h)
        wp.launch(count_within, dim=n, inputs=[grid.id, px, h, total])
        pairs = int(total.numpy()[0])
    label = "example_sph (~58 neighbours)" if neighbours_like_warp_sph else "example_sph (own spacing)"
    return {"code": label, "precision": "float32", "particles": n, "ms_per_step": 1e3 * per_step,
            "particle_steps_per_s": n / per_step, "neighbours_per_particle": pairs / n,
            "pair_evaluations_per_s": 2 * pairs / per_step}


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--device", default=None)
    parser.add_argument("--sizes", default=None, help="comma-separated particle counts")
    parser.add_argument("--float64-max", type=float, default=1.6e7)
    parser.add_argument("--adaptive-max", type=float, default=4e6)
    parser.add_argument("--baseline-max", type=float, default=1.6e7,
                        help="largest N for the baseline and variant rows (no graph, cells/radius, naive, example_sph)")
    parser.add_argument("--steps", type=int, default=20)
    parser.add_argument("--out", default=None, help="directory for results.jsonl")
    args = parser.parse_args()
    device = wp.get_device(args.device or ("cuda:0" if wp.is_cuda_available() else "cpu"))
    default_sizes = "1e4,1e5,1e6,4e6,1.6e7" if device.is_cuda else "1e3,1e4"
    sizes = [int(float(s)) for s in (args.sizes or default_sizes).split(",")]
    out = Path(args.out) / "results.jsonl" if args.out else None
    print(f"device: {device} ({device.name}), warp {wp.__version__}", flush=True)
    rows = []

    def record(row):
        rows.append(row)
        print(json.dumps(row), flush=True)
        if out is not None:
            with out.open("a") as f:
                f.write(json.dumps(row) + "\n")

    with wp.ScopedDevice(device):
        ceilings = measure_ceilings(device)
        if ceilings:
            record({"code": "ceilings", **ceilings})
        for count in sizes:
            try:
                best = measure_warp_sph(count, "float32", "uniform", device, args.steps)
                record(best)
                if count <= args.float64_max:
                    record(measure_warp_sph(count, "float64", "uniform", device, args.steps))
                if count > args.baseline_max:
                    continue
                if device.is_cuda:
                    eager = measure_warp_sph(count, "float32", "uniform", device, args.steps, graph="off")
                    eager.pop("stages_ms")
                    eager["speedup_of_warp_sph"] = best["particle_steps_per_s"] / eager["particle_steps_per_s"]
                    record(eager)
                    for k in (2, 3):
                        fine = measure_warp_sph(count, "float32", "uniform", device, args.steps, cells_per_radius=k)
                        fine.pop("stages_ms")
                        fine["speedup_of_warp_sph"] = best["particle_steps_per_s"] / fine["particle_steps_per_s"]
                        record(fine)
                naive = measure_naive(count, "float32", device, max(3, args.steps // 4))
                naive["speedup_of_warp_sph"] = best["particle_steps_per_s"] / naive["particle_steps_per_s"]
                record(naive)
                for like in (False, True):
                    base = measure_example_sph(count, device, args.steps, like)
                    base["warp_sph_ratio_particle_steps"] = best["particle_steps_per_s"] / base["particle_steps_per_s"]
                    base["warp_sph_ratio_pair_evaluations"] = best["pair_evaluations_per_s"] / base["pair_evaluations_per_s"]
                    record(base)
                if count <= args.adaptive_max:
                    record(measure_warp_sph(count, "float32", "adaptive", device, args.steps))
            except Exception as exc:  # e.g. out of memory at the largest size: keep what was measured
                record({"particles": count, "error": f"{type(exc).__name__}: {exc}"})
                break

    print(f"\n## throughput on {device.name} ({device}), warp {wp.__version__}\n")
    print("| code | precision | h | N | ms/step | particle-steps/s | neighbours | pair-evals/s | B/particle | cold s | ratio |")
    print("| --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    for r in rows:
        if r.get("code") == "ceilings":
            continue
        if "error" in r:
            print(f"| error at N={r['particles']}: {r['error']} |")
            continue
        ratio = r.get("speedup_of_warp_sph") or r.get("warp_sph_ratio_particle_steps") or ""
        bpp = r.get("bytes_per_particle")
        print(f"| {r['code']} | {r['precision']} | {r.get('h_mode', '')} | {r['particles']} | {r['ms_per_step']:.3f} | "
              f"{r['particle_steps_per_s']:.3g} | {r.get('neighbours_per_particle', float('nan')):.1f} | "
              f"{r.get('pair_evaluations_per_s', float('nan')):.3g} | {'' if bpp is None else f'{bpp:.0f}'} | "
              f"{r.get('cold_start_s', float('nan')):.2f} | {ratio if ratio == '' else f'{ratio:.2f}'} |")
    print("\nratio: warp_sph float32 over the row's code, in particle-steps/s (same N, same process).")
    stage_rows = [r for r in rows if r.get("stages_ms")]
    if stage_rows:
        print("\n| precision | h | N | grid build ms | density ms | forces ms | dt ms | sort ms (every 25 steps) |")
        print("| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: |")
        for r in stage_rows:
            s = r["stages_ms"]
            print(f"| {r['precision']} | {r['h_mode']} | {r['particles']} | {s['grid_build']:.3f} | {s['density']:.3f} | "
                  f"{s['forces']:.3f} | {s['time_step']:.3f} | {s['sort_per_call']:.3f} |")
    if ceilings:
        print(f"\nceilings measured here: copy {ceilings['copy_bytes_per_s'] / 1e12:.2f} TB/s (read + write), "
              f"float32 FMA {ceilings['fp32_flops_per_s'] / 1e12:.1f} TFLOP/s")
        print("\n| N | neighbours | candidates | FLOP/particle-step | compute floor /s | memory floor /s | "
              "measured /s | measured / floor |")
        print("| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
        for r in rows:
            if r.get("code") != "warp_sph" or r.get("precision") != "float32" or r.get("h_mode") != "uniform":
                continue
            f = floor_per_particle_step(r, ceilings)
            print(f"| {r['particles']} | {r['neighbours_per_particle']:.1f} | {r['candidates_per_particle']:.0f} | "
                  f"{f['flops_per_particle_step']:.0f} | {1 / f['compute_floor_s']:.3g} | {1 / f['memory_floor_s']:.3g} | "
                  f"{r['particle_steps_per_s']:.3g} | {r['particle_steps_per_s'] / f['floor_particle_steps_per_s']:.3f} |")


if __name__ == "__main__":
    main()
