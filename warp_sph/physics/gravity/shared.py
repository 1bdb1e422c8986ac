"""Gravity functions shared by the direct sum and the tree: parameters, softening, external fields, time step.

    a_i += g                                              (uniform field, phi_ext = -g . x)
    a_i += -G M (x_i - X) / (|x_i - X|^2 + eps^2)^(3/2)   (point mass, Plummer-softened)

Softening of the self-gravity pair interaction: "plummer", phi(r) = -1 / sqrt(r^2 + eps^2), or
"kernel", the potential of a cubic spline (M4) mass distribution with h = eps (support 2 eps; Price &
Monaghan 2007, their eq. A1-A2), exactly Newtonian beyond r = 2 eps. The direct sum (direct.py) and
the tree's leaf interactions (tree.py) use the same pair function, so that both soften identically.

Per particle the potential phi_i (self + external) is stored in `gravity_potential` and the
potential energy per unit mass e_i = phi_self,i / 2 + phi_ext,i in `gravity_energy`, so that
E_pot = sum_i m_i e_i. Both arrays exist only with gravity.

Time step: dt <= C sqrt(eps / |a_i|), reduced on the device into the integrator's dt candidate
(combined there with the CFL criterion; no host round trip).
"""

import functools
import math
from dataclasses import dataclass

import numpy as np
import warp as wp

from ...precision import scalar_type, vector_type

EXTERNAL_FIELDS = ("none", "uniform", "point_mass")
SOFTENING_KINDS = ("plummer", "kernel")
GRAVITY_METHODS = ("direct", "tree")
DEFAULT_OPENING_ANGLE = 0.5
"""theta of the tree. Measured (Plummer spheres, 3e3-3.2e4 particles, benchmarks/gravity_throughput.py): RMS
force error 0.35-0.9 %, 99th percentile 1.2-3.3 %; 0.3 costs 2-2.5x for ~7x less error, 0.7 saves 1.5x
for ~3.5x more. 0.5 keeps the error below the few per cent of SPH's own force errors at modest cost."""


@dataclass(frozen=True)
class GravityOptions:
    external: str = "none"
    """none, uniform (field g) or point_mass (mass point_mass at point_position)."""
    g: tuple = ()
    point_mass: float = 1.0
    point_position: tuple = ()
    self_gravity: bool = False
    G: float = 1.0
    softening: float = 0.01
    """Length eps of the Plummer softening, or h of the kernel softening; also sets the time step."""
    softening_kind: str = "plummer"
    dt_factor: float = 0.3
    """C in dt <= C sqrt(eps / |a_i|)."""
    method: str = "direct"
    """Self-gravity solver: direct (exact O(N^2) sum) or tree (Barnes-Hut, O(N log N); tree.py)."""
    opening_angle: float = DEFAULT_OPENING_ANGLE
    """tree: theta of the opening criterion |x - c| > b_max / theta (smaller: more accurate, slower)."""

    def validate(self, dimension: int, periodic) -> None:
        prefix = "physics.gravity"
        if self.external not in EXTERNAL_FIELDS:
            raise ValueError(f"{prefix}.external = {self.external!r}: must be one of {', '.join(EXTERNAL_FIELDS)}")
        if self.softening_kind not in SOFTENING_KINDS:
            raise ValueError(f"{prefix}.softening_kind = {self.softening_kind!r}: must be one of "
                             f"{', '.join(SOFTENING_KINDS)}")
        if not (self.softening > 0.0 and math.isfinite(self.softening)):
            raise ValueError(f"{prefix}.softening = {self.softening}: must be > 0")
        if not self.dt_factor > 0.0:
            raise ValueError(f"{prefix}.dt_factor = {self.dt_factor}: must be > 0")
        if self.external == "uniform" and len(self.g) != dimension:
            raise ValueError(f"{prefix}.g = {list(self.g)}: expected {dimension} components (one per axis)")
        if self.external == "point_mass":
            if len(self.point_position) != dimension:
                raise ValueError(f"{prefix}.point_position = {list(self.point_position)}: expected {dimension} "
                                 "components (one per axis)")
            if not self.point_mass > 0.0:
                raise ValueError(f"{prefix}.point_mass = {self.point_mass}: must be > 0")
        if self.self_gravity and any(periodic):
            axes = ", ".join(str(a) for a, p in enumerate(periodic) if p)
            raise ValueError(f"{prefix}.self_gravity = true needs open (isolated) boundaries, but axis {axes} "
                             "is periodic: periodic self-gravity (Ewald / TreePM) is not implemented")
        if self.method not in GRAVITY_METHODS:
            raise ValueError(f"{prefix}.method = {self.method!r}: must be one of {', '.join(GRAVITY_METHODS)}")
        theta = self.opening_angle
        if isinstance(theta, bool) or not isinstance(theta, (int, float)) or not 0.0 < theta <= 1.0:
            raise ValueError(f"{prefix}.opening_angle = {theta!r}: must be in (0, 1] (beyond 1 a node may be "
                             "accepted by a particle inside its mass distribution: the multipole series diverges)")
        if self.method == "tree":
            if not self.self_gravity:
                raise ValueError(f"{prefix}.method = 'tree' chooses the self-gravity solver, but self_gravity = "
                                 "false: set self_gravity = true or remove method")
            if dimension not in (2, 3):
                raise ValueError(f"{prefix}.method = 'tree' needs dimension 2 or 3 (got {dimension}): use "
                                 "method = 'direct'")
        if self.external == "none" and not self.self_gravity:
            raise ValueError(f"{prefix}: the table enables nothing: set external = 'uniform' | 'point_mass' "
                             "or self_gravity = true (or remove the table)")


