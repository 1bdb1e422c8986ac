"""Sod shock tube (configs/sod.toml) against the exact Riemann solution at t = 0.2: L1 density error
and its convergence, shock position, positivity, and the frozen buffers."""

import numpy as np
import pytest

from warp_sph.simulation import Simulation

T_END = 0.2
RESOLUTIONS = (200, 400, 800)
# L1 density error over 0.1 <= x <= 0.9; measured 0.0272, 0.0142, 0.0071 -> bounds ~25% above.
L1_BOUNDS = {200: 0.034, 400: 0.018, 800: 0.009}


@pytest.fixture(scope="module")
def sod_runs(configs_dir):
    runs = {}
    for resolution in RESOLUTIONS:
        sim = Simulation.from_config(
            configs_dir / "sod.toml", overrides=["run.device=cpu", f"scene.resolution={resolution}"]
        )
        initial = {name: sim.get(name) for name in ("position", "velocity", "entropy", "frozen")}
        assert sim.advance_to(T_END)
        runs[resolution] = (sim, initial)
    return runs


def _live(sim):
    x = sim.get("position")[:, 0]
    return x, (x >= 0.1) & (x <= 0.9)


def _l1_density_error(sim):
    x, window = _live(sim)
    rho_exact, _, _ = sim.scene.exact_solution.sample(x[window], T_END)
    return float(np.mean(np.abs(sim.get("density")[window] - rho_exact)))


@pytest.mark.parametrize("resolution", RESOLUTIONS)
def test_l1_density_error_is_small(sod_runs, resolution):
    sim, _ = sod_runs[resolution]
    assert sim.time == T_END
    _, window = _live(sim)
    assert window.sum() > 0.5 * resolution * 0.4  # the window holds the fan, plateaus and shock
    error = _l1_density_error(sim)
    assert error < L1_BOUNDS[resolution], f"L1(rho) = {error:.4g} at resolution {resolution}"


def test_l1_density_error_converges(sod_runs):
    errors = [_l1_density_error(sod_runs[r][0]) for r in RESOLUTIONS]
    for coarse, fine in zip(errors, errors[1:]):
        assert coarse / fine > 1.6, f"L1 errors {errors} for resolutions {RESOLUTIONS}"


@pytest.mark.parametrize("resolution", RESOLUTIONS)
def test_shock_position(sod_runs, resolution):
    sim, _ = sod_runs[resolution]
    exact = sim.scene.exact_solution
    x_shock = exact.x0 + exact.wave_speeds()["right_shock"] * T_END
    assert x_shock == pytest.approx(0.5 + 1.7522 * T_END, abs=1e-4)
    # Where density, sorted by x, last exceeds the midpoint of the post- and pre-shock densities
    # (0.195: well above the 0.125 ahead and well below the 0.266 behind), interpolated linearly.
    threshold = 0.5 * (exact.star_density_right + exact.right.density)
    x = sim.get("position")[:, 0]
    order = np.argsort(x)
    xs, rho = x[order], sim.get("density")[order]
    k = int(np.nonzero(rho > threshold)[0].max())
    assert k + 1 < len(xs)
    x_measured = xs[k] + (rho[k] - threshold) / (rho[k] - rho[k + 1]) * (xs[k + 1] - xs[k])
    h = float(sim.get("smoothing_length").max())
    assert abs(x_measured - x_shock) < 2.0 * h, f"shock at {x_measured:.4f}, exact {x_shock:.4f}, h = {h}"
    # measured within 0.13 h at every resolution: a tighter guard against a drifting shock speed
    assert abs(x_measured - x_shock) < 0.3 * h, f"shock at {x_measured:.4f}, exact {x_shock:.4f}, h = {h}"


@pytest.mark.parametrize("resolution", RESOLUTIONS)
def test_pressure_positive_and_buffers_frozen(sod_runs, resolution):
    sim, initial = sod_runs[resolution]
    pressure = sim.get("pressure")
    assert np.all(np.isfinite(pressure)) and np.all(pressure > 0.0)
    assert np.all(sim.get("density") > 0.0)
    frozen = initial["frozen"].astype(bool)
    x0 = initial["position"][:, 0]
    assert np.any(frozen & (x0 < 0.0)) and np.any(frozen & (x0 > 1.0)), "buffers at both ends"
    assert not np.any(frozen & (x0 > 0.0) & (x0 < 1.0))
    np.testing.assert_array_equal(sim.get("frozen"), initial["frozen"])
    # Sod's states are at rest, so the buffers keep position, velocity and entropy exactly.
    np.testing.assert_array_equal(sim.get("position")[frozen], initial["position"][frozen])
    np.testing.assert_array_equal(sim.get("velocity")[frozen], initial["velocity"][frozen])
    np.testing.assert_array_equal(sim.get("entropy")[frozen], initial["entropy"][frozen])
    # ... while the live gas moved: the shock heated it (entropy rose behind the shock).
    live = ~frozen
    assert np.max(np.abs(sim.get("velocity")[live])) > 0.5
    assert np.max(sim.get("entropy")[live] / initial["entropy"][live]) > 1.1
