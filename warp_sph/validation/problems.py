"""One function per validation problem: run it at a list of resolutions on a device, return metrics.

Every function returns a dict (JSON-ready except for the ``plot`` entry, which holds numpy arrays
for the figures of the highest resolution that finished)::

    {"problem", "kind", "config", "device", "t_end", "resolution_meaning", "definitions",
     "columns": [[key, header, format], ...],   # what the report tables show, in order
     "runs": [{"resolution", "particles", "steps", "build_s", "wall_s", "finite", "failure", ...}],
     "summary": {...}, "plot": {...}}

``build_s`` is the construction time (scene set-up and, on a cold kernel cache, compilation);
``wall_s`` the time spent stepping (synchronised; analysis between checkpoints excluded). A run
that hits a non-finite state (or a collapsed time step) is kept with ``finite = False``, the
message in ``failure`` and NaN metrics. All runs use ``Simulation.from_config`` with dotted
overrides and write no output files.

Each problem runs a config file ``<configs_dir>/<problem>.toml``: the package ships no configs, so the
caller names the directory (validation/validate.py and the tests pass the repository's ``configs/``).
"""

from __future__ import annotations

import math
import time
from functools import partial
from pathlib import Path

import numpy as np
import warp as wp

from ..analysis.profiles import (
    fit_growth_rate,
    gresho_azimuthal_velocity,
    kh_mode_amplitude,
    noh_shock_speed,
    noh_solution,
    shear_flow_fluctuation_energy,
)
from ..analysis.sedov import SedovSolution
from ..analysis.self_gravity import (
    EVRARD_LITERATURE,
    LaneEmden1,
    energy_extrema,
    evrard_potential_energy,
    evrard_reference_1d,
    polytrope_density_error,
)
from ..analysis.stratified import (
    fit_cosh_growth_rate,
    profile_l1,
    rt_interface_extent,
    rt_linear_growth_rate,
    rt_mode_amplitude,
)
from ..config import load_config
from ..simulation import NonFiniteStateError, Simulation
from .metrics import (
    azimuthal_velocity,
    convergence_orders,
    l1_error,
    peak_radius,
    radial_distance,
    radial_profile,
    threshold_radius,
)

RIEMANN_PROBLEMS = ("sod", "toro_1", "toro_2", "toro_3", "toro_4", "toro_5")
RIEMANN_WINDOW = (0.1, 0.9)

# Default and quick settings per problem (resolutions, and t_end where the problem sets one).
SETTINGS = {
    "riemann": {"default": {"resolutions": (200, 400, 800)}, "quick": {"resolutions": (100, 200)}},
    "sedov_2d": {"default": {"resolutions": (64, 128)}, "quick": {"resolutions": (32, 64)}},
    "sedov_3d": {"default": {"resolutions": (24, 32)}, "quick": {"resolutions": (16, 24)}},
    "noh_2d": {"default": {"resolutions": (50, 100), "t_end": 0.6}, "quick": {"resolutions": (30, 50), "t_end": 0.3}},
    "gresho": {"default": {"resolutions": (32, 64), "t_end": 1.0}, "quick": {"resolutions": (24, 32), "t_end": 0.2}},
    "kelvin_helmholtz": {
        "default": {"resolutions": (64, 128), "t_end": 2.0, "fit_window": (0.25, 0.8)},
        "quick": {"resolutions": (32,), "t_end": 0.5, "fit_window": None},
    },
    "hydrostatic_atmosphere": {"default": {"resolutions": (32, 64), "t_end": 4.0},
                               "quick": {"resolutions": (32,), "t_end": 1.0}},
    "rayleigh_taylor": {"default": {"resolutions": (48, 64, 96), "t_end": 2.0},
                        "quick": {"resolutions": (48,), "t_end": 1.5}},
    # Evrard: lattice points across the diameter (12, 16, 20 -> 899, 2144, 4185 particles). The quick
    # end time 1.4 still covers the bounce (E_pot minimum at t = 1.05 in the 1D reference, 1.23 at N = 899).
    "evrard": {"default": {"resolutions": (12, 16, 20), "t_end": 3.0, "interval": 0.025},
               "quick": {"resolutions": (10, 12), "t_end": 1.4, "interval": 0.05}},
    # Polytrope: t_end in dynamical times 1/sqrt(G rho_mean) (2.047 for M = R = G = 1).
    "polytrope": {"default": {"resolutions": (12, 16, 20), "t_end_dynamical": 3.0, "interval_dynamical": 0.125},
                  "quick": {"resolutions": (10, 12), "t_end_dynamical": 1.0, "interval_dynamical": 0.25}},
}
EVRARD_REFERENCE_SHELLS = 800

