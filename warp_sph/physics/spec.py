"""Compile-time choices of a run and the runtime parameter struct of its kernels."""

import functools
from dataclasses import dataclass

import warp as wp

from ..precision import grid_vector_type, scalar_type, vector_type

VISCOSITY_MODELS = ("monaghan_gingold", "signal_velocity")
VISCOSITY_SWITCHES = ("none", "balsara", "morris_monaghan", "morris_monaghan_balsara")


@dataclass(frozen=True)
class PhysicsSpec:
    """Everything that changes the generated code. Hashable: it keys the kernel caches."""

    dimension: int
    precision: str
    smoothing_kernel: str
    periodic: tuple[bool, ...]
    viscosity: str | None
    """None, or one of VISCOSITY_MODELS."""
    frozen_particles: bool
    """Buffer particles that keep their velocity and entropy (shock-tube ends)."""
    adaptive_h: bool = False
    """Solve h_i = eta (m_i / rho_i)^(1/d) with the density, and add the grad-h terms Omega_i."""
    viscosity_switch: str = "none"
    """One of VISCOSITY_SWITCHES: Balsara's shear limiter, a time-dependent alpha, or both."""
    conductivity: bool = False
    """Artificial conductivity of thermal energy (Price 2008), applied through the entropy."""
    gravity_external: str = "none"
    """Gravity (physics/gravity/): none, uniform or point_mass external field."""
    self_gravity: bool = False
    """Self-gravity (open boundaries only), by `gravity_method`."""
    gravity_softening: str = "plummer"
    """Softening of the self-gravity: plummer or kernel."""
    single_h: bool = False
    """Every particle has the same constant h: the force sweep reads no neighbour h and evaluates
    one kernel gradient per pair instead of two."""
    gravity_method: str = "direct"
    """Self-gravity solver: direct (O(N^2) sum) or tree (Barnes-Hut, physics/gravity/tree.py)."""

    @property
    def gravity(self) -> bool:
        """A gravity sweep is compiled and launched after the force sweep."""
        return self.gravity_external != "none" or self.self_gravity

    @property
    def entropy_changes(self) -> bool:
        """Some term (viscosity or conductivity) changes the entropy: dA/dt is computed and integrated."""
        return self.viscosity is not None or self.conductivity

    @property
    def balsara(self) -> bool:
        return self.viscosity is not None and self.viscosity_switch in ("balsara", "morris_monaghan_balsara")

    @property
    def time_dependent_alpha(self) -> bool:
        return self.viscosity is not None and self.viscosity_switch.startswith("morris_monaghan")

    @property
    def velocity_gradients(self) -> bool:
        """div v and |curl v| are needed (by either switch)."""
        return self.balsara or self.time_dependent_alpha

    def __post_init__(self):
        if self.viscosity is not None and self.viscosity not in VISCOSITY_MODELS:
            raise ValueError(f"viscosity model {self.viscosity!r}: must be one of {', '.join(VISCOSITY_MODELS)}")
        if self.viscosity_switch not in VISCOSITY_SWITCHES:
            raise ValueError(f"viscosity switch {self.viscosity_switch!r}: must be one of {', '.join(VISCOSITY_SWITCHES)}")
        if len(self.periodic) != self.dimension:
            raise ValueError("periodic must have one flag per dimension")


@functools.cache
def physics_parameters_type(dimension: int, precision: str):
    """A wp.struct of the runtime parameters shared by the sweeps (values may change without recompiling)."""
    scalar = scalar_type(precision)
    vec = vector_type(dimension, precision)
    grid_vec = grid_vector_type(precision)

    @wp.struct
    class PhysicsParameters:
        gamma: scalar
        viscosity_alpha: scalar
        viscosity_beta: scalar
        viscosity_epsilon: scalar
        box_lower: vec
        box_length: vec
        grid_lower: grid_vec
        grid_scale: grid_vec
        query_radius: scalar
        grid_max_scale: scalar
        eta: scalar
        h_tolerance: scalar
        h_max: scalar
        h_iterations: int
        alpha_min: scalar
        alpha_decay: scalar
        conductivity_alpha: scalar

    return PhysicsParameters
