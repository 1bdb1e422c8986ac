"""The config schema: every TOML table and key a scene file may hold, with defaults and checks.

Precedence: defaults < file < `preset` < `--set key=value` overrides < explicit CLI flags
(--device, --precision). A top-level `preset = "fast" | "balanced" | "accurate"` picks a point on the
speed-accuracy trade (see PRESETS).
The `[scene]` table is chosen by `scene.type` (see `warp_sph.scenes`); a `[physics.<term>]` table's
presence enables that term.
"""

from __future__ import annotations

import copy
import re
from pathlib import Path
from typing import Annotated, Union

from pydantic import Field, PrivateAttr

from .integrators import GRAPH_MODES, INTEGRATORS
from .physics.gravity import DEFAULT_OPENING_ANGLE, EXTERNAL_FIELDS, GRAVITY_METHODS, SOFTENING_KINDS
from .physics.spec import VISCOSITY_MODELS, VISCOSITY_SWITCHES
from .precision import PRECISIONS
from .scenes import SCENES
from .schema import (
    REQUIRED,
    Check,
    ConfigError,
    Table,
    at_least,
    greater_than,
    in_range,
    load_toml,
    option,
    parse,
    positive,
    set_dotted,
    to_dict,
)
from .smoothing import SMOOTHING_KERNELS

H_MODES = ("uniform", "per_particle", "adaptive")
DEVICE_NAME = Check("auto, cpu, cuda or cuda:N",
                    lambda name: name in ("auto", "cpu", "cuda") or re.fullmatch(r"cuda:\d+", name) is not None)