BASE_COLUMNS = [
    ["resolution", "resolution", "d"],
    ["particles", "particles", "d"],
    ["steps", "steps", "d"],
    ["build_s", "build s", ".2f"],
    ["wall_s", "wall s", ".2f"],
]


def _settings(key: str, quick: bool) -> dict:
    return dict(SETTINGS[key]["quick" if quick else "default"])


def _config_path(name: str, configs_dir) -> Path:
    if configs_dir is None:
        raise ValueError(f"validation problem {name!r}: pass configs_dir, the directory of its config file "
                         f"{name}.toml (the repository's configs/)")
    path = Path(configs_dir) / f"{name}.toml"
    if not path.is_file():
        raise FileNotFoundError(f"validation config {path} not found")
    return path


def _display_path(path: Path) -> str:
    """The config as the report names it: its directory and file name (configs/sod.toml)."""
    path = Path(path)
    return f"{path.parent.name}/{path.name}"


def _log(log, message: str):
    if log is not None:
        log(message)


def _run(config: Path, overrides: list[str], device, checkpoints, on_checkpoint=None):
    """Build and advance through `checkpoints` (increasing times); on_checkpoint(sim) after each.

    Returns (sim, record). Timing of on_checkpoint is excluded from wall_s.
    """
    t0 = time.perf_counter()
    sim = Simulation.from_config(config, overrides=overrides, device=device)
    wp.synchronize_device(sim.device)
    record = {"particles": int(sim.state.particle_count), "build_s": time.perf_counter() - t0,
              "finite": True, "failure": None}
    wall = 0.0
    t1 = time.perf_counter()
    try:
        if on_checkpoint is not None and checkpoints and checkpoints[0] <= 0.0:
            on_checkpoint(sim)
        for t in checkpoints:
            if t <= 0.0:
                continue
            t1 = time.perf_counter()
            sim.advance_to(t)
            wp.synchronize_device(sim.device)
            wall += time.perf_counter() - t1
            if on_checkpoint is not None:
                on_checkpoint(sim)
    except (NonFiniteStateError, RuntimeError) as exc:
        wall += time.perf_counter() - t1 if sim.time > 0.0 else 0.0
        record["finite"] = False
        record["failure"] = f"{type(exc).__name__}: {exc}"
    record["steps"] = int(sim.step_count)
    record["wall_s"] = wall
    record["t_reached"] = float(sim.time)
    if record["finite"]:
        for name in ("position", "velocity", "density", "pressure"):
            if not np.all(np.isfinite(sim.get(name))):
                record["finite"] = False
                record["failure"] = f"non-finite {name} at the end"
                break
    return sim, record


def _resolution_overrides(resolution: int, t_end: float | None) -> list[str]:
    """--set overrides for one resolution, and the end time when the caller chose one."""
    overrides = [f"scene.resolution={resolution}"]
    if t_end is not None:
        overrides.append(f"time.t_end={t_end}")
    return overrides


def _t_end(config: Path, overrides) -> float:
    return float(load_config(config, overrides=overrides).time.t_end)


