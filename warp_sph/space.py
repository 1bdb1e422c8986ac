"""The simulation box and the displacement between particles in it.

Each axis is either periodic (minimum-image convention: the displacement to the nearest image,
valid while the box is at least two interaction radii long on that axis) or open (unbounded; the box
bounds then only size the neighbour grid). Which axes are periodic is a compile-time choice, so an
open axis costs nothing in the pair loop.
"""


import functools
from dataclasses import dataclass

import numpy as np
import warp as wp

from .precision import scalar_type, vector_type


@dataclass(frozen=True)
class Domain:
    lower: tuple[float, ...]
    upper: tuple[float, ...]
    periodic: tuple[bool, ...]

    def __post_init__(self):
        if not (len(self.lower) == len(self.upper) == len(self.periodic)):
            raise ValueError("domain lower, upper and periodic must have one entry per dimension")
        for axis, (lo, hi) in enumerate(zip(self.lower, self.upper)):
            if not hi > lo:
                raise ValueError(f"domain axis {axis}: upper {hi} must be greater than lower {lo}")

    @property
    def dimension(self) -> int:
        return len(self.lower)

    @property
    def lengths(self) -> tuple[float, ...]:
        return tuple(hi - lo for lo, hi in zip(self.lower, self.upper))

    def wrap_numpy(self, positions: np.ndarray) -> np.ndarray:
        """Map positions into the box along periodic axes (numpy reference)."""
        out = np.array(positions, dtype=np.float64, copy=True).reshape(len(positions), self.dimension)
        for axis, periodic in enumerate(self.periodic):
            if periodic:
                out[:, axis] = self.lower[axis] + np.mod(out[:, axis] - self.lower[axis], self.lengths[axis])
        return out

    def displacement_numpy(self, xi: np.ndarray, xj: np.ndarray) -> np.ndarray:
        """Minimum-image xi - xj (numpy reference for tests)."""
        d = np.asarray(xi, dtype=np.float64) - np.asarray(xj, dtype=np.float64)
        for axis, periodic in enumerate(self.periodic):
            if periodic:
                length = self.lengths[axis]
                d[..., axis] -= length * np.round(d[..., axis] / length)
        return d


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
