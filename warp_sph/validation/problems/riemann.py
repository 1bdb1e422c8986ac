"""Shock tubes (riemann_1d configs sod, toro_1 .. toro_5) against the exact Riemann solution."""

from __future__ import annotations

from functools import partial

import numpy as np

from ..metrics import l1_error
from .common import (
    Problem,
    add_orders,
    base_result,
    config_path,
    config_t_end,
    log_line,
    nan_metrics,
    resolution_overrides,
    run_simulation,
    settings_for,
)

SETTINGS = {
    "riemann": {"default": {"resolutions": (200, 400, 800)}, "quick": {"resolutions": (100, 200)}},
}
"""Default and quick settings (resolutions, and t_end where the problem sets one)."""

RIEMANN_PROBLEMS = ("sod", "toro_1", "toro_2", "toro_3", "toro_4", "toro_5")
RIEMANN_WINDOW = (0.1, 0.9)


def validate_riemann(problem: str = "sod", resolutions=None, device=None, quick: bool = False, configs_dir=None,
                     t_end: float | None = None, log=None) -> dict:
    """Shock tube `problem` (a riemann_1d config: sod, toro_1..toro_5) against the exact solution.

    L1 of density, velocity, pressure over the live particles with 0.1 <= x <= 0.9 at the config's
    t_end; orders between consecutive resolutions; min density / pressure of the live (non-frozen)
    particles (positivity).
    """
    settings = settings_for(SETTINGS, "riemann", quick)
    resolutions = tuple(resolutions or settings["resolutions"])
    config = config_path(problem, configs_dir)
    keys = ("l1_density", "l1_velocity", "l1_pressure")
    columns = [["l1_density", "L1 rho", ".3e"], ["order_l1_density", "order rho", ".2f"],
               ["l1_velocity", "L1 u", ".3e"], ["order_l1_velocity", "order u", ".2f"],
               ["l1_pressure", "L1 P", ".3e"], ["order_l1_pressure", "order P", ".2f"],
               ["min_density", "min rho", ".3g"], ["min_pressure", "min P", ".3g"], ["finite", "finite", ""]]
    result = None
    best = None
    for n in resolutions:
        overrides = resolution_overrides(n, t_end)
        log_line(log, f"  {problem}: resolution {n}")
        t_stop = config_t_end(config, overrides)
        if result is None:
            result = base_result(problem, "riemann", config, device, t_stop,
                                  "particles per unit length in the left state",
                                  {"l1": f"over the live particles with {RIEMANN_WINDOW[0]} <= x <= "
                                         f"{RIEMANN_WINDOW[1]} at t_end",
                                   "min_density/min_pressure": "minimum over the live (non-frozen) particles"},
                                  columns)
        sim, record = run_simulation(config, overrides, device, [t_stop])
        record["resolution"] = n
        if record["finite"]:
            x = sim.get("position")[:, 0]
            rho, u, p = sim.get("density"), sim.get("velocity")[:, 0], sim.get("pressure")
            live = ~sim.get("frozen").astype(bool) if sim.layout.has("frozen") else np.ones(len(x), bool)
            window = live & (x >= RIEMANN_WINDOW[0]) & (x <= RIEMANN_WINDOW[1])
            rho_e, u_e, p_e = sim.scene.exact_solution.sample(x, sim.time)
            record.update(
                measured=int(window.sum()),
                l1_density=l1_error(rho, rho_e, window),
                l1_velocity=l1_error(u, u_e, window),
                l1_pressure=l1_error(p, p_e, window),
                min_density=float(rho[live].min()),
                min_pressure=float(p[live].min()),
            )
            best = (sim, x[live], rho[live], u[live], p[live])
        nan_metrics(record, keys + ("min_density", "min_pressure"))
        result["runs"].append(record)
    add_orders(result["runs"], keys)
    if best is not None:
        sim, x, rho, u, p = best
        lo, hi = sim.scene.info.get("live_domain", (0.0, 1.0))
        xe = np.linspace(min(lo, float(x.min())), max(hi, float(x.max())), 2001)
        rho_e, u_e, p_e = sim.scene.exact_solution.sample(xe, sim.time)
        order = np.argsort(x)
        result["plot"] = {"resolution": sim.scene.config.scene.resolution, "time": sim.time,
                          "x": x[order], "density": rho[order], "velocity": u[order], "pressure": p[order],
                          "x_exact": xe, "density_exact": rho_e, "velocity_exact": u_e, "pressure_exact": p_e,
                          "window": RIEMANN_WINDOW}
    return result


def figure(plt, result: dict):
    """Density, velocity and pressure against x over the exact solution; dotted: the L1 window."""
    plot = result["plot"]
    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    for ax, field, label in zip(axes, ("density", "velocity", "pressure"), ("density", "velocity", "pressure")):
        ax.plot(plot["x_exact"], plot[f"{field}_exact"], "k-", lw=1, label="exact")
        ax.plot(plot["x"], plot[field], ".", ms=3, color="C0", label=f"SPH N={plot['resolution']}")
        for edge in plot["window"]:
            ax.axvline(edge, color="0.7", lw=0.8, ls=":")
        ax.set_xlabel("x")
        ax.set_ylabel(label)
    axes[0].legend()
    fig.suptitle(f"{result['problem']} at t = {plot['time']:g} (dotted: L1 window)")
    return fig


PROBLEM = Problem(kind="riemann", runs={name: partial(validate_riemann, name) for name in RIEMANN_PROBLEMS},
                  figure=figure, settings=SETTINGS)
