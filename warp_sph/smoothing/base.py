"""The interface every smoothing kernel implements.

A kernel is W(r, h) = sigma_d / h^d * f(q) with q = r / h and compact support q < support. It is
described once by its shape function f(q), its derivative f'(q) and the normalisation sigma_d for
d = 1, 2, 3; Warp functions and a numpy reference (for tests and analysis) are generated from it.

Some kernel families (Wendland's) use a different f in 1D than in 2D/3D: such a kernel also gives
`shape_warp_1d` / `shape_numpy_1d`, which `warp_functions` and `evaluate` use when dimension == 1.
Left at None (the default), the one shape serves every dimension.
"""


import functools
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import warp as wp

from ..precision import scalar_type


@dataclass(frozen=True)
class SmoothingKernel:
    name: str
    support: float
    """Support radius in units of h: W = 0 for r >= support * h."""
    normalisation: tuple[float, float, float]
    """sigma_d for d = 1, 2, 3, so that the integral of W over all space is 1."""
    recommended_eta: float
    """h = eta * (m / rho)^(1/d): the ratio of smoothing length to mean particle spacing."""
    shape_warp: Callable = field(repr=False, compare=False)
    """Factory(scalar) -> (f(q), f'(q)) as wp.funcs."""
    shape_numpy: Callable = field(repr=False, compare=False)
    """(q ndarray) -> (f, f') in numpy."""
    shape_warp_1d: Callable | None = field(default=None, repr=False, compare=False)
    """Like shape_warp, for dimension 1 only; None: shape_warp serves 1D too."""
    shape_numpy_1d: Callable | None = field(default=None, repr=False, compare=False)
    """Like shape_numpy, for dimension 1 only; None: shape_numpy serves 1D too."""

    def __post_init__(self):
        if (self.shape_warp_1d is None) != (self.shape_numpy_1d is None):
            raise ValueError(f"smoothing kernel {self.name!r}: give both shape_warp_1d and shape_numpy_1d, or neither")

    def sigma(self, dimension: int) -> float:
        return self.normalisation[dimension - 1]

    def shape_warp_for(self, dimension: int) -> Callable:
        """The factory(scalar) -> (f, f') that applies in `dimension`."""
        if dimension == 1 and self.shape_warp_1d is not None:
            return self.shape_warp_1d
        return self.shape_warp

    def shape_numpy_for(self, dimension: int) -> Callable:
        """The numpy (q) -> (f, f') that applies in `dimension`."""
        if dimension == 1 and self.shape_numpy_1d is not None:
            return self.shape_numpy_1d
        return self.shape_numpy

    def warp_functions(self, dimension: int, precision: str):
        return _warp_functions(self, dimension, precision)

    def evaluate(self, r, h, dimension: int):
        """numpy reference: (W, dW/dr) at distances r for smoothing length h."""
        r = np.asarray(r, dtype=np.float64)
        h = np.asarray(h, dtype=np.float64)
        f, df = self.shape_numpy_for(dimension)(r / h)
        sigma = self.sigma(dimension)
        return sigma / h**dimension * f, sigma / h ** (dimension + 1) * df


@functools.cache
def _warp_functions(kernel: SmoothingKernel, dimension: int, precision: str):
    scalar = scalar_type(precision)
    shape, shape_derivative = kernel.shape_warp_for(dimension)(scalar)
    sigma = scalar(kernel.sigma(dimension))
    one = scalar(1.0)

    if dimension == 1:

        @wp.func
        def inv_h_power(h: scalar):
            return one / h

    elif dimension == 2:

        @wp.func
        def inv_h_power(h: scalar):
            return one / (h * h)

    else:

        @wp.func
        def inv_h_power(h: scalar):
            return one / (h * h * h)

    @wp.func
    def kernel_value(r: scalar, h: scalar):
        return sigma * inv_h_power(h) * shape(r / h)

    @wp.func
    def kernel_derivative(r: scalar, h: scalar):
        """dW/dr (<= 0); grad_i W_ij = dW/dr * (r_i - r_j) / |r_i - r_j|."""
        return sigma * inv_h_power(h) / h * shape_derivative(r / h)

    return kernel_value, kernel_derivative
