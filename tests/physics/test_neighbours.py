"""Neighbour search: the hash-grid query plus the package's distance test finds exactly the pairs of
an O(N^2) minimum-image search, periodic and open, including particles hugging faces and corners;
the SPH density built on it equals a direct numpy summation."""

import functools
import itertools
import zlib

import numpy as np
import pytest
import warp as wp

from warp_sph.neighbours import NeighbourGrid, brute_force_pairs, grid_point_function
from warp_sph.precision import grid_vector_type, scalar_type, vector_type
from warp_sph.simulation import Simulation
from warp_sph.smoothing import get_smoothing_kernel
from warp_sph.initial_conditions import Domain
from warp_sph.space import space_functions

PRECISION = "float64"
CUBIC = get_smoothing_kernel("cubic_spline")


@functools.cache
def _pair_kernel(dimension, periodic):
    """Marks found[i, j] += 1 for every j the query yields with |d_ij| < radius (pattern of density.py)."""
    scalar = scalar_type(PRECISION)
    vec = vector_type(dimension, PRECISION)
    grid_vec = grid_vector_type(PRECISION)
    displacement, _ = space_functions(dimension, PRECISION, periodic)
    grid_point = grid_point_function(dimension, PRECISION)

    @wp.kernel(module="unique", enable_backward=False)
    def find_pairs(
        grid: wp.uint64, grid_lower: grid_vec, grid_scale: grid_vec, query_radius: scalar, box_length: vec,
        radius: scalar, position: wp.array(dtype=vec), found: wp.array2d(dtype=wp.int32),
    ):
        i = wp.tid()
        x_i = position[i]
        query = wp.hash_grid_query(grid, grid_point(x_i, grid_lower, grid_scale), query_radius)
        for j in query:
            if j != i:
                r = wp.length(displacement(x_i, position[j], box_length))
                if r < radius:
                    wp.atomic_add(found, i, j, 1)

    return find_pairs


def _grid_pairs(domain, positions, radius, device, cells_per_radius=1):
    n = len(positions)
    grid = NeighbourGrid(domain, radius, PRECISION, n, device, cells_per_radius)
    vec = vector_type(domain.dimension, PRECISION)
    x = wp.array(positions, dtype=vec, device=device)
    grid.build(x)
    found = wp.zeros((n, n), dtype=wp.int32, device=device)
    wp.launch(
        _pair_kernel(domain.dimension, tuple(domain.periodic)), dim=n,
        inputs=[grid.id, grid.grid_lower, grid.grid_scale, grid.query_radius, vec(*domain.lengths), radius, x],
        outputs=[found], device=device,
    )
    counts = found.numpy()
    assert counts.max() <= 1, "a neighbour was visited more than once"
    i, j = np.nonzero(counts)
    return set(zip(i.tolist(), j.tolist())), grid


def _particles_hugging_the_box(domain, count, rng):
    """Random particles plus some within 1e-3 of every face and every corner."""
    d = domain.dimension
    lo = np.array(domain.lower)
    hi = np.array(domain.upper)
    pts = [lo + (hi - lo) * rng.random((count, d))]
    # corners: every combination of lower + delta / upper - delta
    for corner in itertools.product((0, 1), repeat=d):
        delta = rng.uniform(1e-6, 1e-3, d)
        pts.append(np.where(np.array(corner) == 0, lo + delta, hi - delta)[None, :])
    # faces: one coordinate within 1e-3 of the face, the others random
    for axis in range(d):
        for side in (0, 1):
            p = lo + (hi - lo) * rng.random((3, d))
            delta = rng.uniform(1e-6, 1e-3, 3)
            p[:, axis] = lo[axis] + delta if side == 0 else hi[axis] - delta
            pts.append(p)
    return np.concatenate(pts)


CASES = {
    # name: (lower, upper, periodic, radius, random particle count)
    "1d_periodic": ((0.0,), (1.0,), (True,), 0.07, 40),
    "1d_open": ((-0.5,), (1.5,), (False,), 0.11, 40),
    "2d_periodic": ((0.0, 0.0), (1.0, 1.0), (True, True), 0.17, 120),
    "2d_periodic_two_cells": ((0.0, 0.0), (1.0, 1.0), (True, True), 0.4, 60),  # 2 cells per axis
    "2d_open": ((-1.0, 0.5), (1.0, 1.5), (False, False), 0.2, 120),
    "2d_open_x_periodic_y": ((0.0, -0.25), (1.3, 0.75), (False, True), 0.19, 120),
    "2d_periodic_1x0.37": ((0.0, 0.0), (1.0, 0.37), (True, True), 0.1, 120),
    "3d_periodic": ((0.0, 0.0, 0.0), (1.0, 1.0, 1.0), (True, True, True), 0.3, 150),
    "3d_open": ((0.0, -0.5, 0.0), (1.0, 0.5, 0.8), (False, False, False), 0.25, 150),
}


