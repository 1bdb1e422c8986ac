"""2D Kelvin-Helmholtz instability of McNally, Lyra & Passy (2012, ApJS 201, 18).

Periodic unit square, uniform pressure, a dense central strip 0.25 < y < 0.75 moving against the
outer gas, interfaces smoothed over a length L, seeded with v_y = A sin(2 pi n x).

Particles (`lattice`):
- "stretched" (default): equal masses, every row `resolution` particles wide, alternate rows offset
  by half a spacing, and the rows placed where the cumulative mass int_0^y rho dy reaches equal
  steps, so the row spacing follows 1/rho(y) smoothly through the interfaces: a staggered square
  lattice outside that turns continuously into a 45-degree square lattice of half the cell area in
  the dense strip. No seam: the interface is not also a boundary between two lattices, whose
  mismatch seeds noise exactly where the instability grows (measured: the two-lattice set-up stalls
  at ~40% of the reference M(1.5) at every resolution, README).
- "two_lattices": one square lattice per band (spacing 1/resolution outside,
  1/(resolution sqrt(rho_2/rho_1)) inside, rounded so rows tile the box) and masses
  m_i = rho(y_i) * cell area, the set-up of earlier versions.
With `pressure_equilibrium` the entropies are set from the SPH density at t = 0
(InitialConditions.pressures), so the discrete pressure is uniform to round-off and the interface
starts at rest instead of ringing.
"""

import numpy as np

from ..initial_conditions import Domain, InitialConditions, Scene
from ..schema import Table, at_least, option, positive
from ..smoothing.config import smoothing_lengths

NAME = "kelvin_helmholtz"
DESCRIPTION = "2D Kelvin-Helmholtz instability (McNally, Lyra & Passy 2012), periodic unit square"
MIN_RESOLUTION = 8
"""Two rows per band at 8 (the staggered lattice's least); tried 8, 12, 16 to t = 0.5: all run."""
LATTICES = ("stretched", "two_lattices")


class SceneConfig(Table):
    resolution: int = option(128, "particles per unit length in the outer gas", check=at_least(MIN_RESOLUTION))
    density_outer: float = option(1.0, "rho_1, outside the strip", check=positive)
    density_inner: float = option(2.0, "rho_2, in the strip 0.25 < y < 0.75", check=positive)
    velocity_outer: float = option(0.5, "U_1", unit="length/time")
    velocity_inner: float = option(-0.5, "U_2", unit="length/time")
    pressure: float = option(2.5, "uniform pressure", check=positive)
    interface_width: float = option(0.025, "smoothing length L of the interfaces", check=positive)
    perturbation: float = option(0.01, "amplitude of the seed v_y", unit="length/time")
    wavenumber: int = option(2, "seed v_y = A sin(2 pi n x): n", check=at_least(1))
    lattice: str = option("stretched", "stretched: equal masses, rows spaced by 1/rho(y); two_lattices: one "
                          "lattice per band with masses rho * cell area", choices=LATTICES)
    pressure_equilibrium: bool = option(True, "entropies from the SPH density at t = 0, so the discrete "
                                        "pressure is uniform")


def profile(s: SceneConfig, y: np.ndarray):
    """(density, v_x) of McNally et al. (2012) eq. 1-4 at heights y in [0, 1)."""
    rho_m = 0.5 * (s.density_outer - s.density_inner)
    u_m = 0.5 * (s.velocity_outer - s.velocity_inner)
    L = s.interface_width
    rho = np.empty_like(y)
    vx = np.empty_like(y)
    bands = (
        (y < 0.25, s.density_outer - rho_m * np.exp((y - 0.25) / L), s.velocity_outer - u_m * np.exp((y - 0.25) / L)),
        ((y >= 0.25) & (y < 0.5), s.density_inner + rho_m * np.exp((0.25 - y) / L), s.velocity_inner + u_m * np.exp((0.25 - y) / L)),
        ((y >= 0.5) & (y < 0.75), s.density_inner + rho_m * np.exp((y - 0.75) / L), s.velocity_inner + u_m * np.exp((y - 0.75) / L)),
        (y >= 0.75, s.density_outer - rho_m * np.exp((0.75 - y) / L), s.velocity_outer - u_m * np.exp((0.75 - y) / L)),
    )
    for mask, r, v in bands:
        rho[mask] = r[mask]
        vx[mask] = v[mask]
    return rho, vx


