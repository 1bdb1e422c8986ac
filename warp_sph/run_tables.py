"""The tables of how a run executes: `[run]` (device and execution, read by engine.py) and
`[integrator]` and `[time]` (the time stepping, read by integrators.py).

They live apart from their readers so that loading a config imports no engine, no integrator and
no parallel layer: this module imports only the schema and the precision names.
"""

from __future__ import annotations

import re

from .precision import PRECISIONS
from .schema import REQUIRED, Check, Table, at_least, in_range, option, positive

GRAPH_MODES = ("auto", "on", "off")
DEVICE_NAME = Check("auto, cpu, cuda or cuda:N",
                    lambda name: name in ("auto", "cpu", "cuda") or re.fullmatch(r"cuda:\d+", name) is not None)
INTEGRATORS = ("leapfrog", "rk2")


class RunConfig(Table):
    """[run]: device and execution."""

    device: str = option("auto", "auto (CUDA if present, else CPU), cpu, cuda, cuda:N", check=DEVICE_NAME)
    precision: str = option("float32", "floating-point precision of all state", choices=PRECISIONS)
    sort_interval: int = option(25, "reorder particles by grid cell every N steps (0: never)", check=at_least(0))
    check_interval: int = option(16, "steps between host checks (clock read and NaN guard)", check=at_least(1))
    graph: str = option("auto", "replay each step as a captured Warp graph (less launch overhead): auto = on for CUDA",
                        choices=GRAPH_MODES)
    grid_cells_per_radius: int = option(1, "neighbour-grid cells per interaction radius: finer cells test fewer "
                                        "candidate pairs but visit more cells", choices=(1, 2, 3))


class IntegratorConfig(Table):
    """[integrator]: the time integrator."""

    scheme: str = option("auto", "auto: leapfrog without viscosity, rk2 with it (or with smoothing.gradient = "
                         "'integral')", choices=("auto",) + INTEGRATORS)

    def resolve(self, velocity_dependent: bool) -> str:
        """The scheme to run: leapfrog is symplectic for the conservative forces; terms whose rates
        depend on the velocity (viscosity, the IA gradient's entropy rate) make its half kicks first
        order in energy, which RK2 keeps second order."""
        if self.scheme == "auto":
            return "rk2" if velocity_dependent else "leapfrog"
        return self.scheme


class TimeConfig(Table):
    """[time] of a Simulation: the time step; `t_end` is the end of a config file's run (None: the caller
    chooses where to stop, as for a Simulation made from arrays)."""

    t_end: float | None = option(None, "end time of the run", unit="time", check=positive)
    cfl: float = option(0.25, "Courant number C in dt = C min_i h_i / v_sig,i", check=in_range(0.0, 10.0, lo_open=True))
    dt: float | None = option(None, "fixed time step instead of the CFL criterion", unit="time", check=positive)


class RunTimeConfig(TimeConfig):
    """[time] of a config file: the run ends at `t_end`, which it must give."""

    t_end: float = option(REQUIRED, "end time of the run", unit="time", check=positive)
