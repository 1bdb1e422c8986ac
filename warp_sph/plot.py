"""Pictures of a run directory (`warp-sph plot RUN_DIR`): profiles, maps, radial profiles against
exact solutions, the Kelvin-Helmholtz mode amplitude, conserved totals, movies.

    warp-sph plot runs/sod                      # 1D: density/velocity/pressure/internal energy profiles
    warp-sph plot runs/kelvin_helmholtz         # 2D: a density map per snapshot and M(t)
    warp-sph plot runs/sedov_3d --field pressure --snapshots last
    warp-sph plot runs/sedov_3d --map column    # 3D: column-integrated maps instead of slices
    warp-sph plot runs/kelvin_helmholtz --movie # also an animated GIF of the maps

What is drawn depends on the scene (config.toml) and the dimension:

* 1D (``riemann_1d`` and any 1D run): one figure per snapshot with the density, velocity, pressure
  and specific internal energy profiles (plus ``--field`` if it is another array), over the exact
  solution for ``riemann_1d`` (:class:`warp_sph.analysis.riemann.ExactRiemannSolution`). Frozen
  buffer particles are grey.
* 2D and 3D: a map per snapshot of ``--field``, rendered by SPH interpolation onto pixels
  (:mod:`warp_sph.analysis.render`, as SPLASH does): the 2D interpolant in 2D, a cross section
  through the middle of the box in 3D (``--map column``: the column integral along z). The frame
  is the box: periodic axes are filled to the edges (periodic images included), open axes span the
  particles. Frozen wall particles are included in the interpolation and their region is hatched.
* ``sedov``, ``noh``, ``gresho``, ``polytrope``: also radial profiles per snapshot against the
  analytic solution, built from the run's config.toml (Sedov: density, pressure, radial velocity
  against :class:`warp_sph.analysis.sedov.SedovSolution`; Noh: density (post-shock 16 in 2D,
  pre-shock (1 + t/r)^(d-1)), radial velocity, pressure; Gresho: v_phi and pressure; polytrope:
  density and pressure against Lane-Emden n = 1). Particles are dots, binned means a line with
  markers, the exact solution a black line.
* ``kelvin_helmholtz``: also ``kh_mode.png``, the McNally et al. (2012) mode amplitude M(t) of
  every snapshot on a log axis, over the reference points of their Fig. 4.
* Always: ``totals.png``, the conserved totals of ``totals.csv`` over time.

Colour and axis limits are shared by all the snapshots of one call, so the pictures (and the
movie frames) are comparable. ``--field`` takes any point array of the snapshots; a vector array
(``velocity``) gives its magnitude in 2D/3D and its x component in 1D, ``velocity_x``/``_y``/``_z``
one component. Maps of fields other than density are normalised interpolants (a constant field is
drawn exactly). Files go to ``RUN_DIR/plots`` unless ``--out`` says otherwise; ``warp-sph run
--overwrite`` removes that folder's pictures with the rest of the old run.

matplotlib is an optional dependency (``pip install 'warp-sph[plot]'``); ``--movie`` also needs
pillow, which matplotlib itself depends on. Only ``matplotlib.figure.Figure`` is used, never
pyplot, so plotting never changes the caller's matplotlib backend. Rendering uses Warp on its
default device (the CPU without a GPU).
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass, field as dataclass_field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .run_series import RunReadError, RunSeries, Snapshot, read_run
from .io.run_directory import PLOT_DIR

__all__ = [
    "KH_REFERENCE",
    "MissingDependencyError",
    "PlotError",
    "RunData",
    "draw_kh_mode",
    "draw_map",
    "draw_profiles",
    "draw_radial_profiles",
    "draw_totals",
    "kh_mode_figure",
    "kh_mode_series",
    "load_run",
    "map_figure",
    "plot_run",
    "profile_figure",
    "radial_figure",
    "radial_profiles",
    "totals_figure",
]

PROFILE_FIELDS = ("density", "velocity", "pressure", "internal_energy")
LABELS = {
    "density": r"density $\rho$",
    "velocity": r"velocity $v_x$",
    "pressure": r"pressure $P$",
    "internal_energy": r"specific internal energy $u$",
    "entropy": r"entropy function $A = P/\rho^\gamma$",
    "smoothing_length": r"smoothing length $h$",
    "mass": r"mass $m$",
}
UNITS = "code units"
_COMPONENTS = {"x": 0, "y": 1, "z": 2}
PROFILE_SIZE = (9.0, 6.5)
MAP_SIZE = (6.4, 5.4)
TOTALS_SIZE = (7.0, 7.5)
KH_SIZE = (6.4, 4.6)
DEFAULT_PIXELS = 512
MAP_MODES = ("slice", "column")
RADIAL_SCENES = ("sedov", "noh", "gresho", "polytrope")

KH_REFERENCE = ((0.0, 0.0100), (0.18, 0.0081), (0.5, 0.0105), (0.8, 0.0269), (1.0, 0.0475), (1.2, 0.0798),
                (1.5, 0.148))
"""(t, M) of McNally, Lyra & Passy (2012, ApJS 201, 18) Fig. 4, the 4096^2 Pencil Code run, as digitised
(docs/references.md): M(0), the minimum near t = 0.18, then up to t = 1.5 where the paper stops."""
KH_REFERENCE_SETUP = {"density_outer": 1.0, "density_inner": 2.0, "velocity_outer": 0.5, "velocity_inner": -0.5,
                      "pressure": 2.5, "interface_width": 0.025, "perturbation": 0.01, "wavenumber": 2}
"""The scene keys of McNally et al.'s set-up (with gamma = 5/3): the reference holds for these only."""


