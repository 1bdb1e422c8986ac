"""Sweep 1: density by summation and the equation of state (fused: one pass over the neighbours).

    rho_i = sum_j m_j W(|r_i - r_j|, h_i)                      (self term included)
    P_i   = A_i rho_i^gamma,   c_i = sqrt(gamma P_i / rho_i)   (entropy formulation)
Springel & Hernquist (2002, MNRAS 333, 649); Springel (2010, ARA&A 48, 391).
Threads run in hash-grid cell order so that neighbouring threads read neighbouring memory.
"""

import functools

import warp as wp

from ..neighbors import grid_point_function
from ..precision import scalar_type, vector_type
from ..smoothing import get_smoothing_kernel
from ..space import space_functions
from .spec import PhysicsSpec, physics_parameters_type


@functools.cache
def density_kernel(spec: PhysicsSpec):
    scalar = scalar_type(spec.precision)
    vec = vector_type(spec.dimension, spec.precision)
    params_type = physics_parameters_type(spec.dimension, spec.precision)
    smoothing = get_smoothing_kernel(spec.smoothing_kernel)
    kernel_value, _ = smoothing.warp_functions(spec.dimension, spec.precision)
    displacement, _ = space_functions(spec.dimension, spec.precision, spec.periodic)
    grid_point = grid_point_function(spec.dimension, spec.precision)
    support = scalar(smoothing.support)
    zero = scalar(0.0)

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
    ):
        i = wp.hash_grid_point_id(grid, wp.tid())
        x_i = position[i]
        h_i = smoothing_length[i]
        reach = support * h_i
        rho = zero
        query = wp.hash_grid_query(
            grid, grid_point(x_i, params.grid_lower, params.grid_scale), params.query_radius
        )
        for j in query:
            r = wp.length(displacement(x_i, position[j], params.box_length))
            if r < reach:
                rho += mass[j] * kernel_value(r, h_i)
        p = entropy[i] * wp.pow(rho, params.gamma)
        density[i] = rho
        pressure[i] = p
        sound_speed[i] = wp.sqrt(params.gamma * p / rho)

    return compute_density
