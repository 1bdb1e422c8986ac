"""Gresho-Chan vortex (Gresho & Chan 1990; the set-up of Springel 2010): a steady, pressure-supported
vortex in a periodic unit square, rho = 1. Errors are measured against the initial state.

    v_phi = 5r (r < 0.2),  2 - 5r (0.2 <= r < 0.4),  0 beyond
    P = 5 + 12.5 r^2 (r < 0.2),  9 + 12.5 r^2 - 20 r + 4 ln(5r) (0.2 <= r < 0.4),  3 + 4 ln 2 beyond
Particles start on a square lattice of `resolution` per unit length, or on a glass of as many
(`lattice = "glass"`, warp_sph.glass).
"""

import numpy as np

from ..analysis.profiles import gresho_pressure, gresho_velocity
from ..glass import box_positions
from ..initial_conditions import Domain, InitialConditions, Scene
from ..schema import Table, at_least, option, positive
from ..smoothing.config import smoothing_lengths

NAME = "gresho"
DESCRIPTION = "2D Gresho-Chan vortex, periodic unit square (steady state)"
MIN_RESOLUTION = 8
"""The vortex (r < 0.4) spans 6 particles at 8; tried 8, 10, 12, 16 to t = 0.5: all run."""


class SceneConfig(Table):
    resolution: int = option(64, "particles per unit length", check=at_least(MIN_RESOLUTION))
    density: float = option(1.0, "uniform density", check=positive)
    lattice: str = option("cubic", "initial positions: cubic (square lattice) or glass (relaxed, isotropic, cached: "
                          "warp-sph glass)", choices=("cubic", "glass"))


def particle_count(config) -> int:
    """Exact: resolution^2 lattice points."""
    return config.scene.resolution ** 2


def build(config) -> Scene:

    s = config.scene
    spacing = 1.0 / s.resolution
    positions = box_positions(2, s.resolution, s.lattice, (0.0, 0.0), 1.0)
    count = len(positions)
    masses = np.full(count, s.density * spacing**2)
    density = np.full(count, s.density)
    pressure = gresho_pressure(positions)
    initial = InitialConditions(
        positions=positions,
        velocities=gresho_velocity(positions),
        masses=masses,
        entropies=pressure / s.density**config.eos.gamma,
        smoothing_lengths=smoothing_lengths(config.smoothing, masses, density, 2),
        domain=Domain((0.0, 0.0), (1.0, 1.0), (True, True)),
        # On a glass the SPH density scatters by ~1 %: A = P / rho_SPH^gamma keeps the pressure, not
        # the density, smooth at t = 0 (the lattice keeps A = P / rho0^gamma, bit for bit as before).
        pressures=pressure if s.lattice == "glass" else None,
    )
    return Scene(initial)
