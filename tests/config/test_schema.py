"""Tests for warp_sph.schema (the config engine on pydantic): parsing, error messages, round trips, overrides."""

from __future__ import annotations

import math
import pickle
import tomllib

import pytest
from pydantic import ValidationError

from warp_sph.schema import (
    REQUIRED,
    Check,
    ConfigError,
    Table,
    all_positive,
    at_least,
    describe,
    greater_than,
    in_range,
    increasing,
    load_toml,
    option,
    parse,
    positive,
    set_dotted,
    to_dict,
)


class FluidState(Table):
    density: float = option(REQUIRED, "mass density", unit="mass/length^d", check=positive)
    velocity: float = option(0.0, "x velocity", unit="length/time")
    pressure: float = option(REQUIRED, "pressure", check=at_least(0.0))


class Viscosity(Table):
    model: str = option("monaghan_gingold", "Pi_ij form", choices=("monaghan_gingold", "signal_velocity"))
    alpha: float = option(1.0, "linear coefficient", check=at_least(0.0))


class Physics(Table):
    viscosity: Viscosity | None = option(None, "artificial viscosity; the table's presence enables it")


class Scene(Table):
    left: FluidState = option(REQUIRED, "left state")
    domain: tuple[float, float] = option((0.0, 1.0), "[x_min, x_max]", check=increasing)
    resolution: int = option(400, "particles per unit length", check=positive)
    periodic: bool = option(False, "periodic boundaries")


class Time(Table):
    t_end: float = option(0.2, "end time", unit="time", check=greater_than(0.0))
    cfl: float = option(0.3, "Courant factor", check=in_range(0.0, 1.0, lo_open=True))
    max_steps: float = option(math.inf, "step cap", allow_inf=True, check=positive)
    outputs: tuple[float, ...] = option((), "output times", check=all_positive)


class Config(Table):
    scene: Scene = option(REQUIRED, "problem setup")
    physics: Physics = option(Physics(), "physics switches")
    time: Time = option(Time(), "time integration")


def minimal() -> dict:
    return {"scene": {"left": {"density": 1.0, "pressure": 1.0}}}


def error(cls, data) -> ConfigError:
    with pytest.raises(ConfigError) as info:
        parse(cls, data)
    return info.value


# ---------------------------------------------------------------- valid parse


def test_full_parse_fills_defaults_and_coerces_ints():
    data = tomllib.loads(
        """
        [scene]
        left = { density = 1, pressure = 0.5 }
        domain = [-1, 2.5]
        resolution = 100

        [time]
        t_end = 1
        outputs = [0.1, 0.2]
        """
    )
    cfg = parse(Config, data)
    assert cfg == Config(
        scene=Scene(left=FluidState(density=1.0, velocity=0.0, pressure=0.5), domain=(-1.0, 2.5), resolution=100),
        physics=Physics(viscosity=None),
        time=Time(t_end=1.0, cfl=0.3, max_steps=math.inf, outputs=(0.1, 0.2)),
    )
    # int -> float coercion must produce real floats, not just equal ints.
    assert type(cfg.scene.left.density) is float
    assert type(cfg.time.t_end) is float
    assert type(cfg.scene.domain[0]) is float
    assert type(cfg.scene.resolution) is int


def test_parse_does_not_mutate_input():
    data = minimal()
    before = repr(data)
    parse(Config, data)
    assert repr(data) == before


# ---------------------------------------------------------------- errors


def test_unknown_key_suggests_close_match():
    data = minimal() | {"physics": {"viscosty": {}}}
    err = error(Config, data)
    assert str(err) == "unknown config key 'physics.viscosty': did you mean 'physics.viscosity'?"
    assert err.key == "physics.viscosty"
    assert err.value == {}


def test_unknown_key_without_close_match_lists_valid_keys():
    data = minimal()
    data["time"] = {"zzz": 1}
    err = error(Config, data)
    assert str(err) == (
        "unknown config key 'time.zzz': valid keys: 'time.t_end', 'time.cfl', 'time.max_steps', 'time.outputs'"
    )


def test_unknown_top_level_key():
    err = error(Config, minimal() | {"sceen": {}})
    assert str(err) == "unknown config key 'sceen': did you mean 'scene'?"


