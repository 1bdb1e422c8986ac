"""Smoothing kernels: the cubic spline's normalisation, support, derivative and continuity (numpy
reference), and agreement of the generated Warp functions with that reference."""

import functools
import math

import numpy as np
import pytest
import warp as wp

from warp_sph.precision import numpy_dtype, scalar_type
from warp_sph.smoothing import SMOOTHING_KERNELS, get_smoothing_kernel

CUBIC = get_smoothing_kernel("cubic_spline")
DIMENSIONS = (1, 2, 3)
H_VALUES = (0.37, 1.0, 2.9)


def _shell_measure(r, dimension):
    """d-volume of the sphere of radius r per unit dr: 2, 2 pi r, 4 pi r^2."""
    return {1: 2.0 * np.ones_like(r), 2: 2.0 * math.pi * r, 3: 4.0 * math.pi * r**2}[dimension]


def _simpson(y, x):
    n = len(x) - 1
    assert n % 2 == 0
    step = x[1] - x[0]
    return step / 3.0 * (y[0] + y[-1] + 4.0 * y[1:-1:2].sum() + 2.0 * y[2:-1:2].sum())


@pytest.mark.parametrize("dimension", DIMENSIONS)
@pytest.mark.parametrize("h", H_VALUES)
def test_normalised_to_one(dimension, h):
    # Simpson on [0, h] and [h, 2h] separately: each polynomial piece times r^(d-1) is smooth, so
    # the quadrature error is far below the tolerance. Beyond 2h the kernel is zero (tested below).
    total = 0.0
    for a, b in ((0.0, h), (h, 2.0 * h)):
        r = np.linspace(a, b, 2001)
        w, _ = CUBIC.evaluate(r, h, dimension)
        total += _simpson(w * _shell_measure(r, dimension), r)
    assert abs(total - 1.0) < 1e-3, f"integral of W over {dimension}D space = {total}"
    # Tighter: the quadrature is accurate to ~1e-12 here, so sigma_d must be right to many digits.
    assert abs(total - 1.0) < 1e-9, f"integral of W over {dimension}D space = {total}"


@pytest.mark.parametrize("dimension", DIMENSIONS)
def test_normalisation_is_dimension_specific(dimension):
    # Using another dimension's sigma must fail the normalisation test: the test can tell them apart.
    h = 1.0
    r = np.linspace(0.0, 2.0 * h, 4001)
    for other in DIMENSIONS:
        w, _ = CUBIC.evaluate(r, h, other)
        integral = _simpson(w * _shell_measure(r, dimension), r)
        if other == dimension:
            assert abs(integral - 1.0) < 1e-3
        else:
            assert abs(integral - 1.0) > 1e-2


@pytest.mark.parametrize("dimension", DIMENSIONS)
@pytest.mark.parametrize("h", H_VALUES)
def test_compact_support(dimension, h):
    r = h * np.array([2.0, 2.0 * (1 + 1e-12), 2.0001, 2.5, 3.0, 10.0, 1e6])
    w, dw = CUBIC.evaluate(r, h, dimension)
    assert np.all(w == 0.0) and np.all(dw == 0.0)
    # ... and strictly inside the support the kernel is positive and non-increasing.
    inside = h * np.linspace(0.0, 2.0, 1001)[:-1]
    w, dw = CUBIC.evaluate(inside, h, dimension)
    assert np.all(w > 0.0)
    assert np.all(dw <= 0.0)
    assert dw[0] == 0.0  # smooth at the origin
    assert CUBIC.support == 2.0


@pytest.mark.parametrize("dimension", DIMENSIONS)
@pytest.mark.parametrize("h", H_VALUES)
def test_derivative_matches_finite_difference(dimension, h):
    rng = np.random.default_rng(11)
    q = np.concatenate([rng.uniform(0.0, 2.2, 400), [0.3, 0.999, 1.001, 1.5, 1.999]])
    q = q[(np.abs(q - 1.0) > 1e-4) & (np.abs(q - 2.0) > 1e-4) & (q > 1e-4)]
    r = q * h
    eps = 1e-6 * h
    w_plus, _ = CUBIC.evaluate(r + eps, h, dimension)
    w_minus, _ = CUBIC.evaluate(r - eps, h, dimension)
    _, dw = CUBIC.evaluate(r, h, dimension)
    fd = (w_plus - w_minus) / (2.0 * eps)
    scale = np.abs(CUBIC.evaluate(h * np.linspace(0, 2, 201), h, dimension)[1]).max()
    np.testing.assert_allclose(dw, fd, rtol=0.0, atol=1e-6 * scale)