def _base_result(problem, kind, config, device, t_end, resolution_meaning, definitions, columns):
    return {
        "problem": problem,
        "kind": kind,
        "config": _display_path(config),
        "device": str(wp.get_device(device) if device not in (None, "auto") else wp.get_device()),
        "t_end": t_end,
        "resolution_meaning": resolution_meaning,
        "definitions": definitions,
        "columns": BASE_COLUMNS + columns,
        "runs": [],
        "summary": {},
        "plot": {},
    }


def _add_orders(runs, keys):
    """run[k]["order_<key>"] = order between run k-1 and k (None for the first)."""
    resolutions = [r["resolution"] for r in runs]
    for key in keys:
        orders = convergence_orders(resolutions, [r.get(key, math.nan) for r in runs])
        runs[0][f"order_{key}"] = None
        for run, order in zip(runs[1:], orders):
            run[f"order_{key}"] = order


def _nan_metrics(record, keys):
    for key in keys:
        record.setdefault(key, math.nan)


# ---------------------------------------------------------------------------------------- riemann
def validate_riemann(problem: str = "sod", resolutions=None, device=None, quick: bool = False, configs_dir=None,
                     t_end: float | None = None, log=None) -> dict:
    """Shock tube `problem` (a riemann_1d config: sod, toro_1..toro_5) against the exact solution.

    L1 of density, velocity, pressure over the live particles with 0.1 <= x <= 0.9 at the config's
    t_end; orders between consecutive resolutions; min density / pressure of the live (non-frozen)
    particles (positivity).
    """
    settings = _settings("riemann", quick)
    resolutions = tuple(resolutions or settings["resolutions"])
    config = _config_path(problem, configs_dir)
    keys = ("l1_density", "l1_velocity", "l1_pressure")
    columns = [["l1_density", "L1 rho", ".3e"], ["order_l1_density", "order rho", ".2f"],
               ["l1_velocity", "L1 u", ".3e"], ["order_l1_velocity", "order u", ".2f"],
               ["l1_pressure", "L1 P", ".3e"], ["order_l1_pressure", "order P", ".2f"],
               ["min_density", "min rho", ".3g"], ["min_pressure", "min P", ".3g"], ["finite", "finite", ""]]
    result = None
    best = None
    for n in resolutions:
        overrides = _resolution_overrides(n, t_end)
        _log(log, f"  {problem}: resolution {n}")
        t_stop = _t_end(config, overrides)
        if result is None:
            result = _base_result(problem, "riemann", config, device, t_stop,
                                  "particles per unit length in the left state",
                                  {"l1": f"over the live particles with {RIEMANN_WINDOW[0]} <= x <= "
                                         f"{RIEMANN_WINDOW[1]} at t_end",
                                   "min_density/min_pressure": "minimum over the live (non-frozen) particles"},
                                  columns)
        sim, record = _run(config, overrides, device, [t_stop])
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
        _nan_metrics(record, keys + ("min_density", "min_pressure"))
        result["runs"].append(record)
    _add_orders(result["runs"], keys)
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


