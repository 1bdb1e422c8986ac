"""Particle state as a struct of Warp arrays.

The core fields exist in every run; a term's fields (declared in its module, see physics/terms.py)
and the RK2 start copies are allocated only when the run needs them (`StateLayout`, made by the
translation in physics/spec.py), so a scene pays memory only for what it uses. Every declared field
that a run does not allocate is None, which the kernels accept for arrays they do not touch.
Shapes: N particles, d the dimension; "vector" fields have d components.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

from .physics.terms import Field
from .precision import numpy_dtype, scalar_type, vector_type

CORE_FIELDS = (
    Field("position", "vector", "position [length]", persistent=True, rk2_start=True),
    Field("velocity", "vector", "velocity [length/time]", persistent=True, rk2_start=True),
    Field("mass", "scalar", "particle mass [mass]", persistent=True),
    Field("entropy", "scalar", "entropic function A = P / rho^gamma [pressure / density^gamma]", persistent=True,
          rk2_start=True),
    Field("smoothing_length", "scalar", "smoothing length h [length]", persistent=True),
    Field("density", "scalar", "SPH density sum_j m_j W(r_ij, h_i) [mass/length^d]"),
    Field("pressure", "scalar", "P = A rho^gamma [pressure]"),
    Field("sound_speed", "scalar", "c = sqrt(gamma P / rho) [length/time]"),
    Field("acceleration", "vector", "dv/dt [length/time^2]"),
    Field("signal_velocity", "scalar", "max_j v_sig,ij, for the CFL time step [length/time]"),
    Field("particle_id", "int", "stable id that survives reordering", persistent=True),
)
"""Fields that particles carry in every run; the persistent ones define the state."""

ENTROPY_RATE = Field("entropy_rate", "scalar", "dA/dt from the terms that change the entropy [entropy/time]")
FROZEN = Field("frozen", "int", "1 for buffer particles that keep their velocity and entropy", persistent=True)


def start_copy(field: Field) -> Field:
    """The RK2 copy of a field at the start of the step."""
    return Field(f"start_{field.name}", field.kind, f"RK2: {field.name} at the start of the step")


@dataclass(frozen=True)
class StateLayout:
    """The arrays of one run: `fields` in allocation order, and every name a kernel may ask for."""

    dimension: int
    precision: str
    fields: tuple[Field, ...]
    declared: frozenset[str] = frozenset()
    """Every field any term can allocate: those not in `fields` are None in the state."""

    def has(self, name: str) -> bool:
        return any(f.name == name for f in self.fields)

    def field(self, name: str) -> Field:
        for f in self.fields:
            if f.name == name:
                return f
        raise KeyError(f"field {name!r} is not allocated in this run")

    @property
    def field_names(self) -> tuple[str, ...]:
        """The arrays a checkpoint holds (every allocated field that is `saved`), in allocation order."""
        return tuple(f.name for f in self.fields if f.saved)

    @property
    def persistent_names(self) -> tuple[str, ...]:
        """The arrays that follow the particles when they are reordered."""
        return tuple(f.name for f in self.fields if f.persistent)

    def bytes_per_particle(self) -> int:
        scalar = 4 if self.precision == "float32" else 8
        sizes = {"vector": scalar * self.dimension, "scalar": scalar, "int": 4}
        return sum(sizes[f.kind] for f in self.fields if f.saved)


class ParticleState:
    """Warp arrays for N particles; attribute per field name, None when the layout omits it."""

    def __init__(self, layout: StateLayout, particle_count: int, device):
        self.layout = layout
        self.particle_count = int(particle_count)
        self.device = device
        vec = vector_type(layout.dimension, layout.precision)
        scalar = scalar_type(layout.precision)
        for name in layout.declared:
            setattr(self, name, None)
        for field in layout.fields:
            dtype = {"vector": vec, "scalar": scalar, "int": wp.int32}[field.kind]
            setattr(self, field.name, wp.zeros(self.particle_count, dtype=dtype, device=device))

    def array(self, name: str) -> wp.array | None:
        """A field's array (None if this run does not allocate it); KeyError for a name no term declares."""
        if name not in self.layout.declared:
            raise KeyError(f"no term declares a per-particle field {name!r}")
        return getattr(self, name)

    def arrays(self) -> dict[str, wp.array]:
        return {f.name: getattr(self, f.name) for f in self.layout.fields}

    def set_field(self, name: str, values) -> None:
        kind = self.layout.field(name).kind
        array = getattr(self, name)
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
        array = getattr(self, name, None)
        if array is None:
            raise KeyError(f"field {name!r} is not allocated in this run")
        return array.numpy().copy()

    def memory_bytes(self) -> int:
        return sum(a.capacity for a in self.arrays().values())
