"""Pictures of a run directory (`warp-sph plot RUN_DIR`): profiles, maps, conserved totals, movies.

    warp-sph plot runs/sod                      # 1D: density/velocity/pressure/internal energy profiles
    warp-sph plot runs/kelvin_helmholtz         # 2D: a density map per snapshot
    warp-sph plot runs/sedov_3d --field pressure --snapshots last
    warp-sph plot runs/kelvin_helmholtz --movie # also an animated GIF of the snapshots

What is drawn depends on the run's dimension (read from the particle positions: VTK points are
always 3D, with y = z = 0 in 1D and z = 0 in 2D):

* 1D: one figure per snapshot with the density, velocity, pressure and specific internal energy
  profiles (plus ``--field`` if it is another array), over the exact solution when the run's
  ``config.toml`` is a ``riemann_1d`` scene (rebuilt with :func:`warp_sph.config.load_config` and
  :class:`warp_sph.analysis.riemann.ExactRiemannSolution`). Frozen buffer particles are grey.
* 2D: one map per snapshot, particles as dots coloured by ``--field``, equal aspect, colourbar.
* 3D: the same map for the slice |z - z_mid| < h_i through the middle of the particle box.
* Always: ``totals.png``, the conserved totals of ``totals.csv`` over time (energies, momentum and
  the relative drift of mass and total energy).

Colour and axis limits are shared by all the snapshots of one call, so the pictures (and the
movie frames) are comparable. ``--field`` takes any point array of the snapshots; a vector array
(``velocity``) gives its magnitude in 2D/3D and its x component in 1D, ``velocity_x``/``_y``/``_z``
one component. Files go to ``RUN_DIR/plots`` unless ``--out`` says otherwise.

matplotlib is an optional dependency (``pip install 'warp-sph[plot]'``); ``--movie`` also needs
pillow, which matplotlib itself depends on. Only ``matplotlib.figure.Figure`` is used, never
pyplot, so plotting never changes the caller's matplotlib backend.
"""

from __future__ import annotations

import csv
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "MissingDependencyError",
    "PlotError",
    "RunData",
    "draw_map",
    "draw_profiles",
    "draw_totals",
    "load_run",
    "map_figure",
    "plot_run",
    "profile_figure",
    "totals_figure",
]

PLOT_DIR = "plots"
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
_COMPONENTS = {"x": 0, "y": 1, "z": 2}
PROFILE_SIZE = (9.0, 6.5)
MAP_SIZE = (6.4, 5.4)
TOTALS_SIZE = (7.0, 7.5)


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
    """The parts of a run directory the plots use; snapshots are read on demand."""

    path: Path
    entries: list[tuple[float, Path]]
    dimension: int
    config: Any | None
    """The run's config.toml as a :class:`warp_sph.config.Config`, or None if it is missing or invalid."""
    config_error: str | None
    exact_solution: Any | None
    """:class:`ExactRiemannSolution` for riemann_1d runs, else None."""

    @property
    def name(self) -> str:
        return self.path.name

    @property
    def times(self) -> list[float]:
        return [t for t, _ in self.entries]

    def snapshot(self, index: int) -> tuple[np.ndarray, dict[str, np.ndarray], float]:
        """(positions (N, 3), point data, time) of the snapshot at position ``index`` of sim.pvd."""
        from .io.vtk import read_snapshot

        time, path = self.entries[index]
        positions, data, _ = read_snapshot(path)
        return positions, data, time

    def totals(self) -> dict[str, np.ndarray] | None:
        """The columns of totals.csv as float arrays, or None if the run has none."""
        path = self.path / "totals.csv"
        if not path.is_file():
            return None
        with open(path, newline="", encoding="utf-8") as f:
            rows = list(csv.DictReader(f))
        if not rows:
            return None
        return {key: np.array([float(row[key]) for row in rows]) for key in rows[0]}

    @property
    def live_domain(self) -> tuple[float, float] | None:
        """[x_min, x_max] of the live particles of a riemann_1d run."""
        if self.config is not None and self.config.scene_type == "riemann_1d":
            return tuple(self.config.scene.domain)
        return None


def load_run(run_dir: str | os.PathLike) -> RunData:
    """Open a run directory written by `warp-sph run` (or its sim.pvd)."""
    from .io.pvd import PvdCollection

    path = Path(run_dir)
    if path.is_file() and path.suffix == ".pvd":
        pvd, path = path, path.parent
    else:
        pvd = path / "sim.pvd"
    if not path.is_dir():
        raise PlotError(f"run directory {str(path)!r} does not exist")
    if not pvd.is_file():
        raise PlotError(f"{str(path)!r} has no sim.pvd: is it a run directory written by `warp-sph run`?")
    try:
        entries = [(t, pvd.parent / f) for t, f in PvdCollection.load(pvd).entries()]
    except Exception as err:  # broken XML
        raise PlotError(f"cannot read {str(pvd)!r}: {err}") from err
    if not entries:
        raise PlotError(f"{str(pvd)!r} lists no snapshots")
    missing = [str(f) for _, f in entries if not f.is_file()]
    if missing:
        raise PlotError(f"{str(pvd)!r} lists snapshots that do not exist: {', '.join(missing[:3])}")

    from .io.vtk import read_snapshot

    positions, _, _ = read_snapshot(entries[0][1])
    dimension = _dimension(positions)

    config, config_error = None, None
    config_path = path / "config.toml"
    if config_path.is_file():
        from .config import load_config
        from .schema import ConfigError

        try:
            config = load_config(config_path)
        except ConfigError as err:  # e.g. a run written by an older schema
            config_error = str(err)
    else:
        config_error = f"{str(config_path)!r} not found"
    return RunData(path, entries, dimension, config, config_error, exact_solution(config))


