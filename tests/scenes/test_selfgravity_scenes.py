"""Self-gravitating scenes (scenes/evrard.py, scenes/polytrope.py, analysis/self_gravity.py): the
analytic pieces on their own, the initial conditions, a short Evrard collapse and a polytrope that
must stay in equilibrium (and a perturbed one that must not)."""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from warp_sph.analysis.self_gravity import (
    LaneEmden1,
    energy_extrema,
    energy_history,
    evrard_density,
    evrard_enclosed_mass,
    evrard_potential_energy,
    evrard_reference_1d,
    polytrope_density_error,
)
from warp_sph.config import load_config
from warp_sph.scenes import build_scene
from warp_sph.scenes._sphere import enclosed_fraction, lattice_ball
from warp_sph.schema import ConfigError
from warp_sph.simulation import Simulation

CONFIGS = Path(__file__).resolve().parents[2] / "configs"
EVRARD = CONFIGS / "evrard.toml"
POLYTROPE = CONFIGS / "polytrope.toml"


def _pairwise_potential_energy(x, m, G=1.0):
    """Unsoftened -G sum_{i<j} m_i m_j / r_ij (numpy, blocks of rows)."""
    total = 0.0
    for start in range(0, len(x), 512):
        d = np.linalg.norm(x[start:start + 512, None, :] - x[None, :, :], axis=-1)
        with np.errstate(divide="ignore"):
            inv = np.where(d > 0.0, 1.0 / d, 0.0)
        total += float(m[start:start + 512] @ inv @ m)
    return -0.5 * G * total


# ------------------------------------------------------------------------------ analytic pieces
@pytest.mark.parametrize("mass, radius, G", [(1.0, 1.0, 1.0), (2.0, 0.5, 3.0)])
def test_lane_emden_profile_integrates_to_its_mass_and_is_in_hydrostatic_equilibrium(mass, radius, G):
    p = LaneEmden1(mass, radius, G)
    r = np.linspace(0.0, radius, 20001)
    integrand = 4.0 * math.pi * r**2 * p.density(r)
    assert np.trapezoid(integrand, r) == pytest.approx(mass, rel=1e-7)
    assert float(p.enclosed_mass(radius)) == pytest.approx(mass, rel=1e-12)
    assert p.central_density == pytest.approx(math.pi**2 / 3.0 * p.mean_density, rel=1e-12)
    assert float(p.density(radius)) == 0.0 and float(p.density(0.0)) == pytest.approx(p.central_density)
    # dP/dr = -G M(r) rho / r^2 with P = K rho^2 (central differences).
    s = np.array([0.1, 0.3, 0.5, 0.7, 0.9]) * radius
    step = 1e-6 * radius
    dp_dr = (p.pressure(s + step) - p.pressure(s - step)) / (2.0 * step)
    np.testing.assert_allclose(dp_dr, -G * p.enclosed_mass(s) * p.density(s) / s**2, rtol=1e-6)
    q = np.array([0.0, 1e-6, 0.1, 0.5, 0.9, 1.0])
    np.testing.assert_allclose(p.enclosed_mass(p.radius_of_mass_fraction(q)), q * mass, rtol=1e-10, atol=1e-14)


def test_evrard_profile_and_analytic_potential_energy():
    r = np.linspace(1e-4, 1.0, 200001)
    density = evrard_density(r, 2.0, 3.0 * 1.0)
    assert np.trapezoid(4 * math.pi * r**2 * density, r) == pytest.approx(2.0 * (1.0 / 3.0) ** 2, rel=1e-6)
    np.testing.assert_allclose(evrard_enclosed_mass(r, 2.0, 3.0), 2.0 * (r / 3.0) ** 2)
    # W = -int G M(r) dM / r by quadrature against the closed form -(2/3) G M^2 / R.
    radius, mass, G = 3.0, 2.0, 0.5
    r = np.linspace(1e-6, radius, 200001)
    dm = 4 * math.pi * r**2 * evrard_density(r, mass, radius)
    w = -np.trapezoid(G * evrard_enclosed_mass(r, mass, radius) * dm / r, r)
    assert w == pytest.approx(evrard_potential_energy(mass, radius, G), rel=5e-5)
    assert evrard_potential_energy() == pytest.approx(-2.0 / 3.0)


def test_lattice_ball_has_no_particle_at_the_centre_and_shells_share_their_fraction():
    for resolution in (7, 8):
        points = lattice_ball(resolution)
        assert np.linalg.norm(points, axis=1).min() > 0.5 / resolution
        q = enclosed_fraction(points)
        r = np.round(np.linalg.norm(points, axis=1), 12)
        for radius in np.unique(r)[:5]:
            assert np.ptp(q[r == radius]) == 0.0
        assert 0.0 < q.min() and q.max() < 1.0


