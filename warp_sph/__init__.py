"""warp_sph: GPU-first smoothed particle hydrodynamics for compressible gas on NVIDIA Warp.

    from warp_sph import Simulation
    sim = Simulation.from_config("configs/sod.toml")
    sim.run(0.2)
    density = sim.get("density")
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("warp-sph")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.1.0+source"

from .config import Config, load_config  # noqa: E402
from .simulation import InitialConditions, NonFiniteStateError, Simulation, SolverOptions, ViscosityOptions  # noqa: E402

__all__ = [
    "Config",
    "InitialConditions",
    "NonFiniteStateError",
    "Simulation",
    "SolverOptions",
    "ViscosityOptions",
    "__version__",
    "load_config",
]