class PlotError(ValueError):
    """The run directory or a plot option cannot be used (no sim.pvd, unknown field, ...)."""


class MissingDependencyError(RuntimeError):
    """matplotlib (or pillow, for --movie) is not installed."""


def _require_matplotlib():
    try:
        import matplotlib  # noqa: F401
        from matplotlib.figure import Figure
    except ImportError as err:
        raise MissingDependencyError(
            "plotting needs matplotlib, an optional dependency of warp-sph: "
            "pip install 'warp-sph[plot]' (or pip install matplotlib)"
        ) from err
    return Figure


def _require_pillow():
    try:
        import PIL  # noqa: F401
    except ImportError as err:
        raise MissingDependencyError(
            "--movie writes an animated GIF with matplotlib's PillowWriter, which needs pillow: "
            "pip install pillow (the PNG plots do not need it; run without --movie)"
        ) from err


# --------------------------------------------------------------------------------------------------
# reading a run


@dataclass
class RunData:
    """A run directory as the plots use it: :class:`warp_sph.io.RunSeries` plus the exact solution."""

    series: RunSeries
    exact_solution: Any | None
    """:class:`ExactRiemannSolution` for riemann_1d runs, else None."""

    @property
    def path(self) -> Path:
        return self.series.path

    @property
    def name(self) -> str:
        return self.series.path.name

    @property
    def entries(self) -> list[tuple[float, Path]]:
        return list(zip(self.series.times.tolist(), self.series.files))

    @property
    def times(self) -> list[float]:
        return self.series.times.tolist()

    @property
    def dimension(self) -> int:
        return self.series.dimension

    @property
    def config(self):
        """The run's config.toml as a :class:`warp_sph.config.Config`, or None if it is missing or invalid."""
        return self.series.config

    @property
    def config_error(self) -> str | None:
        return self.series.config_error

    @property
    def scene_type(self) -> str | None:
        return self.series.scene_type

    @property
    def domain(self):
        return self.series.domain

    @property
    def smoothing_kernel(self) -> str:
        return self.config.smoothing.kernel if self.config is not None else "cubic_spline"

    def snapshot(self, index: int) -> Snapshot:
        return self.series[index]

    def totals(self) -> dict[str, np.ndarray] | None:
        return self.series.totals()

    @property
    def live_domain(self) -> tuple[float, float] | None:
        """[x_min, x_max] of the live particles of a riemann_1d run."""
        if self.config is not None and self.config.scene_type == "riemann_1d":
            return tuple(self.config.scene.domain)
        return None


def load_run(run_dir: str | os.PathLike) -> RunData:
    """Open a run directory written by `warp-sph run` (or its sim.pvd)."""
    try:
        series = read_run(run_dir)
    except RunReadError as err:
        raise PlotError(str(err)) from err
    return RunData(series, exact_solution(series.config))


def exact_solution(config) -> Any | None:
    """The exact Riemann solution of a riemann_1d config (None for other scenes)."""
    if config is None or config.scene_type != "riemann_1d":
        return None
    from .analysis.riemann import ExactRiemannSolution, RiemannState

    s = config.scene
    return ExactRiemannSolution(
        RiemannState(s.left.density, s.left.velocity, s.left.pressure),
        RiemannState(s.right.density, s.right.velocity, s.right.pressure),
        config.eos.gamma,
        s.x0,
    )


def field_values(data: dict[str, np.ndarray], field: str, dimension: int) -> np.ndarray:
    """The scalar drawn for ``field``: a point array, a vector's magnitude (x component in 1D) or one component."""
    if field in data:
        values = data[field]
        if values.ndim == 1:
            return values
        return values[:, 0] if dimension == 1 else np.linalg.norm(values[:, :dimension], axis=1)
    base, _, axis = field.rpartition("_")
    if base in data and data[base].ndim == 2 and axis in _COMPONENTS and _COMPONENTS[axis] < data[base].shape[1]:
        return data[base][:, _COMPONENTS[axis]]
    vectors = [name for name, v in data.items() if v.ndim == 2]
    choices = sorted(data) + [f"{v}_{c}" for v in vectors for c in "xyz"[: max(dimension, 1)]]
    raise PlotError(f"--field {field!r}: the snapshots have no such array; choose one of {', '.join(choices)}")


def field_label(field: str, dimension: int) -> str:
    if field == "velocity" and dimension > 1:
        return r"speed $|v|$"
    if field in LABELS:
        return LABELS[field]
    return field.replace("_", " ")


def _frozen(snap: Snapshot) -> np.ndarray:
    return snap["frozen"].astype(bool) if "frozen" in snap else np.zeros(snap.particle_count, dtype=bool)


def _exact_values(run: RunData, field: str, x: np.ndarray, time: float) -> np.ndarray | None:
    if run.exact_solution is None:
        return None
    rho, u, p = run.exact_solution.sample(x, time)
    gamma = run.config.eos.gamma
    with np.errstate(divide="ignore", invalid="ignore"):
        values = {
            "density": rho,
            "velocity": u,
            "velocity_x": u,
            "pressure": p,
            "internal_energy": np.where(rho > 0, p / ((gamma - 1.0) * rho), 0.0),
            "entropy": np.where(rho > 0, p / rho**gamma, 0.0),
        }
    return values.get(field)


