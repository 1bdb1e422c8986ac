"""The Evrard (1988) collapse (config evrard): the energies against a converged 1D reference."""

from __future__ import annotations

import numpy as np

from ...analysis.self_gravity import EVRARD_LITERATURE, energy_extrema, evrard_potential_energy, evrard_reference_1d
from .common import Problem, base_result, config_path, log_line, nan_metrics, run_simulation, settings_for

SETTINGS = {
    # Lattice points across the diameter (12, 16, 20 -> 899, 2144, 4185 particles). The quick end time
    # 1.4 still covers the bounce (E_pot minimum at t = 1.05 in the 1D reference, 1.23 at N = 899).
    "evrard": {"default": {"resolutions": (12, 16, 20), "t_end": 3.0, "interval": 0.025},
               "quick": {"resolutions": (10, 12), "t_end": 1.4, "interval": 0.05}},
}
"""Default and quick settings (resolutions, and t_end where the problem sets one)."""

EVRARD_REFERENCE_SHELLS = 800


def validate_evrard(resolutions=None, device=None, quick: bool = False, configs_dir=None, t_end: float | None = None,
                    interval: float | None = None, log=None, overrides=()) -> dict:
    """Evrard (1988) collapse (config evrard): kinetic, thermal, potential and total energy every
    `interval` (default 0.025, quick 0.05) from 0 to t_end (default 3, quick 1.4).

    Per run: E_pot(0) against the analytic -2/3 G M^2 / R; the E_pot minimum and the E_kin, E_th
    maxima with their times, each also relative to the converged 1D Lagrangian reference
    (evrard_reference_1d, 800 shells, same sampling); the total-energy drift max_t |E(t) - E(0)| / |E(0)|.
    """
    problem = "evrard"
    settings = settings_for(SETTINGS, problem, quick)
    resolutions = tuple(resolutions or settings["resolutions"])
    t_stop = settings["t_end"] if t_end is None else t_end
    step = settings["interval"] if interval is None else interval
    config = config_path(problem, configs_dir)
    count = int(round(t_stop / step))
    checkpoints = [round(k * step, 12) for k in range(count + 1)]
    if checkpoints[-1] < t_stop:
        checkpoints.append(t_stop)
    reference = evrard_reference_1d(EVRARD_REFERENCE_SHELLS, t_end=t_stop, sample_interval=step)
    ref = energy_extrema(reference)
    columns = [["potential_energy_start_rel_error", "W(0) vs -2/3", "+.4f"],
               ["potential_energy_min", "W min", ".3f"], ["potential_energy_min_time", "t(W min)", ".3f"],
               ["potential_energy_min_rel_ref", "W min vs 1D", "+.3f"],
               ["thermal_energy_max", "U max", ".3f"], ["thermal_energy_max_time", "t(U max)", ".3f"],
               ["thermal_energy_max_rel_ref", "U max vs 1D", "+.3f"],
               ["kinetic_energy_max", "K max", ".3f"], ["kinetic_energy_max_time", "t(K max)", ".3f"],
               ["kinetic_energy_max_rel_ref", "K max vs 1D", "+.3f"],
               ["energy_drift_max", "max |dE|/|E0|", ".2e"], ["finite", "finite", ""]]
    result = base_result(
        problem, "evrard", config, device, t_stop,
        "lattice points across the diameter of the stretched sphere (N ~ (pi/6) resolution^3)",
        {"energies": "sim.totals() every " f"{step:g}: kinetic K, thermal U, potential W (self-gravity, softened "
                     "as configured), total E = K + U + W",
         "W(0) vs -2/3": "W(0) / (-(2/3) G M^2 / R) - 1: discreteness and softening of the initial sphere",
         "vs 1D": f"relative to the spherically symmetric Lagrangian reference (evrard_reference_1d, "
                  f"{EVRARD_REFERENCE_SHELLS} shells): W min {ref['potential_energy_min']:.3f} at t = "
                  f"{ref['potential_energy_min_time']:.2f}, U max {ref['thermal_energy_max']:.3f} at t = "
                  f"{ref['thermal_energy_max_time']:.2f}, K max {ref['kinetic_energy_max']:.3f} at t = "
                  f"{ref['kinetic_energy_max_time']:.2f}",
         "literature": EVRARD_LITERATURE["source"] + " Quoted: W min ~ -2.9 near t ~ 1.1, U max ~ 1.5, "
                       "K max ~ 1.0-1.1 near t ~ 1.0, energy conserved within 1 %.",
         "energy_drift_max": "max over the samples of |E(t) - E(0)| / |E(0)|"},
        columns)
    result["reference"] = {key: ref[key] for key in ref if not key.startswith("energy_drift")}
    result["overrides"] = list(overrides)
    series = {}
    for n in resolutions:
        run_overrides = [f"scene.resolution={n}", f"time.t_end={t_stop}"] + list(overrides)
        log_line(log, f"  {problem}: resolution {n}")
        rows = []

        def sample(sim):
            e = sim.totals()
            rows.append((float(sim.time), e["kinetic_energy"], e["thermal_energy"], e["potential_energy"],
                         e["total_energy"]))

        sim, record = run_simulation(config, run_overrides, device, checkpoints, on_checkpoint=sample)
        s = sim.scene.config.scene
        G = sim.scene.info["G"]
        data = np.array(rows, dtype=float).reshape(-1, 5)
        history = {key: data[:, k] for k, key in enumerate(("time", "kinetic", "thermal", "potential", "total"))}
        record.update(resolution=n, times=history["time"].tolist(), kinetic=history["kinetic"].tolist(),
                      thermal=history["thermal"].tolist(), potential=history["potential"].tolist(),
                      total=history["total"].tolist())
        if len(rows):
            record["potential_energy_start"] = float(history["potential"][0])
            record["potential_energy_start_rel_error"] = float(
                history["potential"][0] / evrard_potential_energy(s.mass, s.radius, G) - 1.0)
            record["total_energy_start"] = float(history["total"][0])
        if record["finite"] and len(rows) > 1:
            extrema = energy_extrema(history)
            record.update(extrema)
            for key in ("potential_energy_min", "thermal_energy_max", "kinetic_energy_max"):
                record[f"{key}_rel_ref"] = extrema[key] / ref[key] - 1.0
        nan_metrics(record, ("potential_energy_start_rel_error", "potential_energy_min", "potential_energy_min_time",
                              "potential_energy_min_rel_ref", "thermal_energy_max", "thermal_energy_max_time",
                              "thermal_energy_max_rel_ref", "kinetic_energy_max", "kinetic_energy_max_time",
                              "kinetic_energy_max_rel_ref", "energy_drift_max", "energy_drift_end"))
        series[n] = (int(sim.state.particle_count), history)
        result["runs"].append(record)
    result["plot"] = {"series": series, "reference": reference, "literature": EVRARD_LITERATURE}
    return result


