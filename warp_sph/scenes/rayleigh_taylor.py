"""2D Rayleigh-Taylor instability: heavy gas on light gas in a uniform field, walls top and bottom.

The standard SPH set-up (geometry, densities, field, gamma and the smoothed interface of Abel 2011,
MNRAS 413, 271, and Hopkins 2015, MNRAS 450, 53): domain [0, 1/2] x [0, 1], periodic in x,
gamma = 1.4, g = -1/2 y_hat (from `[physics.gravity]`),

    rho(y) = rho_1 + (rho_2 - rho_1) / (1 + exp(-(y - y_i) / Delta))     (rho_1 = 1 below, rho_2 = 2 above)
    P(y)   = P_i - g0 int_{y_i}^y rho dy'      (hydrostatic; P_i = 2.5 at the interface y_i = 1/2)

The sharp-interface limit (Delta = 0) of P is the familiar P = 2.5 - g0 rho (y - 1/2); with Delta > 0
the integral keeps the smoothed profile in equilibrium (Delta = 0.025 by default). The seed has the
form of the Athena test's (Stone et al. 2008, ApJS 178, 137; P_i = 2.5 is also its value), centred
on the interface and on the box:

    v_y = A (1 + cos(k (x - width/2))) (1 + cos(3 pi (y - y_i))) / 4   for |y - y_i| < 1/3, else 0

with k = 2 pi modes / width (4 pi: one wavelength across the box) and A = 0.025. Linear theory for a
sharp interface: growth rate sqrt(A_t k g0), Atwood number A_t = (rho_2 - rho_1)/(rho_2 + rho_1) = 1/3;
the smoothed interface grows more slowly (warp_sph.analysis.stratified.rt_linear_growth_rate solves
the diffuse-profile eigenproblem).

`seed = "eigenmode"` instead starts the divergence-free velocity field of the sharp-interface mode,
v = A exp(-k |y - y_i|) (sign(y - y_i) sin, cos)(k (x - width/2)): it sends out no sound, so the
mode amplitude follows the linear cosh(sigma t) from the start (what the tests and the validation
runner measure).

Particles: `lattice = "uniform"` (default) puts every particle on one hexagonal packing of spacing
1 / resolution and lets the masses carry the profile, m_i ~ rho(y_i) (as the kelvin_helmholtz scene
does; mass ratio rho_2 / rho_1); "mapped" and "isotropic" give equal masses on rows placed by the
inverse cumulative mass (see _stratified.py). Measured at resolution 32 (P_i = 1, eigenmode seed,
cosh-fitted rate over 0 <= t <= 2.4; theory 1.147): uniform 0.78, isotropic 0.65 (the rows' seams,
where the count per row changes, push sideways), mapped 0.52 (the rows' anisotropy). Frozen wall layers
`wall_radii` interaction radii thick continue the uniform states below y = 0 and above y = height.
Entropies come from the hydrostatic integral of the initial SPH density, refined by `refinements`
passes to the discrete equilibrium of the rows (_stratified.py): at resolution 64 the largest row
residual falls from 1.06 (2 g0) to 6e-4.

What to expect from standard SPH here: its spurious surface tension at the contact (~ P h) resists
the mode. With the M6 quintic spline at eta = 1, adaptive h and no viscosity, the cosh-fitted
growth rate of the eigenmode seed over 0 <= t <= 2 at the standard P_i = 2.5 is 0 at resolution 32
(the mode decays), 0.59 at 48, 0.75 at 64 and 0.86 at 96 (validation/RESULTS.md), against 1.147 for
the incompressible diffuse-interface theory (0.79 of the sharp 1.447). The M4 cubic spline at eta = 1.2 behaves as an elastic solid at these amplitudes (a steady
cellular flow of |v| = 0.01 oscillates with a period of ~0.6 instead of persisting) and does not
grow the mode at 64 either (uniform packing, eigenmode seed).
"""

import math
import numpy as np

from ..initial_conditions import InitialConditions, Scene
from ..schema import ConfigError, Table, at_least, minimum, option, positive
from ..smoothing import get_smoothing_kernel
from ..smoothing.config import smoothing_lengths
from . import _stratified as strat

NAME = "rayleigh_taylor"
DESCRIPTION = "2D Rayleigh-Taylor instability (Abel 2011; Hopkins 2015): heavy over light gas, walls top and bottom"
MIN_RESOLUTION = 14
"""Found by trying the shipped config: up to 13 the adaptive h of the light gas exceeds the periodic
limit width / (2 x support) (scene.width error); from 14 it builds. The mode grows only from ~48
(0 at 32, 0.59 at 48: see above)."""


