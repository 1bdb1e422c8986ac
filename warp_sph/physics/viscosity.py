"""Artificial viscosity Pi_ij, applied only to approaching pairs (v_ij . r_ij < 0), and its switches.

monaghan_gingold (Monaghan & Gingold 1983, J. Comput. Phys. 52, 374):
    mu_ij = h_ij (v_ij . r_ij) / (r_ij^2 + epsilon h_ij^2)
    Pi_ij = (-alpha c_ij mu_ij + beta mu_ij^2) / rho_ij
signal_velocity (Monaghan 1997, J. Comput. Phys. 136, 298; the form of Springel 2005, GADGET-2):
    w_ij = v_ij . r_ij / |r_ij|,   v_sig = c_i + c_j - beta w_ij
    Pi_ij = -alpha/2 v_sig w_ij / rho_ij
Bars are arithmetic means of the pair. Pi_ij >= 0, and it generates entropy
    dA_i/dt = 1/2 (gamma - 1) / rho_i^(gamma - 1) sum_j m_j Pi_ij v_ij . grad_i W_ij  (>= 0).

Switches (`switch`, compiled in only when chosen; they need the velocity gradients of sweep 1):
  balsara (Balsara 1995): Pi_ij *= (f_i + f_j)/2, f_i = |div v|_i / (|div v|_i + |curl v|_i + 1e-4 c_i/h_i);
  morris_monaghan (Morris & Monaghan 1997): per-particle alpha_i with
      d alpha_i/dt = -(alpha_i - alpha_min) decay c_i / h_i + max(-div v_i, 0) (alpha_max - alpha_i),
  alpha_ij = (alpha_i + alpha_j)/2 replaces alpha (alpha_max = the configured alpha) and the quadratic
  term scales with alpha_ij / alpha_max; morris_monaghan_balsara multiplies the source by f_i.
  The factor (alpha_max - alpha_i) of the source is Rosswog et al.'s (2000, MNRAS 317, 221);
  morris_monaghan_1997 is Morris & Monaghan's own source, max(-div v_i, 0), which rises to alpha_max
  at a shock as fast as the flow converges and relies on the bound alone.
  The integrator keeps alpha_i within [alpha_min, alpha_max].

Reconstruction (`reconstruction = "limited"`; Frontiere, Raskin & Owen 2017, J. Comput. Phys. 332, 160;
Rosswog 2020, ApJ 898, 60): the pair's velocities are extrapolated to the pair midpoint with the
matrix-corrected gradients of sweep 1 before Pi_ij sees them,
    v_i* = v_i - Phi_ij/2 (grad v)_i r_ij,   v_j* = v_j + Phi_ij/2 (grad v)_j r_ij,
    Phi_ij = max(0, min(1, 4 q / (1 + q)^2)),   q = (r_ij . (grad v)_i r_ij) / (r_ij . (grad v)_j r_ij)
(a van Leer limiter: Phi = 1 where both gradients agree, 0 across a jump), damped for close pairs
by exp(-((eta_ij - eta_crit)/0.2)^2) when eta_ij = r_ij / max(h_i, h_j) < eta_crit = the mean of (m/rho)^(1/d) / h of i and j,
as in Rosswog (2020). In a linear velocity field v_i* = v_j*: no viscosity in smooth flow (a shear
layer, a vortex), full viscosity in a shock. Pi_ij acts where both the pair and the reconstructed
pair approach, so the entropy it generates (with the actual v_ij) stays >= 0.

This module owns the `[physics.viscosity]` table, the compile key, the runtime parameters, the
per-particle fields of the switches and the wp.funcs that forces.py calls under `wp.static`.
"""

import functools
from dataclasses import dataclass
from types import SimpleNamespace

import warp as wp

from ..precision import scalar_type, tensor_type
from ..schema import Table, at_least, option, positive
from ..state import Field, Integrated
from .terms import Term

VISCOSITY_MODELS = ("monaghan_gingold", "signal_velocity")
RECONSTRUCTIONS = ("none", "limited")
VISCOSITY_SWITCHES = ("none", "balsara", "morris_monaghan", "morris_monaghan_balsara", "morris_monaghan_1997",
                      "cullen_dehnen", "cullen_dehnen_balsara")