def _dimension(positions: np.ndarray) -> int:
    if positions.shape[0] == 0:
        return 3
    if not np.any(positions[:, 2]):
        return 1 if not np.any(positions[:, 1]) else 2
    return 3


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


# --------------------------------------------------------------------------------------------------
# drawing into a figure (one function per kind; each clears the figure first)


def _pad(lo: float, hi: float, fraction: float = 0.05) -> tuple[float, float]:
    span = hi - lo
    if not span > 0:
        span = abs(hi) if hi != 0 else 1.0
    return lo - fraction * span, hi + fraction * span


def _profile_fields(extra_field: str | None) -> list[str]:
    fields = list(PROFILE_FIELDS)
    if extra_field and extra_field not in fields:
        fields.append(extra_field)
    return fields


def _profile_arrays(run: RunData, index: int, extra_field: str | None):
    positions, data, time = run.snapshot(index)
    x = positions[:, 0]
    frozen = data["frozen"].astype(bool) if "frozen" in data else np.zeros(len(x), dtype=bool)
    values = {f: field_values(data, f, 1) for f in _profile_fields(extra_field)}
    return x, frozen, values, time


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


def _map_arrays(run: RunData, index: int, field: str):
    positions, data, time = run.snapshot(index)
    values = field_values(data, field, run.dimension)
    xy = positions[:, :2]
    selected = np.ones(len(xy), dtype=bool)
    z_mid = None
    if run.dimension == 3:
        z = positions[:, 2]
        z_mid = 0.5 * (float(z.min()) + float(z.max()))
        h = data["smoothing_length"] if "smoothing_length" in data else np.full(len(z), np.ptp(z) / 50)
        selected = np.abs(z - z_mid) < h
    return xy, values, selected, time, z_mid


def draw_map(fig, run: RunData, index: int, field: str = "density",
             limits: tuple[float, float] | None = None, extent=None) -> dict:
    """A 2D map (or the mid-z slice of a 3D run) of snapshot ``index``, coloured by ``field``."""
    fig.clf()
    ax = fig.add_subplot()
    xy, values, selected, time, z_mid = _map_arrays(run, index, field)
    xy, values = xy[selected], values[selected]
    if extent is None:
        extent = (float(xy[:, 0].min()), float(xy[:, 0].max()), float(xy[:, 1].min()), float(xy[:, 1].max()))
    x0, x1, y0, y1 = extent
    width, height = max(x1 - x0, 1e-300), max(y1 - y0, 1e-300)
    # Marker area ~ one particle's share of the axes, so the map looks filled at any resolution.
    fig_w, fig_h = fig.get_size_inches()
    axes_pt = 0.75 * min(fig_w, fig_h * width / height) * 72.0
    spacing = math.sqrt(width * height / max(len(xy), 1))
    size = max((1.4 * spacing * axes_pt / width) ** 2, 0.05)
    vmin, vmax = limits if limits is not None else (None, None)
    sc = ax.scatter(xy[:, 0], xy[:, 1], c=values, s=size, marker="o", linewidths=0, cmap="viridis",
                    vmin=vmin, vmax=vmax, rasterized=True)
    ax.set_aspect("equal")
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    fig.colorbar(sc, ax=ax, label=field_label(field, run.dimension), shrink=0.9)
    where = "" if z_mid is None else f", slice |z - {z_mid:.3g}| < h"
    ax.set_title(f"{run.name}: t = {time:.4g}{where}, {len(xy)} particles", fontsize="medium")
    return {"time": time, "index": index, "particles": int(len(xy)), "field": field, "slice_z": z_mid}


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


def map_figure(run, index: int = -1, field: str = "density"):
    """A matplotlib Figure of the 2D map (3D: mid-z slice) of one snapshot."""
    run = _run(run)
    fig = _new_figure(MAP_SIZE)
    fig.warp_sph_info = draw_map(fig, run, index % len(run.entries), field)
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


def _profile_limits(run: RunData, indices: list[int], extra_field: str | None) -> dict[str, tuple[float, float]]:
    lo: dict[str, float] = {}
    hi: dict[str, float] = {}
    for i in indices:
        x, frozen, values, time = _profile_arrays(run, i, extra_field)
        x_lo, x_hi = _x_limits(run, x)
        inside = (x >= x_lo) & (x <= x_hi)
        x_exact = np.linspace(x_lo, x_hi, 2001)
        for field, v in values.items():
            parts = [v[inside] if inside.any() else v]
            exact = _exact_values(run, field, x_exact, time)
            if exact is not None:
                parts.append(exact)
            finite = np.concatenate(parts)
            finite = finite[np.isfinite(finite)]
            if finite.size:
                lo[field] = min(lo.get(field, np.inf), float(finite.min()))
                hi[field] = max(hi.get(field, -np.inf), float(finite.max()))
    return {f: _pad(lo[f], hi[f]) for f in lo}


