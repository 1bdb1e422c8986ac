"""The config engine: strict pydantic v2 models with warp_sph's messages and reference rows.

A config table is a :class:`Table`, a pydantic model that is strict (no bool for a number, no
float for an integer, no string for anything else; an integer is accepted for a float), refuses
unknown keys (``extra="forbid"``), non-finite floats and is frozen. Its fields are declared with
:func:`option`, which carries the doc string, the unit, the allowed choices and a value
:class:`Check` (``positive``, ``at_least(x)``, ``in_range(...)``, ...) that both validates and
documents itself::

    class ViscosityConfig(Table):
        alpha: float = option(1.0, "linear (bulk) coefficient", check=at_least(0.0))

:func:`parse` validates a dict (loaded from TOML) against a table and turns pydantic's first error
into a :class:`ConfigError` whose message names the full dotted key, the offending value and what
is allowed, e.g.::

    config key 'scene.left.density' = -1.0: must be > 0
    unknown config key 'physics.viscosty': did you mean 'physics.viscosity'?

Strictness is the point: a silently ignored typo (``viscosty``) or a truthy ``1`` where a float was
meant produces a simulation that runs and is wrong. Cross-field constraints are model validators
that raise :func:`invalid` (one key, its value and what is allowed).

:func:`to_dict` is the inverse of :func:`parse` (the resolved config written next to a run),
:func:`describe` lists every key for the generated reference (``warp-sph docs``),
:func:`set_dotted` applies ``--set a.b=VALUE`` overrides and :func:`load_toml` reads files with
file-naming errors.
"""

from __future__ import annotations

import difflib
import math
import tomllib
import types
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator
from pydantic_core import PydanticCustomError, PydanticUndefined

__all__ = [
    "REQUIRED",
    "Check",
    "ConfigError",
    "Table",
    "all_positive",
    "at_least",
    "describe",
    "greater_than",
    "in_range",
    "increasing",
    "invalid",
    "load_toml",
    "minimum",
    "option",
    "parse",
    "positive",
    "set_dotted",
    "to_dict",
]


class _Required:
    """Type of the ``REQUIRED`` sentinel."""

    _instance: _Required | None = None

    def __new__(cls) -> _Required:
        if cls._instance is None:
            cls._instance = super().__new__(cls)
        return cls._instance

    def __repr__(self) -> str:
        return "REQUIRED"

    def __reduce__(self) -> str:
        # Pickle/deepcopy by name so identity checks keep working.
        return "REQUIRED"


REQUIRED: Any = _Required()
"""Default of a key the config must give; also the ``value`` of the error when it is missing."""


class ConfigError(ValueError):
    """A config value was rejected.

    ``key`` is the dotted key (or ``"<file>"`` for file-level problems), ``value`` the rejected
    value and ``allowed`` the text saying what would have been accepted. ``message`` overrides the
    standard ``config key 'k' = v: allowed`` wording.
    """

    def __init__(self, key: str, value: Any, allowed: str, *, message: str | None = None):
        self.key = key
        self.value = value
        self.allowed = allowed
        if message is None:
            message = f"config key '{key}' = {_show(value)}: {allowed}"
        super().__init__(message)

    def __reduce__(self):
        # Picklable, so that a run on several processes raises rank 0's error on every rank.
        return (_config_error, (self.key, self.value, self.allowed, str(self)))


def _config_error(key, value, allowed, message):
    return ConfigError(key, value, allowed, message=message)


def _show(value: Any) -> str:
    text = repr(value)
    # A whole mis-typed table can be huge; the key already locates it.
    return text if len(text) <= 80 else text[:77] + "..."


# --------------------------------------------------------------------------
# checks


@dataclass(frozen=True)
class Check:
    """A value check that documents itself: ``text`` is what the reference shows ("> 0"), the
    error says ``message`` (default "must be " + text) when ``test(value)`` is false."""

    text: str
    test: Callable[[Any], bool]
    message: str | None = None

    def __call__(self, value: Any) -> str | None:
        """None if the value passes, else the "allowed" text of the error."""
        return None if self.test(value) else (self.message or f"must be {self.text}")


positive = Check("> 0", lambda value: value > 0)
increasing = Check("strictly increasing", lambda value: all(a < b for a, b in zip(value, value[1:])))
all_positive = Check("every element > 0", lambda value: all(v > 0 for v in value), "all elements must be > 0")


def at_least(x: float) -> Check:
    return Check(f">= {x!r}", lambda value: value >= x)


def minimum(x: int, why: str) -> Check:
    """>= x, with the reason in the error (a scene's least resolution)."""
    return Check(f">= {x!r}", lambda value: value >= x, f"must be >= {x!r}: {why}")


