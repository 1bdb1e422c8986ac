"""Wall time per step and particle-steps per second of the shipped scenes, on any device.

    python benchmarks/scene_timing.py [--device cuda:0] [--steps 50] [--quick]

For each scene and size: the cold start (construction + first step, compilation included), then
the median over repetitions of `steps` steps (warm, synchronised). Also the Sod L1 density error at
t = 0.2 against the exact solution, so cost sits next to accuracy. The baseline of the ratio column
is the first row of the same scene, measured in this run. Runs without pyvista (no output written).
"""

import argparse
import json
import statistics
import time
from pathlib import Path

import numpy as np
import warp as wp


from warp_sph import Simulation  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent / "configs"


def time_scene(config, overrides, device, steps, repeats=3):
    start = time.perf_counter()
    sim = Simulation.from_config(config, overrides=overrides, device=device)
    sim.step(1)
    wp.synchronize_device(sim.device)
    cold = time.perf_counter() - start
    samples = []
    for _ in range(repeats):
        wp.synchronize_device(sim.device)
        t0 = time.perf_counter()
        sim.step(steps)
        wp.synchronize_device(sim.device)
        samples.append((time.perf_counter() - t0) / steps)
    per_step = statistics.median(samples)
    n = sim.state.particle_count
    return sim, {"particles": n, "cold_s": cold, "ms_per_step": 1e3 * per_step, "particle_steps_per_s": n / per_step}


def sod_accuracy(device, resolution, precision):
    sim = Simulation.from_config(
        ROOT / "sod.toml", overrides=[f"scene.resolution={resolution}", f"run.precision={precision}"], device=device
    )
    t0 = time.perf_counter()
    sim.advance_to(0.2)
    wp.synchronize_device(sim.device)
    wall = time.perf_counter() - t0
    x = sim.get("position")[:, 0]
    rho_exact, _, _ = sim.scene.exact_solution.sample(x, 0.2)
    window = (x >= 0.1) & (x <= 0.9)
    l1 = float(np.mean(np.abs(sim.get("density")[window] - rho_exact[window])))
    return {"resolution": resolution, "precision": precision, "particles": sim.state.particle_count,
            "steps": sim.step_count, "wall_s": wall, "l1_density": l1}


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--device", default=None)
    parser.add_argument("--steps", type=int, default=50)
    parser.add_argument("--quick", action="store_true", help="small sizes only (CPU)")
    parser.add_argument("--core", action="store_true", help="Sod and Kelvin-Helmholtz only (the core issue's figures)")
    parser.add_argument("--json", help="write the rows to this file")
    args = parser.parse_args()
    device = args.device or ("cuda:0" if wp.is_cuda_available() else "cpu")
    if args.core:
        cases = [("sod", ["scene.resolution=400"]), ("sod", ["scene.resolution=100000"]),
                 ("kelvin_helmholtz", ["scene.resolution=128"]), ("kelvin_helmholtz", ["scene.resolution=256"])]
        accuracy = [(400, "float64"), (400, "float32")]
    elif args.quick:
        cases = [("sod", ["scene.resolution=400"]), ("sod", ["scene.resolution=3200"]),
                 ("kelvin_helmholtz", ["scene.resolution=64"])]
        accuracy = [(400, "float64")]
    else:
        cases = [
            ("sod", ["scene.resolution=400"]),
            ("sod", ["scene.resolution=400", "run.precision=float32"]),
            ("sod", ["scene.resolution=100000"]),
            ("kelvin_helmholtz", ["scene.resolution=128"]),
            ("kelvin_helmholtz", ["scene.resolution=256"]),
            ("kelvin_helmholtz", ["scene.resolution=512"]),
            ("kelvin_helmholtz", ["scene.resolution=256", "run.precision=float64"]),
            ("sedov_3d", ["scene.resolution=64"]),
            ("sedov_3d", ["scene.resolution=128"]),
        ]
        accuracy = [(400, "float64"), (400, "float32"), (1600, "float64"), (6400, "float64")]
    dev = wp.get_device(device)
    print(f"device: {dev} ({dev.name}), warp {wp.__version__}", flush=True)
    rows = []
    baseline = {}
    for name, overrides in cases:
        _, row = time_scene(ROOT / f"{name}.toml", overrides, device, args.steps)
        row.update(scene=name, overrides=" ".join(overrides))
        baseline.setdefault(name, row["particle_steps_per_s"])
        row["ratio_vs_first"] = row["particle_steps_per_s"] / baseline[name]
        rows.append(row)
        print(json.dumps(row), flush=True)
    acc_rows = [sod_accuracy(device, r, p) for r, p in accuracy]
    for row in acc_rows:
        print(json.dumps(row), flush=True)
    print(f"\n| scene | overrides | particles | cold start s | ms/step | particle-steps/s | ratio vs first row |")
    print("| --- | --- | ---: | ---: | ---: | ---: | ---: |")
    for r in rows:
        print(f"| {r['scene']} | {r['overrides']} | {r['particles']} | {r['cold_s']:.2f} | {r['ms_per_step']:.3f} | "
              f"{r['particle_steps_per_s']:.3g} | {r['ratio_vs_first']:.2f} |")
    print("\n| Sod resolution | precision | particles | steps to t=0.2 | wall s | L1 density (0.1<=x<=0.9) |")
    print("| ---: | --- | ---: | ---: | ---: | ---: |")
    for r in acc_rows:
        print(f"| {r['resolution']} | {r['precision']} | {r['particles']} | {r['steps']} | {r['wall_s']:.2f} | "
              f"{r['l1_density']:.5f} |")
    if args.json:
        Path(args.json).write_text(json.dumps({"device": str(dev), "name": dev.name, "timing": rows,
                                               "accuracy": acc_rows}, indent=2))


if __name__ == "__main__":
    main()