def _map_limits(run: RunData, indices: list[int], field: str):
    vmin, vmax = np.inf, -np.inf
    x0 = y0 = np.inf
    x1 = y1 = -np.inf
    for i in indices:
        xy, values, selected, _, _ = _map_arrays(run, i, field)
        v = values[selected]
        v = v[np.isfinite(v)]
        if v.size:
            vmin, vmax = min(vmin, float(v.min())), max(vmax, float(v.max()))
        p = xy[selected]
        if len(p):
            x0, x1 = min(x0, float(p[:, 0].min())), max(x1, float(p[:, 0].max()))
            y0, y1 = min(y0, float(p[:, 1].min())), max(y1, float(p[:, 1].max()))
    limits = (vmin, vmax) if vmin <= vmax else None
    extent = (x0, x1, y0, y1) if x0 <= x1 and y0 <= y1 else None
    return limits, extent


def plot_run(
    run_dir: str | os.PathLike,
    field: str = "density",
    snapshots: str = "all",
    movie: bool = False,
    out: str | os.PathLike | None = None,
    fps: float = 4.0,
    dpi: int = 110,
    log=None,
) -> dict:
    """Write the PNGs (and with ``movie``, a GIF) of a run directory; return what was written.

    The summary dict has ``run_directory``, ``out_directory``, ``dimension``, ``scene``,
    ``field``, ``exact_solution`` (bool), ``frames`` (one dict per snapshot picture: ``index``,
    ``time``, ``file``, ``particles`` and, in 1D, ``exact`` and ``l1_density``), ``totals``
    (the totals PNG or None), ``movie`` (the GIF or None) and ``files`` (every file written).
    """
    Figure = _require_matplotlib()
    if movie:
        _require_pillow()
    run = load_run(run_dir)
    out_dir = Path(out) if out is not None else run.path / PLOT_DIR
    indices = select_snapshots(snapshots, len(run.entries))
    # Fail on a bad --field before anything is written.
    _, first, _ = run.snapshot(indices[0])
    field_values(first, field, run.dimension)
    out_dir.mkdir(parents=True, exist_ok=True)

    one_d = run.dimension == 1
    stem = "profiles" if one_d else (field if run.dimension == 2 else f"{field}_slice")
    fig = Figure(figsize=PROFILE_SIZE if one_d else MAP_SIZE, layout="constrained")
    if one_d:
        extra = None if field in PROFILE_FIELDS else field
        limits = _profile_limits(run, indices, extra)

        def draw(i):
            info = draw_profiles(fig, run, i, extra, limits)
            return {"exact": any(p["exact"] for p in info["panels"].values()), "l1_density": info["l1_density"],
                    "particles": info["particles"], "time": info["time"]}
    else:
        limits, extent = _map_limits(run, indices, field)

        def draw(i):
            info = draw_map(fig, run, i, field, limits, extent)
            return {"particles": info["particles"], "time": info["time"]}

    writer = None
    movie_path = None
    if movie:
        from matplotlib.animation import PillowWriter

        movie_path = out_dir / f"{stem}.gif"
        writer = PillowWriter(fps=fps)
        writer.setup(fig, str(movie_path), dpi=dpi)

    frames = []
    files = []
    try:
        for i in indices:
            frame = {"index": i, **draw(i)}
            path = out_dir / f"{stem}_{i:05d}.png"
            fig.savefig(path, dpi=dpi)
            if writer is not None:
                writer.grab_frame()
            frame["file"] = str(path)
            frames.append(frame)
            files.append(str(path))
            if log is not None:
                print(f"wrote {path}", file=log)
    finally:
        if writer is not None:
            writer.finish()
    if movie_path is not None:
        files.append(str(movie_path))
        if log is not None:
            print(f"wrote {movie_path} ({len(indices)} frames, {fps:g} frames/s)", file=log)

    totals_path = None
    totals_fig = Figure(figsize=TOTALS_SIZE, layout="constrained")
    if draw_totals(totals_fig, run) is not None:
        totals_path = out_dir / "totals.png"
        totals_fig.savefig(totals_path, dpi=dpi)
        files.append(str(totals_path))
        if log is not None:
            print(f"wrote {totals_path}", file=log)
    return {
        "run_directory": str(run.path),
        "out_directory": str(out_dir),
        "dimension": run.dimension,
        "scene": None if run.config is None else run.config.scene_type,
        "config_error": run.config_error,
        "field": field,
        "exact_solution": run.exact_solution is not None,
        "frames": frames,
        "totals": None if totals_path is None else str(totals_path),
        "movie": None if movie_path is None else str(movie_path),
        "files": files,
    }
