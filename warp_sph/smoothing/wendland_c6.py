"""Wendland C6 kernel (Wendland 1995; Dehnen & Aly 2012, MNRAS 425, 1068) with support 2h.

Convention: Dehnen & Aly write W = C_d / H^d w(r / H) with support radius H. Here H = 2h, so that
the Wendland kernels share the cubic spline's convention W = sigma_d / h^d f(q), q = r / h, support
q < 2: f(q) = w(u) with u = q / 2, and sigma_d = C_d / 2^d. The Wendland function depends on the
dimension (the 1D one is not positive definite in 3D; the 3D one is also used in 2D):

    1D:      f(q) = (1 - u)^7 (1 + 7 u + 19 u^2 + 21 u^3)     C_1 = 55/32           sigma_1 = 55/64
    2D, 3D:  f(q) = (1 - u)^8 (1 + 8 u + 25 u^2 + 32 u^3)     C_2 = 78/(7 pi)       sigma_2 = 39 / (14 pi)
                                                              C_3 = 1365/(64 pi)    sigma_3 = 1365 / (512 pi)
    for u = q / 2 < 1, and 0 beyond; f'(q) = w'(u) / 2.

recommended_eta = 2.08: N_ngb = 4/3 pi (2 * 2.08)^3 ~ 302 neighbours in 3D, as Dehnen & Aly (2012)
recommend for C6 (~300).
"""

import math

import numpy as np
import warp as wp

from .base import SmoothingKernel


def _shape_warp(scalar):
    """2D and 3D: w(u) = (1 - u)^8 (1 + 8 u + 25 u^2 + 32 u^3), w'(u) = -22 u (1 + 7 u + 16 u^2) (1 - u)^7."""
    zero = scalar(0.0)
    one = scalar(1.0)
    two = scalar(2.0)
    half = scalar(0.5)
    c7 = scalar(7.0)
    c8 = scalar(8.0)
    c11 = scalar(11.0)
    c16 = scalar(16.0)
    c25 = scalar(25.0)
    c32 = scalar(32.0)

    @wp.func
    def shape(q: scalar):
        if q < two:
            u = half * q
            t = one - u
            t2 = t * t
            t4 = t2 * t2
            return t4 * t4 * (one + u * (c8 + u * (c25 + c32 * u)))
        return zero

    @wp.func
    def shape_derivative(q: scalar):
        if q < two:
            u = half * q
            t = one - u
            t2 = t * t
            t4 = t2 * t2
            return -c11 * u * (one + u * (c7 + c16 * u)) * t4 * t2 * t
        return zero

    return shape, shape_derivative


def _shape_warp_1d(scalar):
    """1D: w(u) = (1 - u)^7 (1 + 7 u + 19 u^2 + 21 u^3), w'(u) = -6 u (3 + 18 u + 35 u^2) (1 - u)^6."""
    zero = scalar(0.0)
    one = scalar(1.0)
    two = scalar(2.0)
    half = scalar(0.5)
    c3 = scalar(3.0)
    c7 = scalar(7.0)
    c18 = scalar(18.0)
    c19 = scalar(19.0)
    c21 = scalar(21.0)
    c35 = scalar(35.0)

    @wp.func
    def shape(q: scalar):
        if q < two:
            u = half * q
            t = one - u
            t2 = t * t
            t4 = t2 * t2
            return t4 * t2 * t * (one + u * (c7 + u * (c19 + c21 * u)))
        return zero

    @wp.func
    def shape_derivative(q: scalar):
        if q < two:
            u = half * q
            t = one - u
            t2 = t * t
            return -c3 * u * (c3 + u * (c18 + c35 * u)) * t2 * t2 * t2
        return zero

    return shape, shape_derivative


def _shape_numpy(q):
    q = np.asarray(q, dtype=np.float64)
    inside = q < 2.0
    u = 0.5 * q
    t = 1.0 - u
    t2 = t * t
    t4 = t2 * t2
    f = np.where(inside, t4 * t4 * (1.0 + u * (8.0 + u * (25.0 + 32.0 * u))), 0.0)
    df = np.where(inside, -11.0 * u * (1.0 + u * (7.0 + 16.0 * u)) * t4 * t2 * t, 0.0)
    return f, df


def _shape_numpy_1d(q):
    q = np.asarray(q, dtype=np.float64)
    inside = q < 2.0
    u = 0.5 * q
    t = 1.0 - u
    t2 = t * t
    t4 = t2 * t2
    f = np.where(inside, t4 * t2 * t * (1.0 + u * (7.0 + u * (19.0 + 21.0 * u))), 0.0)
    df = np.where(inside, -3.0 * u * (3.0 + u * (18.0 + 35.0 * u)) * t2 * t2 * t2, 0.0)
    return f, df


WENDLAND_C6 = SmoothingKernel(
    name="wendland_c6",
    support=2.0,
    normalisation=(55.0 / 64.0, 39.0 / (14.0 * math.pi), 1365.0 / (512.0 * math.pi)),
    recommended_eta=2.08,
    shape_warp=_shape_warp,
    shape_numpy=_shape_numpy,
    shape_warp_1d=_shape_warp_1d,
    shape_numpy_1d=_shape_numpy_1d,
)
