"""Particle state as a struct of Warp arrays.

The core fields exist in every run; a term's fields (declared in its module, see physics/terms.py)
and the RK2 start copies are allocated only when the run needs them (`StateLayout`, made by the
translation in physics/spec.py), so a scene pays memory only for what it uses. Every declared field
that a run does not allocate is None, which the kernels accept for arrays they do not touch.
Shapes: N particles, d the dimension; "vector" fields have d components.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np
import warp as wp

from .precision import numpy_dtype, scalar_type, tensor_type, vector_type

FIELD_KINDS = ("vector", "scalar", "int", "tensor")

SWEEPS = ("density", "forces")
"""The neighbour sweeps of one evaluation, in the order they run (physics/solver.py: HydroSolver.evaluate)."""


@dataclass(frozen=True)
class Integrated:
    """A field that the integrator advances with its rate, value += rate dt, in every kick and RK2
    stage (warp_sph/integrators.py generates the updates from these declarations). The field is
    integrated in a run that allocates its `rate` field."""

    rate: str
    """The field holding d(value)/dt, set by an evaluation."""
    lower: str | None = None
    """Dotted path of a runtime parameter in PhysicsParameters ("viscosity.alpha_min"): after each
    update the value is kept within [lower, upper] (both or neither)."""
    upper: str | None = None
    raised_to: str | None = None
    """A field, where the run allocates it, that the value is raised to before each update,
    max(value, raised_to): a trigger the evaluation sets (Cullen-Dehnen's alpha_local)."""

    def __post_init__(self):
        if (self.lower is None) != (self.upper is None):
            raise ValueError(f"integrated field with rate {self.rate!r}: give both bounds or neither")

    @property
    def bounded(self) -> bool:
        return self.lower is not None


@dataclass(frozen=True)
class Field:
    """A per-particle array of the state: `kind` "vector" (d components), "scalar", "int" or "tensor"
    (d x d, row-major in a d^2-component vector: the halo records and checkpoints handle vectors)."""

    name: str
    kind: str
    doc: str
    """What it holds, with its unit."""
    persistent: bool = False
    """It carries information across a step: reordered with the particles, kept in the last-good copy."""
    rk2_start: bool = False
    """RK2 keeps a copy at the start of the step (`start_<name>`) and integrates it from there."""
    saved: bool = True
    """Written to checkpoints (`state/<name>`); False for values every evaluation recomputes anyway."""
    when: Callable[[Any], bool] = field(default=lambda key: True, compare=False, repr=False)
    """Allocated when `when(key)` holds for the owning term's compile key."""
    initial: Callable[[Any], float] | None = field(default=None, compare=False, repr=False)
    """Initial value from the owning term's config table (None: zero or set from the initial conditions)."""
    integrated: Integrated | None = None
    """How a step advances it from its rate (None: the integrator leaves it alone)."""
    kept_from: str | None = None
    """The step starts by copying this field into it (before the first kick): the value of another
    field at the start of the step, such as the acceleration of the previous step."""
    neighbours: str | None = None
    """The first sweep that reads this field of a neighbour j (`field[j]` in a pair loop): "density" or
    "forces" (SWEEPS); None if sweeps read it of particle i only. On several processes the ghosts'
    copies are refreshed by a halo exchange right before that sweep (warp_sph/parallel/distributed.py):
    the state read of neighbours before the density sweep (position, mass, velocity), and before the
    force sweep what the density sweep computes and the force sweep reads of j (density, pressure,
    h with adaptive h, Omega, the switches' div v ...). A field a sweep reads of j but that is missing
    this declaration reads stale ghost values on several processes (tests/parallel compares against
    one process)."""

    def __post_init__(self):
        if self.kind not in FIELD_KINDS:
            raise ValueError(f"field {self.name!r}: kind {self.kind!r} must be one of {', '.join(FIELD_KINDS)}")
        if self.neighbours is not None and self.neighbours not in SWEEPS:
            raise ValueError(f"field {self.name!r}: neighbours = {self.neighbours!r} must be None or one of "
                             f"{', '.join(SWEEPS)}")


def field_dtype(kind: str, dimension: int, precision: str):
    """The Warp dtype of a field of `kind`."""
    return {"vector": vector_type(dimension, precision), "scalar": scalar_type(precision), "int": wp.int32,
            "tensor": tensor_type(dimension, precision)}[kind]


@functools.cache
def arrays_struct(name: str, fields: tuple[Field, ...], dimension: int, precision: str):
    """A wp.struct holding one array per field, named as the fields: how a group of fields (a term's,
    the core's) travels into a sweep as one kernel argument. Members of fields a run does not
    allocate stay empty arrays, which the generated code of a disabled term never touches."""
    members = {f.name: wp.array(dtype=field_dtype(f.kind, dimension, precision)) for f in fields}
    cls = type(name, (), {"__annotations__": members, "__module__": __name__, "__qualname__": name})
    return wp.struct(cls)


CORE_FIELDS = (
    Field("position", "vector", "position [length]", persistent=True, rk2_start=True, neighbours="density"),
    Field("velocity", "vector", "velocity [length/time]", persistent=True, rk2_start=True, neighbours="density"),
    Field("mass", "scalar", "particle mass [mass]", persistent=True, neighbours="density"),
    Field("entropy", "scalar", "entropic function A = P / rho^gamma [pressure / density^gamma]", persistent=True,
          rk2_start=True, integrated=Integrated(rate="entropy_rate")),
    # The density sweep reads h of particle i only (and solves it with adaptive h): h_j is first read
    # by the force sweep.
    Field("smoothing_length", "scalar", "smoothing length h [length]", persistent=True, neighbours="forces"),
    Field("density", "scalar", "SPH density sum_j m_j W(r_ij, h_i) [mass/length^d]", neighbours="forces"),
    Field("pressure", "scalar", "P = A rho^gamma [pressure]", neighbours="forces"),
    Field("sound_speed", "scalar", "c = sqrt(gamma P / rho) [length/time]", neighbours="forces"),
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
        sizes = {"vector": scalar * self.dimension, "scalar": scalar, "int": 4,
                 "tensor": scalar * self.dimension ** 2}
        return sum(sizes[f.kind] for f in self.fields if f.saved)


class ParticleState:
    """Warp arrays of `capacity` slots; attribute per field name, None when the layout omits it.

    The first `owned_count` slots hold the particles this process owns and advances; on several
    processes the next `ghost_count` hold ghosts, copies of other processes' particles that the
    sweeps read as neighbours (warp_sph/parallel: the halo exchanges fill them). One process has no
    ghosts and capacity = owned_count = particle_count. Update kernels launch over the owned
    particles, the sweeps over owned + ghosts (skipping ghosts as particle i). `get_field` /
    `set_field` read and write the owned particles only. `generation` counts reallocations:
    anything that holds the arrays by address (captured graphs, halo buffers) is rebuilt when it
    changes.
    """

    def __init__(self, layout: StateLayout, particle_count: int, device, capacity: int | None = None):
        self.layout = layout
        self.device = device
        self.owned_count = int(particle_count)
        self.ghost_count = 0
        # At least one slot: a process whose domain holds no particle still has valid arrays.
        self.capacity = max(int(particle_count if capacity is None else capacity), self.owned_count, 1)
        self.generation = 0
        for name in layout.declared:
            setattr(self, name, None)
        self._allocate(self.capacity)

    def _allocate(self, capacity: int) -> None:
        for f in self.layout.fields:
            dtype = field_dtype(f.kind, self.layout.dimension, self.layout.precision)
            setattr(self, f.name, wp.zeros(capacity, dtype=dtype, device=self.device))

    @property
    def particle_count(self) -> int:
        """The particles this process owns (all of them in one process)."""
        return self.owned_count

    @property
    def total_count(self) -> int:
        """Owned particles and ghosts: the slots the neighbour grid and the sweeps cover."""
        return self.owned_count + self.ghost_count

    def set_counts(self, owned: int, ghosts: int = 0, headroom: float = 1.25) -> bool:
        """Set the owned and ghost counts, reallocating (with `headroom`) if they do not fit; True if
        the arrays were replaced. The first min(old owned, owned) slots keep their values."""
        owned, ghosts = int(owned), int(ghosts)
        if owned < 0 or ghosts < 0:
            raise ValueError(f"particle counts must be >= 0: owned {owned}, ghosts {ghosts}")
        grew = owned + ghosts > self.capacity
        if grew:
            keep = min(self.owned_count, owned)
            old = {f.name: getattr(self, f.name) for f in self.layout.fields}
            self.capacity = max(int(math.ceil((owned + ghosts) * headroom)), 1)
            self._allocate(self.capacity)
            if keep:
                for name, array in old.items():
                    wp.copy(getattr(self, name), array, count=keep)
            self.generation += 1
        self.owned_count, self.ghost_count = owned, ghosts
        return grew

    def array(self, name: str) -> wp.array | None:
        """A field's array (None if this run does not allocate it); KeyError for a name no term declares."""
        if name not in self.layout.declared:
            raise KeyError(f"no term declares a per-particle field {name!r}")
        return getattr(self, name)

    def arrays(self) -> dict[str, wp.array]:
        return {f.name: getattr(self, f.name) for f in self.layout.fields}

    def set_field(self, name: str, values) -> None:
        """Write the owned particles' values: (owned_count,), (owned_count, d) or, a tensor, (owned_count, d^2)."""
        kind = self.layout.field(name).kind
        array = getattr(self, name)
        if kind == "int":
            data = np.asarray(values, dtype=np.int32)
        else:
            data = np.asarray(values, dtype=numpy_dtype(self.layout.precision))
        d = self.layout.dimension
        expected = {"vector": (self.owned_count, d), "tensor": (self.owned_count, d * d)}.get(kind, (self.owned_count,))
        if kind == "vector" and data.ndim == 1 and self.layout.dimension == 1:
            data = data.reshape(-1, 1)
        if data.shape != expected:
            raise ValueError(f"{name}: expected shape {expected}, got {data.shape}")
        if self.owned_count == self.capacity:
            array.assign(wp.array(data, dtype=array.dtype, device="cpu"))
        elif self.owned_count:
            wp.copy(array, wp.array(data, dtype=array.dtype, device="cpu"), count=self.owned_count)

    def get_field(self, name: str) -> np.ndarray:
        """The owned particles' values as numpy (a copy)."""
        array = getattr(self, name, None)
        if array is None:
            raise KeyError(f"field {name!r} is not allocated in this run")
        if self.owned_count == self.capacity:
            return array.numpy().copy()
        return array.numpy()[: self.owned_count].copy()

    def memory_bytes(self) -> int:
        return sum(a.capacity for a in self.arrays().values())
