"""Scene types: each turns its `[scene]` table into particles (see `warp-sph scenes`).

A scene module defines NAME, DESCRIPTION, its table `SceneConfig` (a schema.Table),
`build(config) -> Scene` (warp_sph.initial_conditions: particles, not solver settings) and
`particle_count(config) -> int`, the count `build` makes, from the parameters alone (no particles:
warp_sph.resources sizes a run with it before anything is allocated; `COUNT_IS_ESTIMATE = True`
where it is an estimate) and, where it has a resolution, `MIN_RESOLUTION`, the least one it accepts (or `minimum_resolution(config)`
where that depends on the other keys);
the registry below imports it and lists it in SCENE_MODULES, the order `warp-sph scenes` and the
docs use.
warp_sph.config turns the tables into the [scene] union; `build_scene` runs a scene of a config.
"""

from dataclasses import dataclass, replace
from typing import Callable, Literal

from pydantic import create_model

from ..initial_conditions import Scene
from . import evrard, gresho, hydrostatic_atmosphere, kelvin_helmholtz, noh, particles_file, polytrope
from . import rayleigh_taylor, riemann_1d, sedov, square_contact

SCENE_MODULES = (riemann_1d, kelvin_helmholtz, sedov, gresho, noh, hydrostatic_atmosphere, rayleigh_taylor, evrard,
                 polytrope, square_contact, particles_file)


@dataclass(frozen=True)
class SceneType:
    name: str
    description: str
    config_class: type
    """The scene's table with its `type` key (the tag of the [scene] union)."""
    build: Callable
    particle_count: Callable
    """config -> the particle count of `build`, without making the particles."""
    count_is_estimate: bool = False
    min_resolution: int | None = None
    setup_evaluates: bool = False
    """The set-up evaluates an Engine of the particles (device memory of its own while it runs)."""
    path_keys: tuple = ()
    """Keys of the table that are paths (resolved against the config file's folder)."""
    minimum_resolution: Callable | None = None
    """config -> the least resolution it accepts with its other keys, where that depends on them
    (riemann_1d: the density ratio); else min_resolution."""


def scene_type(module) -> SceneType:
    table = create_model(module.SceneConfig.__name__, __base__=module.SceneConfig, __module__=module.__name__,
                         type=(Literal[module.NAME], module.NAME))
    return SceneType(module.NAME, module.DESCRIPTION, table, module.build, module.particle_count,
                     getattr(module, "COUNT_IS_ESTIMATE", False), getattr(module, "MIN_RESOLUTION", None),
                     getattr(module, "SETUP_EVALUATES", False), tuple(getattr(module, "PATH_KEYS", ())),
                     getattr(module, "minimum_resolution", None))


SCENES: dict[str, SceneType] = {module.NAME: scene_type(module) for module in SCENE_MODULES}


def build_scene(config) -> Scene:
    """The particles of a validated config (warp_sph.config.Config), with the config and description attached."""
    scene_type = SCENES[config.scene_type]
    return replace(scene_type.build(config), config=config, description=scene_type.description)
