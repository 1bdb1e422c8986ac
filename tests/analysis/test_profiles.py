"""Tests for the Gresho-Chan vortex, Noh implosion and Kelvin-Helmholtz reference profiles."""

import math

import numpy as np
import pytest

from warp_sph.analysis.profiles import (
    fit_growth_rate,
    gresho_azimuthal_velocity,
    gresho_pressure,
    gresho_pressure_profile,
    gresho_velocity,
    kh_mode_amplitude,
    noh_shock_speed,
    noh_solution,
    shear_flow_fluctuation_energy,
)

SIGMA = {1: 2.0, 2: 2.0 * math.pi, 3: 4.0 * math.pi}


# ---------------------------------------------------------------------------- Gresho-Chan vortex
@pytest.mark.parametrize("r", [0.02, 0.07, 0.13, 0.19, 0.21, 0.26, 0.33, 0.39, 0.41, 0.5, 0.6])
def test_gresho_pressure_gradient_balances_centripetal_acceleration(r):
    h = 1e-6
    dpdr = (gresho_pressure_profile(r + h) - gresho_pressure_profile(r - h)) / (2.0 * h)
    vphi = gresho_azimuthal_velocity(r)
    assert dpdr == pytest.approx(1.0 * vphi**2 / r, rel=1e-7, abs=1e-8)


@pytest.mark.parametrize("edge", [0.2, 0.4])
def test_gresho_profiles_continuous(edge):
    eps = 1e-12
    for fn in (gresho_azimuthal_velocity, gresho_pressure_profile):
        assert fn(edge - eps) == pytest.approx(fn(edge + eps), abs=1e-10)
    assert gresho_azimuthal_velocity(0.2) == pytest.approx(1.0)
    assert gresho_pressure_profile(0.2) == pytest.approx(5.5)
    assert gresho_pressure_profile(0.4) == pytest.approx(3.0 + 4.0 * math.log(2.0))
    assert gresho_azimuthal_velocity(0.4) == pytest.approx(0.0, abs=1e-15)


def test_gresho_velocity_field_is_azimuthal_and_periodic():
    rng = np.random.default_rng(3)
    pos = rng.random((500, 2))
    centre = (0.3, 0.6)
    v = gresho_velocity(pos, centre)
    d = pos - np.array(centre)
    d -= np.round(d)
    r = np.hypot(d[:, 0], d[:, 1])
    np.testing.assert_allclose(np.sum(v * d, axis=1), 0.0, atol=1e-14)  # no radial component
    np.testing.assert_allclose(np.hypot(v[:, 0], v[:, 1]), gresho_azimuthal_velocity(r), rtol=1e-13, atol=1e-15)
    assert np.all(d[:, 0] * v[:, 1] - d[:, 1] * v[:, 0] >= 0.0)  # anticlockwise
    np.testing.assert_allclose(gresho_pressure(pos, centre), gresho_pressure_profile(r), rtol=1e-14)
    # periodic images give the same field
    np.testing.assert_allclose(gresho_velocity(pos + 1.0, centre), v, atol=1e-12)
    assert np.all(gresho_velocity(np.array([[0.3, 0.6]]), centre) == 0.0)
    np.testing.assert_allclose(gresho_pressure(np.array([[0.5, 0.5]])), [5.0])


# ---------------------------------------------------------------------------- Noh
@pytest.mark.parametrize("dimension, jump", [(1, 4.0), (2, 16.0), (3, 64.0)])
def test_noh_jump_densities_and_shock_position(dimension, jump):
    t = 0.6
    assert noh_shock_speed() == pytest.approx(1.0 / 3.0)
    r_s = t / 3.0
    rho, u, p = noh_solution(np.array([0.0, 0.5 * r_s, r_s * (1 - 1e-12), r_s * (1 + 1e-12), 1.0]), t, dimension)
    np.testing.assert_allclose(rho[:3], jump)
    np.testing.assert_allclose(u[:3], 0.0)
    np.testing.assert_allclose(p[:3], jump / 3.0)  # (gamma - 1) rho |u0|^2 / 2
    # pre-shock: compressed by the convergent flow, cold, still falling in
    assert rho[3] == pytest.approx(4.0 ** (dimension - 1), rel=1e-9)
    assert rho[4] == pytest.approx((1.0 + t) ** (dimension - 1))
    np.testing.assert_array_equal(u[3:], -1.0)
    np.testing.assert_array_equal(p[3:], 0.0)


@pytest.mark.parametrize("dimension", [1, 2, 3])
@pytest.mark.parametrize("gamma", [5.0 / 3.0, 1.4])
def test_noh_mass_conservation(dimension, gamma):
    t, r_out = 0.8, 1.3
    r = np.linspace(0.0, r_out, 400001)
    rho, _, _ = noh_solution(r, t, dimension, gamma)
    integrand = rho * SIGMA[dimension] * r ** (dimension - 1)
    mass = np.sum(0.5 * (integrand[1:] + integrand[:-1]) * np.diff(r))
    swept = SIGMA[dimension] * (r_out + t) ** dimension / dimension  # rho0 = 1, |u0| = 1
    assert mass == pytest.approx(swept, rel=1e-4)