def _pad(lo: float, hi: float, fraction: float = 0.05) -> tuple[float, float]:
    span = hi - lo
    if not span > 0:
        span = abs(hi) if hi != 0 else 1.0
    return lo - fraction * span, hi + fraction * span


def _merge_limits(limits: dict, key, values) -> None:
    values = np.asarray(values, dtype=np.float64)
    values = values[np.isfinite(values)]
    if values.size:
        lo, hi = limits.get(key, (np.inf, -np.inf))
        limits[key] = (min(lo, float(values.min())), max(hi, float(values.max())))


# --------------------------------------------------------------------------------------------------
# 1D profiles


def _profile_fields(extra_field: str | None) -> list[str]:
    fields = list(PROFILE_FIELDS)
    if extra_field and extra_field not in fields:
        fields.append(extra_field)
    return fields


def _profile_arrays(run: RunData, index: int, extra_field: str | None):
    snap = run.snapshot(index)
    x = snap.positions[:, 0]
    values = {f: field_values(snap.fields, f, 1) for f in _profile_fields(extra_field)}
    return x, _frozen(snap), values, snap.time


def _x_limits(run: RunData, x: np.ndarray) -> tuple[float, float]:
    return run.live_domain or (float(x.min()), float(x.max()))


def draw_profiles(fig, run: RunData, index: int, extra_field: str | None = None,
                  limits: dict[str, tuple[float, float]] | None = None) -> dict:
    """1D profiles of snapshot ``index`` (over the exact solution when there is one) into ``fig``.

    Returns ``{"time", "particles", "panels": {field: {"exact": bool, "exact_x", "exact_y"}},
    "l1_density"}``; the exact curves are also the axes' lines labelled ``"exact"``.
    """
    fig.clf()
    x, frozen, values, time = _profile_arrays(run, index, extra_field)
    fields = list(values)
    ncols = 2
    nrows = math.ceil(len(fields) / ncols)
    axes = fig.subplots(nrows, ncols, sharex=True, squeeze=False).ravel()
    for ax in axes[len(fields):]:
        ax.set_visible(False)
    x_lo, x_hi = _x_limits(run, x)
    x_exact = np.linspace(x_lo, x_hi, 2001)
    live = ~frozen
    # Buffers beyond the live domain are off the axes; only those inside it get a legend entry.
    frozen_shown = frozen & (x >= x_lo) & (x <= x_hi)
    info = {"time": time, "index": index, "particles": int(live.sum()), "panels": {}, "l1_density": None}
    for ax, field in zip(axes, fields):
        v = values[field]
        ax.plot(x[live], v[live], ".", ms=3, color="tab:blue", label="SPH")
        if frozen_shown.any():
            ax.plot(x[frozen_shown], v[frozen_shown], ".", ms=3, color="0.6", label="frozen buffer")
        exact = _exact_values(run, field, x_exact, time)
        panel = {"exact": exact is not None, "exact_x": None, "exact_y": None}
        if exact is not None:
            (line,) = ax.plot(x_exact, exact, "-", lw=1.2, color="black", label="exact", zorder=3)
            line.set_gid("exact")
            panel["exact_x"], panel["exact_y"] = x_exact, exact
        info["panels"][field] = panel
        ax.set_ylabel(field_label(field, 1))
        ax.set_xlim(x_lo, x_hi)
        if limits and field in limits:
            ax.set_ylim(*limits[field])
        ax.grid(alpha=0.3)
    for ax in axes[len(fields) - ncols: len(fields)]:
        ax.set_xlabel("x")
        ax.xaxis.set_tick_params(labelbottom=True)
    if run.exact_solution is not None:
        window = live & (x >= x_lo + 0.1 * (x_hi - x_lo)) & (x <= x_hi - 0.1 * (x_hi - x_lo))
        if window.any():
            rho_exact = run.exact_solution.sample(x[window], time)[0]
            info["l1_density"] = float(np.mean(np.abs(values["density"][window] - rho_exact)))
    title = f"{run.name}: t = {time:.4g}, {info['particles']} particles"
    if info["l1_density"] is not None:
        title += f", L1(density) = {info['l1_density']:.3g}"
    fig.suptitle(title)
    axes[0].legend(loc="best", fontsize="small")
    return info


def _profile_limits(run: RunData, indices: list[int], extra_field: str | None) -> dict[str, tuple[float, float]]:
    limits: dict[str, tuple[float, float]] = {}
    for i in indices:
        x, frozen, values, time = _profile_arrays(run, i, extra_field)
        x_lo, x_hi = _x_limits(run, x)
        inside = (x >= x_lo) & (x <= x_hi)
        x_exact = np.linspace(x_lo, x_hi, 2001)
        for field, v in values.items():
            _merge_limits(limits, field, v[inside] if inside.any() else v)
            exact = _exact_values(run, field, x_exact, time)
            if exact is not None:
                _merge_limits(limits, field, exact)
    return {f: _pad(*lim) for f, lim in limits.items()}


# --------------------------------------------------------------------------------------------------
# maps rendered by SPH interpolation (warp_sph.analysis.render)


@dataclass(frozen=True)
class MapFrame:
    """Where a map is drawn: the frame (x0, x1, y0, y1), which drawn axes wrap, and for 3D the
    mode (slice or column), the depth axis and the slice position."""

    extent: tuple[float, float, float, float]
    periodic: tuple[bool, bool]
    mode: str
    axes: tuple[int, int] = (0, 1)
    depth_axis: int | None = None
    slice_position: float | None = None
    depth_period: float | None = None


