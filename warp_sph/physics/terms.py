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