def compiled_gravity_terms(options: GravityOptions | None) -> list[str]:
    if options is None:
        return []
    terms = []
    if options.external != "none":
        terms.append(f"gravity_external:{options.external}")
    if options.self_gravity:
        terms.append(f"self_gravity_{options.method}:{options.softening_kind}")
    return terms + ["gravity_time_step"]


@functools.cache
def gravity_parameters_type(dimension: int, precision: str):
    scalar = scalar_type(precision)
    vec = vector_type(dimension, precision)

    @wp.struct
    class GravityParameters:
        G: scalar
        softening: scalar
        g: vec
        point_mass: scalar
        point_position: vec

    return GravityParameters


@functools.cache
def softened_pair_function(dimension: int, precision: str, softening_kind: str):
    """wp.func (dx, gm, eps, inv_eps) -> (phi, a): one source of mass m at x_i - dx seen from x_i.

    phi = G m phi(r, eps) and a = -G m grad phi, with gm = G m. Shared by the direct sum and the
    tree's leaf interactions, so that both soften identically.
    """
    scalar = scalar_type(precision)
    vec = vector_type(dimension, precision)
    zero, half, one, two = scalar(0.0), scalar(0.5), scalar(1.0), scalar(2.0)
    # Literal arithmetic inside a kernel is float32: the coefficients are built here at full precision.
    c2_3, c4_3, c8_3 = scalar(2.0 / 3.0), scalar(4.0 / 3.0), scalar(8.0 / 3.0)
    c1_6, c1_30 = scalar(1.0 / 6.0), scalar(1.0 / 30.0)
    c3_10, c1_10, c7_5, c6_5, c8_5 = scalar(0.3), scalar(0.1), scalar(1.4), scalar(1.2), scalar(1.6)
    c3, c15 = scalar(3.0), scalar(15.0)

    if softening_kind == "kernel":
        @wp.func
        def kernel_softened_pair(dx: vec, gm: scalar, eps: scalar, inv_eps: scalar):
            # Cubic spline softened potential phi = G m f(q) / h, force -G m f'(q) / h^2 r_hat.
            r = wp.sqrt(wp.dot(dx, dx))
            q = r * inv_eps
            f = zero
            fq = zero  # f'(q) / q
            if q < one:
                q2 = q * q
                f = c2_3 * q2 - c3_10 * q2 * q2 + c1_10 * q2 * q2 * q - c7_5
                fq = c4_3 - c6_5 * q2 + half * q2 * q
            elif q < two:
                q2 = q * q
                f = c4_3 * q2 - q2 * q + c3_10 * q2 * q2 - c1_30 * q2 * q2 * q - c8_5 + one / (c15 * q)
                fq = c8_3 - c3 * q + c6_5 * q2 - c1_6 * q2 * q - one / (c15 * q2 * q)
            else:
                f = -one / q
                fq = one / (q * q * q)
            return gm * f * inv_eps, dx * (-gm * fq * inv_eps * inv_eps * inv_eps)

        return kernel_softened_pair

    @wp.func
    def plummer_softened_pair(dx: vec, gm: scalar, eps: scalar, inv_eps: scalar):
        inv = one / wp.sqrt(wp.dot(dx, dx) + eps * eps)
        return -gm * inv, dx * (-gm * inv * inv * inv)

    return plummer_softened_pair


@functools.cache
def external_field_function(dimension: int, precision: str, external: str):
    """wp.func (params, x) -> (a, phi_ext): the external field at x (zero for external = "none")."""
    scalar = scalar_type(precision)
    vec = vector_type(dimension, precision)
    params_type = gravity_parameters_type(dimension, precision)
    uniform = external == "uniform"
    point_mass = external == "point_mass"
    zero, one = scalar(0.0), scalar(1.0)

    @wp.func
    def external_field(params: params_type, xi: vec):
        a = vec()
        phi = zero
        if wp.static(uniform):
            a += params.g
            phi -= wp.dot(params.g, xi)
        if wp.static(point_mass):
            dx = xi - params.point_position
            inv = one / wp.sqrt(wp.dot(dx, dx) + params.softening * params.softening)
            gm = params.G * params.point_mass
            phi -= gm * inv
            a -= dx * (gm * inv * inv * inv)
        return a, phi

    return external_field


@functools.cache
def gravity_time_step_kernel(precision: str, dimension: int):
    vec = vector_type(dimension, precision)

    @wp.kernel(module="unique", enable_backward=False)
    def reduce_gravity_time_step(
        acceleration: wp.array(dtype=vec), softening: wp.float64, factor: wp.float64,
        candidate: wp.array(dtype=wp.float64),
    ):
        i = wp.tid()
        a = acceleration[i]
        a2 = wp.float64(0.0)
        for axis in range(wp.static(dimension)):
            a2 += wp.float64(a[axis]) * wp.float64(a[axis])
        if a2 > wp.float64(0.0):
            wp.atomic_min(candidate, 0, factor * wp.sqrt(softening / wp.sqrt(a2)))

    return reduce_gravity_time_step


def allocate_gravity_arrays(state, enabled: bool) -> None:
    """Attach `gravity_potential` and `gravity_energy` to a ParticleState (None without gravity)."""
    scalar = scalar_type(state.layout.precision)
    for name in ("gravity_potential", "gravity_energy"):
        setattr(state, name, wp.zeros(state.particle_count, dtype=scalar, device=state.device) if enabled else None)


def plummer_softened_potential(r: np.ndarray, mass: float, softening: float, G: float = 1.0) -> np.ndarray:
    """Host reference: -G M / sqrt(r^2 + eps^2)."""
    return -G * mass / np.sqrt(np.asarray(r) ** 2 + softening**2)