def map_frame(run: RunData, indices: list[int], mode: str = "slice") -> MapFrame:
    """The frame of the maps of snapshots ``indices``: periodic axes span the box, open axes the
    particles of every one of the snapshots (so all frames of a movie match)."""
    from .analysis.render import periodic_frame

    if mode not in MAP_MODES:
        raise PlotError(f"--map {mode!r}: choose one of {', '.join(MAP_MODES)}")
    d = run.dimension
    axes = (0, 1)
    limits, periodic = periodic_frame(run.domain, axes)
    lo = np.full(d, np.inf)
    hi = np.full(d, -np.inf)
    centre_of_mass = None
    if any(lim is None for lim in limits) or d == 3:
        for i in indices:
            snap = run.snapshot(i)
            p = snap.positions
            if len(p):
                lo, hi = np.minimum(lo, p.min(axis=0)), np.maximum(hi, p.max(axis=0))
                if centre_of_mass is None:
                    centre_of_mass = np.average(p, axis=0, weights=snap["mass"])
    extent = []
    for a, lim in zip(axes, limits):
        if lim is None:
            if not lo[a] <= hi[a]:
                lo[a], hi[a] = 0.0, 1.0
            lim = (float(lo[a]), float(hi[a])) if hi[a] > lo[a] else _pad(float(lo[a]), float(hi[a]))
        extent.extend(lim)
    if d == 2:
        return MapFrame(tuple(extent), periodic, "map", axes)
    domain = run.domain
    depth_periodic = domain is not None and bool(domain.periodic[2])
    if depth_periodic:
        slice_position = 0.5 * (domain.lower[2] + domain.upper[2])
        period = domain.upper[2] - domain.lower[2]
    else:
        # Through the centre of mass (the star, the implosion), not the middle of the particles'
        # range, which a lattice offset or an outlier moves off the centre.
        slice_position = centre_of_mass[2] if centre_of_mass is not None else 0.0
        period = None
    return MapFrame(tuple(extent), periodic, mode, axes, 2, float(slice_position), period)


@dataclass
class RenderedSnapshot:
    """One snapshot's map: ``image`` (a :class:`warp_sph.analysis.render.RenderedMap` of the field),
    ``frozen_share`` (the frozen particles' fraction of sum V W per pixel, None without frozen
    particles) and what the title needs, so that drawing does not read the snapshot again."""

    image: Any
    frozen_share: Any | None
    time: float
    particles: int
    frozen_particles: int


def render_snapshot(run: RunData, snap: Snapshot, field: str, frame: MapFrame, pixels=DEFAULT_PIXELS,
                    normalise: bool | None = None, device=None) -> RenderedSnapshot:
    """Render ``field`` of ``snap`` in ``frame`` (normalised unless it is the density)."""
    from .analysis.render import render

    values = field_values(snap.fields, field, run.dimension)
    normalise = field != "density" if normalise is None else normalise
    common = dict(extent=frame.extent, pixels=pixels, kernel=run.smoothing_kernel, mode=frame.mode,
                  periodic=frame.periodic, slice_position=frame.slice_position, depth_period=frame.depth_period,
                  device=device)
    particles = (snap.positions, snap["mass"], snap["density"], snap["smoothing_length"])
    image = render(particles[0], values, *particles[1:], normalise=normalise, **common)
    frozen = _frozen(snap)
    share = None
    if frozen.any():
        share = render(particles[0], frozen.astype(np.float64), *particles[1:], normalise=True, **common)
    return RenderedSnapshot(image, share, snap.time, snap.particle_count, int(frozen.sum()))


def _map_title(run: RunData, frame: MapFrame, time: float, particles: int) -> str:
    where = ""
    if frame.mode == "slice":
        where = f", slice z = {frame.slice_position:.3g}"
    elif frame.mode == "column":
        where = ", integrated along z"
    return f"{run.name}: t = {time:.4g}{where}, {particles} particles"


def _map_label(field: str, frame: MapFrame, dimension: int, normalised: bool) -> str:
    label = field_label(field, dimension)
    if frame.mode == "column":
        label = rf"column $\int$ {label} dz" if not normalised else f"{label}, column mean"
    return f"{label} ({UNITS})"


def map_size(extent) -> tuple[float, float]:
    """A figure size for a frame of this aspect (a square box gives MAP_SIZE)."""
    x0, x1, y0, y1 = extent
    aspect = (y1 - y0) / (x1 - x0)
    aspect = min(max(aspect, 0.25), 4.0)
    if aspect >= 1.0:
        return (4.6 / aspect + 1.8, 5.4)
    return (6.4, 4.6 * aspect + 0.8)


