"""The end-of-run conservation line tells the truth: boundary work and external forces are accounted
for (warp_sph.budget), what is left is normalised by a meaningful scale, and a quantity that should be
conserved and is not gets a warning."""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

import numpy as np
import pytest

from warp_sph import budget as budgets
from warp_sph.budget import RESIDUAL_TOLERANCE
from warp_sph.config import load_config
from warp_sph.progress import format_summary
from warp_sph.runner import run_config, write_run
from warp_sph.simulation import Simulation

CONFIGS = Path(__file__).resolve().parents[2] / "configs"


def summary_of(name, overrides, tmp_path):
    config = load_config(CONFIGS / f"{name}.toml", overrides=["run.device=cpu", *overrides])
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        summary = run_config(config, output_directory=tmp_path / name, log=None)
    return summary, err.getvalue()


def test_sod_push_of_the_end_buffers_is_accounted(tmp_path):
    """The frozen ends push with (P_L - P_R) per unit area: 0.9 t = 0.18 by t = 0.2 (today: reported as a
    momentum error of 0.18 'relative to nothing')."""
    summary, err = summary_of("sod", ["scene.resolution=100"], tmp_path)
    # The SPH push of a lattice is (P_L - P_R) up to the discretisation: 0.1796 at 100 per length.
    assert summary.budget["momentum_x"] == pytest.approx((1.0 - 0.1) * 0.2, rel=5e-3)
    assert summary.budget["total_energy"] == 0.0, "buffers at rest do no work"
    change = summary.final_totals["momentum_x"] - summary.initial_totals["momentum_x"]
    # What the host checks sample of the push is integrated by the trapezoid: exact up to its own bound.
    assert abs(change - summary.budget["momentum_x"]) <= summary.budget_uncertainty["momentum_x"] + 1e-14
    assert summary.budget_uncertainty["momentum_x"] < 1e-4 * abs(change)
    assert abs(summary.conservation["momentum_x"]) < RESIDUAL_TOLERANCE["momentum"]
    assert summary.violations == [] and "warning" not in err
    text = "\n".join(format_summary(summary))
    assert "accounted for: the push and work of the frozen particles: momentum (x) [0.18" in text


def test_moving_buffers_work_is_accounted(tmp_path):
    """Toro's test 5: the buffers move with the gas and do work P u: (P_L u_L - P_R u_R) t = 326 by
    t = 0.035 (today: a 'total energy error' of 0.084)."""
    summary, err = summary_of("toro_5", ["scene.resolution=100"], tmp_path)
    left, right = (460.894, 19.5975), (46.0950, -6.19633)
    work = (left[0] * left[1] - right[0] * right[1]) * 0.035
    assert summary.budget["total_energy"] == pytest.approx(work, rel=1e-3)
    assert summary.budget["momentum_x"] == pytest.approx((left[0] - right[0]) * 0.035, rel=1e-3)
    assert abs(summary.conservation["total_energy"]) < 1e-4
    assert abs(summary.conservation["momentum_x"]) < RESIDUAL_TOLERANCE["momentum"]
    assert summary.violations == []


def test_uniform_gravity_puts_in_M_g_t_and_the_energy_keeps_its_potential(tmp_path):
    """Gas falling freely (periodic in x, open in y, no walls): momentum changes by M g t exactly, the
    total energy with the potential is conserved."""
    n = 20
    x = (np.arange(n) + 0.5) / n
    X, Y = np.meshgrid(x, x, indexing="ij")
    positions = np.stack([X.ravel(), Y.ravel()], axis=1)
    masses = np.full(n * n, 1.0 / n**2)
    sim = Simulation.from_arrays(positions, np.zeros_like(positions), masses, np.ones(n * n), 1.2 / n,
                                 box_lower=[0.0, -2.0], box_upper=[1.0, 3.0], periodic=[True, False],
                                 gravity={"external": "uniform", "g": [0.0, -0.5]}, precision="float64",
                                 device="cpu")
    summary = write_run(sim, tmp_path / "fall", t_end=0.2, interval=0.05)
    assert summary.budget["momentum_y"] == pytest.approx(1.0 * -0.5 * 0.2, rel=1e-12)
    change = summary.final_totals["momentum_y"] - summary.initial_totals["momentum_y"]
    assert change == pytest.approx(-0.1, rel=1e-10)
    assert abs(summary.conservation["momentum_y"]) < 1e-12
    assert abs(summary.conservation["total_energy"]) < RESIDUAL_TOLERANCE["energy"]
    assert "uniform gravity" in summary.budget_description


