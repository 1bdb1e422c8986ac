"""2D and 3D runs: a map of a field per snapshot, rendered by SPH interpolation onto pixels
(warp_sph.analysis.render); in 3D a slice through the box or the column integral along z."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..run_series import Snapshot
from .common import (
    UNITS,
    PlotError,
    RunData,
    as_run_data,
    field_label,
    field_values,
    frozen_mask,
    new_figure,
    padded,
)

MAP_SIZE = (6.4, 5.4)

DEFAULT_PIXELS = 512

MAP_MODES = ("slice", "column")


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
    from ..analysis.render import periodic_frame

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
            lim = (float(lo[a]), float(hi[a])) if hi[a] > lo[a] else padded(float(lo[a]), float(hi[a]))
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
    from ..analysis.render import render

    values = field_values(snap.fields, field, run.dimension)
    normalise = field != "density" if normalise is None else normalise
    common = dict(extent=frame.extent, pixels=pixels, kernel=run.smoothing_kernel, mode=frame.mode,
                  periodic=frame.periodic, slice_position=frame.slice_position, depth_period=frame.depth_period,
                  device=device)
    particles = (snap.positions, snap["mass"], snap["density"], snap["smoothing_length"])
    image = render(particles[0], values, *particles[1:], normalise=normalise, **common)
    frozen = frozen_mask(snap)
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


def check_positive(snap: Snapshot, field: str, dimension: int) -> None:
    """A log colour scale needs a positive field: PlotError naming the field, the snapshot and its minimum."""
    values = field_values(snap.fields, field, dimension)
    low = float(np.nanmin(values)) if values.size else 1.0
    if not low > 0.0:
        raise PlotError(f"--log: {field!r} has values <= 0 (minimum {low:.6g} at t = {snap.time:.6g}): a logarithmic "
                        f"colour scale needs a positive field; drop --log or choose another --field")


def positive_limits(values) -> tuple[float, float] | None:
    """(min, max) of the finite positive values (a log scale's range), None if there are none."""
    values = np.asarray(values, dtype=np.float64)
    values = values[np.isfinite(values) & (values > 0.0)]
    return (float(values.min()), float(values.max())) if values.size else None


def draw_map(fig, run: RunData, index: int, field: str = "density", limits: tuple[float, float] | None = None,
             frame: MapFrame | None = None, *, mode: str = "slice", pixels=DEFAULT_PIXELS, rendered=None,
             device=None, log: bool = False) -> dict:
    """A map of ``field`` (2D; 3D: the slice through the middle of the box, or with ``mode="column"``
    the column integral along z) of snapshot ``index``, rendered by SPH interpolation.

    ``rendered`` (a :class:`RenderedSnapshot`) skips reading and rendering the snapshot. ``log``: a
    logarithmic colour scale (PlotError for a field with values <= 0; pixels no particle reaches, where
    an unnormalised density is 0, are drawn as those with no value). The frozen particles' region (where they hold at least half of the interpolant) is hatched.
    Returns ``{"time", "index", "particles", "field", "mode", "slice_z", "extent", "pixels",
    "frozen_particles", "image", "frozen_share"}`` (image: the :class:`RenderedMap`; frozen_share
    the frozen particles' fraction of sum V W per pixel, None without frozen particles).
    """
    fig.clf()
    ax = fig.add_subplot()
    frame = frame or map_frame(run, [index], mode)
    if rendered is None:
        snap = run.snapshot(index)
        if log:
            check_positive(snap, field, run.dimension)
        rendered = render_snapshot(run, snap, field, frame, pixels, device=device)
    image, share = rendered.image, rendered.frozen_share
    if log and limits is None:
        limits = positive_limits(image.values)
    vmin, vmax = limits if limits is not None else (None, None)
    import matplotlib
    from matplotlib.colors import LogNorm, Normalize

    cmap = matplotlib.colormaps["viridis"].with_extremes(bad="0.85")  # pixels no particle reaches
    values = image.values
    if log:
        values = np.where(values > 0.0, values, np.nan)  # a density's empty pixels: no value, not a colour
    norm = (LogNorm if log else Normalize)(vmin=vmin, vmax=vmax)
    shown = ax.imshow(values, origin="lower", extent=image.extent, cmap=cmap, norm=norm,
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


def map_figure(run, index: int = -1, field: str = "density", mode: str = "slice", pixels=DEFAULT_PIXELS,
               log: bool = False):
    """A matplotlib Figure of the map (3D: mid-z slice, or ``mode="column"``) of one snapshot (``log``: a
    logarithmic colour scale)."""
    run = as_run_data(run)
    index %= len(run.entries)
    frame = map_frame(run, [index], mode)
    fig = new_figure(map_size(frame.extent))
    fig.warp_sph_info = draw_map(fig, run, index, field, frame=frame, pixels=pixels, log=log)
    return fig