@pytest.mark.parametrize("cells_per_radius", [1, 2, 3])
@pytest.mark.parametrize("name", list(CASES))
def test_grid_query_finds_exactly_the_brute_force_pairs(device, name, cells_per_radius):
    lower, upper, periodic, radius, count = CASES[name]
    domain = Domain(lower, upper, periodic)
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    x = _particles_hugging_the_box(domain, count, rng)
    found, grid = _grid_pairs(domain, x, radius, device, cells_per_radius)
    expected = brute_force_pairs(domain, x, radius)
    assert len(expected) > 2 * len(x), "too few pairs for a meaningful test"
    if any(periodic):
        # the test must include pairs that only exist through a periodic image
        plain = brute_force_pairs(Domain(lower, upper, (False,) * len(lower)), x, radius)
        assert expected - plain, "no pair crosses a periodic face"
    if name == "2d_periodic_1x0.37":
        assert grid.scale[1] != 1.0, "the non-square box should need a rescaled axis"
    if name == "2d_periodic_two_cells" and cells_per_radius == 1:
        assert grid.dims[:2] == (2, 2)
    assert radius / cells_per_radius <= grid.cell_width * (1 + 1e-9) < 2 * radius / cells_per_radius
    missing = expected - found
    extra = found - expected
    assert not missing and not extra, f"{len(missing)} missing pairs (e.g. {sorted(missing)[:3]}), {len(extra)} extra"


def test_open_box_particles_outside_the_box_are_still_found(device):
    # Open axes: the box only sizes the grid; particles outside it alias onto cells but must be found.
    domain = Domain((0.0, 0.0), (1.0, 1.0), (False, False))
    rng = np.random.default_rng(5)
    x = rng.uniform(-1.5, 2.5, (150, 2))
    found, _ = _grid_pairs(domain, x, 0.3, device)
    assert found == brute_force_pairs(domain, x, 0.3)


def _direct_density(domain, x, m, h):
    d = domain.displacement_numpy(x[:, None, :], x[None, :, :])
    r = np.sqrt((d**2).sum(axis=-1))
    w, _ = CUBIC.evaluate(r, h[:, None], domain.dimension)
    return (w * m[None, :]).sum(axis=1)


def test_density_equals_direct_summation_periodic_2d_per_particle_h(device):
    rng = np.random.default_rng(3)
    lower, upper = (0.0, -0.5), (1.0, 0.5)
    domain = Domain(lower, upper, (True, True))
    n = 150
    x = rng.uniform(0.0, 1.0, (n, 2)) + np.array(lower)
    x[:8] = np.array([[1e-4, -0.5 + 2e-4], [1.0 - 3e-4, 0.5 - 1e-4], [1.0 - 1e-4, -0.5 + 1e-4], [1e-4, 0.5 - 2e-4],
                      [0.5, -0.5 + 5e-4], [0.5, 0.5 - 5e-4], [5e-4, 0.0], [1.0 - 5e-4, 0.0]])
    m = rng.uniform(0.5, 1.5, n) / n
    h = rng.uniform(0.06, 0.12, n)
    entropy = rng.uniform(0.5, 1.0, n)
    sim = Simulation.from_arrays(
        x, np.zeros((n, 2)), m, entropy, h, box_lower=lower, box_upper=upper, periodic=(True, True),
        precision="float64", device=device, sort_interval=25,
    )
    rho = sim.get("density")
    expected = _direct_density(domain, x, m, h)
    # the periodic images matter for the face particles: an open-box sum would be visibly wrong
    open_sum = _direct_density(Domain(lower, upper, (False, False)), x, m, h)
    assert np.max(np.abs(open_sum[:8] - expected[:8]) / expected[:8]) > 0.1
    np.testing.assert_allclose(rho, expected, rtol=1e-10, atol=0.0)
    # and the equation of state applied to it: P = A rho^gamma
    np.testing.assert_allclose(sim.get("pressure"), entropy * expected ** (5.0 / 3.0), rtol=1e-10)


def test_periodic_box_shorter_than_two_interaction_radii_is_rejected(device):
    n = 20
    rng = np.random.default_rng(0)
    x = rng.uniform(0.0, 1.0, (n, 2)) * np.array([1.0, 0.3])
    # h = 0.08: interaction radius 0.16, two of them 0.32 > 0.3 on axis 1 only.
    with pytest.raises(ValueError, match="axis 1"):
        Simulation.from_arrays(
            x, np.zeros((n, 2)), np.full(n, 1.0 / n), np.ones(n), 0.08, box_lower=(0.0, 0.0), box_upper=(1.0, 0.3),
            periodic=(True, True), precision="float64", device=device,
        )
    with pytest.raises(ValueError, match="axis 0"):
        NeighbourGrid(Domain((0.0,), (0.3,), (True,)), 0.16, PRECISION, n, device)
    # an open axis of the same length is fine, and so is a periodic one just long enough
    NeighbourGrid(Domain((0.0, 0.0), (1.0, 0.3), (True, False)), 0.16, PRECISION, n, device)
    NeighbourGrid(Domain((0.0,), (0.33,), (True,)), 0.16, PRECISION, n, device)