# ------------------------------------------------------------------------------ initial conditions
def test_evrard_initial_condition_follows_m_of_r_and_has_the_analytic_potential_energy():
    config = load_config(EVRARD, overrides=["scene.resolution=16", "scene.mass=2.0", "scene.radius=3.0"])
    initial = build_scene(config).initial_conditions
    x, m = initial.positions, initial.masses
    count = len(x)
    assert count == 2144 and np.ptp(m) == 0.0 and m.sum() == pytest.approx(2.0)
    assert np.all(initial.velocities == 0.0)
    r = np.linalg.norm(x, axis=1)
    assert r.max() < 3.0
    assert np.linalg.norm(np.mean(x, axis=0)) < 1e-3
    probes = np.linspace(0.03, 2.97, 99)
    enclosed = np.array([m[r < s].sum() for s in probes])
    # M(r) = M (r/R)^2 to within a particle mass or so (measured 0.76 m at most).
    assert np.max(np.abs(enclosed - 2.0 * (probes / 3.0) ** 2)) < 1.5 * m[0]
    # The discrete, unsoftened potential energy approaches -(2/3) G M^2 / R (measured -0.80 % at N = 2144).
    w = _pairwise_potential_energy(x, m)
    assert w / evrard_potential_energy(2.0, 3.0) - 1.0 == pytest.approx(-0.008, abs=0.004)
    # u = 0.05 G M / R everywhere (set through the SPH density at t = 0).
    np.testing.assert_allclose(initial.internal_energies, 0.05 * 2.0 / 3.0)


def test_polytrope_initial_condition_follows_the_lane_emden_mass_profile():
    initial = build_scene(load_config(POLYTROPE, overrides=["scene.resolution=16"])).initial_conditions
    p = LaneEmden1()
    r = np.linalg.norm(initial.positions, axis=1)
    m = initial.masses
    probes = np.linspace(0.03, 0.97, 95)
    enclosed = np.array([m[r < s].sum() for s in probes])
    assert np.max(np.abs(enclosed - p.enclosed_mass(probes))) < 1.5 * m[0]  # measured 0.49 m
    np.testing.assert_allclose(initial.entropies, p.K)
    # Unsoftened pair sum against W = -(3/4) G M^2 / R: measured -0.78 % at N = 2144.
    assert _pairwise_potential_energy(initial.positions, m) / p.potential_energy - 1.0 == pytest.approx(-0.008,
                                                                                                      abs=0.004)


def test_scenes_refuse_configs_without_self_gravity_or_with_the_wrong_gamma():
    with pytest.raises(ConfigError, match=r"physics\.gravity\.self_gravity.*'evrard' needs"):
        build_scene(load_config(EVRARD, overrides=["physics.gravity.self_gravity=false",
                                                   "physics.gravity.external=uniform",
                                                   "physics.gravity.g=[0.0, 0.0, -1.0]"]))
    with pytest.raises(ConfigError, match=r"eos\.gamma.*must be 2"):
        build_scene(load_config(POLYTROPE, overrides=["eos.gamma=1.6666666666666667"]))


# ------------------------------------------------------------------------------ runs
@pytest.mark.slow
def test_short_evrard_collapse_conserves_energy_and_releases_potential_energy():
    sim = Simulation.from_config(EVRARD, overrides=["scene.resolution=12", "time.t_end=0.8"], device="cpu")
    assert sim.state.particle_count == 899
    start = sim.totals()
    # E_th(0) = M u exactly: the entropies were set from the SPH density.
    assert start["thermal_energy"] == pytest.approx(0.05, rel=1e-10)
    np.testing.assert_allclose(sim.get("internal_energy"), 0.05, rtol=1e-10)
    assert start["potential_energy"] / (-2.0 / 3.0) - 1.0 == pytest.approx(-0.015, abs=0.005)
    history = energy_history(sim, np.arange(0.0, 0.801, 0.1))
    drift = energy_extrema(history)["energy_drift_max"]
    # Leapfrog, cfl 0.2, grad-h SPH, exact softened gravity: measured 6.4e-4 to t = 0.8.
    assert drift < 3e-3
    w = history["potential"]
    assert np.all(np.diff(w) < 0.0)
    assert w[-1] < w[0] - 0.35  # measured -1.147 against -0.657
    assert history["kinetic"][-1] > 0.15 and history["thermal"][-1] > 0.2
    for axis in "xyz":
        assert abs(sim.totals()[f"momentum_{axis}"]) < 1e-10


