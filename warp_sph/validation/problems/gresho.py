"""The Gresho-Chan vortex (config gresho): v_phi against the steady initial profile."""

from __future__ import annotations

import numpy as np

from ...analysis.profiles import gresho_azimuthal_velocity
from ..metrics import azimuthal_velocity, l1_error, radial_profile
from .common import Problem, add_orders, base_result, config_path, log_line, nan_metrics, run_simulation, settings_for

SETTINGS = {
    "gresho": {"default": {"resolutions": (32, 64), "t_end": 1.0}, "quick": {"resolutions": (24, 32), "t_end": 0.2}},
}
"""Default and quick settings (resolutions, and t_end where the problem sets one)."""


def validate_gresho(resolutions=None, device=None, quick: bool = False, configs_dir=None, t_end: float | None = None,
                    log=None) -> dict:
    """Gresho-Chan vortex (config gresho): L1 of v_phi against the initial (steady) profile at t_end
    (default 1.0, quick 0.2), over the particles within r < 0.5 of the centre (0.5, 0.5)."""
    problem = "gresho"
    settings = settings_for(SETTINGS, problem, quick)
    resolutions = tuple(resolutions or settings["resolutions"])
    t_stop = settings["t_end"] if t_end is None else t_end
    config = config_path(problem, configs_dir)
    centre = (0.5, 0.5)
    columns = [["l1_vphi", "L1 v_phi (r<0.5)", ".3e"], ["order_l1_vphi", "order", ".2f"],
               ["max_abs_error_vphi", "max abs err v_phi", ".3f"], ["finite", "finite", ""]]
    result = base_result(problem, "gresho", config, device, t_stop, "particles per unit length (lattice)",
                          {"l1": "v_phi about (0.5, 0.5), over the particles with r < 0.5, against the initial "
                                 "profile (the vortex is steady)"}, columns)
    best = None
    for n in resolutions:
        overrides = [f"scene.resolution={n}", f"time.t_end={t_stop}"]
        log_line(log, f"  {problem}: resolution {n}")
        sim, record = run_simulation(config, overrides, device, [t_stop])
        record["resolution"] = n
        if record["finite"]:
            r, vphi = azimuthal_velocity(sim.get("position"), sim.get("velocity"), centre)
            inside = r < 0.5
            exact = np.asarray(gresho_azimuthal_velocity(r))
            record.update(l1_vphi=l1_error(vphi, exact, inside),
                          max_abs_error_vphi=float(np.max(np.abs(vphi - exact)[inside])))
            centres, prof, _ = radial_profile(r, vphi, 0.5, max(4, n // 2))
            best = (n, r[inside], vphi[inside], centres, prof)
        nan_metrics(record, ("l1_vphi", "max_abs_error_vphi"))
        result["runs"].append(record)
    add_orders(result["runs"], ("l1_vphi",))
    if best is not None:
        n, r, vphi, centres, prof = best
        re = np.linspace(0.0, 0.5, 1001)
        result["plot"] = {"resolution": n, "time": t_stop, "r": r, "vphi": vphi, "r_bins": centres,
                          "vphi_bins": prof, "r_exact": re, "vphi_exact": np.asarray(gresho_azimuthal_velocity(re))}
    return result


def figure(plt, result: dict):
    """Particle and binned v_phi against r over the initial (steady) profile."""
    plot = result["plot"]
    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.plot(plot["r"], plot["vphi"], ".", ms=1, color="0.6", alpha=0.5, label="particles")
    ax.plot(plot["r_bins"], plot["vphi_bins"], "o-", ms=3, color="C0",
            label=f"binned SPH N={plot['resolution']}")
    ax.plot(plot["r_exact"], plot["vphi_exact"], "k-", lw=1, label="exact (initial)")
    ax.set_xlabel("r")
    ax.set_ylabel("v_phi")
    ax.legend()
    ax.set_title(f"gresho at t = {plot['time']:g}")
    return fig


PROBLEM = Problem(kind="gresho", runs={"gresho": validate_gresho},
                  figure=figure, settings=SETTINGS)