def evrard_energy_figure(plt, plot: dict):
    """Energies against time of the Evrard runs in `plot` ({"series": {resolution: (N, history)},
    "reference": 1D history, "literature": values}): one line style per resolution."""
    fig, ax = plt.subplots(figsize=(8, 5.5))
    colours = {"kinetic": "C0", "thermal": "C3", "potential": "C2", "total": "k"}
    styles = ["-", "--", ":", "-."]
    series = plot["series"]
    for k, (n, (count, history)) in enumerate(sorted(series.items(), key=lambda item: -item[0])):
        ls = styles[k % len(styles)]
        for key, colour in colours.items():
            if len(history["time"]):
                ax.plot(history["time"], history[key], ls, color=colour, lw=1.4 if k == 0 else 0.9,
                        label=f"{key}, N = {count}" if k == 0 else (f"N = {count}" if key == "total" else None))
    ref = plot.get("reference")
    if ref is not None:
        for key, colour in colours.items():
            ax.plot(ref["time"], ref[key], color=colour, lw=3, alpha=0.25,
                    label=f"1D Lagrangian reference ({ref['shells']} shells)" if key == "total" else None)
    lit = plot.get("literature")
    if lit is not None:
        ax.plot([lit["potential_energy_min_time"]], [lit["potential_energy_min"]], "x", color="C2", ms=8, mew=2)
        ax.plot([lit["kinetic_energy_max_time"]], [max(lit["kinetic_energy_max"])], "x", color="C0", ms=8, mew=2,
                label="published values (approx.; docs/references.md)")
        ax.axhline(lit["thermal_energy_max"], color="C3", lw=0.6, ls=":")
    ax.axhline(0.0, color="0.8", lw=0.5)
    ax.set_xlabel("t")
    ax.set_ylabel("energy (G M^2 / R)")
    ax.legend(fontsize=8, ncol=2)
    ax.set_title("Evrard collapse: kinetic, thermal, potential and total energy")
    return fig


def figure(plt, result: dict):
    return evrard_energy_figure(plt, result["plot"])


PROBLEM = Problem(kind="evrard", runs={"evrard": validate_evrard},
                  figure=figure, settings=SETTINGS)