@pytest.mark.parametrize("dimension", DIMENSIONS)
@pytest.mark.parametrize("q_join", (1.0, 2.0))
def test_continuous_at_piece_boundaries(dimension, q_join):
    h = 0.7
    w_scale = CUBIC.sigma(dimension) / h**dimension  # sigma_d / h^d: W's natural unit
    dw_scale = w_scale / h
    for eps in (1e-6, 1e-9, 1e-12):
        w_left, dw_left = CUBIC.evaluate(h * (q_join - eps), h, dimension)
        w_right, dw_right = CUBIC.evaluate(h * (q_join + eps), h, dimension)
        # |jump| must shrink linearly with eps (a jump of any size would stay): |f'|, |f''| <= 3.
        assert abs(w_left - w_right) < 10.0 * eps * w_scale
        # The cubic spline is C^1 too: dW/dr has no jump either.
        assert abs(dw_left - dw_right) < 10.0 * eps * dw_scale
    if q_join == 2.0:
        w_left, _ = CUBIC.evaluate(h * (2.0 - 1e-9), h, dimension)
        assert 0.0 <= w_left < 1e-20


@functools.cache
def _evaluation_kernel(precision):
    """One kernel evaluating W and dW/dr of every dimension (one compile per precision)."""
    scalar = scalar_type(precision)
    w1, dw1 = CUBIC.warp_functions(1, precision)
    w2, dw2 = CUBIC.warp_functions(2, precision)
    w3, dw3 = CUBIC.warp_functions(3, precision)

    @wp.kernel(module="unique", enable_backward=False)
    def evaluate_kernel(
        r: wp.array(dtype=scalar), h: wp.array(dtype=scalar),
        w: wp.array2d(dtype=scalar), dw: wp.array2d(dtype=scalar),
    ):
        i = wp.tid()
        w[0, i] = w1(r[i], h[i])
        dw[0, i] = dw1(r[i], h[i])
        w[1, i] = w2(r[i], h[i])
        dw[1, i] = dw2(r[i], h[i])
        w[2, i] = w3(r[i], h[i])
        dw[2, i] = dw3(r[i], h[i])

    return evaluate_kernel


@pytest.mark.parametrize("precision, rtol", [("float64", 1e-6), ("float32", 1e-5)])
def test_warp_functions_match_numpy_reference(device, precision, rtol):
    dtype = numpy_dtype(precision)
    q = np.concatenate([np.linspace(0.0, 2.5, 251), [0.5, 1.0, 1.0 + 1e-3, 1.999, 2.0, 3.0]])
    h = np.concatenate([np.full(len(q), hv) for hv in H_VALUES])
    r = np.concatenate([q * hv for hv in H_VALUES])
    # Round the inputs to the working precision first, so that both sides see the same (r, h).
    r = r.astype(dtype)
    h = h.astype(dtype)
    n = len(r)
    w = wp.zeros((3, n), dtype=scalar_type(precision), device=device)
    dw = wp.zeros((3, n), dtype=scalar_type(precision), device=device)
    wp.launch(_evaluation_kernel(precision), dim=n,
              inputs=[wp.array(r, device=device), wp.array(h, device=device)], outputs=[w, dw], device=device)
    w, dw = w.numpy().astype(np.float64), dw.numpy().astype(np.float64)
    for dimension in DIMENSIONS:
        w_ref, dw_ref = CUBIC.evaluate(r.astype(np.float64), h.astype(np.float64), dimension)
        # Relative to the local value; near q = 2 both go to zero as (2 - q)^3, where the rounding
        # of q = r / h dominates, so the absolute floor is rtol times the kernel's peak for that h.
        peak_w = CUBIC.evaluate(0.0, h.astype(np.float64), dimension)[0]
        peak_dw = np.abs(CUBIC.evaluate(h.astype(np.float64), h.astype(np.float64), dimension)[1])
        err_w = np.abs(w[dimension - 1] - w_ref)
        err_dw = np.abs(dw[dimension - 1] - dw_ref)
        assert np.all(err_w <= rtol * np.abs(w_ref) + rtol * 1e-3 * peak_w), (
            f"{precision} {dimension}D W: worst relative error {np.max(err_w / (np.abs(w_ref) + 1e-300)):.3g}")
        assert np.all(err_dw <= rtol * np.abs(dw_ref) + rtol * 1e-3 * peak_dw), (
            f"{precision} {dimension}D dW/dr: worst relative error {np.max(err_dw / (np.abs(dw_ref) + 1e-300)):.3g}")
        # Outside the support both are exactly zero.
        outside = r.astype(np.float64) >= 2.0 * h.astype(np.float64)
        assert np.all(w[dimension - 1][outside] == 0.0) and np.all(dw[dimension - 1][outside] == 0.0)


def test_registry():
    assert SMOOTHING_KERNELS["cubic_spline"] is CUBIC
    with pytest.raises(ValueError, match="unknown"):
        get_smoothing_kernel("no_such_kernel")
