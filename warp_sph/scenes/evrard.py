"""Evrard (1988, MNRAS 235, 911) adiabatic collapse of a cold gas sphere under its own gravity, 3D.

M = R = G = 1 in the standard set-up: rho(r) = M / (2 pi R^2 r) for r < R, u = 0.05 G M / R,
gamma = 5/3, at rest; open boundaries. W(0) = -(2/3) G M^2 / R, E = -0.617 (docs/references.md).
Particles have equal masses M / N: a cubic lattice ball of `resolution` points across the diameter,
stretched radially by r = R (r0 / R)^(3/2) (uniform -> rho ~ 1/r; see _sphere.py).
Each particle's entropy is A_i = (gamma - 1) u / rho_i^(gamma - 1) with its SPH density at t = 0
(InitialConditions.internal_energies, the GADGET-2 convention), so u = 0.05 exactly everywhere and
E_th(0) = M u; with the exact rho(r_i) instead, the kernel-smoothed centre and surface would
start colder (E_th(0) = 0.0466 at N = 899, 0.0479 at N = 4185).
Needs `[physics.gravity] self_gravity = true`; the gravitational constant is physics.gravity.G.
"""

import numpy as np

from ..analysis.self_gravity import evrard_density, evrard_radius
from ..initial_conditions import Domain, InitialConditions, Scene
from ..schema import ConfigError, Table, at_least, option, positive
from ..smoothing.config import smoothing_lengths
from ._sphere import lattice_ball_count, stretched_sphere

NAME = "evrard"
DESCRIPTION = "Evrard (1988) collapse of a cold rho ~ 1/r gas sphere under self-gravity, 3D, open"
MIN_RESOLUTION = 4
"""The lattice ball needs 8 points (32 at 4); tried 4, 5, 6, 8, 10: all run to t_end."""
BOX_RADII = 4.0
"""Half side of the neighbour-grid box in units of R (particles beyond it alias onto its cells: allowed)."""


class SceneConfig(Table):
    resolution: int = option(20, "lattice points across the diameter of the uniform sphere that is stretched; "
                             "N ~ (pi/6) resolution^3 (20: 4185 particles)", check=at_least(MIN_RESOLUTION))
    mass: float = option(1.0, "total mass M", unit="mass", check=positive)
    radius: float = option(1.0, "radius R", unit="length", check=positive)
    internal_energy: float = option(0.05, "specific internal energy u, in units of G M / R", check=positive)


def require_self_gravity(config, scene: str) -> float:
    """physics.gravity.G, or a ConfigError if the config does not enable self-gravity."""
    gravity = config.physics.gravity
    if gravity is None or not gravity.self_gravity:
        raise ConfigError("physics.gravity.self_gravity", False if gravity is None else gravity.self_gravity,
                          f"scene type {scene!r} needs [physics.gravity] with self_gravity = true")
    return gravity.G


def particle_count(config) -> int:
    """Exact: the points of the lattice ball that is stretched (_sphere.lattice_ball_count)."""
    return lattice_ball_count(config.scene.resolution)


def build(config) -> Scene:

    s = config.scene
    G = require_self_gravity(config, NAME)
    gamma = config.eos.gamma
    positions = stretched_sphere(s.resolution, evrard_radius) * s.radius
    count = len(positions)
    masses = np.full(count, s.mass / count)
    r = np.linalg.norm(positions, axis=1)
    density = evrard_density(r, s.mass, s.radius)
    u = s.internal_energy * G * s.mass / s.radius
    entropies = (gamma - 1.0) * u / density ** (gamma - 1.0)
    half = BOX_RADII * s.radius
    initial = InitialConditions(
        positions=positions,
        velocities=np.zeros_like(positions),
        masses=masses,
        entropies=entropies,
        smoothing_lengths=smoothing_lengths(config.smoothing, masses, density, 3),
        domain=Domain((-half,) * 3, (half,) * 3, (False,) * 3),
        internal_energies=np.full(count, u),
    )
    info = {"centre": [0.0, 0.0, 0.0], "G": G, "mass": s.mass, "radius": s.radius,
            "internal_energy": u}
    return Scene(initial, info=info)
