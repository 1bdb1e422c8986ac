"""Gravity (warp_sph/physics/gravity/): direct-summation self-gravity, external fields, energy, dt."""

import math

import numpy as np
import pytest

from warp_sph.physics.gravity import solver as gravity_solver
from warp_sph.physics.gravity import GravityConfig
from warp_sph.simulation import Simulation


def _sim(positions, velocities, masses, box, gravity, entropy=0.0, h=0.01, **options):
    d = positions.shape[1]
    return Simulation.from_arrays(
        positions, velocities, masses, entropy, h, box_lower=[-box] * d, box_upper=[box] * d,
        periodic=[False] * d, precision="float64", device="cpu", gravity=gravity, **options,
    )


def _angular_momentum(sim):
    x, v, m = sim.get("position"), sim.get("velocity"), sim.get("mass")
    return float(np.sum(m * (x[:, 0] * v[:, 1] - x[:, 1] * v[:, 0])))


def test_two_body_circular_orbit_conserves_energy_and_angular_momentum():
    # Equal masses 1/2, separation a = 1, G = 1: relative speed sqrt(G M / a) = 1, period 2 pi.
    positions = np.array([[-0.5, 0.0], [0.5, 0.0]])
    velocities = np.array([[0.0, -0.5], [0.0, 0.5]])
    sim = _sim(positions, velocities, [0.5, 0.5], 2.0, GravityConfig(self_gravity=True, softening=1e-3))
    period = 2.0 * math.pi * math.sqrt(1.0**3 / (1.0 * 1.0))
    e0 = sim.totals()
    assert e0["potential_energy"] == pytest.approx(-0.25 / math.sqrt(1.0 + 1e-6), rel=1e-12)
    l0 = _angular_momentum(sim)
    max_energy_error = 0.0
    for k in range(1, 11):
        sim.advance_to(k * period)
        e = sim.totals()
        max_energy_error = max(max_energy_error, abs(e["total_energy"] / e0["total_energy"] - 1.0))
        assert abs(_angular_momentum(sim) - l0) < 1e-10 * abs(l0)
    assert max_energy_error < 1e-4
    # After 10 analytic periods the pair is back where it started: the period matches 2 pi sqrt(a^3 / GM).
    x = sim.get("position")
    phase = math.atan2(x[1, 1] - x[0, 1], x[1, 0] - x[0, 0])
    assert abs(phase) / (10 * 2.0 * math.pi) < 1e-4
    assert np.linalg.norm(x[1] - x[0]) == pytest.approx(1.0, abs=1e-6)
    # The gravity criterion set the step (no pressure, no neighbours): dt = C sqrt(eps / |a|).
    assert sim.step_count == pytest.approx(10 * period / (0.3 * math.sqrt(1e-3 / 0.5)), rel=0.01)


def _lattice_sphere(radius, per_axis):
    axis = (np.arange(per_axis) + 0.5) / per_axis * 2.0 - 1.0
    grid = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), -1).reshape(-1, 3) * radius
    return grid[np.linalg.norm(grid, axis=1) < radius]


@pytest.mark.parametrize("softening_kind", ["plummer", "kernel"])
def test_uniform_sphere_potential_and_acceleration(softening_kind):
    radius, total = 1.0, 1.0
    inside = _lattice_sphere(radius, 16)  # ~2200 particles, spacing 0.125 >> softening
    count = len(inside)
    probes = np.array([[1.5, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, -3.0], [1.2, 1.2, 0.0]])
    positions = np.vstack([inside, probes])
    masses = np.r_[np.full(count, total / count), np.full(len(probes), 1e-12)]
    sim = _sim(positions, np.zeros_like(positions), masses, 4.0,
               GravityConfig(self_gravity=True, softening=0.01, softening_kind=softening_kind))
    phi = sim.get("gravity_potential")
    a = sim.get("acceleration")
    r = np.linalg.norm(positions, axis=1)
    phi_exact = np.where(r < radius, -total * (3 * radius**2 - r**2) / (2 * radius**3), -total / r)
    a_r = np.sum(a * positions, axis=1) / r
    a_exact = np.where(r < radius, -total * r / radius**3, -total / r**2)
    interior = (r < 0.8 * radius) & (np.arange(len(r)) < count)
    assert np.max(np.abs(phi / phi_exact - 1.0)[interior]) < 0.02
    assert np.max(np.abs(a_r / a_exact - 1.0)[interior & (r > 0.2)]) < 0.03
    assert np.max(np.abs(phi / phi_exact - 1.0)[count:]) < 1e-3
    assert np.max(np.abs(a_r / a_exact - 1.0)[count:]) < 3e-3
    assert sim.totals()["potential_energy"] == pytest.approx(-0.6, rel=0.02)


