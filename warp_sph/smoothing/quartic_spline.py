"""M5 quartic spline (Schoenberg 1946) with support 2.5h.

In the convention W = sigma_d / h^d f(q), q = r / h, with (x)_+ = max(x, 0):

    f(q) = (5/2 - q)_+^4 - 5 (3/2 - q)_+^4 + 10 (1/2 - q)_+^4,

that is, piece by piece (the inner piece expanded, which is exact and avoids cancellation)

    f(q) = 6 q^4 - 15 q^2 + 115/8                for 0 <= q < 1/2
           (5/2 - q)^4 - 5 (3/2 - q)^4           for 1/2 <= q < 3/2
           (5/2 - q)^4                           for 3/2 <= q < 5/2
           0                                     for q >= 5/2
    sigma_1 = 1/24, sigma_2 = 96 / (1199 pi), sigma_3 = 1 / (20 pi).

recommended_eta = 1.0: N_ngb = 4/3 pi (2.5 * 1.0)^3 ~ 65 neighbours in 3D, close to the cubic
spline's ~58 at eta = 1.2 (Price 2012, J. Comput. Phys. 231, 759). Phantom's default for M5,
hfact = 1.1, gives ~87; raise `eta` for smoother (if costlier) estimates.
"""

import math

import numpy as np
import warp as wp

from .base import SmoothingKernel


def _shape_warp(scalar):
    zero = scalar(0.0)
    half = scalar(0.5)
    c15 = scalar(1.5)
    c25 = scalar(2.5)
    c4 = scalar(4.0)
    c5 = scalar(5.0)
    c6 = scalar(6.0)
    c15i = scalar(15.0)
    c20 = scalar(20.0)
    c24 = scalar(24.0)
    c30 = scalar(30.0)
    c0 = scalar(115.0 / 8.0)

    @wp.func
    def shape(q: scalar):
        if q < half:
            q2 = q * q
            return (c6 * q2 - c15i) * q2 + c0
        if q < c15:
            a = c25 - q
            b = c15 - q
            a2 = a * a
            b2 = b * b
            return a2 * a2 - c5 * b2 * b2
        if q < c25:
            a = c25 - q
            a2 = a * a
            return a2 * a2
        return zero

    @wp.func
    def shape_derivative(q: scalar):
        if q < half:
            return q * (c24 * q * q - c30)
        if q < c15:
            a = c25 - q
            b = c15 - q
            return c20 * b * b * b - c4 * a * a * a
        if q < c25:
            a = c25 - q
            return -c4 * a * a * a
        return zero

    return shape, shape_derivative


def _shape_numpy(q):
    q = np.asarray(q, dtype=np.float64)
    a = 2.5 - q
    b = 1.5 - q
    q2 = q * q
    inner = q < 0.5
    middle = (q >= 0.5) & (q < 1.5)
    outer = (q >= 1.5) & (q < 2.5)
    a2 = a * a
    b2 = b * b
    f = np.where(
        inner, (6.0 * q2 - 15.0) * q2 + 115.0 / 8.0,
        np.where(middle, a2 * a2 - 5.0 * b2 * b2, np.where(outer, a2 * a2, 0.0)),
    )
    df = np.where(
        inner, q * (24.0 * q * q - 30.0),
        np.where(middle, 20.0 * b * b * b - 4.0 * a * a * a, np.where(outer, -4.0 * a * a * a, 0.0)),
    )
    return f, df


QUARTIC_SPLINE = SmoothingKernel(
    name="quartic_spline",
    support=2.5,
    normalisation=(1.0 / 24.0, 96.0 / (1199.0 * math.pi), 1.0 / (20.0 * math.pi)),
    recommended_eta=1.0,
    shape_warp=_shape_warp,
    shape_numpy=_shape_numpy,
)
