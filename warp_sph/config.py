"""The config file: the tables assembled from their owners, presets, `--set` and the scene registry.

Each table is defined next to the code that reads it: `[eos]` in physics/eos.py, `[smoothing]` in
smoothing/config.py, `[physics.viscosity]` in physics/viscosity.py, `[physics.conductivity]` in
physics/conductivity.py, `[physics.gravity]` in physics/gravity/shared.py, `[integrator]` and
`[time]` and `[run]` in run_tables.py (plain tables, so that loading a config imports no engine or
integrator), `[output]` in schedules.py, and each scene's `[scene]` table in its module under
scenes/. This module only puts them together, loads the file and applies presets and overrides; it
is the one place where the config meets the scene registry. Loading a config imports no engine, no
integrator, no parallel layer and sets no global Warp state (tests/test_imports.py).

Precedence: defaults < file < `preset` < `--set key=value` overrides < explicit CLI flags
(--device, --precision). A top-level `preset = "fast" | "balanced" | "accurate"` picks a point on the
speed-accuracy trade (see PRESETS). The `[scene]` table is chosen by `scene.type`; a
`[physics.<term>]` table's presence enables that term.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Annotated, Union

from pydantic import Field, PrivateAttr

from .physics.conductivity import ConductivityConfig
from .physics.eos import EosConfig
from .physics.formulation import FORMULATION_DOC, FORMULATIONS
from .physics.gravity import GravityConfig
from .physics.viscosity import ViscosityConfig
from .run_tables import IntegratorConfig, RunConfig, RunTimeConfig, TimeConfig
from .scenes import SCENES
from .schedules import OutputConfig
from .schema import REQUIRED, ConfigError, Table, load_toml, option, parse, set_dotted, to_dict
from .smoothing.config import SmoothingConfig

RUN_CONFIG_NAME, RUN_METADATA_NAME = "config.toml", "metadata.json"
"""What a run directory holds (warp_sph.io.run_directory writes them): a config.toml beside a
metadata.json is the resolved config of a run."""

# Points on the speed-accuracy trade. A preset sets its keys over the file's values
# (defaults < file < preset < --set < flags), so that `--set preset=accurate` turns any scene into its
# accurate variant; change single keys of a preset with --set. Viscosity keys apply only where the
# scene enables viscosity. Measured cost and error: README and benchmarks/RESULTS.md.
PRESETS: dict[str, dict[str, object]] = {
    # fast is the seed's scheme; the integral gradient does not pay with one uniform h (Sod at 400:
    # L1 0.0154 against 0.0142 with the kernel gradient, benchmarks/RESULTS.md).
    "fast": {
        "smoothing.kernel": "cubic_spline", "smoothing.eta": 1.2, "smoothing.h_mode": "uniform",
        "smoothing.gradient": "kernel", "run.precision": "float32", "time.cfl": 0.3,
        "physics.viscosity.switch": "none", "physics.viscosity.alpha": 1.0,
    },
    # balanced and accurate keep the file's kernel and eta: the scene chose them for its dimension
    # (M4 at eta 1.0 is best in 1D and noisy in 2D: Gresho L1 0.168 against 0.107 at 48 with 1.2).
    "balanced": {
        "smoothing.h_mode": "adaptive", "run.precision": "float32", "time.cfl": 0.25,
        "physics.viscosity.switch": "cullen_dehnen", "physics.viscosity.alpha_min": 0.0,
    },
    "accurate": {
        "smoothing.h_mode": "adaptive", "run.precision": "float64", "time.cfl": 0.2,
        "physics.viscosity.switch": "cullen_dehnen", "physics.viscosity.alpha_min": 0.0,
    },
}


def apply_preset(data: dict, name) -> None:
    """Set the keys of preset `name` in `data` (in place)."""
    if name not in PRESETS:
        raise ConfigError("preset", name, "must be one of " + ", ".join(repr(p) for p in PRESETS))
    for dotted, value in PRESETS[name].items():
        *tables, leaf = dotted.split(".")
        if dotted.startswith("physics.viscosity.") and not isinstance(data.get("physics", {}).get("viscosity"), dict):
            continue
        node = data
        for table in tables:
            node = node.setdefault(table, {})
            if not isinstance(node, dict):
                break
        else:
            node[leaf] = value


class PhysicsConfig(Table):
    """[physics]: the optional terms; a table's presence enables its term."""

    viscosity: ViscosityConfig | None = option(None, "artificial viscosity; the table's presence enables it")
    conductivity: ConductivityConfig | None = option(
        None, "artificial conductivity at contact discontinuities (Price 2008); presence enables it")
    gravity: GravityConfig | None = option(
        None, "gravity: external field and/or self-gravity; the table's presence enables it")
    formulation: str = option("density_entropy", FORMULATION_DOC, choices=FORMULATIONS)


