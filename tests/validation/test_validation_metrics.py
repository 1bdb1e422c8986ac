"""Metric functions of the validation runner on synthetic data, plus one tiny Sod validation call."""

import json
import math

import numpy as np
import pytest

from warp_sph.validation import (
    azimuthal_velocity,
    convergence_orders,
    l1_error,
    mass_radius,
    peak_radius,
    radial_distance,
    radial_profile,
    threshold_radius,
    validate_riemann,
)
from warp_sph.validation.report import format_table, json_ready, markdown_report


def test_l1_error_is_the_unnormalised_mean_absolute_difference():
    values = np.array([1.0, 2.0, 4.0, 10.0])
    exact = np.array([1.5, 2.0, 3.0, 0.0])
    assert l1_error(values, exact) == pytest.approx((0.5 + 0.0 + 1.0 + 10.0) / 4)
    mask = np.array([True, True, True, False])
    assert l1_error(values, exact, mask) == pytest.approx(0.5)
    assert math.isnan(l1_error(values, exact, np.zeros(4, bool)))
    assert math.isnan(l1_error([np.nan, 1.0], [0.0, 1.0]))
    with pytest.raises(ValueError):
        l1_error([1.0, 2.0], [1.0])


def test_convergence_orders_recover_a_power_law():
    n = [100, 200, 400]
    errors = [3.0 * k**-1.5 for k in n]
    assert convergence_orders(n, errors) == pytest.approx([1.5, 1.5])
    # doubling: log2(L1(N) / L1(2N))
    assert convergence_orders([200, 400], [0.02, 0.01]) == pytest.approx([1.0])
    # not a doubling: log(e1/e2) / log(N2/N1)
    assert convergence_orders([24, 32], [1.0, (24 / 32) ** 2]) == pytest.approx([2.0])
    orders = convergence_orders([1, 2, 4], [1.0, math.nan, 0.0])
    assert len(orders) == 2 and all(math.isnan(o) for o in orders)
    assert convergence_orders([100], [0.1]) == []


def test_radial_profile_bins_means_and_counts():
    r = np.array([0.05, 0.15, 0.16, 0.35, 0.99, 1.5])
    v = np.array([1.0, 2.0, 4.0, 8.0, 5.0, 100.0])
    centres, means, counts = radial_profile(r, v, r_max=1.0, bins=10)
    assert centres[:2] == pytest.approx([0.05, 0.15])
    assert counts.tolist() == [1, 2, 0, 1, 0, 0, 0, 0, 0, 1]
    assert means[0] == 1.0 and means[1] == pytest.approx(3.0) and math.isnan(means[2]) and means[9] == 5.0


def _particles(rng, dimension, count, r_max):
    # uniform in a disc/ball: r = r_max u^(1/d)
    return r_max * rng.random(count) ** (1.0 / dimension)


def test_peak_radius_finds_a_sedov_like_jump():
    rng = np.random.default_rng(1)
    big_r = 0.317
    r = _particles(rng, 2, 40000, 0.5)
    rho = np.where(r <= big_r, 6.0 * (r / big_r) ** 8, 1.0) + 0.05 * rng.standard_normal(r.size)
    centres, prof, _ = radial_profile(r, rho, 0.5, 50)
    estimate = peak_radius(centres, prof)
    assert abs(estimate - big_r) < 0.01  # one bin
    assert math.isnan(peak_radius(centres, np.full_like(prof, np.nan)))
    # parabola refinement stays within half a bin of the maximum bin
    symmetric = np.array([1.0, 3.0, 5.0, 3.0, 1.0])
    assert peak_radius(np.arange(5.0), symmetric) == pytest.approx(2.0)
    skewed = np.array([1.0, 4.0, 5.0, 3.0, 1.0])
    assert peak_radius(np.arange(5.0), skewed) == pytest.approx(2.0 - 1.0 / 6.0)  # towards the larger neighbour


def test_threshold_radius_finds_a_noh_like_shock_despite_a_central_dip():
    rng = np.random.default_rng(2)
    t = 0.6
    big_r = t / 3.0
    r = _particles(rng, 2, 40000, 0.4)
    rho = np.where(r < big_r, 16.0, 1.0 + t / np.maximum(r, 1e-9))
    rho = np.where(r < 0.03, 5.0, rho)  # wall heating: a density hole at the centre
    centres, prof, _ = radial_profile(r, rho, 0.4, 40)
    estimate = threshold_radius(centres, prof, 0.5 * (16.0 + 4.0))
    assert abs(estimate - big_r) < 0.01
    # linear interpolation between bin centres
    assert threshold_radius([0.0, 1.0, 2.0], [16.0, 12.0, 4.0], 10.0) == pytest.approx(1.25)
    assert math.isnan(threshold_radius([0.0, 1.0], [1.0, 2.0], 10.0))


