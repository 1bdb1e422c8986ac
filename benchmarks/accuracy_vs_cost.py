"""Speed-accuracy benchmark: error against wall time over solver settings, with the Pareto front.

    python benchmarks/accuracy_vs_cost.py [--device D] [--quick] [--problems sod,toro_3,sedov_2d,gresho]
                                          [--out DIR]

Problems and errors (all against exact or steady references; means are over particles, unnormalised):

  sod       configs/sod.toml, t = 0.2:     L1(density) = mean |rho - rho_exact| over 0.1 <= x <= 0.9
            (the README's definition); L1 of velocity and pressure are recorded too.
  toro_3    configs/toro_3.toml, t = 0.012: L1(density) over 0.1 <= x <= 0.9 (Toro 2009 test 3).
  sedov_2d  configs/sedov_2d.toml, t = 0.05 (half the config's t_end, for cost; R(t) = 0.2245):
            L1(density) over particles with r < 1.2 R against SedovSolution(2, gamma, E, rho0), plus the
            relative shock-radius error |R_sph - R| / R, where R_sph is the outer half-maximum crossing
            of the azimuthally binned density profile (bins one lattice spacing wide, minimum image).
  gresho    configs/gresho.toml, t = 0.5:  L1(v_phi) = mean |v_phi - v_phi,initial(r)| over r < 0.5.

The sweep (the subset of resolution x kernel x eta x h-mode x viscosity switch x precision x CFL).
Every variant keeps the config file's other settings (viscosity model, alpha, beta, ...):

  default      the seed's scheme as a baseline: h_mode = uniform, cubic_spline, eta = 1.2, constant
               alpha = 1 (switch none), the file's precision / CFL / model / beta. Run at extra
               (higher) resolutions so that its error-vs-time curve spans the presets' wall times.
  shipped      the config file as shipped: the default scheme (adaptive h, the Cullen-Dehnen switch).
  shipped -switch (alpha=1), shipped -adaptive h, shipped switch=balsara, shipped switch=morris_monaghan
               the shipped config with one ingredient replaced: constant alpha = 1; uniform h at eta 1.2;
               Balsara's limiter with alpha = 1; Morris-Monaghan's alpha in [alpha_min, alpha];
               shipped reconstruction=limited / =none: the viscosity's slope-limited reconstruction added
               (or taken out, where the file ships it); shipped conduction switch: artificial
               conductivity with the velocity signal and the laplacian switch added; shipped
               gradient=integral / =kernel: the integral-approximation pressure gradient switched on
               (or off, where the file ships it).
  fast, balanced, accurate
               the presets of warp_sph.config.PRESETS (kernel, eta, h mode, precision, CFL, switch).
  adaptive h, one per kernel, each at the kernel's recommended eta (cubic 1.2, quartic/quintic 1.0,
               Wendland C2/C4/C6 1.44/1.81/2.08), the file's precision / CFL / switch:
                 --quick: wendland_c2, quintic_spline;  full: all six kernels.
  full only, single-key changes of `balanced` (one axis at a time):
               switch none / morris_monaghan / morris_monaghan_balsara; precision float64; CFL 0.15 and
               0.4; eta 1.0 and 1.5; and for sod the constant-in-time per_particle h (known to fail on
               the rarefaction, README).

Resolutions (scene.resolution; particles per unit length, left state for the shock tubes):

  problem    --quick                        full
  sod        200, 400, 800 (+1600, 3200 default) 200, 400, 800 (+1600, 3200, 6400 default)
  toro_3     100, 200, 400 (+800 default)   100, 200, 400 (+800 default)
  sedov_2d   32, 48 (+64 default)           32, 48, 64 (+96 default)
  gresho     24, 32, 48 (+64 default)       32, 48, 64 (+96 default)

Timing: for every point a throwaway run of the same configuration (same resolution) is first
advanced 30 steps (compiles every kernel, including the cell sort at step 25, and the adaptive-h grid
growth); then a fresh Simulation is constructed (untimed) and only `advance_to(t_end)` is timed, from
t = 0, with device synchronisation before and after. So wall_s excludes compilation and
construction and includes every step of the run. Runs shorter than 1 s are timed 3 times (a fresh
Simulation each) and the median is kept; errors come from the first. A run that fails (non-finite state, collapsed time
step) is recorded with status "failed" and left out of the front.

Writes DIR/results.csv (every point), DIR/results.md (a table per problem sorted by wall time, "*" on
Pareto-optimal points: no other point is both faster and at most as wrong) and DIR/pareto_<problem>.png
(error against wall time, log-log, one labelled series per variant, the front as a step line;
skipped with a note without matplotlib). Then answers, from the Sod rows: at equal wall time, does
the best preset beat the constant-h M4 default in L1(density), and by how much? (the default's
log error is interpolated linearly in log wall time at each preset point's wall time; outside the
default's range the end segment is extended, and flagged). Prints the markdown last.

Cost: --quick takes 3.5-4 minutes on the 2-core development CPU (measured 3m33s-3m49s with a warm
kernel cache, 3m36s with an empty one: Warp's CPU compiles are a few seconds per variant). The full
sweep (225 points) is meant for a GPU; on that CPU it would take over an hour. On a shared CPU the
sub-second Sod timings move by 10-30% between runs, so equal-time ratios within ~1.1 are ties.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
CONFIGS = ROOT / "configs"

WARMUP_STEPS = 30
REPEATS = 3
REPEAT_BELOW_S = 1.0
MAX_STEPS = 400_000
"""Guard against a run whose time step collapses without failing: it is recorded as failed."""

RECOMMENDED_ETA = {"cubic_spline": 1.2, "quartic_spline": 1.0, "quintic_spline": 1.0,
                   "wendland_c2": 1.44, "wendland_c4": 1.81, "wendland_c6": 2.08}
PRESET_NAMES = ("fast", "balanced", "accurate")
DEFAULT = "default"
SHIPPED = "shipped"
CONSTANT_ALPHA = ["physics.viscosity.switch=none", "physics.viscosity.alpha=1.0"]
"""The seed's viscosity: constant alpha = 1 (the shipped configs' beta)."""
INGREDIENTS_OFF = {
    "-switch (alpha=1)": CONSTANT_ALPHA,
    "-adaptive h": ["smoothing.h_mode=uniform", "smoothing.eta=1.2"],
    "switch=balsara": ["physics.viscosity.switch=balsara", "physics.viscosity.alpha=1.0"],
    "switch=morris_monaghan": ["physics.viscosity.switch=morris_monaghan"],
    "reconstruction=limited": ["physics.viscosity.reconstruction=limited"],
    "reconstruction=none": ["physics.viscosity.reconstruction=none"],
    "conduction switch": ["physics.conductivity.signal=velocity", "physics.conductivity.switch=laplacian"],
    "gradient=integral": ["smoothing.gradient=integral"],
    "gradient=kernel": ["smoothing.gradient=kernel"],
}
"""The shipped config with one ingredient of the default scheme replaced or added (what each one buys)."""


# ------------------------------------------------------------------------------------------- metrics
def riemann_errors(sim, t, window=(0.1, 0.9)) -> dict:
    x = sim.get("position")[:, 0]
    rho = sim.get("density")
    vel = sim.get("velocity")[:, 0]
    pres = sim.get("pressure")
    rho_e, vel_e, pres_e = sim.scene.exact_solution.sample(x, t)
    sel = (x >= window[0]) & (x <= window[1])
    return {"l1_density": float(np.mean(np.abs(rho[sel] - rho_e[sel]))),
            "l1_velocity": float(np.mean(np.abs(vel[sel] - vel_e[sel]))),
            "l1_pressure": float(np.mean(np.abs(pres[sel] - pres_e[sel])))}


def minimum_image(offsets: np.ndarray, box: float) -> np.ndarray:
    return offsets - box * np.round(offsets / box)


def shock_radius_from_profile(r: np.ndarray, rho: np.ndarray, bin_width: float, r_max: float,
                              ambient: float) -> float:
    """Outer half-maximum crossing of the binned mean density profile (NaN if there is no peak)."""
    edges = np.arange(0.0, r_max + bin_width, bin_width)
    index = np.digitize(r, edges) - 1
    ok = (index >= 0) & (index < len(edges) - 1)
    sums = np.bincount(index[ok], weights=rho[ok], minlength=len(edges) - 1)
    counts = np.bincount(index[ok], minlength=len(edges) - 1)
    centres = 0.5 * (edges[:-1] + edges[1:])
    filled = counts > 0
    centres, profile = centres[filled], sums[filled] / counts[filled]
    if len(profile) < 3:
        return math.nan
    peak = int(np.argmax(profile))
    half = 0.5 * (profile[peak] + ambient)
    for k in range(peak, len(profile) - 1):
        if profile[k] >= half > profile[k + 1]:
            frac = (profile[k] - half) / (profile[k] - profile[k + 1])
            return float(centres[k] + frac * (centres[k + 1] - centres[k]))
    return math.nan


def sedov_errors(sim, t) -> dict:
    from warp_sph.analysis.sedov import SedovSolution

    cfg = sim.scene.config
    s = cfg.scene
    exact = SedovSolution(s.dimension, cfg.eos.gamma, s.energy, s.density)
    radius = exact.shock_radius(t)
    centre = np.asarray(sim.scene.info["centre"], dtype=float)
    d = minimum_image(sim.get("position") - centre, s.box_size)
    r = np.linalg.norm(d, axis=1)
    rho = sim.get("density")
    rho_e, _, _ = exact.sample(r, t)
    sel = r < 1.2 * radius
    spacing = s.box_size / s.resolution
    r_sph = shock_radius_from_profile(r, rho, spacing, 1.6 * radius, s.density)
    return {"l1_density": float(np.mean(np.abs(rho[sel] - rho_e[sel]))),
            "shock_radius": r_sph, "shock_radius_exact": radius,
            "shock_radius_rel_err": abs(r_sph - radius) / radius if math.isfinite(r_sph) else math.nan}


def gresho_errors(sim, t) -> dict:
    from warp_sph.analysis.profiles import gresho_azimuthal_velocity

    d = minimum_image(sim.get("position") - 0.5, 1.0)
    v = sim.get("velocity")
    r = np.hypot(d[:, 0], d[:, 1])
    vphi = np.divide(d[:, 0] * v[:, 1] - d[:, 1] * v[:, 0], r, out=np.zeros_like(r), where=r > 0)
    sel = r < 0.5
    return {"l1_vphi": float(np.mean(np.abs(vphi[sel] - gresho_azimuthal_velocity(r[sel]))))}


# ------------------------------------------------------------------------------------------- problems
@dataclass
class Problem:
    name: str
    config: str
    t_end: float
    errors: object
    error_key: str
    error_label: str
    quick: list
    full: list
    default_extra_quick: list
    default_extra_full: list
    extra_errors: tuple = ()
    notes: str = ""


PROBLEMS = {
    "sod": Problem("sod", "sod.toml", 0.2, riemann_errors, "l1_density", "L1(density), 0.1<=x<=0.9",
                   [200, 400, 800], [200, 400, 800], [1600, 3200], [1600, 3200, 6400],
                   ("l1_velocity", "l1_pressure")),
    "toro_3": Problem("toro_3", "toro_3.toml", 0.012, riemann_errors, "l1_density", "L1(density), 0.1<=x<=0.9",
                      [100, 200, 400], [100, 200, 400], [800], [800], ("l1_velocity", "l1_pressure")),
    "sedov_2d": Problem("sedov_2d", "sedov_2d.toml", 0.05, sedov_errors, "l1_density", "L1(density), r<1.2R",
                        [32, 48], [32, 48, 64], [64], [96], ("shock_radius_rel_err",)),
    "gresho": Problem("gresho", "gresho.toml", 0.5, gresho_errors, "l1_vphi", "L1(v_phi), r<0.5",
                      [24, 32, 48], [32, 48, 64], [64], [96]),
}


def variants(problem: Problem, quick: bool) -> list[tuple[str, list[str]]]:
    """(name, overrides) of every variant of a problem."""
    out = [(DEFAULT, ["smoothing.h_mode=uniform", "smoothing.kernel=cubic_spline", "smoothing.eta=1.2"]
            + CONSTANT_ALPHA)]
    # The shipped config (the default scheme), then each of its ingredients taken out on its own.
    out += [(SHIPPED, [])]
    out += [(f"{SHIPPED} {name}", overrides) for name, overrides in INGREDIENTS_OFF.items()]
    out += [(p, [f"preset={p}"]) for p in PRESET_NAMES]
    kernels = ("wendland_c2", "quintic_spline") if quick else tuple(RECOMMENDED_ETA)
    for k in kernels:
        out.append((f"adaptive {k}", ["smoothing.h_mode=adaptive", f"smoothing.kernel={k}",
                                      f"smoothing.eta={RECOMMENDED_ETA[k]}"]))
    if not quick:
        for key, value in (("physics.viscosity.switch", "none"), ("physics.viscosity.switch", "morris_monaghan"),
                           ("physics.viscosity.switch", "morris_monaghan_balsara"), ("run.precision", "float64"),
                           ("time.cfl", "0.15"), ("time.cfl", "0.4"), ("smoothing.eta", "1.0"),
                           ("smoothing.eta", "1.5")):
            out.append((f"balanced {key.split('.')[-1]}={value}", ["preset=balanced", f"{key}={value}"]))
        if problem.name == "sod":
            out.append(("per_particle", ["smoothing.h_mode=per_particle", "smoothing.kernel=cubic_spline"]))
    return out


# ------------------------------------------------------------------------------------------- running
def run_point(problem: Problem, variant: str, overrides: list[str], resolution: int, device: str) -> dict:
    import warp as wp

    from warp_sph import Simulation

    path = CONFIGS / problem.config
    ov = [f"scene.resolution={resolution}", f"time.t_end={problem.t_end}"] + overrides
    row = {"problem": problem.name, "variant": variant, "resolution": resolution}
    try:
        t0 = time.perf_counter()
        warm = Simulation.from_config(path, overrides=ov, device=device)
        warm.advance_to(problem.t_end, max_steps=WARMUP_STEPS)
        wp.synchronize_device(warm.device)
        row["warmup_s"] = time.perf_counter() - t0
        del warm
        walls = []
        while True:
            sim = Simulation.from_config(path, overrides=ov, device=device)
            wp.synchronize_device(sim.device)
            t0 = time.perf_counter()
            finished = sim.advance_to(problem.t_end, max_steps=MAX_STEPS)
            wp.synchronize_device(sim.device)
            walls.append(time.perf_counter() - t0)
            if not finished:
                raise RuntimeError(f"stopped at {MAX_STEPS} steps, t = {sim.time:g}")
            if len(walls) == 1:
                first = sim
            # Short runs are timed REPEATS times (fresh Simulation each) and the median kept.
            if walls[0] >= REPEAT_BELOW_S or len(walls) >= REPEATS:
                break
        sim = first
        cfg = sim.scene.config
        visc = cfg.physics.viscosity
        row.update(kernel=cfg.smoothing.kernel, eta=cfg.smoothing.eta, h_mode=cfg.smoothing.h_mode,
                   switch="none" if visc is None else visc.switch, precision=cfg.run.precision, cfl=cfg.time.cfl,
                   device=str(sim.device), device_name=sim.device.name, particles=sim.state.particle_count)
        row["wall_s"] = float(np.median(walls))
        row["timings"] = len(walls)
        row["steps"] = sim.step_count
        row.update(problem.errors(sim, problem.t_end))
        row["error"] = row[problem.error_key]
        row["status"] = "ok" if math.isfinite(row["error"]) else "failed"
    except Exception as exc:  # one broken point must not lose the sweep
        row["status"] = "failed"
        row["message"] = f"{type(exc).__name__}: {str(exc)[:160]}"
        row.setdefault("error", math.nan)
    return row


def mark_pareto(rows: list[dict]) -> None:
    """pareto = True where no other ok point has wall <= and error <= with one of them strictly smaller."""
    ok = [r for r in rows if r.get("status") == "ok"]
    for r in rows:
        r["pareto"] = False
    best = math.inf
    for r in sorted(ok, key=lambda r: (r["wall_s"], r["error"])):
        if r["error"] < best:
            r["pareto"] = True
            best = r["error"]


def loglog_interpolate(xs, ys, x) -> tuple[float, bool]:
    """y(x) by linear interpolation of log y in log x; extends the end segments (flag True) outside."""
    lx, ly = np.log(np.asarray(xs, float)), np.log(np.asarray(ys, float))
    order = np.argsort(lx)
    lx, ly = lx[order], ly[order]
    t = math.log(x)
    if len(lx) == 1:
        return float(ys[0]), True
    if t < lx[0]:
        i, extrapolated = 0, True
    elif t > lx[-1]:
        i, extrapolated = len(lx) - 2, True
    else:
        i, extrapolated = min(int(np.searchsorted(lx, t, side="right")) - 1, len(lx) - 2), False
    slope = (ly[i + 1] - ly[i]) / (lx[i + 1] - lx[i]) if lx[i + 1] != lx[i] else 0.0
    return float(math.exp(ly[i] + slope * (t - lx[i]))), extrapolated


def sod_equal_time(rows: list[dict]) -> tuple[list[dict], str]:
    """Per preset point: the default's L1 at the same wall time and the ratio default / preset."""
    ok = [r for r in rows if r["problem"] == "sod" and r.get("status") == "ok"]
    base = sorted((r for r in ok if r["variant"] == DEFAULT), key=lambda r: r["wall_s"])
    if len(base) < 2:
        return [], "Sod equal-time comparison: not enough default points."
    comparisons = []
    for r in ok:
        if r["variant"] not in PRESET_NAMES:
            continue
        e_default, extrapolated = loglog_interpolate([b["wall_s"] for b in base], [b["error"] for b in base],
                                                     r["wall_s"])
        comparisons.append({"preset": r["variant"], "resolution": r["resolution"], "wall_s": r["wall_s"],
                            "l1_preset": r["error"], "l1_default_same_time": e_default,
                            "ratio": e_default / r["error"], "extrapolated": extrapolated})
    if not comparisons:
        return [], "Sod equal-time comparison: no preset points."
    by_preset = {}
    for c in comparisons:
        by_preset.setdefault(c["preset"], []).append(c["ratio"])
    geo = {p: math.exp(np.mean(np.log(v))) for p, v in by_preset.items()}
    best = max(geo, key=geo.get)
    g = geo[best]
    verdict = ("ties with (within 10%)" if abs(math.log(g)) < math.log(1.1) else
               "beats" if g > 1.0 else "does not beat")
    detail = ", ".join(f"{c['ratio']:.2f} at resolution {c['resolution']} ({c['wall_s']:.3g} s"
                       + (", extrapolated" if c["extrapolated"] else "") + ")"
                       for c in comparisons if c["preset"] == best)
    others = ", ".join(f"{p} {v:.2f}" for p, v in sorted(geo.items()) if p != best)
    answer = (f"Sod, equal wall time: the best preset, `{best}`, {verdict} the constant-h M4 default "
              f"(uniform h, cubic spline) in L1(density): L1(default at the same wall time) / L1({best}) = "
              f"{g:.2f} (geometric mean; {detail}). "
              + (f"So {best} is {g:.2f}x as accurate for the same time." if g >= 1 else
                 f"So the default is {1 / g:.2f}x as accurate for the same time.")
              + f" Other presets' ratios: {others}. Ratio > 1 means the preset is more accurate.")
    return comparisons, answer


