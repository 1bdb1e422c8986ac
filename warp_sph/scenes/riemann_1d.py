"""1D Riemann problem (Sod 1978; Toro 2009, ch. 4): two uniform states meeting at x0.

`lattice = "equal_mass"` (the default): particles have equal masses m = rho_L / resolution, so the
right state's spacing is m / rho_R (a 1000:1 contact at resolution 400 leaves the right state 0.4
particles per unit length). `lattice = "equal_spacing"`: both states have the spacing 1 / resolution
and masses m = rho dx of their side (a contact of any contrast is resolved alike on both sides; the
pressure-entropy formulation, physics/formulation.py, keeps such a contact free of a pressure blip).
Boundaries: open. Live particles fill `domain` extended on each side by (|u| + c) t_end of that
side's state, the farthest a signal from the ends can travel by t_end, so that what the ends do never
reaches the domain (this matters for streaming states such as Toro's test 5, where the gas upstream
of the domain flows into it); the extension is capped at two domain lengths per side. Beyond that sit frozen buffer particles, 4 interaction radii of the
largest h wide, that keep their state and move with their initial velocity: particles inside
always see a full neighbourhood.
Vacuum states (density 0) cannot be represented by particles and are rejected.
"""

import numpy as np

from ..analysis.riemann import ExactRiemannSolution, RiemannState
from ..initial_conditions import Domain, InitialConditions, Scene
from ..schema import ConfigError, REQUIRED, Table, at_least, increasing, option, positive
from ..smoothing import get_smoothing_kernel
from ..smoothing.config import smoothing_lengths

NAME = "riemann_1d"
DESCRIPTION = "1D Riemann problem (Sod and Toro's tests): left/right states, frozen buffers at the ends"
BUFFER_RADII = 4.0
MIN_STATE_LENGTHS = 2.5
"""The least extent of each state inside scene.domain, in smoothing lengths h. Found by trying Sod
(uniform h = 1.2 x the right state's spacing, L1 density error at t = 0.2): 0.11, 0.10, 0.097 at
resolution 20, 30, 40 (the error does not fall: h spans the right state), then first order from 50:
0.084, 0.069 at 60, 0.054 at 80, 0.048 at 100, 0.027 at 200, 0.014 at 400. At resolution 48 the right
state spans 2.5 h."""


LATTICES = ("equal_mass", "equal_spacing")


class FluidState(Table):
    density: float = option(REQUIRED, "mass density", unit="mass/length", check=positive)
    velocity: float = option(0.0, "x velocity", unit="length/time")
    pressure: float = option(REQUIRED, "pressure", unit="pressure", check=at_least(0.0))


class SceneConfig(Table):
    left: FluidState = option(REQUIRED, "state for x < x0")
    right: FluidState = option(REQUIRED, "state for x > x0")
    x0: float = option(0.5, "initial discontinuity", unit="length")
    resolution: int = option(400, "particles per unit length in the left state (both states with equal_spacing)",
                             unit="1/length", check=positive)
    lattice: str = option("equal_mass", "equal_mass: one mass rho_L / resolution, the right spacing follows from its "
                          "density; equal_spacing: the spacing 1 / resolution on both sides, masses rho dx",
                          choices=LATTICES)
    domain: tuple[float, float] = option((0.0, 1.0), "[x_min, x_max] of the live particles", unit="length",
                                         check=increasing)


def _layout(config):
    """The particle counts and extents of the tube, from the table alone (no arrays): shared by
    `build` and `particle_count`."""
    s = config.scene
    x_min, x_max = s.domain
    if not x_min < s.x0 < x_max:
        raise ConfigError("scene.x0", s.x0, f"must lie inside scene.domain ({x_min}, {x_max})")
    gamma = config.eos.gamma
    if s.lattice == "equal_spacing":
        spacing_left = spacing_right = 1.0 / s.resolution
        mass_left, mass_right = s.left.density * spacing_left, s.right.density * spacing_right
    else:
        mass_left = mass_right = s.left.density / s.resolution
        spacing_left = mass_left / s.left.density
        spacing_right = mass_right / s.right.density
    kernel = get_smoothing_kernel(config.smoothing.kernel)
    # The buffer must hold a full neighbourhood for any h the smoothing table can produce.
    h_guess = config.smoothing.h or config.smoothing.eta * max(spacing_left, spacing_right)
    buffer = BUFFER_RADII * kernel.support * h_guess
    reach_left = (abs(s.left.velocity) + np.sqrt(gamma * s.left.pressure / s.left.density)) * config.time.t_end
    reach_right = (abs(s.right.velocity) + np.sqrt(gamma * s.right.pressure / s.right.density)) * config.time.t_end
    # Bounded, so that an extreme state cannot ask for an unbounded tube; beyond 2 domain lengths
    # the ends may then influence the domain before t_end (the summary reports the live range).
    length = x_max - x_min
    live_lower, live_upper = x_min - min(reach_left, 2 * length), x_max + min(reach_right, 2 * length)
    count_left = int(np.floor((s.x0 - live_lower + buffer) / spacing_left))
    count_right = int(np.floor((live_upper - s.x0 + buffer) / spacing_right))
    return {"mass_left": mass_left, "mass_right": mass_right, "spacing_left": spacing_left,
            "spacing_right": spacing_right, "kernel": kernel,
            "live_lower": live_lower, "live_upper": live_upper, "count_left": count_left,
            "count_right": count_right}