# ---------------------------------------------------------------------------------------- sedov
def validate_sedov(dimension: int = 3, resolutions=None, device=None, quick: bool = False, configs_dir=None,
                   t_end: float | None = None, log=None) -> dict:
    """Sedov-Taylor blast (configs sedov_2d / sedov_3d) against the similarity solution at t_end.

    Shock radius: the radius of the maximum of the radially binned density (bin width = the initial
    lattice spacing, parabola-refined; `peak_radius`), relative to SedovSolution.shock_radius(t_end);
    the radius of the single densest particle is reported too. L1 density over the particles with
    r < 1.2 R_exact. Peak density (binned, and the densest particle) over the strong-shock
    compression (gamma + 1)/(gamma - 1).
    """
    problem = f"sedov_{dimension}d"
    settings = _settings(problem, quick)
    resolutions = tuple(resolutions or settings["resolutions"])
    config = _config_path(problem, configs_dir)
    columns = [["shock_radius", "R shock", ".4f"], ["shock_radius_exact", "R exact", ".4f"],
               ["shock_radius_rel_error", "R rel err", "+.3f"], ["r_max_particle", "R (densest particle)", ".4f"],
               ["l1_density", "L1 rho (r<1.2R)", ".3e"], ["order_l1_density", "order", ".2f"],
               ["peak_ratio", "peak/compr. (binned)", ".3f"], ["peak_ratio_particle", "peak/compr. (particle)", ".3f"],
               ["finite", "finite", ""]]
    result = None
    best = None
    for n in resolutions:
        overrides = _resolution_overrides(n, t_end)
        _log(log, f"  {problem}: resolution {n}")
        t_stop = _t_end(config, overrides)
        sim, record = _run(config, overrides, device, [t_stop])
        s = sim.scene.config.scene
        gamma = sim.gamma
        exact = SedovSolution(dimension, gamma, energy=s.energy, density=s.density)
        big_r = exact.shock_radius(t_stop)
        compression = (gamma + 1.0) / (gamma - 1.0)
        if result is None:
            result = _base_result(
                problem, "sedov", config, device, t_stop, "particles per unit length (lattice)",
                {"l1": "density, over the particles with r < 1.2 R_exact",
                 "shock_radius": "radius of the maximum of the radially binned density (bins one lattice "
                                 "spacing wide, mean density per bin, parabola-refined peak)",
                 "r_max_particle": "radius of the particle with the largest density",
                 "peak_ratio": "max density (binned profile / single particle) over (gamma+1)/(gamma-1)"},
                columns)
        record.update(resolution=n, shock_radius_exact=big_r, compression=compression)
        if record["finite"]:
            r = radial_distance(sim.get("position"), sim.scene.info["centre"])
            rho = sim.get("density")
            spacing = s.box_size / s.resolution
            r_max = 0.5 * s.box_size
            centres, prof, _ = radial_profile(r, rho, r_max, max(4, int(round(r_max / spacing))))
            rho_e = exact.sample(r, t_stop)[0]
            inside = r < 1.2 * big_r
            k = int(np.argmax(rho))
            radius = peak_radius(centres, prof)
            record.update(
                shock_radius=radius,
                shock_radius_rel_error=radius / big_r - 1.0,
                r_max_particle=float(r[k]),
                l1_density=l1_error(rho, rho_e, inside),
                peak_ratio=float(np.nanmax(prof)) / compression,
                peak_ratio_particle=float(rho[k]) / compression,
            )
            best = (sim, r, rho, centres, prof, exact, t_stop, big_r)
        _nan_metrics(record, ("shock_radius", "shock_radius_rel_error", "r_max_particle", "l1_density",
                              "peak_ratio", "peak_ratio_particle"))
        result["runs"].append(record)
    _add_orders(result["runs"], ("l1_density",))
    if best is not None:
        sim, r, rho, centres, prof, exact, t_stop, big_r = best
        re = np.linspace(0.0, float(centres[-1]), 1001)
        result["plot"] = {"resolution": sim.scene.config.scene.resolution, "time": t_stop, "r": r, "density": rho,
                          "r_bins": centres, "density_bins": prof, "r_exact": re,
                          "density_exact": exact.sample(re, t_stop)[0], "shock_radius_exact": big_r}
    return result


