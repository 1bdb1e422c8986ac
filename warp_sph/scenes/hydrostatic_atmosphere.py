"""Isothermal atmosphere at rest in a uniform field g = -g0 y_hat, between reflecting walls (1D or 2D).

    rho(y) = rho0 exp(-y / H),   P(y) = rho(y) c^2,   H = c^2 / g0,   0 <= y <= height

c is the isothermal sound speed `sound_speed`; g0 comes from `[physics.gravity]` (external =
"uniform", g = [0, -g0], or [-g0] in 1D), so the field is given once. In 2D the x axis is periodic
with period `width`. Particles have equal masses and follow the profile by the inverse cumulative
mass M(y) = rho0 H (1 - exp(-y / H)) (see _stratified.py): `lattice = "mapped"` keeps the same
number of particles per row (rows are exact translates, so no horizontal force arises, at the price
of an anisotropic spacing dy / dx ~ rho_mid / rho(y)); "isotropic" varies the count per row.
Frozen wall layers `wall_radii` interaction radii thick continue the profile below y = 0 and above
the column.

The gas is adiabatic (entropy formulation) with the scene's gamma: an isothermal profile with
gamma > 1 is convectively stable (Brunt-Vaisala frequency N^2 = (g0 / H)(1 - 1/gamma)). Entropies
are set from the hydrostatic integral of the initial SPH density (see _stratified.py), so the state
is the equilibrium of the discretised density; nothing is relaxed or damped. The equilibrium is
not stable forever: the mapped lattice's anisotropic rows (0.53 to 1.43 times the hexagonal row
spacing for the default e-fold column) carry a horizontal lattice instability that round-off seeds.
Measured at resolution 64 (M6 quintic, eta = 1, adaptive h), max |v| / c: float64 0.45 % at t = 4
(5 sound crossings), 0.65 % at t = 6, 1.3 % at t = 7; float32 1.2 % already at t = 2.5. The M4
cubic spline (eta = 1.2) grows it faster (4 % of c by t ~ 4 at resolution 32, float64), the Wendland
C2 and C4 kernels at their recommended eta faster still (in the stretched top rows).

The analytic profile is `Scene.info["profile"]` (compare with warp_sph.analysis.stratified.profile_l1).
"""

import math
import numpy as np

from ..initial_conditions import InitialConditions, Scene
from ..schema import ConfigError, Table, at_least, minimum, option, positive
from ..smoothing import get_smoothing_kernel
from ..smoothing.config import smoothing_lengths
from . import _stratified as strat

NAME = "hydrostatic_atmosphere"
MIN_RESOLUTION = 8
MIN_COLUMNS = 10
"""Found by trying the shipped config: in 1D up to 6 the particles are so heavy that the top wall layer
needs more mass than the atmosphere holds above the column (M(y) -> rho0 H: the rows cannot be placed),
8 builds; in 2D up to resolution 18 (9 columns at scene.width = 0.5) the adaptive h near the top
exceeds the periodic limit width / (2 x support), 19 and 20 (10 columns) build: 2D needs 10 columns,
resolution 20 at the default width."""
DESCRIPTION = "isothermal atmosphere at rest in a uniform field, periodic in x, frozen walls top and bottom"


class SceneConfig(Table):
    dimension: int = option(2, "1 (a vertical column) or 2 (periodic in x)", choices=(1, 2))
    resolution: int = option(64, "1D: particles per unit length at mid-height; 2D: columns per unit width (the "
                             "mid-height rows are a hexagonal packing of that spacing)", unit="1/length",
                             check=minimum(MIN_RESOLUTION, "below it the wall layers cannot be placed (2D needs "
                                           f"{MIN_COLUMNS} columns: 20 at scene.width = 0.5)"))
    density: float = option(1.0, "rho0 at y = 0", unit="mass/length^d", check=positive)
    sound_speed: float = option(1.0, "isothermal sound speed c: P = rho c^2, H = c^2 / g0", unit="length/time",
                                check=positive)
    height: float = option(1.0, "height of the gas column", unit="length", check=positive)
    width: float = option(0.5, "2D: period in x", unit="length", check=positive)
    lattice: str = option("mapped", "2D: mapped (same count per row, spacing dy ~ 1/rho) or isotropic (count per row "
                          "from the local density)", choices=strat.LATTICES)
    refinements: int = option(0, "passes that refine the row pressures to the discrete hydrostatic equilibrium "
                              "of the rows (see _stratified.py); 0: the hydrostatic integral of the SPH density",
                              check=at_least(0))
    wall_radii: float = option(3.0, "thickness of each wall layer in interaction radii (kernel support x h)",
                               check=at_least(2.0))


def profile(s: SceneConfig, g0: float):
    """(rho(y), P(y), M(y)) of the isothermal atmosphere; M is the mass per unit width below y."""
    scale = s.sound_speed**2 / g0

    def density(y):
        return s.density * np.exp(-np.asarray(y, dtype=float) / scale)

    def pressure(y):
        return density(y) * s.sound_speed**2

    def cumulative(y):
        return s.density * scale * (1.0 - np.exp(-np.asarray(y, dtype=float) / scale))

    return density, pressure, cumulative


