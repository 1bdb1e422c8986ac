"""What every validation problem shares: running a config to a list of times, the result dict, orders.

Each problem's function returns a dict (JSON-ready except for the ``plot`` entry, which holds numpy arrays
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
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import warp as wp

from ...config import load_config
from ...simulation import NonFiniteStateError, Simulation
from ..metrics import convergence_orders

BASE_COLUMNS = [
    ["resolution", "resolution", "d"],
    ["particles", "particles", "d"],
    ["steps", "steps", "d"],
    ["build_s", "build s", ".2f"],
    ["wall_s", "wall s", ".2f"],
]


@dataclass(frozen=True)
class Problem:
    """One validation problem module as the registry (warp_sph.validation.problems) sees it."""

    kind: str
    """result["kind"] of its results: the report draws them with `figure`."""
    runs: dict
    """problem name -> function(resolutions=None, device=None, quick=False, configs_dir=None, t_end=None, log=None)."""
    figure: Callable
    """(pyplot, result) -> the report's matplotlib Figure of result["plot"] (not None)."""
    settings: dict
    """Its SETTINGS entries: default and quick resolutions (and end times where it sets them)."""


def settings_for(settings: dict, key: str, quick: bool) -> dict:
    """A copy of settings[key]'s quick or default entry."""
    return dict(settings[key]["quick" if quick else "default"])


def config_path(name: str, configs_dir) -> Path:
    if configs_dir is None:
        raise ValueError(f"validation problem {name!r}: pass configs_dir, the directory of its config file "
                         f"{name}.toml (the repository's configs/)")
    path = Path(configs_dir) / f"{name}.toml"
    if not path.is_file():
        raise FileNotFoundError(f"validation config {path} not found")
    return path


def display_path(path: Path) -> str:
    """The config as the report names it: its directory and file name (configs/sod.toml)."""
    path = Path(path)
    return f"{path.parent.name}/{path.name}"


def log_line(log, message: str):
    if log is not None:
        log(message)


def run_simulation(config: Path, overrides: list[str], device, checkpoints, on_checkpoint=None):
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


def resolution_overrides(resolution: int, t_end: float | None) -> list[str]:
    """--set overrides for one resolution, and the end time when the caller chose one."""
    overrides = [f"scene.resolution={resolution}"]
    if t_end is not None:
        overrides.append(f"time.t_end={t_end}")
    return overrides


def config_t_end(config: Path, overrides) -> float:
    return float(load_config(config, overrides=overrides).time.t_end)


def base_result(problem, kind, config, device, t_end, resolution_meaning, definitions, columns):
    return {
        "problem": problem,
        "kind": kind,
        "config": display_path(config),
        "device": str(wp.get_device(device) if device not in (None, "auto") else wp.get_device()),
        "t_end": t_end,
        "resolution_meaning": resolution_meaning,
        "definitions": definitions,
        "columns": BASE_COLUMNS + columns,
        "runs": [],
        "summary": {},
        "plot": {},
    }


def add_orders(runs, keys):
    """run[k]["order_<key>"] = order between run k-1 and k (None for the first)."""
    resolutions = [r["resolution"] for r in runs]
    for key in keys:
        orders = convergence_orders(resolutions, [r.get(key, math.nan) for r in runs])
        runs[0][f"order_{key}"] = None
        for run, order in zip(runs[1:], orders):
            run[f"order_{key}"] = order


def nan_metrics(record, keys):
    for key in keys:
        record.setdefault(key, math.nan)


def radial_density_figure(plt, result: dict):
    """The figure of a blast or implosion (sedov, noh): particle and binned density against r over the
    exact solution and its shock radius."""
    plot = result["plot"]
    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.plot(plot["r"], plot["density"], ".", ms=1, color="0.6", alpha=0.5, label="particles")
    ax.plot(plot["r_bins"], plot["density_bins"], "o-", ms=3, color="C0",
            label=f"binned SPH N={plot['resolution']}")
    ax.plot(plot["r_exact"], plot["density_exact"], "k-", lw=1, label="exact")
    ax.axvline(plot["shock_radius_exact"], color="C3", lw=0.8, ls=":", label="exact shock radius")
    ax.set_xlabel("r")
    ax.set_ylabel("density")
    ax.legend()
    ax.set_title(f"{result['problem']} at t = {plot['time']:g}")
    return fig