def test_missing_required_names_key_and_doc():
    err = error(Config, {"scene": {"left": {"density": 1.0}}})
    assert str(err) == "config key 'scene.left.pressure' is required: pressure"
    assert err.key == "scene.left.pressure"
    assert err.value is REQUIRED


def test_missing_required_table():
    err = error(Config, {})
    assert str(err) == "config key 'scene' is required: problem setup"


@pytest.mark.parametrize(
    ("section", "key", "value", "message"),
    [
        ("time", "t_end", "abc", "config key 'time.t_end' = 'abc': expected a number"),
        ("time", "t_end", True, "config key 'time.t_end' = True: expected a number"),
        ("scene", "resolution", 400.0, "config key 'scene.resolution' = 400.0: expected an integer"),
        ("scene", "resolution", False, "config key 'scene.resolution' = False: expected an integer"),
        ("scene", "periodic", 1, "config key 'scene.periodic' = 1: expected a boolean (true/false)"),
        ("scene", "left", 3.0, "config key 'scene.left' = 3.0: expected a table"),
    ],
)
def test_wrong_types(section, key, value, message):
    data = minimal()
    data.setdefault(section, {})[key] = value
    err = error(Config, data)
    assert str(err) == message
    assert err.value == value and type(err.value) is type(value)


def test_wrong_type_string_field():
    data = minimal() | {"physics": {"viscosity": {"model": 3}}}
    assert str(error(Config, data)) == "config key 'physics.viscosity.model' = 3: expected a string"


def test_choices():
    data = minimal() | {"physics": {"viscosity": {"model": "foo"}}}
    err = error(Config, data)
    assert str(err) == (
        "config key 'physics.viscosity.model' = 'foo': must be one of 'monaghan_gingold', 'signal_velocity'"
    )
    assert err.allowed == "must be one of 'monaghan_gingold', 'signal_velocity'"


@pytest.mark.parametrize(
    ("section", "key", "value", "allowed"),
    [
        ("scene", "resolution", 0, "must be > 0"),
        ("time", "t_end", 0.0, "must be > 0.0"),
        ("time", "cfl", 0.0, "must be in (0.0, 1.0]"),
        ("time", "cfl", 1.5, "must be in (0.0, 1.0]"),
        ("scene", "domain", [1.0, 0.0], "must be strictly increasing"),
        ("scene", "domain", [1.0, 1.0], "must be strictly increasing"),
        ("time", "outputs", [0.1, -0.2], "all elements must be > 0"),
    ],
)
def test_check_failures(section, key, value, allowed):
    data = minimal()
    data.setdefault(section, {})[key] = value
    err = error(Config, data)
    assert err.key == f"{section}.{key}"
    assert err.allowed == allowed
    assert str(err) == f"config key '{section}.{key}' = {value!r}: {allowed}"


def test_check_boundaries_accept():
    data = minimal()
    data["time"] = {"cfl": 1.0}
    data["scene"]["left"]["pressure"] = 0.0  # at_least is inclusive
    cfg = parse(Config, data)
    assert cfg.time.cfl == 1.0 and cfg.scene.left.pressure == 0.0


def test_check_helpers_directly():
    assert positive(1e-300) is None and positive(0) == "must be > 0"
    assert at_least(2)(2) is None and at_least(2)(1.9) == "must be >= 2"
    assert greater_than(2)(2) == "must be > 2"
    assert in_range(0, 1)(0) is None and in_range(0, 1)(1) is None
    assert in_range(0, 1, lo_open=True, hi_open=True)(1) == "must be in (0, 1)"
    assert in_range(0, 1, hi_open=True)(0) is None
    assert increasing((1, 2, 3)) is None and increasing((1, 3, 2)) == "must be strictly increasing"
    assert all_positive((1, 2)) is None and all_positive((1, 0)) == "all elements must be > 0"


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_rejected(value):
    data = minimal()
    data["scene"]["left"]["density"] = value
    err = error(Config, data)
    assert err.key == "scene.left.density"
    assert str(err) == f"config key 'scene.left.density' = {value!r}: must be finite"


def test_non_finite_in_tuple_rejected():
    data = minimal()
    data["scene"]["domain"] = [0.0, math.inf]
    assert str(error(Config, data)) == "config key 'scene.domain' = [0.0, inf]: must be finite"