class ViscosityConfig(Table):
    """[physics.viscosity]: artificial viscosity; the table's presence enables it."""

    model: str = option("monaghan_gingold", "form of Pi_ij", choices=VISCOSITY_MODELS)
    alpha: float = option(1.0, "linear (bulk) coefficient", check=at_least(0.0))
    beta: float = option(2.0, "quadratic coefficient (monaghan_gingold; use 3 for signal_velocity)",
                         check=at_least(0.0))
    epsilon: float = option(0.01, "monaghan_gingold: softening of mu_ij, in units of h^2", check=positive)
    switch: str = option("none", "balsara: shear limiter (Balsara 1995); morris_monaghan: time-dependent alpha in "
                         "[alpha_min, alpha] (Morris & Monaghan 1997, with Rosswog et al. 2000's (alpha - alpha_i) "
                         "source factor); morris_monaghan_balsara: both; morris_monaghan_1997: the source without "
                         "that factor; "
                         "cullen_dehnen: alpha in [alpha_min, alpha] raised by the rate of compression "
                         "(Cullen & Dehnen 2010); cullen_dehnen_balsara: with Balsara's factor",
                         choices=VISCOSITY_SWITCHES)
    alpha_min: float = option(0.1, "morris_monaghan, cullen_dehnen: floor of the time-dependent alpha",
                              check=at_least(0.0))
    decay: float = option(0.1, "morris_monaghan, cullen_dehnen: alpha decays on the time scale h / (decay c)",
                          check=positive)
    reconstruction: str = option("none", "limited: the pair velocities are extrapolated to the pair midpoint "
                                 "with slope-limited, linearly exact gradients before Pi_ij sees them "
                                 "(Frontiere et al. 2017; Rosswog 2020): no viscosity in smooth flow",
                                 choices=RECONSTRUCTIONS)


@dataclass(frozen=True)
class ViscositySpec:
    """The compile-time choices of the viscosity (part of PhysicsSpec)."""

    model: str
    switch: str = "none"
    reconstruction: bool = False

    @property
    def balsara(self) -> bool:
        return self.switch in ("balsara", "morris_monaghan_balsara", "cullen_dehnen_balsara")

    @property
    def cullen_dehnen(self) -> bool:
        """alpha and its rate come from the density sweep's matrix-corrected gradients."""
        return self.switch.startswith("cullen_dehnen")

    @property
    def time_dependent_alpha(self) -> bool:
        return self.switch.startswith("morris_monaghan") or self.cullen_dehnen

    @property
    def source_limited(self) -> bool:
        """The Morris-Monaghan source carries the factor (alpha_max - alpha_i) (Rosswog et al. 2000)."""
        return self.switch != "morris_monaghan_1997"

    @property
    def corrected_gradients(self) -> bool:
        """The density sweep sums the matrices of the linearly exact velocity gradient."""
        return self.cullen_dehnen or self.reconstruction

    @property
    def velocity_gradients(self) -> bool:
        """div v and |curl v| are needed (by either switch)."""
        return self.balsara or self.time_dependent_alpha


def _labels(key: ViscositySpec) -> list[str]:
    labels = [f"viscosity:{key.model}", "viscous_entropy_rate"]
    if key.switch != "none":
        labels.append(f"viscosity_switch:{key.switch}")
    if key.reconstruction:
        labels.append("viscosity_reconstruction:limited")
    return labels


