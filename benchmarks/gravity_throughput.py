"""Self-gravity cost and accuracy: direct summation against the Barnes-Hut tree, at the same N.

    python benchmarks/gravity_throughput.py [--device cpu|cuda:0] [--sizes 1e4,1e5,1e6]
        [--direct-max 2e5] [--theta 0.3,0.5,0.7] [--precision float32] [--samples 2000] [--out FILE]

Problem: a Plummer sphere (scale radius b = 1, total mass 1, G = 1, equal masses, positions drawn
from the exact distribution with a fixed seed), Plummer softening eps = 0.01 b. One gravity
evaluation is timed (`GravitySolver.apply`: for the tree the device rebuild of the tree and its
traversal), warm (after one untimed call that compiles), with wp.synchronize() around each call,
as the median of the repeats. The tree's build alone is timed too.

Force error: |a_tree - a_direct| / |a_direct| on a fixed random subset of `--samples` particles,
whose exact accelerations come from a direct sum evaluated only at those particles
(`sampled_direct_kernel`), so the error is measured at every N; RMS and 99th percentile. Direct
timings beyond --direct-max are not measured: the speed ratio there uses the direct time
extrapolated as N^2 from the largest measured N (marked "~").

Prints the device, the Warp version and a markdown table last; rows also go to --out as JSON lines.
Runs without pyvista.
"""

import argparse
import json
import statistics
import time
from types import SimpleNamespace

import numpy as np
import warp as wp


from warp_sph.physics.gravity import GravityConfig, GravitySolver  # noqa: E402
from warp_sph.physics.gravity.direct import sampled_direct_kernel  # noqa: E402
from warp_sph.precision import numpy_dtype, scalar_type, vector_type  # noqa: E402

SOFTENING = 0.01


def plummer_sphere(count: int, seed: int = 1) -> np.ndarray:
    """Positions of a Plummer sphere (b = 1): r = (u^(-2/3) - 1)^(-1/2), isotropic directions."""
    rng = np.random.default_rng(seed)
    u = rng.uniform(0.0, 1.0, count)
    r = 1.0 / np.sqrt(u ** (-2.0 / 3.0) - 1.0)
    direction = rng.normal(size=(count, 3))
    return direction / np.linalg.norm(direction, axis=1)[:, None] * r[:, None]


def make_state(positions, masses, precision, device):
    n, d = positions.shape
    vec, scalar = vector_type(d, precision), scalar_type(precision)
    dtype = numpy_dtype(precision)
    return SimpleNamespace(
        particle_count=n,
        position=wp.array(positions.astype(dtype), dtype=vec, device=device),
        mass=wp.array(masses.astype(dtype), dtype=scalar, device=device),
        acceleration=wp.zeros(n, dtype=vec, device=device),
        gravity_potential=wp.zeros(n, dtype=scalar, device=device),
        gravity_energy=wp.zeros(n, dtype=scalar, device=device),
    )


def timed(fn, repeats):
    fn()  # warm: compile, first allocations of the sort's scratch
    wp.synchronize()
    samples = []
    for _ in range(repeats):
        wp.synchronize()
        start = time.perf_counter()
        fn()
        wp.synchronize()
        samples.append(time.perf_counter() - start)
    return statistics.median(samples)


def solver(method, theta, precision, count, device, d=3):
    table = GravityConfig(self_gravity=True, method=method, opening_angle=theta, softening=SOFTENING)
    return GravitySolver.from_table(table, d, precision, device, count)


def reference_at(samples, state, precision, device):
    """Exact self-gravity accelerations at the sample indices (direct sum over all particles)."""
    d = 3
    kernel = sampled_direct_kernel(d, precision, "plummer")
    gravity = solver("direct", 0.5, precision, state.particle_count, device)
    indices = wp.array(samples.astype(np.int32), dtype=wp.int32, device=device)
    acc = wp.zeros(len(samples), dtype=vector_type(d, precision), device=device)
    phi = wp.zeros(len(samples), dtype=scalar_type(precision), device=device)
    wp.launch(kernel, dim=len(samples), inputs=[gravity.params, state.particle_count, indices, state.position,
                                                state.mass], outputs=[acc, phi], device=device)
    return acc.numpy().astype(np.float64), phi.numpy().astype(np.float64)