def _spacings(s) -> tuple[float, float]:
    """The left and right lattice spacings of scene table `s` (as check_resolution estimates them)."""
    if s.lattice == "equal_spacing":
        return 1.0 / s.resolution, 1.0 / s.resolution
    return 1.0 / s.resolution, s.left.density / (s.resolution * s.right.density)


def particle_count(config) -> int:
    """Exact: the left and right lattices of `build`, counted from the table."""
    layout = _layout(config)
    return layout["count_left"] + layout["count_right"]


def minimum_resolution(config) -> int:
    """The least scene.resolution at which check_resolution passes with the config's other keys (1 when
    smoothing.h is given: the resolution does not set h then). h follows 1 / resolution, so the
    resolution that brings each state to MIN_STATE_LENGTHS smoothing lengths follows from one spacing."""
    s, sm = config.scene, config.smoothing
    if sm.h is not None:
        return 1
    x_min, x_max = s.domain
    spacings = {"left": 1.0, "right": s.left.density / s.right.density}  # at resolution 1
    extents = {"left": s.x0 - x_min, "right": x_max - s.x0}
    needed = 1
    for side in ("left", "right"):
        h = sm.eta * (max(spacings.values()) if sm.h_mode == "uniform" else spacings[side])
        needed = max(needed, int(np.ceil(MIN_STATE_LENGTHS * h / extents[side] * (1.0 - 1e-12))))
    return needed


def check_resolution(config) -> None:
    """Each state must span MIN_STATE_LENGTHS smoothing lengths of scene.domain (ConfigError naming
    scene.resolution, or smoothing.h when it is given)."""
    s = config.scene
    x_min, x_max = s.domain
    sm = config.smoothing
    spacings = dict(zip(("left", "right"), _spacings(s)))
    extents = {"left": s.x0 - x_min, "right": x_max - s.x0}
    too_low = []
    for side in ("left", "right"):
        # uniform h comes from the largest spacing; per-particle and adaptive h from the side's own.
        h = sm.h if sm.h is not None else sm.eta * (max(spacings.values()) if sm.h_mode == "uniform"
                                                    else spacings[side])
        if MIN_STATE_LENGTHS * h <= extents[side] * (1.0 + 1e-12):
            continue
        if sm.h is not None:
            raise ConfigError("smoothing.h", sm.h, (
                f"too large for scene.domain: the {side} state spans {extents[side]:.4g} of it, less than "
                f"{MIN_STATE_LENGTHS:g} smoothing lengths; use smoothing.h <= "
                f"{extents[side] / MIN_STATE_LENGTHS:.4g}"))
        # h ~ 1 / resolution: the resolution that brings h down to the state's extent / MIN_STATE_LENGTHS.
        needed = int(np.ceil(s.resolution * MIN_STATE_LENGTHS * h / extents[side] * (1.0 - 1e-12)))
        too_low.append((needed, side, h))
    if too_low:
        # The side that needs the most: one suggestion that satisfies both.
        needed, side, h = max(too_low)
        raise ConfigError("scene.resolution", s.resolution, (
            f"too low: the {side} state spans {extents[side]:.4g} of scene.domain, less than {MIN_STATE_LENGTHS:g} "
            f"smoothing lengths (h = {h:.4g} with smoothing.eta = {sm.eta:g}; below that h smooths the state "
            f"away and the error stops converging); use scene.resolution >= {needed}"))


def build(config) -> Scene:

    s = config.scene
    check_resolution(config)
    x_min, x_max = s.domain
    gamma = config.eos.gamma
    layout = _layout(config)
    spacing_left, spacing_right = layout["spacing_left"], layout["spacing_right"]
    kernel = layout["kernel"]
    live_lower, live_upper = layout["live_lower"], layout["live_upper"]
    count_left, count_right = layout["count_left"], layout["count_right"]
    x_left = s.x0 - (np.arange(count_left)[::-1] + 0.5) * spacing_left
    x_right = s.x0 + (np.arange(count_right) + 0.5) * spacing_right
    x = np.concatenate([x_left, x_right])
    is_left = x < s.x0
    density = np.where(is_left, s.left.density, s.right.density)
    pressure = np.where(is_left, s.left.pressure, s.right.pressure)
    velocity = np.where(is_left, s.left.velocity, s.right.velocity)
    masses = np.where(is_left, layout["mass_left"], layout["mass_right"])
    h = smoothing_lengths(config.smoothing, masses, density, 1)
    frozen = (x < live_lower) | (x > live_upper)
    # The grid box covers the buffers plus room for them to drift during the run.
    drift = config.time.t_end * max(abs(s.left.velocity), abs(s.right.velocity))
    margin = kernel.support * float(h.max()) + drift
    domain = Domain((float(x.min() - margin),), (float(x.max() + margin),), (False,))
    initial = InitialConditions(
        positions=x.reshape(-1, 1),
        velocities=velocity.reshape(-1, 1),
        masses=masses,
        entropies=pressure / density**gamma,
        smoothing_lengths=h,
        domain=domain,
        frozen=frozen,
    )
    exact = ExactRiemannSolution(
        RiemannState(s.left.density, s.left.velocity, s.left.pressure),
        RiemannState(s.right.density, s.right.velocity, s.right.pressure),
        gamma,
        s.x0,
    )
    return Scene(initial, exact_solution=exact,
                 info={"domain": (x_min, x_max), "live_domain": (live_lower, live_upper)})