TERM = Term(
    name="viscosity",
    table="physics.viscosity",
    key=lambda table: None if table is None else ViscositySpec(table.model, table.switch,
                                                               table.reconstruction == "limited"),
    fields=(
        Field("velocity_gradient", "tensor", "reconstruction: the linearly exact d v_k / d x_l, row-major [1/time]",
              saved=False, neighbours="forces", when=lambda key: key.reconstruction),
        Field("previous_acceleration", "vector", "cullen_dehnen: the acceleration at the start of the step, for "
              "d(div v)/dt [length/time^2]", persistent=True, neighbours="density", kept_from="acceleration",
              when=lambda key: key.cullen_dehnen),
        Field("alpha_local", "scalar", "cullen_dehnen: alpha_loc of the trigger; a pair uses max(alpha, alpha_local) "
              "[1]", neighbours="forces", when=lambda key: key.cullen_dehnen),
        Field("velocity_divergence", "scalar", "viscosity switches: SPH estimate of div v [1/time]",
              neighbours="forces", when=lambda key: key.velocity_gradients),
        Field("velocity_curl", "scalar", "viscosity switches: |curl v| [1/time]",
              neighbours="forces", when=lambda key: key.velocity_gradients),
        # Morris-Monaghan starts at the maximum: initial discontinuities need full viscosity at once.
        # Cullen-Dehnen starts at the minimum and its trigger raises alpha where the initial state
        # compresses (before the first step, integrators.py); a maximum at t = 0 would damp a seeded
        # perturbation for the first decay times (measured: Kelvin-Helmholtz, README).
        # Cullen-Dehnen: alpha jumps up to the sweep's alpha_local, then decays at alpha_rate.
        Field("alpha", "scalar", "time-dependent viscosity: per-particle alpha [1]", persistent=True, rk2_start=True,
              neighbours="forces", when=lambda key: key.time_dependent_alpha,
              integrated=Integrated(rate="alpha_rate", lower="viscosity.alpha_min", upper="viscosity.alpha",
                                    raised_to="alpha_local"),
              initial=lambda table: table.alpha_min if table.switch.startswith("cullen_dehnen") else table.alpha),
        Field("alpha_rate", "scalar", "time-dependent viscosity: d alpha / dt [1/time]",
              when=lambda key: key.time_dependent_alpha),
    ),
    table_type=ViscosityConfig,
    parameters=("alpha", "beta", "epsilon", "alpha_min", "decay"),
    labels=_labels,
    changes_entropy=True,
)


@functools.cache
def viscosity_function(model: str, precision: str):
    """wp.func Pi(w, r, h_mean, c_i, c_j, rho_i, rho_j, alpha, beta, epsilon) for an approaching pair.

    w = v_ij . r_ij / |r_ij| < 0 (the caller tests it), r = |r_ij|.
    """
    scalar = scalar_type(precision)
    half = scalar(0.5)

    if model == "monaghan_gingold":

        @wp.func
        def pi_ij(
            w: scalar, r: scalar, h_mean: scalar, c_i: scalar, c_j: scalar, rho_i: scalar, rho_j: scalar,
            alpha: scalar, beta: scalar, epsilon: scalar,
        ):
            mu = h_mean * w * r / (r * r + epsilon * h_mean * h_mean)
            c_mean = half * (c_i + c_j)
            rho_mean = half * (rho_i + rho_j)
            return (-alpha * c_mean * mu + beta * mu * mu) / rho_mean

    elif model == "signal_velocity":

        @wp.func
        def pi_ij(
            w: scalar, r: scalar, h_mean: scalar, c_i: scalar, c_j: scalar, rho_i: scalar, rho_j: scalar,
            alpha: scalar, beta: scalar, epsilon: scalar,
        ):
            v_sig = c_i + c_j - beta * w
            rho_mean = half * (rho_i + rho_j)
            return -half * alpha * v_sig * w / rho_mean

    else:
        raise ValueError(f"viscosity model {model!r} is unknown")
    return pi_ij


