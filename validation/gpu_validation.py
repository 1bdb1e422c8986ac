"""Validation runs too large for the CPU: Kelvin-Helmholtz growth and roll-up at 128^2-512^2,
constant alpha against the Balsara switch, and million-particle stability runs.

    python validation/gpu_validation.py --part PART --out DIR [--device cuda:0]

Parts (run each in its own process, so that a time limit on one keeps the others' results):
  kh_growth    configs/kelvin_helmholtz.toml (M6, adaptive h, Balsara) at 128, 256, 512 to t = 2:
               mode amplitude every 0.05, growth rate over 0.25 <= t <= 0.8, density maps at
               t = 1, 1.5, 2 of 256 and 512 (DIR/kh_maps.npz).
  kh_alpha     the same at 128, 256, 512 to t = 1.5 with constant alpha (switch = none).
  kh_million   1024^2 outer resolution (1.5e6 particles) to t = 0.25 (about 8000 RK2 steps) with
               the Balsara switch: a million-particle stability run. (The switch comparison's
               reference is the 512^2 run: 1024^2 to t = 1.5 would take about 50000 steps.)
  sedov_million 3D Sedov blast at 104^3 (1.12e6 particles) to t = 0.05 against the similarity solution.
  evrard_tree  configs/evrard.toml with the Barnes-Hut tree (theta 0.5) and eps = 0.01 at 32 and 48
               lattice points across (about 17k and 58k particles) to t = 3: the energies against the
               1D reference at N beyond the CPU's reach.
Each writes DIR/<part>.json (the validation result, as in validation/validate.py); `--plot DIR`
(here, with matplotlib) turns the files into report figures under DIR. Needs no pyvista.
"""

import argparse
import json
import time
from functools import partial
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
CONFIGS = ROOT / "configs"

PARTS = ("kh_growth", "kh_alpha", "kh_million", "sedov_million", "evrard_tree")


def snapshot_arrays(snapshots: dict, min_resolution: int = 0) -> dict:
    """{resolution: {t: (positions, densities)}} -> flat arrays res<N>_t<t>_position / _density (np.savez)."""
    arrays = {}
    for n, kept in snapshots.items():
        if n >= min_resolution:
            for t, (pos, rho) in kept.items():
                arrays[f"res{n}_t{t:g}_position"] = pos
                arrays[f"res{n}_t{t:g}_density"] = rho
    return arrays


def draw_density_map(ax, positions, densities, title: str, point_size: float):
    """One Kelvin-Helmholtz density map on the unit square (colour scale of the two densities)."""
    points = ax.scatter(positions[:, 0], positions[:, 1], c=densities, s=point_size, cmap="viridis", vmin=0.9,
                        vmax=2.1, rasterized=True, linewidths=0)
    ax.set_title(title, fontsize=8)
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    return points


def run_part(part: str, out: Path, device, smoke: bool = False):
    from warp_sph.validation.problems import validate_evrard, validate_kelvin_helmholtz, validate_sedov
    from warp_sph.validation.report import json_ready

    def log(message):
        print(message, flush=True)

    # --smoke: the same code path at CPU sizes, to check the script before spending device time.
    kh_res, kh_big, sedov_res, scale_t = ((16, 24), (32,), 12, 0.05) if smoke else ((128, 256, 512), (1024,), 104, 1.0)
    t0 = time.perf_counter()
    if part in ("kh_growth", "kh_alpha", "kh_million"):
        resolutions = kh_big if part == "kh_million" else kh_res
        options = {
            "kh_growth": dict(t_end=2.0 * scale_t, snapshot_times=tuple(t * scale_t for t in (1.0, 1.5, 2.0))),
            "kh_alpha": dict(t_end=1.5 * scale_t, overrides=["physics.viscosity.switch=none"]),
            "kh_million": dict(t_end=0.25 * scale_t, interval=0.05 * scale_t),
        }[part]
        runs = [partial(validate_kelvin_helmholtz, resolutions=(n,), device=device, log=log, configs_dir=CONFIGS, **options)
                for n in resolutions]
    elif part == "sedov_million":
        runs = [partial(validate_sedov, 3, resolutions=(sedov_res,), device=device, log=log, configs_dir=CONFIGS,
                        t_end=0.05 * (0.2 if smoke else 1.0))]
    elif part == "evrard_tree":
        tree = ["physics.gravity.method=tree", "physics.gravity.softening=0.01"]
        runs = [partial(validate_evrard, resolutions=(n,), device=device, log=log, configs_dir=CONFIGS, overrides=tree,
                        t_end=0.3 if smoke else 3.0) for n in ((8,) if smoke else (32, 48))]
    else:
        raise ValueError(f"--part {part!r}: choose from {', '.join(PARTS)}")
    # One resolution at a time, the file rewritten after each: a time limit keeps the finished ones.
    result, maps = None, {}
    for run_one in runs:
        one = run_one()
        if result is None:
            result = one
        else:
            result["runs"] += one["runs"]
        maps.update(snapshot_arrays(one.get("plot", {}).get("snapshots", {}), 0 if smoke else 256))
        if maps:
            np.savez_compressed(out / "kh_maps.npz", **maps)
        result["part_wall_s"] = time.perf_counter() - t0
        (out / f"{part}.json").write_text(json.dumps(json_ready(result), indent=1))
        for run in one["runs"]:
            keys = ("resolution", "particles", "steps", "wall_s", "finite", "failure", "growth_rate", "amplitude_end",
                    "shock_radius_rel_error", "l1_density", "potential_min", "energy_drift_max")
            print(json.dumps({k: run.get(k) for k in keys if k in run}), flush=True)


