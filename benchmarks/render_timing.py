"""Time the SPH rendering of `warp-sph plot` (warp_sph.analysis.render) on a million particles.

    python benchmarks/render_timing.py [--device cpu] [--particles 1000000] [--pixels 1024]

Cases: a 2D map of a jittered lattice in a periodic unit square (h = 1.2 spacing), and a 3D box of
the same count as a cross section and as a column integral. Prints the wall time of each render
(Warp kernel compile excluded: one warm-up render first) and the particle-pixel visits per second.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import warp as wp


def lattice(count: int, dimension: int, rng) -> tuple[np.ndarray, float]:
    side = int(round(count ** (1.0 / dimension)))
    spacing = 1.0 / side
    axis = (np.arange(side) + 0.5) * spacing
    points = np.stack(np.meshgrid(*([axis] * dimension), indexing="ij"), axis=-1).reshape(-1, dimension)
    points += rng.uniform(-0.2, 0.2, points.shape) * spacing
    return points % 1.0, spacing


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", default=None)
    parser.add_argument("--particles", type=int, default=1_000_000)
    parser.add_argument("--pixels", type=int, default=1024)
    args = parser.parse_args()
    wp.config.quiet = True
    wp.init()
    from warp_sph.analysis.render import render

    rng = np.random.default_rng(0)
    device = wp.get_device(args.device)
    print(f"device {device}, Warp {wp.__version__}, {args.particles} particles, {args.pixels} pixels a side")
    for d, modes in ((2, ("map",)), (3, ("slice", "column"))):
        pos, spacing = lattice(args.particles, d, rng)
        n = len(pos)
        h = np.full(n, 1.2 * spacing)
        values = rng.random(n)
        common = dict(extent=(0.0, 1.0, 0.0, 1.0), pixels=args.pixels, periodic=(True, True), device=device)
        for mode in modes:
            extra = {"slice_position": 0.5, "depth_period": 1.0} if mode == "slice" else {}
            render(pos[:1000], values[:1000], 1.0 / n, 1.0, h[:1000], mode=mode, **common, **extra)  # compile
            start = time.perf_counter()
            image = render(pos, values, 1.0 / n, 1.0, h, mode=mode, **common, **extra)
            wall = time.perf_counter() - start
            pixel = 1.0 / args.pixels
            radius = 2.0 * max(1.2 * spacing, pixel / 2.0) / pixel
            contributing = n if mode != "slice" else int(np.sum(np.abs(pos[:, 2] - 0.5) < 2.4 * spacing))
            visits = contributing * np.pi * radius**2
            print(f"{d}D {mode:6s}: {n} particles ({contributing} contributing) -> {image.values.shape[1]}x"
                  f"{image.values.shape[0]} pixels in {wall:.3f} s ({visits / wall:.3g} particle-pixel visits/s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
