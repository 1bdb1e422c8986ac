"""Integral-approximation (IA) gradients in the pressure force (Garcia-Senz, Cabezon & Escartin 2012,
A&A 538, A9; Rosswog 2015, MNRAS 448, 3628).

`smoothing.gradient = "integral"` replaces the kernel gradient of the pressure force,
    grad_i W(r_ij, h_i)  ->  G_ij = C_i (r_j - r_i) W(r_ij, h_i),
    C_i = tau_i^-1,   tau_i = sum_j (m_j / rho_i) (r_j - r_i) (r_j - r_i)^T W(r_ij, h_i),
so that sum_j V_j (r_j - r_i) G_ij^T = I: the gradient is exact for linear fields on any particle
arrangement (a lattice stretched across a density jump, sheared particles), where the kernel
gradient's normalisation sum_j V_j (r_j - r_i) grad_i W_ij^T deviates from I and misdirects the
pressure force. The pressure force becomes
    dv_i/dt = -sum_j m_j (P_i / rho_i^2 G_ij + P_j / rho_j^2 G_ji'),   G_ji' = C_j (r_j - r_i) W(r_ij, h_j),
antisymmetric in i and j (momentum exact). The neighbours' densities are not known while tau_i is
summed (the density sweep computes them), hence V_j = m_j / rho_i, the volume the density sum
itself implies.

Energy: the density sum's rate is still the kernel gradient's, so the entropy takes up the
difference of the two rates of compression,
    dA_i/dt += (gamma - 1) / rho_i^(gamma - 1) P_i / rho_i^2 sum_j m_j v_ij . (G_ij - grad_i W(r_ij, h_i) / Omega_i),
which makes the thermal energy change match the work of the IA pressure force (du_i/dt = P_i/rho_i^2
sum_j m_j v_ij . G_ij, Rosswog 2015) and keeps the total energy exact in the time-continuous
limit. It is no dissipation: it has either sign and vanishes where the two gradients agree.
The grad-h factor Omega_i does not enter the IA pairs (their exactness does not need it).

Where tau_i is singular (fewer neighbours than d + 1 in general position: a lone particle, the
edge of a vacuum) C_i is stored as zero, and a pair with such a particle keeps the kernel gradient.
Viscosity and conduction keep the kernel gradient: their positive-definite entropy generation
rests on it.
"""

import functools
from types import SimpleNamespace

import warp as wp

from ..precision import scalar_type, tensor_type, vector_type
from ..state import Field
from .terms import Term

TERM = Term(
    name="integral_gradient",
    table="smoothing",
    key=lambda table: table.gradient == "integral",
    fields=(Field("gradient_matrix", "tensor", "integral gradient: C = tau^-1 of the IA pressure force, row-major "
                  "(zero where tau is singular) [1/length^2]", saved=False, neighbours="forces"),),
    labels=lambda key: ["integral_approximation_gradient"],
    changes_entropy=True,
)


@functools.cache
def integral_gradient_functions(dimension: int, precision: str) -> SimpleNamespace:
    """The wp.funcs of the IA gradient:

    moment(d, weight) -> the pair's term of tau_i (d d^T weight), store(tau, rho, h) -> the flat C_i (zero
    where tau is singular), pair_gradient(c_flat, d, w) -> C (r_j - r_i) W with d = r_i - r_j, and
    usable(c_flat) -> whether the particle has a matrix.
    """
    scalar = scalar_type(precision)
    vec = vector_type(dimension, precision)
    flat = tensor_type(dimension, precision)
    matrix = wp.types.matrix(shape=(dimension, dimension), dtype=scalar)
    zero = scalar(0.0)
    dim = scalar(dimension)
    # tau ~ h^2 I for a full neighbourhood: a determinant below 1e-6 of h^(2d) is a degenerate set.
    threshold = scalar(1.0e-6)

    @wp.func
    def moment(d: vec, weight: scalar):
        return wp.outer(d, d) * weight

    @wp.func
    def store(tau_sum: matrix, rho: scalar, h: scalar):
        tau = tau_sum / rho
        out = flat()
        if wp.static(dimension == 1):
            if tau[0, 0] > threshold * h * h:
                out[0] = scalar(1.0) / tau[0, 0]
        else:
            if wp.determinant(tau) > threshold * wp.pow(h * h, dim):
                c = wp.inverse(tau)
                for k in range(wp.static(dimension)):
                    for l in range(wp.static(dimension)):
                        out[k * wp.static(dimension) + l] = c[k, l]
        return out

    @wp.func
    def usable(c: flat):
        return c[0] != zero

    @wp.func
    def pair_gradient(c: flat, d: vec, w: scalar):
        out = vec()
        for k in range(wp.static(dimension)):
            s = zero
            for l in range(wp.static(dimension)):
                s -= c[k * wp.static(dimension) + l] * d[l]
            out[k] = s * w
        return out

    return SimpleNamespace(matrix=matrix, moment=moment, store=store, usable=usable, pair_gradient=pair_gradient)
