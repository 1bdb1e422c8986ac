"""The Sedov-Taylor blast in 2D and 3D (configs sedov_2d, sedov_3d) against the similarity solution."""

from __future__ import annotations

from functools import partial

import numpy as np

from ...analysis.sedov import SedovSolution
from ..metrics import l1_error, mass_radius, peak_radius, radial_distance, radial_profile, threshold_radius
from .common import (
    Problem,
    add_orders,
    base_result,
    config_path,
    config_t_end,
    log_line,
    nan_metrics,
    radial_density_figure,
    resolution_overrides,
    run_simulation,
    settings_for,
)

SETTINGS = {
    "sedov_2d": {"default": {"resolutions": (64, 128)}, "quick": {"resolutions": (32, 64)}},
    "sedov_3d": {"default": {"resolutions": (24, 32)}, "quick": {"resolutions": (16, 24)}},
}
"""Default and quick settings (resolutions, and t_end where the problem sets one)."""


METRIC_KEYS = ("shock_radius", "shock_radius_rel_error", "front_radius", "front_radius_rel_error", "front_error",
               "mass_radius", "mass_radius_rel_error", "r_max_particle", "l1_density", "peak_ratio",
               "peak_ratio_particle", "hot_energy_fraction")
"""The metrics of sedov_measurements that the report records."""


def sedov_measurements(sim, t: float) -> tuple[dict, tuple]:
    """Everything measured of a Sedov run at its current time t against the similarity solution.

    Returns (metrics, (r, rho, bin centres, binned density)). Besides METRIC_KEYS (see validate_sedov)
    the metrics hold where the blast energy sits, against the similarity solution:
    ``kinetic_fraction`` (kinetic over total energy; exact ``kinetic_fraction_exact``),
    ``hot_energy_fraction`` (the thermal energy still held by the particles the energy was injected
    in, over the total; ``hot_energy_fraction_exact``: the similarity solution's thermal energy within
    the innermost mass of theirs, 0 as N grows), ``inner_energy_fraction`` (energy within
    R/2; exact ``inner_energy_fraction_exact``), the central particles' median density and h, and
    the solver's h-cap hits.
    """
    s = sim.scene.config.scene
    d = s.dimension
    gamma = sim.gamma
    exact = SedovSolution(d, gamma, energy=s.energy, density=s.density)
    big_r = exact.shock_radius(t)
    compression = (gamma + 1.0) / (gamma - 1.0)
    positions = sim.get("position")
    r = radial_distance(positions, sim.scene.info["centre"])
    rho = sim.get("density")
    masses = sim.get("mass")
    spacing = s.box_size / s.resolution
    r_max = 0.5 * s.box_size
    centres, prof, _ = radial_profile(r, rho, r_max, max(4, int(round(r_max / spacing))))
    rho_e = exact.sample(r, t)[0]
    k = int(np.argmax(rho))
    radius = peak_radius(centres, prof)
    front = threshold_radius(centres, prof, 0.5 * (float(np.nanmax(prof)) + s.density))
    entropy2 = 2.0 / (gamma + 1.0) * s.density * exact.shock_velocity(t) ** 2 / (s.density * compression) ** gamma
    r_mass = mass_radius(masses, sim.get("entropy") > 0.5 * entropy2, s.density, d)
    # where the energy is
    velocity = sim.get("velocity")
    kinetic = 0.5 * masses * np.sum(velocity * velocity, axis=1)
    thermal = masses * sim.get("internal_energy")
    total = float(np.sum(kinetic + thermal))
    initial = sim.scene.initial_conditions.entropies
    hot = initial > 10.0 * initial.min()
    re = np.linspace(0.0, big_r, 4001)[1:]
    rho_x, v_x, p_x = exact.sample(re, t)
    shell = re ** (d - 1) * (2.0 * np.pi if d == 2 else 4.0 * np.pi)
    kin_x, th_x = 0.5 * rho_x * v_x**2 * shell, p_x / (gamma - 1.0) * shell
    half = re < 0.5 * big_r
    # the similarity solution's thermal energy within the mass of the injected particles
    mass_x = np.concatenate([[0.0], np.cumsum(0.5 * (rho_x * shell)[1:] + 0.5 * (rho_x * shell)[:-1]) * np.diff(re)])
    heat_x = np.concatenate([[0.0], np.cumsum(0.5 * th_x[1:] + 0.5 * th_x[:-1]) * np.diff(re)])
    hot_heat_x = float(np.interp(float(np.sum(masses[hot])), mass_x, heat_x))
    central = np.argsort(r)[:8]
    metrics = {
        "shock_radius": radius, "shock_radius_exact": big_r, "shock_radius_rel_error": radius / big_r - 1.0,
        "front_radius": front, "front_radius_rel_error": front / big_r - 1.0, "front_error": abs(front / big_r - 1.0),
        "mass_radius": r_mass, "mass_radius_rel_error": r_mass / big_r - 1.0,
        "r_max_particle": float(r[k]),
        "l1_density": l1_error(rho, rho_e, r < 1.2 * big_r),
        "peak_ratio": float(np.nanmax(prof)) / compression,
        "peak_ratio_particle": float(rho[k]) / compression,
        "total_energy": total,
        "kinetic_fraction": float(np.sum(kinetic)) / total,
        "kinetic_fraction_exact": float(np.trapezoid(kin_x, re) / np.trapezoid(kin_x + th_x, re)),
        "hot_particles": int(hot.sum()),
        "hot_energy_fraction": float(np.sum(thermal[hot])) / total,
        "hot_energy_fraction_exact": hot_heat_x / float(np.trapezoid(kin_x + th_x, re)),
        "inner_energy_fraction": float(np.sum((kinetic + thermal)[r < 0.5 * big_r])) / total,
        "inner_energy_fraction_exact": float(np.trapezoid((kin_x + th_x)[half], re[half])
                                             / np.trapezoid(kin_x + th_x, re)),
        "central_density": float(np.median(rho[central])),
        "central_h": float(np.median(sim.get("smoothing_length")[central])),
        "h_cap_hits": int(getattr(sim.solver, "h_cap_hits", 0)),
    }
    return metrics, (r, rho, centres, prof)