def _lattice(count_x: int, y_lo: float, y_hi: float, rows: int):
    dx = 1.0 / count_x
    dy = (y_hi - y_lo) / rows
    xs = (np.arange(count_x) + 0.5) * dx
    ys = y_lo + (np.arange(rows) + 0.5) * dy
    # Offset alternate rows by half a spacing: a hexagonal-like packing is more stable than square.
    X = xs[None, :] + 0.5 * dx * (np.arange(rows)[:, None] % 2)
    Y = np.broadcast_to(ys[:, None], X.shape)
    return np.stack([X.ravel() % 1.0, Y.ravel()], axis=1), dx * dy


def _lattice_counts(s: SceneConfig) -> tuple[int, int, int, int]:
    """(columns outside, columns inside, rows of each outer band, rows of the strip)."""
    n_outer = s.resolution
    n_inner = int(round(n_outer * np.sqrt(s.density_inner / s.density_outer)))
    # Even row counts keep the staggered rows periodic in y.
    rows_outer = max(2, 2 * int(round(0.25 * n_outer / 2)))
    rows_inner = max(2, 2 * int(round(0.5 * n_inner / 2)))
    return n_outer, n_inner, rows_outer, rows_inner


def _cumulative_mass(s: SceneConfig, samples: int = 20001):
    """(y, int_0^y rho dy) on a fine grid of [0, 1] (the trapezoid rule; the profile is smooth)."""
    y = np.linspace(0.0, 1.0, samples)
    rho, _ = profile(s, y)
    return y, np.concatenate([[0.0], np.cumsum(0.5 * (rho[1:] + rho[:-1]) * np.diff(y))])


def _stretched_rows(s: SceneConfig) -> int:
    """Rows of the stretched lattice: the outer gas's row spacing 1/resolution, an even count."""
    _, cumulative = _cumulative_mass(s)
    return max(2, 2 * int(round(0.5 * cumulative[-1] * s.resolution / s.density_outer)))


def _stretched_lattice(s: SceneConfig):
    """Positions and the common mass of the stretched lattice (see the module docstring)."""
    y, cumulative = _cumulative_mass(s)
    rows = _stretched_rows(s)
    heights = np.interp((np.arange(rows) + 0.5) / rows * cumulative[-1], cumulative, y)
    columns = s.resolution
    xs = (np.arange(columns) + 0.5) / columns
    X = (xs[None, :] + 0.5 / columns * (np.arange(rows)[:, None] % 2)) % 1.0
    Y = np.broadcast_to(heights[:, None], X.shape)
    return np.stack([X.ravel(), Y.ravel()], axis=1), cumulative[-1] / (rows * columns)


def particle_count(config) -> int:
    """Exact: the lattices of `build`, counted from the table."""
    s = config.scene
    if s.lattice == "stretched":
        return _stretched_rows(s) * s.resolution
    n_outer, n_inner, rows_outer, rows_inner = _lattice_counts(s)
    return 2 * n_outer * rows_outer + n_inner * rows_inner


def build(config) -> Scene:

    s = config.scene
    if s.lattice == "stretched":
        positions, mass = _stretched_lattice(s)
        density, vx = profile(s, positions[:, 1])
        masses = np.full(len(positions), mass)
    else:
        n_outer, n_inner, rows_outer, rows_inner = _lattice_counts(s)
        parts = [
            _lattice(n_outer, 0.0, 0.25, rows_outer),
            _lattice(n_inner, 0.25, 0.75, rows_inner),
            _lattice(n_outer, 0.75, 1.0, rows_outer),
        ]
        positions = np.concatenate([p for p, _ in parts])
        cell_area = np.concatenate([np.full(len(p), a) for p, a in parts])
        density, vx = profile(s, positions[:, 1])
        masses = density * cell_area
    vy = s.perturbation * np.sin(2.0 * np.pi * s.wavenumber * positions[:, 0])
    gamma = config.eos.gamma
    initial = InitialConditions(
        positions=positions,
        velocities=np.stack([vx, vy], axis=1),
        masses=masses,
        entropies=np.full(len(positions), s.pressure) / density**gamma,
        smoothing_lengths=smoothing_lengths(config.smoothing, masses, density, 2),
        domain=Domain((0.0, 0.0), (1.0, 1.0), (True, True)),
        pressures=np.full(len(positions), s.pressure) if s.pressure_equilibrium else None,
    )
    return Scene(initial)