def draw_map(fig, run: RunData, index: int, field: str = "density", limits: tuple[float, float] | None = None,
             frame: MapFrame | None = None, *, mode: str = "slice", pixels=DEFAULT_PIXELS, rendered=None,
             device=None) -> dict:
    """A map of ``field`` (2D; 3D: the slice through the middle of the box, or with ``mode="column"``
    the column integral along z) of snapshot ``index``, rendered by SPH interpolation.

    ``rendered`` (a :class:`RenderedSnapshot`) skips reading and rendering the snapshot. The
    frozen particles' region (where they hold at least half of the interpolant) is hatched.
    Returns ``{"time", "index", "particles", "field", "mode", "slice_z", "extent", "pixels",
    "frozen_particles", "image", "frozen_share"}`` (image: the :class:`RenderedMap`; frozen_share
    the frozen particles' fraction of sum V W per pixel, None without frozen particles).
    """
    fig.clf()
    ax = fig.add_subplot()
    frame = frame or map_frame(run, [index], mode)
    if rendered is None:
        rendered = render_snapshot(run, run.snapshot(index), field, frame, pixels, device=device)
    image, share = rendered.image, rendered.frozen_share
    vmin, vmax = limits if limits is not None else (None, None)
    import matplotlib

    cmap = matplotlib.colormaps["viridis"].with_extremes(bad="0.85")  # pixels no particle reaches
    shown = ax.imshow(image.values, origin="lower", extent=image.extent, cmap=cmap, vmin=vmin, vmax=vmax,
                      interpolation="nearest", aspect="equal")
    shown.set_gid("map")
    frozen_count = rendered.frozen_particles
    if share is not None:
        from matplotlib.patches import Patch

        xc, yc = image.pixel_centres
        fraction = np.nan_to_num(share.values, nan=0.0)
        if fraction.max() >= 0.5:
            hatched = ax.contourf(xc, yc, fraction, levels=[0.5, 2.0], colors="none", hatches=["////"])
            hatched.set_gid("frozen")
            ax.contour(xc, yc, fraction, levels=[0.5], colors="white", linewidths=0.8)
            ax.legend(handles=[Patch(facecolor="none", edgecolor="black", hatch="////",
                                     label=f"frozen particles ({frozen_count})")],
                      loc="upper right", fontsize="small", framealpha=0.8)
    x0, x1, y0, y1 = image.extent
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    names = "xyz"
    ax.set_xlabel(names[image.axes[0]])
    ax.set_ylabel(names[image.axes[1]])
    fig.colorbar(shown, ax=ax, label=_map_label(field, frame, run.dimension, image.normalised), shrink=0.9)
    ax.set_title(_map_title(run, frame, rendered.time, rendered.particles), fontsize="medium")
    return {"time": rendered.time, "index": index, "particles": rendered.particles, "field": field,
            "mode": frame.mode, "slice_z": frame.slice_position, "extent": image.extent,
            "pixels": image.values.shape[::-1], "frozen_particles": frozen_count, "image": image,
            "frozen_share": share}


# --------------------------------------------------------------------------------------------------
# radial profiles against analytic solutions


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


def _radial_velocity(snap: Snapshot, r: np.ndarray, unit: np.ndarray) -> np.ndarray:
    return np.sum(snap["velocity"] * unit, axis=1)


def _azimuthal_velocity(snap: Snapshot, r: np.ndarray, unit: np.ndarray) -> np.ndarray:
    v = snap["velocity"]
    return unit[:, 0] * v[:, 1] - unit[:, 1] * v[:, 0]


def _scalar(name: str):
    return lambda snap, r, unit: snap[name]


def radial_spec(run: RunData) -> RadialSpec | None:
    """The radial profiles of a sedov, noh, gresho or polytrope run (None for other scenes)."""
    config = run.config
    if config is None or config.scene_type not in RADIAL_SCENES:
        return None
    s, kind = config.scene, config.scene_type
    gamma = config.eos.gamma
    density_label, pressure_label = LABELS["density"], LABELS["pressure"]
    vr_label = r"radial velocity $v_r$"
    if kind == "sedov":
        from .analysis.sedov import SedovSolution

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
        from .analysis.profiles import noh_shock_speed, noh_solution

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
        from .analysis.profiles import gresho_azimuthal_velocity, gresho_pressure_profile

        return RadialSpec(
            np.array([0.5, 0.5]), np.array([1.0, 1.0]), 0.5,
            [RadialPanel("azimuthal_velocity", r"azimuthal velocity $v_\phi$", _azimuthal_velocity,
                         lambda r, t: gresho_azimuthal_velocity(r)),
             RadialPanel("pressure", pressure_label, _scalar("pressure"), lambda r, t: gresho_pressure_profile(r))],
            "Gresho-Chan vortex (steady: the initial profile)", breaks=lambda t: [0.2, 0.4])
    from .analysis.self_gravity import LaneEmden1

    G = config.physics.gravity.G if config.physics.gravity is not None else 1.0
    star = LaneEmden1(s.mass, s.radius, G)
    return RadialSpec(
        np.zeros(3), None, 1.2 * s.radius,
        [RadialPanel("density", density_label, _scalar("density"), lambda r, t: star.density(r)),
         RadialPanel("pressure", pressure_label, _scalar("pressure"), lambda r, t: star.pressure(r)),
         RadialPanel("radial_velocity", vr_label, _radial_velocity, lambda r, t: np.zeros_like(r))],
        f"Lane-Emden n = 1, M = {s.mass:g}, R = {s.radius:g}, G = {G:g} (K = {star.K:.4g})",
        breaks=lambda t: [s.radius])


def _radial_bins(particle_count: int, dimension: int) -> int:
    return int(np.clip(round(particle_count ** (1.0 / dimension) / 2.0), 20, 100))