@functools.cache
def viscosity_functions(key: ViscositySpec, precision: str) -> SimpleNamespace:
    """The wp.funcs the force sweep calls for viscosity `key`:

    pair(params, w, r, h_mean, c_i, c_j, rho_i, rho_j, alpha_i, alpha_j) -> Pi_ij (before the Balsara factor),
    balsara_factor(div_v, curl_v, c, h) -> f, alpha_rate(params, div_v, alpha, f, c, h) -> d alpha / dt,
    raised_alpha(params, alpha, alpha_local) -> Cullen-Dehnen's alpha raised to its trigger within
    [alpha_min, alpha], and particle_alpha(params, alpha, alpha_local, k) -> the alpha particle k's
    pairs use (the one place that clamp is written).
    """
    scalar = scalar_type(precision)
    params_type = TERM.parameters_type(0, precision)
    pi_ij = viscosity_function(key.model, precision)
    time_dependent = key.time_dependent_alpha
    balsara = key.balsara
    source_limited = key.source_limited
    cullen_dehnen = key.cullen_dehnen
    half = scalar(0.5)
    zero = scalar(0.0)

    @wp.func
    def pair(p: params_type, w: scalar, r: scalar, h_mean: scalar, c_i: scalar, c_j: scalar, rho_i: scalar,
             rho_j: scalar, alpha_i: scalar, alpha_j: scalar):
        alpha_ij = p.alpha
        beta_ij = p.beta
        if wp.static(time_dependent):
            alpha_ij = half * (alpha_i + alpha_j)
            # alpha_max = 0 (an inviscid run with a switch configured) has alpha_ij = 0: no 0 / 0.
            beta_ij = zero
            if p.alpha > zero:
                beta_ij = p.beta * alpha_ij / p.alpha
        return pi_ij(w, r, h_mean, c_i, c_j, rho_i, rho_j, alpha_ij, beta_ij, p.epsilon)

    @wp.func
    def balsara_factor(div_v: scalar, curl_v: scalar, c: scalar, h: scalar):
        d = wp.abs(div_v)
        return d / (d + curl_v + scalar(1.0e-4) * c / h + scalar(1.0e-30))

    @wp.func
    def alpha_rate(p: params_type, div_v: scalar, alpha: scalar, f: scalar, c: scalar, h: scalar):
        source = wp.max(-div_v, zero)
        if wp.static(source_limited):
            source = source * (p.alpha - alpha)
        if wp.static(balsara):
            source = source * f
        return source - (alpha - p.alpha_min) * p.decay * c / h

    @wp.func
    def raised_alpha(p: params_type, alpha: scalar, alpha_local: scalar):
        return wp.clamp(wp.max(alpha, alpha_local), p.alpha_min, p.alpha)

    @wp.func
    def particle_alpha(p: params_type, alpha: wp.array(dtype=scalar), alpha_local: wp.array(dtype=scalar), k: int):
        alpha_k = alpha[k]
        if wp.static(cullen_dehnen):
            alpha_k = raised_alpha(p, alpha_k, alpha_local[k])
        return alpha_k

    return SimpleNamespace(pair=pair, balsara_factor=balsara_factor, alpha_rate=alpha_rate,
                           raised_alpha=raised_alpha, particle_alpha=particle_alpha)


