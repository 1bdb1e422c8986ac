"""Degenerate input that a valid config can still describe, caught before a run does something
meaningless (each error names the key to change; ConfigError, exit code 2):

- values that overflow: P = A rho^gamma must stay finite and non-zero in the run's precision for
  densities within DENSITY_RANGE of the initial ones (eos.gamma = 1e6 overflows at any density that is
  not exactly 1; gamma = 50 in float32 at a factor 10), and the initial entropies must be finite;
- a smoothing length larger than the domain: one interaction radius (kernel support x h) longer
  than half a periodic box, or than the whole extent of the particles along an open axis;
- a smoothing length so small that particles have no neighbours: after the first density sum, a
  particle whose density is its own self term m W(0, h) sees nobody (every live particle: an error;
  more than LONELY_FRACTION of them: a warning);
- too few particles are each scene's own minimum resolution (MIN_RESOLUTION in its module).
"""

from __future__ import annotations

import math
import sys

import numpy as np

from .precision import numpy_dtype
from .schema import ConfigError
from .smoothing import get_smoothing_kernel

DENSITY_RANGE = 10.0
"""A run's densities may leave the initial ones by this factor either way (a strong shock compresses
4x in 1D, 16x in 2D Noh; expansions thin the gas): the equation of state must stay representable there."""

LONELY_FRACTION = 0.1
"""More live particles than this fraction without a neighbour: a warning (the interaction radius is
below the spacing in part of the gas)."""


def smoothing_key(config) -> tuple[str, object]:
    """The key that sets the smoothing length of a config: smoothing.h if given, else scene.resolution
    (h ~ eta / resolution), else smoothing.eta."""
    if config.smoothing.h is not None:
        return "smoothing.h", config.smoothing.h
    scene = getattr(config, "scene", None)
    if scene is not None and "resolution" in type(scene).model_fields:
        return "scene.resolution", scene.resolution
    return "smoothing.eta", config.smoothing.eta


def check_equation_of_state(config, initial) -> None:
    """ConfigError naming eos.gamma when P = A rho^gamma leaves the floating-point range of the run's
    precision for densities within DENSITY_RANGE of the initial ones."""
    gamma = config.eos.gamma
    precision = config.run.precision
    info = np.finfo(numpy_dtype(precision))
    log_max, log_min = math.log(float(info.max)), math.log(float(info.tiny))
    entropies = initial.entropies
    if initial.internal_energies is not None or initial.pressures is not None:
        return  # the entropies are set from u or P and the SPH density at t = 0 (Engine)
    with np.errstate(over="ignore"):
        cast = entropies.astype(numpy_dtype(precision))
    bad = np.flatnonzero(~np.isfinite(cast) | ((cast == 0) & (entropies > 0)))
    if len(bad):
        raise ConfigError("eos.gamma", gamma, (
            f"the initial entropies A = P / rho^gamma do not fit {precision} (particle {bad[0]}: A = "
            f"{entropies[bad[0]]:.4g}): with this gamma rho^gamma leaves the floating-point range at the scene's "
            f"densities; ideal gases have 1 < gamma <= 5/3" + ("" if precision == "float64" else
                                                              ", or use run.precision = 'float64'")))
    d = initial.domain.dimension
    positive = entropies > 0
    if not np.any(positive):
        return
    eta = config.smoothing.eta
    # The density a particle of this h stands for, h = eta (m / rho)^(1/d).
    rho = initial.masses * (eta / initial.smoothing_lengths) ** d
    log_p = np.log(entropies[positive]) + gamma * np.log(rho[positive])
    spread = gamma * math.log(DENSITY_RANGE)
    top, bottom = float(log_p.max()) + spread, float(log_p.min()) - spread
    if top < log_max and bottom > log_min:
        return
    # The largest gamma for which the same pressures stay in range over the density factor.
    room = min(log_max - float(log_p.max()), float(log_p.min()) - log_min)
    largest = room / math.log(DENSITY_RANGE) if room > 0 else 0.0
    raise ConfigError("eos.gamma", gamma, (
        f"P = A rho^gamma overflows {precision} for densities within a factor {DENSITY_RANGE:g} of the initial "
        f"ones (gamma ln {DENSITY_RANGE:g} = {spread:.4g}, the range of ln P is [{log_min:.4g}, {log_max:.4g}]): "
        f"gamma must be below about {largest:.3g} here; ideal gases have 1 < gamma <= 5/3"))