class SceneConfig(Table):
    resolution: int = option(64, "particles per unit length in the light (lower) gas", unit="1/length",
                             check=minimum(MIN_RESOLUTION, "below it (at scene.width = 0.5) h exceeds the periodic "
                                           "limit of the box; the instability itself grows from ~48"))
    width: float = option(0.5, "period in x", unit="length", check=positive)
    height: float = option(1.0, "height of the gas column", unit="length", check=positive)
    interface: float = option(0.5, "height y_i of the interface", unit="length",
                              check=positive)
    density_bottom: float = option(1.0, "rho_1, the light gas below", check=positive)
    density_top: float = option(2.0, "rho_2, the heavy gas above", check=positive)
    pressure: float = option(2.5, "P_i, the pressure at the interface", check=positive)
    interface_width: float = option(0.025, "Delta of the Fermi profile rho_1 + (rho_2 - rho_1) / "
                                    "(1 + exp(-(y - y_i)/Delta)); 0: a sharp step", unit="length", check=at_least(0.0))
    perturbation: float = option(0.025, "amplitude A of the seed v_y", unit="length/time")
    seed: str = option("athena", "athena: v_y = A (1 + cos k(x - width/2)) (1 + cos 3 pi (y - y_i)) / 4 "
                       "(|y - y_i| < 1/3); eigenmode: the divergence-free sharp-interface mode, "
                       "v = A exp(-k |y - y_i|) "
                       "(sign(y - y_i) sin, cos)(k (x - width/2))", choices=("athena", "eigenmode"))
    modes: int = option(1, "wavelengths of the seed across the width: k = 2 pi modes / width",
                        check=at_least(1))
    lattice: str = option("uniform", "uniform: one hexagonal packing, masses m ~ rho(y); equal masses: mapped (same "
                          "count per row, spacing dy ~ 1/rho) or isotropic (count per row from the local density)",
                          choices=("uniform",) + strat.LATTICES)
    refinements: int = option(20, "passes that refine the row pressures to the discrete hydrostatic equilibrium "
                              "of the unperturbed rows (see _stratified.py); 0: the hydrostatic integral of "
                              "the SPH density", check=at_least(0))
    wall_radii: float = option(3.0, "thickness of each wall layer in interaction radii (kernel support x h)",
                               check=at_least(2.0))


def profile(s: SceneConfig, g0: float):
    """(rho(y), P(y), M(y)): density, hydrostatic pressure and mass per unit width below y."""
    rho1, rho2, yi, delta = s.density_bottom, s.density_top, s.interface, s.interface_width

    def softplus_integral(y):
        """int_{y_i}^y of the Fermi function f = 1 / (1 + exp(-(y - y_i)/Delta))."""
        t = np.asarray(y, dtype=float) - yi
        if delta == 0.0:
            return np.maximum(t, 0.0)
        return delta * (np.logaddexp(0.0, t / delta) - math.log(2.0))

    def density(y):
        t = np.asarray(y, dtype=float) - yi
        if delta == 0.0:
            return np.where(t < 0.0, rho1, rho2)
        return rho1 + (rho2 - rho1) * 0.5 * (1.0 + np.tanh(0.5 * t / delta))

    def mass_above_interface(y):
        return rho1 * (np.asarray(y, dtype=float) - yi) + (rho2 - rho1) * softplus_integral(y)

    def pressure(y):
        return s.pressure - g0 * mass_above_interface(y)

    def cumulative(y):
        return mass_above_interface(y) - mass_above_interface(0.0)

    return density, pressure, cumulative


def seed_velocity(s: SceneConfig, positions: np.ndarray) -> np.ndarray:
    x, y = positions[:, 0], positions[:, 1]
    k = 2.0 * math.pi * s.modes / s.width
    t = y - s.interface
    phase = k * (x - 0.5 * s.width)
    if s.seed == "eigenmode":
        decay = s.perturbation * np.exp(-k * np.abs(t))
        return np.stack([np.sign(t) * np.sin(phase) * decay, np.cos(phase) * decay], axis=1)
    vertical = np.where(np.abs(t) < 1.0 / 3.0, 1.0 + np.cos(3.0 * math.pi * t), 0.0)
    vy = s.perturbation * (1.0 + np.cos(phase)) * vertical / 4.0
    return np.stack([np.zeros_like(vy), vy], axis=1)