def radial_profiles(run: RunData, index: int, spec: RadialSpec | None = None) -> dict | None:
    """The radial data of snapshot ``index``: ``{"time", "r" (N,), "panels": {name: {"values" (N,),
    "bin_r", "bin_mean", "bin_count", "exact_r", "exact", "l1"}}}``; None for scenes without one.

    Bins: equal width on [0, r_max], plain means (``warp_sph.validation.metrics.radial_profile``).
    l1: mean |f_i - f_exact(r_i)| over the particles with r < r_max (and inside the valid radius).
    """
    from .validation.metrics import l1_error, radial_profile

    spec = spec or radial_spec(run)
    if spec is None:
        return None
    snap = run.snapshot(index)
    d = len(spec.centre)
    offsets = snap.positions[:, :d] - spec.centre
    if spec.box is not None:
        offsets = offsets - spec.box * np.round(offsets / spec.box)
    r = np.linalg.norm(offsets, axis=1)
    unit = np.divide(offsets, r[:, None], out=np.zeros_like(offsets), where=r[:, None] > 0.0)
    live = ~_frozen(snap)
    bins = _radial_bins(int(live.sum()), d)
    valid = spec.valid_radius(snap.time)
    r_exact = [np.linspace(spec.r_max * 1e-4, spec.r_max, 1000)]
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
            "valid_radius": valid, "solution": spec.solution, "particles": int(live.sum())}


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
    axes[-1].set_xlabel("r")
    axes[-1].set_xlim(0.0, data["r_max"])
    axes[0].legend(loc="best", fontsize="small", markerscale=2)
    fig.suptitle(f"{run.name}: t = {data['time']:.4g}, {data['particles']} particles\n{data['solution']}",
                 fontsize="medium")
    return data


def _radial_limits(datas: list[dict]) -> dict[str, tuple[float, float]]:
    limits: dict[str, tuple[float, float]] = {}
    for data in datas:
        shown = data["live"] & (data["r"] <= data["r_max"])
        for name, panel in data["panels"].items():
            _merge_limits(limits, name, panel["values"][shown])
            if panel["exact"] is not None:
                _merge_limits(limits, name, panel["exact"])
    return {name: _pad(*lim) for name, lim in limits.items()}


# --------------------------------------------------------------------------------------------------
# Kelvin-Helmholtz mode amplitude


def kh_mode_series(run: RunData) -> tuple[np.ndarray, np.ndarray]:
    """(times, M) of every snapshot: :func:`warp_sph.analysis.profiles.kh_mode_amplitude` with the
    particle volumes m / rho and the config's seed wavenumber, as the validation runner measures it."""
    from .analysis.profiles import kh_mode_amplitude

    wavenumber = run.config.scene.wavenumber if run.config is not None and run.scene_type == "kelvin_helmholtz" else 2
    times, amplitudes = [], []
    for snap in run.series:
        times.append(snap.time)
        amplitudes.append(kh_mode_amplitude(snap.positions[:, :2], snap["velocity"][:, 1],
                                            snap["mass"] / snap["density"], wavenumber=wavenumber))
    return np.array(times), np.array(amplitudes)


def _kh_standard_setup(run: RunData) -> bool:
    config = run.config
    if config is None or config.scene_type != "kelvin_helmholtz":
        return False
    same = all(math.isclose(getattr(config.scene, key), value, rel_tol=1e-9) for key, value in KH_REFERENCE_SETUP.items())
    return same and math.isclose(config.eos.gamma, 5.0 / 3.0, rel_tol=1e-9)


def draw_kh_mode(fig, run: RunData, series: tuple[np.ndarray, np.ndarray] | None = None) -> dict:
    """M(t) of the run (line with markers, gid ``"sph"``) over McNally et al.'s reference points
    (gid ``"reference"``), log y axis. Returns ``{"times", "amplitudes", "reference", "standard_setup"}``."""
    times, amplitudes = series if series is not None else kh_mode_series(run)
    fig.clf()
    ax = fig.add_subplot()
    config = run.config
    resolution = f", resolution {config.scene.resolution}" if config is not None and config.scene_type == "kelvin_helmholtz" else ""
    (sph,) = ax.plot(times, amplitudes, "-o", ms=3, lw=1.3, color="tab:blue", label=f"{run.name}{resolution}")
    sph.set_gid("sph")
    standard = _kh_standard_setup(run)
    ref_t, ref_m = np.array(KH_REFERENCE).T
    label = "McNally et al. (2012) Fig. 4, 4096$^2$ Pencil Code (digitised)"
    if not standard:
        label += "\nfor their set-up, which this run's differs from"
    (ref,) = ax.plot(ref_t, ref_m, "s--", ms=5, lw=0.8, color="black", mfc="none", label=label)
    ref.set_gid("reference")
    ax.set_yscale("log")
    ax.set_xlabel("t")
    ax.set_ylabel(f"mode amplitude M ({UNITS})")
    ax.grid(alpha=0.3, which="both")
    ax.legend(loc="upper left", fontsize="small")
    ax.set_title(f"{run.name}: Kelvin-Helmholtz mode amplitude M(t)", fontsize="medium")
    return {"times": times, "amplitudes": amplitudes, "reference": KH_REFERENCE, "standard_setup": standard}


# --------------------------------------------------------------------------------------------------
# totals


