"""Wendland C4 kernel (Wendland 1995; Dehnen & Aly 2012, MNRAS 425, 1068) with support 2h.

Convention: Dehnen & Aly write W = C_d / H^d w(r / H) with support radius H. Here H = 2h, so that
the Wendland kernels share the cubic spline's convention W = sigma_d / h^d f(q), q = r / h, support
q < 2: f(q) = w(u) with u = q / 2, and sigma_d = C_d / 2^d. The Wendland function depends on the
dimension (the 1D one is not positive definite in 3D; the 3D one is also used in 2D):

    1D:      f(q) = (1 - u)^5 (1 + 5 u + 8 u^2)          C_1 = 3/2            sigma_1 = 3/4
    2D, 3D:  f(q) = (1 - u)^6 (1 + 6 u + 35/3 u^2)       C_2 = 9/pi           sigma_2 = 9 / (4 pi)
                                                         C_3 = 495/(32 pi)    sigma_3 = 495 / (256 pi)
    for u = q / 2 < 1, and 0 beyond; f'(q) = w'(u) / 2.

recommended_eta = 1.81: N_ngb = 4/3 pi (2 * 1.81)^3 ~ 199 neighbours in 3D, as Dehnen & Aly (2012)
recommend for C4 (~200).
"""

import math

import numpy as np
import warp as wp

from .base import SmoothingKernel


def _shape_warp(scalar):
    """2D and 3D: w(u) = (1 - u)^6 (1 + 6 u + 35/3 u^2), w'(u) = -56/3 u (1 + 5 u) (1 - u)^5."""
    zero = scalar(0.0)
    one = scalar(1.0)
    two = scalar(2.0)
    half = scalar(0.5)
    c5 = scalar(5.0)
    c6 = scalar(6.0)
    c35_3 = scalar(35.0 / 3.0)
    c28_3 = scalar(28.0 / 3.0)

    @wp.func
    def shape(q: scalar):
        if q < two:
            u = half * q
            t = one - u
            t2 = t * t
            return t2 * t2 * t2 * (one + u * (c6 + c35_3 * u))
        return zero

    @wp.func
    def shape_derivative(q: scalar):
        if q < two:
            u = half * q
            t = one - u
            t2 = t * t
            return -c28_3 * u * (one + c5 * u) * t2 * t2 * t
        return zero

    return shape, shape_derivative


def _shape_warp_1d(scalar):
    """1D: w(u) = (1 - u)^5 (1 + 5 u + 8 u^2), w'(u) = -14 u (1 + 4 u) (1 - u)^4."""
    zero = scalar(0.0)
    one = scalar(1.0)
    two = scalar(2.0)
    half = scalar(0.5)
    c4 = scalar(4.0)
    c5 = scalar(5.0)
    c7 = scalar(7.0)
    c8 = scalar(8.0)

    @wp.func
    def shape(q: scalar):
        if q < two:
            u = half * q
            t = one - u
            t2 = t * t
            return t2 * t2 * t * (one + u * (c5 + c8 * u))
        return zero

    @wp.func
    def shape_derivative(q: scalar):
        if q < two:
            u = half * q
            t = one - u
            t2 = t * t
            return -c7 * u * (one + c4 * u) * t2 * t2
        return zero

    return shape, shape_derivative


def _shape_numpy(q):
    q = np.asarray(q, dtype=np.float64)
    inside = q < 2.0
    u = 0.5 * q
    t = 1.0 - u
    t2 = t * t
    f = np.where(inside, t2 * t2 * t2 * (1.0 + u * (6.0 + 35.0 / 3.0 * u)), 0.0)
    df = np.where(inside, -28.0 / 3.0 * u * (1.0 + 5.0 * u) * t2 * t2 * t, 0.0)
    return f, df


def _shape_numpy_1d(q):
    q = np.asarray(q, dtype=np.float64)
    inside = q < 2.0
    u = 0.5 * q
    t = 1.0 - u
    t2 = t * t
    f = np.where(inside, t2 * t2 * t * (1.0 + u * (5.0 + 8.0 * u)), 0.0)
    df = np.where(inside, -7.0 * u * (1.0 + 4.0 * u) * t2 * t2, 0.0)
    return f, df


WENDLAND_C4 = SmoothingKernel(
    name="wendland_c4",
    support=2.0,
    normalisation=(3.0 / 4.0, 9.0 / (4.0 * math.pi), 495.0 / (256.0 * math.pi)),
    recommended_eta=1.81,
    shape_warp=_shape_warp,
    shape_numpy=_shape_numpy,
    shape_warp_1d=_shape_warp_1d,
    shape_numpy_1d=_shape_numpy_1d,
)
