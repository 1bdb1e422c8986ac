"""Rayleigh-Taylor (config rayleigh_taylor, eigenmode seed): growth rate against linear theory."""

from __future__ import annotations

import math

import numpy as np

from ...analysis.stratified import fit_cosh_growth_rate, rt_interface_extent, rt_linear_growth_rate, rt_mode_amplitude
from .common import Problem, base_result, config_path, log_line, nan_metrics, run_simulation, settings_for

SETTINGS = {
    "rayleigh_taylor": {"default": {"resolutions": (48, 64, 96), "t_end": 2.0},
                        "quick": {"resolutions": (48,), "t_end": 1.5}},
}
"""Default and quick settings (resolutions, and t_end where the problem sets one)."""


def validate_rayleigh_taylor(resolutions=None, device=None, quick: bool = False, configs_dir=None,
                             t_end: float | None = None, interval: float = 0.1, log=None) -> dict:
    """Rayleigh-Taylor (config rayleigh_taylor, with scene.seed = "eigenmode"): the mode amplitude M
    (rt_mode_amplitude) every `interval` to t_end (default 2.0, quick 1.5), its growth rate from the
    fit M0 cosh(sigma t) (fit_cosh_growth_rate), and the linear theory of the config's smoothed
    profile (rt_linear_growth_rate, incompressible) and of a sharp interface; bubble and spike
    (rt_interface_extent) at t_end."""
    problem = "rayleigh_taylor"
    settings = settings_for(SETTINGS, problem, quick)
    resolutions = tuple(resolutions or settings["resolutions"])
    t_stop = settings["t_end"] if t_end is None else t_end
    config = config_path(problem, configs_dir)
    count = max(2, int(round(t_stop / interval)))
    checkpoints = [t_stop * k / count for k in range(count + 1)]
    columns = [["amplitude_start", "M(0)", ".3e"], ["amplitude_end", "M(t_end)", ".3e"],
               ["growth_rate", "sigma (cosh fit)", ".3f"], ["theory", "sigma theory", ".3f"],
               ["ratio", "sigma / theory", ".2f"], ["bubble", "bubble", ".3f"], ["spike", "spike", ".3f"],
               ["finite", "finite", ""]]
    result = base_result(problem, "rayleigh_taylor", config, device, t_stop,
                          "particles per unit length in the light gas",
                          {"amplitude": "rt_mode_amplitude of v_y at the interface, weights m/rho exp(-k|y - y_i|)",
                           "growth_rate": "least-squares fit ln M = ln M0 + ln cosh(sigma t) over the run",
                           "theory": "incompressible linear growth rate of the smoothed density profile "
                                     "(warp_sph.analysis.stratified.rt_linear_growth_rate)",
                           "bubble/spike": "99th percentile of how far light gas rose above / heavy gas fell below "
                                           "the interface at t_end"}, columns)
    series = {}
    for n in resolutions:
        log_line(log, f"  {problem}: resolution {n}")
        times, amplitudes, extent = [], [], {}

        def sample(sim):
            info = sim.scene.info
            frozen = sim.get("frozen").astype(bool)
            x, v = sim.get("position"), sim.get("velocity")
            times.append(float(sim.time))
            amplitudes.append(rt_mode_amplitude(x, v[:, 1], sim.get("mass") / sim.get("density"),
                                                info["wavenumber"], info["interface"], mask=~frozen))
            extent["value"] = rt_interface_extent(x[~frozen], info["light_particles"][~frozen], info["interface"])

        overrides = [f"scene.resolution={n}", f"time.t_end={t_stop}", "scene.seed=eigenmode"]
        sim, record = run_simulation(config, overrides, device, checkpoints, on_checkpoint=sample)
        info = sim.scene.info
        theory = rt_linear_growth_rate(info["profile"]["density"], info["wavenumber"], info["g0"],
                                       *info["gas_column"])
        record.update(resolution=n, times=times, amplitudes=amplitudes, theory=theory,
                      sharp_theory=info["sharp_growth_rate"],
                      amplitude_start=amplitudes[0] if amplitudes else math.nan)
        if record["finite"] and len(amplitudes) >= 3:
            sigma = fit_cosh_growth_rate(times, amplitudes)
            record.update(amplitude_end=amplitudes[-1], growth_rate=sigma,
                          ratio=sigma / theory if theory > 0 else math.nan,
                          bubble=extent["value"][0], spike=extent["value"][1])
        nan_metrics(record, ("amplitude_end", "growth_rate", "ratio", "bubble", "spike"))
        series[n] = (np.array(times), np.array(amplitudes), record["growth_rate"])
        result["runs"].append(record)
        result["summary"] = {"theory": theory, "sharp_theory": info["sharp_growth_rate"]}
    result["plot"] = {"series": series, "theory": result["summary"].get("theory", math.nan)}
    return result


def figure(plt, result: dict):
    """The mode amplitude of each resolution with its cosh fit, and the linear theory."""
    plot = result["plot"]
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for i, (n, (t, m, sigma)) in enumerate(plot["series"].items()):
        if len(t):
            ax.semilogy(t, m, "o", ms=3, color=f"C{i}", label=f"N={n}")
            if np.isfinite(sigma):
                ax.semilogy(t, m[0] * np.cosh(sigma * t), "-", lw=0.8, color=f"C{i}",
                            label=f"fit sigma = {sigma:.3f}")
    theory = plot.get("theory", float("nan"))
    if np.isfinite(theory) and plot["series"]:
        t, m, _ = next(iter(plot["series"].values()))
        if len(t):
            ax.semilogy(t, m[0] * np.cosh(theory * t), "k--", lw=1, label=f"linear theory {theory:.3f}")
    ax.set_xlabel("t")
    ax.set_ylabel("mode amplitude M")
    ax.legend(fontsize="small")
    ax.set_title("Rayleigh-Taylor mode amplitude (eigenmode seed)")
    return fig


PROBLEM = Problem(kind="rayleigh_taylor", runs={"rayleigh_taylor": validate_rayleigh_taylor},
                  figure=figure, settings=SETTINGS)
