"""Conservation laws of the SPH scheme: momentum (pairwise antisymmetric forces), energy (inviscid
leapfrog, second order in dt), the entropy inequality with viscosity, and particle identity across
the cell-order sort.

Configurations are shared to keep compiles down: 2D periodic float64 (inviscid leapfrog and viscous
rk2) and 1D periodic float64 viscous rk2.
"""

import numpy as np
import pytest

from warp_sph.simulation import Simulation
from warp_sph.initial_conditions import Domain

GAMMA = 5.0 / 3.0
VISCOSITY = {"model": "monaghan_gingold", "alpha": 1.0, "beta": 2.0}
BOX_2D = Domain((0.0, 0.0), (1.0, 1.0), (True, True))


def _perturbed_lattice(n_side, rng, jitter):
    spacing = 1.0 / n_side
    g = (np.arange(n_side) + 0.5) * spacing
    x = np.stack(np.meshgrid(g, g, indexing="ij"), axis=-1).reshape(-1, 2)
    x += rng.uniform(-jitter, jitter, x.shape) * spacing
    return x, spacing


def _sim_2d(x, v, m, entropy, h, device, viscous, **options):
    return Simulation.from_arrays(
        x, v, m, entropy, h, box_lower=BOX_2D.lower, box_upper=BOX_2D.upper, periodic=BOX_2D.periodic,
        gamma=GAMMA, viscosity=VISCOSITY if viscous else None, precision="float64", device=device, **options,
    )


# --- (a) momentum ---------------------------------------------------------------------------------
@pytest.mark.parametrize("viscous, integrator", [(True, "rk2"), (False, "leapfrog")])
def test_total_momentum_is_conserved(device, viscous, integrator):
    rng = np.random.default_rng(7)
    x, spacing = _perturbed_lattice(14, rng, 0.3)
    n = len(x)
    # Unequal masses, entropies and smoothing lengths: only exact pairwise antisymmetry conserves momentum.
    m = rng.uniform(0.5, 1.5, n) / n
    entropy = rng.uniform(0.6, 1.4, n)
    h = 1.2 * spacing * rng.uniform(0.8, 1.25, n)
    v = rng.normal(0.0, 0.5, (n, 2)) + np.array([0.3, -0.2])  # ~0.4 c, with a net drift
    sim = _sim_2d(x, v, m, entropy, h, device, viscous, integrator=integrator)
    p0 = (m[:, None] * v).sum(axis=0)
    scale = np.abs(m[:, None] * v).sum()
    sim.step(30)
    totals = sim.totals()
    p = np.array([totals["momentum_x"], totals["momentum_y"]])
    np.testing.assert_allclose(p, p0, rtol=0.0, atol=1e-12 * scale)
    # The run must actually have exchanged momentum between particles (the test can fail).
    v_end = sim.get("velocity")
    assert np.abs(m[:, None] * (v_end - v)).sum() > 1e-2 * scale
    if viscous:
        assert totals["thermal_energy"] > 0.0 and np.any(sim.get("entropy") > entropy * (1 + 1e-6))


# --- (b) energy -----------------------------------------------------------------------------------
ENERGY_T_END = 1.0  # about 200 steps at cfl = 0.25
ENERGY_TOLERANCE = 5e-6  # relative; measured 2.35e-6 at cfl = 0.25 (5.6e-7 at 0.125: ratio 4.2)


def _energy_error(device, cfl):
    """Max |E(t) - E(0)| / E(0) over 10 equally spaced times of an inviscid leapfrog sound wave."""
    rng = np.random.default_rng(1)
    x, spacing = _perturbed_lattice(16, rng, 0.05)
    n = len(x)
    v = np.zeros_like(x)
    v[:, 0] = 0.05 * np.sin(2.0 * np.pi * x[:, 0])  # a sound wave (c ~ 1.3) plus small random velocities
    v += 0.01 * rng.standard_normal(x.shape)
    h = 1.2 * spacing * (1.0 + 0.15 * np.sin(2.0 * np.pi * x[:, 1]))  # per-particle h (constant in time)
    sim = _sim_2d(x, v, np.full(n, 1.0 / n), np.ones(n), h, device, viscous=False,
                  integrator="leapfrog", cfl=cfl)
    e0 = sim.totals()["total_energy"]
    kinetic0 = sim.totals()["kinetic_energy"]
    errors, kinetic_changes = [], []
    for k in range(1, 11):
        sim.advance_to(ENERGY_T_END * k / 10)
        totals = sim.totals()
        errors.append(abs(totals["total_energy"] - e0) / e0)
        kinetic_changes.append(abs(totals["kinetic_energy"] - kinetic0) / e0)
    return max(errors), sim.step_count, max(kinetic_changes)