def test_noh_parameters_and_errors():
    rho, u, p = noh_solution(2.0, 1.0, 3, density=2.0, speed=3.0)
    assert rho == pytest.approx(2.0 * 2.5**2) and u == -3.0 and p == 0.0
    rho, u, p = noh_solution(0.0, 1.0, 2, gamma=1.4, density=2.0, speed=3.0)
    assert rho == pytest.approx(2.0 * 36.0) and u == 0.0 and p == pytest.approx(0.2 * 72.0 * 9.0)
    assert noh_solution(0.0, 0.0, 3)[0] == 1.0
    for kwargs, word in [
        (dict(dimension=4), "dimension"),
        (dict(dimension=3, gamma=1.0), "gamma"),
        (dict(dimension=3, speed=0.0), "speed"),
        (dict(dimension=3, density=0.0), "density"),
    ]:
        with pytest.raises(ValueError, match=word):
            noh_solution([0.1], 1.0, **kwargs)
    with pytest.raises(ValueError, match="t must"):
        noh_solution([0.1], -1.0, 3)
    with pytest.raises(ValueError, match="r must"):
        noh_solution([-0.1], 1.0, 3)


# ---------------------------------------------------------------------------- Kelvin-Helmholtz
def lattice(n=64):
    x = (np.arange(n) + 0.5) / n
    xx, yy = np.meshgrid(x, x, indexing="ij")
    pos = np.stack([xx.ravel(), yy.ravel()], axis=1)
    return pos, np.full(pos.shape[0], 1.0 / pos.shape[0])


def test_kh_amplitude_of_seeded_mode():
    pos, vol = lattice()
    amp = 0.01
    m = kh_mode_amplitude(pos, amp * np.sin(4.0 * math.pi * pos[:, 0]), vol)
    # a uniform lattice averages sin^2 exactly: tolerance is rounding only
    assert m == pytest.approx(amp, rel=1e-10)


@pytest.mark.parametrize("phase", [0.0, 0.1, 0.37, 1.3])
def test_kh_amplitude_phase_invariant(phase):
    pos, vol = lattice()
    m = kh_mode_amplitude(pos, 0.02 * np.sin(4.0 * math.pi * (pos[:, 0] + phase)), vol)
    assert m == pytest.approx(0.02, rel=1e-10)


def test_kh_amplitude_zero_for_other_fields():
    pos, vol = lattice()
    assert kh_mode_amplitude(pos, np.zeros(pos.shape[0]), vol) == 0.0
    assert kh_mode_amplitude(pos, 0.05 * np.sin(2.0 * math.pi * pos[:, 0]), vol) < 1e-15
    assert kh_mode_amplitude(pos, np.full(pos.shape[0], 0.05), vol) < 1e-15


def test_fluctuation_energy_is_the_motion_about_the_mean_shear_flow():
    rng = np.random.default_rng(3)
    pos = rng.random((20000, 2))
    m = np.full(20000, 1.0 / 20000)
    v = np.zeros((20000, 2))
    v[:, 0] = np.where(pos[:, 1] < 0.5, 0.5, -0.5)  # the shear flow itself: no fluctuation
    assert shear_flow_fluctuation_energy(pos, v, m, bins=32) < 1e-28
    v[:, 1] = 0.1 * np.sin(4.0 * math.pi * pos[:, 0])  # a KH mode: energy m v^2 / 2 averaged, 0.1^2 / 4
    assert shear_flow_fluctuation_energy(pos, v, m, bins=32) == pytest.approx(0.0025, rel=0.03)
    v[:, 1] += 0.2  # a uniform drift is mean flow, not fluctuation
    assert shear_flow_fluctuation_energy(pos, v, m, bins=32) == pytest.approx(0.0025, rel=0.03)
    with pytest.raises(ValueError, match="bins"):
        shear_flow_fluctuation_energy(pos, v, m, bins=0)
    with pytest.raises(ValueError, match="masses"):
        shear_flow_fluctuation_energy(pos, v, m[:10], bins=4)


def test_kh_amplitude_other_wavenumber_and_irregular_particles():
    pos, vol = lattice()
    vy = 0.03 * np.cos(6.0 * math.pi * pos[:, 0])
    assert kh_mode_amplitude(pos, vy, vol, wavenumber=3) == pytest.approx(0.03, rel=1e-10)
    assert kh_mode_amplitude(pos, vy, vol, wavenumber=2) < 1e-15
    # random particle positions: Monte-Carlo estimate, ~1/sqrt(N) accuracy
    rng = np.random.default_rng(1)
    p = rng.random((40000, 2))
    m = kh_mode_amplitude(p, 0.01 * np.sin(4.0 * math.pi * p[:, 0]), np.full(40000, 1.0 / 40000))
    assert m == pytest.approx(0.01, rel=0.05)


def test_kh_amplitude_errors():
    pos, vol = lattice(8)
    with pytest.raises(ValueError, match="vy"):
        kh_mode_amplitude(pos, np.zeros(3), vol)
    with pytest.raises(ValueError, match="volumes"):
        kh_mode_amplitude(pos, np.zeros(len(vol)), vol[:-1])
    with pytest.raises(ValueError, match="positions"):
        kh_mode_amplitude(pos[:, :1], np.zeros(len(vol)), vol)


def test_fit_growth_rate_recovers_exponential():
    t = np.linspace(0.0, 3.0, 61)
    rate = 1.7
    m = 1e-3 * np.exp(rate * t)
    m[t > 2.0] = m[t <= 2.0][-1]  # saturation outside the window
    assert fit_growth_rate(t, m, 0.2, 2.0) == pytest.approx(rate, rel=1e-12)
    noisy = 1e-3 * np.exp(rate * t) * (1.0 + 0.01 * np.sin(37.0 * t))
    assert fit_growth_rate(t, noisy, 0.0, 3.0) == pytest.approx(rate, rel=1e-2)
    with pytest.raises(ValueError, match="at least 2"):
        fit_growth_rate(t, m, 10.0, 11.0)
    with pytest.raises(ValueError, match="amplitudes"):
        fit_growth_rate(t, -m, 0.0, 1.0)
    with pytest.raises(ValueError, match="t_max"):
        fit_growth_rate(t, m, 1.0, 0.5)
