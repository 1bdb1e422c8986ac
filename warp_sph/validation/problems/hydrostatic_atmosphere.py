"""The hydrostatic atmosphere (config hydrostatic_atmosphere): how still a steady state stays."""

from __future__ import annotations

import numpy as np

from ...analysis.stratified import profile_l1
from .common import Problem, base_result, config_path, log_line, nan_metrics, run_simulation, settings_for

SETTINGS = {
    "hydrostatic_atmosphere": {"default": {"resolutions": (32, 64), "t_end": 4.0},
                               "quick": {"resolutions": (32,), "t_end": 1.0}},
}
"""Default and quick settings (resolutions, and t_end where the problem sets one)."""


def validate_hydrostatic_atmosphere(resolutions=None, device=None, quick: bool = False, configs_dir=None,
                                    t_end: float | None = None, interval: float = 0.25, log=None) -> dict:
    """Hydrostatic atmosphere (config hydrostatic_atmosphere): a steady state. Every `interval` to t_end
    (default 4.0, about 5 sound crossings; quick 1.0): the largest gas speed over the isothermal sound
    speed, and the L1 (relative, profile_l1) of the gas density against the initial SPH density profile;
    at t_end also against the analytic rho0 exp(-y/H)."""
    problem = "hydrostatic_atmosphere"
    settings = settings_for(SETTINGS, problem, quick)
    resolutions = tuple(resolutions or settings["resolutions"])
    t_stop = settings["t_end"] if t_end is None else t_end
    config = config_path(problem, configs_dir)
    count = max(1, int(round(t_stop / interval)))
    checkpoints = [t_stop * k / count for k in range(count + 1)]
    columns = [["max_speed", "max |v| / c", ".2e"], ["l1_density", "max L1 rho vs t=0", ".2e"],
               ["l1_density_exact", "L1 rho vs exact", ".2e"], ["walls_still", "walls still", ""],
               ["finite", "finite", ""]]
    result = base_result(problem, "hydrostatic_atmosphere", config, device, t_stop,
                          "columns per unit width (rows follow the profile)",
                          {"max_speed": "max over the checkpoints and gas particles of |v| / c (isothermal c)",
                           "l1_density": "max over the checkpoints of mean_i |rho_i - rho_0(y_i)| / rho_0(y_i), "
                                         "rho_0: the initial SPH density interpolated in y",
                           "l1_density_exact": "the same at t_end against rho0 exp(-y/H)"}, columns)
    series = {}
    for n in resolutions:
        log_line(log, f"  {problem}: resolution {n}")
        state = {}
        times, speeds = [], []

        def sample(sim):
            frozen = sim.get("frozen").astype(bool)
            y, rho = sim.get("position")[:, -1], sim.get("density")
            if not state:
                state.update(frozen=frozen, y0=y[~frozen], rho0=rho[~frozen], walls=sim.get("position")[frozen],
                             l1=0.0)
            v = sim.get("velocity")[~frozen]
            times.append(float(sim.time))
            speeds.append(float(np.max(np.linalg.norm(v, axis=1))) / sim.scene.info["sound_speed"])
            state["l1"] = max(state["l1"], profile_l1(y[~frozen], rho[~frozen], state["y0"], state["rho0"]))
            state["exact"] = profile_l1(y[~frozen], rho[~frozen], y[~frozen],
                                        sim.scene.info["profile"]["density"](y[~frozen]))
            state["walls_still"] = bool(np.array_equal(sim.get("position")[frozen], state["walls"]))

        sim, record = run_simulation(config, [f"scene.resolution={n}", f"time.t_end={t_stop}"], device, checkpoints,
                           on_checkpoint=sample)
        record.update(resolution=n, times=times, speeds=speeds)
        if record["finite"] and state:
            record.update(max_speed=max(speeds), l1_density=state["l1"], l1_density_exact=state["exact"],
                          walls_still=state["walls_still"])
        nan_metrics(record, ("max_speed", "l1_density", "l1_density_exact"))
        series[n] = (np.array(times), np.array(speeds))
        result["runs"].append(record)
    result["plot"] = {"series": series}
    return result


def figure(plt, result: dict):
    """The residual motion max |v| / c of the gas against time, log axis."""
    plot = result["plot"]
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for n, (t, v) in plot["series"].items():
        if len(t):
            ax.semilogy(t, np.maximum(v, 1e-12), "o-", ms=3, label=f"N={n}")
    ax.set_xlabel("t")
    ax.set_ylabel("max |v| / c of the gas")
    ax.legend()
    ax.set_title("hydrostatic atmosphere: residual motion")
    return fig


PROBLEM = Problem(kind="hydrostatic_atmosphere", runs={"hydrostatic_atmosphere": validate_hydrostatic_atmosphere},
                  figure=figure, settings=SETTINGS)
