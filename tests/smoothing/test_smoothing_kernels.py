"""Every registered smoothing kernel in 1, 2 and 3 dimensions: normalisation, compact support,
derivative, positivity and monotonicity, smoothness at the origin (numpy reference), and agreement
of the generated float64 Warp functions with that reference (one launch per kernel and dimension)."""

import functools
import math

import numpy as np
import pytest
import warp as wp

from warp_sph.smoothing import SMOOTHING_KERNELS, SmoothingKernel, get_smoothing_kernel

KERNEL_NAMES = tuple(SMOOTHING_KERNELS)
DIMENSIONS = (1, 2, 3)
H_VALUES = (0.37, 1.0, 2.9)

by_kernel = pytest.mark.parametrize("name", KERNEL_NAMES)
by_dimension = pytest.mark.parametrize("dimension", DIMENSIONS)


def _shell_measure(r, dimension):
    """d-volume of the sphere of radius r per unit dr: 2, 2 pi r, 4 pi r^2."""
    return {1: 2.0 * np.ones_like(r), 2: 2.0 * math.pi * r, 3: 4.0 * math.pi * r**2}[dimension]


def _gauss_legendre(func, a, b, cells=600, order=8):
    """Composite Gauss-Legendre quadrature of func on [a, b]: exact for piecewise polynomials of
    degree < 2 * order whose pieces join on cell edges, and very accurate for smooth joins elsewhere."""
    nodes, weights = np.polynomial.legendre.leggauss(order)
    edges = np.linspace(a, b, cells + 1)
    half = 0.5 * np.diff(edges)[:, None]
    mid = 0.5 * (edges[1:] + edges[:-1])[:, None]
    x = mid + half * nodes[None, :]
    return float(np.sum(half * weights[None, :] * func(x)))


@by_kernel
@by_dimension
@pytest.mark.parametrize("h", H_VALUES)
def test_normalised_to_one(name, dimension, h):
    kernel = get_smoothing_kernel(name)
    # 600 cells: every kernel's piece boundaries (multiples of support/2, /3, /5) fall on cell edges.
    total = _gauss_legendre(
        lambda r: kernel.evaluate(r, h, dimension)[0] * _shell_measure(r, dimension), 0.0, kernel.support * h
    )
    assert abs(total - 1.0) < 1e-4, f"{name}: integral of W over {dimension}D space = {total}"


@by_kernel
@by_dimension
@pytest.mark.parametrize("h", H_VALUES)
def test_compact_support(name, dimension, h):
    kernel = get_smoothing_kernel(name)
    s = kernel.support
    q = np.array([s, s * (1 + 1e-12), s + 1e-4, s + 0.5, 2.0 * s, 10.0 * s, 1e6])
    f, df = kernel.shape_numpy_for(dimension)(q)
    assert np.all(f == 0.0) and np.all(df == 0.0)
    r = h * q
    r = r[r / h >= s]  # what evaluate sees is q = r / h, which rounding may put just inside
    assert len(r) >= len(q) - 2
    w, dw = kernel.evaluate(r, h, dimension)
    assert np.all(w == 0.0) and np.all(dw == 0.0)
    # ... and strictly inside the support W is positive.
    inside = h * s * np.linspace(0.0, 1.0, 2001)[:-1]
    w, _ = kernel.evaluate(inside, h, dimension)
    assert np.all(w > 0.0)


@by_kernel
@by_dimension
@pytest.mark.parametrize("h", H_VALUES)
def test_derivative_matches_finite_difference(name, dimension, h):
    kernel = get_smoothing_kernel(name)
    s = kernel.support
    rng = np.random.default_rng(17)
    # Every kernel is at least C^2, so the central difference needs no care at piece boundaries.
    special = s * np.array([0.2, 0.25, 0.5, 0.6, 1.0 / 3.0, 2.0 / 3.0, 0.999])
    q = np.concatenate([rng.uniform(1e-3, 1.1 * s, 400), special])
    r = q * h
    eps = 1e-6 * h
    w_plus, _ = kernel.evaluate(r + eps, h, dimension)
    w_minus, _ = kernel.evaluate(r - eps, h, dimension)
    _, dw = kernel.evaluate(r, h, dimension)
    fd = (w_plus - w_minus) / (2.0 * eps)
    scale = np.abs(kernel.evaluate(h * s * np.linspace(0.0, 1.0, 301), h, dimension)[1]).max()
    np.testing.assert_allclose(dw, fd, rtol=0.0, atol=1e-6 * scale)


@by_kernel
@by_dimension
def test_non_negative_and_non_increasing(name, dimension):
    kernel = get_smoothing_kernel(name)
    h = 0.8
    r = h * kernel.support * np.linspace(0.0, 1.2, 24001)
    w, dw = kernel.evaluate(r, h, dimension)
    peak = w[0]
    assert np.all(w >= 0.0)
    assert np.all(dw <= 0.0)
    # Non-increasing in r, up to rounding where W is flat (at the origin and beyond the support).
    assert np.all(np.diff(w) <= 1e-14 * peak)
    assert peak == w.max()


@by_kernel
@by_dimension
def test_smooth_at_origin(name, dimension):
    kernel = get_smoothing_kernel(name)
    h = 1.3
    _, dw0 = kernel.evaluate(0.0, h, dimension)
    assert dw0 == 0.0
    # f'(q) = O(q) near the origin: no kink (a cusp would leave |f'| finite as q -> 0).
    scale = np.abs(kernel.evaluate(h * kernel.support * np.linspace(0.0, 1.0, 301), h, dimension)[1]).max()
    _, dw_small = kernel.evaluate(h * np.array([1e-6, 1e-4]), h, dimension)
    assert np.all(np.abs(dw_small) < 1e-2 * scale)


