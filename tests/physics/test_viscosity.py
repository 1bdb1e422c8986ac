"""Viscosity switches: Balsara's limiter and the Morris-Monaghan time-dependent alpha."""

import numpy as np
import pytest

from conftest import CONFIGS
from warp_sph import Simulation, ViscosityConfig


def shear_flow(switch: str | None, n: int = 24):
    """A periodic shear layer v_x = 0.1 sin(2 pi y): divergence-free, so a shear limiter should act."""
    dx = 1.0 / n
    axis = (np.arange(n) + 0.5) * dx
    x = np.stack(np.meshgrid(axis, axis, indexing="ij"), axis=-1).reshape(-1, 2)
    v = np.zeros_like(x)
    v[:, 0] = 0.1 * np.sin(2 * np.pi * x[:, 1])
    return Simulation.from_arrays(
        x, v, np.full(len(x), dx * dx), np.ones(len(x)), 1.2 * dx, box_lower=[0, 0], box_upper=[1, 1],
        periodic=[True, True], gamma=5 / 3,
        viscosity=None if switch is None else ViscosityConfig(model="signal_velocity", alpha=1.0, beta=3.0, switch=switch),
        integrator="rk2", precision="float64", device="cpu",
    )


def kinetic_energy_loss(sim, t_end=0.2):
    e0 = sim.totals()["kinetic_energy"]
    sim.advance_to(t_end)
    return (e0 - sim.totals()["kinetic_energy"]) / e0


def test_balsara_suppresses_viscosity_in_shear():
    # The lattice shear layer exchanges some kinetic energy even without viscosity: compare the
    # viscous excess over the inviscid run.
    inviscid = kinetic_energy_loss(shear_flow(None))
    plain = kinetic_energy_loss(shear_flow("none")) - inviscid
    limited = kinetic_energy_loss(shear_flow("balsara")) - inviscid
    assert plain > 0.02
    # The divergence is ~0, so the limiter must remove nearly all the shear dissipation.
    assert abs(limited) < 0.05 * plain, (inviscid, plain, limited)


def test_morris_monaghan_alpha_decays_in_smooth_flow():
    sim = shear_flow("morris_monaghan")
    np.testing.assert_allclose(sim.get("alpha"), 1.0)
    sim.advance_to(0.5)
    alpha = sim.get("alpha")
    assert alpha.max() < 0.5 and alpha.min() >= 0.1 - 1e-12, (alpha.min(), alpha.max())


def test_morris_monaghan_alpha_rises_at_the_sod_shock():
    sim = Simulation.from_config(CONFIGS / "sod.toml", overrides=[
        "scene.resolution=200", "smoothing.h_mode=adaptive", "physics.viscosity.switch=morris_monaghan",
        "physics.viscosity.alpha_min=0.05", "run.device=cpu"])
    sim.advance_to(0.2)
    x = sim.get("position")[:, 0]
    alpha = sim.get("alpha")
    shock = 0.5 + 1.7522 * 0.2
    near_shock = np.abs(x - shock) < 0.03
    quiet = (x > 0.1) & (x < 0.2)  # undisturbed left state
    assert alpha[near_shock].max() > 0.5
    assert alpha[quiet].max() < 0.1
    rho_exact, _, _ = sim.scene.exact_solution.sample(x, 0.2)
    window = (x >= 0.1) & (x <= 0.9)
    assert np.mean(np.abs(sim.get("density")[window] - rho_exact[window])) < 0.02


@pytest.mark.parametrize("switch", ["none", "balsara"])
def test_switch_arrays_only_when_enabled(switch):
    sim = shear_flow(switch, n=8)
    assert sim.state.alpha is None and sim.state.start_alpha is None
    if switch == "none":
        assert sim.state.velocity_divergence is None and sim.state.velocity_curl is None
    else:
        assert sim.state.velocity_divergence is not None