# ------------------------------------------------------------------------------------------- output
CSV_COLUMNS = ["problem", "variant", "resolution", "kernel", "eta", "h_mode", "switch", "precision", "cfl",
               "device", "device_name", "particles", "steps", "wall_s", "timings", "warmup_s", "error", "l1_density",
               "l1_velocity", "l1_pressure", "shock_radius", "shock_radius_exact", "shock_radius_rel_err",
               "l1_vphi", "pareto", "status", "message"]


def write_csv(rows, path: Path):
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=CSV_COLUMNS, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})


def git_revision() -> str:
    import subprocess

    try:
        rev = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                             timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10).stdout.strip()
        return (rev + ("+dirty" if dirty else "")) or "unknown"
    except Exception:
        return "unknown"


def _fmt(v, spec=".3g"):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return format(v, spec)


def markdown(rows, problems, device_line, answer, comparisons, total_s, quick) -> str:
    lines = [f"# Accuracy vs cost ({'quick' if quick else 'full'} sweep)", "", device_line,
             f"Total benchmark time {total_s:.0f} s. wall s: advance_to(t_end) only, after a 30-step warm-up run "
             "of the same configuration (no compilation, no construction). `*`: Pareto-optimal "
             "(no other point is both faster and at most as wrong).", ""]
    for p in problems:
        prow = [r for r in rows if r["problem"] == p.name]
        prow.sort(key=lambda r: (r.get("wall_s", math.inf) if r.get("status") == "ok" else math.inf))
        extra = list(p.extra_errors)
        lines += [f"## {p.name} (t = {p.t_end:g}; error = {p.error_label})", ""]
        head = ["", "variant", "res", "kernel", "eta", "h mode", "switch", "precision", "CFL", "particles", "steps",
                "wall s", "error"] + extra
        lines.append("| " + " | ".join(head) + " |")
        lines.append("| " + " | ".join(["---"] * 9 + ["---:"] * (len(head) - 9)) + " |")
        for r in prow:
            if r.get("status") != "ok":
                lines.append(f"| | {r['variant']} | {r['resolution']} | {r.get('kernel', '-')} | {r.get('eta', '-')} | "
                             f"{r.get('h_mode', '-')} | {r.get('switch', '-')} | {r.get('precision', '-')} | "
                             f"{r.get('cfl', '-')} | {r.get('particles', '-')} | {r.get('steps', '-')} | "
                             f"FAILED | {r.get('message', '')} |" + " |" * len(extra))
                continue
            cells = ["*" if r["pareto"] else "", r["variant"], str(r["resolution"]), r["kernel"], f"{r['eta']:g}",
                     r["h_mode"], r["switch"], r["precision"], f"{r['cfl']:g}", str(r["particles"]), str(r["steps"]),
                     f"{r['wall_s']:.3g}", f"{r['error']:.4g}"] + [_fmt(r.get(k), ".4g") for k in extra]
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    if comparisons:
        lines += ["## Sod: presets against the constant-h M4 default at equal wall time", "",
                  "| preset | res | wall s | L1 preset | L1 default at same wall time | ratio default/preset |",
                  "| --- | ---: | ---: | ---: | ---: | ---: |"]
        for c in sorted(comparisons, key=lambda c: (c["preset"], c["resolution"])):
            lines.append(f"| {c['preset']} | {c['resolution']} | {c['wall_s']:.3g} | {c['l1_preset']:.4g} | "
                         f"{c['l1_default_same_time']:.4g}{' (extrapolated)' if c['extrapolated'] else ''} | "
                         f"{c['ratio']:.2f} |")
        lines.append("")
    if answer:
        lines += [answer, ""]
    return "\n".join(lines)