def greater_than(x: float) -> Check:
    return Check(f"> {x!r}", lambda value: value > x)


def in_range(lo: float, hi: float, lo_open: bool = False, hi_open: bool = False) -> Check:
    text = f"in {'(' if lo_open else '['}{lo!r}, {hi!r}{')' if hi_open else ']'}"

    def test(value):
        return (value > lo if lo_open else value >= lo) and (value < hi if hi_open else value <= hi)

    return Check(text, test)


# --------------------------------------------------------------------------
# tables


def option(default: Any, doc: str, *, unit: str = "", choices: tuple | None = None, check: Check | None = None,
           allow_inf: bool = False) -> Any:
    """A table field: its default (or REQUIRED), doc string, unit, allowed choices and value check.

    ``allow_inf`` lets a float key take ``inf``/``-inf`` (never ``nan``).
    """
    if choices is not None:
        choices = tuple(choices)
        if not choices:
            raise TypeError("option(): choices must not be empty")
    if check is not None and not isinstance(check, Check):
        raise TypeError(f"option(): check must be a schema.Check, got {check!r}")
    extra = {"unit": unit, "choices": choices, "check": check, "allow_inf": bool(allow_inf)}
    return Field(PydanticUndefined if default is REQUIRED else default, description=doc, json_schema_extra=extra,
                 allow_inf_nan=True if allow_inf else None)


def _meta(field) -> dict:
    return field.json_schema_extra or {}


class Table(BaseModel):
    """Base of every config table: strict types, no unknown keys, finite floats, frozen."""

    model_config = ConfigDict(strict=True, extra="forbid", frozen=True, allow_inf_nan=False, defer_build=True)

    @model_validator(mode="before")
    @classmethod
    def _lists_to_tuples(cls, data: Any) -> Any:
        # TOML arrays arrive as lists; list-valued keys are tuples (hashable, frozen).
        if isinstance(data, dict):
            return {key: tuple(value) if isinstance(value, list) else value for key, value in data.items()}
        return data

    @field_validator("*", mode="after")
    @classmethod
    def _check_value(cls, value: Any, info) -> Any:
        meta = _meta(cls.model_fields[info.field_name])
        if value is None:
            return value
        if meta.get("allow_inf") and isinstance(value, float) and math.isnan(value):
            raise PydanticCustomError("config_check", "{allowed}", {"allowed": "must be finite"})
        choices = meta.get("choices")
        if choices is not None and value not in choices:
            allowed = "must be one of " + ", ".join(repr(c) for c in choices)
            raise PydanticCustomError("config_check", "{allowed}", {"allowed": allowed})
        check = meta.get("check")
        if check is not None:
            error = check(value)
            if error is not None:
                raise PydanticCustomError("config_check", "{allowed}", {"allowed": error})
        return value


def invalid(field: str | None, value: Any, allowed: str) -> PydanticCustomError:
    """The error a table's cross-field validator raises: key `field` (relative to the table; None: the
    table itself) has a value that does not fit the others."""
    return PydanticCustomError("config_invalid", "{allowed}", {"field": field, "value": value, "allowed": allowed})


# --------------------------------------------------------------------------
# types


_SCALARS = (float, int, str, bool)
_NOUN = {float: "a number", int: "an integer", str: "a string", bool: "a boolean (true/false)"}
_PLURAL = {float: "numbers", int: "integers", str: "strings", bool: "booleans"}
_NAME = {float: "float", int: "int", str: "string", bool: "bool"}


def _split_optional(tp: Any) -> tuple[Any, bool]:
    """(inner type, is_optional) for ``X | None``."""
    origin = typing.get_origin(tp)
    if origin is typing.Union or origin is types.UnionType:
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if len(args) == 1:
            return args[0], True
    return tp, False


def _field_type(field) -> tuple[Any, dict[str, type] | None]:
    """(type without None, tag -> model of a discriminated union on ``type`` or None) of a field."""
    tp, _ = _split_optional(field.annotation)
    if field.discriminator is None:
        return tp, None
    members = {}
    for model in typing.get_args(tp):
        members[typing.get_args(model.model_fields["type"].annotation)[0]] = model
    return tp, members


def _is_table(tp: Any) -> bool:
    return isinstance(tp, type) and issubclass(tp, BaseModel)


def _tuple_spec(tp: Any) -> tuple[tuple, bool] | None:
    """For ``tuple[...]``: (element types, variable length), else None."""
    if typing.get_origin(tp) is not tuple:
        return None
    args = typing.get_args(tp)
    if len(args) == 2 and args[1] is Ellipsis:
        return (args[0],), True
    return args, False


