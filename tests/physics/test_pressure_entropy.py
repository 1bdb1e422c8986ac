"""The pressure-entropy formulation (physics/formulation.py, Hopkins 2013): contacts at equal pressure
hold still (2D squares and discs, 4:1 and 10:1; a 1000:1 shock-tube contact at equal spacing), the
pressure is the smoothed one and the density sharp at a contact, and momentum and energy are
conserved (inviscid and with viscosity and conduction). Each contact test also runs the
density-entropy default on the same particles and checks that it does not hold still, so that a
formulation that fell back to the mass-sum density fails."""

import numpy as np
import pytest

from conftest import CONFIGS
from warp_sph.config import load_tables
from warp_sph.initial_conditions import Domain, InitialConditions
from warp_sph.scenes.square_contact import region_mask
from warp_sph.schema import ConfigError
from warp_sph.simulation import Simulation

GAMMA = 5.0 / 3.0


def contact(formulation, *overrides, resolution=32):
    return Simulation.from_config(CONFIGS / "square_contact.toml", overrides=[
        "run.device=cpu", f"scene.resolution={resolution}", f"physics.formulation={formulation}", *overrides])


def spurious_speed(sim):
    """v_rms and max |v| over the outer gas's sound speed, and the share of the region's particles inside it."""
    s = sim.config.scene
    c = np.sqrt(GAMMA * s.pressure / 1.0)
    v = sim.get("velocity") - np.asarray(s.velocity)
    speed = np.sqrt((v * v).sum(axis=1))
    inside = sim.scene.info["inside"][sim.get("particle_id")]
    moved_back = sim.get("position") - np.asarray(s.velocity) * sim.time
    kept = region_mask(sim.config, moved_back)[inside].mean()
    return np.sqrt(np.mean(speed**2)) / c, speed.max() / c, kept


@pytest.mark.parametrize("shape, contrast", [("square", 4.0), ("disc", 10.0), ("square", 10.0)])
def test_contact_of_equal_spacing_is_in_equilibrium(shape, contrast):
    """Equal spacing: the weights m_j A_j^(1/gamma) are uniform, so P is exactly uniform and nothing moves."""
    overrides = [f"scene.shape={shape}", f"scene.contrast={contrast}", "time.t_end=0.2"]
    sim = contact("pressure_entropy", *overrides)
    rho = sim.get("density")
    inside = sim.scene.info["inside"][sim.get("particle_id")]
    # The smoothed pressure is uniform (to the lattice's kernel sum), the density sharp: the contrast
    # holds from one particle to the next across the contact.
    p = sim.get("pressure")
    assert np.ptp(p) < 1e-12 * p.mean() and abs(p.mean() / 2.5 - 1.0) < 1e-3
    np.testing.assert_allclose(rho / rho[~inside].mean(), np.where(inside, contrast, 1.0), rtol=1e-12)
    sim.advance_to(0.2)
    rms, peak, kept = spurious_speed(sim)
    assert peak < 1e-10 and kept == 1.0, (rms, peak)
    # The mass-sum density on the same particles: a pressure blip at the contact, which pushes.
    reference = contact("density_entropy", *overrides)
    assert np.ptp(reference.get("pressure")) > 0.5 * 2.5
    reference.advance_to(0.2)
    rms_ref, peak_ref, _ = spurious_speed(reference)
    assert rms_ref > 0.01 and peak_ref > 0.05, (rms_ref, peak_ref)


def test_contact_of_equal_masses_stays_far_quieter():
    """Equal masses (two lattices joined at the square's edge): what is left is the set-up's lattice
    mismatch, not a surface tension; measured at 32^2, t = 0.3: v_rms / c 0.0142 against 0.0545 with
    the density-entropy default (max 0.049 against 0.155)."""
    overrides = ["scene.lattice=equal_mass", "time.t_end=0.3"]
    sim = contact("pressure_entropy", *overrides)
    reference = contact("density_entropy", *overrides)
    sim.advance_to(0.3)
    reference.advance_to(0.3)
    rms, peak, kept = spurious_speed(sim)
    rms_ref, peak_ref, _ = spurious_speed(reference)
    assert rms < 0.02 and peak < 0.07 and kept >= 0.99, (rms, peak, kept)
    assert rms < 0.4 * rms_ref and peak < 0.5 * peak_ref, (rms, rms_ref, peak, peak_ref)


TUBE = ["run.device=cpu", "smoothing.gradient=kernel", "scene.lattice=equal_spacing", "scene.resolution=400",
        "time.t_end=0.05"]


@pytest.mark.parametrize("velocity", [0.0, 0.5])
def test_shock_tube_contact_of_1000_to_1_at_equal_spacing(velocity):
    """A 1000:1 contact at equal pressure, at rest and moving, in riemann_1d at equal spacing
    (resolution 400: with equal masses the sparse side would need 5000)."""
    states = [f"scene.left={{density = 1000.0, velocity = {velocity}, pressure = 1.0}}",
              f"scene.right={{density = 1.0, velocity = {velocity}, pressure = 1.0}}"]
    runs = {}
    for formulation in ("pressure_entropy", "density_entropy"):
        sim = Simulation.from_config(CONFIGS / "sod.toml",
                                     overrides=TUBE + states + [f"physics.formulation={formulation}"])
        sim.advance_to(0.05)
        x = sim.get("position")[:, 0]
        window = ~sim.get("frozen").astype(bool) & (x > 0.1) & (x < 0.9)
        runs[formulation] = (np.abs(sim.get("pressure")[window] - 1.0).max(),
                             np.abs(sim.get("velocity")[window, 0] - velocity).max())
    dp, dv = runs["pressure_entropy"]
    assert dp < 1e-9 and dv < 1e-9, runs
    dp_ref, dv_ref = runs["density_entropy"]
    assert dp_ref > 0.5 and dv_ref > 1e-3, runs


