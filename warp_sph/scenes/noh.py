"""Noh (1987) implosion in 2D or 3D: cold uniform gas streaming at unit speed towards the origin.

rho0 = 1, v = -r_hat, P ~ 0 (a tiny floor keeps the entropy formulation defined). The shock moves out
at (gamma - 1)/2 (1/3 for gamma = 5/3); post-shock density ((gamma+1)/(gamma-1))^d (16 in 2D, 64 in
3D); pre-shock density (1 + t/r)^(d-1). Particles fill the open box [-extent, extent]^d on a lattice;
the gas outside keeps streaming in, so the solution is valid for r < extent - t.
"""

import numpy as np

from ..glass import box_positions
from ..initial_conditions import Domain, InitialConditions, Scene
from ..schema import Table, minimum, option, positive
from ..smoothing.config import smoothing_lengths

NAME = "noh"
DESCRIPTION = "Noh implosion (2D/3D), cold gas converging on the origin, open box"
MIN_RESOLUTION = 8
"""Found by trying the 2D config to t = 0.6: the shocked region (r < 0.7 t/3) holds 0 particles at
resolution 2, 4 at 4, 12 at 6, 24 at 8, with mean density 3.6, 4.8, 6.0 there (16 exact; 10.1 at 16,
12.3 at 24): from 8 the shocked gas is a region of particles, not a few."""


class SceneConfig(Table):
    dimension: int = option(2, "2 or 3", choices=(2, 3))
    resolution: int = option(100, "particles per unit length", check=minimum(
        MIN_RESOLUTION, "below it the shocked region holds only a few particles"))
    extent: float = option(1.0, "half side of the particle box", unit="length", check=positive)
    pressure: float = option(1.0e-6, "ambient pressure floor", check=positive)
    lattice: str = option("cubic", "initial positions: cubic (lattice cell centres) or glass (a periodic glass of as "
                          "many particles scaled to the box, made once and cached: warp-sph glass)",
                          choices=("cubic", "glass"))


def _count_axis(s) -> int:
    return int(round(2 * s.extent * s.resolution))


def particle_count(config) -> int:
    """Exact: the lattice of `build`, (2 extent resolution)^d points."""
    return _count_axis(config.scene) ** config.scene.dimension


def build(config) -> Scene:

    s = config.scene
    d = s.dimension
    count_axis = _count_axis(s)
    spacing = 2 * s.extent / count_axis
    positions = box_positions(d, count_axis, s.lattice, (-s.extent,) * d, 2 * s.extent)
    r = np.linalg.norm(positions, axis=1)
    velocities = -positions / np.maximum(r, 1e-12)[:, None]
    count = len(positions)
    masses = np.full(count, spacing**d)
    density = np.ones(count)
    margin = 2.0 * s.extent
    initial = InitialConditions(
        positions=positions,
        velocities=velocities,
        masses=masses,
        entropies=np.full(count, s.pressure),
        smoothing_lengths=smoothing_lengths(config.smoothing, masses, density, d),
        domain=Domain((-margin,) * d, (margin,) * d, (False,) * d),
    )
    return Scene(initial)