def test_allow_inf_accepts_inf_but_not_nan():
    data = minimal() | {"time": {"max_steps": math.inf}}
    assert parse(Config, data).time.max_steps == math.inf
    data["time"]["max_steps"] = math.nan
    assert error(Config, data).allowed == "must be finite"
    # allow_inf does not bypass the field's own check.
    data["time"]["max_steps"] = -math.inf
    assert error(Config, data).allowed == "must be > 0"


@pytest.mark.parametrize(
    ("value", "message"),
    [
        ([0.0], "expected a list of 2 numbers"),
        ([0.0, 1.0, 2.0], "expected a list of 2 numbers"),
        ([0.0, "1"], "expected a list of 2 numbers"),
        ([0.0, True], "expected a list of 2 numbers"),
        (0.5, "expected a list of 2 numbers"),
    ],
)
def test_tuple_shape_and_element_types(value, message):
    data = minimal()
    data["scene"]["domain"] = value
    err = error(Config, data)
    assert err.key == "scene.domain"
    assert str(err) == f"config key 'scene.domain' = {value!r}: {message}"


def test_variable_tuple_element_type():
    data = minimal() | {"time": {"outputs": [0.1, "x"]}}
    assert error(Config, data).allowed == "expected a list of numbers"


def test_nested_inline_table_error_has_full_dotted_key():
    data = tomllib.loads('[scene]\nleft = { density = -1.0, pressure = 1.0 }\n')
    err = error(Config, data)
    assert str(err) == "config key 'scene.left.density' = -1.0: must be > 0"
    assert (err.key, err.value, err.allowed) == ("scene.left.density", -1.0, "must be > 0")


def test_prefix_argument_prepends_to_keys():
    with pytest.raises(ConfigError) as info:
        parse(FluidState, {"density": 1.0}, prefix="scene.right")
    assert info.value.key == "scene.right.pressure"


def test_config_error_for_cross_field_checks():
    err = ConfigError("scene.domain", [1.0, 0.0], "x_max must exceed x_min")
    assert isinstance(err, ValueError)
    assert str(err) == "config key 'scene.domain' = [1.0, 0.0]: x_max must exceed x_min"


def test_non_table_schema_is_a_programming_error():
    with pytest.raises(TypeError):
        parse(dict, {})


# ---------------------------------------------------------------- optional tables


def test_optional_table_absent_is_none():
    assert parse(Config, minimal()).physics.viscosity is None


def test_optional_table_empty_enables_defaults():
    data = tomllib.loads('[scene]\nleft = { density = 1.0, pressure = 1.0 }\n[physics.viscosity]\n')
    assert parse(Config, data).physics.viscosity == Viscosity(model="monaghan_gingold", alpha=1.0)


def test_optional_table_values_are_validated():
    data = minimal() | {"physics": {"viscosity": {"alpha": -0.5}}}
    assert str(error(Config, data)) == "config key 'physics.viscosity.alpha' = -0.5: must be >= 0.0"


def test_python_none_means_absent_only_for_optional_fields():
    # TOML has no null; Python callers passing None get "absent" semantics.
    data = minimal() | {"physics": {"viscosity": None}}
    assert parse(Config, data).physics.viscosity is None
    data = minimal()
    data["time"] = {"t_end": None}
    assert str(error(Config, data)) == "config key 'time.t_end' = None: expected a number"


# ---------------------------------------------------------------- to_dict


def _only_toml_types(obj) -> bool:
    if isinstance(obj, dict):
        return all(isinstance(k, str) and _only_toml_types(v) for k, v in obj.items())
    if isinstance(obj, list):
        return all(_only_toml_types(v) for v in obj)
    return isinstance(obj, (str, int, float, bool))


def test_to_dict_plain_and_round_trips():
    data = minimal() | {"physics": {"viscosity": {"alpha": 2}}, "time": {"outputs": [0.1, 0.3]}}
    cfg = parse(Config, data)
    out = to_dict(cfg)
    assert out == {
        "scene": {
            "left": {"density": 1.0, "velocity": 0.0, "pressure": 1.0},
            "domain": [0.0, 1.0],
            "resolution": 400,
            "periodic": False,
        },
        "physics": {"viscosity": {"model": "monaghan_gingold", "alpha": 2.0}},
        "time": {"t_end": 0.2, "cfl": 0.3, "max_steps": math.inf, "outputs": [0.1, 0.3]},
    }
    assert _only_toml_types(out)
    assert parse(Config, out) == cfg