def _expected(tp: Any) -> str:
    """What a value of type `tp` must look like, as the error says it."""
    if _is_table(tp) or typing.get_origin(tp) in (typing.Union, types.UnionType):
        return "expected a table"
    spec = _tuple_spec(tp)
    if spec is not None:
        elems, variable = spec
        if variable:
            return f"expected a list of {_PLURAL[elems[0]]}"
        if len(set(elems)) == 1:
            n = len(elems)
            noun = _PLURAL[elems[0]] if n != 1 else _NOUN[elems[0]].split(" ", 1)[1]
            return f"expected a list of {n} {noun}"
        return "expected a list [" + ", ".join(_NAME[e] for e in elems) + "]"
    return f"expected {_NOUN[tp]}"


def _type_text(tp: Any) -> str:
    if _is_table(tp) or typing.get_origin(tp) in (typing.Union, types.UnionType):
        return "table"
    spec = _tuple_spec(tp)
    if spec is not None:
        elems, variable = spec
        if variable:
            return f"list of {_NAME[elems[0]]}s"
        if len(set(elems)) == 1:
            n = len(elems)
            return f"list of {n} {_NAME[elems[0]]}{'s' if n != 1 else ''}"
        return "list [" + ", ".join(_NAME[e] for e in elems) + "]"
    if typing.get_origin(tp) is typing.Literal:
        return _NAME[type(typing.get_args(tp)[0])]
    if tp in _SCALARS:
        return _NAME[tp]
    raise TypeError(f"unsupported schema type {tp!r}")


# --------------------------------------------------------------------------
# parse


def _join(prefix: str, name: str) -> str:
    return f"{prefix}.{name}" if prefix else name


def parse(model: type[Table], data: Any, prefix: str = "") -> Any:
    """Validate ``data`` against table ``model`` and build the instance.

    ``prefix`` is the dotted key of ``data`` itself, used in error messages. Raises ``ConfigError``
    for the first problem (an unknown key before any other).
    """
    if not _is_table(model):
        raise TypeError(f"schema tables must be schema.Table models, got {model!r}")
    if not isinstance(data, dict):
        raise ConfigError(prefix or "<root>", data, "expected a table")
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        errors = exc.errors()
        unknown = [e for e in errors if e["type"] == "extra_forbidden"]
        raise _translate(model, data, (unknown or errors)[0], prefix) from None


_MISSING = object()


def _translate(model: type[Table], data: dict, error: dict, prefix: str) -> ConfigError:
    """The ConfigError of one pydantic error: walk `loc` through the tables to the field it names."""
    kind, loc = error["type"], list(error["loc"])
    key, node, value = prefix, model, data
    field = None
    while loc:
        name = loc.pop(0)
        if isinstance(name, int):  # an element of a list-valued key: the error is the key's
            break
        if kind == "extra_forbidden" and not loc:
            names = list(node.model_fields)
            unknown = _join(key, str(name))
            close = difflib.get_close_matches(str(name), names, n=1)
            if close:
                allowed = f"did you mean '{_join(key, close[0])}'?"
            elif names:
                allowed = "valid keys: " + ", ".join(f"'{_join(key, n)}'" for n in names)
            else:
                allowed = "this table takes no keys"
            bad = value.get(name) if isinstance(value, dict) else None
            return ConfigError(unknown, bad, allowed, message=f"unknown config key '{unknown}': {allowed}")
        field = node.model_fields[name]
        key = _join(key, name)
        value = value.get(name, _MISSING) if isinstance(value, dict) else _MISSING
        tp, members = _field_type(field)
        if members is not None and loc and isinstance(loc[0], str) and loc[0] in members:
            node = members[loc.pop(0)]  # the tag pydantic puts in the location
            continue
        if _is_table(tp) and loc:
            node = tp
            continue
        break
    if kind == "config_invalid":
        ctx = error["ctx"]
        return ConfigError(_join(key, ctx["field"]) if ctx["field"] else key, ctx["value"], ctx["allowed"])
    if field is None:
        return ConfigError(key or "<root>", value, error["msg"])
    tp, members = _field_type(field)
    if members is not None and kind in ("union_tag_invalid", "union_tag_not_found"):
        allowed = "must be one of " + ", ".join(repr(tag) for tag in members)
        tag_key = _join(key, "type")
        if kind == "union_tag_not_found":
            return ConfigError(tag_key, REQUIRED, allowed, message=f"config key '{tag_key}' is required: {allowed}")
        return ConfigError(tag_key, value.get("type") if isinstance(value, dict) else value, allowed)
    if kind == "missing" and value is _MISSING:
        doc = field.description or ""
        message = f"config key '{key}' is required" + (f": {doc}" if doc else "")
        return ConfigError(key, REQUIRED, doc or "required", message=message)
    if kind in ("config_check", "config_invalid"):
        return ConfigError(key, value, error["ctx"]["allowed"])
    if kind == "finite_number":
        return ConfigError(key, value, "must be finite")
    return ConfigError(key, value, _expected(tp))


