"""Lane-Emden n = 1 polytrope in hydrostatic equilibrium under self-gravity, 3D, open boundaries.

P = K rho^2 (gamma = 2), rho = rho_c sin(xi) / xi with xi = r / alpha, R = pi alpha; for mass M and
radius R: K = 2 G R^2 / pi, rho_c = pi M / (4 R^3) (warp_sph.analysis.self_gravity.LaneEmden1).
Particles have equal masses M / N: a cubic lattice ball of `resolution` points across the diameter,
stretched radially so that the enclosed mass follows M(r) = M (sin xi - xi cos xi) / pi (solved
numerically per particle, see _sphere.py); every particle has entropy A = K, at rest.
No damping or relaxation is applied: the scene tests whether the SPH star stays near equilibrium
from this unrelaxed start (the lattice noise and the kernel-smoothed surface excite small
oscillations; viscosity, if enabled, is the only dissipation).
Needs `[physics.gravity] self_gravity = true` and `eos.gamma = 2`.
"""

import numpy as np

from ..analysis.self_gravity import LaneEmden1
from ..initial_conditions import Domain, InitialConditions, Scene
from ..schema import ConfigError, Table, at_least, option, positive
from ..smoothing.config import smoothing_lengths
from ._sphere import lattice_ball_count, stretched_sphere
from .evrard import require_self_gravity

NAME = "polytrope"
DESCRIPTION = "Lane-Emden n = 1 polytrope (P = K rho^2) in hydrostatic equilibrium under self-gravity, 3D"
MIN_RESOLUTION = 4
"""The lattice ball needs 8 points (32 at 4); tried 4, 5, 6, 8, 10: all run to t_end."""
BOX_RADII = 3.0
"""Half side of the neighbour-grid box in units of R."""


class SceneConfig(Table):
    resolution: int = option(16, "lattice points across the diameter of the uniform sphere that is stretched; "
                             "N ~ (pi/6) resolution^3 (16: 2144 particles)", check=at_least(MIN_RESOLUTION))
    mass: float = option(1.0, "total mass M", unit="mass", check=positive)
    radius: float = option(1.0, "radius R = pi alpha", unit="length", check=positive)


def particle_count(config) -> int:
    """Exact: the points of the lattice ball that is stretched (_sphere.lattice_ball_count)."""
    return lattice_ball_count(config.scene.resolution)


def build(config) -> Scene:

    s = config.scene
    G = require_self_gravity(config, NAME)
    gamma = config.eos.gamma
    if abs(gamma - 2.0) > 1e-12:
        raise ConfigError("eos.gamma", gamma, "must be 2 for the n = 1 polytrope (P = K rho^2)")
    profile = LaneEmden1(s.mass, s.radius, G)
    positions = stretched_sphere(s.resolution, profile.radius_of_mass_fraction)
    count = len(positions)
    masses = np.full(count, s.mass / count)
    density = profile.density(np.linalg.norm(positions, axis=1))
    half = BOX_RADII * s.radius
    initial = InitialConditions(
        positions=positions,
        velocities=np.zeros_like(positions),
        masses=masses,
        entropies=np.full(count, profile.K),
        smoothing_lengths=smoothing_lengths(config.smoothing, masses, density, 3),
        domain=Domain((-half,) * 3, (half,) * 3, (False,) * 3),
    )
    info = {"centre": [0.0, 0.0, 0.0], "G": G, "mass": s.mass, "radius": s.radius, "K": profile.K,
            "central_density": profile.central_density, "dynamical_time": profile.dynamical_time}
    return Scene(initial, info=info)
