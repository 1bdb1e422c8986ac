"""Tests for the Sedov-Taylor similarity solution (Kamm & Timmes 2007, omega = 0)."""

import math

import numpy as np
import pytest

from warp_sph.analysis.sedov import SedovSolution

SIGMA = {1: 2.0, 2: 2.0 * math.pi, 3: 4.0 * math.pi}
CASES = [(j, g) for j in (1, 2, 3) for g in (1.4, 5.0 / 3.0, 2.0, 3.0)]


def profile(sol, lam, t=1.0):
    """Similarity functions f = u / Rdot, G = rho / rho0, h = p / (rho0 Rdot^2) at lambda = r / R."""
    rho, u, p = sol.sample(np.asarray(lam) * sol.shock_radius(t), t)
    rdot = sol.shock_velocity(t)
    return u / rdot, rho / sol.density, p / (sol.density * rdot**2)


@pytest.mark.parametrize(
    "dimension, gamma, published",
    [(3, 5.0 / 3.0, 1.15167), (3, 1.4, 1.03278), (2, 1.4, 1.00402)],
)
def test_xi0_matches_published(dimension, gamma, published):
    sol = SedovSolution(dimension, gamma)
    assert abs(sol.xi0 - published) <= 1e-4
    assert sol.xi0 == pytest.approx(sol.alpha ** (-1.0 / (dimension + 2)), rel=1e-14)


def test_alpha_matches_kamm_timmes_conventions():
    # Kamm & Timmes (2007) / ExactPack: alpha = 0.851072 (j = 3) and 0.984074 (j = 2) for
    # gamma = 1.4; their planar alpha integrates over one half-space, ours over the whole slab.
    assert SedovSolution(3, 1.4).alpha == pytest.approx(0.851072, rel=1e-6)
    assert SedovSolution(2, 1.4).alpha == pytest.approx(0.984074, rel=1e-6)
    assert 0.5 * SedovSolution(1, 1.4).alpha == pytest.approx(0.53874, rel=1e-4)


@pytest.mark.parametrize("dimension, gamma", CASES)
def test_post_shock_state_is_rankine_hugoniot(dimension, gamma):
    energy, rho0, t = 2.5, 0.7, 0.3
    sol = SedovSolution(dimension, gamma, energy=energy, density=rho0)
    big_r = sol.shock_radius(t)
    rdot = sol.shock_velocity(t)
    assert rdot == pytest.approx(2.0 / (dimension + 2) * big_r / t, rel=1e-14)
    rho, u, p = sol.sample(np.array([big_r, big_r * (1.0 + 1e-12), 2.0 * big_r]), t)
    assert rho[0] == pytest.approx(rho0 * (gamma + 1.0) / (gamma - 1.0), rel=1e-12)
    assert u[0] == pytest.approx(2.0 / (gamma + 1.0) * rdot, rel=1e-12)
    assert p[0] == pytest.approx(2.0 / (gamma + 1.0) * rho0 * rdot**2, rel=1e-12)
    np.testing.assert_array_equal(rho[1:], rho0)
    np.testing.assert_array_equal(u[1:], 0.0)
    np.testing.assert_array_equal(p[1:], 0.0)


@pytest.mark.parametrize("dimension, gamma", CASES + [(3, 1.05), (3, 10.0)])
def test_energy_integral_of_sampled_profile_equals_energy(dimension, gamma):
    energy, rho0, t = 3.0, 2.0, 0.7
    sol = SedovSolution(dimension, gamma, energy=energy, density=rho0)
    r = np.linspace(0.0, sol.shock_radius(t), 40001)
    rho, u, p = sol.sample(r, t)
    density = (0.5 * rho * u**2 + p / (gamma - 1.0)) * SIGMA[dimension] * r ** (dimension - 1)
    total = np.sum(0.5 * (density[1:] + density[:-1]) * np.diff(r))
    assert total == pytest.approx(energy, rel=1e-3)
    assert total == pytest.approx(energy, rel=1e-6)  # the solution itself is far more accurate


@pytest.mark.parametrize("dimension, gamma", CASES + [(3, 1.05), (3, 10.0)])
def test_profile_satisfies_similarity_odes(dimension, gamma):
    # continuity, momentum and entropy in lambda (the derivation uses only two of them plus the
    # energy integral, so the momentum equation is an independent check), by central differences.
    sol = SedovSolution(dimension, gamma)
    j, delta = dimension, 2.0 / (dimension + 2)
    lam = np.linspace(max(0.1, 1.1 * sol.vacuum_radius_fraction), 0.98, 30)
    e = 1e-5
    f, g, h = profile(sol, lam)
    fp, gp, hp = profile(sol, lam + e)
    fm, gm, hm = profile(sol, lam - e)
    df, dg, dh = (fp - fm) / (2 * e), (gp - gm) / (2 * e), (hp - hm) / (2 * e)
    continuity = ((f - lam) * dg + g * (df + (j - 1) * f / lam)) / g.max()
    momentum = (g * ((delta - 1.0) / delta * f + (f - lam) * df) + dh) / np.abs(dh).max()
    entropy = (2.0 * (delta - 1.0) / delta + (f - lam) * (dh / h - gamma * dg / g)) * g / g.max()
    for residual in (continuity, momentum, entropy):
        assert np.max(np.abs(residual)) < 1e-5


