"""Shared set-up of stratified scenes in a uniform field g = -g0 y_hat, with frozen wall layers.

Used by `hydrostatic_atmosphere` and `rayleigh_taylor`; not a scene itself.

Equal-mass particles follow a density profile rho(y) by the inverse cumulative mass: with
M(y) = int_0^y rho dy' (mass per unit width), row k of n_k particles occupies the band
[e_k, e_k+1] with M(e_k+1) - M(e_k) = n_k m / width and sits at its mass midpoint,
y_k = M^-1(M(e_k) + n_k m / (2 width)). Two ways to choose n_k:

- "mapped": every row has the same count (a lattice mapped through M^-1 in y). Each row is then a
  translate of a uniform row, so by symmetry no particle feels a horizontal force; the spacing
  dy ~ 1 / rho(y) makes the lattice anisotropic where rho departs from the reference density.
- "isotropic": n_k = round(width / dx_k) with dx_k dy_k = m / rho and dy_k = (sqrt(3)/2) dx_k
  (a hexagonal packing at every height); where n_k changes between rows the lattice has a seam.

Alternate rows are offset by half their spacing. In 1D a "row" is one particle.

Walls: the rows continue beyond the gas column into layers of frozen particles (`frozen`: in the
density and force sums, never kicked or moved) that carry the same profile, so that the SPH pressure
gradient near a wall is that of the interior and the wall holds the gas up. A layer is
`wall_radii` interaction radii (kernel support times h) thick: a wall particle that a gas particle
sees then has a full neighbourhood itself. Wall rows are marched outward from y = 0 and from the row
edge nearest the top of the column, so the gas occupies exactly whole bands.

Pressure (`hydrostatic_equilibrium`): with the SPH density rho_i of the initial particles (one
evaluation of the run's own kernels), the pressure at the row heights is the hydrostatic integral of
that density,

    P(y_k) = P(y_ref) - g0 int_{y_ref}^{y_k} rho_sph(y) dy      (trapezoidal rule between rows),

and each particle's entropy is A_i = P(y_i) / rho_i^gamma. The gas then starts in the equilibrium of
its own SPH density (kernel smoothing of a stratified or stepped profile biases rho_sph against the
analytic rho), not of the analytic profile, which would leave a residual acceleration
g0 (rho_exact - rho_sph) / rho_sph. What remains is the SPH gradient's own error, large at a steep
density step (the RT interface: 2 g0 at resolution 64). Optional refinement passes then correct the
row pressures by the integral of the measured residual, P_k += int rho a_y dy, a relaxation of the
entropies only: positions are never moved and nothing is damped.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..initial_conditions import Domain, InitialConditions
from ..schema import ConfigError

LATTICES = ("mapped", "isotropic")
HEX_ROW_RATIO = math.sqrt(3.0) / 2.0
"""Row spacing over particle spacing of a hexagonal packing."""


def uniform_gravity(config, dimension: int) -> float:
    """g0 of the config's `[physics.gravity]` uniform field, which must point along -y (the last axis)."""
    gravity = config.physics.gravity
    need = (f"scene {config.scene_type!r} needs [physics.gravity] with external = 'uniform' and g pointing "
            f"down the last axis, e.g. g = {[0.0] * (dimension - 1) + [-1.0]}")
    if gravity is None:
        raise ConfigError("physics.gravity", None, need, message=f"config table 'physics.gravity': {need}")
    if gravity.external != "uniform":
        raise ConfigError("physics.gravity.external", gravity.external, need)
    g = tuple(gravity.g)
    if len(g) != dimension or any(c != 0.0 for c in g[:-1]) or not g[-1] < 0.0:
        raise ConfigError("physics.gravity.g", list(g), need)
    if gravity.self_gravity:
        raise ConfigError("physics.gravity.self_gravity", True, f"must be false for scene {config.scene_type!r} "
                          "(its x axis is periodic)")
    return -g[-1]


def smoothing_length_at(config, mass: float, rho: float, rho_min: float, dimension: int) -> float:
    """The h the smoothing table gives a particle of mass `mass` at density `rho` (uniform h: that of
    the lowest density `rho_min`, as scene.smoothing_lengths takes the largest spacing)."""
    s = config.smoothing
    if s.h is not None:
        return s.h
    return s.eta * (mass / (rho_min if s.h_mode == "uniform" else rho)) ** (1.0 / dimension)


EXPANSIONS = 60
"""Bracket widenings of invert_monotone (3^60: beyond any length of a box)."""


class ProfileTooShort(ValueError):
    """A row (or wall row) would need more mass than the profile holds beyond it."""


