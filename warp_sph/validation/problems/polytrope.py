"""The Lane-Emden n = 1 polytrope (config polytrope): how the density profile holds without damping."""

from __future__ import annotations

import math

import numpy as np

from ...analysis.self_gravity import LaneEmden1, polytrope_density_error
from ...config import load_config
from ..metrics import radial_distance
from .common import Problem, base_result, config_path, log_line, nan_metrics, run_simulation, settings_for

SETTINGS = {
    # t_end in dynamical times 1/sqrt(G rho_mean) (2.047 for M = R = G = 1).
    "polytrope": {"default": {"resolutions": (12, 16, 20), "t_end_dynamical": 3.0, "interval_dynamical": 0.125},
                  "quick": {"resolutions": (10, 12), "t_end_dynamical": 1.0, "interval_dynamical": 0.25}},
}
"""Default and quick settings (resolutions, and t_end where the problem sets one)."""


def validate_polytrope(resolutions=None, device=None, quick: bool = False, configs_dir=None,
                       t_end: float | None = None, log=None, t_end_dynamical: float | None = None) -> dict:
    """Lane-Emden n = 1 polytrope (config polytrope), no damping: the binned relative L1 density
    error (polytrope_density_error, r < 0.8 R, resolution / 2 bins) every 1/8 dynamical time
    (quick: 1/4) up to t_end (default 3 t_dyn, quick 1 t_dyn; t_dyn = 1 / sqrt(G rho_mean)), or
    t_end_dynamical dynamical times.

    Per run: the error at t = 0 (kernel smoothing of the start), at t_end and its maximum over the
    run; the central density (innermost bin) over rho_c at t_end; the mass fraction beyond R and the
    total-energy drift at t_end.
    """
    problem = "polytrope"
    settings = settings_for(SETTINGS, problem, quick)
    resolutions = tuple(resolutions or settings["resolutions"])
    config = config_path(problem, configs_dir)
    base = load_config(config)
    gravity = base.physics.gravity
    profile = LaneEmden1(base.scene.mass, base.scene.radius, 1.0 if gravity is None else gravity.G)
    t_dyn = profile.dynamical_time
    if t_end is None:
        t_end = (settings["t_end_dynamical"] if t_end_dynamical is None else t_end_dynamical) * t_dyn
    t_stop = t_end
    step = settings["interval_dynamical"] * t_dyn
    count = int(math.floor(t_stop / step + 1e-9))
    checkpoints = [k * step for k in range(count + 1)]
    if checkpoints[-1] < t_stop * (1 - 1e-12):
        checkpoints.append(t_stop)
    columns = [["l1_start", "L1 rel (t=0)", ".4f"], ["l1_end", "L1 rel (t_end)", ".4f"],
               ["l1_max", "max L1 rel", ".4f"], ["central_density_ratio", "rho(bin 0)/rho_c", ".3f"],
               ["mass_outside", "mass beyond R", ".4f"], ["energy_drift_end", "dE/|E0|", "+.2e"],
               ["finite", "finite", ""]]
    result = base_result(
        problem, "polytrope", config, device, t_stop,
        "lattice points across the diameter of the stretched sphere (N ~ (pi/6) resolution^3)",
        {"l1": "sum_k |<rho>_k - <rho_exact>_k| / sum_k <rho_exact>_k over equal-width radial bins of the "
               "particles with r < 0.8 R (resolution / 2 bins; the exact density averaged over the same "
               "particles)",
         "t_dyn": f"1 / sqrt(G rho_mean) = {t_dyn:.4f}; t_end = {t_stop / t_dyn:.2f} t_dyn",
         "central_density_ratio": "mean SPH density of the innermost bin over its mean exact density",
         "damping": "none: the particles start unrelaxed (stretched lattice) and evolve freely"},
        columns)
    result["dynamical_time"] = t_dyn
    series = {}
    best = None
    for n in resolutions:
        overrides = [f"scene.resolution={n}", f"time.t_end={t_stop}"]
        log_line(log, f"  {problem}: resolution {n}")
        bins = max(4, n // 2)
        times, errors, first = [], [], []

        def sample(sim):
            r = radial_distance(sim.get("position"), np.zeros(3))
            error, centres, sph, exact, _ = polytrope_density_error(r, sim.get("density"), profile, bins)
            times.append(float(sim.time))
            errors.append(error)
            if not first:
                first.append((sph, sim.totals()["total_energy"]))

        sim, record = run_simulation(config, overrides, device, checkpoints, on_checkpoint=sample)
        record.update(resolution=n, times=times, l1_series=errors, bins=bins,
                      l1_start=errors[0] if errors else math.nan)
        if record["finite"] and errors:
            r = radial_distance(sim.get("position"), np.zeros(3))
            rho = sim.get("density")
            error, centres, sph, exact, _ = polytrope_density_error(r, rho, profile, bins)
            e_start, e_end = first[0][1], sim.totals()["total_energy"]
            masses = sim.get("mass")
            record.update(l1_end=error, l1_max=float(np.nanmax(errors)),
                          central_density_ratio=float(sph[0] / exact[0]),
                          mass_outside=float(np.sum(masses[r > profile.radius]) / np.sum(masses)),
                          total_energy_start=e_start, total_energy_end=e_end,
                          energy_drift_end=(e_end - e_start) / abs(e_start))
            best = (n, r, rho, centres, sph, first[0][0])
        nan_metrics(record, ("l1_end", "l1_max", "central_density_ratio", "mass_outside", "energy_drift_end"))
        series[n] = (np.array(times) / t_dyn, np.array(errors))
        result["runs"].append(record)
    if best is not None:
        n, r, rho, centres, sph, sph0 = best
        re = np.linspace(0.0, profile.radius, 501)
        result["plot"] = {"resolution": n, "time": t_stop, "r": r, "density": rho, "r_bins": centres,
                          "density_bins": sph, "density_bins_start": sph0, "r_exact": re,
                          "density_exact": profile.density(re), "series": series, "dynamical_time": t_dyn}
    return result


def figure(plt, result: dict):
    """Density against r at t_end (and binned at t = 0) over Lane-Emden n = 1, and the error against time."""
    plot = result["plot"]
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(13, 4.5))
    ax.plot(plot["r"], plot["density"], ".", ms=2, color="0.5", alpha=0.6, label="particles (t_end)")
    if plot.get("density_bins_start") is not None:
        ax.plot(plot["r_bins"], plot["density_bins_start"], "s--", ms=3, color="C1", lw=0.8,
                label="binned SPH, t = 0")
    ax.plot(plot["r_bins"], plot["density_bins"], "o-", ms=3, color="C0",
            label=f"binned SPH, resolution {plot['resolution']}")
    ax.plot(plot["r_exact"], plot["density_exact"], "k-", lw=1, label="Lane-Emden n = 1")
    ax.set_xlabel("r")
    ax.set_ylabel("density")
    ax.legend()
    ax.set_title(f"polytrope at t = {plot['time']:.3g} = {plot['time'] / plot['dynamical_time']:.2f} t_dyn")
    for n, (t, err) in plot["series"].items():
        if len(t):
            bx.plot(t, err, "o-", ms=3, label=f"resolution {n}")
    bx.set_xlabel("t / t_dyn")
    bx.set_ylabel("binned relative L1 density error (r < 0.8 R)")
    bx.set_ylim(bottom=0.0)
    bx.legend()
    bx.set_title("density error against time (no damping)")
    return fig


PROBLEM = Problem(kind="polytrope", runs={"polytrope": validate_polytrope},
                  figure=figure, settings=SETTINGS)