def check_smoothing_length(config, initial) -> None:
    """ConfigError when one interaction radius does not fit the domain (see the module docstring)."""
    kernel = get_smoothing_kernel(config.smoothing.kernel)
    h = initial.smoothing_lengths
    live = np.ones(len(h), dtype=bool) if initial.frozen is None else ~initial.frozen
    if not np.any(live):
        return
    radius = kernel.support * float(h[live].max())
    key, value = smoothing_key(config)
    domain = initial.domain
    for axis in range(domain.dimension):
        if domain.periodic[axis]:
            limit = 0.5 * domain.lengths[axis]
            what = f"half the periodic box along axis {axis} ({limit:.4g})"
        else:
            x = initial.positions[live, axis]
            limit = float(x.max() - x.min())
            what = f"the extent of the particles along axis {axis} ({limit:.4g})"
            if limit == 0.0:
                continue  # one particle per axis: the scene's minimum resolution speaks for it
        if radius > limit:
            hint = {"smoothing.h": "lower smoothing.h", "scene.resolution": "raise scene.resolution",
                    "smoothing.eta": "lower smoothing.eta or add particles"}[key]
            raise ConfigError(key, value, (
                f"the smoothing length is larger than the domain: one interaction radius ({kernel.support:g} h = "
                f"{radius:.4g}) exceeds {what}; {hint}"))


def explain_build_error(config, err) -> ConfigError | None:
    """The key behind a scene's invalid particle array (warp_sph.initial_conditions.InitialConditionsError),
    where one is to blame: non-finite entropies A = P / rho^gamma mean rho^gamma overflowed."""
    if getattr(err, "array", None) == "entropies" and not np.isfinite(err.value):
        return ConfigError("eos.gamma", config.eos.gamma, (
            f"the initial entropies A = P / rho^gamma are not finite ({err}): rho^gamma leaves the floating-point "
            f"range at the scene's densities with this gamma; ideal gases have 1 < gamma <= 5/3"))
    return None


def check_initial_conditions(config, initial) -> None:
    """The checks that need only the particles (before any device memory is allocated)."""
    check_equation_of_state(config, initial)
    check_smoothing_length(config, initial)


def check_neighbours(sim, config, warn=None) -> None:
    """After the first density sum: ConfigError if no live particle has a neighbour (its density is its
    own self term m W(0, h)); a warning on `warn` (default stderr) if more than LONELY_FRACTION have none."""
    kernel = get_smoothing_kernel(config.smoothing.kernel)
    d = sim.dimension
    rho = sim.get("density", order="memory").astype(np.float64)
    m = sim.get("mass", order="memory").astype(np.float64)
    h = sim.get("smoothing_length", order="memory").astype(np.float64)
    live = np.ones(len(m), dtype=bool)
    if sim.layout.has("frozen"):
        live = sim.get("frozen", order="memory") == 0
    if not np.any(live):
        return
    self_term = m * np.asarray(kernel.evaluate(np.zeros_like(h), h, d)[0], dtype=np.float64)
    tolerance = 1e-4 if config.run.precision == "float32" else 1e-9
    alone = live & (rho <= self_term * (1.0 + tolerance))
    lonely = int(np.count_nonzero(alone))
    if lonely == 0:
        return
    key, value = ("smoothing.h", config.smoothing.h) if config.smoothing.h is not None else (
        "smoothing.eta", config.smoothing.eta)
    # The mean spacing of the live particles: the volume they span (the box along periodic axes) per particle.
    x = sim.get("position", order="memory").reshape(len(m), d)[live]
    extents = [sim.domain.lengths[a] if sim.domain.periodic[a] else float(np.ptp(x[:, a])) for a in range(d)]
    spacing = (float(np.prod(extents)) / max(len(x), 1)) ** (1.0 / d)
    radius = kernel.support * float(np.median(h[live]))
    text = (f"{lonely} of {int(np.count_nonzero(live))} particles have no neighbour within one interaction radius "
            f"({kernel.support:g} h = {radius:.4g}, median; the mean particle spacing is {spacing:.4g})")
    if lonely == int(np.count_nonzero(live)):
        hint = f"raise {key}"
        raise ConfigError(key, value, f"the smoothing length is too small: {text}, so nothing would happen; {hint} "
                          f"(h ~ 1.2 spacings is usual)")
    if lonely > LONELY_FRACTION * np.count_nonzero(live):
        print(f"warp-sph: warning: {text} ({key} = {value!r})", file=warn or sys.stderr)