def invert_monotone(function: Callable[[float], float], target: float, lo: float, hi: float) -> float:
    """y in [lo, hi] with function(y) = target for an increasing function (bisection to round-off).

    The bracket widens (tripling, at most EXPANSIONS times) until it holds the target; a bounded
    function (the isothermal atmosphere's mass M(y) -> rho0 H) may never reach it: ProfileTooShort."""
    f_lo, f_hi = function(lo), function(hi)
    for _ in range(EXPANSIONS):
        if f_lo <= target:
            break
        lo -= 2.0 * (hi - lo)
        f_lo = function(lo)
    for _ in range(EXPANSIONS):
        if f_hi >= target:
            break
        hi += 2.0 * (hi - lo)
        f_hi = function(hi)
    if not f_lo <= target <= f_hi:
        raise ProfileTooShort(f"the profile holds no height where the cumulative mass reaches {target:.6g} "
                              f"(it spans [{f_lo:.6g}, {f_hi:.6g}])")
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            break
        if function(mid) < target:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


@dataclass
class Rows:
    heights: np.ndarray
    """y of each row (increasing)."""
    counts: np.ndarray
    """particles per row."""
    lower_edges: np.ndarray
    upper_edges: np.ndarray


def march_rows(cumulative, density, start: float, stop: float, width: float, mass: float, dimension: int,
               columns: int | None, upward: bool = True) -> Rows:
    """Rows from edge `start` towards `stop` (up or down) until a row's inner edge passes `stop`.

    cumulative(y): mass per unit width below y (any constant offset); density(y): rho. columns: a
    fixed count per row ("mapped"), or None for the isotropic count at each height. In 1D width = 1
    and each row is one particle of mass `mass`.
    """
    heights, counts, lowers, uppers = [], [], [], []
    edge = start
    sign = 1.0 if upward else -1.0
    span = abs(stop - start) + 1.0
    while (edge < stop) if upward else (edge > stop):
        m_edge = cumulative(edge)

        def band(count):
            far = invert_monotone(cumulative, m_edge + sign * count * mass / width, edge - span, edge + span)
            mid = invert_monotone(cumulative, m_edge + sign * 0.5 * count * mass / width, edge - span, edge + span)
            return far, mid

        if dimension == 1:
            count = 1
        elif columns is not None:
            count = columns
        else:
            count = _isotropic_count(density(edge), width, mass)
            # Once more with the density at the band's middle.
            _, mid = band(count)
            count = _isotropic_count(density(mid), width, mass)
        far, mid = band(count)
        heights.append(mid)
        counts.append(count)
        lowers.append(min(edge, far))
        uppers.append(max(edge, far))
        edge = far
    order = slice(None) if upward else slice(None, None, -1)
    return Rows(np.array(heights)[order], np.array(counts, dtype=int)[order], np.array(lowers)[order],
                np.array(uppers)[order])


def estimate_count(cumulative, height: float, width: float, mass: float, wall_bottom: float,
                   wall_top: float) -> int:
    """About how many particles `build_column` makes, without marching the rows: the mass of the
    column from the bottom of the lower wall to the top of the upper one over the particle mass.
    Rows hold whole multiples of the mass, so the count is off by a few rows at most."""
    column_mass = (float(cumulative(height + wall_top)) - float(cumulative(-wall_bottom))) * width
    return max(1, int(round(column_mass / mass)))


def _isotropic_count(rho: float, width: float, mass: float) -> int:
    spacing = math.sqrt(mass / (HEX_ROW_RATIO * rho))
    return max(1, int(round(width / spacing)))


@dataclass
class StratifiedColumn:
    """Particles of a column with walls: gas rows between two frozen wall layers."""

    positions: np.ndarray
    """(N, d); y is the last axis."""
    row: np.ndarray
    """(N,) row index of each particle (rows numbered from the bottom of the lower wall)."""
    frozen: np.ndarray
    """(N,) True for wall particles."""
    rows: Rows
    gas_rows: slice
    """The rows of the gas (the others are wall rows)."""
    bottom: float
    """y of the gas column's lower edge (the bottom wall's surface)."""
    top: float
    """y of the gas column's upper edge (the top wall's surface)."""


def build_column(cumulative, density, height: float, width: float, mass: float, dimension: int,
                 columns: int | None, wall_bottom: float, wall_top: float) -> StratifiedColumn:
    """Rows filling [0, ~height] with gas and wall layers `wall_bottom` below 0 and `wall_top` above the top.

    The gas has the rows whose mass midpoint lies below `height`; its top edge is the nearest row edge.
    """
    up = march_rows(cumulative, density, 0.0, height, width, mass, dimension, columns, upward=True)
    gas_count = int(np.count_nonzero(up.heights < height))
    if gas_count < 1:
        raise ValueError("the gas column holds no row: raise scene.resolution")
    top = float(up.upper_edges[gas_count - 1])
    above = march_rows(cumulative, density, top, top + wall_top, width, mass, dimension, columns, upward=True)
    below = march_rows(cumulative, density, 0.0, -wall_bottom, width, mass, dimension, columns, upward=False)
    rows = Rows(*(np.concatenate([getattr(below, f), getattr(up, f)[:gas_count], getattr(above, f)])
                  for f in ("heights", "counts", "lower_edges", "upper_edges")))
    first_gas = len(below.heights)
    gas_rows = slice(first_gas, first_gas + gas_count)
    positions, row_index = [], []
    for k, (y, n) in enumerate(zip(rows.heights, rows.counts)):
        if dimension == 1:
            positions.append(np.array([[y]]))
        else:
            dx = width / n
            x = (np.arange(n) + 0.5 + 0.5 * (k % 2)) * dx
            positions.append(np.stack([x % width, np.full(n, y)], axis=1))
        row_index.append(np.full(n, k))
    row = np.concatenate(row_index)
    frozen = (row < gas_rows.start) | (row >= gas_rows.stop)
    return StratifiedColumn(np.concatenate(positions), row, frozen, rows, gas_rows, 0.0, top)