def test_equal_masses_refuse_the_1000_to_1_contact_at_400():
    states = ["scene.left={density = 1000.0, velocity = 0.0, pressure = 1.0}",
              "scene.right={density = 1.0, velocity = 0.0, pressure = 1.0}"]
    with pytest.raises(ConfigError, match="scene.resolution"):
        Simulation.from_config(CONFIGS / "sod.toml", overrides=[o for o in TUBE if "lattice" not in o] + states)


def test_not_combined_with_the_integral_gradient():
    with pytest.raises(ConfigError, match="physics.formulation"):
        Simulation.from_config(CONFIGS / "sod.toml", overrides=["run.device=cpu", "scene.resolution=100",
                                                                 "physics.formulation=pressure_entropy"])


def _mixed_box(rng, n_side=14):
    """A perturbed periodic 2D lattice with entropies (and so densities) that jump between particles."""
    spacing = 1.0 / n_side
    g = (np.arange(n_side) + 0.5) * spacing
    x = np.stack(np.meshgrid(g, g, indexing="ij"), axis=-1).reshape(-1, 2)
    x += rng.uniform(-0.2, 0.2, x.shape) * spacing
    n = len(x)
    masses = rng.uniform(0.5, 1.5, n) / n
    entropies = rng.uniform(0.3, 3.0, n)
    return x, masses, entropies, spacing


def _simulation(x, v, masses, entropies, h, physics, **tables):
    data = {"eos": {"gamma": GAMMA}, "physics": {"formulation": "pressure_entropy", **physics},
            "smoothing": {"h_mode": "adaptive", "kernel": "quintic_spline", "eta": 1.2}, "run": {"precision": "float64",
                                                                                                    "device": "cpu"}}
    for key, value in tables.items():
        table, leaf = key.split("__")
        data.setdefault(table, {})[leaf] = value
    config = load_tables(data)
    initial = InitialConditions(x, v, masses, entropies, np.full(len(x), h), Domain((0.0, 0.0), (1.0, 1.0),
                                                                                    (True, True)))
    return Simulation(initial, config, device="cpu")


def test_momentum_exact_and_energy_conserved_inviscid():
    rng = np.random.default_rng(3)
    x, m, entropies, spacing = _mixed_box(rng)
    v = rng.normal(0.0, 0.3, x.shape)
    errors = {}
    for cfl in (0.2, 0.1):
        sim = _simulation(x, v, m, entropies, 1.2 * spacing, {}, integrator__scheme="leapfrog", time__cfl=cfl)
        assert sim.spec.pressure_entropy and sim.spec.adaptive_h
        t0 = sim.totals()
        sim.advance_to(0.2)
        t1 = sim.totals()
        p0 = np.array([t0["momentum_x"], t0["momentum_y"]])
        p1 = np.array([t1["momentum_x"], t1["momentum_y"]])
        np.testing.assert_allclose(p1, p0, rtol=0.0, atol=1e-13 * np.abs(m[:, None] * v).sum())
        # no dissipation: the entropy is conserved exactly
        np.testing.assert_array_equal(np.sort(sim.get("entropy")), np.sort(entropies))
        exchanged = abs(t1["kinetic_energy"] - t0["kinetic_energy"])
        errors[cfl] = abs(t1["total_energy"] - t0["total_energy"]) / exchanged
    # the time-continuous equations conserve energy: the leapfrog's error falls at second order
    # (measured 3.6e-4 and 9.6e-5 of the energy exchanged)
    assert errors[0.2] < 1e-3 and errors[0.2] / errors[0.1] > 3.0, errors


def test_energy_conserved_with_viscosity_and_conduction():
    """dA_i/dt = m_i du_i/dt / (dE/dA_i): the heating adds to the energy exactly what the viscosity takes."""
    rng = np.random.default_rng(4)
    x, m, entropies, spacing = _mixed_box(rng)
    v = rng.normal(0.0, 0.6, x.shape)
    physics = {"viscosity": {"model": "monaghan_gingold", "alpha": 1.0, "beta": 2.0},
               "conductivity": {"alpha": 1.0, "signal": "velocity"}}
    errors = {}
    for cfl in (0.2, 0.1):
        sim = _simulation(x, v, m, entropies, 1.2 * spacing, physics, integrator__scheme="rk2", time__cfl=cfl)
        t0 = sim.totals()
        sim.advance_to(0.2)
        t1 = sim.totals()
        dissipated = t0["kinetic_energy"] - t1["kinetic_energy"]
        assert dissipated > 0.2 * t0["kinetic_energy"]
        errors[cfl] = abs(t1["total_energy"] - t0["total_energy"]) / dissipated
    # measured 6.4e-4 and 1.7e-4 of the energy dissipated: RK2's error, second order in dt (an entropy
    # rate that missed the neighbours' share of dE/dA, (gamma - 1) / rho^(gamma-1) du/dt, leaves 5.2e-3 and 4.7e-3)
    assert errors[0.1] < 1e-3 and errors[0.2] / errors[0.1] > 3.0, errors
