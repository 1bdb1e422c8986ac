"""SPH rendering onto pixels (warp_sph.analysis.render, the maps of `warp-sph plot`) on the CPU:
exact against a brute-force numpy sum (2D map, 3D slice, periodic images), uniform fields, second-order
convergence of a smooth field, the lattice bound on a linear field, mass conservation of column maps,
periodic edges, the column kernel's normalisation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from warp_sph.analysis.render import column_kernel_table, render
from warp_sph.smoothing import SMOOTHING_KERNELS, get_smoothing_kernel


def lattice(n: int, dimension: int = 2, jitter: float = 0.0, seed: int = 0):
    dx = 1.0 / n
    axis = (np.arange(n) + 0.5) * dx
    points = np.stack(np.meshgrid(*([axis] * dimension), indexing="ij"), axis=-1).reshape(-1, dimension)
    points = points + np.random.default_rng(seed).uniform(-jitter, jitter, points.shape) * dx
    return points % 1.0, dx


def brute_force(points, values, volumes, h, pixels_xy, kernel="cubic_spline", periodic=False, depth=None):
    """sum_j V_j A_j W(|x_p - x_j|, h_j) by direct summation over every pixel and particle (numpy)."""
    k = get_smoothing_kernel(kernel)
    X, Y = pixels_xy
    d = points.shape[1]
    out = np.zeros_like(X)
    for j in range(len(points)):
        dx, dy = X - points[j, 0], Y - points[j, 1]
        dz2 = 0.0
        if depth is not None:
            dz = points[j, 2] - depth
            dz2 = (dz - np.round(dz)) ** 2 if periodic else dz**2
        if periodic:
            dx, dy = dx - np.round(dx), dy - np.round(dy)
        r = np.sqrt(dx**2 + dy**2 + dz2)
        w, _ = k.evaluate(r, h[j], d)
        out += volumes[j] * values[j] * np.where(r < k.support * h[j], w, 0.0)
    return out


def pixel_grid(image):
    xc, yc = image.pixel_centres
    return np.meshgrid(xc, yc)


@pytest.mark.parametrize("kernel", ["cubic_spline", "wendland_c4"])
def test_2d_map_equals_the_direct_sum_with_periodic_images(kernel):
    rng = np.random.default_rng(1)
    n = 150
    points = rng.random((n, 2))
    h = rng.uniform(0.04, 0.12, n)  # supports up to 0.29 of the box: images matter near every edge
    masses, density, values = rng.uniform(0.5, 1.5, n) / n, rng.uniform(0.8, 1.2, n), rng.normal(size=n)
    image = render(points, values, masses, density, h, extent=(0, 1, 0, 1), pixels=(48, 36), kernel=kernel,
                   periodic=(True, True), device="cpu")
    assert image.values.shape == (36, 48)
    reference = brute_force(points, values, masses / density, h, pixel_grid(image), kernel, periodic=True)
    np.testing.assert_allclose(image.values, reference, rtol=0, atol=2e-6 * np.abs(reference).max())
    weights = brute_force(points, np.ones(n), masses / density, h, pixel_grid(image), kernel, periodic=True)
    np.testing.assert_allclose(image.weights, weights, rtol=2e-6)


def test_3d_slice_equals_the_direct_sum():
    rng = np.random.default_rng(2)
    n = 400
    points = rng.random((n, 3))
    h = rng.uniform(0.05, 0.1, n)
    masses, density, values = np.full(n, 1.0 / n), rng.uniform(0.5, 2.0, n), rng.random(n)
    # The slice at z = 0.95 takes particles near z = 0 through the periodic depth axis.
    image = render(points, values, masses, density, h, extent=(0, 1, 0, 1), pixels=32, mode="slice",
                   slice_position=0.95, depth_period=1.0, periodic=(True, True), device="cpu")
    reference = brute_force(points, values, masses / density, h, pixel_grid(image), periodic=True, depth=0.95)
    np.testing.assert_allclose(image.values, reference, rtol=0, atol=2e-6 * reference.max())
    assert image.slice_position == 0.95 and image.mode == "slice"


def test_normalised_map_reproduces_a_uniform_density_exactly():
    # An irregular set of particles (jittered lattice, random masses and h) all at density 1.7:
    # the normalised interpolant is sum V rho W / sum V W = 1.7 wherever a particle reaches.
    points, dx = lattice(24, jitter=0.4, seed=4)
    rng = np.random.default_rng(4)
    n = len(points)
    h = rng.uniform(1.1, 1.6, n) * dx
    masses = rng.uniform(0.5, 2.0, n) * dx**2
    image = render(points, 1.7, masses, 1.7, h, extent=(0, 1, 0, 1), pixels=64, normalise=True, device="cpu")
    assert np.all(image.weights > 0)
    np.testing.assert_allclose(image.values, 1.7, rtol=1e-13)


def test_unnormalised_density_of_a_lattice_is_its_sph_density():
    # sum_j m_j W at the pixels: the SPH density sum, which on a lattice of spacing dx and h = 1.2 dx
    # departs from m / dx^2 by the lattice's discretisation error only (below 0.5 % for M4).
    points, dx = lattice(32)
    image = render(points, 1.0, dx**2, 1.0, 1.2 * dx, extent=(0, 1, 0, 1), pixels=100, periodic=(True, True),
                   device="cpu")
    assert np.abs(image.values - 1.0).max() < 5e-3


def test_smooth_field_converges_at_second_order():
    errors = []
    for n in (32, 64, 128):
        points, dx = lattice(n)
        values = np.sin(2 * np.pi * points[:, 0]) * np.cos(2 * np.pi * points[:, 1])
        image = render(points, values, dx**2, 1.0, 1.2 * dx, extent=(0, 1, 0, 1), pixels=150, normalise=True,
                       periodic=(True, True), device="cpu")
        X, Y = pixel_grid(image)
        errors.append(np.abs(image.values - np.sin(2 * np.pi * X) * np.cos(2 * np.pi * Y)).max())
    orders = [math.log2(a / b) for a, b in zip(errors, errors[1:])]
    assert all(order > 1.9 for order in orders), (errors, orders)


def test_linear_field_is_reproduced_to_the_lattice_error():
    # Normalised interpolation of A = a + b.x leaves b . sum V W (x_j - x) / sum V W: no continuum
    # error (the kernel is symmetric), only the lattice's first moment, a tiny fraction of b dx.
    # Open box: only pixels more than a support from the edges are interior.
    for n in (16, 32, 64):
        points, dx = lattice(n)
        values = 1.0 + 2.0 * points[:, 0] + 3.0 * points[:, 1]
        image = render(points, values, dx**2, 1.0, 1.2 * dx, extent=(0, 1, 0, 1), pixels=120, normalise=True,
                       device="cpu")
        X, Y = pixel_grid(image)
        interior = (np.minimum(X, 1 - X) > 3 * dx) & (np.minimum(Y, 1 - Y) > 3 * dx)
        error = np.abs(image.values - (1.0 + 2.0 * X + 3.0 * Y))[interior].max()
        assert error < 1e-2 * math.hypot(2.0, 3.0) * dx, (n, error)
        # Near the open edges the one-sided neighbourhood biases the value by O(h |b|).
        edge = np.abs(image.values - (1.0 + 2.0 * X + 3.0 * Y))[~interior].max()
        assert edge > 10 * error


@pytest.mark.parametrize("kernel", sorted(SMOOTHING_KERNELS))
def test_column_kernel_is_normalised(kernel):
    # int Y dA = 1: 2 pi int_0^s F(q) q dq, by Simpson's rule on the table (error ~ dq^4).
    table, support = column_kernel_table(kernel)
    q = np.linspace(0.0, support, len(table))
    integrand = 2 * np.pi * table * q
    step = q[1] - q[0]
    simpson = step / 3 * (integrand[0] + integrand[-1] + 4 * integrand[1:-1:2].sum() + 2 * integrand[2:-1:2].sum())
    assert abs(simpson - 1.0) < 1e-7
    # F(0): the 3D kernel integrated along a line through its centre, by a fine trapezoid rule.
    k = get_smoothing_kernel(kernel)
    u = np.linspace(-support, support, 200001)
    w, _ = k.evaluate(np.abs(u), 1.0, 3)
    assert table[0] == pytest.approx(np.trapezoid(w, u) if hasattr(np, "trapezoid") else np.trapz(w, u), rel=1e-6)


def test_column_map_holds_the_total_mass():
    rng = np.random.default_rng(3)
    n = 3000
    points = rng.normal(0.0, 0.15, (n, 3))
    masses, density = rng.uniform(0.5, 1.5, n) / n, rng.uniform(0.5, 2.0, n)
    h = rng.uniform(0.05, 0.1, n)
    image = render(points, density, masses, density, h, extent=(-1.5, 1.5, -1.5, 1.5), pixels=200, mode="column",
                   device="cpu")
    px, py = image.pixel_size
    assert np.all(h > 2 * px)
    assert image.values.sum() * px * py == pytest.approx(masses.sum(), rel=1e-6)


def test_periodic_wrap_fills_the_frame_edges():
    points, dx = lattice(20)
    common = dict(extent=(0, 1, 0, 1), pixels=80, device="cpu")
    wrapped = render(points, 1.0, dx**2, 1.0, 1.3 * dx, periodic=(True, True), **common)
    # Every pixel of the periodic frame sees a full neighbourhood: edges equal the interior.
    assert np.abs(wrapped.values - 1.0).max() < 5e-3
    np.testing.assert_allclose(wrapped.values[:, 0], wrapped.values[:, -1], rtol=5e-3)
    # Without the images the corners hold about a quarter of the kernel mass and the edges half.
    open_box = render(points, 1.0, dx**2, 1.0, 1.3 * dx, periodic=(False, False), **common)
    assert open_box.values[0, 0] < 0.45 and open_box.values[40, 0] < 0.7
    # Wrapping one axis only: the x edges fill, the y edges do not.
    half = render(points, 1.0, dx**2, 1.0, 1.3 * dx, periodic=(True, False), **common)
    assert abs(half.values[40, 0] - 1.0) < 5e-3 and half.values[0, 40] < 0.7


def test_particles_smaller_than_a_pixel_still_show():
    # h is raised to pixel / support, so that a particle reaches the nearest pixel centre.
    rng = np.random.default_rng(5)
    points = rng.random((50, 2))
    image = render(points, 1.0, 1.0, 1.0, 1e-6, extent=(0, 1, 0, 1), pixels=20, device="cpu")
    columns = np.clip((points[:, 0] * 20).astype(int), 0, 19)
    rows = np.clip((points[:, 1] * 20).astype(int), 0, 19)
    assert np.all(image.values[rows, columns] > 0)


def test_bad_input_is_named():
    points = np.zeros((4, 2))
    with pytest.raises(ValueError, match="mode 'column' needs positions of shape"):
        render(points, 1.0, 1.0, 1.0, 0.1, extent=(0, 1, 0, 1), mode="column", device="cpu")
    with pytest.raises(ValueError, match="mode 'volume'"):
        render(points, 1.0, 1.0, 1.0, 0.1, extent=(0, 1, 0, 1), mode="volume", device="cpu")
    with pytest.raises(ValueError, match="densities must be > 0"):
        render(points, 1.0, 1.0, 0.0, 0.1, extent=(0, 1, 0, 1), device="cpu")
    with pytest.raises(ValueError, match="extent"):
        render(points, 1.0, 1.0, 1.0, 0.1, extent=(1, 0, 0, 1), device="cpu")
    with pytest.raises(ValueError, match=r"values must have shape \(4,\)"):
        render(points, np.ones(3), 1.0, 1.0, 0.1, extent=(0, 1, 0, 1), device="cpu")
