"""The 2D Noh implosion (config noh_2d): shock radius, post-shock density, L1 against the exact solution."""

from __future__ import annotations

import math

import numpy as np

from ...analysis.profiles import noh_shock_speed, noh_solution
from ..metrics import l1_error, radial_distance, radial_profile, threshold_radius
from .common import (
    Problem,
    add_orders,
    base_result,
    config_path,
    log_line,
    nan_metrics,
    radial_density_figure,
    run_simulation,
    settings_for,
)

SETTINGS = {
    "noh_2d": {"default": {"resolutions": (50, 100), "t_end": 0.6}, "quick": {"resolutions": (30, 50), "t_end": 0.3}},
}
"""Default and quick settings (resolutions, and t_end where the problem sets one)."""


def validate_noh(resolutions=None, device=None, quick: bool = False, configs_dir=None, t_end: float | None = None,
                 log=None) -> dict:
    """2D Noh implosion (config noh_2d) at t_end (default 0.6, quick 0.3).

    Shock radius: where the radially binned density (bins one lattice spacing wide, r <
    extent - t_end where the solution is valid) drops below the midpoint between the exact
    post-shock density and the exact pre-shock density just outside R_exact = u_s t
    (`threshold_radius`), against R_exact (t/3 for gamma = 5/3). Mean post-shock density of the
    particles with r < 0.7 R_exact against ((gamma+1)/(gamma-1))^2 (16). L1 density over r < extent - t_end.
    """
    problem = "noh_2d"
    settings = settings_for(SETTINGS, problem, quick)
    resolutions = tuple(resolutions or settings["resolutions"])
    t_stop_default = settings["t_end"] if t_end is None else t_end
    config = config_path(problem, configs_dir)
    columns = [["shock_radius", "R shock", ".4f"], ["shock_radius_exact", "R exact", ".4f"],
               ["shock_radius_rel_error", "R rel err", "+.3f"],
               ["post_shock_density", "mean rho (r<0.7R)", ".3f"], ["post_shock_rel_error", "rel err vs 16", "+.3f"],
               ["l1_density", "L1 rho (r<extent-t)", ".3e"], ["order_l1_density", "order", ".2f"],
               ["finite", "finite", ""]]
    result = None
    best = None
    for n in resolutions:
        overrides = [f"scene.resolution={n}", f"time.t_end={t_stop_default}"]
        log_line(log, f"  {problem}: resolution {n}")
        sim, record = run_simulation(config, overrides, device, [t_stop_default])
        s = sim.scene.config.scene
        d = s.dimension
        gamma = sim.gamma
        big_r = noh_shock_speed(gamma) * t_stop_default
        rho_post = float(noh_solution(np.array([big_r * (1 - 1e-9)]), t_stop_default, d, gamma)[0][0])
        rho_pre = float(noh_solution(np.array([big_r * (1 + 1e-9)]), t_stop_default, d, gamma)[0][0])
        threshold = 0.5 * (rho_post + rho_pre)
        r_valid = s.extent - t_stop_default
        if result is None:
            result = base_result(
                problem, "noh", config, device, t_stop_default, "particles per unit length (lattice)",
                {"l1": "density, over the particles with r < extent - t_end (where the exact solution holds)",
                 "shock_radius": "outermost radius where the radially binned density (bins one lattice spacing "
                                 "wide) falls below (rho_post + rho_pre(R_exact+)) / 2",
                 "post_shock_density": "mean density of the particles with r < 0.7 R_exact"},
                columns)
        record.update(resolution=n, shock_radius_exact=big_r, threshold=threshold, post_shock_exact=rho_post)
        if record["finite"]:
            r = radial_distance(sim.get("position"), np.zeros(d))
            rho = sim.get("density")
            spacing = 1.0 / s.resolution
            centres, prof, _ = radial_profile(r, rho, r_valid, max(4, int(round(r_valid / spacing))))
            radius = threshold_radius(centres, prof, threshold)
            post = r < 0.7 * big_r
            mean_post = float(np.mean(rho[post])) if post.any() else math.nan
            valid = r < r_valid
            rho_e = noh_solution(r[valid], t_stop_default, d, gamma)[0]
            record.update(
                shock_radius=radius,
                shock_radius_rel_error=radius / big_r - 1.0,
                post_shock_density=mean_post,
                post_shock_rel_error=mean_post / rho_post - 1.0,
                l1_density=l1_error(rho[valid], rho_e),
            )
            best = (sim, r[valid], rho[valid], centres, prof, big_r, t_stop_default, d, gamma, r_valid)
        nan_metrics(record, ("shock_radius", "shock_radius_rel_error", "post_shock_density", "post_shock_rel_error",
                              "l1_density"))
        result["runs"].append(record)
    add_orders(result["runs"], ("l1_density",))
    if best is not None:
        sim, r, rho, centres, prof, big_r, t_stop, d, gamma, r_valid = best
        re = np.linspace(1e-6, r_valid, 1001)
        result["plot"] = {"resolution": sim.scene.config.scene.resolution, "time": t_stop, "r": r, "density": rho,
                          "r_bins": centres, "density_bins": prof, "r_exact": re,
                          "density_exact": noh_solution(re, t_stop, d, gamma)[0], "shock_radius_exact": big_r}
    return result


PROBLEM = Problem(kind="noh", runs={"noh_2d": validate_noh},
                  figure=radial_density_figure, settings=SETTINGS)
