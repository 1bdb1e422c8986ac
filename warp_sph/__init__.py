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

from .config import Config, Tables, load_config  # noqa: E402
from .initial_conditions import Domain, InitialConditions, Scene  # noqa: E402
from .physics.gravity import GravityConfig  # noqa: E402
from .physics.viscosity import ViscosityConfig  # noqa: E402
from .scenes import build_scene  # noqa: E402
from .run_series import read_run  # noqa: E402
from .simulation import NonFiniteStateError, Simulation  # noqa: E402

__all__ = [
    "Config",
    "Domain",
    "GravityConfig",
    "InitialConditions",
    "NonFiniteStateError",
    "Scene",
    "Simulation",
    "Tables",
    "ViscosityConfig",
    "__version__",
    "build_scene",
    "load_config",
    "read_run",
]