def draw_totals(fig, run: RunData) -> dict | None:
    """The conserved totals of totals.csv over time; None (and nothing drawn) if there are none."""
    totals = run.totals()
    if totals is None or "time" not in totals:
        return None
    fig.clf()
    t = totals["time"]
    energies = [k for k in totals if k.endswith("energy")]
    momenta = [k for k in totals if k.startswith("momentum")]
    drifts = [k for k in ("mass", "total_energy") if k in totals]
    others = [k for k in totals if k not in {"time", "step", *energies, *momenta, *drifts}]
    panels = [p for p in (energies, momenta, drifts, others) if p]
    axes = fig.subplots(len(panels), 1, sharex=True, squeeze=False).ravel()
    for ax, keys in zip(axes, panels):
        for key in keys:
            y = totals[key]
            if keys is drifts:
                ref = y[0]
                y = (y - ref) / abs(ref) if ref != 0 else y - ref
                label = f"({key} - initial) / |initial|" if ref != 0 else f"{key} - initial"
            elif keys is momenta:
                # Often zero in total: the change is what conservation is about.
                y = y - y[0]
                label = f"{key} - initial"
            else:
                label = key
            ax.plot(t, y, ".-", ms=4, label=label.replace("_", " "))
        ax.legend(fontsize="small", loc="best")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("energy")
    if momenta:
        axes[panels.index(momenta)].set_ylabel("momentum change")
    if drifts:
        axes[panels.index(drifts)].set_ylabel("relative change")
    axes[-1].set_xlabel("time")
    fig.suptitle(f"{run.name}: conserved totals")
    return {"columns": [k for k in totals if k not in ("time", "step")], "rows": len(t)}


# --------------------------------------------------------------------------------------------------
# convenience figures (notebooks, tests)


def _new_figure(size):
    Figure = _require_matplotlib()
    return Figure(figsize=size, layout="constrained")


def _run(run) -> RunData:
    return run if isinstance(run, RunData) else load_run(run)


def profile_figure(run, index: int = -1, field: str | None = None):
    """A matplotlib Figure of the 1D profiles of one snapshot; ``fig.warp_sph_info`` is draw_profiles' dict."""
    run = _run(run)
    fig = _new_figure(PROFILE_SIZE)
    fig.warp_sph_info = draw_profiles(fig, run, index % len(run.entries), field)
    return fig


def map_figure(run, index: int = -1, field: str = "density", mode: str = "slice", pixels=DEFAULT_PIXELS):
    """A matplotlib Figure of the map (3D: mid-z slice, or ``mode="column"``) of one snapshot."""
    run = _run(run)
    index %= len(run.entries)
    frame = map_frame(run, [index], mode)
    fig = _new_figure(map_size(frame.extent))
    fig.warp_sph_info = draw_map(fig, run, index, field, frame=frame, pixels=pixels)
    return fig


def radial_figure(run, index: int = -1):
    """A matplotlib Figure of the radial profiles of one snapshot (None for scenes without them)."""
    run = _run(run)
    data = radial_profiles(run, index % len(run.entries))
    if data is None:
        return None
    fig = _new_figure((6.4, 2.3 * len(data["panels"]) + 1.0))
    fig.warp_sph_info = draw_radial_profiles(fig, run, data["index"], data=data)
    return fig


def kh_mode_figure(run):
    """A matplotlib Figure of the Kelvin-Helmholtz mode amplitude M(t) of every snapshot."""
    run = _run(run)
    fig = _new_figure(KH_SIZE)
    fig.warp_sph_info = draw_kh_mode(fig, run)
    return fig


def totals_figure(run):
    """A matplotlib Figure of totals.csv (None if the run has no totals)."""
    run = _run(run)
    fig = _new_figure(TOTALS_SIZE)
    info = draw_totals(fig, run)
    return None if info is None else fig


# --------------------------------------------------------------------------------------------------
# the whole run


def select_snapshots(spec: str, count: int) -> list[int]:
    """``all``, ``last``, ``few`` (first, last and two between) or comma-separated indices (negative from the end)."""
    spec = spec.strip()
    if spec == "all":
        return list(range(count))
    if spec == "last":
        return [count - 1]
    if spec == "few":
        return sorted({int(round(i)) for i in np.linspace(0, count - 1, min(count, 4))})
    try:
        indices = [int(part) for part in spec.split(",") if part.strip()]
    except ValueError:
        indices = None
    if not indices:
        raise PlotError(f"--snapshots {spec!r}: expected all, last, few or comma-separated indices such as 0,5,-1")
    bad = [i for i in indices if not -count <= i < count]
    if bad:
        raise PlotError(f"--snapshots {spec!r}: the run has {count} snapshots (indices 0..{count - 1}); got {bad}")
    return sorted({i % count for i in indices})


def plot_kinds(run: RunData) -> list[str]:
    """What `warp-sph plot` draws for this run: "profiles" (1D), "maps", "radial", "kh_mode", "totals"."""
    if run.dimension == 1:
        return ["profiles", "totals"]
    kinds = ["maps"]
    if run.scene_type in RADIAL_SCENES and run.config is not None:
        kinds.append("radial")
    if run.scene_type == "kelvin_helmholtz":
        kinds.append("kh_mode")
    return kinds + ["totals"]


class _Output:
    def __init__(self, out_dir: Path, dpi: int, log):
        self.out_dir, self.dpi, self.log = out_dir, dpi, log
        self.files: list[str] = []

    def save(self, fig, name: str) -> str:
        path = self.out_dir / name
        fig.savefig(path, dpi=self.dpi)
        self.wrote(path)
        return str(path)

    def wrote(self, path, note: str = "") -> None:
        self.files.append(str(path))
        if self.log is not None:
            print(f"wrote {path}{note}", file=self.log)


