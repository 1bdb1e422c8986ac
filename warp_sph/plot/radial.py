"""Radial profiles of the sedov, noh, gresho and polytrope scenes against their analytic solutions, and
the height profile of the hydrostatic atmosphere against its equilibrium: particles as dots, binned
means, the exact solution a black line."""

from __future__ import annotations

from dataclasses import dataclass, field as dataclass_field
from typing import Callable

import numpy as np

from ..run_series import Snapshot
from .common import LABELS, RunData, as_run_data, frozen_mask, merge_limits, new_figure, padded

RADIAL_SCENES = ("sedov", "noh", "gresho", "polytrope", "hydrostatic_atmosphere")


@dataclass
class RadialPanel:
    name: str
    label: str
    particle_values: Callable[[Snapshot, np.ndarray, np.ndarray], np.ndarray]
    """(snapshot, r (N,), unit offsets (N, d)) -> the particles' values."""
    exact: Callable[[np.ndarray, float], np.ndarray | None]
    """(r, t) -> the analytic profile, or None where there is none (Sedov at t = 0)."""


@dataclass
class RadialSpec:
    """A scene's radial profiles: centre, periodic box (minimum-image offsets) or None, the drawn
    range, the panels and a note on the exact solution's parameters."""

    centre: np.ndarray
    box: np.ndarray | None
    r_max: float
    panels: list[RadialPanel]
    solution: str
    valid_radius: Callable[[float], float | None] = dataclass_field(default=lambda t: None)
    """Radius beyond which the analytic solution does not apply at time t (Noh's open box), or None."""
    breaks: Callable[[float], list[float]] = dataclass_field(default=lambda t: [])
    """Radii where the solution jumps or kinks at time t (shocks, the Gresho bands, a star's
    surface): the drawn line is sampled on both sides of each, so a peak is drawn at its height."""
    coordinate: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None
    """positions (N, d) -> (the profile's coordinate (N,), its unit vectors (N, d)); None: the distance
    from `centre` (minimum image in `box`) and the radial unit vectors."""
    axis: str = "r"
    """The coordinate's name on the x axis."""
    stem: str = "radial"
    """The pictures' file names: STEM_NNNNN.png."""


def _radial_velocity(snap: Snapshot, r: np.ndarray, unit: np.ndarray) -> np.ndarray:
    return np.sum(snap["velocity"] * unit, axis=1)


def _azimuthal_velocity(snap: Snapshot, r: np.ndarray, unit: np.ndarray) -> np.ndarray:
    v = snap["velocity"]
    return unit[:, 0] * v[:, 1] - unit[:, 1] * v[:, 0]


def _scalar(name: str):
    return lambda snap, r, unit: snap[name]


def radial_spec(run: RunData) -> RadialSpec | None:
    """The radial profiles of a sedov, noh, gresho or polytrope run, the height profile of a
    hydrostatic_atmosphere run (None for other scenes)."""
    config = run.config
    if config is None or config.scene_type not in RADIAL_SCENES:
        return None
    s, kind = config.scene, config.scene_type
    gamma = config.eos.gamma
    density_label, pressure_label = LABELS["density"], LABELS["pressure"]
    vr_label = r"radial velocity $v_r$"
    if kind == "sedov":
        from ..analysis.sedov import SedovSolution

        d = s.dimension
        solution = SedovSolution(d, gamma, s.energy, s.density)

        def sample(k):
            return lambda r, t: solution.sample(r, t)[k] if t > 0 else None

        return RadialSpec(
            np.full(d, 0.5 * s.box_size), np.full(d, s.box_size), 0.5 * s.box_size,
            [RadialPanel("density", density_label, _scalar("density"), sample(0)),
             RadialPanel("pressure", pressure_label, _scalar("pressure"), sample(2)),
             RadialPanel("radial_velocity", vr_label, _radial_velocity, sample(1))],
            f"Sedov-Taylor, d = {d}, gamma = {gamma:.4g}, E = {s.energy:g}, rho0 = {s.density:g} "
            f"(xi0 = {solution.xi0:.5f})",
            breaks=lambda t: [solution.shock_radius(t)] if t > 0 else [])
    if kind == "noh":
        from ..analysis.profiles import noh_shock_speed, noh_solution

        d = s.dimension

        def sample(k):
            return lambda r, t: noh_solution(r, t, d, gamma)[k]

        return RadialSpec(
            np.zeros(d), None, s.extent,
            [RadialPanel("density", density_label, _scalar("density"), sample(0)),
             RadialPanel("radial_velocity", vr_label, _radial_velocity, sample(1)),
             RadialPanel("pressure", pressure_label, _scalar("pressure"), sample(2))],
            f"Noh, d = {d}, gamma = {gamma:.4g}: post-shock {((gamma + 1) / (gamma - 1)) ** d:.4g}, "
            f"pre-shock (1 + t/r)^{d - 1}",
            valid_radius=lambda t: s.extent - t if t < s.extent else 0.0,
            breaks=lambda t: [noh_shock_speed(gamma) * t])
    if kind == "gresho":
        from ..analysis.profiles import gresho_azimuthal_velocity, gresho_pressure_profile

        return RadialSpec(
            np.array([0.5, 0.5]), np.array([1.0, 1.0]), 0.5,
            [RadialPanel("azimuthal_velocity", r"azimuthal velocity $v_\phi$", _azimuthal_velocity,
                         lambda r, t: gresho_azimuthal_velocity(r)),
             RadialPanel("pressure", pressure_label, _scalar("pressure"), lambda r, t: gresho_pressure_profile(r))],
            "Gresho-Chan vortex (steady: the initial profile)", breaks=lambda t: [0.2, 0.4])
    if kind == "hydrostatic_atmosphere":
        return _atmosphere_spec(config, density_label, pressure_label)
    from ..analysis.self_gravity import LaneEmden1

    G = config.physics.gravity.G if config.physics.gravity is not None else 1.0
    star = LaneEmden1(s.mass, s.radius, G)
    return RadialSpec(
        np.zeros(3), None, 1.2 * s.radius,
        [RadialPanel("density", density_label, _scalar("density"), lambda r, t: star.density(r)),
         RadialPanel("pressure", pressure_label, _scalar("pressure"), lambda r, t: star.pressure(r)),
         RadialPanel("radial_velocity", vr_label, _radial_velocity, lambda r, t: np.zeros_like(r))],
        f"Lane-Emden n = 1, M = {s.mass:g}, R = {s.radius:g}, G = {G:g} (K = {star.K:.4g})",
        breaks=lambda t: [s.radius])


