"""Sweep 1: density by summation and the equation of state (fused: one pass over the neighbours).

    rho_i = sum_j m_j W(|r_i - r_j|, h_i)                      (self term included)
    P_i   = A_i rho_i^gamma,   c_i = sqrt(gamma P_i / rho_i)   (entropy formulation)
Springel & Hernquist (2002, MNRAS 333, 649); Springel (2010, ARA&A 48, 391).

Adaptive h (Springel & Hernquist 2002; Price 2012, JCP 231, 759): h_i solves
    rho_i(h_i) = m_i (eta / h_i)^d
by Newton-Raphson inside a bisection bracket, starting from the previous h, to a relative
tolerance; then Omega_i = 1 + h_i / (d rho_i) sum_j m_j dW(r_ij, h_i)/dh enters the forces.
h is capped at `params.h_max` (the neighbour grid's reach); the solver enlarges the grid between
batches when particles approach the cap (see solver.py).
Threads run in hash-grid cell order so that neighbouring threads read neighbouring memory.
"""

import functools

import warp as wp

from ..neighbors import grid_point_function
from ..precision import scalar_type, vector_type
from ..smoothing import get_smoothing_kernel
from ..space import space_functions
from .spec import PhysicsSpec, physics_parameters_type

# smoothing-length solver status counters (int32)
UNCONVERGED, AT_CAP = 0, 1


@functools.cache
def density_kernel(spec: PhysicsSpec):
    scalar = scalar_type(spec.precision)
    vec = vector_type(spec.dimension, spec.precision)
    params_type = physics_parameters_type(spec.dimension, spec.precision)
    smoothing = get_smoothing_kernel(spec.smoothing_kernel)
    kernel_value, kernel_derivative = smoothing.warp_functions(spec.dimension, spec.precision)
    displacement, _ = space_functions(spec.dimension, spec.precision, spec.periodic)
    grid_point = grid_point_function(spec.dimension, spec.precision)
    support = scalar(smoothing.support)
    zero = scalar(0.0)
    half = scalar(0.5)
    one = scalar(1.0)
    dim = scalar(spec.dimension)
    adaptive = spec.adaptive_h

    @wp.func
    def eta_power(eta_over_h: scalar):
        p = eta_over_h
        for _ in range(wp.static(spec.dimension - 1)):
            p = p * eta_over_h
        return p

    @wp.kernel(module="unique", enable_backward=False)
    def compute_density(
        grid: wp.uint64,
        params: params_type,
        position: wp.array(dtype=vec),
        mass: wp.array(dtype=scalar),
        smoothing_length: wp.array(dtype=scalar),
        entropy: wp.array(dtype=scalar),
        density: wp.array(dtype=scalar),
        pressure: wp.array(dtype=scalar),
        sound_speed: wp.array(dtype=scalar),
        omega: wp.array(dtype=scalar),
        h_status: wp.array(dtype=wp.int32),
    ):
        i = wp.hash_grid_point_id(grid, wp.tid())
        x_i = position[i]
        p_i = grid_point(x_i, params.grid_lower, params.grid_scale)
        h = scalar(smoothing_length[i])
        rho = scalar(0.0)
        if wp.static(adaptive):
            m_i = mass[i]
            h = wp.min(h, params.h_max)
            # Dynamic (mutable) loop variables must be declared with a constructor in Warp.
            h_lo = scalar(0.0)
            h_hi = scalar(params.h_max)
            drho_dh = scalar(0.0)
            converged = bool(False)
            for iteration in range(params.h_iterations):
                rho = zero
                drho_dh = zero
                reach = support * h
                query = wp.hash_grid_query(grid, p_i, reach * params.grid_max_scale)
                for j in query:
                    r = wp.length(displacement(x_i, position[j], params.box_length))
                    if r < reach:
                        w = kernel_value(r, h)
                        rho += mass[j] * w
                        drho_dh -= mass[j] * (dim * w + r * kernel_derivative(r, h)) / h
                target = m_i * eta_power(params.eta / h)
                mismatch = rho - target
                if wp.abs(mismatch) <= params.h_tolerance * target:
                    converged = True
                    break
                # rho - target grows with h: a positive mismatch means h is too large.
                if mismatch > zero:
                    h_hi = h
                else:
                    h_lo = h
                if iteration + 1 < params.h_iterations:
                    slope = drho_dh + dim * target / h
                    h_next = h - mismatch / slope
                    if not (h_next > h_lo and h_next < h_hi):
                        h_next = half * (h_lo + h_hi)
                    h = h_next
            if not converged:
                if h >= params.h_max * scalar(0.999):
                    wp.atomic_add(h_status, AT_CAP, 1)
                else:
                    wp.atomic_add(h_status, UNCONVERGED, 1)
            smoothing_length[i] = h
            om = one + h / (dim * rho) * drho_dh
            omega[i] = wp.max(om, scalar(0.1))
        else:
            reach = support * h
            query = wp.hash_grid_query(grid, p_i, params.query_radius)
            for j in query:
                r = wp.length(displacement(x_i, position[j], params.box_length))
                if r < reach:
                    rho += mass[j] * kernel_value(r, h)
        p = entropy[i] * wp.pow(rho, params.gamma)
        density[i] = rho
        pressure[i] = p
        sound_speed[i] = wp.sqrt(params.gamma * p / rho)

    return compute_density
