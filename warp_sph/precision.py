"""Compile-time numeric types: the scalar precision and the spatial dimension of a run.

Every generated kernel is specialised on (dimension, precision), so a 1D float32 run never pays for
3D float64 arithmetic. Positions, state and accumulators all use the same scalar type.
"""

from __future__ import annotations

import functools

import warp as wp

PRECISIONS = ("float32", "float64")
DIMENSIONS = (1, 2, 3)


def scalar_type(precision: str):
    """Warp scalar type for a precision name ("float32" or "float64")."""
    if precision == "float32":
        return wp.float32
    if precision == "float64":
        return wp.float64
    raise ValueError(f"precision = {precision!r}: must be one of {', '.join(PRECISIONS)}")


@functools.cache
def vector_type(dimension: int, precision: str):
    """Warp vector type of `dimension` components in `precision`."""
    if dimension not in DIMENSIONS:
        raise ValueError(f"dimension = {dimension!r}: must be 1, 2 or 3")
    return wp.types.vector(length=dimension, dtype=scalar_type(precision))


@functools.cache
def tensor_type(dimension: int, precision: str):
    """The d^2-component vector a "tensor" field stores a d x d matrix in (row-major)."""
    if dimension not in DIMENSIONS:
        raise ValueError(f"dimension = {dimension!r}: must be 1, 2 or 3")
    return wp.types.vector(length=dimension * dimension, dtype=scalar_type(precision))


def grid_vector_type(precision: str):
    """The 3-component vector type wp.HashGrid stores its points in."""
    return wp.vec3f if precision == "float32" else wp.vec3d


def numpy_dtype(precision: str):
    import numpy as np

    return np.float32 if precision == "float32" else np.float64
