"""The largest stable Courant number of each time integrator, measured.

    python validation/cfl_limits.py [--device cpu] [--cfl 0.05,0.1,...] [--refine 6] [--json FILE]

Problems (each run from t = 0 at one CFL number C, dt = C min_i h_i / v_sig,i):

  leapfrog  1D periodic standing sound wave, inviscid: N = 64 equal-mass particles on [0, 1),
            rho = 1, P = 0.6, gamma = 5/3 (c = 1), v = delta sin(2 pi x) with delta = 0.01,
            h = 1.2 / N (uniform), float64, to t = 1 (one period: the exact linear state at t = 1 is
            the initial one). Stable: reaches t = 1 within MAX_STEPS steps with a finite state,
            |E - E0| / E_kin(0) < 1e-3 and mean |v - v0| / delta < 0.05 (measured at stable C:
            1.2e-2, the SPH dispersion error at this resolution, the same for every stable C).
  rk2       configs/sod.toml (Monaghan-Gingold viscosity, uniform h, float64) at scene.resolution =
            200, to t = 0.2. Stable: reaches t = 0.2 within MAX_STEPS steps with a finite state,
            positive pressure, L1 density over 0.1 <= x <= 0.9 below 0.035 (1.3 x the 0.0273 of small
            C) and max |v| below 1.2 x the exact maximum 0.9275 (overshoots grow first when C is too
            large: the L1 stays small because the sample is dominated by the plateaus).

"Did not reach t_end within MAX_STEPS" counts as unstable: an unstable RK2 run's velocities grow
to 1e16-1e60 while staying finite, and its CFL dt shrinks with them (to ~1e-16 and below), so it
would step for ever without the guard (see tests/test_stability.py).

The scan runs the listed C values; the largest stable C is then refined by bisection between the
largest C of the contiguous stable range and the next (unstable) C in the list.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np


from warp_sph.simulation import NonFiniteStateError, Simulation  # noqa: E402

CONFIGS = Path(__file__).resolve().parent.parent / "configs"
DEFAULT_CFLS = (0.05, 0.1, 0.2, 0.3, 0.5, 0.8, 1.2, 2.0, 3.0, 5.0, 8.0)
MAX_STEPS = 3000

WAVE_N, WAVE_DELTA, WAVE_T = 64, 0.01, 1.0
SOD_RESOLUTION, SOD_T = 200, 0.2
SOD_L1_MAX, SOD_VMAX = 0.035, 1.2 * 0.9275
WAVE_ENERGY_MAX, WAVE_L1_MAX = 1e-3, 0.05


def sound_wave(cfl: float, device="cpu", integrator="leapfrog", n: int = WAVE_N, **options) -> Simulation:
    x = (np.arange(n) + 0.5) / n
    v = WAVE_DELTA * np.sin(2.0 * np.pi * x)
    return Simulation.from_arrays(
        x.reshape(-1, 1), v.reshape(-1, 1), np.full(n, 1.0 / n), np.full(n, 0.6), 1.2 / n,
        box_lower=[0.0], box_upper=[1.0], periodic=[True], gamma=5.0 / 3.0, integrator=integrator, cfl=cfl,
        precision="float64", device=device, **options,
    )


def _advance(sim: Simulation, t_end: float) -> tuple[str, str]:
    """("ok" | "stalled" | "error", detail)."""
    try:
        finished = sim.advance_to(t_end, max_steps=MAX_STEPS)
    except (NonFiniteStateError, RuntimeError) as err:
        return "error", f"{type(err).__name__}: {err}"
    if not finished:
        return "stalled", f"t = {sim.time:.6g} after {sim.step_count} steps, dt = {sim.dt:.3g}"
    return "ok", ""


def run_leapfrog(cfl: float, device="cpu") -> dict:
    sim = sound_wave(cfl, device)
    v0 = sim.get("velocity")[:, 0].copy()
    e0 = sim.totals()
    start = time.perf_counter()
    outcome, detail = _advance(sim, WAVE_T)
    row = {"integrator": "leapfrog", "cfl": cfl, "outcome": outcome, "detail": detail, "steps": sim.step_count,
           "wall_s": time.perf_counter() - start}
    if outcome == "ok":
        v = sim.get("velocity")[:, 0]
        finite = bool(np.all(np.isfinite(v)) and np.all(np.isfinite(sim.get("density"))))
        energy = abs(sim.totals()["total_energy"] - e0["total_energy"]) / e0["kinetic_energy"]
        l1 = float(np.mean(np.abs(v - v0))) / WAVE_DELTA
        row.update(finite=finite, metric=f"dE/Ek0 {energy:.2e}, L1(v)/delta {l1:.3g}",
                   stable=finite and energy < WAVE_ENERGY_MAX and l1 < WAVE_L1_MAX)
    else:
        row.update(finite=None, metric=detail, stable=False)
    return row


def run_rk2(cfl: float, device="cpu") -> dict:
    sim = Simulation.from_config(CONFIGS / "sod.toml", overrides=[f"scene.resolution={SOD_RESOLUTION}",
                                                                   f"time.cfl={cfl}"], device=device)
    start = time.perf_counter()
    outcome, detail = _advance(sim, SOD_T)
    row = {"integrator": sim.integrator.scheme, "cfl": cfl, "outcome": outcome, "detail": detail,
           "steps": sim.step_count, "wall_s": time.perf_counter() - start}
    if outcome == "ok":
        x = sim.get("position")[:, 0]
        rho, p, v = sim.get("density"), sim.get("pressure"), sim.get("velocity")[:, 0]
        finite = bool(all(np.all(np.isfinite(a)) for a in (x, rho, p, v)))
        window = (x >= 0.1) & (x <= 0.9)
        l1 = float(np.mean(np.abs(rho[window] - sim.scene.exact_solution.sample(x[window], SOD_T)[0])))
        vmax = float(np.max(np.abs(v)))
        row.update(finite=finite, metric=f"L1(rho) {l1:.4f}, max|v| {vmax:.3f}",
                   stable=finite and bool(np.all(p > 0)) and l1 < SOD_L1_MAX and vmax < SOD_VMAX)
    else:
        row.update(finite=None, metric=detail, stable=False)
    return row


RUNNERS = {"leapfrog": run_leapfrog, "rk2": run_rk2}


def largest_stable(runner, cfls, device, refine: int, log=print) -> tuple[float, list[dict]]:
    rows = []
    stable_up_to, first_unstable = math.nan, None
    for cfl in cfls:
        row = runner(cfl, device)
        rows.append(row)
        log(_format(row))
        if row["stable"] and first_unstable is None:
            stable_up_to = cfl
        elif not row["stable"] and first_unstable is None:
            first_unstable = cfl
    if first_unstable is None or math.isnan(stable_up_to):
        return stable_up_to, rows
    lo, hi = stable_up_to, first_unstable
    for _ in range(refine):
        mid = 0.5 * (lo + hi)
        row = runner(mid, device)
        row["bisection"] = True
        rows.append(row)
        log(_format(row))
        lo, hi = (mid, hi) if row["stable"] else (lo, mid)
    return lo, rows


def _format(row: dict) -> str:
    tag = "  (bisection)" if row.get("bisection") else ""
    verdict = "stable" if row["stable"] else "UNSTABLE"
    return (f"  {row['integrator']:8s} C = {row['cfl']:7.4f}  {row['outcome']:7s} steps {row['steps']:5d}  "
            f"{verdict:8s}  {row['metric']}{tag}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--cfl", default=",".join(str(c) for c in DEFAULT_CFLS), help="comma-separated C values")
    parser.add_argument("--refine", type=int, default=6, help="bisection steps after the scan")
    parser.add_argument("--integrators", default="leapfrog,rk2")
    parser.add_argument("--json", help="also write the rows and limits to this file")
    args = parser.parse_args(argv)
    cfls = sorted(float(c) for c in args.cfl.split(","))
    limits, all_rows = {}, []
    for name in args.integrators.split(","):
        print(f"{name}:")
        limit, rows = largest_stable(RUNNERS[name], cfls, args.device, args.refine)
        limits[name] = limit
        all_rows += rows
    print()
    print("| integrator | problem | largest stable CFL | first unstable outcome |")
    print("| --- | --- | ---: | --- |")
    problems = {"leapfrog": f"1D sound wave, N = {WAVE_N}, inviscid",
                "rk2": f"Sod, resolution {SOD_RESOLUTION}, viscous"}
    for name, limit in limits.items():
        unstable = [r for r in all_rows if r["integrator"] == name and not r["stable"] and r["cfl"] > limit]
        first = min(unstable, key=lambda r: r["cfl"]) if unstable else None
        note = "-" if first is None else f"C = {first['cfl']:.4g}: {first['outcome']}, {first['metric']}"
        print(f"| {name} | {problems[name]} | {limit:.3f} | {note} |")
    if args.json:
        Path(args.json).write_text(json.dumps({"limits": limits, "rows": all_rows}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