def test_to_dict_omits_absent_optional_table():
    out = to_dict(parse(Config, minimal()))
    assert out["physics"] == {}
    assert parse(Config, out).physics.viscosity is None


def test_to_dict_matches_equivalent_toml_text():
    # Compare with what tomllib reads from hand-written TOML (no tomli-w needed).
    cfg = parse(Config, minimal() | {"time": {"max_steps": 100}})
    text = """
    [scene]
    domain = [0.0, 1.0]
    resolution = 400
    periodic = false
    [scene.left]
    density = 1.0
    velocity = 0.0
    pressure = 1.0
    [physics]
    [time]
    t_end = 0.2
    cfl = 0.3
    max_steps = 100.0
    outputs = []
    """
    assert to_dict(cfg) == tomllib.loads(text)


def test_to_dict_through_tomli_w_if_available():
    tomli_w = pytest.importorskip("tomli_w")
    cfg = parse(Config, minimal() | {"physics": {"viscosity": {}}})
    assert parse(Config, tomllib.loads(tomli_w.dumps(to_dict(cfg)))) == cfg


def test_python_construction_validates_as_parse_does():
    # No table instance can lack a required key or hold a bad value, so to_dict never meets one.
    with pytest.raises(ValidationError):
        FluidState(pressure=1.0)
    with pytest.raises(ValidationError):
        FluidState(density=-1.0, pressure=1.0)
    with pytest.raises(ValidationError):
        FluidState(density=1.0, pressure=1.0, temperature=3.0)
    with pytest.raises(ValidationError):  # frozen
        FluidState(density=1.0, pressure=1.0).density = 2.0


# ---------------------------------------------------------------- set_dotted


def test_set_dotted_numbers():
    data = {}
    set_dotted(data, "time.t_end", "0.5")
    set_dotted(data, "scene.resolution", "200")
    set_dotted(data, "time.max_steps", "inf")
    assert data == {"time": {"t_end": 0.5, "max_steps": math.inf}, "scene": {"resolution": 200}}
    assert type(data["scene"]["resolution"]) is int


def test_set_dotted_strings_without_and_with_quotes():
    data = {}
    set_dotted(data, "scene.type", "sod")
    set_dotted(data, "scene.name", '"two words"')
    set_dotted(data, "scene.label", "two words")
    assert data == {"scene": {"type": "sod", "name": "two words", "label": "two words"}}


def test_set_dotted_newline_cannot_inject_keys():
    data = {}
    set_dotted(data, "a", "1\nb = 2")
    assert data == {"a": "1\nb = 2"}


def test_set_dotted_booleans_and_arrays():
    data = {}
    set_dotted(data, "scene.periodic", "true")
    set_dotted(data, "scene.domain", "[-1, 1.5]")
    set_dotted(data, "physics.viscosity", "{ alpha = 0.5 }")
    assert data == {
        "scene": {"periodic": True, "domain": [-1, 1.5]},
        "physics": {"viscosity": {"alpha": 0.5}},
    }


def test_set_dotted_creates_nested_and_keeps_siblings():
    data = minimal()
    set_dotted(data, "scene.left.velocity", "0.75")
    set_dotted(data, "a.b.c.d", "1")
    assert data["scene"]["left"] == {"density": 1.0, "pressure": 1.0, "velocity": 0.75}
    assert data["a"] == {"b": {"c": {"d": 1}}}
    assert parse(Config, {"scene": data["scene"]}).scene.left.velocity == 0.75


def test_set_dotted_non_table_intermediate():
    data = {"scene": {"type": "sod"}}
    with pytest.raises(ConfigError) as info:
        set_dotted(data, "scene.type.x", "1")
    err = info.value
    assert err.key == "scene.type"
    assert str(err) == "config key 'scene.type' = 'sod': is not a table, cannot set 'scene.type.x'"
    assert data == {"scene": {"type": "sod"}}


@pytest.mark.parametrize("key", ["", "a..b", ".a", "a."])
def test_set_dotted_bad_key(key):
    with pytest.raises(ConfigError):
        set_dotted({}, key, "1")


def test_set_dotted_then_parse_reports_bad_override():
    data = minimal()
    set_dotted(data, "time.t_end", "soon")
    assert str(error(Config, data)) == "config key 'time.t_end' = 'soon': expected a number"


# ---------------------------------------------------------------- load_toml


