"""What a physics term declares: its config table, compile key, per-particle fields and parameters.

A term module (viscosity.py, conductivity.py, smoothing_length.py, gravity/) defines its config
table (a schema.Table), its `wp.func`s, and one `Term` that tells the translation
(physics/spec.py) how to read that table:

- `key(table)`: the hashable compile-time choices (None or False: the term is off and compiles
  nothing). It becomes the field `name` of PhysicsSpec, which keys every generated kernel.
- `fields`: the per-particle arrays the term may need, each allocated when its `when(key)` holds,
  each with `neighbours`: the first sweep that reads it of a neighbour j (on several processes the
  ghosts' copies are exchanged right before that sweep; see `Field.neighbours`).
- `parameters_type(dimension, precision)`: the term's wp.struct of runtime parameters (values may
  change without recompiling), the field `name` of PhysicsParameters; `parameters(table)` its values.
- `labels(key)`: the names `warp-sph check` and metadata.json list as compiled.
- `check(table, initial)`: the constraints that need the particles (dimension, periodic axes).

The sweeps (density.py, forces.py) read `spec.<name>` under `wp.static`, so code of a term that is
off is never generated, and `params.<name>.<parameter>` at run time.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

FIELD_KINDS = ("vector", "scalar", "int", "tensor")

SWEEPS = ("density", "forces")
"""The neighbour sweeps of one evaluation, in the order they run (physics/solver.py: HydroSolver.evaluate)."""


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


def _none(*args):
    return None


@dataclass(frozen=True)
class Term:
    name: str
    """Its attribute in PhysicsSpec (the compile key) and PhysicsParameters (the runtime values)."""
    table: str
    """Dotted name of the config table it reads, e.g. "physics.viscosity"."""
    key: Callable[[Any], Any]
    """Compile key from the table (None or False: off)."""
    fields: tuple[Field, ...] = ()
    parameters_type: Callable[[int, str], Any] | None = None
    parameters: Callable[[Any], dict[str, Any]] = field(default=lambda table: {}, compare=False)
    """Runtime values from the table (called only when the term is on), by parameter name."""
    labels: Callable[[Any], list[str]] = field(default=lambda key: [], compare=False)
    check: Callable[[Any, Any], None] = field(default=_none, compare=False)
    """Raise ConfigError if the table does not fit the particles (called only when the term is on)."""
    changes_entropy: bool = False
    """It adds to dA/dt (the entropy rate is allocated and integrated when it is on)."""


def table_of(config, dotted: str):
    """The table at `dotted` in a validated config (None for an absent optional table)."""
    node = config
    for part in dotted.split("."):
        node = getattr(node, part)
        if node is None:
            return None
    return node
