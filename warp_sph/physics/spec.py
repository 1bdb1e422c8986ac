"""The one translation from a validated config and the particles to what the kernels see.

`plan_run(config, initial)` gives
- the compile key `PhysicsSpec` (everything that changes the generated code; it keys the kernel
  caches), with one attribute per term holding that term's own key,
- the state layout (core fields, the enabled terms' fields, the RK2 start copies),
- the integrator scheme;
`physics_parameters(plan)` fills the runtime parameter struct of the sweeps, one nested wp.struct
per term (`params.viscosity.alpha`), from the same tables.

Nothing else reads a term's table for the kernels: a term is added by writing its module (table,
key, fields, parameters, wp.funcs, see terms.py), listing it in TERMS and calling its functions from
a sweep.
"""

import dataclasses
import functools
from dataclasses import dataclass

import numpy as np
import warp as wp

from ..precision import grid_vector_type, scalar_type, vector_type
from ..state import CORE_FIELDS, ENTROPY_RATE, FROZEN, SWEEPS, StateLayout, arrays_struct, start_copy
from . import conductivity, formulation, gradient, smoothing_length, viscosity
from .gravity import shared as gravity
from .gravity.shared import GravitySpec
from ..schema import ConfigError
from .terms import struct_value, table_of
from .conductivity import ConductivitySpec
from .viscosity import ViscositySpec

TERMS = (smoothing_length.TERM, gradient.TERM, conductivity.TERM, viscosity.TERM, gravity.TERM, formulation.TERM)
"""Every optional term, in the order of their fields in the state (and in checkpoints)."""

CORE_LABELS = ["density_summation", "entropy_eos", "pressure_force", "cfl_signal_velocity"]


@dataclass(frozen=True)
class PhysicsSpec:
    """Everything that changes the generated code. Hashable: it keys the kernel caches."""

    dimension: int
    precision: str
    smoothing_kernel: str
    periodic: tuple[bool, ...]
    frozen_particles: bool = False
    """Buffer particles that keep their velocity and entropy (shock-tube ends)."""
    single_h: bool = False
    """Every particle has the same constant h: the force sweep reads no neighbour h and evaluates
    one kernel gradient per pair instead of two."""
    adaptive_h: bool = False
    """smoothing_length.TERM: solve h with the density, add the grad-h terms Omega_i."""
    integral_gradient: bool = False
    """gradient.TERM: the pressure force with integral-approximation gradients C_i (r_j - r_i) W."""
    conductivity: ConductivitySpec | None = None
    """conductivity.TERM: artificial conductivity of thermal energy (its signal velocity), or None."""
    viscosity: ViscositySpec | None = None
    """viscosity.TERM: model and switch, or None."""
    gravity: GravitySpec | None = None
    """gravity.TERM: external field, self-gravity, softening, method; a gravity sweep follows the forces."""
    formulation: str | None = None
    """formulation.TERM: "pressure_entropy" (Hopkins 2013), or None for the density-entropy default."""

    def __post_init__(self):
        if len(self.periodic) != self.dimension:
            raise ValueError("periodic must have one flag per dimension")

    def enabled(self, term) -> bool:
        return bool(getattr(self, term.name))

    @property
    def pressure_entropy(self) -> bool:
        """The pressure-entropy formulation (formulation.py): the sweeps smooth P^(1/gamma)."""
        return self.formulation == "pressure_entropy"

    @property
    def entropy_changes(self) -> bool:
        """Some term changes the entropy: dA/dt is computed and integrated."""
        return any(term.changes_entropy and self.enabled(term) for term in TERMS)

    @property
    def velocity_gradients(self) -> bool:
        """div v and |curl v| are estimated in the density sweep (a term's key asks for them)."""
        return any(getattr(getattr(self, term.name), "velocity_gradients", False) for term in TERMS)

    @property
    def compiled_terms(self) -> list[str]:
        """What the kernels contain (metadata.json and `warp-sph check`), from the terms' own labels."""
        labels = list(CORE_LABELS)
        for term in TERMS:
            if self.enabled(term):
                labels += term.labels(getattr(self, term.name))
        if self.frozen_particles:
            labels.append("frozen_buffer_particles")
        return labels


@dataclass(frozen=True)
class RunPlan:
    """The result of the translation: compile key, state layout, integrator scheme, and the tables."""

    spec: PhysicsSpec
    layout: StateLayout
    scheme: str
    config: object
    """The validated tables (warp_sph.config.Tables or Config) the plan was made from."""

    def table(self, term):
        return table_of(self.config, term.table)

    def parameter_values(self, term) -> dict:
        """A term's runtime parameters as host values (what its struct holds, at full precision)."""
        return term.parameter_values(self.table(term))


def plan_run(config, initial) -> RunPlan:
    """Translate the config tables and the initial conditions into what the kernels need.

    Raises ConfigError for a term whose table does not fit the particles (e.g. a gravity vector with
    the wrong number of components).
    """
    keys = {}
    for term in TERMS:
        table = table_of(config, term.table)
        key = term.key(table)
        if key:
            term.check(table, initial)
        keys[term.name] = key
    if keys["formulation"] and keys["integral_gradient"]:
        raise ConfigError("physics.formulation", keys["formulation"],
                          'is not combined with smoothing.gradient = "integral"; set smoothing.gradient = "kernel"')
    h = initial.smoothing_lengths
    spec = PhysicsSpec(
        dimension=initial.domain.dimension,
        precision=config.run.precision,
        smoothing_kernel=config.smoothing.kernel,
        periodic=tuple(initial.domain.periodic),
        frozen_particles=initial.frozen is not None and bool(np.any(initial.frozen)),
        single_h=not keys["adaptive_h"] and bool(np.all(h == h[0])),
        **keys,
    )
    scheme = config.integrator.resolve(velocity_dependent=spec.viscosity is not None or spec.integral_gradient)
    fields = list(CORE_FIELDS)
    if spec.entropy_changes:
        fields.append(ENTROPY_RATE)
    if spec.frozen_particles:
        fields.append(FROZEN)
    for term in TERMS:
        key = getattr(spec, term.name)
        if key:
            fields += [f for f in term.fields if f.when(key)]
            for name, sweep in term.reads_of_neighbours:
                fields = [_read_of_neighbours(f, sweep) if f.name == name else f for f in fields]
    if scheme == "rk2":
        fields += [start_copy(f) for f in list(fields) if f.rk2_start]
    layout = StateLayout(spec.dimension, spec.precision, tuple(fields), declared_fields())
    return RunPlan(spec, layout, scheme, config)