# Points on the speed-accuracy trade. A preset sets its keys over the file's values
# (defaults < file < preset < --set < flags), so that `--set preset=accurate` turns any scene into its
# accurate variant; change single keys of a preset with --set. Viscosity keys apply only where the
# scene enables viscosity. Measured cost and error: README and benchmarks/RESULTS.md.
PRESETS: dict[str, dict[str, object]] = {
    "fast": {
        "smoothing.kernel": "cubic_spline", "smoothing.eta": 1.2, "smoothing.h_mode": "uniform",
        "run.precision": "float32", "time.cfl": 0.3, "physics.viscosity.switch": "none",
    },
    "balanced": {
        "smoothing.kernel": "cubic_spline", "smoothing.eta": 1.2, "smoothing.h_mode": "adaptive",
        "run.precision": "float32", "time.cfl": 0.25, "physics.viscosity.switch": "balsara",
    },
    "accurate": {
        "smoothing.kernel": "quintic_spline", "smoothing.eta": 1.0, "smoothing.h_mode": "adaptive",
        "run.precision": "float64", "time.cfl": 0.2, "physics.viscosity.switch": "balsara",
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


class EosConfig(Table):
    gamma: float = option(5.0 / 3.0, "adiabatic index of the ideal gas", check=greater_than(1.0))


class SmoothingConfig(Table):
    kernel: str = option("cubic_spline", "smoothing kernel W", choices=tuple(SMOOTHING_KERNELS))
    eta: float = option(1.2, "h = eta * (m / rho)^(1/d): smoothing length over mean particle spacing", check=positive)
    h_mode: str = option("uniform", "uniform: one h for all particles, from the largest initial spacing (or `smoothing.h`); "
            "per_particle: h_i = eta (m_i / rho_i)^(1/d) from the initial state, then constant; "
            "adaptive: h_i = eta (m_i / rho_i)^(1/d) solved with the density at every evaluation, with grad-h terms",
            choices=H_MODES,)
    h: float | None = option(None, "fixed smoothing length for h_mode = uniform", unit="length", check=positive)
    tolerance: float = option(1e-4, "adaptive: relative tolerance of rho(h) = m (eta / h)^d", check=in_range(0.0, 0.1, lo_open=True))
    max_iterations: int = option(30, "adaptive: Newton-bisection iterations per particle and evaluation", check=at_least(1))


class ViscosityConfig(Table):
    model: str = option("monaghan_gingold", "form of Pi_ij", choices=VISCOSITY_MODELS)
    alpha: float = option(1.0, "linear (bulk) coefficient", check=at_least(0.0))
    beta: float = option(2.0, "quadratic coefficient (monaghan_gingold; use 3 for signal_velocity)", check=at_least(0.0))
    epsilon: float = option(0.01, "monaghan_gingold: softening of mu_ij, in units of h^2", check=positive)
    switch: str = option("none", "balsara: shear limiter (Balsara 1995); morris_monaghan: time-dependent alpha in [alpha_min, alpha] "
            "(Morris & Monaghan 1997); morris_monaghan_balsara: both",
            choices=VISCOSITY_SWITCHES,)
    alpha_min: float = option(0.1, "morris_monaghan: floor of the time-dependent alpha", check=at_least(0.0))
    decay: float = option(0.1, "morris_monaghan: alpha decays on the time scale h / (decay c)", check=positive)


class ConductivityConfig(Table):
    alpha: float = option(1.0, "alpha_u of Price (2008): strength of the thermal-energy diffusion", check=positive)


class GravityConfig(Table):
    external: str = option("none", "external field: none, uniform (g) or point_mass (point_mass at point_position)",
                        choices=EXTERNAL_FIELDS)
    g: tuple[float, ...] = option((), "uniform: the field vector, one component per axis", unit="length/time^2")
    point_mass: float = option(1.0, "point_mass: its mass M", unit="mass", check=positive)
    point_position: tuple[float, ...] = option((), "point_mass: its position, one component per axis", unit="length")
    self_gravity: bool = option(False, "self-gravity of the particles (solver: `method`); open boundaries only")
    G: float = option(1.0, "gravitational constant", check=positive)
    softening: float = option(0.01, "softening length eps (Plummer) or h (kernel); also in dt <= C sqrt(eps / |a|)",
                        unit="length", check=positive)
    softening_kind: str = option("plummer", "plummer: -Gm / sqrt(r^2 + eps^2); kernel: cubic spline softened potential "
                        "(Price & Monaghan 2007), Newtonian beyond 2 eps", choices=SOFTENING_KINDS)
    dt_factor: float = option(0.3, "C in dt <= C sqrt(eps / |a_i|)", check=positive)
    method: str = option("direct", "self-gravity solver: direct (exact sum, O(N^2)) or tree (Barnes-Hut octree rebuilt on the "
                        "device each evaluation, O(N log N), monopole + quadrupole; 2D and 3D)",
                        choices=GRAVITY_METHODS)
    opening_angle: float = option(DEFAULT_OPENING_ANGLE, "tree: theta; a node is used whole when |x - c| > b_max / theta (b_max: centre of mass to "
                        "farthest corner of its box). Measured on Plummer spheres of 8e3-3.2e4 particles: RMS force "
                        "error 0.3-0.7 % at 0.5, 0.05-0.08 % at 0.3 (2-2.5 times the cost)",
                        check=in_range(0.0, 1.0, lo_open=True))


class PhysicsConfig(Table):
    viscosity: ViscosityConfig | None = option(None, "artificial viscosity; the table's presence enables it")
    conductivity: ConductivityConfig | None = option(None, "artificial conductivity at contact discontinuities (Price 2008); presence enables it")
    gravity: GravityConfig | None = option(None, "gravity: external field and/or self-gravity; the table's presence enables it")


class IntegratorConfig(Table):
    scheme: str = option("auto", "auto: leapfrog without viscosity, rk2 with it", choices=("auto",) + INTEGRATORS)


class TimeConfig(Table):
    t_end: float = option(REQUIRED, "end time of the run", unit="time", check=positive)
    cfl: float = option(0.25, "Courant number C in dt = C min_i h_i / v_sig,i", check=in_range(0.0, 10.0, lo_open=True))
    dt: float | None = option(None, "fixed time step instead of the CFL criterion", unit="time", check=positive)


class OutputConfig(Table):
    interval: float | None = option(None, "simulated time between snapshots (default: t_end / 10)", unit="time", check=positive)
    directory: str = option("", "run directory (default: runs/<config name>); --out overrides it")
    checkpoint_interval: float | None = option(None, "simulated time between restart checkpoints in <run>/checkpoints (default: at every snapshot; "
            "0: none by simulated time); taken between batches, never shortening a step",
            unit="time", check=at_least(0.0),)
    checkpoint_wall_seconds: float | None = option(None, "also checkpoint when this much wall-clock time passed since the last one", unit="s",
                        check=positive)


class RunConfig(Table):
    device: str = option("auto", "auto (CUDA if present, else CPU), cpu, cuda, cuda:N", check=DEVICE_NAME)
    precision: str = option("float32", "floating-point precision of all state", choices=PRECISIONS)
    sort_interval: int = option(25, "reorder particles by grid cell every N steps (0: never)", check=at_least(0))
    check_interval: int = option(16, "steps between host checks (clock read and NaN guard)", check=at_least(1))
    graph: str = option("auto", "replay each step as a captured Warp graph (less launch overhead): auto = on for CUDA",
                        choices=GRAPH_MODES)
    grid_cells_per_radius: int = option(1, "neighbour-grid cells per interaction radius: finer cells test fewer candidate pairs "
                        "but visit more cells", choices=(1, 2, 3))


class Tables(Table):
    """Every table except [scene], which scene.type selects."""

    eos: EosConfig = option(EosConfig(), "equation of state")
    smoothing: SmoothingConfig = option(SmoothingConfig(), "smoothing kernel and length")
    physics: PhysicsConfig = option(PhysicsConfig(), "optional physics terms")
    integrator: IntegratorConfig = option(IntegratorConfig(), "time integrator")
    time: TimeConfig = option(REQUIRED, "time span and step")
    output: OutputConfig = option(OutputConfig(), "snapshots")
    run: RunConfig = option(RunConfig(), "device and execution")


SceneTable = Annotated[Union[tuple(scene.config_class for scene in SCENES.values())], Field(discriminator="type")]
"""The [scene] table: scene.type picks the scene's own table (a discriminated union)."""


class Config(Tables):
    """A whole validated config: the [scene] table and every other table."""

    scene: SceneTable = option(REQUIRED, "the scene; scene.type selects its table")
    _name: str = PrivateAttr("run")

    @property
    def name(self) -> str:
        """The config file's stem, used for the default run directory."""
        return self._name

    @property
    def scene_type(self) -> str:
        return self.scene.type

    @property
    def output_interval(self) -> float:
        return self.output.interval if self.output.interval is not None else self.time.t_end / 10.0

    def to_dict(self) -> dict:
        """The resolved config (every default filled in), ready for TOML."""
        scene = to_dict(self.scene)
        out = {"scene": {"type": scene.pop("type"), **scene}}
        out.update({name: value for name, value in to_dict(self).items() if name != "scene"})
        return out


def load_config(source, overrides=(), device: str | None = None, precision: str | None = None) -> Config:
    """Parse a config from a TOML path or a dict, apply `--set` overrides and CLI flags, validate it all."""
    if isinstance(source, Config):
        data = source.to_dict()
        name = source.name
    elif isinstance(source, dict):
        data = copy.deepcopy(source)
        name = "run"
    else:
        data = load_toml(source)
        name = Path(source).stem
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
    if device is not None:
        set_dotted(data, "run.device", device)
    if precision is not None:
        set_dotted(data, "run.precision", precision)
    config = parse(Config, data)
    config._name = name
    return config
