"""Stability at the extremes: strong shocks, near-vacuum, large density contrasts at a contact, gamma near 1
and far from it, time steps far from the usual CFL number, tiny particle counts and gas leaving an open
domain. Each test states the numbers it was calibrated on (Warp 1.20.1, CPU); bounds sit ~30% above
the measured errors unless said otherwise.

Not repeated here (tests/scenes/test_initial_conditions.py, tests/run/test_cli.py): rejected particle
data, one and two particles, coincident particles, the NaN guard's message and the exit code 3 of a
1D run. The largest stable CFL numbers come from validation/cfl_limits.py.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from conftest import CONFIGS

from warp_sph.analysis.sedov import SedovSolution
from warp_sph.cli import EXIT_NON_FINITE, main
from warp_sph.io.vtk import read_snapshot
from warp_sph.simulation import NonFiniteStateError, Simulation
from warp_sph.validation.metrics import peak_radius, radial_distance, radial_profile

SIGNAL_VELOCITY = {"model": "signal_velocity", "alpha": 1.0, "beta": 3.0}
MONAGHAN_GINGOLD = {"model": "monaghan_gingold", "alpha": 1.0, "beta": 2.0}


def assert_healthy(sim, fields=("position", "velocity", "entropy", "density", "pressure")):
    """Every field finite; density and pressure strictly positive (the NaN guard does not check P > 0)."""
    for name in fields:
        values = sim.get(name)
        assert np.all(np.isfinite(values)), f"{name} not finite at t = {sim.time}: {values[~np.isfinite(values)][:5]}"
    assert np.all(sim.get("density") > 0.0), f"non-positive density at t = {sim.time}"
    assert np.all(sim.get("pressure") > 0.0), f"non-positive pressure at t = {sim.time}"


def riemann_l1(sim, lo=0.1, hi=0.9):
    """Mean |rho - rho_exact| over the particles in lo <= x <= hi (the README's Sod metric), and the count."""
    x = sim.get("position")[:, 0]
    window = (x >= lo) & (x <= hi)
    rho_exact, _, p_exact = sim.scene.exact_solution.sample(x[window], sim.time)
    l1_rho = float(np.mean(np.abs(sim.get("density")[window] - rho_exact)))
    l1_p = float(np.mean(np.abs(sim.get("pressure")[window] - p_exact)))
    return l1_rho, l1_p, int(window.sum())


def run_config(name, overrides, t_end=None):
    sim = Simulation.from_config(CONFIGS / name, overrides=overrides, device="cpu")
    assert sim.advance_to(t_end if t_end is not None else sim.scene.config.time.t_end)
    return sim


# --- 1. strong shocks -----------------------------------------------------------------------------

# Toro (2009) tests 3 (pressure ratio 1e5, left blast) and 5 (two colliding strong shocks) at
# resolution 200 (308 / 494 particles), their configs otherwise (adaptive h, Monaghan-Gingold, RK2).
# Measured L1 density over [0.1, 0.9]: test 3 0.0792 (0.153 at resolution 100), test 5 0.151
# (0.275 at 100); minimum density 0.576 / 4.15 (the outermost frozen buffer particles of test 5, whose
# neighbourhood is one-sided), minimum pressure 0.00598 / 27.6. Largest pressure over the largest
# exact one: 1.028 (test 3, in the rarefaction's head) / 1.408 (test 5: one particle at the contact,
# 14.3 | 31.0, standard SPH's pressure blip; its neighbours are within 0.5% of p* = 1691.6).
STRONG_SHOCKS = {"toro_3.toml": (0.103, 1.1), "toro_5.toml": (0.197, 1.8)}


@pytest.mark.parametrize("config", [pytest.param(c, marks=pytest.mark.slow) if c == "toro_5.toml" else c
                                    for c in STRONG_SHOCKS])
def test_strong_shock_stays_finite_positive_and_accurate(config):
    sim = run_config(config, ["scene.resolution=200"])
    assert_healthy(sim)
    l1, _, count = riemann_l1(sim)
    assert count >= 150
    l1_bound, overshoot_bound = STRONG_SHOCKS[config]
    assert l1 < l1_bound, f"{config}: L1(rho) = {l1:.4g}"
    exact = sim.scene.exact_solution
    p_max = max(exact.left.pressure, exact.right.pressure, exact.star_pressure)
    assert sim.get("pressure").max() < overshoot_bound * p_max


def test_sedov_2d_point_blast_radius():
    """configs/sedov_2d.toml at resolution 32 (1024 particles, h = 1.2/32): the energy sits in the 16
    particles within one kernel support (2h = 0.075) of the centre. At t = 0.05 (81 steps) the shock
    radius (peak of the radially binned density, bins one spacing wide) is 0.2130 against the exact
    0.2245 (-5.1%; -2.6% at resolution 48); total energy drifts by -7.6e-4."""
    sim = Simulation.from_config(CONFIGS / "sedov_2d.toml", overrides=["scene.resolution=32", "time.t_end=0.05"],
                                 device="cpu")
    hot = sim.get("entropy") > 10.0 * sim.get("entropy").min()
    assert 4 <= hot.sum() <= 20, hot.sum()
    e0 = sim.totals()["total_energy"]
    assert sim.advance_to(0.05)
    assert_healthy(sim)
    s = sim.scene.config.scene
    exact = SedovSolution(2, sim.gamma, energy=s.energy, density=s.density)
    big_r = exact.shock_radius(0.05)
    r = radial_distance(sim.get("position"), sim.scene.info["centre"])
    centres, profile, _ = radial_profile(r, sim.get("density"), 0.5, 16)
    radius = peak_radius(centres, profile)
    assert abs(radius / big_r - 1.0) < 0.15, f"shock radius {radius:.4f}, exact {big_r:.4f}"
    # 6.0e-3 measured (16 hot particles pinned at the h cap, where no grad-h term applies).
    assert abs(sim.totals()["total_energy"] / e0 - 1.0) < 8e-3


# --- 2. near-vacuum ------------------------------------------------------------------------------

def test_toro_2_near_vacuum_stays_positive():
    """Toro test 2 ("123"): two rarefactions leave a near-vacuum, exact star density 0.02185 (p* =
    0.00189). At resolution 800 (1478 particles) the lowest density among the particles with |x - 0.5|
    < 0.25 is 0.02546 = 1.165 x exact, at x = 0.530 (resolutions 200 / 400: 2.65 / 1.64 x: the
    equal-mass particles leave the centre nearly empty, so the minimum converges slowly); minimum
    pressure 0.00235."""
    sim = run_config("toro_2.toml", ["scene.resolution=800"])
    assert_healthy(sim)
    exact = sim.scene.exact_solution
    assert exact.star_density_left == pytest.approx(0.02185, abs=5e-5)
    x, rho = sim.get("position")[:, 0], sim.get("density")
    centre = np.abs(x - 0.5) < 0.25
    k = np.flatnonzero(centre)[np.argmin(rho[centre])]
    ratio = rho[k] / exact.star_density_left
    assert 0.8 < ratio < 1.4, f"min density {rho[k]:.4g} at x = {x[k]:.3f}: {ratio:.3f} x exact"
    assert abs(x[k] - 0.5) < 0.1
    assert sim.get("pressure").min() > 0.5 * exact.star_pressure


# --- 3. large density contrasts at a contact in pressure equilibrium ------------------------------

@pytest.mark.slow
def test_contact_1_to_100_equal_mass_particles_stays_bounded():
    """riemann_1d, rho 1 | 0.01, P = 1, v = 0, adaptive h, resolution 100: equal-mass particles, so the
    light side's spacing is 1 (20 particles in x0 < x < 23) and its h (1.2) is 100 x the dense side's.

    This is standard SPH's worst case, and it is bounded but not quiet: the first light particle's
    kernel reaches into the dense gas (density 2.6 x, pressure 3.9 x too high), it is driven outwards
    at local Mach 0.91 and the dense gas expands into the gap it leaves (pressure down to 0.062 there).
    Measured over t <= 0.1 (one crossing of h_R by the light sound speed): max |v|/c 0.912, live
    pressure in [0.062, 3.90]; outside the interface's kernel and sound reach (|x - x0| > 2 h_R +
    c t) the pressure stays in [0.983, 1.003]. Unequal masses on equal spacing do far better (next test).
    1:1000 this way would take ~9700 particles (the dense buffers are 4 light supports wide) with 10^4
    candidate neighbours each: ~0.4 s a step, thousands of steps, so it is not run here."""
    x0, length, resolution, t_end = 3.0, 23.0, 100, 0.1
    sim = Simulation.from_config(CONFIGS / "sod.toml", overrides=[
        "scene.left={density=1.0, velocity=0.0, pressure=1.0}",
        "scene.right={density=0.01, velocity=0.0, pressure=1.0}",
        f"scene.resolution={resolution}", f"scene.x0={x0}", f"scene.domain=[0.0, {length}]",
        f"time.t_end={t_end}", "smoothing.h_mode=adaptive"], device="cpu")
    x = sim.get("position")[:, 0]
    frozen = sim.get("frozen").astype(bool)
    assert ((x > x0) & (x < length)).sum() >= 20
    h_light = 1.2 * 0.01 ** -1 / resolution
    for t in (0.05, t_end):
        assert sim.advance_to(t)
        assert_healthy(sim)
        x, v = sim.get("position")[:, 0], sim.get("velocity")[:, 0]
        p, c = sim.get("pressure"), sim.get("sound_speed")
        live = ~frozen & (x > 0.0) & (x < length)
        mach = float(np.max(np.abs(v[live]) / c[live]))
        assert mach < 1.2, f"t = {t}: max |v|/c = {mach:.3f}"
        assert 0.02 < p[live].min() and p[live].max() < 6.0, (t, p[live].min(), p[live].max())
        reach = 2.0 * h_light + np.sqrt(1.4 / 0.01) * t
        away = live & ((x < x0 - 2.0 * h_light - np.sqrt(1.4) * t) | (x > x0 + reach))
        assert away.sum() >= 50
        assert np.all(np.abs(p[away] - 1.0) < 0.03), (t, p[away].min(), p[away].max())


@pytest.mark.parametrize("contrast", [100, 1000])
def test_contact_large_contrast_equal_spacing(contrast):
    """A dense slab (rho = 1, 0.25 < x < 0.75) in light gas (rho = 1/contrast) in a periodic box, P = 1,
    v = 0: 100 particles on equal spacing with masses in proportion to the density (from_arrays),
    adaptive h, Monaghan-Gingold viscosity, RK2, to t = 0.1 (5 crossings of the dense side's 2h by its
    sound speed, 150-470 by the light side's). Measured, 1:100 / 1:1000: max |v_i|/c_i 0.073 / 0.077
    (at t = 0.025, the start-up blip, then decaying to 0.037); pressure in [0.533, 2.06] / [0.527, 2.23]
    (the interface particles' blip); more than 0.1 from the interfaces in [0.966, 1.051]."""
    n, gamma = 100, 1.4
    x = (np.arange(n) + 0.5) / n
    rho = np.where((x > 0.25) & (x < 0.75), 1.0, 1.0 / contrast)
    sim = Simulation.from_arrays(
        x.reshape(-1, 1), np.zeros((n, 1)), rho / n, 1.0 / rho**gamma, 1.2 / n, box_lower=[0.0], box_upper=[1.0],
        periodic=[True], gamma=gamma, viscosity=MONAGHAN_GINGOLD, adaptive_h=True, precision="float64", device="cpu",
    )
    for t in (0.025, 0.05, 0.1):
        assert sim.advance_to(t)
        assert_healthy(sim)
        xt, v = sim.get("position")[:, 0], sim.get("velocity")[:, 0]
        p, c = sim.get("pressure"), sim.get("sound_speed")
        mach = float(np.max(np.abs(v) / c))
        assert mach < 0.1, f"t = {t}: max |v|/c = {mach:.3f}"
        assert 0.4 < p.min() and p.max() < 3.0, (t, p.min(), p.max())
        away = np.minimum(np.abs(xt - 0.25), np.abs(xt - 0.75)) > 0.1
        assert np.all(np.abs(p[away] - 1.0) < 0.07), (t, p[away].min(), p[away].max())


# --- 4. gamma near 1 and far from 1.4 --------------------------------------------------------------

# Sod's states with eos.gamma changed (configs/sod.toml, resolution 400, t = 0.2). Measured L1 density /
# pressure over [0.1, 0.9]: gamma 1.01 0.01443 / 0.01373, 5/3 0.01474 / 0.02014, 3.0 0.01649 / 0.02934
# (1.4: 0.01419 / 0.01746).
GAMMAS = {1.01: (0.019, 0.018), 5.0 / 3.0: (0.019, 0.026), 3.0: (0.021, 0.038)}


@pytest.mark.parametrize("gamma", list(GAMMAS), ids=["1.01", "5/3", "3.0"])
def test_sod_other_gammas(gamma):
    sim = run_config("sod.toml", ["scene.resolution=400", f"eos.gamma={gamma!r}"])
    assert sim.gamma == gamma
    assert_healthy(sim)
    l1_rho, l1_p, count = riemann_l1(sim)
    assert count > 150
    bound_rho, bound_p = GAMMAS[gamma]
    assert l1_rho < bound_rho and l1_p < bound_p, f"gamma {gamma}: L1 rho {l1_rho:.4g}, L1 p {l1_p:.4g}"


# --- 5. time steps ---------------------------------------------------------------------------------

# validation/cfl_limits.py: the largest stable CFL is 2.77 for leapfrog (this sound wave) and 1.90 for
# RK2 (viscous Sod at resolution 200, where max |v| overshoots first).
WAVE_N, WAVE_DELTA = 64, 0.01


def sound_wave(**options):
    """1D periodic standing sound wave: rho = 1, P = 0.6, gamma = 5/3 (c = 1), v = delta sin(2 pi x)."""
    x = (np.arange(WAVE_N) + 0.5) / WAVE_N
    v = WAVE_DELTA * np.sin(2.0 * np.pi * x)
    options.setdefault("integrator", "leapfrog")
    return Simulation.from_arrays(
        x.reshape(-1, 1), v.reshape(-1, 1), np.full(WAVE_N, 1.0 / WAVE_N), np.full(WAVE_N, 0.6), 1.2 / WAVE_N,
        box_lower=[0.0], box_upper=[1.0], periodic=[True], gamma=5.0 / 3.0, precision="float64", device="cpu",
        **options,
    )


def sod(cfl):
    return Simulation.from_config(CONFIGS / "sod.toml", overrides=["scene.resolution=200", f"time.cfl={cfl}"],
                                  device="cpu")


def test_leapfrog_well_inside_the_stable_cfl_range():
    """CFL 0.5 (the limit is 2.77): after one period (t = 1) the wave is back to its initial velocity up to
    the SPH dispersion error; measured mean |v - v0| / delta 0.0122 (the same at CFL 0.05), energy error
    6.1e-6 of the kinetic energy (leapfrog: bounded, ~C^2)."""
    sim = sound_wave(cfl=0.5)
    v0 = sim.get("velocity")[:, 0].copy()
    e0 = sim.totals()
    assert sim.advance_to(1.0)
    assert_healthy(sim)
    assert np.mean(np.abs(sim.get("velocity")[:, 0] - v0)) / WAVE_DELTA < 0.016
    assert abs(sim.totals()["total_energy"] - e0["total_energy"]) / e0["kinetic_energy"] < 1e-4


def test_rk2_well_inside_the_stable_cfl_range():
    """Viscous Sod, CFL 0.5 (the limit is 1.90): measured L1 density 0.0270 (0.0273 at CFL 0.05), max |v|
    0.996 (0.998 at CFL 0.05; exact 0.9275)."""
    sim = sod(0.5)
    assert sim.integrator.scheme == "rk2"
    assert sim.advance_to(0.2)
    assert_healthy(sim)
    l1, _, _ = riemann_l1(sim)
    assert l1 < 0.035
    assert np.abs(sim.get("velocity")).max() < 1.11


def _advance_far_above_limit(sim, t_end, max_steps):
    """Either the run reaches t_end and every field is finite, or it stops with NonFiniteStateError /
    RuntimeError carrying a message. Returns the outcome for the caller's checks."""
    try:
        finished = sim.advance_to(t_end, max_steps=max_steps)
    except (NonFiniteStateError, RuntimeError) as err:
        message = str(err)
        assert message and ("non-finite" in message or "time step" in message), message
        if isinstance(err, NonFiniteStateError):
            assert f"step {err.step}" in message and f"particle_id={err.particle_id}" in message
        return "raised"
    # No exception: nothing may be NaN/Inf, whatever the state looks like.
    for name in ("position", "velocity", "entropy", "density", "pressure", "smoothing_length"):
        assert np.all(np.isfinite(sim.get(name))), f"{name} is non-finite but no error was raised"
    assert finished, (
        f"the run neither finished nor failed: after {sim.step_count} steps t = {sim.time:.6g} of {t_end}, "
        f"dt = {sim.dt:.3g}, max |v| = {np.abs(sim.get('velocity')).max():.3g} (the time step collapsed "
        f"without an error: without max_steps this never returns)")
    return "finished"


def test_leapfrog_far_above_the_stable_cfl_never_returns_nan_silently():
    """CFL 8 (2.9 x the limit): measured: finishes t = 1 in 29 steps, state finite but blown up (max |v|
    3.1 for an amplitude of 0.01): 'bounded' only in the sense of finite."""
    sim = sound_wave(cfl=8.0)
    assert _advance_far_above_limit(sim, 1.0, max_steps=2000) in ("finished", "raised")


def test_rk2_far_above_the_stable_cfl_stops_or_finishes():
    """CFL 5 (2.6 x the limit; CFL 4, 8 and 10 stall the same way, CFL 2-3.5 finish with overshoots)."""
    sim = sod(5.0)
    _advance_far_above_limit(sim, 0.2, max_steps=400)


@pytest.mark.parametrize("build", ["leapfrog_wave", "rk2_sod"])
def test_tiny_fixed_dt_advances_exactly(build):
    dt, n = 1e-7, 5
    if build == "leapfrog_wave":
        sim = sound_wave(fixed_dt=dt)
    else:
        sim = Simulation.from_config(CONFIGS / "sod.toml", overrides=["scene.resolution=100", f"time.dt={dt}"],
                                     device="cpu")
    x0 = sim.get("position").copy()
    v0 = np.abs(sim.get("velocity")).max()
    a0 = np.abs(sim.get("acceleration")).max()
    sim.step(n)
    expected = 0.0
    for _ in range(n):
        expected += dt  # the device clock adds dt in float64, exactly as here
    assert sim.time == expected and sim.time == pytest.approx(n * dt, rel=1e-14)
    assert sim.step_count == n and sim.dt == dt
    assert_healthy(sim)
    # Positions moved by about (|v| + |a| n dt) n dt: measured 5e-9 (wave), 2.3e-12 (Sod, at rest).
    moved = np.abs(sim.get("position") - x0).max()
    assert moved <= 1.1 * (v0 + a0 * n * dt) * n * dt + 1e-15
    assert sim.advance_to(3 * n * dt) and sim.time == 3 * n * dt


@pytest.fixture(scope="module")
def huge_dt_run(tmp_path_factory):
    """sedov_2d (2D, adaptive h, float32, RK2) at resolution 16 with time.dt = 1 (CFL ~ 10^2 on the hot
    particles) and snapshots every 1: measured non-finite at step 3 (t = 3), after snapshots at t = 0, 1, 2."""
    out = tmp_path_factory.mktemp("huge_dt") / "run"
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        rc = main(["run", str(CONFIGS / "sedov_2d.toml"), "--out", str(out), "--quiet",
                   "--set", "scene.resolution=16", "--set", "time.t_end=10", "--set", "output.interval=1",
                   "--set", "time.dt=1"])
    entries = [(float(ds.get("timestep")), ds.get("file"))
               for ds in ET.parse(out / "sim.pvd").getroot().iter("DataSet")]
    return rc, stderr.getvalue(), out, entries


def test_cli_huge_fixed_dt_exits_3_with_readable_snapshots(huge_dt_run):
    rc, err, out, entries = huge_dt_run
    assert rc == EXIT_NON_FINITE, err
    assert "run stopped" in err and "non-finite" in err and "particle_id=" in err
    assert entries and entries[0][0] == 0.0 and 2 <= len(entries) < 10
    assert [t for t, _ in entries] == [float(k) for k in range(len(entries))]
    for t, rel in entries:
        positions, data, t_file = read_snapshot(out / rel)
        assert t_file == t and positions.shape == (256, 3)
        assert np.all(np.isfinite(positions))
        for name in ("density", "velocity", "entropy", "smoothing_length", "mass"):
            assert len(data[name]) == 256 and np.all(np.isfinite(data[name])), (rel, name)
    metadata = json.loads((out / "metadata.json").read_text())
    assert "non-finite" in metadata["failed"] and metadata["last_good_time"] == entries[-1][0]


def test_cli_huge_fixed_dt_snapshots_hold_no_inf(huge_dt_run):
    _, _, out, entries = huge_dt_run
    for _, rel in entries:
        _, data, _ = read_snapshot(out / rel)
        for name, values in data.items():
            assert np.all(np.isfinite(values)), (rel, name)


# --- 6. particle counts ----------------------------------------------------------------------------

def five_particles(**options):
    rng = np.random.default_rng(1)
    positions, velocities = rng.uniform(0.0, 1.0, (5, 2)), rng.normal(0.0, 0.3, (5, 2))
    return Simulation.from_arrays(positions, velocities, np.full(5, 0.2), np.ones(5), 0.2, box_lower=[0.0, 0.0],
                                  box_upper=[1.0, 1.0], periodic=[True, True], device="cpu", **options)


def test_five_particles_in_a_2d_periodic_box_uniform_h():
    """5 particles (a kernel wants ~20 in 2D) in the unit periodic square, h = 0.2 (support 0.4 < half
    the box), inviscid leapfrog to t = 1: measured 138 steps, |dE/E| 8.4e-4, momentum to 1e-7."""
    sim = five_particles(integrator="leapfrog")
    e0 = sim.totals()
    assert sim.advance_to(1.0)
    assert_healthy(sim)
    e1 = sim.totals()
    assert abs(e1["total_energy"] / e0["total_energy"] - 1.0) < 3e-3
    assert abs(e1["momentum_x"] - e0["momentum_x"]) < 1e-5 and abs(e1["momentum_y"] - e0["momentum_y"]) < 1e-5


def test_five_particles_adaptive_h_is_capped_by_the_box():
    """Adaptive h would want h = 1.2 sqrt(0.2) = 0.54; the periodic box caps it just below L / (2 support)
    = 0.25 and the run stays finite (measured: every h at 0.2499997, density 1.46-2.75 instead of the
    mean 1, t = 1 in 128 steps). Energy is not conserved at the cap: see the xfail below."""
    sim = five_particles(adaptive_h=True, viscosity=SIGNAL_VELOCITY)
    p0 = sim.totals()["momentum_x"]
    h_limit = sim.solver.h_limit
    assert h_limit == pytest.approx(0.25, rel=1e-5)
    assert sim.advance_to(1.0)
    assert_healthy(sim)
    h = sim.get("smoothing_length")
    assert np.all(h <= h_limit * (1 + 1e-6)) and np.all(h > 0.99 * h_limit)
    assert abs(sim.totals()["momentum_x"] - p0) < 1e-5


def test_five_particles_adaptive_h_at_the_cap_conserves_energy():
    sim = five_particles(adaptive_h=True, viscosity=SIGNAL_VELOCITY)
    e0 = sim.totals()["total_energy"]
    assert sim.advance_to(1.0)
    assert abs(sim.totals()["total_energy"] / e0 - 1.0) < 1e-2


def test_h_cap_hits_are_counted():
    sim = five_particles(adaptive_h=True, viscosity=SIGNAL_VELOCITY)
    sim.step(3)
    assert sim.solver.h_cap_hits > 0


def test_1d_periodic_box_too_small_for_the_interaction_radius():
    x = np.array([[0.1], [0.4], [0.7]])
    common = dict(box_lower=[0.0], box_upper=[1.0], periodic=[True], precision="float64", device="cpu")
    # Uniform h = 0.3: support 0.6, so the box (1) is shorter than two interaction radii (1.2).
    with pytest.raises(ValueError, match=r"periodic axis 0 of length 1 is shorter than two interaction radii "
                                         r"\(1\.2\): use more particles or a smaller eta"):
        Simulation.from_arrays(x, np.zeros((3, 1)), np.full(3, 1 / 3), np.ones(3), 0.3, integrator="leapfrog",
                               **common)
    # At exactly half the box it is accepted.
    Simulation.from_arrays(x, np.zeros((3, 1)), np.full(3, 1 / 3), np.ones(3), 0.25, integrator="leapfrog", **common)
    # Adaptive h starting too large is capped instead (h = 0.25 (1 - 1e-6)), and runs.
    sim = Simulation.from_arrays(x, np.zeros((3, 1)), np.full(3, 1 / 3), np.ones(3), 0.4, adaptive_h=True,
                                 viscosity=MONAGHAN_GINGOLD, **common)
    assert np.all(sim.get("smoothing_length") < 0.25)
    assert sim.advance_to(0.5)
    assert_healthy(sim)


# --- 7. gas leaving an open domain -----------------------------------------------------------------

def test_blob_expanding_out_of_an_open_box():
    """Open axes are unbounded: the box only sizes the neighbour grid (particles beyond it alias onto its
    cells, which costs time but not correctness) and, with adaptive h, the grid's cells grow with h.
    A 16 x 16 square of gas (rho = 1, P = 1, gamma = 5/3, c = 1.29) in 0.25 < x, y < 0.75 of the box
    [0, 1]^2, open on both axes, surrounded by vacuum, expands: measured at t = 1 (94 steps), 240 of 256
    particles outside the box, extent [-1.75, 2.75], max speed 2.34 (below the planar escape speed
    2c/(gamma - 1) = 3.87), momentum 3e-9, h 0.037 -> 0.51; |dE/E| 4.7e-3 stopping at t = 0.25 and 1
    (RK2's error, set by the last, long steps: 3.9e-4 when stopping at 0.1, 0.25, 0.5 and 1)."""
    n = 16
    axis = 0.25 + (np.arange(n) + 0.5) * 0.5 / n
    positions = np.stack(np.meshgrid(axis, axis, indexing="ij"), axis=-1).reshape(-1, 2)
    count, gamma = len(positions), 5.0 / 3.0
    sim = Simulation.from_arrays(
        positions, np.zeros((count, 2)), np.full(count, 0.25 / count), np.ones(count), 1.2 * 0.5 / n,
        box_lower=[0.0, 0.0], box_upper=[1.0, 1.0], periodic=[False, False], gamma=gamma, adaptive_h=True,
        viscosity=SIGNAL_VELOCITY, device="cpu",
    )
    e0 = sim.totals()
    for t in (0.25, 1.0):
        assert sim.advance_to(t)
        assert_healthy(sim)
    x = sim.get("position")
    outside = ((x < 0.0) | (x > 1.0)).any(axis=1)
    assert outside.sum() > 0.8 * count
    assert x.min() < -1.0 and x.max() > 2.0
    speed = np.linalg.norm(sim.get("velocity"), axis=1)
    assert speed.max() < 2.0 * math.sqrt(gamma) / (gamma - 1.0)
    e1 = sim.totals()
    assert e1["mass"] == pytest.approx(e0["mass"], rel=1e-6)
    assert abs(e1["total_energy"] / e0["total_energy"] - 1.0) < 6e-3
    assert abs(e1["momentum_x"]) < 1e-6 and abs(e1["momentum_y"]) < 1e-6
    assert sim.get("smoothing_length").max() > 5.0 * 1.2 * 0.5 / n