def column_domain(column: StratifiedColumn, width: float, dimension: int, margin: float):
    """The box: periodic in x (2D) over [0, width); open in y around the walls, widened by `margin`."""
    y = column.positions[:, -1]
    lo, hi = float(y.min()) - margin, float(y.max()) + margin
    if dimension == 1:
        return Domain((lo,), (hi,), (False,))
    return Domain((0.0, lo), (width, hi), (True, False))


@dataclass
class Equilibrium:
    density: np.ndarray
    """SPH density of each particle (particle order of the column)."""
    smoothing_length: np.ndarray
    row_pressure: np.ndarray
    residuals: list
    """max |row-mean a_y| of the gas rows: after the hydrostatic integral, then after each refinement."""
    capped: int
    """particles whose adaptive h sits at the periodic limit (width / (2 support)): the box is too narrow."""


def hydrostatic_equilibrium(initial, column: StratifiedColumn, config, g0: float, y_ref: float,
                            p_ref: float, gamma: float, refinements: int = 0) -> Equilibrium:
    """Row pressures for the unperturbed column `initial` (velocities ignored; see the module docstring).

    First the hydrostatic integral of the row-mean SPH density; then `refinements` passes of

        P_k += int_{y_ref}^{y_k} rho a_y dy      (a_y: the row-mean residual acceleration of the gas rows)

    each from one force evaluation of the run's own kernels (an Engine built from the run's config):
    for a smooth residual this is the pressure change that cancels it, so the passes converge on the
    discrete equilibrium of rows that are exact translates (the mapped and uniform lattices).
    Positions are never moved.
    """
    from ..engine import Engine  # here, not at the top: loading a config imports no engine

    at_rest = InitialConditions(initial.positions, np.zeros_like(initial.velocities), initial.masses,
                                initial.entropies, initial.smoothing_lengths, initial.domain, initial.frozen)
    sim = Engine(at_rest, config)
    rho = sim.get("density")
    h = sim.get("smoothing_length")
    capped = int(np.count_nonzero(h >= 0.999 * sim.solver.h_limit))
    heights = column.rows.heights
    rho_rows = row_means(column, rho)
    pressure = hydrostatic_pressure(heights, rho_rows, g0, y_ref, p_ref)
    gas = np.zeros(len(heights), dtype=bool)
    gas[column.gas_rows] = True
    ids = sim.state.get_field("particle_id")
    residuals = []
    for iteration in range(refinements + 1):
        # Memory order: the simulation sorts particles by cell.
        sim.state.set_field("entropy", (pressure[column.row] / rho**gamma)[ids])
        sim.integrator.derived_fields_current = False
        a_rows = np.where(gas, row_means(column, sim.get("acceleration")[:, -1]), 0.0)
        residuals.append(float(np.max(np.abs(a_rows[gas]))))
        if iteration == refinements:
            break
        flux = rho_rows * a_rows
        integral = np.concatenate([[0.0], np.cumsum(0.5 * (flux[1:] + flux[:-1]) * np.diff(heights))])
        pressure = pressure + integral - float(np.interp(y_ref, heights, integral))
    return Equilibrium(rho, h, pressure, residuals, capped)


def check_width(equilibrium: Equilibrium, width: float, support: float):
    if equilibrium.capped:
        raise ConfigError("scene.width", width, f"too narrow: {equilibrium.capped} particles need a smoothing length "
                          f"beyond the periodic limit width / (2 x kernel support) = {width / (2 * support):.4g}; "
                          "widen the box, raise scene.resolution or lower smoothing.eta")


def row_means(column: StratifiedColumn, values: np.ndarray) -> np.ndarray:
    """Mean of a per-particle value over each row."""
    sums = np.bincount(column.row, weights=values, minlength=len(column.rows.heights))
    return sums / column.rows.counts


def hydrostatic_pressure(heights: np.ndarray, densities: np.ndarray, g0: float, y_ref: float,
                         p_ref: float) -> np.ndarray:
    """P at `heights` (increasing) from dP/dy = -g0 rho, rho piecewise linear between the heights,
    with P(y_ref) = p_ref (y_ref inside [heights[0], heights[-1]])."""
    y = np.asarray(heights, dtype=float)
    rho = np.asarray(densities, dtype=float)
    integral = np.concatenate([[0.0], np.cumsum(0.5 * (rho[1:] + rho[:-1]) * np.diff(y))])
    at_ref = float(np.interp(y_ref, y, integral))
    return p_ref - g0 * (integral - at_ref)