def _atmosphere_spec(config, density_label: str, pressure_label: str) -> RadialSpec:
    """The isothermal atmosphere rho0 exp(-y / H), P = rho c^2, at rest (scenes/hydrostatic_atmosphere.py),
    against the height y (the last axis, along which gravity pulls) over the gas column 0 <= y <= height."""
    s = config.scene
    d = s.dimension
    g0 = -float(config.physics.gravity.g[d - 1])
    scale = s.sound_speed**2 / g0

    def height(positions):
        unit = np.zeros((len(positions), d))
        unit[:, d - 1] = 1.0
        return positions[:, d - 1].astype(np.float64), unit

    def density(y, t):
        return s.density * np.exp(-np.asarray(y, dtype=np.float64) / scale)

    return RadialSpec(
        np.zeros(d), None, s.height,
        [RadialPanel("density", density_label, _scalar("density"), density),
         RadialPanel("pressure", pressure_label, _scalar("pressure"), lambda y, t: density(y, t) * s.sound_speed**2),
         RadialPanel("vertical_velocity", r"vertical velocity $v_y$" if d == 2 else "velocity $v$", _radial_velocity,
                     lambda y, t: np.zeros_like(y))],
        f"isothermal equilibrium rho0 exp(-y/H), P = rho c^2: rho0 = {s.density:g}, c = {s.sound_speed:g}, "
        f"H = c^2/g0 = {scale:.4g}", coordinate=height, axis="height y" if d == 2 else "height x", stem="height")


def _radial_bins(particle_count: int, dimension: int) -> int:
    return int(np.clip(round(particle_count ** (1.0 / dimension) / 2.0), 20, 100))