def plot(rows, problem: Problem, path: Path, device_line: str) -> bool:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return False
    ok = [r for r in rows if r["problem"] == problem.name and r.get("status") == "ok" and r["error"] > 0]
    if not ok:
        return True
    fig, ax = plt.subplots(figsize=(7.5, 5.0))
    names = list(dict.fromkeys(r["variant"] for r in ok))
    markers = "osD^v<>phX*P"
    for i, name in enumerate(names):
        pts = sorted((r for r in ok if r["variant"] == name), key=lambda r: r["resolution"])
        ax.plot([r["wall_s"] for r in pts], [r["error"] for r in pts], marker=markers[i % len(markers)],
                lw=1.6 if name in (DEFAULT,) + PRESET_NAMES else 0.9, label=name)
        for r in pts:
            ax.annotate(str(r["resolution"]), (r["wall_s"], r["error"]), textcoords="offset points", xytext=(3, 3),
                        fontsize=6, alpha=0.7)
    front = sorted((r for r in ok if r["pareto"]), key=lambda r: r["wall_s"])
    if front:
        xs = [r["wall_s"] for r in front] + [max(r["wall_s"] for r in ok) * 1.3]
        ys = [r["error"] for r in front] + [front[-1]["error"]]
        ax.step(xs, ys, where="post", color="k", ls="--", lw=1.0, label="Pareto front")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("wall time of advance_to(t_end) [s]")
    ax.set_ylabel(problem.error_label)
    ax.set_title(f"{problem.name}, t = {problem.t_end:g} ({device_line})", fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


# ------------------------------------------------------------------------------------------- main
def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", default=None, help="cpu, cuda, cuda:N (default: cuda:0 if present, else cpu)")
    parser.add_argument("--quick", action="store_true", help="fewer variants and resolutions (CPU, ~4 min)")
    parser.add_argument("--problems", default=",".join(PROBLEMS), help="comma-separated: " + ",".join(PROBLEMS))
    parser.add_argument("--out", default="runs/accuracy_vs_cost", help="output directory (created)")
    args = parser.parse_args(argv)

    import warp as wp

    wp.config.quiet = True
    wp.init()
    device = args.device or ("cuda:0" if wp.is_cuda_available() else "cpu")
    names = [n.strip() for n in args.problems.split(",") if n.strip()]
    unknown = [n for n in names if n not in PROBLEMS]
    if unknown:
        parser.error(f"unknown problem(s) {', '.join(unknown)}: choose from {', '.join(PROBLEMS)}")
    problems = [PROBLEMS[n] for n in names]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    dev = wp.get_device(device)
    device_line = f"device {dev} ({dev.name}), Warp {wp.__version__}, git {git_revision()}"
    print(f"accuracy_vs_cost: {device_line}, {'quick' if args.quick else 'full'} sweep, "
          f"problems {', '.join(names)}", flush=True)

    start = time.perf_counter()
    rows = []
    for p in problems:
        res = p.quick if args.quick else p.full
        extra = p.default_extra_quick if args.quick else p.default_extra_full
        for name, overrides in variants(p, args.quick):
            for resolution in res + (extra if name == DEFAULT else []):
                row = run_point(p, name, overrides, resolution, device)
                rows.append(row)
                if row["status"] == "ok":
                    print(f"  {p.name:8s} {name:34s} res {resolution:5d}  N {row['particles']:6d}  "
                          f"steps {row['steps']:6d}  wall {row['wall_s']:8.3f} s  error {row['error']:.4g}", flush=True)
                else:
                    print(f"  {p.name:8s} {name:34s} res {resolution:5d}  FAILED: {row.get('message')}", flush=True)
        mark_pareto([r for r in rows if r["problem"] == p.name])
        write_csv(rows, out / "results.csv")  # after every problem: a run cut short keeps what it measured
    total = time.perf_counter() - start

    comparisons, answer = sod_equal_time(rows) if "sod" in names else ([], "")
    write_csv(rows, out / "results.csv")
    text = markdown(rows, problems, device_line, answer, comparisons, total, args.quick)
    (out / "results.md").write_text(text)
    notes = []
    for p in problems:
        try:
            if not plot(rows, p, out / f"pareto_{p.name}.png", device_line):
                notes.append("matplotlib is not installed: PNG figures skipped (CSV and markdown written).")
                break
        except Exception:
            traceback.print_exc()
            notes.append(f"plot for {p.name} failed (see traceback); CSV and markdown written.")
    for n in notes:
        print(n)
    print(f"wrote {out / 'results.csv'}, {out / 'results.md'} (total {total:.0f} s)\n", flush=True)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
