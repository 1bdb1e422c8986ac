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
from dataclasses import dataclass

import warp as wp
from pydantic import model_validator

from ...precision import scalar_type, vector_type
from ...schema import ConfigError, Table, in_range, invalid, option, positive
from ...state import Field
from ..terms import Term

EXTERNAL_FIELDS = ("none", "uniform", "point_mass")
SOFTENING_KINDS = ("plummer", "kernel")
GRAVITY_METHODS = ("direct", "tree")
DEFAULT_OPENING_ANGLE = 0.5
"""theta of the tree. Measured (Plummer spheres, 3e3-3.2e4 particles, benchmarks/gravity_throughput.py): RMS
force error 0.35-0.9 %, 99th percentile 1.2-3.3 %; 0.3 costs 2-2.5x for ~7x less error, 0.7 saves 1.5x
for ~3.5x more. 0.5 keeps the error below the few per cent of SPH's own force errors at modest cost."""


class GravityConfig(Table):
    """[physics.gravity]: external field and/or self-gravity; the table's presence enables it."""

    external: str = option("none", "external field: none, uniform (g) or point_mass (point_mass at point_position)",
                           choices=EXTERNAL_FIELDS)
    g: tuple[float, ...] = option((), "uniform: the field vector, one component per axis", unit="length/time^2")
    point_mass: float = option(1.0, "point_mass: its mass M", unit="mass", check=positive)
    point_position: tuple[float, ...] = option((), "point_mass: its position, one component per axis", unit="length")
    self_gravity: bool = option(False, "self-gravity of the particles (solver: `method`); open boundaries only")
    G: float = option(1.0, "gravitational constant", check=positive)
    softening: float = option(0.01, "softening length eps (Plummer) or h (kernel); also in dt <= C sqrt(eps / |a|)",
                              unit="length", check=positive)
    softening_kind: str = option("plummer", "plummer: -Gm / sqrt(r^2 + eps^2); kernel: cubic spline softened "
                                 "potential (Price & Monaghan 2007), Newtonian beyond 2 eps", choices=SOFTENING_KINDS)
    dt_factor: float = option(0.3, "C in dt <= C sqrt(eps / |a_i|)", check=positive)
    method: str = option("direct", "self-gravity solver: direct (exact sum, O(N^2)) or tree (Barnes-Hut octree rebuilt "
                         "on the device each evaluation, O(N log N), monopole + quadrupole; 2D and 3D)",
                         choices=GRAVITY_METHODS)
    opening_angle: float = option(
        DEFAULT_OPENING_ANGLE,
        "tree: theta; a node is used whole when |x - c| > b_max / theta (b_max: centre of mass to farthest corner of "
        "its box). Measured on Plummer spheres of 8e3-3.2e4 particles: RMS force error 0.3-0.7 % at 0.5, 0.05-0.08 % "
        "at 0.3 (2-2.5 times the cost)",
        check=in_range(0.0, 1.0, lo_open=True),
    )

    @model_validator(mode="after")
    def _enables_something(self):
        if self.method == "tree" and not self.self_gravity:
            raise invalid("method", self.method, "'tree' chooses the self-gravity solver, but self_gravity = false: "
                          "set self_gravity = true or remove method")
        if self.external == "none" and not self.self_gravity:
            raise invalid(None, {"external": "none", "self_gravity": False},
                          "the table enables nothing: set external = 'uniform' | 'point_mass' or self_gravity = true "
                          "(or remove the table)")
        return self


@dataclass(frozen=True)
class GravitySpec:
    """The compile-time choices of gravity (part of PhysicsSpec)."""

    external: str = "none"
    self_gravity: bool = False
    softening_kind: str = "plummer"
    method: str = "direct"
    """Self-gravity solver; "direct" whenever self_gravity is off."""


def gravity_key(table: GravityConfig | None) -> GravitySpec | None:
    if table is None:
        return None
    return GravitySpec(table.external, table.self_gravity, table.softening_kind,
                       table.method if table.self_gravity else "direct")


def check_gravity(table: GravityConfig, initial) -> None:
    """The constraints that need the particles: one component per axis, open boundaries, the tree's dimension."""
    dimension = initial.domain.dimension
    periodic = initial.domain.periodic
    if (table.external == "uniform" or table.g) and len(table.g) != dimension:
        raise ConfigError("physics.gravity.g", list(table.g), f"expected {dimension} components (one per axis)")
    if (table.external == "point_mass" or table.point_position) and len(table.point_position) != dimension:
        raise ConfigError("physics.gravity.point_position", list(table.point_position),
                          f"expected {dimension} components (one per axis)")
    if table.self_gravity and any(periodic):
        axes = ", ".join(str(a) for a, p in enumerate(periodic) if p)
        raise ConfigError("physics.gravity.self_gravity", True, f"needs open (isolated) boundaries, but axis {axes} "
                          "is periodic: periodic self-gravity (Ewald / TreePM) is not implemented")
    if table.self_gravity and table.method == "tree" and dimension not in (2, 3):
        raise ConfigError("physics.gravity.method", "tree", f"needs dimension 2 or 3 (got {dimension}): use "
                          "method = 'direct'")


def _labels(key: GravitySpec) -> list[str]:
    labels = []
    if key.external != "none":
        labels.append(f"gravity_external:{key.external}")
    if key.self_gravity:
        labels.append(f"self_gravity_{key.method}:{key.softening_kind}")
    return labels + ["gravity_time_step"]


TERM = Term(
    name="gravity",
    table="physics.gravity",
    key=gravity_key,
    fields=(
        # Recomputed at every evaluation, so not in checkpoints.
        Field("gravity_potential", "scalar", "gravity: potential phi_i, self + external [energy/mass]", saved=False),
        Field("gravity_energy", "scalar", "gravity: potential energy per unit mass phi_self,i / 2 + phi_ext,i "
              "[energy/mass]", saved=False),
    ),
    table_type=GravityConfig,
    # g and point_position are zero vectors where their field is off (empty tuples).
    parameters=("G", "softening", "g", "point_mass", "point_position", "opening_angle", "dt_factor"),
    labels=_labels,
    check=check_gravity,
)
"""Gravity runs its own sweeps after the force sweep (GravitySolver), with `params.gravity`."""


def gravity_parameters_type(dimension: int, precision: str):
    """The wp.struct of gravity's runtime parameters (derived from its TERM declaration)."""
    return TERM.parameters_type(dimension, precision)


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