def radial_profiles(run: RunData, index: int, spec: RadialSpec | None = None) -> dict | None:
    """The radial data of snapshot ``index``: ``{"time", "r" (N,), "panels": {name: {"values" (N,),
    "bin_r", "bin_mean", "bin_count", "exact_r", "exact", "l1"}}}``; None for scenes without one.

    Bins: equal width on [0, r_max], plain means (``warp_sph.validation.metrics.radial_profile``).
    l1: mean |f_i - f_exact(r_i)| over the particles with r < r_max (and inside the valid radius).
    """
    from ..validation.metrics import l1_error, radial_profile

    spec = spec or radial_spec(run)
    if spec is None:
        return None
    snap = run.snapshot(index)
    d = len(spec.centre)
    if spec.coordinate is not None:
        r, unit = spec.coordinate(snap.positions[:, :d])
    else:
        offsets = snap.positions[:, :d] - spec.centre
        if spec.box is not None:
            offsets = offsets - spec.box * np.round(offsets / spec.box)
        r = np.linalg.norm(offsets, axis=1)
        unit = np.divide(offsets, r[:, None], out=np.zeros_like(offsets), where=r[:, None] > 0.0)
    live = ~frozen_mask(snap)
    bins = _radial_bins(int(live.sum()), d)
    valid = spec.valid_radius(snap.time)
    r_exact = [np.linspace(spec.r_max * 1e-4 if spec.coordinate is None else 0.0, spec.r_max, 1000)]
    for b in spec.breaks(snap.time):
        if 0.0 < b < spec.r_max:
            r_exact.append(b * np.array([1.0 - 1e-9, 1.0, 1.0 + 1e-9]))
    r_exact = np.unique(np.concatenate(r_exact))
    inside = live & (r < spec.r_max) & (r < valid if valid is not None else True)
    panels = {}
    for panel in spec.panels:
        values = np.asarray(panel.particle_values(snap, r, unit), dtype=np.float64)
        bin_r, bin_mean, bin_count = radial_profile(r[live], values[live], spec.r_max, bins)
        exact = panel.exact(r_exact, snap.time)
        l1 = None
        if exact is not None and inside.any():
            l1 = l1_error(values[inside], panel.exact(r[inside], snap.time))
        panels[panel.name] = {"label": panel.label, "values": values, "bin_r": bin_r, "bin_mean": bin_mean,
                              "bin_count": bin_count, "exact_r": r_exact if exact is not None else None,
                              "exact": None if exact is None else np.asarray(exact, dtype=np.float64), "l1": l1}
    return {"time": snap.time, "index": index, "r": r, "live": live, "panels": panels, "r_max": spec.r_max,
            "valid_radius": valid, "solution": spec.solution, "particles": int(live.sum()), "axis": spec.axis,
            "stem": spec.stem}


def draw_radial_profiles(fig, run: RunData, index: int, limits: dict | None = None,
                         data: dict | None = None) -> dict | None:
    """Radial profiles of snapshot ``index`` against the scene's analytic solution; None (nothing
    drawn) for scenes without one. Each panel: particles as dots, binned means (line with markers,
    gid ``"binned"``), the exact solution (black line, gid ``"exact"``)."""
    data = data or radial_profiles(run, index)
    if data is None:
        return None
    fig.clf()
    names = list(data["panels"])
    axes = fig.subplots(len(names), 1, sharex=True, squeeze=False).ravel()
    r, live = data["r"], data["live"]
    shown = live & (r <= data["r_max"])
    for ax, name in zip(axes, names):
        panel = data["panels"][name]
        ax.plot(r[shown], panel["values"][shown], ".", ms=2, color="tab:blue", alpha=0.45, label="SPH particles",
                rasterized=True)
        (binned,) = ax.plot(panel["bin_r"], panel["bin_mean"], "-o", ms=2.5, lw=1.2, color="tab:orange",
                            label="binned mean")
        binned.set_gid("binned")
        if panel["exact"] is not None:
            (exact,) = ax.plot(panel["exact_r"], panel["exact"], "-", lw=1.2, color="black", label="exact", zorder=3)
            exact.set_gid("exact")
        if data["valid_radius"] is not None and data["valid_radius"] < data["r_max"]:
            ax.axvline(data["valid_radius"], color="0.5", ls="--", lw=0.8,
                       label="edge of the valid region" if ax is axes[0] else None)
        ylabel = panel["label"]
        if panel["l1"] is not None:
            ax.set_title(f"L1 = {panel['l1']:.3g}", fontsize="small", loc="right")
        ax.set_ylabel(ylabel)
        if limits and name in limits:
            ax.set_ylim(*limits[name])
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel(data.get("axis", "r"))
    axes[-1].set_xlim(0.0, data["r_max"])
    axes[0].legend(loc="best", fontsize="small", markerscale=2)
    fig.suptitle(f"{run.name}: t = {data['time']:.4g}, {data['particles']} particles\n{data['solution']}",
                 fontsize="medium")
    return data


def radial_limits(datas: list[dict]) -> dict[str, tuple[float, float]]:
    limits: dict[str, tuple[float, float]] = {}
    for data in datas:
        shown = data["live"] & (data["r"] <= data["r_max"])
        for name, panel in data["panels"].items():
            merge_limits(limits, name, panel["values"][shown])
            if panel["exact"] is not None:
                merge_limits(limits, name, panel["exact"])
    return {name: padded(*lim) for name, lim in limits.items()}


def radial_figure(run, index: int = -1):
    """A matplotlib Figure of the radial profiles of one snapshot (None for scenes without them)."""
    run = as_run_data(run)
    data = radial_profiles(run, index % len(run.entries))
    if data is None:
        return None
    fig = new_figure((6.4, 2.3 * len(data["panels"]) + 1.0))
    fig.warp_sph_info = draw_radial_profiles(fig, run, data["index"], data=data)
    return fig
