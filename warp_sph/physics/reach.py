"""The reach sweep of adaptive h (smoothing_length.py): each particle j raises neighbour_h[i] to h_j for
every i inside its support, so that the force sweep can query each particle's own radius.

Between the density sweep (which sets neighbour_h[i] = h_i) and the force sweep; the solver
launches it only where the grid's cells are finer than the largest radius (large h contrasts, one
process)."""

import functools

import warp as wp

from ..neighbours import grid_point_function
from ..precision import scalar_type, vector_type
from ..smoothing import get_smoothing_kernel
from ..space import space_functions
from .spec import physics_parameters_type


@functools.cache
def reach_kernel(dimension: int, precision: str, smoothing_kernel: str, periodic: tuple[bool, ...]):
    """The reach sweep: neighbour_h[i] = max(neighbour_h[i], h_j) for every i inside j's support (the
    density sweep sets neighbour_h[i] = h_i first). Threads are the scattering particles j."""
    scalar = scalar_type(precision)
    vec = vector_type(dimension, precision)
    support = scalar(get_smoothing_kernel(smoothing_kernel).support)
    displacement, _ = space_functions(dimension, precision, periodic)
    grid_point = grid_point_function(dimension, precision)
    params_type = physics_parameters_type(dimension, precision)

    @wp.kernel(module="unique", enable_backward=False)
    def scatter_reach(grid: wp.uint64, params: params_type, position: wp.array(dtype=vec),
                      smoothing_length: wp.array(dtype=scalar), neighbour_h: wp.array(dtype=scalar)):
        j = wp.hash_grid_point_id(grid, wp.tid())
        x_j = position[j]
        h_j = smoothing_length[j]
        reach = support * h_j
        query = wp.hash_grid_query(grid, grid_point(x_j, params.core.grid_lower, params.core.grid_scale),
                                   reach * params.core.grid_max_scale)
        for i in query:
            if i < params.core.owned_count:
                d = displacement(x_j, position[i], params.core.box_length)
                # Only where h_j is the larger: the common case (i's own h) costs no atomic.
                if h_j > neighbour_h[i] and wp.dot(d, d) < reach * reach:
                    wp.atomic_max(neighbour_h, i, h_j)

    return scatter_reach
