"""Kelvin-Helmholtz M(t) of several viscosity variants at one resolution, one JSON line per run.

    python validation/kh_variants.py --resolution 256 --t-end 1.5 --out DIR [--device cuda:0]

Variants: the shipped config (configs/kelvin_helmholtz.toml), then the listed alternatives ("a+b"
combines two). Each
line holds M(t) every 0.1 (McNally et al. 2012 mode amplitude), steps and wall time; the file is
rewritten after every run, so a time limit keeps the finished ones. Meant for the GPU machine
(benchmarks/device_short.sh), where 256^2 takes seconds.
"""

import argparse
import json
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

VARIANTS = {
    "shipped": [],
    "cullen_dehnen": ["physics.viscosity.switch=cullen_dehnen"],
    "cullen_dehnen_balsara": ["physics.viscosity.switch=cullen_dehnen_balsara"],
    "constant_alpha": ["physics.viscosity.switch=none", "physics.viscosity.alpha=1.0"],
    "reconstruction": ["physics.viscosity.reconstruction=limited"],
    "no_reconstruction": ["physics.viscosity.reconstruction=none"],
    "balsara_reconstruction": ["physics.viscosity.switch=balsara", "physics.viscosity.alpha=1.0",
                               "physics.viscosity.reconstruction=limited"],
    "conduction_velocity": ["physics.conductivity.signal=velocity", "physics.conductivity.alpha=1.0"],
    "conduction_weak": ["physics.conductivity.signal=velocity", "physics.conductivity.alpha=0.1"],
    "conduction_switch": ["physics.conductivity.signal=velocity", "physics.conductivity.switch=laplacian"],
    "conduction_switch_pressure": ["physics.conductivity.signal=pressure", "physics.conductivity.switch=laplacian"],
    "conduction_beta_0.25": ["physics.conductivity.beta=0.25"],
    "conduction_beta_4": ["physics.conductivity.beta=4.0"],
    "integral_gradient": ["smoothing.gradient=integral"],
    "kernel_gradient": ["smoothing.gradient=kernel"],
    "float64": ["run.precision=float64"],
    "float32": ["run.precision=float32"],
    "inviscid": ["physics.viscosity.alpha=0.0", "physics.viscosity.alpha_min=0.0"],
    "alpha_max_1": ["physics.viscosity.alpha=1.0"],
    "decay_0.25": ["physics.viscosity.decay=0.25"],
    "alpha_min_0.05": ["physics.viscosity.alpha_min=0.05"],
    "alpha_min_0.2": ["physics.viscosity.alpha_min=0.2"],
    "rk2": ["integrator.scheme=rk2"],
    "eta_0.9": ["smoothing.eta=0.9"],
    "eta_1.0": ["smoothing.eta=1.0"],
    "eta_1.1": ["smoothing.eta=1.1"],
    "eta_1.2": ["smoothing.eta=1.2"],
    "eta_1.3": ["smoothing.eta=1.3"],
    "wendland_c4": ["smoothing.kernel=wendland_c4", "smoothing.eta=1.5"],
    "wendland_c6": ["smoothing.kernel=wendland_c6", "smoothing.eta=1.8"],
    "wendland_c6_eta_2.2": ["smoothing.kernel=wendland_c6", "smoothing.eta=2.2"],
    "cfl_0.15": ["time.cfl=0.15"],
}


def overrides_of(name: str) -> list[str]:
    """A variant's overrides; "a+b" combines variants a and b."""
    unknown = [part for part in name.split("+") if part not in VARIANTS]
    if unknown:
        raise SystemExit(f"unknown variant(s) {', '.join(unknown)}: allowed {', '.join(VARIANTS)} (joined by '+')")
    return [o for part in name.split("+") for o in VARIANTS[part]]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--resolution", type=int, default=256)
    parser.add_argument("--t-end", type=float, default=1.5)
    parser.add_argument("--variants", default=",".join(VARIANTS))
    parser.add_argument("--device", default=None)
    parser.add_argument("--out", default="runs/kh_variants")
    args = parser.parse_args()
    import warp as wp

    from warp_sph.validation.problems import validate_kelvin_helmholtz

    wp.config.quiet = True
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"kh_variants_{args.resolution}.jsonl"
    lines = []
    for name in args.variants.split(","):
        t0 = time.perf_counter()
        result = validate_kelvin_helmholtz(resolutions=(args.resolution,), device=args.device, t_end=args.t_end,
                                           interval=0.1, overrides=overrides_of(name), configs_dir=ROOT / "configs")
        run = result["runs"][0]
        record = {"variant": name, "resolution": args.resolution, "device": result["device"],
                  "particles": run["particles"], "steps": run["steps"], "wall_s": run["wall_s"],
                  "total_s": time.perf_counter() - t0, "finite": run["finite"],
                  "M": {f"{t:.1f}": m for t, m in zip(run["times"], run["amplitudes"])},
                  # Heat turned into motion (thermal energy lost since t = 0) and the kinetic energy
                  # about the mean shear flow (mode + noise): the IA's noise budget (validation/RESULTS.md).
                  "thermal_loss": {f"{t:.1f}": run["thermal_energy"][0] - e for t, e in
                                   zip(run["times"], run["thermal_energy"])},
                  "fluctuation_gain": {f"{t:.1f}": e - run["fluctuation_energy"][0] for t, e in
                                       zip(run["times"], run["fluctuation_energy"])}}
        lines.append(json.dumps(record))
        path.write_text("\n".join(lines) + "\n")
        m = record["M"]
        print(f"| {name} | {args.resolution} | {record['particles']} | {record['steps']} | {record['wall_s']:.1f} | "
              f"{m.get('1.0', float('nan')):.4f} | {m.get('1.5', float('nan')):.4f} |", flush=True)


if __name__ == "__main__":
    main()
