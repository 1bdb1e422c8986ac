"""Viscosity switches (Balsara, Morris-Monaghan, Cullen-Dehnen) and the limited reconstruction."""

import numpy as np
import pytest

from conftest import CONFIGS
from warp_sph import Simulation, ViscosityConfig


def shear_flow(switch: str | None, n: int = 24, reconstruction: str = "none", alpha: float = 1.0,
               alpha_min: float = 0.1):
    """A periodic shear layer v_x = 0.1 sin(2 pi y): divergence-free, so a shear limiter should act."""
    dx = 1.0 / n
    axis = (np.arange(n) + 0.5) * dx
    x = np.stack(np.meshgrid(axis, axis, indexing="ij"), axis=-1).reshape(-1, 2)
    v = np.zeros_like(x)
    v[:, 0] = 0.1 * np.sin(2 * np.pi * x[:, 1])
    return Simulation.from_arrays(
        x, v, np.full(len(x), dx * dx), np.ones(len(x)), 1.2 * dx, box_lower=[0, 0], box_upper=[1, 1],
        periodic=[True, True], gamma=5 / 3,
        viscosity=None if switch is None else ViscosityConfig(model="signal_velocity", alpha=alpha, beta=3.0, switch=switch,
                                                              reconstruction=reconstruction, alpha_min=alpha_min),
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


@pytest.mark.parametrize("switch", ["morris_monaghan", "cullen_dehnen_balsara"])
def test_zero_alpha_with_a_switch_is_the_inviscid_run(switch):
    # alpha = alpha_min = 0 switches the viscosity off; its quadratic term scales by alpha_ij / alpha,
    # which must not become 0 / 0 (NaN at the first step, as it once did).
    viscous = shear_flow(switch, alpha=0.0, alpha_min=0.0)
    entropy = viscous.get("entropy")
    loss = kinetic_energy_loss(viscous)
    assert np.isfinite(viscous.get("velocity")).all()
    assert abs(loss - kinetic_energy_loss(shear_flow(None))) < 1e-9, loss
    np.testing.assert_allclose(viscous.get("entropy"), entropy, rtol=1e-12)


def test_morris_monaghan_alpha_decays_in_smooth_flow():
    sim = shear_flow("morris_monaghan")
    np.testing.assert_allclose(sim.get("alpha"), 1.0)
    sim.advance_to(0.5)
    alpha = sim.get("alpha")
    assert alpha.max() < 0.5 and alpha.min() >= 0.1 - 1e-12, (alpha.min(), alpha.max())


SOD_SHOCK = 0.5 + 1.7522 * 0.2
"""Position of the Sod shock at t = 0.2."""


def sod_with_switch(switch: str, alpha_min: float):
    """Sod at 200 with adaptive h and `switch`, run to t = 0.2: (sim, x, alpha)."""
    sim = Simulation.from_config(CONFIGS / "sod.toml", overrides=[
        "scene.resolution=200", "smoothing.h_mode=adaptive", f"physics.viscosity.switch={switch}",
        f"physics.viscosity.alpha_min={alpha_min}", "run.device=cpu"])
    sim.advance_to(0.2)
    return sim, sim.get("position")[:, 0], sim.get("alpha")


def test_morris_monaghan_alpha_rises_at_the_sod_shock():
    sim, x, alpha = sod_with_switch("morris_monaghan", 0.05)
    shock = SOD_SHOCK
    near_shock = np.abs(x - shock) < 0.03
    quiet = (x > 0.1) & (x < 0.2)  # undisturbed left state
    assert alpha[near_shock].max() > 0.5
    assert alpha[quiet].max() < 0.1
    rho_exact, _, _ = sim.scene.exact_solution.sample(x, 0.2)
    window = (x >= 0.1) & (x <= 0.9)
    assert np.mean(np.abs(sim.get("density")[window] - rho_exact[window])) < 0.02


def test_morris_monaghan_1997_source_rises_above_rosswogs_within_the_declared_bounds():
    """Without Rosswog's (alpha_max - alpha) factor the source pushes harder at the shock; the alpha
    Field's declared bounds [alpha_min, alpha] (the integrator's generated clamp) still hold."""
    sim, x, alpha = sod_with_switch("morris_monaghan_1997", 0.05)
    _, x_limited, alpha_limited = sod_with_switch("morris_monaghan", 0.05)
    alpha_max = float(sim.solver.params.viscosity.alpha)  # sod.toml's alpha, 2
    near_shock = np.abs(x - SOD_SHOCK) < 0.03
    assert alpha[near_shock].max() > 1.1 * alpha_limited[np.abs(x_limited - SOD_SHOCK) < 0.03].max()
    assert alpha.max() <= alpha_max and alpha.min() >= 0.05
    quiet = (x > 0.1) & (x < 0.2)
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


def cullen_dehnen_local_alpha(grad_v, grad_a, c=1.0, h=0.01, alpha_max=2.0):
    """alpha_loc of the Cullen-Dehnen switch's wp.func for given 2D gradients of v and a."""
    import warp as wp

    from warp_sph.physics.viscosity import TERM, cullen_dehnen_functions

    functions = cullen_dehnen_functions(2, "float64")
    params_type = TERM.parameters_type(0, "float64")

    @wp.kernel(module="unique", enable_backward=False)
    def evaluate(p: params_type, gv: wp.mat22d, ga: wp.mat22d, c: wp.float64, h: wp.float64,
                 out: wp.array(dtype=wp.float64)):
        out[0] = functions.local_alpha(p, gv, ga, c, h)

    params = params_type()
    params.alpha = alpha_max
    params.decay = 0.1
    out = wp.zeros(1, dtype=wp.float64, device="cpu")
    wp.launch(evaluate, dim=1, inputs=[params, wp.mat22d(*np.ravel(grad_v)), wp.mat22d(*np.ravel(grad_a)), c, h, out],
              device="cpu")
    return float(out.numpy()[0])


def test_cullen_dehnen_trigger_is_the_compression_rate_and_the_limiter_cuts_shear():
    h = 0.01
    rate = 100.0 / h**2  # h^2 |d(div v)/dt| = 100 c^2: strongly triggered
    compression = cullen_dehnen_local_alpha([[-1.0, 0.0], [0.0, -1.0]], [[-rate / 2, 0], [0, -rate / 2]], h=h)
    assert compression > 1.9  # -> alpha_max h^2 A / (h^2 A + c^2)
    expansion = cullen_dehnen_local_alpha([[1.0, 0.0], [0.0, 1.0]], [[rate / 2, 0], [0, rate / 2]], h=h)
    assert expansion == 0.0
    # The same compression rate inside a shear 100x stronger than the divergence: xi ~ 1e-4.
    sheared = cullen_dehnen_local_alpha([[-1.0, 100.0], [0.0, -1.0]], [[-rate / 2, 0], [0, -rate / 2]], h=h)
    assert sheared < 0.05 * compression, (sheared, compression)


def jittered_lattice(n: int = 20, seed: int = 3):
    """A 2D lattice of n^2 points on the unit square, each moved by up to 0.2 spacings: (x, dx)."""
    rng = np.random.default_rng(seed)
    dx = 1.0 / n
    axis = (np.arange(n) + 0.5) * dx
    x = np.stack(np.meshgrid(axis, axis, indexing="ij"), axis=-1).reshape(-1, 2)
    return x + rng.uniform(-0.2, 0.2, x.shape) * dx, dx


@pytest.mark.parametrize("precision", ["float64"])
def test_cullen_dehnen_gradient_is_exact_for_a_linear_flow_on_a_disordered_set(precision):
    # v = G x on a jittered lattice: the matrix-corrected estimate recovers div v and |curl v| exactly
    # in the interior, where the standard SPH estimate is off by the disorder.
    x, dx = jittered_lattice()
    gradient = np.array([[0.3, -0.7], [0.2, -0.5]])
    v = x @ gradient.T
    div_exact = np.trace(gradient)
    curl_exact = abs(gradient[1, 0] - gradient[0, 1])
    interior = np.all((x > 0.25) & (x < 0.75), axis=1)

    def estimates(switch):
        sim = Simulation.from_arrays(
            x, v, np.full(len(x), dx * dx), np.ones(len(x)), 1.3 * dx, box_lower=[-0.5, -0.5], box_upper=[1.5, 1.5],
            periodic=[False, False], gamma=5 / 3, viscosity=ViscosityConfig(alpha=1.0, switch=switch),
            precision=precision, device="cpu")
        ids = np.argsort(sim.get("particle_id"))
        return sim.get("velocity_divergence")[ids][interior], sim.get("velocity_curl")[ids][interior]

    div, curl = estimates("cullen_dehnen")
    np.testing.assert_allclose(div, div_exact, atol=1e-9)
    np.testing.assert_allclose(curl, curl_exact, atol=1e-9)
    div_standard, _ = estimates("balsara")
    assert np.max(np.abs(div_standard - div_exact)) > 1e-3  # what the correction is for


def test_cullen_dehnen_alpha_decays_in_shear_and_rises_ahead_of_the_sod_shock():
    sim = shear_flow("cullen_dehnen")
    sim.advance_to(0.5)
    assert sim.get("alpha").max() < 0.3  # it starts at alpha_min = 0.1: the shear must not raise it
    # alpha starts at alpha_min = 0: what it holds at t = 0.2 the trigger put there.
    _, x, alpha = sod_with_switch("cullen_dehnen", 0)
    shock = SOD_SHOCK
    assert alpha[np.abs(x - shock) < 0.05].max() > 0.25
    assert alpha[(x > 0.05) & (x < 0.15)].max() < 0.005  # undisturbed left state
    assert alpha[(x > 0.3) & (x < 0.45)].max() < 0.05  # the rarefaction: expansion does not trigger
    # Ahead of the shock (gas not yet compressed) alpha is already up: the trigger leads the shock.
    ahead = (x > shock + 0.01) & (x < shock + 0.06)
    assert ahead.any() and alpha[ahead].max() > 0.1, alpha[ahead]


def test_cullen_dehnen_previous_acceleration_only_with_that_switch():
    assert shear_flow("morris_monaghan", n=8).state.previous_acceleration is None
    sim = shear_flow("cullen_dehnen", n=8)
    assert sim.state.previous_acceleration is not None and sim.state.alpha is not None


def linear_flow_entropy_rate(reconstruction: str):
    """dA/dt in the interior of a jittered set in the compressive linear flow v = G x (constant alpha)."""
    x, dx = jittered_lattice()
    gradient = np.array([[-0.5, 0.3], [0.1, -0.4]])
    sim = Simulation.from_arrays(
        x, x @ gradient.T, np.full(len(x), dx * dx), np.ones(len(x)), 1.3 * dx, box_lower=[-0.5, -0.5],
        box_upper=[1.5, 1.5], periodic=[False, False], gamma=5 / 3,
        viscosity=ViscosityConfig(alpha=1.0, reconstruction=reconstruction), precision="float64", device="cpu")
    ids = np.argsort(sim.get("particle_id"))
    interior = np.all((x > 0.25) & (x < 0.75), axis=1)
    return sim, sim.get("entropy_rate")[ids][interior], gradient, ids, interior


def test_reconstruction_removes_the_viscosity_of_a_linear_flow():
    _, plain, _, _, _ = linear_flow_entropy_rate("none")
    sim, reconstructed, gradient, ids, interior = linear_flow_entropy_rate("limited")
    # The stored gradient is the linearly exact one, so v_i* = v_j* for every pair but close ones
    # (Rosswog's damping keeps some viscosity between particles closer than the mean spacing).
    np.testing.assert_allclose(sim.get("velocity_gradient")[ids][interior], np.tile(gradient.ravel(), (interior.sum(), 1)),
                               atol=1e-10)
    assert plain.min() > 0
    assert reconstructed.min() >= 0  # viscosity only heats
    assert reconstructed.mean() < 0.05 * plain.mean(), (reconstructed.mean(), plain.mean())


def test_reconstruction_keeps_the_shock_and_removes_shear_dissipation():
    # The limiter gives full viscosity across the Sod shock: the same accuracy as without it. With the
    # kernel gradient, so that viscosity is the only entropy source (the integral gradient's has either sign).
    errors = {}
    for reconstruction in ("none", "limited"):
        sim = Simulation.from_config(CONFIGS / "sod.toml", overrides=[
            "scene.resolution=200", f"physics.viscosity.reconstruction={reconstruction}", "run.device=cpu",
            "smoothing.gradient=kernel"])
        a0 = sim.get("entropy").copy()
        ids0 = np.argsort(sim.get("particle_id"))
        sim.advance_to(0.2)
        x = sim.get("position")[:, 0]
        rho_exact, _, _ = sim.scene.exact_solution.sample(x, 0.2)
        window = (x >= 0.1) & (x <= 0.9)
        errors[reconstruction] = np.mean(np.abs(sim.get("density")[window] - rho_exact[window]))
        ids = np.argsort(sim.get("particle_id"))
        assert np.all(sim.get("entropy")[ids] >= a0[ids0] * (1 - 1e-12))  # the second law, pair by pair
        # The post-shock entropy: A = P / rho^gamma of the exact state behind the shock.
        behind = (x > 0.72) & (x < SOD_SHOCK - 0.03)
        exact_a = 0.30313 / 0.26557 ** 1.4
        assert abs(np.median(sim.get("entropy")[behind]) / exact_a - 1) < 0.03
    assert errors["limited"] < 1.1 * errors["none"], errors
    # A smooth shear layer: constant alpha dissipates; the reconstruction leaves little of it.
    inviscid = kinetic_energy_loss(shear_flow(None))
    plain = kinetic_energy_loss(shear_flow("none")) - inviscid
    reconstructed = kinetic_energy_loss(shear_flow("none", reconstruction="limited")) - inviscid
    assert abs(reconstructed) < 0.2 * plain, (plain, reconstructed)
