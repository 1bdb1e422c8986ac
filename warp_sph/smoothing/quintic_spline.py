"""M6 quintic spline (Schoenberg 1946) with support 3h.

In the convention W = sigma_d / h^d f(q), q = r / h, with (x)_+ = max(x, 0):

    f(q) = (3 - q)_+^5 - 6 (2 - q)_+^5 + 15 (1 - q)_+^5,

that is, piece by piece (the inner piece expanded, which is exact and avoids cancellation)

    f(q) = -10 q^5 + 30 q^4 - 60 q^2 + 66        for 0 <= q < 1
           (3 - q)^5 - 6 (2 - q)^5               for 1 <= q < 2
           (3 - q)^5                             for 2 <= q < 3
           0                                     for q >= 3
    sigma_1 = 1/120, sigma_2 = 7 / (478 pi), sigma_3 = 1 / (120 pi).

recommended_eta = 1.0 (Price 2012, J. Comput. Phys. 231, 759; Phantom's default hfact):
N_ngb = 4/3 pi (3 * 1.0)^3 ~ 113 neighbours in 3D.
"""

import math

import numpy as np
import warp as wp

from .base import SmoothingKernel


def _shape_warp(scalar):
    zero = scalar(0.0)
    one = scalar(1.0)
    two = scalar(2.0)
    three = scalar(3.0)
    c5 = scalar(5.0)
    c6 = scalar(6.0)
    c10 = scalar(10.0)
    c30 = scalar(30.0)
    c50 = scalar(50.0)
    c60 = scalar(60.0)
    c66 = scalar(66.0)
    c120 = scalar(120.0)

    @wp.func
    def shape(q: scalar):
        if q < one:
            q2 = q * q
            return ((c30 - c10 * q) * q2 - c60) * q2 + c66
        if q < two:
            a = three - q
            b = two - q
            a2 = a * a
            b2 = b * b
            return a2 * a2 * a - c6 * b2 * b2 * b
        if q < three:
            a = three - q
            a2 = a * a
            return a2 * a2 * a
        return zero

    @wp.func
    def shape_derivative(q: scalar):
        if q < one:
            return q * ((c120 - c50 * q) * q * q - c120)
        if q < two:
            a = three - q
            b = two - q
            a2 = a * a
            b2 = b * b
            return c30 * b2 * b2 - c5 * a2 * a2
        if q < three:
            a = three - q
            a2 = a * a
            return -c5 * a2 * a2
        return zero

    return shape, shape_derivative


def _shape_numpy(q):
    q = np.asarray(q, dtype=np.float64)
    a = 3.0 - q
    b = 2.0 - q
    q2 = q * q
    a2 = a * a
    b2 = b * b
    inner = q < 1.0
    middle = (q >= 1.0) & (q < 2.0)
    outer = (q >= 2.0) & (q < 3.0)
    f = np.where(
        inner, ((30.0 - 10.0 * q) * q2 - 60.0) * q2 + 66.0,
        np.where(middle, a2 * a2 * a - 6.0 * b2 * b2 * b, np.where(outer, a2 * a2 * a, 0.0)),
    )
    df = np.where(
        inner, q * ((120.0 - 50.0 * q) * q * q - 120.0),
        np.where(middle, 30.0 * b2 * b2 - 5.0 * a2 * a2, np.where(outer, -5.0 * a2 * a2, 0.0)),
    )
    return f, df


QUINTIC_SPLINE = SmoothingKernel(
    name="quintic_spline",
    support=3.0,
    normalisation=(1.0 / 120.0, 7.0 / (478.0 * math.pi), 1.0 / (120.0 * math.pi)),
    recommended_eta=1.0,
    shape_warp=_shape_warp,
    shape_numpy=_shape_numpy,
)