def test_plummer_sphere_potential():
    rng = np.random.default_rng(7)
    count, total, b = 2000, 1.0, 1.0
    u = rng.uniform(0.0, 1.0, count)
    r = b / np.sqrt(u ** (-2.0 / 3.0) - 1.0)
    direction = rng.normal(size=(count, 3))
    positions = direction / np.linalg.norm(direction, axis=1)[:, None] * r[:, None]
    sim = _sim(positions, np.zeros_like(positions), np.full(count, total / count), 20.0,
               GravityConfig(self_gravity=True, softening=0.05), h=0.05)
    phi = sim.get("gravity_potential")
    phi_exact = -total / np.sqrt(r**2 + b**2)
    core = r < 3.0 * b
    error = np.abs(phi / phi_exact - 1.0)[core]
    # Sampling noise of N = 2000 (~1/sqrt(N) in the enclosed mass) dominates; measured 4.9 % max, 1.0 % median.
    assert np.max(error) < 0.06
    assert np.percentile(error, 95) < 0.03
    assert np.median(error) < 0.015


def _kernel_softened_probes(distances, h):
    """Potential and radial acceleration of test particles (mass 1e-15) at `distances` from a unit mass."""
    angles = np.linspace(0.0, 2.0 * math.pi, len(distances), endpoint=False)
    probes = np.stack([distances * np.cos(angles), distances * np.sin(angles), np.zeros(len(distances))], axis=1)
    positions = np.vstack([np.zeros((1, 3)), probes])
    sim = _sim(positions, np.zeros_like(positions), np.r_[1.0, np.full(len(distances), 1e-15)], 1.0,
               GravityConfig(self_gravity=True, softening=h, softening_kind="kernel"), h=0.001)
    phi = sim.get("gravity_potential")[1:]
    a = sim.get("acceleration")[1:]
    radial = np.array([np.dot(a[k], probes[k]) / d if d > 0 else np.linalg.norm(a[k])
                       for k, d in enumerate(distances)])
    return phi, radial


def test_kernel_softening_is_newtonian_beyond_two_h_and_consistent():
    # Price & Monaghan (2007) cubic spline softening with h = softening: phi(0) = -1.4 G m / h.
    h = 0.1
    distances = np.array([0.0, 0.03, 0.07, 0.1, 0.13, 0.17, 0.2, 0.25, 0.4])
    phi, a_r = _kernel_softened_probes(distances, h)
    assert phi[0] == pytest.approx(-1.4 / h, rel=1e-9)
    assert a_r[0] == pytest.approx(0.0, abs=1e-9)
    far = distances >= 2 * h
    np.testing.assert_allclose(phi[far], -1.0 / distances[far], rtol=1e-9)
    np.testing.assert_allclose(a_r[far], -1.0 / distances[far] ** 2, rtol=1e-9)
    # The acceleration is minus the derivative of the potential (central differences).
    eps = 1e-5
    phi_minus, _ = _kernel_softened_probes(distances[1:] - eps, h)
    phi_plus, _ = _kernel_softened_probes(distances[1:] + eps, h)
    np.testing.assert_allclose(a_r[1:], -(phi_plus - phi_minus) / (2 * eps), rtol=1e-6)


