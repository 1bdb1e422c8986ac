"""Particle gridding / pairing measure: spread of the nearest-neighbour distance distribution.

    python benchmarks/gridding.py [--device D] [--out DIR] [--kh-resolution 64] [--kh-t 1.0]
                                  [--sedov-resolution 64] [--sedov-t 0.1]

Metric (`gridding_metrics`, numpy only): for every particle i the distance d_i to its nearest other
particle (minimum image on periodic axes; exact, brute force in blocks), scaled by the particle's own
spacing s_i = (m_i / rho_i)^(1/d) (its SPH volume), q_i = d_i / s_i. Reported over a set of particles:

  cv            std(q) / mean(q): 0 for a perfect lattice, about 0.52 for random (Poisson) points in 2D
  pair_fraction the fraction of particles with q_i < 0.5: a nearest neighbour closer than half the
                local spacing (0 on a lattice; about 0.54 for Poisson points in 2D; 1 if every particle
                has a close partner, as in the pairing instability)
  mean_q, min_q, p05_q (5th percentile)

The neighbour search runs over all particles; the statistics are taken over all of them and over
regions where the flow acts (KH: "interfaces", |y - 0.25| < 0.1 or |y - 0.75| < 0.1, and "dense strip",
0.3 < y < 0.7; Sedov: "shocked", r < 1.1 R(t_end), the same region before and after).

Runs (each scene's config with these smoothing settings; everything else from the file):
  (a) constant h + M4 cubic spline: smoothing.h_mode = uniform, eta = 1.2 (h from the largest
      initial spacing, so in KH's rho = 2 strip h is 1.2 sqrt(2) = 1.70 local spacings)
  (b) adaptive h + Wendland C2 at its recommended eta = 1.44
  (c) adaptive h + M4 cubic spline, eta = 1.2 (control: separates the kernel from the h mode)
  (d) KH only: per_particle h (constant in time, eta = 1.2 of each particle's initial spacing), cubic
Viscosity (model, alpha, beta and switch; the KH config's Balsara limiter included) comes from the
file and is listed in the table.
on Kelvin-Helmholtz (configs/kelvin_helmholtz.toml, resolution 64, t = 1.0) and Sedov 2D
(configs/sedov_2d.toml, resolution 64, t = 0.1). "before" is the initial state, "after" the end.
Wall time (advance_to only, compilation included on a cold kernel cache) is reported for scale.
Writes DIR/gridding.csv, DIR/gridding.md and (with matplotlib) DIR/scatter_<scene>.png: particles of
a small window (KH: an interface patch, 0.15 <= x, y <= 0.4; Sedov: across the exact shock radius on
the +x axis), coloured by density, before and after, one row per run. Prints the markdown last.
About 4-5 minutes on the 2-core development CPU.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
CONFIGS = ROOT / "configs"

PAIR_THRESHOLD = 0.5


# ------------------------------------------------------------------------------------------- metric
def nearest_neighbour_distances(positions, box_lower=None, box_upper=None, periodic=False,
                                block_bytes: int = 32 << 20):
    """Distance from each point to its nearest other point, and that point's index.

    positions (N, d); box_lower/box_upper (d,) give the box lengths of the periodic axes (needed only
    where `periodic`, a bool or one per axis, is true), with the minimum-image convention there. Exact:
    all pairs, in row blocks of about `block_bytes` of temporaries. Needs N >= 2.
    """
    x = np.asarray(positions, dtype=np.float64)
    if x.ndim == 1:
        x = x.reshape(-1, 1)
    n, d = x.shape
    if n < 2:
        raise ValueError(f"need at least 2 points, got {n}")
    per = np.broadcast_to(np.asarray(periodic, dtype=bool), (d,))
    length = np.zeros(d)
    if per.any():
        if box_lower is None or box_upper is None:
            raise ValueError("periodic axes need box_lower and box_upper")
        length = np.asarray(box_upper, float) - np.asarray(box_lower, float)
        if np.any(length[per] <= 0):
            raise ValueError("box_upper must exceed box_lower on periodic axes")
    rows = max(1, int(block_bytes // (8 * n * (d + 1))))
    dist = np.empty(n)
    index = np.empty(n, dtype=np.int64)
    for start in range(0, n, rows):
        stop = min(n, start + rows)
        diff = x[start:stop, None, :] - x[None, :, :]
        for axis in np.flatnonzero(per):
            diff[..., axis] -= length[axis] * np.round(diff[..., axis] / length[axis])
        r2 = np.einsum("ijk,ijk->ij", diff, diff)
        r2[np.arange(stop - start), np.arange(start, stop)] = np.inf
        j = np.argmin(r2, axis=1)
        index[start:stop] = j
        dist[start:stop] = np.sqrt(r2[np.arange(stop - start), j])
    return dist, index


def gridding_metrics(positions, volumes, box_lower=None, box_upper=None, periodic=False, mask=None,
                     pair_threshold: float = PAIR_THRESHOLD) -> dict:
    """Spread of q = d_nn / V^(1/d) (V = m / rho, scalar or per point) over the points in `mask` (all if None).

    Returns count, mean_q, cv (std / mean of q), pair_fraction (share with q < pair_threshold),
    min_q and p05_q. The nearest neighbour is searched among all points.
    """
    x = np.asarray(positions, dtype=np.float64)
    if x.ndim == 1:
        x = x.reshape(-1, 1)
    n, d = x.shape
    vol = np.broadcast_to(np.asarray(volumes, dtype=np.float64), (n,))
    if not np.all(vol > 0):
        raise ValueError("volumes must be > 0")
    dist, _ = nearest_neighbour_distances(x, box_lower, box_upper, periodic)
    q = dist / vol ** (1.0 / d)
    if mask is not None:
        q = q[np.asarray(mask, dtype=bool)]
    if len(q) == 0:
        return {"count": 0, "mean_q": math.nan, "cv": math.nan, "pair_fraction": math.nan, "min_q": math.nan,
                "p05_q": math.nan}
    mean = float(np.mean(q))
    return {"count": int(len(q)), "mean_q": mean, "cv": float(np.std(q) / mean), "pair_fraction":
            float(np.mean(q < pair_threshold)), "min_q": float(np.min(q)), "p05_q": float(np.percentile(q, 5))}


# ------------------------------------------------------------------------------------------- runs
RUNS = [
    ("a: uniform h, cubic", ["smoothing.h_mode=uniform", "smoothing.kernel=cubic_spline", "smoothing.eta=1.2"]),
    ("b: adaptive h, wendland_c2", ["smoothing.h_mode=adaptive", "smoothing.kernel=wendland_c2", "smoothing.eta=1.44"]),
    ("c: adaptive h, cubic", ["smoothing.h_mode=adaptive", "smoothing.kernel=cubic_spline", "smoothing.eta=1.2"]),
]


KH_EXTRA_RUNS = [
    ("d: per_particle h, cubic", ["smoothing.h_mode=per_particle", "smoothing.kernel=cubic_spline",
                                  "smoothing.eta=1.2"]),
]


def kh_regions(sim, positions, t):
    y = positions[:, 1]
    return {"interfaces": (np.abs(y - 0.25) < 0.1) | (np.abs(y - 0.75) < 0.1),
            "dense strip": (y > 0.3) & (y < 0.7)}


def sedov_radius(sim, t):
    from warp_sph.analysis.sedov import SedovSolution

    cfg = sim.scene.config
    s = cfg.scene
    return SedovSolution(s.dimension, cfg.eos.gamma, s.energy, s.density).shock_radius(t)


def sedov_regions(sim, positions, t):
    box = sim.scene.config.scene.box_size
    d = positions - np.asarray(sim.scene.info["centre"])
    d -= box * np.round(d / box)
    # t is the end time, also for the initial state: the same region before and after.
    return {"shocked": np.linalg.norm(d, axis=1) < 1.1 * sedov_radius(sim, t)}


def snapshot(sim):
    positions = sim.get("position")
    volumes = sim.get("mass") / sim.get("density")
    return positions, volumes, sim.get("density")


def run_scene(name, config, resolution, t_end, regions, runs, device, log):
    import warp as wp

    from warp_sph import Simulation

    results = []
    for label, overrides in runs:
        ov = [f"scene.resolution={resolution}", f"time.t_end={t_end}"] + overrides
        sim = Simulation.from_config(CONFIGS / config, overrides=ov, device=device)
        dom = sim.domain
        box = (dom.lower, dom.upper, dom.periodic)
        before = snapshot(sim)
        t0 = time.perf_counter()
        error = ""
        try:
            sim.advance_to(t_end)
        except Exception as exc:  # report, keep the other runs
            error = f"{type(exc).__name__}: {str(exc)[:160]}"
        wp.synchronize_device(sim.device)
        wall = time.perf_counter() - t0
        after = snapshot(sim)
        visc = sim.scene.config.physics.viscosity
        row = {"scene": name, "run": label, "resolution": resolution,
               "viscosity": "none" if visc is None else f"{visc.model}/{visc.switch}", "t": sim.time, "particles": sim.state.particle_count,
               "steps": sim.step_count, "wall_s": wall, "error": error, "snapshots": {"before": before, "after": after}}
        if name == "sedov_2d":
            row["shock_radius"] = sedov_radius(sim, t_end)
        for when, (x, vol, _) in (("before", before), ("after", after)):
            for region, m in [("all", None)] + list(regions(sim, x, t_end).items()):
                for key, value in gridding_metrics(x, vol, *box, mask=m).items():
                    row[f"{when}_{region}_{key}"] = value
        row["regions"] = ["all"] + list(regions(sim, after[0], t_end))
        key = row["regions"][1]
        log(f"  {name:16s} {label:28s} N {row['particles']:6d} steps {row['steps']:5d} wall {wall:7.1f} s  "
            f"{key}: cv {row[f'before_{key}_cv']:.3f} -> {row[f'after_{key}_cv']:.3f}, pair fraction "
            f"{row[f'before_{key}_pair_fraction']:.3f} -> {row[f'after_{key}_pair_fraction']:.3f}"
            + (f"  FAILED: {error}" if error else ""))
        results.append(row)
    return results


def plot_scatter(rows, window, path: Path, title: str) -> bool:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return False
    (x0, x1), (y0, y1) = window
    fig, axes = plt.subplots(len(rows), 2, figsize=(5.6, 2.7 * len(rows)), squeeze=False)
    values = [s[2] for r in rows for s in r["snapshots"].values()]
    lo = min(float(np.min(v)) for v in values)
    hi = max(float(np.max(v)) for v in values)
    for i, row in enumerate(rows):
        for j, when in enumerate(("before", "after")):
            x, _, rho = row["snapshots"][when]
            sel = (x[:, 0] >= x0) & (x[:, 0] <= x1) & (x[:, 1] >= y0) & (x[:, 1] <= y1)
            ax = axes[i, j]
            ax.scatter(x[sel, 0], x[sel, 1], c=rho[sel], s=4, vmin=lo, vmax=hi, cmap="viridis", linewidths=0)
            ax.set_xlim(x0, x1)
            ax.set_ylim(y0, y1)
            ax.set_aspect("equal")
            ax.tick_params(labelsize=6)
            key = f"{when}_{row['regions'][1]}"
            ax.set_title(f"{row['run']}, {when} (t = {0 if when == 'before' else row['t']:g})\n"
                         f"cv {row[key + '_cv']:.2f}, pairs {row[key + '_pair_fraction']:.2f}", fontsize=7)
    fig.suptitle(title, fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return True


METRICS = ("count", "mean_q", "cv", "pair_fraction", "min_q", "p05_q")
REGIONS = ("all", "interfaces", "dense strip", "shocked")
COLUMNS = ["scene", "run", "viscosity", "resolution", "t", "particles", "steps", "wall_s"] + [
    f"{w}_{r}_{k}" for w in ("before", "after") for r in REGIONS for k in METRICS] + ["error"]


def markdown(rows, header) -> str:
    lines = ["# Gridding / pairing: nearest-neighbour spacing q = d_nn / (m/rho)^(1/2)", "", header, "",
             "cv = std(q)/mean(q); pairs = fraction with q < 0.5. Reference values in 2D: perfect lattice cv 0, "
             "pairs 0; Poisson points cv 0.52, pairs 0.54.", "",
             "| scene | run | viscosity/switch | N | steps | wall s | region (count) | cv before | cv after | "
             "pairs before | pairs after | mean q after | p05 q after |",
             "| --- | --- | --- | ---: | ---: | ---: | --- | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for r in rows:
        for region in r["regions"]:
            b, a = f"before_{region}_", f"after_{region}_"
            lines.append(f"| {r['scene']} | {r['run']}{' (FAILED: ' + r['error'] + ')' if r['error'] else ''} | "
                         f"{r['viscosity']} | "
                         f"{r['particles']} | {r['steps']} | {r['wall_s']:.1f} | {region} ({r[a + 'count']}) | "
                         f"{r[b + 'cv']:.3f} | {r[a + 'cv']:.3f} | {r[b + 'pair_fraction']:.3f} | "
                         f"{r[a + 'pair_fraction']:.3f} | {r[a + 'mean_q']:.3f} | {r[a + 'p05_q']:.3f} |")
    return "\n".join(lines) + "\n"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", default=None, help="cpu, cuda, cuda:N (default: cuda:0 if present, else cpu)")
    parser.add_argument("--out", default="runs/gridding", help="output directory (created)")
    parser.add_argument("--kh-resolution", type=int, default=64)
    parser.add_argument("--kh-t", type=float, default=1.0)
    parser.add_argument("--sedov-resolution", type=int, default=64)
    parser.add_argument("--sedov-t", type=float, default=0.1)
    args = parser.parse_args(argv)

    import warp as wp

    wp.config.quiet = True
    wp.init()
    device = args.device or ("cuda:0" if wp.is_cuda_available() else "cpu")
    dev = wp.get_device(device)
    header = f"device {dev} ({dev.name}), Warp {wp.__version__}"
    print(f"gridding: {header}", flush=True)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    log = lambda m: print(m, flush=True)  # noqa: E731
    kh = run_scene("kelvin_helmholtz", "kelvin_helmholtz.toml", args.kh_resolution, args.kh_t, kh_regions,
                   RUNS + KH_EXTRA_RUNS, device, log)
    sedov = run_scene("sedov_2d", "sedov_2d.toml", args.sedov_resolution, args.sedov_t, sedov_regions, RUNS,
                      device, log)
    rows = kh + sedov
    total = time.perf_counter() - start
    header += f"; KH resolution {args.kh_resolution}, t = {args.kh_t:g}; Sedov 2D resolution " \
              f"{args.sedov_resolution}, t = {args.sedov_t:g}; total {total:.0f} s"

    with (out / "gridding.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    text = markdown(rows, header)
    (out / "gridding.md").write_text(text)

    radius = sedov[0]["shock_radius"]
    windows = {"kelvin_helmholtz": ((0.15, 0.40), (0.15, 0.40)),
               "sedov_2d": ((0.5 + 0.55 * radius, 0.5 + 1.25 * radius), (0.5 - 0.35 * radius, 0.5 + 0.35 * radius))}
    plotted = True
    for name, scene_rows in (("kelvin_helmholtz", kh), ("sedov_2d", sedov)):
        plotted = plot_scatter(scene_rows, windows[name], out / f"scatter_{name}.png",
                               f"{name}: particles in a window, coloured by density") and plotted
    if not plotted:
        print("matplotlib is not installed: scatter PNGs skipped (CSV and markdown written).")
    print(f"wrote {out / 'gridding.csv'}, {out / 'gridding.md'} (total {total:.0f} s)\n")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
