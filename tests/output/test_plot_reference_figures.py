"""`warp-sph plot` against reference solutions: the hydrostatic atmosphere's height profile over its
isothermal equilibrium (1D and 2D), and the Evrard collapse's energies over the 1D reference solver
(analysis.self_gravity.evrard_reference_1d), scaled to the run's M, R and G."""

from __future__ import annotations

import contextlib
import io
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("matplotlib", reason="matplotlib (the 'plot' extra) is not installed")

from warp_sph.analysis.self_gravity import evrard_potential_energy, evrard_reference_1d  # noqa: E402
from warp_sph.cli import main  # noqa: E402
from warp_sph.config import load_config  # noqa: E402
from warp_sph.io.run_directory import RunDirectory  # noqa: E402
from warp_sph.plot import evrard_energies, evrard_figure, load_run, plot_run, radial_figure  # noqa: E402

REPO = Path(__file__).resolve().parents[2]


def run_cli(*argv: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(list(argv))
    return rc, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def atmosphere_1d(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("atmosphere") / "run"
    rc, _, err = run_cli("run", str(REPO / "configs" / "hydrostatic_atmosphere.toml"), "--out", str(out), "--quiet",
                         "--set", "scene.dimension=1", "--set", "scene.resolution=32", "--set", "physics.gravity.g=[-1.0]",
                         "--set", "time.t_end=0.05", "--set", "output.interval=0.025")
    assert rc == 0, err
    return out


def test_atmosphere_height_profile_over_the_equilibrium(atmosphere_1d, tmp_path):
    summary = plot_run(atmosphere_1d, out=tmp_path)
    assert summary["kinds"] == ["profiles", "radial", "totals"]
    assert [Path(r["file"]).name for r in summary["radial"]] == [f"height_{i:05d}.png" for i in range(3)]
    fig = radial_figure(atmosphere_1d, -1)
    data = fig.warp_sph_info
    assert data["axis"] == "height x" and list(data["panels"]) == ["density", "pressure", "vertical_velocity"]
    density = data["panels"]["density"]
    y = density["exact_r"]
    assert y[0] == 0.0 and y[-1] == 1.0  # the gas column
    np.testing.assert_allclose(density["exact"], np.exp(-y), rtol=1e-12)  # rho0 = 1, H = c^2 / g0 = 1
    np.testing.assert_allclose(data["panels"]["pressure"]["exact"], np.exp(-y), rtol=1e-12)  # P = rho c^2
    # The scene starts in the discrete equilibrium of this profile and stays there.
    assert density["l1"] < 0.02 and data["panels"]["vertical_velocity"]["l1"] < 1e-2
    live = data["live"]
    assert live.sum() < len(live)  # the frozen walls are left out of the profile
    for ax in fig.axes:
        assert {line.get_gid() for line in ax.get_lines()} >= {"binned", "exact"}
    assert fig.axes[-1].get_xlabel() == "height x"


def evrard_run(path: Path, rows: list[dict], overrides=()) -> Path:
    """A run directory of an evrard config with the given totals rows (no snapshots needed)."""
    config = load_config(REPO / "configs" / "evrard.toml", overrides=list(overrides))
    run_dir = RunDirectory(path)
    run_dir.write_config(config.to_dict())
    run_dir.write_metadata({"scene": "evrard"})
    run_dir.write_snapshot(0, 0.0, np.zeros((1, 3)), {"density": np.ones(1)})
    for row in rows:
        run_dir.append_totals(row)
    return path


def test_evrard_energies_over_the_1d_reference(tmp_path):
    out = tmp_path / "run"
    rc, _, err = run_cli("run", str(REPO / "configs" / "evrard.toml"), "--out", str(out), "--quiet",
                         "--set", "scene.resolution=8", "--set", "time.t_end=0.1", "--set", "output.interval=0.05")
    assert rc == 0, err
    summary = plot_run(out, out=tmp_path / "plots", pixels=32)
    assert "evrard" in summary["kinds"] and Path(summary["evrard"]).name == "energies.png"
    fig = evrard_figure(out)
    data = fig.warp_sph_info
    assert data["source"] == "statistics.csv"  # finer than the snapshots
    lines = {line.get_gid(): line for line in fig.axes[0].get_lines()}
    statistics = load_run(out).statistics()
    np.testing.assert_array_equal(lines["run_potential_energy"].get_ydata(), statistics["potential_energy"])
    reference = evrard_reference_1d(shells=800, t_end=0.1, sample_interval=0.002)
    np.testing.assert_allclose(lines["reference_potential_energy"].get_ydata(), reference["potential"], rtol=1e-12)
    np.testing.assert_allclose(lines["reference_total_energy"].get_xdata(), reference["time"], rtol=1e-12)
    # Both start from the sphere's W = -2/3 (the SPH sphere's discreteness and softening: a few per cent).
    assert lines["reference_potential_energy"].get_ydata()[0] == pytest.approx(-2.0 / 3.0, rel=2e-3)
    assert lines["run_potential_energy"].get_ydata()[0] == pytest.approx(-2.0 / 3.0, rel=0.05)


def test_evrard_reference_takes_the_runs_units(tmp_path):
    # M = 2, R = 0.5, G = 1: energies in G M^2 / R = 8, times in sqrt(R^3 / (G M)) = 0.25.
    rows = [{"time": t, "step": k, "mass": 2.0, "momentum_x": 0.0, "momentum_y": 0.0, "momentum_z": 0.0,
             "kinetic_energy": 0.0, "thermal_energy": 0.4, "total_energy": -4.9, "potential_energy": -5.3}
            for k, t in enumerate((0.0, 0.1, 0.2))]
    run = evrard_run(tmp_path / "scaled", rows, ["scene.mass=2.0", "scene.radius=0.5"])
    data = evrard_energies(load_run(run), shells=200)
    assert data["source"] == "totals.csv" and data["units"] == pytest.approx((8.0, 0.25))
    assert data["reference_time"][-1] == pytest.approx(0.2)
    assert data["reference"]["potential_energy"][0] == pytest.approx(evrard_potential_energy(2.0, 0.5), rel=1e-2)
    assert data["reference"]["thermal_energy"][0] == pytest.approx(0.05 * 8.0, rel=1e-9)