def amplitude_at(run: dict, t: float) -> float:
    times = np.asarray(run["times"])
    return float(np.asarray(run["amplitudes"])[np.argmin(np.abs(times - t))])


def plot(directory: Path):
    """Figures and a markdown summary from the parts' JSON files (run here, with matplotlib)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    results = {p: json.loads((directory / f"{p}.json").read_text()) for p in PARTS if (directory / f"{p}.json").exists()}
    lines = []
    if "kh_growth" in results or "kh_alpha" in results:
        fig, ax = plt.subplots(figsize=(6, 4))
        for part, style in (("kh_growth", "-"), ("kh_alpha", "--"), ("kh_million", "-")):
            for run in results.get(part, {}).get("runs", []):
                label = f"{run['resolution']}$^2$ " + ("constant alpha" if part == "kh_alpha" else "Balsara")
                ax.semilogy(run["times"], run["amplitudes"], style, label=label)
        ax.set_xlabel("t")
        ax.set_ylabel("mode amplitude M (McNally et al. 2012)")
        ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(directory / "kh_amplitude.png", dpi=120)
        plt.close(fig)
        lines.append("| run | resolution | particles | steps | wall s | growth rate (0.25-0.8) | M(1.5) | finite |")
        lines.append("| --- | ---: | ---: | ---: | ---: | ---: | ---: | --- |")
        for part in ("kh_growth", "kh_alpha", "kh_million"):
            for run in results.get(part, {}).get("runs", []):
                lines.append(f"| {part} | {run['resolution']} | {run['particles']} | {run['steps']} | "
                             f"{run['wall_s']:.1f} | {run.get('growth_rate') or float('nan'):.3f} | "
                             f"{amplitude_at(run, 1.5):.4f} | {run['finite']} |")
    maps_file = directory / "kh_maps.npz"
    if maps_file.exists():
        maps = np.load(maps_file)
        keys = sorted(k[: -len("_position")] for k in maps.files if k.endswith("_position"))
        fig, axes = plt.subplots(1, len(keys), figsize=(3.2 * len(keys), 3.4), squeeze=False)
        for ax, key in zip(axes[0], keys):
            draw_density_map(ax, maps[key + "_position"], maps[key + "_density"], key.replace("_", " "), 0.05)
        fig.tight_layout()
        fig.savefig(directory / "kh_maps.png", dpi=150)
        plt.close(fig)
    if "sedov_million" in results:
        lines.append("")
        lines.append("| Sedov 3D resolution | particles | steps | wall s | R rel err | L1 rho | finite |")
        lines.append("| ---: | ---: | ---: | ---: | ---: | ---: | --- |")
        for run in results["sedov_million"]["runs"]:
            lines.append(f"| {run['resolution']} | {run['particles']} | {run['steps']} | {run['wall_s']:.1f} | "
                         f"{run.get('shock_radius_rel_error') or float('nan'):+.3f} | "
                         f"{run.get('l1_density') or float('nan'):.3e} | {run['finite']} |")
    (directory / "summary.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--part", choices=PARTS)
    parser.add_argument("--out", default="runs/gpu_validation")
    parser.add_argument("--device", default=None)
    parser.add_argument("--plot", metavar="DIR", help="make the figures and summary from DIR's JSON files")
    parser.add_argument("--smoke", action="store_true", help="tiny sizes and times (checks the script on a CPU)")
    args = parser.parse_args()
    if args.plot:
        plot(Path(args.plot))
        return
    import warp as wp

    wp.config.quiet = True
    wp.init()
    device = args.device or ("cuda:0" if wp.is_cuda_available() else "cpu")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    dev = wp.get_device(device)
    print(f"gpu_validation {args.part}: device {dev} ({dev.name}), warp {wp.__version__}", flush=True)
    run_part(args.part, out, device, smoke=args.smoke)


if __name__ == "__main__":
    main()
