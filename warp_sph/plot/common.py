"""What every figure kind shares: the run directory as the plots read it (RunData), the errors,
the optional dependencies, the names of the fields on the axes and the shared axis limits."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..run_series import RunReadError, RunSeries, Snapshot, read_run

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

COMPONENTS = {"x": 0, "y": 1, "z": 2}


class PlotError(ValueError):
    """The run directory or a plot option cannot be used (no sim.pvd, unknown field, ...)."""


class MissingDependencyError(RuntimeError):
    """matplotlib (or pillow, for --movie) is not installed."""


def require_matplotlib():
    try:
        import matplotlib  # noqa: F401
        from matplotlib.figure import Figure
    except ImportError as err:
        raise MissingDependencyError(
            "plotting needs matplotlib, an optional dependency of warp-sph: "
            "pip install 'warp-sph[plot]' (or pip install matplotlib)"
        ) from err
    return Figure


def require_pillow():
    try:
        import PIL  # noqa: F401
    except ImportError as err:
        raise MissingDependencyError(
            "--movie writes an animated GIF with matplotlib's PillowWriter, which needs pillow: "
            "pip install pillow (the PNG plots do not need it; run without --movie)"
        ) from err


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

    def statistics(self) -> dict[str, np.ndarray] | None:
        return self.series.statistics()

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
    from ..analysis.riemann import ExactRiemannSolution, RiemannState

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
    if base in data and data[base].ndim == 2 and axis in COMPONENTS and COMPONENTS[axis] < data[base].shape[1]:
        return data[base][:, COMPONENTS[axis]]
    vectors = [name for name, v in data.items() if v.ndim == 2]
    choices = sorted(data) + [f"{v}_{c}" for v in vectors for c in "xyz"[: max(dimension, 1)]]
    raise PlotError(f"--field {field!r}: the snapshots have no such array; choose one of {', '.join(choices)}")


def field_label(field: str, dimension: int) -> str:
    if field == "velocity" and dimension > 1:
        return r"speed $|v|$"
    if field in LABELS:
        return LABELS[field]
    return field.replace("_", " ")


def frozen_mask(snap: Snapshot) -> np.ndarray:
    return snap["frozen"].astype(bool) if "frozen" in snap else np.zeros(snap.particle_count, dtype=bool)


def padded(lo: float, hi: float, fraction: float = 0.05) -> tuple[float, float]:
    span = hi - lo
    if not span > 0:
        span = abs(hi) if hi != 0 else 1.0
    return lo - fraction * span, hi + fraction * span


def merge_limits(limits: dict, key, values) -> None:
    values = np.asarray(values, dtype=np.float64)
    values = values[np.isfinite(values)]
    if values.size:
        lo, hi = limits.get(key, (np.inf, -np.inf))
        limits[key] = (min(lo, float(values.min())), max(hi, float(values.max())))


def new_figure(size):
    Figure = require_matplotlib()
    return Figure(figsize=size, layout="constrained")


def as_run_data(run) -> RunData:
    """A RunData from what a figure function is given: a RunData, the RunSeries of warp_sph.read_run, or
    a run directory (or its sim.pvd)."""
    if isinstance(run, RunData):
        return run
    if isinstance(run, RunSeries):
        return RunData(run, exact_solution(run.config))
    if not isinstance(run, (str, os.PathLike)):
        raise TypeError(f"a figure needs a run: the result of warp_sph.read_run, or a run directory; got "
                        f"{type(run).__name__}")
    return load_run(run)
