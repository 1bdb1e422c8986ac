"""Adaptive h at a large density contrast (a 100:1 contact at equal pressure): the grid's cells follow
the h histogram, the force sweep's per-particle reach finds exactly the pairs of the global radius,
and the time step follows the dense side's own sound speed."""

import numpy as np
import pytest

from conftest import CONFIGS
from warp_sph import Simulation
from warp_sph.neighbours import cells_for_h_range

CONTACT = [
    "scene.left={density = 100.0, velocity = 0.0, pressure = 1.0}",
    "scene.right={density = 1.0, velocity = 0.0, pressure = 1.0}",
    "scene.resolution=2000", "time.t_end=0.05", "run.device=cpu",
]


def contact():
    return Simulation.from_config(CONFIGS / "sod.toml", overrides=CONTACT)


def test_cells_follow_the_h_histogram():
    bins = 2.0 ** -(np.arange(24)[::-1] / 2.0)  # increasing h, half-octave bins up to 1
    uniform = np.zeros(24)
    uniform[-1] = 1000
    kwargs = dict(h_cap=1.3, dimension=1, eta=1.0, support=2.0, configured=1, lengths=(10.0,), periodic=(False,))
    assert cells_for_h_range(bins, uniform, **kwargs) == 1
    # 1000 dense particles at h = 1/1000 of a few sparse ones: cells near the dense h.
    spread = np.zeros(24)
    spread[-1], spread[4] = 10, 1000
    assert cells_for_h_range(bins, spread, **kwargs) >= 64


def test_local_reach_finds_the_same_forces_as_the_global_radius():
    sim = contact()
    solver, state = sim.solver, sim.state
    assert solver.params.core.local_reach == 1, solver.cells_per_radius
    local = state.get_field("acceleration").copy()
    solver.params.core.local_reach = 0
    solver.compute_forces(state)
    global_radius = state.get_field("acceleration")
    np.testing.assert_allclose(local, global_radius, rtol=1e-12, atol=1e-12 * np.abs(global_radius).max())


def test_time_step_follows_the_dense_side_and_the_contact_stays_sharp():
    sim = contact()
    h = sim.get("smoothing_length")
    c = sim.get("sound_speed")
    rho = sim.get("density")
    dense = rho > 50
    cfl = sim.config.time.cfl
    # Without the h_i / h_j weight of the sparse neighbour's c the step is C h / (c_dense + c_sparse),
    # 5.5x smaller here.
    own = cfl * h[dense].min() / (2.0 * c[dense].max())
    sim.advance_to(0.05)
    assert sim.dt > 0.0
    assert sim.step_count < 2.0 * 0.05 / own, (sim.step_count, own)
    x = sim.get("position")[:, 0]
    rho = sim.get("density")
    rho_exact, _, _ = sim.scene.exact_solution.sample(x, sim.time)
    live = ~sim.get("frozen").astype(bool)
    window = live & (x > 0.1) & (x < 0.9)
    assert np.mean(np.abs(rho[window] - rho_exact[window])) < 0.02 * 100
    # Sharp: the jump from 1 % to 99 % of it spans less than one smoothing length of the sparse side.
    between = window & (rho > 1.0 + 0.01 * 99) & (rho < 1.0 + 0.99 * 99)
    assert np.ptp(x[between]) < np.median(h[~dense & live]), np.ptp(x[between])