# ---------------------------------------------------------------------------------------- noh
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
    settings = _settings(problem, quick)
    resolutions = tuple(resolutions or settings["resolutions"])
    t_stop_default = settings["t_end"] if t_end is None else t_end
    config = _config_path(problem, configs_dir)
    columns = [["shock_radius", "R shock", ".4f"], ["shock_radius_exact", "R exact", ".4f"],
               ["shock_radius_rel_error", "R rel err", "+.3f"],
               ["post_shock_density", "mean rho (r<0.7R)", ".3f"], ["post_shock_rel_error", "rel err vs 16", "+.3f"],
               ["l1_density", "L1 rho (r<extent-t)", ".3e"], ["order_l1_density", "order", ".2f"],
               ["finite", "finite", ""]]
    result = None
    best = None
    for n in resolutions:
        overrides = [f"scene.resolution={n}", f"time.t_end={t_stop_default}"]
        _log(log, f"  {problem}: resolution {n}")
        sim, record = _run(config, overrides, device, [t_stop_default])
        s = sim.scene.config.scene
        d = s.dimension
        gamma = sim.gamma
        big_r = noh_shock_speed(gamma) * t_stop_default
        rho_post = float(noh_solution(np.array([big_r * (1 - 1e-9)]), t_stop_default, d, gamma)[0][0])
        rho_pre = float(noh_solution(np.array([big_r * (1 + 1e-9)]), t_stop_default, d, gamma)[0][0])
        threshold = 0.5 * (rho_post + rho_pre)
        r_valid = s.extent - t_stop_default
        if result is None:
            result = _base_result(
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
        _nan_metrics(record, ("shock_radius", "shock_radius_rel_error", "post_shock_density", "post_shock_rel_error",
                              "l1_density"))
        result["runs"].append(record)
    _add_orders(result["runs"], ("l1_density",))
    if best is not None:
        sim, r, rho, centres, prof, big_r, t_stop, d, gamma, r_valid = best
        re = np.linspace(1e-6, r_valid, 1001)
        result["plot"] = {"resolution": sim.scene.config.scene.resolution, "time": t_stop, "r": r, "density": rho,
                          "r_bins": centres, "density_bins": prof, "r_exact": re,
                          "density_exact": noh_solution(re, t_stop, d, gamma)[0], "shock_radius_exact": big_r}
    return result


# ---------------------------------------------------------------------------------------- gresho
def validate_gresho(resolutions=None, device=None, quick: bool = False, configs_dir=None, t_end: float | None = None,
                    log=None) -> dict:
    """Gresho-Chan vortex (config gresho): L1 of v_phi against the initial (steady) profile at t_end
    (default 1.0, quick 0.2), over the particles within r < 0.5 of the centre (0.5, 0.5)."""
    problem = "gresho"
    settings = _settings(problem, quick)
    resolutions = tuple(resolutions or settings["resolutions"])
    t_stop = settings["t_end"] if t_end is None else t_end
    config = _config_path(problem, configs_dir)
    centre = (0.5, 0.5)
    columns = [["l1_vphi", "L1 v_phi (r<0.5)", ".3e"], ["order_l1_vphi", "order", ".2f"],
               ["max_abs_error_vphi", "max abs err v_phi", ".3f"], ["finite", "finite", ""]]
    result = _base_result(problem, "gresho", config, device, t_stop, "particles per unit length (lattice)",
                          {"l1": "v_phi about (0.5, 0.5), over the particles with r < 0.5, against the initial "
                                 "profile (the vortex is steady)"}, columns)
    best = None
    for n in resolutions:
        overrides = [f"scene.resolution={n}", f"time.t_end={t_stop}"]
        _log(log, f"  {problem}: resolution {n}")
        sim, record = _run(config, overrides, device, [t_stop])
        record["resolution"] = n
        if record["finite"]:
            r, vphi = azimuthal_velocity(sim.get("position"), sim.get("velocity"), centre)
            inside = r < 0.5
            exact = np.asarray(gresho_azimuthal_velocity(r))
            record.update(l1_vphi=l1_error(vphi, exact, inside),
                          max_abs_error_vphi=float(np.max(np.abs(vphi - exact)[inside])))
            centres, prof, _ = radial_profile(r, vphi, 0.5, max(4, n // 2))
            best = (n, r[inside], vphi[inside], centres, prof)
        _nan_metrics(record, ("l1_vphi", "max_abs_error_vphi"))
        result["runs"].append(record)
    _add_orders(result["runs"], ("l1_vphi",))
    if best is not None:
        n, r, vphi, centres, prof = best
        re = np.linspace(0.0, 0.5, 1001)
        result["plot"] = {"resolution": n, "time": t_stop, "r": r, "vphi": vphi, "r_bins": centres,
                          "vphi_bins": prof, "r_exact": re, "vphi_exact": np.asarray(gresho_azimuthal_velocity(re))}
    return result


# ---------------------------------------------------------------------------------------- kelvin-helmholtz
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
    settings = _settings(problem, quick)
    resolutions = tuple(resolutions or settings["resolutions"])
    t_stop = settings["t_end"] if t_end is None else t_end
    window = fit_window if fit_window is not None else settings["fit_window"]
    if window is None:
        window = (0.0, t_stop)
    window = (float(window[0]), float(min(window[1], t_stop)))
    config = _config_path(problem, configs_dir)
    count = int(round(t_stop / interval))
    checkpoints = [round(k * interval, 12) for k in range(count + 1)]
    if checkpoints[-1] < t_stop:
        checkpoints.append(t_stop)
    columns = [["amplitude_start", "M(0)", ".3e"], ["amplitude_end", "M(t_end)", ".3e"],
               ["growth_rate", f"growth rate ({window[0]:g}<=t<={window[1]:g})", ".3f"],
               ["finite", "finite", ""]]
    result = _base_result(problem, "kelvin_helmholtz", config, device, t_stop,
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
        _log(log, f"  {problem}: resolution {n}")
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

        sim, record = _run(config, run_overrides, device, sorted(set(checkpoints) | {t for t in keep if t <= t_stop}),
                           on_checkpoint=sample)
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


# ---------------------------------------------------------------------------------------- atmosphere
def validate_hydrostatic_atmosphere(resolutions=None, device=None, quick: bool = False, configs_dir=None,
                                    t_end: float | None = None, interval: float = 0.25, log=None) -> dict:
    """Hydrostatic atmosphere (config hydrostatic_atmosphere): a steady state. Every `interval` to t_end
    (default 4.0, about 5 sound crossings; quick 1.0): the largest gas speed over the isothermal sound
    speed, and the L1 (relative, profile_l1) of the gas density against the initial SPH density profile;
    at t_end also against the analytic rho0 exp(-y/H)."""
    problem = "hydrostatic_atmosphere"
    settings = _settings(problem, quick)
    resolutions = tuple(resolutions or settings["resolutions"])
    t_stop = settings["t_end"] if t_end is None else t_end
    config = _config_path(problem, configs_dir)
    count = max(1, int(round(t_stop / interval)))
    checkpoints = [t_stop * k / count for k in range(count + 1)]
    columns = [["max_speed", "max |v| / c", ".2e"], ["l1_density", "max L1 rho vs t=0", ".2e"],
               ["l1_density_exact", "L1 rho vs exact", ".2e"], ["walls_still", "walls still", ""],
               ["finite", "finite", ""]]
    result = _base_result(problem, "hydrostatic_atmosphere", config, device, t_stop,
                          "columns per unit width (rows follow the profile)",
                          {"max_speed": "max over the checkpoints and gas particles of |v| / c (isothermal c)",
                           "l1_density": "max over the checkpoints of mean_i |rho_i - rho_0(y_i)| / rho_0(y_i), "
                                         "rho_0: the initial SPH density interpolated in y",
                           "l1_density_exact": "the same at t_end against rho0 exp(-y/H)"}, columns)
    series = {}
    for n in resolutions:
        _log(log, f"  {problem}: resolution {n}")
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

        sim, record = _run(config, [f"scene.resolution={n}", f"time.t_end={t_stop}"], device, checkpoints,
                           on_checkpoint=sample)
        record.update(resolution=n, times=times, speeds=speeds)
        if record["finite"] and state:
            record.update(max_speed=max(speeds), l1_density=state["l1"], l1_density_exact=state["exact"],
                          walls_still=state["walls_still"])
        _nan_metrics(record, ("max_speed", "l1_density", "l1_density_exact"))
        series[n] = (np.array(times), np.array(speeds))
        result["runs"].append(record)
    result["plot"] = {"series": series}
    return result


# ---------------------------------------------------------------------------------------- rayleigh-taylor
def validate_rayleigh_taylor(resolutions=None, device=None, quick: bool = False, configs_dir=None,
                             t_end: float | None = None, interval: float = 0.1, log=None) -> dict:
    """Rayleigh-Taylor (config rayleigh_taylor, with scene.seed = "eigenmode"): the mode amplitude M
    (rt_mode_amplitude) every `interval` to t_end (default 2.0, quick 1.5), its growth rate from the
    fit M0 cosh(sigma t) (fit_cosh_growth_rate), and the linear theory of the config's smoothed
    profile (rt_linear_growth_rate, incompressible) and of a sharp interface; bubble and spike
    (rt_interface_extent) at t_end."""
    problem = "rayleigh_taylor"
    settings = _settings(problem, quick)
    resolutions = tuple(resolutions or settings["resolutions"])
    t_stop = settings["t_end"] if t_end is None else t_end
    config = _config_path(problem, configs_dir)
    count = max(2, int(round(t_stop / interval)))
    checkpoints = [t_stop * k / count for k in range(count + 1)]
    columns = [["amplitude_start", "M(0)", ".3e"], ["amplitude_end", "M(t_end)", ".3e"],
               ["growth_rate", "sigma (cosh fit)", ".3f"], ["theory", "sigma theory", ".3f"],
               ["ratio", "sigma / theory", ".2f"], ["bubble", "bubble", ".3f"], ["spike", "spike", ".3f"],
               ["finite", "finite", ""]]
    result = _base_result(problem, "rayleigh_taylor", config, device, t_stop,
                          "particles per unit length in the light gas",
                          {"amplitude": "rt_mode_amplitude of v_y at the interface, weights m/rho exp(-k|y - y_i|)",
                           "growth_rate": "least-squares fit ln M = ln M0 + ln cosh(sigma t) over the run",
                           "theory": "incompressible linear growth rate of the smoothed density profile "
                                     "(warp_sph.analysis.stratified.rt_linear_growth_rate)",
                           "bubble/spike": "99th percentile of how far light gas rose above / heavy gas fell below "
                                           "the interface at t_end"}, columns)
    series = {}
    for n in resolutions:
        _log(log, f"  {problem}: resolution {n}")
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
        sim, record = _run(config, overrides, device, checkpoints, on_checkpoint=sample)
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
        _nan_metrics(record, ("amplitude_end", "growth_rate", "ratio", "bubble", "spike"))
        series[n] = (np.array(times), np.array(amplitudes), record["growth_rate"])
        result["runs"].append(record)
        result["summary"] = {"theory": theory, "sharp_theory": info["sharp_growth_rate"]}
    result["plot"] = {"series": series, "theory": result["summary"].get("theory", math.nan)}
    return result


# ---------------------------------------------------------------------------------------- evrard
def validate_evrard(resolutions=None, device=None, quick: bool = False, configs_dir=None, t_end: float | None = None,
                    interval: float | None = None, log=None, overrides=()) -> dict:
    """Evrard (1988) collapse (config evrard): kinetic, thermal, potential and total energy every
    `interval` (default 0.025, quick 0.05) from 0 to t_end (default 3, quick 1.4).

    Per run: E_pot(0) against the analytic -2/3 G M^2 / R; the E_pot minimum and the E_kin, E_th
    maxima with their times, each also relative to the converged 1D Lagrangian reference
    (evrard_reference_1d, 800 shells, same sampling); the total-energy drift max_t |E(t) - E(0)| / |E(0)|.
    """
    problem = "evrard"
    settings = _settings(problem, quick)
    resolutions = tuple(resolutions or settings["resolutions"])
    t_stop = settings["t_end"] if t_end is None else t_end
    step = settings["interval"] if interval is None else interval
    config = _config_path(problem, configs_dir)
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
    result = _base_result(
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
        _log(log, f"  {problem}: resolution {n}")
        rows = []

        def sample(sim):
            e = sim.totals()
            rows.append((float(sim.time), e["kinetic_energy"], e["thermal_energy"], e["potential_energy"],
                         e["total_energy"]))

        sim, record = _run(config, run_overrides, device, checkpoints, on_checkpoint=sample)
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
        _nan_metrics(record, ("potential_energy_start_rel_error", "potential_energy_min", "potential_energy_min_time",
                              "potential_energy_min_rel_ref", "thermal_energy_max", "thermal_energy_max_time",
                              "thermal_energy_max_rel_ref", "kinetic_energy_max", "kinetic_energy_max_time",
                              "kinetic_energy_max_rel_ref", "energy_drift_max", "energy_drift_end"))
        series[n] = (int(sim.state.particle_count), history)
        result["runs"].append(record)
    result["plot"] = {"series": series, "reference": reference, "literature": EVRARD_LITERATURE}
    return result


# ---------------------------------------------------------------------------------------- polytrope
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
    settings = _settings(problem, quick)
    resolutions = tuple(resolutions or settings["resolutions"])
    config = _config_path(problem, configs_dir)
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
    result = _base_result(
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
        _log(log, f"  {problem}: resolution {n}")
        bins = max(4, n // 2)
        times, errors, first = [], [], []

        def sample(sim):
            r = radial_distance(sim.get("position"), np.zeros(3))
            error, centres, sph, exact, _ = polytrope_density_error(r, sim.get("density"), profile, bins)
            times.append(float(sim.time))
            errors.append(error)
            if not first:
                first.append((sph, sim.totals()["total_energy"]))

        sim, record = _run(config, overrides, device, checkpoints, on_checkpoint=sample)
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
        _nan_metrics(record, ("l1_end", "l1_max", "central_density_ratio", "mass_outside", "energy_drift_end"))
        series[n] = (np.array(times) / t_dyn, np.array(errors))
        result["runs"].append(record)
    if best is not None:
        n, r, rho, centres, sph, sph0 = best
        re = np.linspace(0.0, profile.radius, 501)
        result["plot"] = {"resolution": n, "time": t_stop, "r": r, "density": rho, "r_bins": centres,
                          "density_bins": sph, "density_bins_start": sph0, "r_exact": re,
                          "density_exact": profile.density(re), "series": series, "dynamical_time": t_dyn}
    return result


PROBLEMS = {name: partial(validate_riemann, name) for name in RIEMANN_PROBLEMS}
PROBLEMS.update({
    "sedov_2d": partial(validate_sedov, 2),
    "sedov_3d": partial(validate_sedov, 3),
    "noh_2d": validate_noh,
    "gresho": validate_gresho,
    "kelvin_helmholtz": validate_kelvin_helmholtz,
    "hydrostatic_atmosphere": validate_hydrostatic_atmosphere,
    "rayleigh_taylor": validate_rayleigh_taylor,
    "evrard": validate_evrard,
    "polytrope": validate_polytrope,
})
"""name -> function(resolutions=None, device=None, quick=False, configs_dir=None, t_end=None, log=None)."""


def run_problem(name: str, device=None, quick: bool = False, resolutions=None, configs_dir=None, log=None) -> dict:
    """Run one validation problem by name (see PROBLEMS)."""
    if name not in PROBLEMS:
        raise KeyError(f"unknown validation problem {name!r}: choose from {', '.join(PROBLEMS)}")
    return PROBLEMS[name](resolutions=resolutions, device=device, quick=quick, configs_dir=configs_dir, log=log)