def test_energy_conserved_and_second_order_in_dt(device):
    error, steps, kinetic_change = _energy_error(device, 0.25)
    assert steps >= 150
    assert error < ENERGY_TOLERANCE, f"relative energy error {error:.3g} after {steps} steps"
    # Energy is really exchanged between kinetic and thermal, so conservation is not trivial.
    assert kinetic_change > 20 * error
    error_half, steps_half, _ = _energy_error(device, 0.125)
    assert steps_half > 1.7 * steps
    assert error / error_half >= 3.0, f"halving cfl: {error:.3g} -> {error_half:.3g} (second order gives ~4)"


# --- (c) entropy ----------------------------------------------------------------------------------
def test_viscosity_never_decreases_entropy_in_colliding_streams(device):
    n = 120
    spacing = 1.0 / n
    x = (np.arange(n) + 0.5) * spacing
    c = np.sqrt(GAMMA)  # rho = 1, P = 1
    v = np.where(x < 0.5, 1.5 * c, -1.5 * c)  # Mach 1.5 streams collide at x = 0.5 and at x = 0 = 1
    sim = Simulation.from_arrays(
        x.reshape(-1, 1), v.reshape(-1, 1), np.full(n, spacing), np.ones(n), 1.2 * spacing,
        box_lower=(0.0,), box_upper=(1.0,), periodic=(True,), gamma=GAMMA, viscosity=VISCOSITY,
        precision="float64", device=device,
    )
    assert sim.integrator.scheme == "rk2"
    entropy = sim.get("entropy")
    first_total = entropy.sum()
    totals = [first_total]
    for _ in range(40):
        sim.step()
        new = sim.get("entropy")
        assert np.all(new >= entropy * (1.0 - 1e-12)), (
            f"entropy fell at step {sim.step_count}: min ratio {np.min(new / entropy):.17g}")
        entropy = new
        totals.append(entropy.sum())
    totals = np.array(totals)
    assert np.all(np.diff(totals) >= -1e-12 * totals[:-1])
    assert np.all(np.diff(totals[1:]) > 0.0), "total entropy should grow while the streams collide"
    assert totals[-1] > 1.03 * first_total, f"entropy grew only {totals[-1] / first_total - 1:.3g}"


# --- (d) particle identity across sorting ---------------------------------------------------------
@pytest.mark.parametrize("viscous", [False, True])
def test_sorting_preserves_particle_identity(device, viscous):
    rng = np.random.default_rng(2)
    x, spacing = _perturbed_lattice(12, rng, 0.2)
    x = x[rng.permutation(len(x))]  # memory order far from cell order, so sorting moves everything
    n = len(x)
    v = rng.normal(0.0, 0.3, (n, 2))
    m = rng.uniform(0.8, 1.2, n) / n
    entropy = rng.uniform(0.8, 1.2, n)
    h = 1.2 * spacing * rng.uniform(0.9, 1.1, n)
    runs = {}
    for interval in (1, 0):
        sim = _sim_2d(x, v, m, entropy, h, device, viscous, sort_interval=interval)
        sim.step(30)
        runs[interval] = sim
    sorted_sim, unsorted_sim = runs[1], runs[0]
    memory_ids = sorted_sim.get("particle_id", order="memory")
    assert not np.array_equal(memory_ids, np.arange(n)), "sort_interval=1 should have reordered the particles"
    assert np.array_equal(unsorted_sim.get("particle_id", order="memory"), np.arange(n))
    assert sorted_sim.time == pytest.approx(unsorted_sim.time, rel=1e-12)
    d = BOX_2D.displacement_numpy(sorted_sim.get("position"), unsorted_sim.get("position"))
    assert np.max(np.abs(d)) < 1e-10
    moved = BOX_2D.displacement_numpy(unsorted_sim.get("position"), x)
    assert np.median(np.linalg.norm(moved, axis=1)) > spacing * 0.1  # they did move
    for name in ("velocity", "entropy", "mass", "smoothing_length", "density"):
        np.testing.assert_allclose(sorted_sim.get(name), unsorted_sim.get(name), rtol=1e-10, atol=1e-10)