# --------------------------------------------------------------------------
# to_dict / describe


def _fields(model: type[Table]):
    for name, field in model.model_fields.items():
        yield name, field, _field_type(field)[0]


def _plain(value: Any) -> Any:
    if isinstance(value, BaseModel):
        return to_dict(value)
    if isinstance(value, (tuple, list)):
        return [_plain(v) for v in value]
    return value


def to_dict(instance: Table) -> dict:
    """Plain TOML-ready dict of a parsed table; ``parse(type(x), to_dict(x)) == x``.

    Tuples become lists; None-valued keys are omitted (TOML has no null, and absence is what parses
    back to None).
    """
    if not isinstance(instance, BaseModel):
        raise TypeError(f"to_dict() expects a table instance, got {instance!r}")
    out = {}
    for name in type(instance).model_fields:
        value = getattr(instance, name)
        if value is not None:
            out[name] = _plain(value)
    return out


def default_of(field) -> Any:
    """A field's default, or REQUIRED."""
    return REQUIRED if field.is_required() else field.get_default(call_default_factory=True)


def describe(model: type[Table], prefix: str = "") -> list[dict]:
    """One row per key, depth first, for reference docs and doc/schema tests.

    Leaf rows have ``key, type, default, unit, doc, choices, check, allow_inf``; ``default`` is the
    TOML-shaped default (tuples as lists) or ``"required"``. Nested tables also get a row of type
    ``"table"`` (for optional tables the presence itself is the setting) followed by the rows of
    their own keys.
    """
    rows = []
    for name, field, tp in _fields(model):
        key = _join(prefix, name)
        meta = _meta(field)
        default = default_of(field)
        rows.append({
            "key": key,
            "type": _type_text(tp),
            "default": "required" if default is REQUIRED else _plain(default),
            "unit": meta.get("unit", ""),
            "doc": field.description or "",
            "choices": meta.get("choices"),
            "check": meta.get("check"),
            "allow_inf": meta.get("allow_inf", False),
        })
        if _is_table(tp):
            rows.extend(describe(tp, key))
    return rows


# --------------------------------------------------------------------------
# CLI overrides and files


def set_dotted(data: dict, dotted_key: str, raw: str) -> None:
    """Apply a ``--set a.b.c=RAW`` override to a raw config dict in place.

    ``raw`` is read as a TOML value; if that fails it is taken as a bare string, so
    ``--set scene.type=sod`` needs no shell-escaped quotes.
    """
    parts = dotted_key.split(".")
    if not dotted_key or any(not p.strip() for p in parts):
        raise ConfigError(dotted_key, raw, "not a valid dotted key",
                          message=f"invalid config key '{dotted_key}' in override")
    parts = [p.strip() for p in parts]
    try:
        parsed = tomllib.loads("v = " + raw)
    except tomllib.TOMLDecodeError:
        parsed = None
    # Extra keys mean raw contained a newline and smuggled in a second entry.
    value = parsed["v"] if parsed is not None and list(parsed) == ["v"] else raw
    node = data
    for i, part in enumerate(parts[:-1]):
        child = node.setdefault(part, {})
        if not isinstance(child, dict):
            here = ".".join(parts[: i + 1])
            raise ConfigError(here, child, f"is not a table, cannot set '{dotted_key}'")
        node = child
    node[parts[-1]] = value


def load_toml(path: str | Path) -> dict:
    """Read a TOML file; missing/unreadable/invalid files raise ConfigError."""
    path = Path(path)
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise ConfigError("<file>", str(path), "file not found", message=f"config file not found: {path}") from None
    except tomllib.TOMLDecodeError as exc:
        # tomllib's text already carries "(at line L, column C)".
        raise ConfigError("<file>", str(path), str(exc), message=f"invalid TOML in config file {path}: {exc}") from None
    except UnicodeDecodeError as exc:
        raise ConfigError("<file>", str(path), "must be UTF-8",
                          message=f"config file {path} is not valid UTF-8: {exc}") from None
    except OSError as exc:
        raise ConfigError("<file>", str(path), str(exc), message=f"cannot read config file {path}: {exc}") from None