def _setup(config):
    """Field, profile, particle mass, lattice and wall thicknesses of the column (no particles yet)."""
    s = config.scene
    d = s.dimension
    g0 = strat.uniform_gravity(config, d)
    density, pressure, cumulative = profile(s, g0)
    rho_mid = float(density(0.5 * s.height))
    rho_top = float(density(s.height))
    if d == 1:
        width, columns = 1.0, 1
        mass = rho_mid / s.resolution
    else:
        width = s.width
        # m = rho_mid dx dy_mid with the hexagonal row ratio at mid-height.
        spacing = 1.0 / s.resolution
        columns = max(1, int(round(width / spacing)))
        spacing = width / columns
        mass = rho_mid * spacing * strat.HEX_ROW_RATIO * spacing
        if s.lattice == "isotropic":
            columns = None
    kernel = get_smoothing_kernel(config.smoothing.kernel)
    rho_bottom = float(density(0.0))
    wall_bottom = s.wall_radii * kernel.support * strat.smoothing_length_at(config, mass, rho_bottom, rho_top, d)
    wall_top = s.wall_radii * kernel.support * strat.smoothing_length_at(config, mass, rho_top, rho_top, d)
    return {"g0": g0, "density": density, "pressure": pressure, "cumulative": cumulative, "width": width,
            "columns": columns, "mass": mass, "kernel": kernel, "wall_bottom": wall_bottom, "wall_top": wall_top}


COUNT_IS_ESTIMATE = True
SETUP_EVALUATES = True  # the hydrostatic pressure comes from an SPH density evaluation


def particle_count(config) -> int:
    """An estimate (the rows are not marched): the mass of gas and walls over the particle mass."""
    p = _setup(config)
    return strat.estimate_count(p["cumulative"], config.scene.height, p["width"], p["mass"], p["wall_bottom"],
                                p["wall_top"])


def build(config) -> Scene:

    s = config.scene
    d = s.dimension
    if d == 2 and round(s.width * s.resolution) < MIN_COLUMNS:
        least = int(np.ceil((MIN_COLUMNS - 0.5) / s.width))
        raise ConfigError("scene.resolution", s.resolution, (
            f"too low in 2D: {round(s.width * s.resolution)} columns across scene.width = {s.width}, fewer than "
            f"{MIN_COLUMNS}: h near the top of the column then exceeds the periodic limit of the box; use "
            f"scene.resolution >= {least}"))
    p = _setup(config)
    g0, density, pressure, cumulative = p["g0"], p["density"], p["pressure"], p["cumulative"]
    width, columns, mass, kernel = p["width"], p["columns"], p["mass"], p["kernel"]
    wall_bottom, wall_top = p["wall_bottom"], p["wall_top"]
    scale_height = s.sound_speed**2 / g0
    try:
        column = strat.build_column(cumulative, density, s.height, width, mass, d, columns, wall_bottom, wall_top)
    except strat.ProfileTooShort as err:
        raise ConfigError("scene.resolution", s.resolution, (
            f"too low: the particles are so heavy that the top wall layer ({wall_top:.4g} thick) needs more mass "
            f"than the atmosphere holds above the column ({err}); use scene.resolution >= {MIN_RESOLUTION}")) from None
    count = len(column.positions)
    masses = np.full(count, mass)
    y = column.positions[:, -1]
    domain = strat.column_domain(column, width, d, margin=max(wall_bottom, wall_top))
    zero_velocity = np.zeros((count, d))
    guess = InitialConditions(column.positions, zero_velocity, masses, pressure(y) / density(y) ** config.eos.gamma,
                              smoothing_lengths(config.smoothing, masses, density(y), d), domain, column.frozen)
    eq = strat.hydrostatic_equilibrium(guess, column, config, g0, 0.0, float(pressure(0.0)),
                                       config.eos.gamma, s.refinements)
    strat.check_width(eq, width, kernel.support)
    if not np.all(eq.row_pressure > 0.0):
        raise ConfigError("scene.wall_radii", s.wall_radii,
                          "the hydrostatic pressure of the top wall layer falls to zero: use thinner walls")
    entropies = eq.row_pressure[column.row] / eq.density**config.eos.gamma
    initial = InitialConditions(column.positions, zero_velocity, masses, entropies, eq.smoothing_length, domain,
                                column.frozen)
    info = {
        "profile": {"density": density, "pressure": pressure},
        "scale_height": scale_height,
        "g0": g0,
        "gas_column": (column.bottom, column.top),
        "wall_extent": (float(column.rows.lower_edges[0]), float(column.rows.upper_edges[-1])),
        "sound_speed": s.sound_speed,
        "sound_crossing_time": column.top / (math.sqrt(config.eos.gamma) * s.sound_speed),
        "initial_sph_density": eq.density,
        "equilibrium_residuals": eq.residuals,
        "wall_rows": (column.gas_rows.start, len(column.rows.heights) - column.gas_rows.stop),
    }
    return Scene(initial, info=info)
