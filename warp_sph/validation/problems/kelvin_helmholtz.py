"""Kelvin-Helmholtz (config kelvin_helmholtz): the McNally et al. (2012) mode amplitude and its growth rate."""

from __future__ import annotations

import math

import numpy as np

from ...analysis.profiles import fit_growth_rate, kh_mode_amplitude, shear_flow_fluctuation_energy
from .common import Problem, base_result, config_path, log_line, run_simulation, settings_for

SETTINGS = {
    "kelvin_helmholtz": {
        "default": {"resolutions": (64, 128), "t_end": 2.0, "fit_window": (0.25, 0.8)},
        "quick": {"resolutions": (32,), "t_end": 0.5, "fit_window": None},
    },
}
"""Default and quick settings (resolutions, and t_end where the problem sets one)."""


def validate_kelvin_helmholtz(resolutions=None, device=None, quick: bool = False, configs_dir=None,
                              t_end: float | None = None, interval: float = 0.05, fit_window=None, log=None,
                              overrides=(), snapshot_times=()) -> dict:
    """Kelvin-Helmholtz (config kelvin_helmholtz): the McNally et al. (2012) mode amplitude
    (kh_mode_amplitude with volumes = mass / density) every `interval` from 0 to t_end (default 2.0,
    quick 0.5), and its growth rate (fit_growth_rate: slope of ln M) over fit_window (default
    0.25 <= t <= 0.8; quick: the whole run).

    overrides: extra dotted config overrides for every run (e.g. another viscosity switch).
    snapshot_times: sample times at which positions and densities are kept in
    result["plot"]["snapshots"][resolution][t] (for density maps of the roll-up).
    Each run also keeps, at the same times, its thermal energy and the kinetic energy about the mean
    shear flow (shear_flow_fluctuation_energy): heat a scheme turns into noise shows in the pair."""
    problem = "kelvin_helmholtz"
    settings = settings_for(SETTINGS, problem, quick)
    resolutions = tuple(resolutions or settings["resolutions"])
    t_stop = settings["t_end"] if t_end is None else t_end
    window = fit_window if fit_window is not None else settings["fit_window"]
    if window is None:
        window = (0.0, t_stop)
    window = (float(window[0]), float(min(window[1], t_stop)))
    config = config_path(problem, configs_dir)
    count = int(round(t_stop / interval))
    checkpoints = [round(k * interval, 12) for k in range(count + 1)]
    if checkpoints[-1] < t_stop:
        checkpoints.append(t_stop)
    columns = [["amplitude_start", "M(0)", ".3e"], ["amplitude_end", "M(t_end)", ".3e"],
               ["growth_rate", f"growth rate ({window[0]:g}<=t<={window[1]:g})", ".3f"],
               ["finite", "finite", ""]]
    result = base_result(problem, "kelvin_helmholtz", config, device, t_stop,
                          "particles per unit length in the outer gas",
                          {"amplitude": "McNally, Lyra & Passy (2012) mode amplitude M of v_y (wavenumber from the "
                                        "config), particle volumes m/rho",
                           "growth_rate": f"least-squares slope of ln M over {window[0]:g} <= t <= {window[1]:g}"},
                          columns)
    result["fit_window"] = list(window)
    result["overrides"] = list(overrides)
    series, snapshots = {}, {}
    keep = [round(float(t), 12) for t in snapshot_times]
    for n in resolutions:
        run_overrides = [f"scene.resolution={n}", f"time.t_end={t_stop}"] + list(overrides)
        log_line(log, f"  {problem}: resolution {n}")
        times, amplitudes, thermal, fluctuation = [], [], [], []
        kept = snapshots.setdefault(n, {})

        def sample(sim):
            pos = sim.get("position")
            density = sim.get("density")
            velocity = sim.get("velocity")
            mass = sim.get("mass")
            vol = mass / density
            times.append(float(sim.time))
            amplitudes.append(kh_mode_amplitude(pos, velocity[:, 1], vol,
                                                wavenumber=sim.scene.config.scene.wavenumber))
            # The energy budget: heat turned into motion about the shear flow is noise, not the mode.
            thermal.append(sim.totals()["thermal_energy"])
            fluctuation.append(shear_flow_fluctuation_energy(pos, velocity, mass, max(1, n // 2)))
            if round(float(sim.time), 12) in keep:
                kept[float(sim.time)] = (pos.astype(np.float32), density.astype(np.float32))

        times_to_sample = sorted(set(checkpoints) | {t for t in keep if t <= t_stop})
        sim, record = run_simulation(config, run_overrides, device, times_to_sample, on_checkpoint=sample)
        record.update(resolution=n, times=times, amplitudes=amplitudes, thermal_energy=thermal,
                      fluctuation_energy=fluctuation,
                      amplitude_start=amplitudes[0] if amplitudes else math.nan,
                      amplitude_end=amplitudes[-1] if record["finite"] and amplitudes else math.nan)
        try:
            record["growth_rate"] = fit_growth_rate(times, amplitudes, *window) if record["finite"] else math.nan
        except ValueError as exc:
            record["growth_rate"] = math.nan
            record["growth_rate_failure"] = str(exc)
        series[n] = (np.array(times), np.array(amplitudes))
        result["runs"].append(record)
    result["plot"] = {"series": series, "fit_window": window, "snapshots": snapshots}
    return result


def figure(plt, result: dict):
    """The mode amplitude M(t) of each resolution, log axis, with the fit window shaded."""
    plot = result["plot"]
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for n, (t, m) in plot["series"].items():
        if len(t):
            ax.semilogy(t, m, "o-", ms=3, label=f"N={n}")
    lo, hi = plot["fit_window"]
    ax.axvspan(lo, hi, color="0.9", label="fit window")
    ax.set_xlabel("t")
    ax.set_ylabel("mode amplitude M")
    ax.legend()
    ax.set_title("Kelvin-Helmholtz mode amplitude")
    return fig


PROBLEM = Problem(kind="kelvin_helmholtz", runs={"kelvin_helmholtz": validate_kelvin_helmholtz},
                  figure=figure, settings=SETTINGS)
