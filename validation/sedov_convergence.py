"""Sedov-Taylor convergence with resolution: the front, L1 and where the energy sits.

    python validation/sedov_convergence.py --dimension 3 --resolutions 32,48,64,96,128 --device cuda:0
    python validation/sedov_convergence.py --dimension 3 --resolutions 16,24 --times 0.02,0.05 \
        --set smoothing.h_mode=uniform          # the set-up before adaptive h (uniform h)

Runs configs/sedov_<d>d.toml at each resolution (one run per resolution, measured at each of
--times, default the config's t_end) and prints one row per (resolution, time): the shock radius
three ways against the exact R (the binned density's peak, its outer half-maximum "front", and the
shocked-mass radius; warp_sph.validation.problems.sedov.sedov_measurements), L1(rho, r < 1.2 R) and
the orders of L1 and of |front error| between consecutive resolutions (at the last time), the peak
over the compression, the kinetic fraction of the energy against the similarity solution's, the
thermal energy left in the injected ("hot") particles, the energy within R/2 against the exact
share, the central particles' density and h, the solver's h-cap hits, steps and wall time.
--json writes all of it. Extra --set KEY=VALUE overrides go to every run (e.g. time.cfl=0.1).
"""

import argparse
import json
import math
import sys
import time
from pathlib import Path

import warp as wp

from warp_sph.config import load_config
from warp_sph.simulation import Simulation
from warp_sph.validation.metrics import convergence_orders
from warp_sph.validation.problems.sedov import sedov_measurements

ROOT = Path(__file__).resolve().parent.parent

COLUMNS = [("resolution", "N", "d"), ("time", "t", ".3f"), ("shock_radius_exact", "R exact", ".4f"),
           ("front_radius_rel_error", "front", "+.3f"), ("shock_radius_rel_error", "peak", "+.3f"),
           ("mass_radius_rel_error", "R(mass)", "+.3f"), ("l1_density", "L1 rho", ".3f"),
           ("order_l1_density", "order L1", ".2f"), ("order_front_error", "order front", ".2f"),
           ("peak_ratio", "peak/compr", ".3f"), ("kinetic_fraction", "E_kin/E", ".3f"),
           ("kinetic_fraction_exact", "exact", ".3f"), ("hot_energy_fraction", "E(hot)/E", ".3f"),
           ("hot_energy_fraction_exact", "exact", ".3f"),
           ("inner_energy_fraction", "E(r<R/2)/E", ".3f"), ("inner_energy_fraction_exact", "exact", ".3f"),
           ("central_density", "rho centre", ".2e"), ("central_h", "h centre", ".4f"), ("h_cap_hits", "cap hits", "d"),
           ("total_energy", "E total", ".5f"), ("steps", "steps", "d"), ("wall_s", "wall s", ".1f")]


def fmt(value, spec):
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return format(value, spec)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dimension", type=int, choices=(2, 3), default=3)
    parser.add_argument("--resolutions", default="16,24,32", help="comma-separated particles per unit length")
    parser.add_argument("--times", default=None, help="comma-separated times to measure (default: the config's t_end)")
    parser.add_argument("--config", default=None, help="default configs/sedov_<d>d.toml")
    parser.add_argument("--device", default=None, help="cpu, cuda:0 (default: cuda:0 if present, else cpu)")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--json", default=None, help="write the rows to this file")
    args = parser.parse_args(argv)

    wp.config.quiet = True
    wp.init()
    device = args.device or ("cuda:0" if wp.is_cuda_available() else "cpu")
    config = Path(args.config) if args.config else ROOT / "configs" / f"sedov_{args.dimension}d.toml"
    resolutions = [int(n) for n in args.resolutions.split(",")]
    print(f"sedov_convergence: {config.name}, device {wp.get_device(device)}, overrides {args.overrides}", flush=True)
    rows = []
    for n in resolutions:
        overrides = [f"scene.resolution={n}", *args.overrides]
        times = ([float(t) for t in args.times.split(",")] if args.times
                 else [float(load_config(config, overrides=overrides).time.t_end)])
        sim = Simulation.from_config(config, overrides=overrides, device=device)
        wall = 0.0
        for t in times:
            t0 = time.perf_counter()
            sim.advance_to(t)
            wp.synchronize_device(sim.device)
            wall += time.perf_counter() - t0
            metrics, _ = sedov_measurements(sim, t)
            row = {"resolution": n, "time": t, "steps": int(sim.step_count), "wall_s": wall, **metrics}
            rows.append(row)
            print("  " + "  ".join(f"{h}={fmt(row.get(k), f)}" for k, h, f in COLUMNS), flush=True)
    # orders between consecutive resolutions at each time
    for t in sorted({r["time"] for r in rows}):
        at = [r for r in rows if r["time"] == t]
        for key, out in (("l1_density", "order_l1_density"), ("front_radius_rel_error", "order_front_error")):
            orders = convergence_orders([r["resolution"] for r in at], [abs(r[key]) for r in at])
            at[0][out] = None
            for r, o in zip(at[1:], orders):
                r[out] = o
    header = "| " + " | ".join(h for _, h, _ in COLUMNS) + " |"
    print("\n" + header + "\n|" + "---|" * len(COLUMNS))
    for row in rows:
        print("| " + " | ".join(fmt(row.get(k), f) for k, _, f in COLUMNS) + " |")
    if args.json:
        Path(args.json).write_text(json.dumps({"config": str(config), "overrides": args.overrides,
                                               "device": str(wp.get_device(device)), "rows": rows}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
