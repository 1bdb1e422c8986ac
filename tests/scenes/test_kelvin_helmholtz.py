"""The Kelvin-Helmholtz set-up (the stretched equal-mass lattice, the discrete pressure equilibrium) and the shipped scheme's roll-up."""

import numpy as np
import pytest

from conftest import CONFIGS
from warp_sph.config import load_config
from warp_sph.engine import Engine
from warp_sph.scenes import build_scene
from warp_sph.scenes.kelvin_helmholtz import particle_count, profile


def scene(*overrides, resolution=32):
    config = load_config(CONFIGS / "kelvin_helmholtz.toml", overrides=[f"scene.resolution={resolution}", *overrides])
    return config, build_scene(config)


def test_stretched_lattice_has_equal_masses_and_rows_spaced_by_the_density():
    config, built = scene()
    initial = built.initial_conditions
    assert len(initial.masses) == particle_count(config)
    np.testing.assert_allclose(initial.masses, initial.masses[0], rtol=0, atol=0)
    heights = np.unique(initial.positions[:, 1])
    assert len(initial.masses) == len(heights) * config.scene.resolution
    # The mass between consecutive rows (int rho dy, by a fine midpoint rule) is the same for every
    # pair: the rows follow the density through the interfaces.
    between = []
    for lo, hi in zip(heights[:-1], heights[1:]):
        y = lo + (np.arange(400) + 0.5) / 400 * (hi - lo)
        between.append(profile(config.scene, y)[0].mean() * (hi - lo))
    np.testing.assert_allclose(between, np.mean(between), rtol=1e-4)
    # Total mass = int rho dA = 0.5 rho_1 + 0.5 rho_2 up to the interfaces' exponential tails.
    assert abs(initial.masses.sum() - 1.5) < 1e-3


@pytest.mark.parametrize("equilibrium, uniform", [(True, True), (False, False)])
def test_pressure_equilibrium_makes_the_sph_pressure_uniform(equilibrium, uniform):
    config, built = scene(f"scene.pressure_equilibrium={'true' if equilibrium else 'false'}")
    engine = Engine(built.initial_conditions, config, device="cpu")
    pressure = engine.get("pressure")
    spread = (pressure.max() - pressure.min()) / config.scene.pressure
    assert (spread < 1e-5) == uniform, spread


def test_two_lattices_remain_available():
    config, built = scene("scene.lattice=two_lattices")
    initial = built.initial_conditions
    assert len(initial.masses) == particle_count(config)
    assert np.ptp(initial.masses) > 0  # masses rho * cell area


@pytest.mark.slow
def test_the_shipped_scheme_rolls_up_at_the_reference_pace():
    # McNally et al. (2012): M(1.0) = 0.0475, M(1.5) = 0.148, so M(1.5) / M(1.0) = 3.12 in the
    # non-linear roll-up. At 32^2 (the interface width 0.025 is below the particle spacing) the shipped
    # scheme gives 0.0421 / 0.125 (ratio 2.97; 0.147 at 128^2); with the kernel gradient instead of the
    # integral approximation the roll-up stalls: 0.0507 / 0.105 (ratio 2.07).
    from warp_sph import Simulation
    from warp_sph.analysis.profiles import kh_mode_amplitude

    sim = Simulation.from_config(CONFIGS / "kelvin_helmholtz.toml", overrides=["scene.resolution=32"], device="cpu")
    amplitude = {}
    for t in (1.0, 1.5):
        sim.advance_to(t)
        amplitude[t] = kh_mode_amplitude(sim.get("position"), sim.get("velocity")[:, 1],
                                         sim.get("mass") / sim.get("density"), wavenumber=2)
    assert abs(amplitude[1.5] / 0.148 - 1) < 0.2, amplitude
    assert abs(amplitude[1.5] / amplitude[1.0] / 3.12 - 1) < 0.15, amplitude


@pytest.mark.slow
def test_the_shipped_scheme_turns_little_heat_into_noise():
    # Inviscid KH in the linear phase: the thermal energy should not change. The IA pressure force is
    # not the gradient of the SPH energy, so on the sheared lattice it can turn heat into particle
    # noise (the entropy pays: gradient.py). With ~28 neighbours (eta 1.0) it does so at a rate that
    # does not fall with resolution (3.2e-4 of the heat by t = 0.4 at 64^2, 4.8e-4 at 128^2), and the
    # late roll-up runs ahead (M(1.5) 0.168 at 192^2); the shipped eta 1.2 loses 3.3e-5 at 64^2 (and
    # 1.6e-6 at 128^2). The kernel gradient only heats (viscosity).
    from warp_sph import Simulation

    sim = Simulation.from_config(CONFIGS / "kelvin_helmholtz.toml", overrides=["scene.resolution=64"], device="cpu")
    heat = sim.totals()["thermal_energy"]
    sim.advance_to(0.4)
    lost = (heat - sim.totals()["thermal_energy"]) / heat
    assert lost < 1.0e-4, lost