def plot_run(
    run_dir: str | os.PathLike,
    field: str = "density",
    snapshots: str = "all",
    movie: bool = False,
    out: str | os.PathLike | None = None,
    fps: float = 4.0,
    dpi: int = 110,
    log=None,
    map_mode: str = "slice",
    pixels=DEFAULT_PIXELS,
    device=None,
) -> dict:
    """Write the PNGs (and with ``movie``, a GIF of the maps or 1D profiles) of a run directory.

    The summary dict has ``run_directory``, ``out_directory``, ``dimension``, ``scene``, ``kinds``
    (:func:`plot_kinds`), ``field``, ``exact_solution`` (bool, 1D), ``frames`` (one dict per map or
    1D profile picture: ``index``, ``time``, ``file``, ``particles`` and, in 1D, ``exact`` and
    ``l1_density``), ``radial`` (one dict per radial-profile picture: ``index``, ``time``, ``file``,
    ``l1`` per panel), ``kh_mode`` (the M(t) PNG or None) and ``kh_series`` ((times, M) or None),
    ``totals`` (the totals PNG or None), ``movie`` (the GIF or None) and ``files`` (every file written).
    """
    Figure = _require_matplotlib()
    if movie:
        _require_pillow()
    run = load_run(run_dir)
    out_dir = Path(out) if out is not None else run.path / PLOT_DIR
    indices = select_snapshots(snapshots, len(run.entries))
    kinds = plot_kinds(run)
    # Fail on a bad --field or --map before anything is written.
    field_values(run.snapshot(indices[0]).fields, field, run.dimension)
    if map_mode not in MAP_MODES:
        raise PlotError(f"--map {map_mode!r}: choose one of {', '.join(MAP_MODES)}")
    out_dir.mkdir(parents=True, exist_ok=True)
    output = _Output(out_dir, dpi, log)

    frames: list[dict] = []
    movie_path = None
    one_d = run.dimension == 1
    if one_d:
        extra = None if field in PROFILE_FIELDS else field
        limits = _profile_limits(run, indices, extra)
        fig = Figure(figsize=PROFILE_SIZE, layout="constrained")
        stem = "profiles"

        def draw(i):
            info = draw_profiles(fig, run, i, extra, limits)
            return {"exact": any(p["exact"] for p in info["panels"].values()), "l1_density": info["l1_density"],
                    "particles": info["particles"], "time": info["time"]}
    else:
        frame = map_frame(run, indices, map_mode)
        stem = field if frame.mode == "map" else f"{field}_{frame.mode}"
        # Rendered first so that the colour scale spans every frame; float32 copies are kept
        # (2 MB a frame at 512^2) rather than reading and rendering each snapshot twice.
        rendered = {}
        colour: dict = {}
        for i in indices:
            r = render_snapshot(run, run.snapshot(i), field, frame, pixels, device=device)
            _merge_limits(colour, "map", r.image.values)
            r.image = dataclasses.replace(r.image, values=r.image.values.astype(np.float32),
                                          weights=r.image.weights.astype(np.float32))
            rendered[i] = r
        limits = colour.get("map")
        fig = Figure(figsize=map_size(frame.extent), layout="constrained")

        def draw(i):
            info = draw_map(fig, run, i, field, limits, frame, rendered=rendered.pop(i))
            return {"particles": info["particles"], "time": info["time"]}

    writer = None
    if movie:
        from matplotlib.animation import PillowWriter

        movie_path = out_dir / f"{stem}.gif"
        writer = PillowWriter(fps=fps)
        writer.setup(fig, str(movie_path), dpi=dpi)
    try:
        for i in indices:
            frame_info = {"index": i, **draw(i)}
            frame_info["file"] = output.save(fig, f"{stem}_{i:05d}.png")
            if writer is not None:
                writer.grab_frame()
            frames.append(frame_info)
    finally:
        if writer is not None:
            writer.finish()
    if movie_path is not None:
        output.wrote(movie_path, f" ({len(indices)} frames, {fps:g} frames/s)")

    radial = []
    if "radial" in kinds:
        spec = radial_spec(run)
        datas = [radial_profiles(run, i, spec) for i in indices]
        limits = _radial_limits(datas)
        fig = Figure(figsize=(6.4, 2.3 * len(spec.panels) + 1.0), layout="constrained")
        for data in datas:
            draw_radial_profiles(fig, run, data["index"], limits, data=data)
            path = output.save(fig, f"radial_{data['index']:05d}.png")
            radial.append({"index": data["index"], "time": data["time"], "file": path,
                           "l1": {name: p["l1"] for name, p in data["panels"].items()}})

    kh_path, kh_series = None, None
    if "kh_mode" in kinds:
        fig = Figure(figsize=KH_SIZE, layout="constrained")
        kh_series = kh_mode_series(run)
        draw_kh_mode(fig, run, kh_series)
        kh_path = output.save(fig, "kh_mode.png")

    totals_path = None
    totals_fig = Figure(figsize=TOTALS_SIZE, layout="constrained")
    if draw_totals(totals_fig, run) is not None:
        totals_path = output.save(totals_fig, "totals.png")
    return {
        "run_directory": str(run.path),
        "out_directory": str(out_dir),
        "dimension": run.dimension,
        "scene": run.scene_type,
        "kinds": kinds,
        "config_error": run.config_error,
        "field": field,
        "exact_solution": run.exact_solution is not None,
        "frames": frames,
        "radial": radial,
        "kh_mode": kh_path,
        "kh_series": kh_series,
        "totals": totals_path,
        "movie": None if movie_path is None else str(movie_path),
        "files": output.files,
    }
