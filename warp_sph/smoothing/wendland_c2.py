"""Wendland C2 kernel (Wendland 1995; Dehnen & Aly 2012, MNRAS 425, 1068) with support 2h.

Convention: Dehnen & Aly write W = C_d / H^d w(r / H) with support radius H. Here H = 2h, so that
the Wendland kernels share the cubic spline's convention W = sigma_d / h^d f(q), q = r / h, support
q < 2: f(q) = w(u) with u = q / 2, and sigma_d = C_d / 2^d. The Wendland function depends on the
dimension (the 1D one is not positive definite in 3D; the 3D one is also used in 2D):

    1D:      f(q) = (1 - u)^3 (1 + 3 u)           C_1 = 5/4         sigma_1 = 5/8
    2D, 3D:  f(q) = (1 - u)^4 (1 + 4 u)           C_2 = 7/pi        sigma_2 = 7 / (4 pi)
                                                  C_3 = 21/(2 pi)   sigma_3 = 21 / (16 pi)
    for u = q / 2 < 1, and 0 beyond; f'(q) = w'(u) / 2.

recommended_eta = 1.44: N_ngb = 4/3 pi (2 * 1.44)^3 ~ 100 neighbours in 3D, as Dehnen & Aly (2012)
recommend for C2 (Wendland kernels are free of the pairing instability, so they can use many).
"""

import math

import numpy as np
import warp as wp

from .base import SmoothingKernel


def _shape_warp(scalar):
    """2D and 3D: w(u) = (1 - u)^4 (1 + 4 u), w'(u) = -20 u (1 - u)^3."""
    zero = scalar(0.0)
    one = scalar(1.0)
    two = scalar(2.0)
    half = scalar(0.5)
    c4 = scalar(4.0)
    c10 = scalar(10.0)

    @wp.func
    def shape(q: scalar):
        if q < two:
            u = half * q
            t = one - u
            t2 = t * t
            return t2 * t2 * (one + c4 * u)
        return zero

    @wp.func
    def shape_derivative(q: scalar):
        if q < two:
            u = half * q
            t = one - u
            return -c10 * u * t * t * t
        return zero

    return shape, shape_derivative


def _shape_warp_1d(scalar):
    """1D: w(u) = (1 - u)^3 (1 + 3 u), w'(u) = -12 u (1 - u)^2."""
    zero = scalar(0.0)
    one = scalar(1.0)
    two = scalar(2.0)
    half = scalar(0.5)
    c3 = scalar(3.0)
    c6 = scalar(6.0)

    @wp.func
    def shape(q: scalar):
        if q < two:
            u = half * q
            t = one - u
            return t * t * t * (one + c3 * u)
        return zero

    @wp.func
    def shape_derivative(q: scalar):
        if q < two:
            u = half * q
            t = one - u
            return -c6 * u * t * t
        return zero

    return shape, shape_derivative


def _shape_numpy(q):
    q = np.asarray(q, dtype=np.float64)
    inside = q < 2.0
    u = 0.5 * q
    t = 1.0 - u
    t2 = t * t
    f = np.where(inside, t2 * t2 * (1.0 + 4.0 * u), 0.0)
    df = np.where(inside, -10.0 * u * t * t * t, 0.0)
    return f, df


def _shape_numpy_1d(q):
    q = np.asarray(q, dtype=np.float64)
    inside = q < 2.0
    u = 0.5 * q
    t = 1.0 - u
    f = np.where(inside, t * t * t * (1.0 + 3.0 * u), 0.0)
    df = np.where(inside, -6.0 * u * t * t, 0.0)
    return f, df


WENDLAND_C2 = SmoothingKernel(
    name="wendland_c2",
    support=2.0,
    normalisation=(5.0 / 8.0, 7.0 / (4.0 * math.pi), 21.0 / (16.0 * math.pi)),
    recommended_eta=1.44,
    shape_warp=_shape_warp,
    shape_numpy=_shape_numpy,
    shape_warp_1d=_shape_warp_1d,
    shape_numpy_1d=_shape_numpy_1d,
)
