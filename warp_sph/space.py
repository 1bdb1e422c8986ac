"""The displacement between particles in the box, and wrapping into it, as wp.funcs.

Each axis is either periodic (minimum-image convention: the displacement to the nearest image,
valid while the box is at least two interaction radii long on that axis) or open (unbounded; the box
bounds then only size the neighbour grid). Which axes are periodic is a compile-time choice, so an
open axis costs nothing in the pair loop.
"""

import functools

import warp as wp

from .precision import scalar_type, vector_type


@functools.cache
def space_functions(dimension: int, precision: str, periodic: tuple[bool, ...]):
    """(displacement(xi, xj, box_length), wrap(x, box_lower, box_length)) specialised as wp.funcs."""
    vec = vector_type(dimension, precision)
    scalar = scalar_type(precision)
    periodic_axis = tuple(periodic) + (False,) * (3 - dimension)

    @wp.func
    def wrap_unit(s: scalar):
        return s - wp.floor(s)

    @wp.func
    def displacement(xi: vec, xj: vec, box_length: vec):
        d = xi - xj
        # One static test per axis: a wp.static that reads a loop variable would be resolved only
        # at code generation, after Warp hashed the kernel, and so be missing from the cache key.
        if wp.static(periodic_axis[0]):
            d[0] = d[0] - box_length[0] * wp.round(d[0] / box_length[0])
        if wp.static(periodic_axis[1]):
            d[1] = d[1] - box_length[1] * wp.round(d[1] / box_length[1])
        if wp.static(periodic_axis[2]):
            d[2] = d[2] - box_length[2] * wp.round(d[2] / box_length[2])
        return d

    @wp.func
    def wrap(x: vec, box_lower: vec, box_length: vec):
        y = x
        if wp.static(periodic_axis[0]):
            y[0] = box_lower[0] + box_length[0] * wrap_unit((x[0] - box_lower[0]) / box_length[0])
        if wp.static(periodic_axis[1]):
            y[1] = box_lower[1] + box_length[1] * wrap_unit((x[1] - box_lower[1]) / box_length[1])
        if wp.static(periodic_axis[2]):
            y[2] = box_lower[2] + box_length[2] * wrap_unit((x[2] - box_lower[2]) / box_length[2])
        return y

    return displacement, wrap
