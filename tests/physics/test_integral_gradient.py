"""The integral-approximation (IA) pressure gradient (smoothing.gradient = "integral", physics/gradient.py)."""

import numpy as np
import pytest

from warp_sph import Simulation


def lattice_in_a_pressure_wave(nx: int, ny: int, gradient_kind: str, eps: float = 0.01):
    """A periodic nx x ny lattice (spacings 1/nx, 1/ny) at rho = 1 in P = 1 + eps sin(2 pi y), at rest."""
    dx, dy = 1.0 / nx, 1.0 / ny
    axes = np.meshgrid((np.arange(nx) + 0.5) * dx, (np.arange(ny) + 0.5) * dy, indexing="ij")
    x = np.stack(axes, axis=-1).reshape(-1, 2)
    gamma = 5 / 3
    pressure = 1.0 + eps * np.sin(2 * np.pi * x[:, 1])
    return Simulation.from_arrays(
        x, np.zeros_like(x), np.full(len(x), dx * dy), pressure, np.sqrt(dx * dy), box_lower=[0, 0],
        box_upper=[1, 1], periodic=[True, True], gamma=gamma, adaptive_h=True, smoothing_kernel="quintic_spline",
        eta=1.0, gradient=gradient_kind, precision="float64", device="cpu")


def pressure_force_error(sim, eps: float = 0.01) -> float:
    """max |a_y - (-dP/dy / rho)| over max |dP/dy / rho|."""
    y = sim.get("position")[:, 1]
    exact = -eps * 2 * np.pi * np.cos(2 * np.pi * y) / sim.get("density")
    return float(np.max(np.abs(sim.get("acceleration")[:, 1] - exact)) / np.max(np.abs(exact)))


def test_the_integral_gradient_is_exact_on_a_stretched_lattice_where_the_kernel_gradient_is_not():
    # Rows half as far apart as columns: the lattice of Kelvin-Helmholtz's dense strip. The kernel
    # gradient's normalisation sum_j V_j (r_j - r_i) grad W^T is not the identity on it, the IA's is.
    kernel = pressure_force_error(lattice_in_a_pressure_wave(32, 64, "kernel"))
    integral = pressure_force_error(lattice_in_a_pressure_wave(32, 64, "integral"))
    assert kernel > 0.03, kernel
    assert integral < 0.01, integral
    # On a square lattice both are accurate (what is left is the sampling of the wave).
    assert pressure_force_error(lattice_in_a_pressure_wave(32, 32, "integral")) < 0.012


def disordered_gas(gradient_kind: str, integrator: str = "auto"):
    rng = np.random.default_rng(1)
    n = 24
    dx = 1.0 / n
    axes = np.meshgrid((np.arange(n) + 0.5) * dx, (np.arange(n) + 0.5) * dx, indexing="ij")
    x = (np.stack(axes, axis=-1).reshape(-1, 2) + rng.uniform(-0.2, 0.2, (n * n, 2)) * dx) % 1.0
    return Simulation.from_arrays(
        x, rng.normal(0.0, 0.05, x.shape), np.full(len(x), dx * dx), np.ones(len(x)), dx, box_lower=[0, 0],
        box_upper=[1, 1], periodic=[True, True], gamma=5 / 3, adaptive_h=True, smoothing_kernel="quintic_spline",
        eta=1.0, gradient=gradient_kind, precision="float64", device="cpu", integrator=integrator, cfl=0.1)


def test_integral_gradient_conserves_momentum_and_energy_on_a_disordered_set():
    sim = disordered_gas("integral")
    assert sim.integrator.scheme == "rk2"  # auto: the IA entropy rate depends on the velocity
    before = sim.totals()
    entropy = sim.get("entropy").copy()
    sim.advance_to(0.2)
    after = sim.totals()
    for axis in ("momentum_x", "momentum_y"):
        assert abs(after[axis] - before[axis]) < 1e-13, axis
    # The entropy takes up the difference of the two compression rates: it changes (no dissipation
    # here), and that change is what keeps the energy (without it dE/E = 1.3e-3 here; with it 1.4e-6).
    assert np.abs(sim.get("entropy") - entropy).max() > 1e-3
    assert abs(after["total_energy"] / before["total_energy"] - 1) < 1e-5
    # The kernel gradient keeps the entropy and is its own energy-conserving pair.
    kernel = disordered_gas("kernel")
    assert kernel.integrator.scheme == "leapfrog"


def test_a_particle_without_a_full_neighbourhood_keeps_the_kernel_gradient():
    # Two particles on a line: tau is singular (rank 1), so the pair keeps grad W and its grad-h factors.
    x = np.array([[0.45, 0.5], [0.55, 0.5]])
    runs = {}
    for kind in ("kernel", "integral"):
        sim = Simulation.from_arrays(x, np.zeros_like(x), np.full(2, 0.01), np.ones(2), 0.08, box_lower=[0, 0],
                                     box_upper=[1, 1], periodic=[False, False], gamma=5 / 3, adaptive_h=True,
                                     smoothing_kernel="quintic_spline", eta=1.0, gradient=kind, precision="float64",
                                     device="cpu")
        runs[kind] = sim
    assert np.all(runs["integral"].get("gradient_matrix") == 0.0)
    np.testing.assert_array_equal(runs["integral"].get("acceleration"), runs["kernel"].get("acceleration"))
    assert np.abs(runs["kernel"].get("acceleration")[:, 0]).min() > 0


@pytest.mark.parametrize("kind", ["kernel", "integral"])
def test_the_matrix_exists_only_with_the_integral_gradient(kind):
    sim = lattice_in_a_pressure_wave(8, 8, kind)
    assert sim.layout.has("gradient_matrix") == (kind == "integral")
