"""warp_sph: GPU-first smoothed particle hydrodynamics for compressible gas on NVIDIA Warp.

    from warp_sph import Simulation
    sim = Simulation.from_config("configs/sod.toml")
    sim.run(0.2)
    density = sim.get("density")

The names below are imported when first used (module `__getattr__`), so that `import warp_sph.config`
does not load the engine through this package.
"""

from importlib import import_module
from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("warp-sph")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.1.0+source"

_PUBLIC = {
    "Config": ".config", "Tables": ".config", "load_config": ".config",
    "Domain": ".initial_conditions", "InitialConditions": ".initial_conditions", "Scene": ".initial_conditions",
    "GravityConfig": ".physics.gravity", "ViscosityConfig": ".physics.viscosity",
    "build_scene": ".scenes", "read_run": ".run_series",
    "NonFiniteStateError": ".simulation", "Simulation": ".simulation",
}

__all__ = sorted([*_PUBLIC, "__version__"])


def __getattr__(name: str):
    if name in _PUBLIC:
        value = getattr(import_module(_PUBLIC[name], __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_PUBLIC))