def measure(count, thetas, precision, device, direct_max, sample_count, repeats):
    positions = plummer_sphere(count)
    masses = np.full(count, 1.0 / count)
    state = make_state(positions, masses, precision, device)
    rng = np.random.default_rng(count)  # the same sample at every precision and theta
    samples = np.sort(rng.choice(count, size=min(sample_count, count), replace=False))
    a_ref, phi_ref = reference_at(samples, state, precision, device)
    rows = []
    direct_s = None
    if count <= direct_max:
        direct = solver("direct", 0.5, precision, count, device)
        direct_s = timed(lambda: direct.apply(state), max(1, repeats // 2))
    for theta in thetas:
        tree = solver("tree", theta, precision, count, device)
        tree_s = timed(lambda: tree.apply(state), repeats)
        build_s = timed(lambda: tree.tree.build(state.position, state.mass), repeats)
        state.acceleration.zero_()
        tree.apply(state)
        a = state.acceleration.numpy().astype(np.float64)[samples]
        phi = state.gravity_potential.numpy().astype(np.float64)[samples]
        error = np.linalg.norm(a - a_ref, axis=1) / np.linalg.norm(a_ref, axis=1)
        rows.append({
            "N": count, "precision": precision, "theta": theta,
            "direct_ms": None if direct_s is None else 1e3 * direct_s,
            "tree_ms": 1e3 * tree_s, "build_ms": 1e3 * build_s, "rms_error": float(np.sqrt(np.mean(error**2))),
            "p99_error": float(np.percentile(error, 99)), "max_phi_error": float(np.max(np.abs(phi / phi_ref - 1.0))),
            "tree_bytes_per_particle": tree.tree.memory_bytes() / count, "samples": len(samples),
        })
        del tree
    return rows


def fill_ratios(rows):
    measured = [r for r in rows if r["direct_ms"] is not None]
    largest = {}
    for r in measured:
        key = r["precision"]
        if key not in largest or r["N"] > largest[key]["N"]:
            largest[key] = r
    for r in rows:
        if r["direct_ms"] is not None:
            r["speedup"], r["extrapolated"] = r["direct_ms"] / r["tree_ms"], False
        elif r["precision"] in largest:
            ref = largest[r["precision"]]
            r["direct_ms_extrapolated"] = ref["direct_ms"] * (r["N"] / ref["N"]) ** 2
            r["speedup"], r["extrapolated"] = r["direct_ms_extrapolated"] / r["tree_ms"], True
        else:
            r["speedup"], r["extrapolated"] = None, False


def table(rows) -> str:
    lines = ["| N | precision | theta | direct ms | tree ms (build) | direct / tree | RMS rel. error | 99th pct | "
             "max phi error | tree B/particle |",
             "| ---: | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for r in rows:
        if r["direct_ms"] is not None:
            direct = f"{r['direct_ms']:.4g}"
        elif "direct_ms_extrapolated" in r:
            direct = f"~{r['direct_ms_extrapolated']:.4g}"
        else:
            direct = "-"
        ratio = "-" if r["speedup"] is None else ("~" if r["extrapolated"] else "") + f"{r['speedup']:.3g}"
        lines.append(f"| {r['N']} | {r['precision']} | {r['theta']} | {direct} | {r['tree_ms']:.4g} "
                     f"({r['build_ms']:.3g}) | {ratio} | {r['rms_error']:.2e} | {r['p99_error']:.2e} | "
                     f"{r['max_phi_error']:.1e} | {r['tree_bytes_per_particle']:.0f} |")
    return "\n".join(lines)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", default=None, help="cpu or cuda:N (default: CUDA if present)")
    parser.add_argument("--sizes", default=None, help="comma list (default: 2e3,8e3 on CPU; 1e4,1e5,1e6 on CUDA)")
    parser.add_argument("--direct-max", type=float, default=None,
                        help="largest N timed by direct summation (default: 8e3 CPU, 2e5 CUDA)")
    parser.add_argument("--theta", default="0.3,0.5,0.7", help="opening angles (comma list)")
    parser.add_argument("--precision", default="float32", help="float32, float64 or both (comma list)")
    parser.add_argument("--samples", type=int, default=2000, help="particles whose force error is measured")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--out", default=None, help="JSON lines file for the rows")
    args = parser.parse_args(argv)

    wp.config.quiet = True
    wp.init()
    device = wp.get_device(args.device or ("cuda:0" if wp.is_cuda_available() else "cpu"))
    cuda = device.is_cuda
    sizes = [int(float(s)) for s in (args.sizes or ("1e4,1e5,1e6" if cuda else "2e3,8e3")).split(",")]
    direct_max = args.direct_max if args.direct_max is not None else (2e5 if cuda else 8e3)
    thetas = [float(t) for t in args.theta.split(",")]
    precisions = args.precision.split(",")
    rows = []
    out = open(args.out, "a") if args.out else None
    with wp.ScopedDevice(device):
        for precision in precisions:
            for count in sizes:
                for row in measure(count, thetas, precision, device, direct_max, args.samples, args.repeats):
                    row["device"] = device.name if not cuda else f"{device.alias} ({device.name})"
                    rows.append(row)
                    print(json.dumps(row), flush=True)
                    if out:
                        out.write(json.dumps(row) + "\n")
    fill_ratios(rows)
    print(f"\ndevice: {device.alias} ({device.name}), warp {wp.__version__}, Plummer sphere, eps = {SOFTENING}, "
          f"error on {args.samples} sampled particles\n")
    print(table(rows))
    if out:
        out.close()
    return rows


if __name__ == "__main__":
    main()
