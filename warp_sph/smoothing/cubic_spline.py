"""M4 cubic spline (Monaghan & Lattanzio 1985) with support 2h.

    f(q) = 1 - 3/2 q^2 + 3/4 q^3   for 0 <= q < 1
           1/4 (2 - q)^3           for 1 <= q < 2
           0                       for q >= 2
    sigma_1 = 2/3, sigma_2 = 10 / (7 pi), sigma_3 = 1 / pi.
"""


import math

import numpy as np
import warp as wp

from .base import SmoothingKernel


def _shape_warp(scalar):
    zero = scalar(0.0)
    one = scalar(1.0)
    two = scalar(2.0)
    c15 = scalar(1.5)
    c075 = scalar(0.75)
    c025 = scalar(0.25)
    c225 = scalar(2.25)
    c3 = scalar(3.0)

    @wp.func
    def shape(q: scalar):
        if q < one:
            return one - c15 * q * q + c075 * q * q * q
        if q < two:
            t = two - q
            return c025 * t * t * t
        return zero

    @wp.func
    def shape_derivative(q: scalar):
        if q < one:
            return -c3 * q + c225 * q * q
        if q < two:
            t = two - q
            return -c075 * t * t
        return zero

    return shape, shape_derivative


def _shape_numpy(q):
    q = np.asarray(q, dtype=np.float64)
    inner = q < 1.0
    outer = (q >= 1.0) & (q < 2.0)
    t = 2.0 - q
    f = np.where(inner, 1.0 - 1.5 * q**2 + 0.75 * q**3, np.where(outer, 0.25 * t**3, 0.0))
    df = np.where(inner, -3.0 * q + 2.25 * q**2, np.where(outer, -0.75 * t**2, 0.0))
    return f, df


CUBIC_SPLINE = SmoothingKernel(
    name="cubic_spline",
    support=2.0,
    normalisation=(2.0 / 3.0, 10.0 / (7.0 * math.pi), 1.0 / math.pi),
    recommended_eta=1.2,
    shape_warp=_shape_warp,
    shape_numpy=_shape_numpy,
)
