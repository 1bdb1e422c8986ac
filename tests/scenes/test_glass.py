"""Glass initial conditions (warp_sph.glass): relaxed, uniform, isotropic, cached, and on the box scenes."""

import numpy as np
import pytest
from conftest import CONFIGS

from warp_sph.cli import main
from warp_sph.glass import box_positions, glass_path, glass_positions, glass_quality, make_glass
from warp_sph.simulation import Simulation


@pytest.fixture
def glass_dir(tmp_path, monkeypatch):
    monkeypatch.setenv("WARP_SPH_GLASS_DIR", str(tmp_path))
    return tmp_path


def test_a_2d_glass_is_uniform_isotropic_and_not_a_lattice():
    """16^2, 30 cycles (measured: density scatter 0.010, cubic order 0.06 (256 bonds: +-0.05 of noise),
    nearest neighbour at least 0.81 spacings; the lattice 0 / 1 / 1, independent random points
    0.61 / -0.01 / 0.04)."""
    positions = make_glass(2, 16, cycles=30, device="cpu")
    assert positions.shape == (256, 2)
    assert positions.min() >= 0.0 and positions.max() < 1.0
    q = glass_quality(positions, 2, device="cpu")
    assert q["density_scatter"] < 0.02, q
    assert abs(q["cubic_order"]) < 0.15, q
    assert q["min_distance"] > 0.6, q
    lattice = glass_quality(box_positions(2, 16, "cubic", (0.0, 0.0), 1.0), 2, device="cpu")
    assert lattice["cubic_order"] == pytest.approx(1.0) and lattice["min_distance"] == pytest.approx(1.0)


def test_the_glass_is_made_once_and_cached(glass_dir, monkeypatch):
    first = glass_positions(2, 8, device="cpu")
    assert glass_path(2, 8).is_file() and glass_path(2, 8).parent == glass_dir
    import warp_sph.glass as glass

    monkeypatch.setattr(glass, "make_glass", lambda *a, **k: pytest.fail("the cached glass was made again"))
    np.testing.assert_array_equal(glass_positions(2, 8), first)
    scaled = box_positions(2, 8, "glass", (-1.0, -1.0), 2.0)
    np.testing.assert_allclose(scaled, -1.0 + 2.0 * first)


def test_the_cubic_lattice_is_the_scenes_lattice_bit_for_bit():
    """box_positions(..., "cubic", ...) computes the cell centres as the scenes did before (lower +
    (i + 1/2) * size / n), so the shipped configs' results did not change."""
    n, extent = 12, 0.75
    spacing = 2 * extent / n
    axis = -extent + (np.arange(n) + 0.5) * spacing
    expected = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1).reshape(-1, 3)
    assert np.array_equal(box_positions(3, n, "cubic", (-extent,) * 3, 2 * extent), expected)


@pytest.mark.parametrize("config,overrides", [
    ("sedov_2d.toml", ["scene.resolution=8"]),
    ("gresho.toml", ["scene.resolution=8"]),
    ("noh_2d.toml", ["scene.resolution=8", "scene.extent=0.5"]),
])
def test_the_box_scenes_start_on_a_glass(glass_dir, config, overrides):
    sim = Simulation.from_config(CONFIGS / config, overrides=overrides + ["scene.lattice=glass"], device="cpu")
    cubic = Simulation.from_config(CONFIGS / config, overrides=overrides, device="cpu")
    assert sim.state.particle_count == cubic.state.particle_count
    assert not np.allclose(np.sort(sim.get("position")[:, 0]), np.sort(cubic.get("position")[:, 0]))
    assert sim.totals()["mass"] == pytest.approx(cubic.totals()["mass"])
    sim.step()
    assert np.all(np.isfinite(sim.get("density")))


def test_the_glass_command(glass_dir, capsys):
    assert main(["glass", "--dimension", "2", "--resolution", "8", "--device", "cpu", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "wrote" in out and "glass_2d_8.npz" in out and "density scatter" in out
    assert main(["glass", "--dimension", "2", "--resolution", "8", "--device", "cpu", "--quiet"]) == 0
    assert "cached" in capsys.readouterr().out


def test_on_a_glass_the_blast_gets_exactly_its_energy_and_the_vortex_its_pressure(glass_dir):
    """The glass's SPH density is rho0 only to ~1 %: the Sedov scene gives u (E exactly: 1.00203 at
    128^2 when A was set from rho0), Gresho gives P (A = P / rho_SPH^gamma)."""
    sim = Simulation.from_config(CONFIGS / "sedov_2d.toml", overrides=["scene.resolution=16", "scene.lattice=glass"],
                                 device="cpu")
    ambient = 1.0e-5 / (sim.gamma - 1.0)  # pressure / (gamma - 1) over the unit box
    assert sim.totals()["thermal_energy"] == pytest.approx(1.0 + ambient, rel=1e-6)
    sim = Simulation.from_config(CONFIGS / "gresho.toml", overrides=["scene.resolution=16", "scene.lattice=glass"],
                                 device="cpu")
    from warp_sph.analysis.profiles import gresho_pressure

    np.testing.assert_allclose(sim.get("pressure"), gresho_pressure(sim.get("position")), rtol=1e-5)
