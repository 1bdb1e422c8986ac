"""The interface every smoothing kernel implements.

A kernel is W(r, h) = sigma_d / h^d * f(q) with q = r / h and compact support q < support. It is
described once by its shape function f(q), its derivative f'(q) and the normalisation sigma_d for
d = 1, 2, 3; Warp functions and a numpy reference (for tests and analysis) are generated from it.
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

    def sigma(self, dimension: int) -> float:
        return self.normalisation[dimension - 1]

    def warp_functions(self, dimension: int, precision: str):
        return _warp_functions(self, dimension, precision)

    def evaluate(self, r, h, dimension: int):
        """numpy reference: (W, dW/dr) at distances r for smoothing length h."""
        r = np.asarray(r, dtype=np.float64)
        h = np.asarray(h, dtype=np.float64)
        f, df = self.shape_numpy(r / h)
        sigma = self.sigma(dimension)
        return sigma / h**dimension * f, sigma / h ** (dimension + 1) * df


@functools.cache
def _warp_functions(kernel: SmoothingKernel, dimension: int, precision: str):
    scalar = scalar_type(precision)
    shape, shape_derivative = kernel.shape_warp(scalar)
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