def test_mass_radius_is_the_radius_of_the_ambient_ball_of_the_selected_mass():
    # a 3D lattice of unit density: the particles within R hold the mass of the ball of radius R
    n = 64
    axis = (np.arange(n) + 0.5) / n - 0.5
    x = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1).reshape(-1, 3)
    r = np.linalg.norm(x, axis=1)
    masses = np.full(len(r), 1.0 / n**3)
    assert mass_radius(masses, r < 0.3, 1.0, 3) == pytest.approx(0.3, rel=0.01)
    assert mass_radius(masses, r < 0.3, 8.0, 3) == pytest.approx(0.15, rel=0.01)
    assert mass_radius([2.0 * math.pi], [True], 2.0, 2) == pytest.approx(1.0)
    assert mass_radius([1.0, 3.0], [False, True], 1.5, 1) == pytest.approx(1.0)
    assert mass_radius([1.0], [False], 1.0, 2) == 0.0
    with pytest.raises(ValueError):
        mass_radius([1.0], [True], 1.0, 4)


def test_azimuthal_velocity_of_a_rigid_rotation():
    rng = np.random.default_rng(3)
    pos = rng.random((200, 2))
    centre = np.array([0.5, 0.5])
    d = pos - centre
    omega = 2.5
    vel = omega * np.stack([-d[:, 1], d[:, 0]], axis=1) + 0.0
    r, vphi = azimuthal_velocity(pos, vel, centre)
    assert r == pytest.approx(radial_distance(pos, centre))
    assert vphi == pytest.approx(omega * r)
    _, vphi_centre = azimuthal_velocity(np.array([[0.5, 0.5]]), np.array([[1.0, 0.0]]), centre)
    assert vphi_centre[0] == 0.0


def test_tiny_sod_validation_end_to_end(device, configs_dir):
    result = validate_riemann("sod", resolutions=[50, 100], device=device, configs_dir=configs_dir)
    assert result["problem"] == "sod" and result["kind"] == "riemann"
    assert result["t_end"] == pytest.approx(0.2)
    runs = result["runs"]
    assert [run["resolution"] for run in runs] == [50, 100]
    for run in runs:
        assert run["finite"] and run["failure"] is None
        assert run["particles"] > 0 and run["steps"] > 0 and run["wall_s"] >= 0.0 and run["measured"] > 0
        for key in ("l1_density", "l1_velocity", "l1_pressure", "min_density", "min_pressure"):
            assert math.isfinite(run[key]), key
        assert run["min_density"] > 0.0 and run["min_pressure"] > 0.0
        assert run["t_reached"] == pytest.approx(0.2)
    assert runs[0]["order_l1_density"] is None and math.isfinite(runs[1]["order_l1_density"])
    assert runs[1]["l1_density"] < runs[0]["l1_density"]
    plot = result["plot"]
    assert plot["resolution"] == 100 and len(plot["x"]) == len(plot["density"])
    # the report pieces accept it: JSON without the numpy plot data, a markdown table with one row per run
    text = json.dumps(json_ready(result))
    assert "plot" not in json.loads(text)
    table = format_table(result)
    assert table.count("\n") == 3 and "L1 rho" in table
    assert "## sod" in markdown_report([result], {"device": device})


def test_a_failed_run_is_recorded_not_raised(device, monkeypatch, configs_dir):
    from warp_sph import NonFiniteStateError, Simulation

    def blow_up(self, t_stop, max_steps=None):
        raise NonFiniteStateError("synthetic blow-up", step=3, time=0.01, particle_id=7)

    monkeypatch.setattr(Simulation, "advance_to", blow_up)
    result = validate_riemann("sod", resolutions=[50], device=device, configs_dir=configs_dir)
    run = result["runs"][0]
    assert run["finite"] is False and "synthetic blow-up" in run["failure"]
    assert math.isnan(run["l1_density"]) and result["plot"] == {}
    assert "run failed" in format_table(result)
    assert json_ready(result)["runs"][0]["l1_density"] is None
