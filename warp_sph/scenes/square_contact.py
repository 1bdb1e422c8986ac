"""A static contact discontinuity in 2D (Saitoh & Makino 2013, Sec. 4.2; Hopkins 2013, Sec. 4.1): a dense
region (a square or a disc, `shape`) at rest in a periodic unit box, at the same pressure as the gas
around it.

    rho = contrast inside, 1 outside;  P = pressure everywhere;  v = velocity everywhere
The exact solution is the initial state moved with `velocity` (Galilean invariance; zero: at rest).
A formulation with a pressure blip at the contact (density_entropy) rounds the region and stirs the
gas around it; a density-independent one (pressure_entropy, physics/formulation.py) keeps it.

`lattice`:
    equal_spacing: one square lattice of `resolution` per unit length, masses m = rho dx^2 (unequal
                   masses, equal spacing: the pressure-entropy weights are then exactly uniform);
    equal_mass:    the dense region on its own lattice of spacing dx / contrast^(1/2), so that the
                   masses are (nearly) equal: the outer lattice's points inside the region are
                   removed, the inner lattice's outside it; each region's masses sum to its exact mass.
`info["inside"]` flags the particles that start in the dense region (scene.region_mask tells which
positions lie in it), for the shape metric: the share of them still inside it.
"""

import numpy as np

from ..initial_conditions import Domain, InitialConditions, Scene
from ..schema import Table, at_least, greater_than, option, positive
from ..smoothing.config import smoothing_lengths

NAME = "square_contact"
DESCRIPTION = "2D static contact: a dense square or disc in pressure equilibrium, periodic unit box"
MIN_RESOLUTION = 16
"""The region (size 0.5) spans 8 spacings at 16; tried 16, 24, 32 to t = 0.5: all run."""
SHAPES = ("square", "disc")
LATTICES = ("equal_spacing", "equal_mass")


class SceneConfig(Table):
    resolution: int = option(64, "particles per unit length of the outer gas", check=at_least(MIN_RESOLUTION))
    contrast: float = option(4.0, "density inside / density outside (the outside has density 1)",
                             check=greater_than(0.0))
    pressure: float = option(2.5, "the uniform pressure", unit="pressure", check=positive)
    shape: str = option("square", "the dense region: square (side size) or disc (diameter size), centred",
                        choices=SHAPES)
    size: float = option(0.5, "side of the square or diameter of the disc", unit="length", check=positive)
    lattice: str = option("equal_spacing", "equal_spacing: one lattice, masses rho dx^2; equal_mass: the dense "
                          "region on a lattice finer by contrast^(1/2), (nearly) equal masses", choices=LATTICES)
    velocity: tuple[float, float] = option((0.0, 0.0), "uniform velocity of all the gas (a moving contact)",
                                           unit="length/time")


def region_mask(config, positions: np.ndarray) -> np.ndarray:
    """True for positions inside the dense region (at t = 0; move them back by velocity t first)."""
    s = config.scene
    d = np.asarray(positions, dtype=np.float64) - 0.5
    d -= np.round(d)  # the periodic image nearest the centre
    half = 0.5 * s.size
    if s.shape == "square":
        return np.all(np.abs(d) < half, axis=1)
    return np.sum(d * d, axis=1) < half * half


def _lattice(resolution: int) -> np.ndarray:
    axis = (np.arange(resolution) + 0.5) / resolution
    return np.stack(np.meshgrid(axis, axis, indexing="ij"), axis=-1).reshape(-1, 2)


def _particles(config):
    """Positions, densities and masses of the set-up (numpy only)."""
    s = config.scene
    outer = _lattice(s.resolution)
    cell = 1.0 / s.resolution**2
    if s.lattice == "equal_spacing":
        inside = region_mask(config, outer)
        density = np.where(inside, s.contrast, 1.0)
        return outer, density, density * cell, inside
    inner_resolution = max(1, int(round(s.resolution * np.sqrt(s.contrast))))
    inner = _lattice(inner_resolution)
    inner = inner[region_mask(config, inner)]
    outer = outer[~region_mask(config, outer)]
    area_inside = s.size**2 if s.shape == "square" else np.pi * (0.5 * s.size) ** 2
    positions = np.concatenate([inner, outer])
    inside = np.concatenate([np.ones(len(inner), bool), np.zeros(len(outer), bool)])
    density = np.where(inside, s.contrast, 1.0)
    masses = np.where(inside, s.contrast * area_inside / max(len(inner), 1), (1.0 - area_inside) / len(outer))
    return positions, density, masses, inside


def particle_count(config) -> int:
    """Exact: the lattice points `build` keeps (counted on the numpy lattices)."""
    return len(_particles(config)[0])


def build(config) -> Scene:
    s = config.scene
    positions, density, masses, inside = _particles(config)
    count = len(positions)
    velocities = np.tile(np.asarray(s.velocity, dtype=np.float64), (count, 1))
    initial = InitialConditions(
        positions=positions,
        velocities=velocities,
        masses=masses,
        entropies=s.pressure / density**config.eos.gamma,
        smoothing_lengths=smoothing_lengths(config.smoothing, masses, density, 2),
        domain=Domain((0.0, 0.0), (1.0, 1.0), (True, True)),
    )
    return Scene(initial, info={"inside": inside, "contrast": s.contrast, "pressure": s.pressure})
