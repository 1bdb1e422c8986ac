"""Strict, declarative schema engine for warp_sph TOML configs.

A config table is a frozen dataclass whose fields carry ``option(...)``
metadata (doc, unit, allowed choices, a value check).  ``parse`` walks a dict
loaded from TOML against such a dataclass and builds the instance, refusing
anything it does not understand: unknown keys, missing required keys, wrong
types (no bool-for-number, no float-for-int), non-finite floats, values
outside their choices or failing their check.

Strictness is the point: a silently ignored typo (``viscosty``) or a
truthy ``1`` where a float was meant produces a simulation that runs and is
wrong.  Every failure is a ``ConfigError`` whose message names the full
dotted key, the offending value and what is allowed, e.g.::

    config key 'scene.left.density' = -1.0: must be > 0
    unknown config key 'physics.viscosty': did you mean 'physics.viscosity'?

``to_dict`` is the inverse of ``parse`` (for writing the resolved config
next to a run), ``set_dotted`` applies ``--set a.b=VALUE`` overrides,
``load_toml`` reads files with file-naming errors and ``describe`` lists
every key for generated reference docs.  Cross-field constraints are left
to the table authors, who can raise ``ConfigError(key, value, allowed)``.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import tomllib
import types
import typing
from pathlib import Path
from typing import Any, Callable

__all__ = [
    "REQUIRED",
    "ConfigError",
    "option",
    "positive",
    "at_least",
    "greater_than",
    "in_range",
    "increasing",
    "all_positive",
    "parse",
    "to_dict",
    "set_dotted",
    "load_toml",
    "describe",
]

Check = Callable[[Any], "str | None"]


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
"""Field default meaning "the config must give this key"."""


class ConfigError(ValueError):
    """A config value was rejected.

    ``key`` is the dotted key (or ``"<file>"`` for file-level problems),
    ``value`` the rejected value and ``allowed`` the text saying what would
    have been accepted.  ``message`` overrides the standard
    ``config key 'k' = v: allowed`` wording.
    """

    def __init__(self, key: str, value: Any, allowed: str, *, message: str | None = None):
        self.key = key
        self.value = value
        self.allowed = allowed
        if message is None:
            message = f"config key '{key}' = {_show(value)}: {allowed}"
        super().__init__(message)


def _show(value: Any) -> str:
    text = repr(value)
    # A whole mis-typed table can be huge; the key already locates it.
    return text if len(text) <= 80 else text[:77] + "..."


# --------------------------------------------------------------------------
# field metadata and checks

def option(
    doc: str,
    *,
    unit: str = "",
    choices: tuple | None = None,
    check: Check | None = None,
    allow_inf: bool = False,
) -> dict:
    """Metadata for ``dataclasses.field(metadata=...)`` describing one key.

    ``check(value)`` runs after type coercion and returns ``None`` when the
    value is fine, else the "allowed" text (e.g. ``"must be > 0"``).
    ``allow_inf`` lets a float key take ``inf``/``-inf`` (never ``nan``).
    """
    if choices is not None:
        choices = tuple(choices)
        if not choices:
            raise TypeError("option(): choices must not be empty")
    if check is not None and not callable(check):
        raise TypeError(f"option(): check must be callable, got {check!r}")
    return {"doc": doc, "unit": unit, "choices": choices, "check": check, "allow_inf": bool(allow_inf)}


def _num(x: float) -> str:
    return repr(x)


def positive(value: Any) -> str | None:
    """Check: value > 0 (use directly as ``check=positive``)."""
    return None if value > 0 else "must be > 0"


def at_least(x: float) -> Check:
    """Check factory: value >= x."""

    def check(value: Any) -> str | None:
        return None if value >= x else f"must be >= {_num(x)}"

    return check


def greater_than(x: float) -> Check:
    """Check factory: value > x."""

    def check(value: Any) -> str | None:
        return None if value > x else f"must be > {_num(x)}"

    return check


def in_range(lo: float, hi: float, lo_open: bool = False, hi_open: bool = False) -> Check:
    """Check factory: lo <= value <= hi, with either end optionally open."""
    text = f"must be in {'(' if lo_open else '['}{_num(lo)}, {_num(hi)}{')' if hi_open else ']'}"

    def check(value: Any) -> str | None:
        lo_ok = value > lo if lo_open else value >= lo
        hi_ok = value < hi if hi_open else value <= hi
        return None if lo_ok and hi_ok else text

    return check


def increasing(value: Any) -> str | None:
    """Check for tuples: strictly increasing elements."""
    ok = all(a < b for a, b in zip(value, value[1:]))
    return None if ok else "must be strictly increasing"


def all_positive(value: Any) -> str | None:
    """Check for tuples: every element > 0."""
    return None if all(v > 0 for v in value) else "all elements must be > 0"


# --------------------------------------------------------------------------
# type handling

_SCALARS = (float, int, str, bool)
_NOUN = {float: "a number", int: "an integer", str: "a string", bool: "a boolean"}
_PLURAL = {float: "numbers", int: "integers", str: "strings", bool: "booleans"}
_NAME = {float: "float", int: "int", str: "string", bool: "bool"}


def _hints(cls: type) -> dict[str, Any]:
    if not (isinstance(cls, type) and dataclasses.is_dataclass(cls)):
        raise TypeError(f"schema tables must be dataclasses, got {cls!r}")
    try:
        return typing.get_type_hints(cls)
    except NameError as exc:
        raise TypeError(f"cannot resolve annotations of {cls.__qualname__}: {exc}") from None


def _fields(cls: type) -> list[tuple[dataclasses.Field, Any]]:
    hints = _hints(cls)
    # init=False fields are computed, not configured.
    return [(f, hints[f.name]) for f in dataclasses.fields(cls) if f.init]


def _split_optional(tp: Any) -> tuple[Any, bool]:
    """Return (inner type, is_optional) for ``X | None``."""
    origin = typing.get_origin(tp)
    if origin is typing.Union or origin is types.UnionType:
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if len(args) == 1 and len(typing.get_args(tp)) == 2:
            return args[0], True
        raise TypeError(f"unsupported schema type {tp!r}: only 'X | None' unions are allowed")
    return tp, False


def _tuple_spec(tp: Any) -> tuple[tuple, bool] | None:
    """For ``tuple[...]`` return (element types, variable_length), else None."""
    if typing.get_origin(tp) is not tuple:
        return None
    args = typing.get_args(tp)
    if len(args) == 2 and args[1] is Ellipsis:
        elems, variable = (args[0],), True
    else:
        elems, variable = args, False
    if not elems or any(e not in _SCALARS for e in elems):
        raise TypeError(f"unsupported schema type {tp!r}: tuples must hold float/int/str/bool")
    return elems, variable


def _is_table(tp: Any) -> bool:
    return isinstance(tp, type) and dataclasses.is_dataclass(tp)


def _tuple_expected(elems: tuple, variable: bool) -> str:
    if variable:
        return f"expected a list of {_PLURAL[elems[0]]}"
    if len(set(elems)) == 1:
        n = len(elems)
        noun = _PLURAL[elems[0]] if n != 1 else _NOUN[elems[0]].split(" ", 1)[1]
        return f"expected a list of {n} {noun}"
    return "expected a list [" + ", ".join(_NAME[e] for e in elems) + "]"


def _type_text(tp: Any) -> str:
    if _is_table(tp):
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
    if tp in _SCALARS:
        return _NAME[tp]
    raise TypeError(f"unsupported schema type {tp!r}")


# --------------------------------------------------------------------------
# parse


def _join(prefix: str, name: str) -> str:
    return f"{prefix}.{name}" if prefix else name


def _coerce_scalar(tp: type, value: Any, allow_inf: bool) -> tuple[Any, str | None]:
    """Return (coerced value, error text or None)."""
    # bool is an int subclass: test it first so True never passes as 1.
    if tp is bool:
        return value, None if isinstance(value, bool) else "expected a boolean (true/false)"
    if isinstance(value, bool):
        return value, f"expected {_NOUN[tp]}"
    if tp is int:
        return value, None if isinstance(value, int) else "expected an integer"
    if tp is float:
        if not isinstance(value, (int, float)):
            return value, "expected a number"
        value = float(value)
        if math.isnan(value) or (math.isinf(value) and not allow_inf):
            return value, "must be finite"
        return value, None
    if tp is str:
        return value, None if isinstance(value, str) else "expected a string"
    raise TypeError(f"unsupported schema type {tp!r}")


def _parse_value(tp: Any, value: Any, key: str, meta: dict) -> Any:
    if _is_table(tp):
        return parse(tp, value, key)
    allow_inf = meta.get("allow_inf", False)
    spec = _tuple_spec(tp)
    if spec is not None:
        elems, variable = spec
        expected = _tuple_expected(elems, variable)
        if not isinstance(value, (list, tuple)):
            raise ConfigError(key, value, expected)
        if not variable and len(value) != len(elems):
            raise ConfigError(key, value, expected)
        out = []
        for i, item in enumerate(value):
            et = elems[0] if variable else elems[i]
            item, err = _coerce_scalar(et, item, allow_inf)
            if err is not None:
                # "must be finite" is more useful than the generic shape text.
                raise ConfigError(key, value, err if err == "must be finite" else expected)
            out.append(item)
        result: Any = tuple(out)
    else:
        result, err = _coerce_scalar(tp, value, allow_inf)
        if err is not None:
            raise ConfigError(key, value, err)
    choices = meta.get("choices")
    if choices is not None and result not in choices:
        raise ConfigError(key, value, "must be one of " + ", ".join(repr(c) for c in choices))
    check = meta.get("check")
    if check is not None:
        err = check(result)
        if err is not None:
            raise ConfigError(key, value, err)
    return result


def _default(f: dataclasses.Field) -> Any:
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return REQUIRED


def parse(cls: type, data: dict, prefix: str = "") -> Any:
    """Validate ``data`` against dataclass ``cls`` and build the instance.

    ``prefix`` is the dotted key of ``data`` itself, used in error messages.
    Raises ``ConfigError`` on the first problem found.
    """
    fields = _fields(cls)
    if not isinstance(data, dict):
        raise ConfigError(prefix or "<root>", data, "expected a table")
    names = [f.name for f, _ in fields]
    for name in data:
        if name not in names:
            key = _join(prefix, str(name))
            close = difflib.get_close_matches(str(name), names, n=1)
            if close:
                allowed = f"did you mean '{_join(prefix, close[0])}'?"
            elif names:
                allowed = "valid keys: " + ", ".join(f"'{_join(prefix, n)}'" for n in names)
            else:
                allowed = "this table takes no keys"
            raise ConfigError(key, data[name], allowed, message=f"unknown config key '{key}': {allowed}")
    kwargs = {}
    for f, hint in fields:
        key = _join(prefix, f.name)
        tp, optional = _split_optional(hint)
        meta = f.metadata
        # TOML has no null, so None can only come from Python callers: treat as absent.
        present = f.name in data and not (optional and data[f.name] is None)
        if present:
            kwargs[f.name] = _parse_value(tp, data[f.name], key, meta)
            continue
        default = _default(f)
        if default is REQUIRED:
            doc = meta.get("doc", "")
            message = f"config key '{key}' is required" + (f": {doc}" if doc else "")
            raise ConfigError(key, REQUIRED, doc or "required", message=message)
        kwargs[f.name] = default
    return cls(**kwargs)


# --------------------------------------------------------------------------
# to_dict / describe


def _plain(value: Any, key: str) -> Any:
    if value is REQUIRED:
        raise ConfigError(key, REQUIRED, "required", message=f"config key '{key}' is required but unset")
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return to_dict(value, key)
    if isinstance(value, (tuple, list)):
        return [_plain(v, key) for v in value]
    return value


def to_dict(instance: Any, prefix: str = "") -> dict:
    """Plain TOML-ready dict of a parsed table; ``parse(cls, to_dict(x)) == x``.

    Tuples become lists; None-valued fields are omitted (TOML has no null,
    and absence is what parses back to None).
    """
    if not dataclasses.is_dataclass(instance) or isinstance(instance, type):
        raise TypeError(f"to_dict() expects a dataclass instance, got {instance!r}")
    out = {}
    for f in dataclasses.fields(instance):
        if not f.init:
            continue
        value = getattr(instance, f.name)
        if value is None:
            continue
        out[f.name] = _plain(value, _join(prefix, f.name))
    return out


def describe(cls: type, prefix: str = "") -> list[dict]:
    """One row per key, depth first, for reference docs and doc/schema tests.

    Leaf rows have ``key, type, default, unit, doc, choices``; ``default`` is
    the TOML-shaped default (tuples as lists) or ``"required"``.  Nested
    tables also get a row of type ``"table"`` (its doc would otherwise be
    lost; for optional tables the presence itself is the setting) followed
    by the rows of their own keys.
    """
    rows = []
    for f, hint in _fields(cls):
        key = _join(prefix, f.name)
        tp, _ = _split_optional(hint)
        meta = f.metadata
        default = _default(f)
        shown = "required" if default is REQUIRED else _plain(default, key)
        rows.append(
            {
                "key": key,
                "type": _type_text(tp),
                "default": shown,
                "unit": meta.get("unit", ""),
                "doc": meta.get("doc", ""),
                "choices": meta.get("choices"),
            }
        )
        if _is_table(tp):
            rows.extend(describe(tp, key))
    return rows


# --------------------------------------------------------------------------
# CLI overrides and files


def set_dotted(data: dict, dotted_key: str, raw: str) -> None:
    """Apply a ``--set a.b.c=RAW`` override to a raw config dict in place.

    ``raw`` is read as a TOML value; if that fails it is taken as a bare
    string, so ``--set scene.type=sod`` needs no shell-escaped quotes.
    """
    parts = dotted_key.split(".")
    if not dotted_key or any(not p.strip() for p in parts):
        raise ConfigError(dotted_key, raw, "not a valid dotted key", message=f"invalid config key '{dotted_key}' in override")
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
        raise ConfigError("<file>", str(path), "must be UTF-8", message=f"config file {path} is not valid UTF-8: {exc}") from None
    except OSError as exc:
        raise ConfigError("<file>", str(path), str(exc), message=f"cannot read config file {path}: {exc}") from None
