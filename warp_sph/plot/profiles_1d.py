"""1D runs: the density, velocity, pressure and internal energy profiles of a snapshot (plus
``--field``), over the exact Riemann solution of a riemann_1d run; frozen buffer particles grey."""

from __future__ import annotations

import math

import numpy as np

from .common import (
    RunData,
    as_run_data,
    field_label,
    field_values,
    frozen_mask,
    merge_limits,
    new_figure,
    padded,
)

PROFILE_FIELDS = ("density", "velocity", "pressure", "internal_energy")

PROFILE_SIZE = (9.0, 6.5)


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


def _profile_fields(extra_field: str | None) -> list[str]:
    fields = list(PROFILE_FIELDS)
    if extra_field and extra_field not in fields:
        fields.append(extra_field)
    return fields


def _profile_arrays(run: RunData, index: int, extra_field: str | None):
    snap = run.snapshot(index)
    x = snap.positions[:, 0]
    values = {f: field_values(snap.fields, f, 1) for f in _profile_fields(extra_field)}
    return x, frozen_mask(snap), values, snap.time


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


def profile_limits(run: RunData, indices: list[int], extra_field: str | None) -> dict[str, tuple[float, float]]:
    limits: dict[str, tuple[float, float]] = {}
    for i in indices:
        x, frozen, values, time = _profile_arrays(run, i, extra_field)
        x_lo, x_hi = _x_limits(run, x)
        inside = (x >= x_lo) & (x <= x_hi)
        x_exact = np.linspace(x_lo, x_hi, 2001)
        for field, v in values.items():
            merge_limits(limits, field, v[inside] if inside.any() else v)
            exact = _exact_values(run, field, x_exact, time)
            if exact is not None:
                merge_limits(limits, field, exact)
    return {f: padded(*lim) for f, lim in limits.items()}


def profile_figure(run, index: int = -1, field: str | None = None):
    """A matplotlib Figure of the 1D profiles of one snapshot; ``fig.warp_sph_info`` is draw_profiles' dict."""
    run = as_run_data(run)
    fig = new_figure(PROFILE_SIZE)
    fig.warp_sph_info = draw_profiles(fig, run, index % len(run.entries), field)
    return fig