def _setup(config):
    """Field, profile, particle mass and wall thicknesses (no particles yet)."""
    s = config.scene
    if not s.interface < s.height:
        raise ConfigError("scene.interface", s.interface, f"must lie inside the column (0, scene.height = {s.height})")
    g0 = strat.uniform_gravity(config, 2)
    density, pressure, cumulative = profile(s, g0)
    spacing = 1.0 / s.resolution
    # The light gas's particles sit on a hexagonal packing of spacing 1 / resolution.
    mass = s.density_bottom * strat.HEX_ROW_RATIO * spacing * spacing
    kernel = get_smoothing_kernel(config.smoothing.kernel)
    rho_min = min(s.density_bottom, s.density_top)
    walls = [s.wall_radii * kernel.support * strat.smoothing_length_at(config, mass, rho, rho_min, 2)
             for rho in (s.density_bottom, s.density_top)]
    return g0, density, pressure, cumulative, spacing, mass, kernel, walls


COUNT_IS_ESTIMATE = True
SETUP_EVALUATES = True  # the hydrostatic pressure comes from an SPH density evaluation


def particle_count(config) -> int:
    """An estimate (the rows are not marched): the mass of gas and walls over the particle mass (the
    uniform lattice: its one packing's area)."""
    s = config.scene
    _, _, _, cumulative, _, mass, _, walls = _setup(config)
    if s.lattice == "uniform":
        def cumulative(y):
            return s.density_bottom * np.asarray(y, dtype=float)
    return strat.estimate_count(cumulative, s.height, s.width, mass, *walls)


def build(config) -> Scene:

    s = config.scene
    g0, density, pressure, cumulative, spacing, mass, kernel, walls = _setup(config)
    if s.lattice == "uniform":
        # One packing everywhere; the masses carry the profile (as in kelvin_helmholtz).
        columns = max(1, int(round(s.width / spacing)))
        column = strat.build_column(lambda y: s.density_bottom * np.asarray(y, dtype=float),
                                    lambda y: s.density_bottom, s.height, s.width, mass, 2, columns, *walls)
        masses = mass * density(column.positions[:, 1]) / s.density_bottom
    else:
        columns = None
        if s.lattice == "mapped":
            # The count of the geometric-mean density: rows as anisotropic above as below.
            columns = max(1, int(round(s.width / spacing * (s.density_top / s.density_bottom) ** 0.25)))
        column = strat.build_column(cumulative, density, s.height, s.width, mass, 2, columns, *walls)
        masses = np.full(len(column.positions), mass)
    y = column.positions[:, 1]
    if not float(pressure(y.max())) > 0.0:
        raise ConfigError("scene.pressure", s.pressure, "too small: the hydrostatic pressure falls to "
                          f"{float(pressure(y.max())):.4g} in the top wall layer")
    count = len(y)
    domain = strat.column_domain(column, s.width, 2, margin=max(walls))
    gamma = config.eos.gamma
    guess = InitialConditions(column.positions, np.zeros((count, 2)), masses, pressure(y) / density(y) ** gamma,
                              smoothing_lengths(config.smoothing, masses, density(y), 2), domain, column.frozen)
    eq = strat.hydrostatic_equilibrium(guess, column, config, g0, s.interface, s.pressure,
                                       gamma, s.refinements)
    strat.check_width(eq, s.width, kernel.support)
    if not np.all(eq.row_pressure > 0.0):
        raise ConfigError("scene.pressure", s.pressure, "too small: the wall layer's hydrostatic pressure falls to 0")
    velocities = np.where(column.frozen[:, None], 0.0, seed_velocity(s, column.positions))
    initial = InitialConditions(column.positions, velocities, masses,
                                eq.row_pressure[column.row] / eq.density**gamma, eq.smoothing_length, domain,
                                column.frozen)
    atwood = (s.density_top - s.density_bottom) / (s.density_top + s.density_bottom)
    k = 2.0 * math.pi * s.modes / s.width
    info = {
        "profile": {"density": density, "pressure": pressure},
        "g0": g0,
        "interface": s.interface,
        "wavenumber": k,
        "atwood": atwood,
        "sharp_growth_rate": math.sqrt(atwood * k * g0) if atwood > 0.0 else 0.0,
        "gas_column": (column.bottom, column.top),
        "wall_extent": (float(column.rows.lower_edges[0]), float(column.rows.upper_edges[-1])),
        "light_particles": (y < s.interface) & ~column.frozen,
        "initial_sph_density": eq.density,
        "equilibrium_residuals": eq.residuals,
    }
    return Scene(initial, info=info)