class Tables(Table):
    """Every table except [scene]: what a Simulation reads. From arrays, `time.t_end` may be absent."""

    eos: EosConfig = option(EosConfig(), "equation of state")
    smoothing: SmoothingConfig = option(SmoothingConfig(), "smoothing kernel and length")
    physics: PhysicsConfig = option(PhysicsConfig(), "optional physics terms")
    integrator: IntegratorConfig = option(IntegratorConfig(), "time integrator")
    time: TimeConfig = option(TimeConfig(), "time span and step")
    output: OutputConfig = option(OutputConfig(), "snapshots")
    run: RunConfig = option(RunConfig(), "device and execution")


SceneTable = Annotated[Union[tuple(scene.config_class for scene in SCENES.values())], Field(discriminator="type")]
"""The [scene] table: scene.type picks the scene's own table (a discriminated union)."""


class Config(Tables):
    """A config file, validated: the [scene] table and every other table; the run ends at time.t_end."""

    time: RunTimeConfig = option(REQUIRED, "time span and step")
    scene: SceneTable = option(REQUIRED, "the scene; scene.type selects its table")
    _name: str = PrivateAttr("run")
    _preset: str | None = PrivateAttr(None)
    _source_run_directory: Path | None = PrivateAttr(None)

    @property
    def name(self) -> str:
        """The config file's stem, used for the default run directory (the run directory's name for the
        config.toml of a run directory)."""
        return self._name

    @property
    def preset(self) -> str | None:
        """The preset the config was resolved with (its keys are already applied), or None."""
        return self._preset

    @property
    def source_run_directory(self) -> Path | None:
        """The run directory this config was read from (its config.toml), or None: repeating the run
        writes there again instead of to runs/config."""
        return self._source_run_directory

    @property
    def scene_type(self) -> str:
        return self.scene.type

    @property
    def output_interval(self) -> float:
        return self.output.snapshot_interval(self.time.t_end)

    def to_dict(self) -> dict:
        """The resolved config (every default filled in), ready for TOML."""
        scene = to_dict(self.scene)
        out = {"scene": {"type": scene.pop("type"), **scene}}
        out.update({name: value for name, value in to_dict(self).items() if name != "scene"})
        return out


def load_config(source, overrides=(), device: str | None = None, precision: str | None = None) -> Config:
    """Parse a config from a TOML path or a dict, apply `--set` overrides and CLI flags, validate it all."""
    run_directory = None
    inherited_preset = None
    if isinstance(source, Config):
        data = source.to_dict()
        name = source.name
        run_directory, inherited_preset = source.source_run_directory, source.preset
    elif isinstance(source, dict):
        data = copy.deepcopy(source)
        name = "run"
    else:
        data = load_toml(source)
        path = Path(source)
        name = path.stem
        if path.name == RUN_CONFIG_NAME and (path.parent / RUN_METADATA_NAME).is_file():
            # The resolved config of a run directory: repeat the run there (and name it so).
            run_directory = path.parent.absolute()
            name = run_directory.name
    if not isinstance(source, (Config, dict)):
        _resolve_paths(data, Path(source).absolute().parent)
    parsed_overrides = []
    for item in overrides:
        key, sep, raw = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError("--set", item, "expected KEY=VALUE, e.g. --set time.t_end=0.1")
        parsed_overrides.append((key.strip(), raw.strip()))
    for key, raw in parsed_overrides:
        if key == "preset":
            set_dotted(data, key, raw)
    preset = data.pop("preset", None)
    if preset is not None:
        apply_preset(data, preset)
    for key, raw in parsed_overrides:
        if key != "preset":
            set_dotted(data, key, raw)
    _resolve_paths(data, Path.cwd())  # paths given with --set: relative to where the command runs
    if device is not None:
        set_dotted(data, "run.device", device)
    if precision is not None:
        set_dotted(data, "run.precision", precision)
    config = parse(Config, data)
    config._name = name
    config._preset = preset if preset is not None else inherited_preset
    config._source_run_directory = run_directory
    return config


def _resolve_paths(data: dict, base: Path) -> None:
    """Make the scene's path keys (SceneType.path_keys) absolute against `base`, so the resolved config
    finds the file from anywhere (a run directory's config.toml too)."""
    scene = data.get("scene")
    if not isinstance(scene, dict) or scene.get("type") not in SCENES:
        return
    for key in SCENES[scene["type"]].path_keys:
        value = scene.get(key)
        if isinstance(value, str) and value and not Path(value).is_absolute():
            scene[key] = str((base / value).resolve())


def load_tables(data: dict) -> Tables:
    """Validate the tables of a Simulation made without a config file (Simulation.from_arrays)."""
    return parse(Tables, copy.deepcopy(data))