def test_walls_holding_gas_against_gravity(tmp_path):
    """Rayleigh-Taylor: the frozen walls hold the gas up against gravity; the budget takes both, so the
    momentum residual is within the tolerance plus the budget's own uncertainty (today: -1.25)."""
    summary, err = summary_of("rayleigh_taylor", ["scene.resolution=16", "time.t_end=0.3"], tmp_path)
    assert summary.violations == [], summary.violations
    assert "frozen particles" in summary.budget_description and "uniform gravity" in summary.budget_description
    change = summary.final_totals["momentum_y"] - summary.initial_totals["momentum_y"]
    assert abs(change - summary.budget["momentum_y"]) < 0.05 * abs(change) + 1e-9


def test_sedov_energy_gain_at_the_shipped_cfl_is_flagged(tmp_path):
    """Sedov 2D gains 0.2 % of its energy in the first interval at time.cfl = 0.25: a warning naming the
    interval and time.cfl; at 0.1 it keeps 4e-5 and nothing is said."""
    args = ["scene.resolution=32", "time.t_end=0.02", "output.interval=0.02"]
    summary, err = summary_of("sedov_2d", args, tmp_path / "coarse")
    assert 1e-3 < summary.conservation["total_energy"] < 1e-2  # 2.1e-3 with the Cullen-Dehnen switch
    assert "warning: total energy changed by +0.00" in err and "between t = 0 and 0.02" in err
    assert "time.cfl = 0.25" in err
    assert [v[0] for v in summary.violations] == ["total_energy"]
    assert "warning: total energy is not conserved" in "\n".join(format_summary(summary))
    # Kept in the run directory: metadata.json's warnings and conservation figures, run.log as printed.
    run = tmp_path / "coarse" / "sedov_2d"
    meta = json.loads((run / "metadata.json").read_text())
    warning = next(line for line in err.splitlines() if "warning: total energy changed" in line)
    assert meta["warnings"] == summary.warnings == [warning]
    assert meta["conservation"]["residuals"]["total_energy"] == summary.conservation["total_energy"]
    assert [v["quantity"] for v in meta["conservation"]["violations"]] == ["total_energy"]
    assert meta["summary"] == format_summary(summary)
    log = (run / "run.log").read_text().splitlines()
    assert warning in log and log[-len(meta["summary"]):] == meta["summary"]
    summary, err = summary_of("sedov_2d", args + ["time.cfl=0.1"], tmp_path / "fine")
    assert abs(summary.conservation["total_energy"]) < 1e-4
    assert "warning" not in err and summary.violations == []


def test_momentum_scale_is_meaningful_for_gas_at_rest(tmp_path):
    """Sod starts at rest: the momentum scale is sum m (|v| + c), the mass times the sound speed, not 0."""
    summary, _ = summary_of("sod", ["scene.resolution=100", "time.t_end=0.02"], tmp_path)
    sim = Simulation.from_config(CONFIGS / "sod.toml", overrides=["scene.resolution=100", "time.t_end=0.02"],
                                 device="cpu")
    expected = float(np.sum(sim.get("mass") * sim.get("sound_speed")))
    assert summary.scales["momentum"] >= expected * (1 - 1e-12)
    assert summary.scales["energy"] == pytest.approx(summary.initial_totals["thermal_energy"], rel=1e-3)


def test_energy_advice_under_a_fixed_time_step():
    """With time.dt fixed, a coarse step is lowered through time.dt (time.cfl has no effect then)."""
    from warp_sph.progress import smaller_step_advice

    assert smaller_step_advice(None, 0.25) == "a smaller time.cfl (time.cfl = 0.25)"
    assert smaller_step_advice(1e-3, 0.25) == "a smaller time.dt (time.dt = 0.001 is fixed: time.cfl does not set it)"


def test_energy_is_judged_against_its_scale_at_t0(tmp_path):
    """Self-gravity: the collapse deepens |E_pot|, so the energy scale grows; the run's residual is
    divided by the scale at t = 0 (the interval warnings use the same), not the larger one at the end,
    which kept a 4.3e-3 error of an Evrard run below the 1e-3 tolerance."""
    summary, _ = summary_of("evrard", ["scene.resolution=8", "time.t_end=0.3", "output.interval=0.3"], tmp_path)
    initial = budgets.energy_scale(summary.initial_totals, self_gravity=True)
    final = budgets.energy_scale(summary.final_totals, self_gravity=True)
    assert final > initial * 1.01  # the collapse has begun
    assert summary.scales["energy"] == initial
    change = summary.final_totals["total_energy"] - summary.initial_totals["total_energy"]
    assert summary.conservation["total_energy"] == pytest.approx(change / initial, rel=1e-9, abs=1e-15)