def _read_of_neighbours(field, sweep: str):
    """`field` declared as read of neighbours from `sweep` on (or from its own earlier sweep)."""
    if field.neighbours is not None and SWEEPS.index(field.neighbours) <= SWEEPS.index(sweep):
        return field
    return dataclasses.replace(field, neighbours=sweep)


@functools.cache
def declared_fields() -> frozenset[str]:
    """Every field name a run may allocate (the state sets the others to None)."""
    names = [f.name for f in CORE_FIELDS] + [ENTROPY_RATE.name, FROZEN.name]
    candidates = list(CORE_FIELDS)
    for term in TERMS:
        names += [f.name for f in term.fields]
        candidates += list(term.fields)
    names += [start_copy(f).name for f in candidates if f.rk2_start]
    return frozenset(names)


SWEEP_CORE_FIELDS = CORE_FIELDS + (ENTROPY_RATE, FROZEN)
"""The core's arrays in a sweep's `fields.core`."""


def _camel(name: str) -> str:
    return "".join(part.capitalize() for part in name.split("_"))


@functools.cache
def sweep_arrays_type(dimension: int, precision: str):
    """A wp.struct of the state's arrays as the sweeps take them, one kernel argument: `fields.core`
    and one nested struct per term with fields, `fields.<term>.<field>`, derived from the Field
    declarations (a term's new field needs no new kernel argument)."""
    members = {"core": arrays_struct("CoreArrays", SWEEP_CORE_FIELDS, dimension, precision)}
    for term in TERMS:
        if term.fields:
            members[term.name] = arrays_struct(f"{_camel(term.name)}Arrays", term.fields, dimension, precision)
    cls = type("SweepArrays", (), {"__annotations__": members, "__module__": __name__, "__qualname__": "SweepArrays"})
    return wp.struct(cls)


def sweep_arrays(state, dimension: int, precision: str):
    """The state's allocated arrays in a sweep_arrays_type instance (unallocated ones stay empty)."""
    struct_type = sweep_arrays_type(dimension, precision)
    value = struct_type()
    groups = {"core": SWEEP_CORE_FIELDS} | {term.name: term.fields for term in TERMS if term.fields}
    for group, fields in groups.items():
        nested = getattr(value, group)
        for f in fields:
            array = getattr(state, f.name)
            if array is not None:
                setattr(nested, f.name, array)
    return value


@functools.cache
def core_parameters_type(dimension: int, precision: str):
    scalar = scalar_type(precision)
    vec = vector_type(dimension, precision)
    grid_vec = grid_vector_type(precision)

    @wp.struct
    class CoreParameters:
        gamma: scalar
        box_lower: vec
        box_length: vec
        grid_lower: grid_vec
        grid_scale: grid_vec
        query_radius: scalar
        grid_max_scale: scalar
        h_max: scalar
        """Largest h the neighbour grid reaches (the cap of the adaptive h solve)."""
        local_reach: int
        """1: the force sweep queries each particle's own radius, support x neighbour_h (adaptive h,
        one process, see smoothing_length.py); 0: the grid's query radius for all."""
        owned_count: int
        """Sweeps compute particles i < owned_count only: the slots behind them are ghosts, other
        processes' particles read as neighbours j (warp_sph/parallel; one process has none)."""

    return CoreParameters


@functools.cache
def physics_parameters_type(dimension: int, precision: str):
    """A wp.struct of the runtime parameters of the sweeps: `core` and one nested struct per term that has one."""
    members = {"core": core_parameters_type(dimension, precision)}
    for term in TERMS:
        if term.parameters:
            members[term.name] = term.parameters_type(dimension, precision)
    cls = type("PhysicsParameters", (), {"__annotations__": members, "__module__": __name__,
                                         "__qualname__": "PhysicsParameters"})
    return wp.struct(cls)


def physics_parameters(plan: RunPlan, domain):
    """The runtime parameters of the sweeps for `plan` (grid entries are set by the solver)."""
    spec = plan.spec
    scalar = scalar_type(spec.precision)
    vec = vector_type(spec.dimension, spec.precision)
    params = physics_parameters_type(spec.dimension, spec.precision)()
    params.core.gamma = scalar(plan.config.eos.gamma)
    params.core.box_lower = vec(*domain.lower)
    params.core.box_length = vec(*domain.lengths)
    for term in TERMS:
        if not term.parameters or not spec.enabled(term):
            continue
        struct = getattr(params, term.name)
        types = term.parameters_type(spec.dimension, spec.precision).vars
        for name, value in plan.parameter_values(term).items():
            setattr(struct, name, struct_value(types[name].type, value))
    return params


__all__ = ["PhysicsSpec", "RunPlan", "TERMS", "physics_parameters", "physics_parameters_type", "plan_run"]