def test_recommended_neighbour_numbers():
    """eta gives the 3D neighbour numbers N = 4/3 pi (support * eta)^3 stated in the module docstrings."""
    expected = {
        "cubic_spline": 58, "quartic_spline": 65, "quintic_spline": 113,
        "wendland_c2": 100, "wendland_c4": 200, "wendland_c6": 300,
    }
    for name, n_expected in expected.items():
        kernel = get_smoothing_kernel(name)
        n = 4.0 / 3.0 * math.pi * (kernel.support * kernel.recommended_eta) ** 3
        assert abs(n / n_expected - 1.0) < 0.02, f"{name}: N_ngb = {n:.1f}"


def test_one_dimensional_shape_is_optional():
    cubic = get_smoothing_kernel("cubic_spline")
    assert cubic.shape_warp_1d is None and cubic.shape_numpy_1d is None
    for d in DIMENSIONS:
        assert cubic.shape_numpy_for(d) is cubic.shape_numpy and cubic.shape_warp_for(d) is cubic.shape_warp
    c2 = get_smoothing_kernel("wendland_c2")
    assert c2.shape_numpy_for(1) is c2.shape_numpy_1d and c2.shape_warp_for(1) is c2.shape_warp_1d
    assert c2.shape_numpy_for(3) is c2.shape_numpy and c2.shape_warp_for(2) is c2.shape_warp
    # The 1D Wendland function really differs: (1 - u)^3 (1 + 3 u) vs (1 - u)^4 (1 + 4 u) at u = 1/2.
    r = np.array([1.0])
    assert c2.evaluate(r, 1.0, 1)[0][0] / c2.sigma(1) == pytest.approx(0.125 * 2.5)
    assert c2.evaluate(r, 1.0, 3)[0][0] / c2.sigma(3) == pytest.approx(0.0625 * 3.0)
    with pytest.raises(ValueError, match="both"):
        SmoothingKernel(
            name="half_specified", support=2.0, normalisation=(1.0, 1.0, 1.0), recommended_eta=1.2,
            shape_warp=cubic.shape_warp, shape_numpy=cubic.shape_numpy, shape_numpy_1d=cubic.shape_numpy,
        )


@functools.cache
def _evaluation_kernel(name, dimension):
    """One float64 kernel evaluating W and dW/dr of one smoothing kernel in one dimension."""
    w_func, dw_func = get_smoothing_kernel(name).warp_functions(dimension, "float64")

    @wp.kernel(module="unique", enable_backward=False)
    def evaluate_kernel(
        r: wp.array(dtype=wp.float64), h: wp.array(dtype=wp.float64),
        w: wp.array(dtype=wp.float64), dw: wp.array(dtype=wp.float64),
    ):
        i = wp.tid()
        w[i] = w_func(r[i], h[i])
        dw[i] = dw_func(r[i], h[i])

    return evaluate_kernel


@by_kernel
@by_dimension
def test_warp_functions_match_numpy_reference(device, name, dimension):
    kernel = get_smoothing_kernel(name)
    s = kernel.support
    q = np.concatenate([
        np.linspace(0.0, 1.25 * s, 301),
        s * np.array([0.2, 0.5, 1.0 / 3.0, 2.0 / 3.0, 0.999, 1.0 - 1e-9, 1.0, 1.0 + 1e-12, 2.0]),
    ])
    h = np.repeat(np.asarray(H_VALUES), len(q))
    r = np.tile(q, len(H_VALUES)) * h
    n = len(r)
    w = wp.zeros(n, dtype=wp.float64, device=device)
    dw = wp.zeros(n, dtype=wp.float64, device=device)
    wp.launch(
        _evaluation_kernel(name, dimension), dim=n,
        inputs=[wp.array(r, dtype=wp.float64, device=device), wp.array(h, dtype=wp.float64, device=device)],
        outputs=[w, dw], device=device,
    )
    w, dw = w.numpy(), dw.numpy()
    w_ref, dw_ref = kernel.evaluate(r, h, dimension)
    # Relative to the local value; the tiny absolute floor (relative to the peak for that h) only
    # matters where both are ~0: at the support edge, and dW/dr at the origin.
    peak_w = np.abs(kernel.evaluate(np.zeros_like(h), h, dimension)[0])
    peak_dw = np.abs(kernel.evaluate(h * s * np.linspace(0.0, 1.0, 301)[:, None], h, dimension)[1]).max(axis=0)
    rtol = 1e-10
    err_w = np.abs(w - w_ref)
    err_dw = np.abs(dw - dw_ref)
    assert np.all(err_w <= rtol * np.abs(w_ref) + 1e-15 * peak_w), (
        f"{name} {dimension}D W: worst relative error {np.max(err_w / (np.abs(w_ref) + 1e-300)):.3g}")
    assert np.all(err_dw <= rtol * np.abs(dw_ref) + 1e-15 * peak_dw), (
        f"{name} {dimension}D dW/dr: worst relative error {np.max(err_dw / (np.abs(dw_ref) + 1e-300)):.3g}")
    outside = r / h >= s  # the q that both sides compute
    assert outside.sum() > 0
    assert np.all(w[outside] == 0.0) and np.all(dw[outside] == 0.0)
