"""The gridding / pairing metric of benchmarks/gridding.py on synthetic point sets (numpy only, fast)."""

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

_PATH = Path(__file__).resolve().parents[2] / "benchmarks" / "gridding.py"
_spec = importlib.util.spec_from_file_location("gridding_benchmark", _PATH)
gridding = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(gridding)

BOX = dict(box_lower=(0.0, 0.0), box_upper=(1.0, 1.0), periodic=True)


def square_lattice(side):
    axis = (np.arange(side) + 0.5) / side
    return np.stack(np.meshgrid(axis, axis, indexing="ij"), axis=-1).reshape(-1, 2)


def test_perfect_lattice_has_no_spread():
    x = square_lattice(40)  # 1600 points
    m = gridding.gridding_metrics(x, 1.0 / len(x), **BOX)
    assert m["count"] == 1600
    assert m["mean_q"] == pytest.approx(1.0, rel=1e-12)
    assert m["cv"] < 1e-9
    assert m["pair_fraction"] == 0.0


def test_periodic_minimum_image_is_used():
    # Edge points are one spacing from their images across the boundary: without wrapping they
    # would still find interior neighbours, so shift the lattice to sit on the boundary.
    x = (square_lattice(20) + 0.5 / 20) % 1.0
    d, _ = gridding.nearest_neighbour_distances(x, **BOX)
    np.testing.assert_allclose(d, 1.0 / 20, rtol=1e-12)
    pair = np.array([[0.01, 0.5], [0.99, 0.5]])
    d, j = gridding.nearest_neighbour_distances(pair, **BOX)
    np.testing.assert_allclose(d, 0.02, rtol=1e-9)
    np.testing.assert_array_equal(j, [1, 0])
    d_open, _ = gridding.nearest_neighbour_distances(pair, periodic=False)
    np.testing.assert_allclose(d_open, 0.98, rtol=1e-12)


def test_matches_brute_force_with_mixed_periodicity_and_small_blocks():
    rng = np.random.default_rng(3)
    lower, upper = np.array([-1.0, 0.0]), np.array([2.0, 0.5])
    x = lower + rng.random((300, 2)) * (upper - lower)
    periodic = (True, False)
    d, j = gridding.nearest_neighbour_distances(x, lower, upper, periodic, block_bytes=4096)
    diff = x[:, None, :] - x[None, :, :]
    diff[..., 0] -= 3.0 * np.round(diff[..., 0] / 3.0)
    r = np.sqrt((diff**2).sum(-1))
    np.fill_diagonal(r, np.inf)
    np.testing.assert_allclose(d, r.min(axis=1), rtol=1e-12)
    np.testing.assert_allclose(r[np.arange(len(x)), j], d, rtol=1e-12)


def test_paired_lattice_has_large_pair_fraction():
    rng = np.random.default_rng(0)
    sites = square_lattice(30)
    a = 1.0 / 30
    angle = rng.random(len(sites)) * 2 * math.pi
    partner = sites + 0.15 * a * np.stack([np.cos(angle), np.sin(angle)], axis=1)
    x = np.concatenate([sites, partner % 1.0])
    m = gridding.gridding_metrics(x, 1.0 / len(x), **BOX)
    assert m["pair_fraction"] == 1.0
    assert m["mean_q"] == pytest.approx(0.15 * math.sqrt(2), rel=1e-6)

    # A quarter of the sites paired: both the pair fraction and the spread are large.
    some = rng.random(len(sites)) < 0.25
    x = np.concatenate([sites, partner[some] % 1.0])
    m = gridding.gridding_metrics(x, 1.0 / len(x), **BOX)
    expected = 2 * some.sum() / len(x)
    assert m["pair_fraction"] == pytest.approx(expected)
    assert 0.3 < m["pair_fraction"] < 0.5
    assert m["cv"] > 0.5


def test_random_points_lie_between_lattice_and_pairs():
    rng = np.random.default_rng(1)
    x = rng.random((2500, 2))
    m = gridding.gridding_metrics(x, 1.0 / len(x), **BOX)
    # Poisson points in 2D: q = d_nn sqrt(n) is Rayleigh with mean 1/2, cv sqrt(4/pi - 1) = 0.523,
    # P(q < 0.5) = 1 - exp(-pi/4) = 0.544.
    assert m["mean_q"] == pytest.approx(0.5, abs=0.03)
    assert m["cv"] == pytest.approx(math.sqrt(4 / math.pi - 1), abs=0.05)
    assert m["pair_fraction"] == pytest.approx(1 - math.exp(-math.pi / 4), abs=0.04)
    # Slightly jittered lattice: small but non-zero spread, no pairs.
    jittered = (square_lattice(40) + 0.05 / 40 * rng.standard_normal((1600, 2))) % 1.0
    j = gridding.gridding_metrics(jittered, 1.0 / 1600, **BOX)
    assert 0.0 < j["cv"] < 0.15 and j["pair_fraction"] == 0.0


def test_mask_and_per_particle_volumes():
    x = square_lattice(16)
    vol = np.full(len(x), 1.0 / len(x))
    vol[:10] *= 4.0  # spacing twice as large: q = 0.5 there
    mask = np.zeros(len(x), dtype=bool)
    mask[:10] = True
    m = gridding.gridding_metrics(x, vol, **BOX, mask=mask)
    assert m["count"] == 10
    assert m["mean_q"] == pytest.approx(0.5)
    assert m["pair_fraction"] == 0.0  # q < 0.5 is strict
    with pytest.raises(ValueError):
        gridding.gridding_metrics(x, 0.0, **BOX)
    with pytest.raises(ValueError):
        gridding.nearest_neighbour_distances(x[:1], **BOX)
