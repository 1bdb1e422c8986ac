"""The validation problems, one module each, and their registry: run one by name (run_problem), and
draw the report's figure of a result by its kind (FIGURES, used by warp_sph.validation.report).

Each module (riemann.py, sedov.py, noh.py, gresho.py, kelvin_helmholtz.py, hydrostatic_atmosphere.py,
rayleigh_taylor.py, evrard.py, polytrope.py) defines its validate_* function, its SETTINGS, the
figure of its results and PROBLEM (common.Problem), which is all the registry reads: a new problem is
a new module and one line in ALL_PROBLEMS. What the result dicts hold: common.py.
"""

from __future__ import annotations

from . import (
    evrard,
    gresho,
    hydrostatic_atmosphere,
    kelvin_helmholtz,
    noh,
    polytrope,
    rayleigh_taylor,
    riemann,
    sedov,
)
from .common import Problem
from .evrard import EVRARD_REFERENCE_SHELLS, evrard_energy_figure, validate_evrard
from .gresho import validate_gresho
from .hydrostatic_atmosphere import validate_hydrostatic_atmosphere
from .kelvin_helmholtz import validate_kelvin_helmholtz
from .noh import validate_noh
from .polytrope import validate_polytrope
from .rayleigh_taylor import validate_rayleigh_taylor
from .riemann import RIEMANN_PROBLEMS, RIEMANN_WINDOW, validate_riemann
from .sedov import validate_sedov

__all__ = [
    "ALL_PROBLEMS", "EVRARD_REFERENCE_SHELLS", "FIGURES", "PROBLEMS", "Problem", "RIEMANN_PROBLEMS", "RIEMANN_WINDOW",
    "SETTINGS", "evrard_energy_figure", "run_problem", "validate_evrard", "validate_gresho",
    "validate_hydrostatic_atmosphere", "validate_kelvin_helmholtz", "validate_noh", "validate_polytrope",
    "validate_rayleigh_taylor", "validate_riemann", "validate_sedov",
]

ALL_PROBLEMS: tuple[Problem, ...] = (
    riemann.PROBLEM, sedov.PROBLEM, noh.PROBLEM, gresho.PROBLEM, kelvin_helmholtz.PROBLEM,
    hydrostatic_atmosphere.PROBLEM, rayleigh_taylor.PROBLEM, evrard.PROBLEM, polytrope.PROBLEM,
)
"""The registry, in the order validation/validate.py runs them."""

PROBLEMS = {name: run for problem in ALL_PROBLEMS for name, run in problem.runs.items()}
"""name -> function(resolutions=None, device=None, quick=False, configs_dir=None, t_end=None, log=None)."""

FIGURES = {problem.kind: problem.figure for problem in ALL_PROBLEMS}
"""result["kind"] -> figure(pyplot, result): the report's picture of result["plot"]."""

SETTINGS = {key: value for problem in ALL_PROBLEMS for key, value in problem.settings.items()}
"""Default and quick settings per problem (resolutions, and t_end where the problem sets one)."""


def run_problem(name: str, device=None, quick: bool = False, resolutions=None, configs_dir=None, log=None) -> dict:
    """Run one validation problem by name (see PROBLEMS)."""
    if name not in PROBLEMS:
        raise KeyError(f"unknown validation problem {name!r}: choose from {', '.join(PROBLEMS)}")
    return PROBLEMS[name](resolutions=resolutions, device=device, quick=quick, configs_dir=configs_dir, log=log)