@functools.cache
def cullen_dehnen_functions(dimension: int, precision: str) -> SimpleNamespace:
    """The wp.funcs of the Cullen-Dehnen switch, for the density sweep:

    gradient(C, D, rho) -> D C^-1 (the linearly exact gradient; the standard estimate D / rho where
    C is singular: fewer than d+1 neighbours in general position), local_alpha(params, grad_v,
    grad_a, c, h) -> alpha_loc, and the divergence and |curl| of a gradient.
    """
    scalar = scalar_type(precision)
    params_type = TERM.parameters_type(0, precision)
    matrix = wp.types.matrix(shape=(dimension, dimension), dtype=scalar)
    zero = scalar(0.0)
    dim = scalar(dimension)

    @wp.func
    def gradient(c_matrix: matrix, d_matrix: matrix, rho: scalar):
        if wp.static(dimension == 1):
            g = matrix()
            if c_matrix[0, 0] > scalar(1.0e-3) * rho:
                g[0, 0] = d_matrix[0, 0] / c_matrix[0, 0]
            else:
                g[0, 0] = d_matrix[0, 0] / rho
            return g
        else:
            det = wp.determinant(c_matrix)
            # Well-conditioned when det C ~ rho^d (a full neighbourhood gives C ~ rho I).
            if det > scalar(1.0e-3) * wp.pow(rho, dim):
                return d_matrix @ wp.inverse(c_matrix)
            return d_matrix / rho

    @wp.func
    def divergence(g: matrix):
        return wp.trace(g)

    @wp.func
    def curl_magnitude(g: matrix):
        if wp.static(dimension == 1):
            return zero
        elif wp.static(dimension == 2):
            return wp.abs(g[1, 0] - g[0, 1])
        else:
            cx = g[2, 1] - g[1, 2]
            cy = g[0, 2] - g[2, 0]
            cz = g[1, 0] - g[0, 1]
            return wp.sqrt(cx * cx + cy * cy + cz * cz)

    @wp.func
    def local_alpha(p: params_type, grad_v: matrix, grad_a: matrix, c: scalar, h: scalar):
        div_v = wp.trace(grad_v)
        # d(div v)/dt = d_k a_k - (d_k v_l)(d_l v_k)
        ddiv_dt = wp.trace(grad_a) - wp.trace(grad_v @ grad_v)
        traceless = grad_v - wp.identity(n=dimension, dtype=scalar) * (div_v / dim)
        shear2 = wp.ddot(traceless, traceless)
        div2 = div_v * div_v
        xi = div2 / (div2 + shear2 + scalar(1.0e-4) * c * c / (h * h) + scalar(1.0e-30))
        a = xi * wp.max(-ddiv_dt, zero) * h * h
        return p.alpha * a / (a + c * c)

    @wp.func
    def decay_rate(p: params_type, alpha: scalar, alpha_loc: scalar, c: scalar, h: scalar):
        return -(alpha - alpha_loc) * p.decay * c / h

    return SimpleNamespace(matrix=matrix, gradient=gradient, divergence=divergence, curl_magnitude=curl_magnitude,
                           local_alpha=local_alpha, decay_rate=decay_rate)


@functools.cache
def reconstruction_functions(dimension: int, precision: str) -> SimpleNamespace:
    """The wp.funcs of the limited reconstruction: flatten(G) -> the tensor field's vector, and
    approach(G_i, G_j, v_ij, d, r, h_i, h_j, eta_crit) -> the reconstructed v_ij* . d / r (eta_crit: the
    pair's mean spacing over h, symmetric in i and j)."""
    scalar = scalar_type(precision)
    vec = wp.types.vector(length=dimension, dtype=scalar)
    flat = tensor_type(dimension, precision)
    matrix = wp.types.matrix(shape=(dimension, dimension), dtype=scalar)
    zero = scalar(0.0)
    one = scalar(1.0)
    half = scalar(0.5)
    four = scalar(4.0)
    width = scalar(0.2)

    @wp.func
    def flatten(g: matrix):
        out = flat()
        for k in range(wp.static(dimension)):
            for l in range(wp.static(dimension)):
                out[k * wp.static(dimension) + l] = g[k, l]
        return out

    @wp.func
    def apply(g: flat, d: vec):
        out = vec()
        for k in range(wp.static(dimension)):
            s = zero
            for l in range(wp.static(dimension)):
                s += g[k * wp.static(dimension) + l] * d[l]
            out[k] = s
        return out

    @wp.func
    def approach(g_i: flat, g_j: flat, v_ij: vec, d: vec, r: scalar, h_i: scalar, h_j: scalar, eta_crit: scalar):
        slope_i = apply(g_i, d)
        slope_j = apply(g_j, d)
        a = wp.dot(d, slope_i)
        b = wp.dot(d, slope_j)
        phi = zero
        # q = a / b; 4 q / (1 + q)^2 = 4 a b / (a + b)^2, and q <= 0 (opposite slopes) gives 0.
        if a * b > zero:
            phi = wp.min(one, four * a * b / ((a + b) * (a + b)))
        eta = r / wp.max(h_i, h_j)
        if eta < eta_crit:
            x = (eta - eta_crit) / width
            phi = phi * wp.exp(-x * x)
        v_star = v_ij - half * phi * (slope_i + slope_j)
        return wp.dot(v_star, d) / r

    return SimpleNamespace(flatten=flatten, approach=approach)
