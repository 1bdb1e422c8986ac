"""Scene: a validated config turned into initial conditions and solver options.

config (TOML) -> Config (validated) -> Scene (particles + options) -> Simulation.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from .config import Config, load_config
from .schema import ConfigError
from .physics.gravity import GravityOptions
from .simulation import InitialConditions, SolverOptions, ViscosityOptions


@dataclass
class Scene:
    config: Config
    initial_conditions: InitialConditions
    solver_options: SolverOptions
    description: str = ""
    exact_solution: object | None = None
    """An object with sample(x, t) -> (density, velocity, pressure), for 1D scenes that have one."""
    info: dict = field(default_factory=dict)


def solver_options(config: Config) -> SolverOptions:
    viscosity = config.physics.viscosity
    return SolverOptions(
        gamma=config.eos.gamma,
        smoothing_kernel=config.smoothing.kernel,
        viscosity=None
        if viscosity is None
        else ViscosityOptions(viscosity.model, viscosity.alpha, viscosity.beta, viscosity.epsilon, viscosity.switch,
                              viscosity.alpha_min, viscosity.decay),
        integrator=config.integrator.scheme,
        cfl=config.time.cfl,
        fixed_dt=config.time.dt,
        precision=config.run.precision,
        sort_interval=config.run.sort_interval,
        check_interval=config.run.check_interval,
        graph=config.run.graph,
        grid_cells_per_radius=config.run.grid_cells_per_radius,
        adaptive_h=config.smoothing.h_mode == "adaptive",
        conductivity=None if config.physics.conductivity is None else config.physics.conductivity.alpha,
        eta=config.smoothing.eta,
        h_tolerance=config.smoothing.tolerance,
        h_iterations=config.smoothing.max_iterations,
        gravity=None if config.physics.gravity is None
        else GravityOptions(**config.physics.gravity.model_dump()),
    )


def smoothing_lengths(config: Config, masses: np.ndarray, densities: np.ndarray, dimension: int) -> np.ndarray:
    """h per particle from the smoothing table: eta (m / rho)^(1/d), per particle or its maximum for all."""
    s = config.smoothing
    spacing = (np.asarray(masses) / np.asarray(densities)) ** (1.0 / dimension)
    if s.h_mode in ("per_particle", "adaptive"):
        # adaptive: this is only the first guess of the h solve.
        if s.h is not None:
            raise ConfigError("smoothing.h", s.h, "only allowed with smoothing.h_mode = 'uniform'")
        return s.eta * spacing
    h = s.h if s.h is not None else s.eta * float(spacing.max())
    return np.full(len(masses), h)


def build_scene(config: Config) -> Scene:
    from .scenes import SCENES

    return SCENES[config.scene_type].build(config)


__all__ = ["Scene", "build_scene", "load_config", "smoothing_lengths", "solver_options"]
