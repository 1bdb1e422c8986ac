"""The Sedov-Taylor blast keeps up with its similarity solution.

With uniform h (configs/sedov_3d.toml had no h_mode) the particles the energy is injected in cannot
expand below the density of their own kernel term, m W(0, h) = 0.184 rho0 in 3D: they keep a third
of the blast energy as heat and the blast falls behind R more the finer the run (validation/RESULTS.md,
"Sedov 3D: uniform h"). Measured on the CPU (Warp 1.20.1, float32), t = 0.05:

| 3D, N | h | E(hot)/E | shocked-mass radius / R - 1 | peak radius / R - 1 |
| --- | --- | --- | --- | --- |
| 16 | uniform | 0.497 | -0.030 | -0.025 |
| 16 | adaptive | 0.409 | +0.000 | -0.090 |
| 20 | uniform | 0.456 | -0.069 | -0.093 |
| 20 | adaptive | 0.338 | -0.019 | -0.060 |
"""

import numpy as np
import pytest
from conftest import CONFIGS

from warp_sph.config import load_config
from warp_sph.simulation import Simulation
from warp_sph.validation.problems.sedov import sedov_measurements


@pytest.mark.parametrize("name", ["sedov_2d", "sedov_3d"])
def test_the_sedov_configs_solve_h(name):
    """Uniform h pins the hot centre at its self-density; both blasts must adapt h."""
    assert load_config(CONFIGS / f"{name}.toml").smoothing.h_mode == "adaptive"


def _blast(resolution, t, overrides=()):
    sim = Simulation.from_config(CONFIGS / "sedov_3d.toml", device="cpu",
                                 overrides=[f"scene.resolution={resolution}", f"time.t_end={t}", *overrides])
    assert sim.advance_to(t)
    metrics, _ = sedov_measurements(sim, t)
    return sim, metrics


@pytest.mark.slow
def test_sedov_3d_injected_particles_give_up_their_energy_and_the_front_keeps_up():
    """16^3 to t = 0.05 (about 20 s): adaptive 0.409 of E left in the 56 injected particles and the
    shocked-mass radius on R (+0.000); uniform h 0.497 and -0.030 (see the module docstring)."""
    sim, m = _blast(16, 0.05)
    assert m["hot_particles"] == 56
    assert m["hot_energy_fraction"] < 0.45, m
    assert abs(m["mass_radius_rel_error"]) < 0.02, m
    assert abs(m["total_energy"] - 1.0) < 2e-3, m


@pytest.mark.slow
def test_uniform_h_pins_the_injected_particles_at_their_self_density():
    """The cause of the old drift, kept as a check of the explanation: with uniform h the hot particles'
    density cannot fall below m W(0, h) = 0.184 rho0 (16^3 to t = 0.05, about 8 s; with adaptive h the
    central particles' median density is 0.13 at 20^3 and 0.06 at 24^3 by then)."""
    sim, m = _blast(16, 0.05, ["smoothing.h_mode=uniform"])
    initial = sim.scene.initial_conditions
    hot = initial.entropies > 10.0 * initial.entropies.min()
    h = float(initial.smoothing_lengths[0])
    self_density = float(initial.masses[0]) / (np.pi * h**3)  # cubic spline: W(0, h) = 1 / (pi h^3) in 3D
    assert self_density == pytest.approx(0.184, abs=1e-3)
    assert sim.get("density")[hot].min() >= 0.999 * self_density
    assert m["hot_energy_fraction"] > 0.45, m


def test_the_sedov_validation_reports_the_radii_and_their_orders(configs_dir):
    from warp_sph.validation import validate_sedov

    result = validate_sedov(2, resolutions=(12, 16), device="cpu", configs_dir=configs_dir, t_end=0.02)
    keys = {key for key, _, _ in result["columns"]}
    assert {"front_radius_rel_error", "order_front_error", "mass_radius_rel_error", "order_l1_density",
            "hot_energy_fraction"} <= keys
    first, second = result["runs"]
    assert first["order_front_error"] is None and np.isfinite(second["order_front_error"])
    for run in result["runs"]:
        assert run["finite"] and run["front_radius"] > run["shock_radius"] > 0.0
        assert 0.0 < run["mass_radius"] < 0.5 and 0.0 < run["hot_energy_fraction"] < 1.0
