"""What a physics term declares: its config table, compile key, per-particle fields and parameters.

A term module (viscosity.py, conductivity.py, smoothing_length.py, gravity/) defines its config
table (a schema.Table), its `wp.func`s, and one `Term` that tells the translation
(physics/spec.py) how to read that table:

- `key(table)`: the hashable compile-time choices (None or False: the term is off and compiles
  nothing). It becomes the field `name` of PhysicsSpec, which keys every generated kernel.
- `fields`: the per-particle arrays the term may need, each allocated when its `when(key)` holds,
  each with `neighbours`: the first sweep that reads it of a neighbour j (on several processes the
  ghosts' copies are exchanged right before that sweep; see `Field.neighbours`).
- `parameters`: the keys of its table that the kernels read at run time (values may change without
  recompiling). The term's wp.struct (`parameters_type(dimension, precision)`, the field `name` of
  PhysicsParameters) is derived from them: one member per key, of the same name, typed from the
  table's annotation (float: the run's scalar, int: int32, a tuple of floats: a d-vector).
- `labels(key)`: the names `warp-sph check` and metadata.json list as compiled.
- `check(table, initial)`: the constraints that need the particles (dimension, periodic axes).
- `reads_of_neighbours`: core fields its code reads of neighbours j (the core reads them of i only).

The sweeps (density.py, forces.py) read `spec.<name>` under `wp.static`, so code of a term that is
off is never generated, and `params.<name>.<parameter>` at run time.
"""

from __future__ import annotations

import functools
import typing
from dataclasses import dataclass, field
from typing import Any, Callable

import warp as wp

from ..precision import scalar_type, vector_type
from ..state import Field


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
    table_type: type | None = None
    """The class of its table (a schema.Table): the types of its `parameters`."""
    parameters: tuple[str, ...] = ()
    """Keys of the table that the kernels read at run time, as `params.<name>.<key>`."""
    labels: Callable[[Any], list[str]] = field(default=lambda key: [], compare=False)
    check: Callable[[Any, Any], None] = field(default=_none, compare=False)
    """Raise ConfigError if the table does not fit the particles (called only when the term is on)."""
    changes_entropy: bool = False
    """It adds to dA/dt (the entropy rate is allocated and integrated when it is on)."""
    reads_of_neighbours: tuple[tuple[str, str], ...] = ()
    """(core field, sweep): core fields that the term's code reads of neighbours j although the core
    reads them of particle i only (the pressure-entropy weights read A_j in the density sweep). In the
    term's runs the translation declares them `neighbours=<sweep>`, so that on several processes the
    ghosts' copies are refreshed before that sweep; other runs exchange nothing more."""

    def __post_init__(self):
        if self.parameters and self.table_type is None:
            raise ValueError(f"term {self.name!r}: parameters need the table_type they are read from")
        for key in self.parameters:
            if self.table_type is not None and key not in self.table_type.model_fields:
                raise ValueError(f"term {self.name!r}: parameter {key!r} is not a key of {self.table_type.__name__}")

    def parameters_type(self, dimension: int, precision: str):
        """The wp.struct of the runtime parameters, or None for a term without any."""
        if not self.parameters:
            return None
        # Without vector members the struct is the same in every dimension: one type for all.
        annotations = [self.table_type.model_fields[key].annotation for key in self.parameters]
        if not any(typing.get_origin(a) is tuple for a in annotations):
            dimension = 0
        return _parameters_struct(self.name, self.table_type, self.parameters, dimension, precision)

    def parameter_values(self, table) -> dict[str, Any]:
        """The parameters' values in `table` (host values, full precision), by key."""
        return {key: getattr(table, key) for key in self.parameters}


@functools.cache
def _parameters_struct(name: str, table_type: type, keys: tuple[str, ...], dimension: int, precision: str):
    scalar = scalar_type(precision)
    members = {}
    for key in keys:
        annotation = table_type.model_fields[key].annotation
        if annotation is float:
            members[key] = scalar
        elif annotation is int:
            members[key] = wp.int32
        elif typing.get_origin(annotation) is tuple:
            members[key] = vector_type(dimension, precision)
        else:
            raise TypeError(f"{table_type.__name__}.{key}: a kernel parameter must be a float, an int or a tuple of "
                            f"floats, not {annotation}")
    struct_name = "".join(part.capitalize() for part in name.split("_")) + "Parameters"
    cls = type(struct_name, (), {"__annotations__": members, "__module__": __name__, "__qualname__": struct_name})
    return wp.struct(cls)


def struct_value(member_type, value):
    """A host value as a struct member of `member_type` (an empty tuple is the zero vector)."""
    if isinstance(value, tuple):
        return member_type(*value) if value else member_type()
    return member_type(value)


def table_of(config, dotted: str):
    """The table at `dotted` in a validated config (None for an absent optional table)."""
    node = config
    for part in dotted.split("."):
        node = getattr(node, part)
        if node is None:
            return None
    return node