def test_uniform_field_accelerates_a_free_particle_exactly():
    x0, v0, g = np.array([[0.1, 0.2]]), np.array([[0.3, 0.5]]), np.array([0.0, -1.0])
    sim = _sim(x0, v0, [1.0], 10.0, GravityConfig(external="uniform", g=(0.0, -1.0), softening=0.01))
    assert sim.state.gravity_potential is not None
    t = 0.7
    sim.advance_to(t)
    assert sim.step_count > 10
    np.testing.assert_allclose(sim.get("position")[0], x0[0] + v0[0] * t + 0.5 * g * t * t, rtol=0, atol=1e-13)
    np.testing.assert_allclose(sim.get("velocity")[0], v0[0] + g * t, rtol=0, atol=1e-13)
    e = sim.totals()
    # E = m v^2 / 2 - m g . x is conserved.
    assert e["potential_energy"] == pytest.approx(-float(np.dot(g, sim.get("position")[0])), rel=1e-12)


def test_point_mass_field_circular_orbit():
    sim = _sim(np.array([[1.0, 0.0]]), np.array([[0.0, 1.0]]), [1e-6], 3.0,
               GravityConfig(external="point_mass", point_mass=1.0, point_position=(0.0, 0.0), softening=1e-4))
    e0 = sim.totals()["total_energy"]
    sim.advance_to(2.0 * math.pi)
    x = sim.get("position")[0]
    assert np.linalg.norm(x) == pytest.approx(1.0, abs=1e-6)
    assert abs(sim.totals()["total_energy"] / e0 - 1.0) < 1e-6


def test_gravity_not_compiled_without_the_table(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("gravity kernel generated without [physics.gravity]")

    monkeypatch.setattr(gravity_solver, "gravity_kernel", refuse)
    monkeypatch.setattr(gravity_solver.GravitySolver, "apply", refuse)
    positions = np.array([[0.0, 0.0], [0.5, 0.0]])
    sim = Simulation.from_arrays(positions, np.zeros_like(positions), [1.0, 1.0], 1.0, 0.3,
                                 box_lower=[-2, -2], box_upper=[2, 2], periodic=[False, False], device="cpu")
    sim.step(2)
    assert sim.state.gravity_potential is None and sim.state.gravity_energy is None
    assert sim.solver.gravity is None and not sim.spec.gravity
    assert "potential_energy" not in sim.totals()
    assert not any("gravity" in term for term in sim.spec.compiled_terms)


def test_periodic_self_gravity_is_refused():
    positions = np.array([[0.25, 0.5], [0.75, 0.5]])
    with pytest.raises(ValueError, match=r"physics\.gravity\.self_gravity"):
        Simulation.from_arrays(positions, np.zeros_like(positions), [1.0, 1.0], 1.0, 0.1, box_lower=[0, 0],
                               box_upper=[1, 1], periodic=[True, False], device="cpu",
                               gravity=GravityConfig(self_gravity=True))


def test_bad_gravity_options_name_their_key():
    positions = np.array([[0.0, 0.0]])
    with pytest.raises(ValueError, match=r"physics\.gravity\.g"):
        _sim(positions, np.zeros_like(positions), [1.0], 1.0, GravityConfig(external="uniform", g=(0.0, 0.0, -1.0)))
    with pytest.raises(ValueError, match=r"'physics\.gravity' = .*: the table enables nothing"):
        _sim(positions, np.zeros_like(positions), [1.0], 1.0, {})
    # The table validates itself wherever it is built, also from Python.
    with pytest.raises(ValueError, match="the table enables nothing"):
        GravityConfig()


def test_gravity_table_in_a_config_enables_the_term():
    from warp_sph.config import load_config

    data = {"scene": {"type": "sedov", "dimension": 2, "resolution": 8}, "time": {"t_end": 0.01},
            "physics": {"gravity": {"external": "uniform", "g": [0.0, -1.0]}}, "run": {"device": "cpu"}}
    assert load_config(data).physics.gravity == GravityConfig(external="uniform", g=(0.0, -1.0))
    sim = Simulation.from_config(data)
    assert sim.spec.gravity and sim.solver.gravity is not None
    assert sim.state.gravity_potential is not None
    data["physics"]["gravity"] = {"self_gravity": True}
    with pytest.raises(ValueError, match=r"physics\.gravity\.self_gravity"):
        Simulation.from_config(data)