def test_density_vanishes_at_centre_spherical_five_thirds():
    sol = SedovSolution(3, 5.0 / 3.0)
    big_r = sol.shock_radius(1.0)
    rho, u, p = sol.sample(np.array([0.0, 1e-3, 1e-2, 0.1, 0.5]) * big_r, 1.0)
    assert rho[0] == 0.0 and u[0] == 0.0
    # rho ~ lambda^(j / (gamma - 1)) = lambda^4.5 near the centre
    assert rho[1] < 1e-12 and rho[2] < 1e-8
    assert np.all(np.diff(rho) > 0.0)
    # finite, nearly uniform central pressure
    assert p[0] > 0.0 and p[1] == pytest.approx(p[0], rel=1e-6)
    assert np.log(rho[2] / rho[3]) / np.log(0.1) == pytest.approx(4.5, rel=0.05)


@pytest.mark.parametrize("dimension", [1, 2, 3])
def test_shock_radius_scaling(dimension):
    sol = SedovSolution(dimension, 1.4, energy=2.0, density=3.0)
    exponent = 2.0 / (dimension + 2)
    assert sol.shock_radius(8.0) / sol.shock_radius(1.0) == pytest.approx(8.0**exponent, rel=1e-14)
    assert sol.shock_radius(1.0) == pytest.approx(sol.xi0 * (2.0 / 3.0) ** (1.0 / (dimension + 2)), rel=1e-14)
    assert sol.shock_radius(0.0) == 0.0


def test_planar_shock_radius_scales_as_t_two_thirds():
    sol = SedovSolution(1, 5.0 / 3.0)
    t = np.array([0.1, 0.5, 1.0, 4.0])
    radii = np.array([sol.shock_radius(ti) for ti in t])
    slope = np.polyfit(np.log(t), np.log(radii), 1)[0]
    assert slope == pytest.approx(2.0 / 3.0, rel=1e-12)


def test_profiles_are_self_similar():
    sol = SedovSolution(2, 1.4)
    lam = np.linspace(0.05, 1.0, 17)
    a = profile(sol, lam, t=0.2)
    b = profile(sol, lam, t=5.0)
    for x, y in zip(a, b):
        np.testing.assert_allclose(x, y, rtol=1e-10)


def test_alpha_continuous_through_gamma_two_and_seven():
    # gamma = 2 (any j) and gamma = 7 (j = 3) are special cases of the Kamm-Timmes closed forms.
    for j, g0 in [(1, 2.0), (2, 2.0), (3, 2.0), (3, 7.0)]:
        a = [SedovSolution(j, g).alpha for g in (g0 - 1e-3, g0, g0 + 1e-3)]
        assert a[1] == pytest.approx(0.5 * (a[0] + a[2]), rel=1e-5)


def test_vacuum_regime_for_large_gamma_spherical():
    sol = SedovSolution(3, 10.0)
    assert sol.regime == "vacuum"
    lam_v = sol.vacuum_radius_fraction
    assert 0.0 < lam_v < 1.0
    big_r = sol.shock_radius(1.0)
    rho, u, p = sol.sample(np.array([0.5 * lam_v, 0.999 * lam_v, 1.001 * lam_v, (1 + 1e-8) * lam_v]) * big_r, 1.0)
    assert rho[0] == 0.0 and p[0] == 0.0 and rho[1] == 0.0
    assert 0.0 < rho[2] < 0.2 and 0.0 < rho[3] < rho[2]
    # the gas edge moves with the self-similar vacuum boundary, delta r / t = 0.4 r / t
    assert u[0] == pytest.approx(0.4 * 0.5 * lam_v * big_r, rel=1e-14)
    assert u[3] == pytest.approx(0.4 * lam_v * big_r, rel=1e-6)
    assert SedovSolution(3, 5.0 / 3.0).regime == "standard"
    assert SedovSolution(3, 7.0).regime == "singular"


def test_sample_shapes_and_outside():
    sol = SedovSolution(3, 1.4)
    r = np.linspace(0.0, 2.0, 12).reshape(3, 4)
    rho, u, p = sol.sample(r, 1.0)
    assert rho.shape == u.shape == p.shape == (3, 4)
    assert np.all(np.isfinite(rho)) and np.all(np.isfinite(u)) and np.all(np.isfinite(p))


@pytest.mark.parametrize(
    "kwargs, word",
    [
        (dict(dimension=4, gamma=1.4), "dimension"),
        (dict(dimension=True, gamma=1.4), "dimension"),
        (dict(dimension=3, gamma=1.0), "gamma"),
        (dict(dimension=3, gamma=float("nan")), "gamma"),
        (dict(dimension=3, gamma=1.4, energy=0.0), "energy"),
        (dict(dimension=3, gamma=1.4, density=-1.0), "density"),
    ],
)
def test_invalid_parameters(kwargs, word):
    with pytest.raises(ValueError, match=word):
        SedovSolution(**kwargs)


def test_invalid_sample_arguments():
    sol = SedovSolution(3, 1.4)
    with pytest.raises(ValueError, match="t must"):
        sol.sample([0.1], 0.0)
    with pytest.raises(ValueError, match="r must"):
        sol.sample([-0.1], 1.0)
    with pytest.raises(ValueError, match="t must"):
        sol.shock_radius(-1.0)