def validate_sedov(dimension: int = 3, resolutions=None, device=None, quick: bool = False, configs_dir=None,
                   t_end: float | None = None, log=None) -> dict:
    """Sedov-Taylor blast (configs sedov_2d / sedov_3d) against the similarity solution at t_end.

    Shock radius: the radius of the maximum of the radially binned density (bin width = the initial
    lattice spacing, parabola-refined; `peak_radius`), relative to SedovSolution.shock_radius(t_end);
    the radius of the single densest particle is reported too. Front radius: the outermost radius
    where the binned density falls below the midpoint of its maximum and the ambient density
    (`threshold_radius`; a smeared shock puts it outside R by about a kernel width). Shocked-mass
    radius: the radius of the ambient-density ball holding the particles whose entropy exceeds half
    the post-shock entropy of a strong shock at the exact shock speed (`mass_radius`: no bins, not
    moved by the shock's width). L1 density over the particles with r < 1.2 R_exact. Peak density
    (binned, and the densest particle) over the strong-shock compression (gamma + 1)/(gamma - 1).
    Orders: of L1 and of |front rel err|. E(hot)/E: the thermal energy left in the particles the
    blast energy was injected in (with uniform h they keep a third of it).
    """
    problem = f"sedov_{dimension}d"
    settings = settings_for(SETTINGS, problem, quick)
    resolutions = tuple(resolutions or settings["resolutions"])
    config = config_path(problem, configs_dir)
    columns = [["shock_radius", "R shock", ".4f"], ["shock_radius_exact", "R exact", ".4f"],
               ["shock_radius_rel_error", "R rel err", "+.3f"],
               ["front_radius_rel_error", "front rel err", "+.3f"], ["order_front_error", "order", ".2f"],
               ["mass_radius_rel_error", "R(shocked mass) rel err", "+.3f"],
               ["r_max_particle", "R (densest particle)", ".4f"],
               ["l1_density", "L1 rho (r<1.2R)", ".3e"], ["order_l1_density", "order", ".2f"],
               ["peak_ratio", "peak/compr. (binned)", ".3f"], ["peak_ratio_particle", "peak/compr. (particle)", ".3f"],
               ["hot_energy_fraction", "E(hot)/E", ".3f"], ["finite", "finite", ""]]
    result = None
    best = None
    for n in resolutions:
        overrides = resolution_overrides(n, t_end)
        log_line(log, f"  {problem}: resolution {n}")
        t_stop = config_t_end(config, overrides)
        sim, record = run_simulation(config, overrides, device, [t_stop])
        s = sim.scene.config.scene
        gamma = sim.gamma
        exact = SedovSolution(dimension, gamma, energy=s.energy, density=s.density)
        big_r = exact.shock_radius(t_stop)
        compression = (gamma + 1.0) / (gamma - 1.0)
        if result is None:
            result = base_result(
                problem, "sedov", config, device, t_stop, "particles per unit length (lattice)",
                {"l1": "density, over the particles with r < 1.2 R_exact",
                 "shock_radius": "radius of the maximum of the radially binned density (bins one lattice "
                                 "spacing wide, mean density per bin, parabola-refined peak)",
                 "front_radius": "outermost radius where the binned density falls below (max + rho0) / 2",
                 "mass_radius": "radius of the ball of density rho0 holding the mass of the particles with "
                                "entropy > A2 / 2, A2 = (2/(gamma+1)) rho0 Rdot^2 / (rho0 (gamma+1)/(gamma-1))^gamma",
                 "front_error": "|front radius / R_exact - 1| (its order between resolutions)",
                 "r_max_particle": "radius of the particle with the largest density",
                 "hot_energy_fraction": "thermal energy of the particles the blast energy was injected in, over "
                                        "the total energy",
                 "peak_ratio": "max density (binned profile / single particle) over (gamma+1)/(gamma-1)"},
                columns)
        record.update(resolution=n, shock_radius_exact=big_r, compression=compression)
        if record["finite"]:
            metrics, (r, rho, centres, prof) = sedov_measurements(sim, t_stop)
            record.update({k: metrics[k] for k in METRIC_KEYS})
            best = (sim, r, rho, centres, prof, exact, t_stop, big_r)
        nan_metrics(record, METRIC_KEYS)
        result["runs"].append(record)
    add_orders(result["runs"], ("l1_density", "front_error"))
    if best is not None:
        sim, r, rho, centres, prof, exact, t_stop, big_r = best
        re = np.linspace(0.0, float(centres[-1]), 1001)
        result["plot"] = {"resolution": sim.scene.config.scene.resolution, "time": t_stop, "r": r, "density": rho,
                          "r_bins": centres, "density_bins": prof, "r_exact": re,
                          "density_exact": exact.sample(re, t_stop)[0], "shock_radius_exact": big_r}
    return result


PROBLEM = Problem(kind="sedov", runs={"sedov_2d": partial(validate_sedov, 2), "sedov_3d": partial(validate_sedov, 3)},
                  figure=radial_density_figure, settings=SETTINGS)
