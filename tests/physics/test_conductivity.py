"""Artificial conductivity (Price 2008): conserves energy and smooths the pressure blip at a contact."""

import numpy as np

from warp_sph import Simulation


def contact(conductivity):
    """A periodic 1D contact in pressure equilibrium, density 1 : 4, equal-mass particles."""
    n_dense, n_light = 160, 40
    x = np.concatenate([(np.arange(n_dense) + 0.5) / n_dense * 0.5, 0.5 + (np.arange(n_light) + 0.5) / n_light * 0.5])
    rho = np.where(x < 0.5, 4.0, 1.0)
    m = np.full(len(x), 2.0 / n_dense)
    gamma = 5 / 3
    return Simulation.from_arrays(
        x.reshape(-1, 1), np.zeros((len(x), 1)), m, 1.0 / rho**gamma, 1.2 * m / rho, box_lower=[0], box_upper=[1],
        periodic=[True], gamma=gamma, conductivity=conductivity, adaptive_h=True, integrator="leapfrog",
        precision="float64", device="cpu",
    )


def test_conductivity_conserves_energy_and_reduces_the_pressure_blip():
    results = {}
    for alpha_u in (None, 1.0):
        sim = contact(alpha_u)
        e0 = sim.totals()["total_energy"]
        sim.advance_to(0.3)
        results[alpha_u] = (abs(sim.totals()["total_energy"] - e0) / e0, np.std(sim.get("pressure")))
        if alpha_u is not None:
            assert sim.state.specific_energy is not None and sim.state.entropy_rate is not None
        else:
            assert sim.state.specific_energy is None and sim.state.entropy_rate is None
    assert results[1.0][0] < 1e-4, results
    assert results[1.0][1] < 0.7 * results[None][1], results
