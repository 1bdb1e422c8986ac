"""Artificial viscosity Pi_ij, applied only to approaching pairs (v_ij . r_ij < 0).

monaghan_gingold (Monaghan & Gingold 1983, J. Comput. Phys. 52, 374):
    mu_ij = h_ij (v_ij . r_ij) / (r_ij^2 + epsilon h_ij^2)
    Pi_ij = (-alpha c_ij mu_ij + beta mu_ij^2) / rho_ij
signal_velocity (Monaghan 1997, J. Comput. Phys. 136, 298; the form of Springel 2005, GADGET-2):
    w_ij = v_ij . r_ij / |r_ij|,   v_sig = c_i + c_j - beta w_ij
    Pi_ij = -alpha/2 v_sig w_ij / rho_ij
Bars are arithmetic means of the pair. Pi_ij >= 0, and it generates entropy
    dA_i/dt = 1/2 (gamma - 1) / rho_i^(gamma - 1) sum_j m_j Pi_ij v_ij . grad_i W_ij  (>= 0).
"""

import functools

import warp as wp

from ..precision import scalar_type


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
