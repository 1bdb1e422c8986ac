"""Sedov-Taylor point explosion (Sedov 1959) in 2D or 3D, in a periodic box of uniform gas.

Energy E is deposited in the particles within one kernel support of the box centre, weighted by
the kernel, on top of a cold ambient pressure. The shock radius follows
R(t) = xi0 (E t^2 / rho0)^(1/(2+d)) until it nears the box faces (xi0 in docs/references.md).
Run it with adaptive h (both shipped configs do): with uniform h the injected particles cannot expand
below the density of their own kernel term, keep a third of E as heat and the blast falls ~10 %
behind R at every resolution (tests/scenes/test_sedov_blast.py).
Particles start on a cubic lattice of `resolution` per unit length, or on a glass of as many
(`lattice = "glass"`, warp_sph.glass: relaxed once and cached).
"""

import numpy as np

from ..glass import box_positions
from ..initial_conditions import Domain, InitialConditions, Scene
from ..schema import Table, minimum, option, positive
from ..smoothing import get_smoothing_kernel
from ..smoothing.config import smoothing_lengths

NAME = "sedov"
DESCRIPTION = "Sedov-Taylor blast wave in a periodic 2D/3D box"
MIN_RESOLUTION = 8
"""Found by trying (t_end of the shipped configs): the radius of the density peak over the Sedov-Taylor
radius is 1.36 (2D) and 1.26 (3D) at resolution 6, within 10 % from 8 (1.07, 1.09; 0.94 and 1.06 at 10);
below 5 one interaction radius is longer than half the box."""


class SceneConfig(Table):
    dimension: int = option(3, "2 (cylindrical blast) or 3 (spherical)", choices=(2, 3))
    resolution: int = option(32, "particles per unit length", check=minimum(
        MIN_RESOLUTION, "below it the blast wave does not form (the shock radius is 26-36 % off at 6)"))
    box_size: float = option(1.0, "side of the periodic box", unit="length", check=positive)
    density: float = option(1.0, "ambient density rho0", check=positive)
    pressure: float = option(1.0e-5, "ambient pressure", check=positive)
    energy: float = option(1.0, "blast energy E", unit="energy", check=positive)
    lattice: str = option("cubic", "initial positions: cubic (lattice cell centres) or glass (a relaxed, isotropic "
                          "distribution of as many particles, made once and cached: warp-sph glass)",
                          choices=("cubic", "glass"))


def particle_count(config) -> int:
    """Exact: resolution^d lattice (or glass) points."""
    return config.scene.resolution ** config.scene.dimension


def build(config) -> Scene:

    s = config.scene
    d = s.dimension
    spacing = s.box_size / s.resolution
    positions = box_positions(d, s.resolution, s.lattice, (0.0,) * d, s.box_size)
    count = len(positions)
    masses = np.full(count, s.density * spacing**d)
    density = np.full(count, s.density)
    h = smoothing_lengths(config.smoothing, masses, density, d)
    gamma = config.eos.gamma
    kernel = get_smoothing_kernel(config.smoothing.kernel)
    centre = np.full(d, 0.5 * s.box_size)
    r = np.linalg.norm(positions - centre, axis=1)
    weights, _ = kernel.evaluate(r, h, d)
    weights = np.where(r < kernel.support * h, weights, 0.0)
    internal = s.pressure / ((gamma - 1.0) * s.density) + s.energy * weights / np.sum(weights * masses)
    entropies = (gamma - 1.0) * internal / s.density ** (gamma - 1.0)
    initial = InitialConditions(
        positions=positions,
        velocities=np.zeros((count, d)),
        masses=masses,
        entropies=entropies,
        smoothing_lengths=h,
        domain=Domain((0.0,) * d, (s.box_size,) * d, (True,) * d),
        # On a glass the SPH density is rho0 only to ~1 %: give u, so that the entropy comes from the
        # SPH density at t = 0 and the thermal energy is E exactly (on the lattice A is set from rho0,
        # as before: the runs stay bit for bit).
        internal_energies=internal if s.lattice == "glass" else None,
    )
    return Scene(initial, info={"centre": centre.tolist()})
