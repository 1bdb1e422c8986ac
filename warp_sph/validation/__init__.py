"""Validation runner: each problem at several resolutions, errors against exact/reference solutions.

    from warp_sph.validation import run_problem, PROBLEMS
    result = run_problem("sod", device="cuda:0", quick=True, configs_dir="configs")

`validation/validate.py` (in the repository) runs them all and writes a report (markdown, JSON, plots).
Metric definitions: `warp_sph.validation.metrics` (L1 = plain particle mean of |f - f_exact|,
unnormalised).
"""

from .metrics import (
    L1_DEFINITION,
    azimuthal_velocity,
    convergence_orders,
    l1_error,
    mass_radius,
    peak_radius,
    radial_distance,
    radial_profile,
    threshold_radius,
)
from .problems import (
    PROBLEMS,
    RIEMANN_PROBLEMS,
    SETTINGS,
    run_problem,
    validate_evrard,
    validate_gresho,
    validate_hydrostatic_atmosphere,
    validate_kelvin_helmholtz,
    validate_noh,
    validate_rayleigh_taylor,
    validate_polytrope,
    validate_riemann,
    validate_sedov,
)

__all__ = [
    "L1_DEFINITION",
    "PROBLEMS",
    "RIEMANN_PROBLEMS",
    "SETTINGS",
    "azimuthal_velocity",
    "convergence_orders",
    "l1_error",
    "mass_radius",
    "peak_radius",
    "radial_distance",
    "radial_profile",
    "run_problem",
    "threshold_radius",
    "validate_evrard",
    "validate_gresho",
    "validate_hydrostatic_atmosphere",
    "validate_kelvin_helmholtz",
    "validate_noh",
    "validate_rayleigh_taylor",
    "validate_polytrope",
    "validate_riemann",
    "validate_sedov",
]