def _polytrope_errors(sim, profile, times, bins=5):
    errors = []
    for t in times:
        if t > sim.time:
            sim.advance_to(t)
        r = np.linalg.norm(sim.get("position"), axis=1)
        errors.append(polytrope_density_error(r, sim.get("density"), profile, bins)[0])
    return np.array(errors)


@pytest.mark.slow
def test_polytrope_stays_near_equilibrium_and_a_cooled_one_does_not():
    p = LaneEmden1()
    times = np.array([0.0, 0.5, 1.0, 1.5, 2.0]) * p.dynamical_time
    sim = Simulation.from_config(POLYTROPE, overrides=["scene.resolution=10"], device="cpu")
    errors = _polytrope_errors(sim, p, times)
    # N = 527, no damping: the binned error stays near its t = 0 value, which is the kernel smoothing
    # of the start (measured 0.048 at t = 0; 0.018-0.082 sampled every t_dyn / 4 up to 2 t_dyn).
    assert errors[0] < 0.06 and errors.max() < 0.1
    r = np.linalg.norm(sim.get("position"), axis=1)
    assert np.mean(r > p.radius) < 0.01
    e = sim.totals()
    assert e["kinetic_energy"] < 5e-3 * abs(e["potential_energy"])  # measured 1.7e-3

    # The same star with 30 % less entropy is out of equilibrium: it contracts and rings, and the
    # same measure must see it (measured 0.52 at t_dyn / 2).
    scene = build_scene(load_config(POLYTROPE, overrides=["scene.resolution=10"]))
    cold = dataclasses.replace(scene.initial_conditions, entropies=0.7 * scene.initial_conditions.entropies)
    perturbed = Simulation(cold, scene.config, device="cpu")
    assert _polytrope_errors(perturbed, p, times).max() > 0.2


def test_evrard_reference_1d_conserves_energy_and_matches_its_converged_values():
    history = evrard_reference_1d(400, t_end=1.2, sample_interval=0.05)
    extrema = energy_extrema(history)
    assert history["total"][0] == pytest.approx(-2.0 / 3.0 + 0.05, abs=1e-4)
    assert extrema["energy_drift_max"] < 2e-4
    # 800 shells: W_min = -2.536 at t = 1.05 (docstring); 400 shells are within 1 %.
    assert extrema["potential_energy_min"] == pytest.approx(-2.536, rel=0.01)
    assert extrema["potential_energy_min_time"] == pytest.approx(1.05, abs=0.051)
    assert extrema["kinetic_energy_max"] == pytest.approx(0.448, rel=0.02)


def test_internal_energies_are_checked():
    initial = build_scene(load_config(EVRARD, overrides=["scene.resolution=6"])).initial_conditions
    with pytest.raises(ValueError, match=r"internal_energies\[0\] = -1.0: must be finite and >= 0"):
        dataclasses.replace(initial, internal_energies=np.full(initial.particle_count, -1.0))


def test_evrard_and_polytrope_validation_end_to_end(tmp_path):
    import json

    from warp_sph.validation import validate_evrard, validate_polytrope
    from warp_sph.validation.report import format_table, json_ready, write_plots

    evrard = validate_evrard(resolutions=[8], device="cpu", t_end=0.3, interval=0.1, configs_dir=CONFIGS)
    run = evrard["runs"][0]
    assert run["finite"] and run["times"] == pytest.approx([0.0, 0.1, 0.2, 0.3])
    assert run["thermal"][0] == pytest.approx(0.05, rel=1e-10)
    assert run["potential_energy_min_time"] == pytest.approx(0.3) and run["energy_drift_max"] < 1e-2
    assert evrard["reference"]["potential_energy_min"] < run["potential_energy_min"] < -0.66
    polytrope = validate_polytrope(resolutions=[8], device="cpu", t_end=0.5, configs_dir=CONFIGS)
    run = polytrope["runs"][0]
    assert run["finite"] and run["l1_start"] < 0.1 and run["mass_outside"] == 0.0
    for result in (evrard, polytrope):
        assert "W min" in format_table(result) or "L1 rel" in format_table(result)
        json.dumps(json_ready(result))
    assert write_plots([evrard, polytrope], tmp_path, log=lambda m: None)
    assert (tmp_path / "evrard.png").stat().st_size > 0 and (tmp_path / "polytrope.png").stat().st_size > 0