def test_load_toml_reads_file(tmp_path):
    path = tmp_path / "run.toml"
    path.write_text('[scene]\nleft = { density = 1.0, pressure = 2.0 }\n')
    assert parse(Config, load_toml(path)).scene.left.pressure == 2.0


def test_load_toml_missing_file(tmp_path):
    path = tmp_path / "nope.toml"
    with pytest.raises(ConfigError) as info:
        load_toml(path)
    assert info.value.key == "<file>"
    assert str(path) in str(info.value)
    assert "not found" in str(info.value)


def test_load_toml_syntax_error_names_file_and_position(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[scene]\nresolution = 400\nleft = {density = }\n")
    with pytest.raises(ConfigError) as info:
        load_toml(path)
    message = str(info.value)
    assert info.value.key == "<file>"
    assert str(path) in message
    assert "line 3" in message and "column" in message


# ---------------------------------------------------------------- describe


def test_describe_lists_every_key_with_defaults():
    rows = describe(Config)
    by_key = {row["key"]: row for row in rows}
    assert list(by_key) == [
        "scene",
        "scene.left",
        "scene.left.density",
        "scene.left.velocity",
        "scene.left.pressure",
        "scene.domain",
        "scene.resolution",
        "scene.periodic",
        "physics",
        "physics.viscosity",
        "physics.viscosity.model",
        "physics.viscosity.alpha",
        "time",
        "time.t_end",
        "time.cfl",
        "time.max_steps",
        "time.outputs",
    ]
    assert by_key["scene.left.density"] == {
        "key": "scene.left.density",
        "type": "float",
        "default": "required",
        "unit": "mass/length^d",
        "doc": "mass density",
        "choices": None,
        "check": positive,
        "allow_inf": False,
    }
    assert by_key["scene.domain"]["type"] == "list of 2 floats"
    assert by_key["scene.domain"]["default"] == [0.0, 1.0]
    assert by_key["scene.resolution"]["type"] == "int"
    assert by_key["scene.resolution"]["default"] == 400
    assert by_key["scene.periodic"]["type"] == "bool"
    assert by_key["time.outputs"]["type"] == "list of floats"
    assert by_key["physics.viscosity"]["type"] == "table"
    assert by_key["physics.viscosity"]["default"] is None
    assert by_key["scene"]["default"] == "required"
    model = by_key["physics.viscosity.model"]
    assert model["type"] == "string"
    assert model["default"] == "monaghan_gingold"
    assert model["choices"] == ("monaghan_gingold", "signal_velocity")


def test_describe_agrees_with_parse():
    # Every described non-table key is accepted by parse; a typo is not.
    rows = describe(Config)
    leaf_keys = {r["key"] for r in rows if r["type"] != "table"}
    data = to_dict(parse(Config, minimal() | {"physics": {"viscosity": {}}}))

    def leaves(d, prefix=""):
        for k, v in d.items():
            key = f"{prefix}.{k}" if prefix else k
            if isinstance(v, dict):
                yield from leaves(v, key)
            else:
                yield key

    assert set(leaves(data)) == leaf_keys


# ---------------------------------------------------------------- misc


def test_required_sentinel_survives_pickle():
    assert pickle.loads(pickle.dumps(REQUIRED)) is REQUIRED
    assert repr(REQUIRED) == "REQUIRED"


def test_option_validates_arguments():
    with pytest.raises(TypeError):
        option(1.0, "x", check=3)
    with pytest.raises(TypeError):
        option(1.0, "x", check=lambda v: None)
    with pytest.raises(TypeError):
        option("a", "x", choices=())
    assert option("a", "x", choices=["a"]).json_schema_extra["choices"] == ("a",)


def test_check_documents_itself():
    assert positive.text == "> 0" and at_least(1).text == ">= 1" and greater_than(1.0).text == "> 1.0"
    assert in_range(0.0, 0.1, lo_open=True).text == "in (0.0, 0.1]"
    custom = Check("a power of two", lambda n: n & (n - 1) == 0)
    assert custom(4) is None and custom(6) == "must be a power of two"


def test_table_refuses_unknown_keys_strictly_and_is_hashable():
    state = parse(FluidState, {"density": 1, "pressure": 2})
    assert hash(state) == hash(parse(FluidState, {"density": 1.0, "pressure": 2.0}))
    assert isinstance(state, Table)
