"""The Evrard collapse: kinetic, thermal, potential and total energy against time, over the converged 1D
reference of warp_sph.analysis.self_gravity.evrard_reference_1d (a spherically symmetric Lagrangian
solver, the role of the 1D PPM runs of Steinmetz & Mueller 1993).

The run's energies come from statistics.csv (the statistics log, output.log_interval) where the run has
one, else from totals.csv (one row per snapshot). The reference is computed for M = R = G = 1 with the
run's u (in units of G M / R) and gamma, and scaled by G M^2 / R in energy and sqrt(R^3 / (G M)) in time.
"""

from __future__ import annotations

import math

import numpy as np

from .common import PlotError, RunData, as_run_data, new_figure

EVRARD_SIZE = (7.0, 5.0)
REFERENCE_SHELLS = 800
"""Shells of the 1D reference: converged to 0.3 % in W_min (analysis.self_gravity.evrard_reference_1d)."""
ENERGIES = (("kinetic_energy", "kinetic", "kinetic $E_{kin}$", "tab:red"),
            ("thermal_energy", "thermal", "thermal $E_{th}$", "tab:orange"),
            ("potential_energy", "potential", "potential $E_{pot}$", "tab:blue"),
            ("total_energy", "total", "total $E$", "black"))
"""(column of the run, key of the reference, label, colour)."""


def evrard_energies(run: RunData, shells: int = REFERENCE_SHELLS) -> dict:
    """``{"source": "statistics.csv" or "totals.csv", "time", "run": {column: (n,)}, "reference_time",
    "reference": {column: (m,)}, "shells", "units": (energy unit, time unit)}``; PlotError without
    energies or for a run that is not an evrard one."""
    from ..analysis.self_gravity import evrard_reference_1d

    config = run.config
    if config is None or config.scene_type != "evrard":
        raise PlotError(f"{run.name}: the Evrard energies need an evrard run's config.toml")
    source, columns = "statistics.csv", run.statistics()
    if columns is None or "potential_energy" not in columns:
        source, columns = "totals.csv", run.totals()
    if columns is None or "potential_energy" not in columns:
        raise PlotError(f"{run.name}: no energies to draw (neither statistics.csv nor totals.csv has potential_energy)")
    s = config.scene
    G = config.physics.gravity.G
    energy_unit = G * s.mass**2 / s.radius
    time_unit = math.sqrt(s.radius**3 / (G * s.mass))
    t = columns["time"]
    span = max(float(t[-1]) / time_unit, 0.01)
    reference = evrard_reference_1d(shells=shells, t_end=span, sample_interval=min(0.01, span / 50.0),
                                    internal_energy=s.internal_energy, gamma=config.eos.gamma)
    return {"source": source, "time": t, "run": {column: columns[column] for column, *_ in ENERGIES},
            "reference_time": reference["time"] * time_unit,
            "reference": {column: reference[key] * energy_unit for column, key, *_ in ENERGIES},
            "shells": shells, "units": (energy_unit, time_unit)}


def draw_evrard_energies(fig, run: RunData, data: dict | None = None) -> dict:
    """The run's energies (lines with dots) over the 1D reference (the same colours, dashed, gid
    ``"reference_<column>"``), with the deepest potential energy of each in the title."""
    data = data or evrard_energies(run)
    fig.clf()
    ax = fig.add_subplot()
    for column, _, label, colour in ENERGIES:
        (line,) = ax.plot(data["time"], data["run"][column], ".-", ms=3, lw=1.2, color=colour, label=f"{label}, SPH")
        line.set_gid(f"run_{column}")
        (ref,) = ax.plot(data["reference_time"], data["reference"][column], "--", lw=1.0, color=colour,
                         label=f"{label}, 1D reference")
        ref.set_gid(f"reference_{column}")
    ax.axhline(0.0, color="0.6", lw=0.6)
    ax.set_xlabel("time")
    ax.set_ylabel("energy")
    ax.grid(alpha=0.3)
    ax.legend(fontsize="x-small", loc="best", ncol=2)
    w_run = float(np.min(data["run"]["potential_energy"]))
    w_ref = float(np.min(data["reference"]["potential_energy"]))
    fig.suptitle(f"{run.name}: Evrard collapse energies ({data['source']}) against the 1D reference "
                 f"({data['shells']} shells)\nmin E_pot {w_run:.4g} (reference {w_ref:.4g})", fontsize="medium")
    return data


def evrard_figure(run):
    """A matplotlib Figure of an evrard run's energies against the 1D reference."""
    run = as_run_data(run)
    fig = new_figure(EVRARD_SIZE)
    fig.warp_sph_info = draw_evrard_energies(fig, run)
    return fig
