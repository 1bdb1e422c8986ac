"""Particle state as a struct of Warp arrays.

Required fields exist in every run; optional fields are allocated only when an enabled piece of
physics or the integrator needs them (`StateLayout`), so a scene pays memory only for what it uses.
Shapes: N particles, d the dimension; "vector" fields have d components.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

from .precision import numpy_dtype, scalar_type, vector_type

# name -> (kind, doc with unit). kind: "vector", "scalar" or "int".
FIELDS = {
    "position": ("vector", "position [length]"),
    "velocity": ("vector", "velocity [length/time]"),
    "mass": ("scalar", "particle mass [mass]"),
    "entropy": ("scalar", "entropic function A = P / rho^gamma [pressure / density^gamma]"),
    "smoothing_length": ("scalar", "smoothing length h [length]"),
    "density": ("scalar", "SPH density sum_j m_j W(r_ij, h_i) [mass/length^d]"),
    "pressure": ("scalar", "P = A rho^gamma [pressure]"),
    "sound_speed": ("scalar", "c = sqrt(gamma P / rho) [length/time]"),
    "acceleration": ("vector", "dv/dt [length/time^2]"),
    "signal_velocity": ("scalar", "max_j v_sig,ij, for the CFL time step [length/time]"),
    "particle_id": ("int", "stable id that survives reordering"),
    # optional
    "entropy_rate": ("scalar", "dA/dt from artificial viscosity [entropy/time]"),
    "frozen": ("int", "1 for buffer particles that keep their velocity and entropy"),
    "velocity_divergence": ("scalar", "viscosity switches: SPH estimate of div v [1/time]"),
    "velocity_curl": ("scalar", "viscosity switches: |curl v| [1/time]"),
    "alpha": ("scalar", "time-dependent viscosity: per-particle alpha [1]"),
    "alpha_rate": ("scalar", "time-dependent viscosity: d alpha / dt [1/time]"),
    "start_alpha": ("scalar", "RK2 with time-dependent viscosity: alpha at the start of the step"),
    "specific_energy": ("scalar", "artificial conductivity: u = A rho^(gamma-1) / (gamma-1) [energy/mass]"),
    "omega": ("scalar", "adaptive h: grad-h correction Omega = 1 + h / (d rho) sum_j m_j dW/dh [1]"),
    "start_position": ("vector", "RK2: position at the start of the step"),
    "start_velocity": ("vector", "RK2: velocity at the start of the step"),
    "start_entropy": ("scalar", "RK2: entropy at the start of the step"),
}

REQUIRED_FIELDS = (
    "position",
    "velocity",
    "mass",
    "entropy",
    "smoothing_length",
    "density",
    "pressure",
    "sound_speed",
    "acceleration",
    "signal_velocity",
    "particle_id",
)
"""Fields that particles carry in every run; the first five (plus `particle_id`) define the state."""

PERSISTENT_FIELDS = ("position", "velocity", "mass", "entropy", "smoothing_length", "particle_id", "frozen", "alpha")
"""Fields that carry information across a step and must follow particles when they are reordered."""


@dataclass(frozen=True)
class StateLayout:
    dimension: int
    precision: str
    entropy_rate: bool
    frozen: bool
    rk2: bool
    adaptive_h: bool = False
    velocity_gradients: bool = False
    time_dependent_alpha: bool = False
    conductivity: bool = False

    @property
    def field_names(self) -> tuple[str, ...]:
        names = list(REQUIRED_FIELDS)
        if self.entropy_rate:
            names.append("entropy_rate")
        if self.frozen:
            names.append("frozen")
        if self.adaptive_h:
            names.append("omega")
        if self.conductivity:
            names.append("specific_energy")
        if self.velocity_gradients:
            names += ["velocity_divergence", "velocity_curl"]
        if self.time_dependent_alpha:
            names += ["alpha", "alpha_rate"]
        if self.rk2:
            names += ["start_position", "start_velocity", "start_entropy"]
            if self.time_dependent_alpha:
                names.append("start_alpha")
        return tuple(names)


class ParticleState:
    """Warp arrays for N particles; attribute per field name, None when the layout omits it."""

    def __init__(self, layout: StateLayout, particle_count: int, device):
        self.layout = layout
        self.particle_count = int(particle_count)
        self.device = device
        vec = vector_type(layout.dimension, layout.precision)
        scalar = scalar_type(layout.precision)
        for name in FIELDS:
            setattr(self, name, None)
        for name in layout.field_names:
            kind = FIELDS[name][0]
            dtype = {"vector": vec, "scalar": scalar, "int": wp.int32}[kind]
            setattr(self, name, wp.zeros(self.particle_count, dtype=dtype, device=device))

    def arrays(self) -> dict[str, wp.array]:
        return {name: getattr(self, name) for name in self.layout.field_names}

    def set_field(self, name: str, values) -> None:
        kind = FIELDS[name][0]
        array = getattr(self, name)
        if array is None:
            raise KeyError(f"field {name!r} is not allocated in this run")
        if kind == "int":
            data = np.asarray(values, dtype=np.int32)
        else:
            data = np.asarray(values, dtype=numpy_dtype(self.layout.precision))
        expected = (self.particle_count, self.layout.dimension) if kind == "vector" else (self.particle_count,)
        if kind == "vector" and data.ndim == 1 and self.layout.dimension == 1:
            data = data.reshape(-1, 1)
        if data.shape != expected:
            raise ValueError(f"{name}: expected shape {expected}, got {data.shape}")
        array.assign(wp.array(data, dtype=array.dtype, device="cpu"))

    def get_field(self, name: str) -> np.ndarray:
        array = getattr(self, name)
        if array is None:
            raise KeyError(f"field {name!r} is not allocated in this run")
        return array.numpy().copy()

    def memory_bytes(self) -> int:
        return sum(a.capacity for a in self.arrays().values())
