"""scene.type = "particles_file": custom initial conditions from an .npz or a .vtp (a run's snapshot),
validated with errors naming scene.file and the array; counted from the file's header."""

from __future__ import annotations

import contextlib
import io
from pathlib import Path

import numpy as np
import pytest

from warp_sph import resources
from warp_sph.cli import main
from warp_sph.config import load_config
from warp_sph.schema import ConfigError
from warp_sph.scenes import build_scene
from warp_sph.simulation import Simulation

REPO = Path(__file__).resolve().parents[2]


def lattice(n: int = 12):
    x = (np.arange(n) + 0.5) / n
    X, Y = np.meshgrid(x, x, indexing="ij")
    positions = np.stack([X.ravel(), Y.ravel()], axis=1)
    return {"positions": positions, "velocities": np.zeros_like(positions),
            "masses": np.full(n * n, 1.0 / n**2), "pressures": np.full(n * n, 1.0)}


def write_config(folder: Path, arrays: dict | None = None, file: str = "particles.npz", **scene) -> Path:
    if arrays is not None:
        np.savez(folder / file, **arrays)
    table = {"file": file, "box_lower": [0.0, 0.0], "box_upper": [1.0, 1.0], "periodic": [True, True], **scene}
    body = "\n".join(f"{k} = {v!r}".replace("'", '"').replace("True", "true").replace("False", "false")
                     for k, v in table.items())
    path = folder / "config.toml"
    path.write_text(f'[scene]\ntype = "particles_file"\n{body}\n\n[time]\nt_end = 0.01\n')
    return path


def test_uniform_gas_from_pressures_gets_the_entropy_of_its_sph_density(tmp_path):
    config = load_config(write_config(tmp_path, lattice()))
    assert Path(config.scene.file).is_absolute() and Path(config.scene.file).parent == tmp_path
    assert resources.particle_count(config) == (144, True)
    scene = build_scene(config)
    sim = Simulation(scene.initial_conditions, config, device="cpu")
    # P = A rho^gamma with the SPH density of the lattice: exactly the pressure of the file.
    assert np.allclose(sim.get("pressure"), 1.0, rtol=1e-5)
    assert np.allclose(sim.get("density"), 1.0, rtol=2e-2)


def test_particle_count_reads_only_the_header(tmp_path, monkeypatch):
    config = load_config(write_config(tmp_path, lattice(10)))

    def refuse(*args, **kwargs):
        raise AssertionError("the arrays were read")

    monkeypatch.setattr(np, "load", refuse)
    assert resources.particle_count(config) == (100, True)


def test_a_snapshot_of_a_run_restarts_as_a_new_run(tmp_path):
    """The last .vtp of a Kelvin-Helmholtz run as the initial conditions of another: same particles,
    velocities and entropies, so the same density and pressure."""
    out = tmp_path / "kh"
    with contextlib.redirect_stdout(io.StringIO()):
        rc = main(["run", str(REPO / "configs" / "kelvin_helmholtz.toml"), "--out", str(out), "--quiet",
                   "--device", "cpu", "--set", "scene.resolution=16", "--set", "time.t_end=0.05",
                   "--set", "smoothing.h_mode=per_particle", "--set", "smoothing.kernel=cubic_spline",
                   "--set", "smoothing.eta=1.2"])
    assert rc == 0
    snapshot = sorted((out / "snapshots").glob("*.vtp"))[-1]
    data = {"file": str(snapshot), "box_lower": [0.0, 0.0], "box_upper": [1.0, 1.0], "periodic": [True, True]}
    config = load_config({"scene": {"type": "particles_file", **data}, "time": {"t_end": 0.01},
                          "eos": {"gamma": 5.0 / 3.0}, "run": {"precision": "float32"}})
    from warp_sph.io.vtk import read_snapshot

    positions, fields, _ = read_snapshot(snapshot)
    initial = build_scene(config).initial_conditions
    order = np.argsort(fields["particle_id"])
    assert initial.particle_count == len(positions)
    assert np.allclose(initial.entropies, fields["entropy"])
    assert np.allclose(initial.velocities, fields["velocity"][:, :2])
    assert np.allclose(initial.smoothing_lengths, fields["smoothing_length"])
    sim = Simulation(initial, config, device="cpu")
    assert np.allclose(sim.get("density")[order], fields["density"][order], rtol=1e-4)


BAD = {
    "masses_shape": (lambda a: a.update(masses=a["masses"][:-1]), "array 'masses' has shape (143,), expected (144,)"),
    "positions_columns": (lambda a: a.update(positions=np.zeros((144, 3))),
                          "array 'positions' has shape (144, 3), expected (N, 2)"),
    "no_thermal": (lambda a: a.pop("pressures"), "needs exactly one of the arrays 'entropies', 'internal_energies', "
                                                 "'pressures' (found none)"),
    "two_thermal": (lambda a: a.update(entropies=np.ones(144)), "(found entropies, pressures)"),
    "non_finite": (lambda a: a["velocities"].__setitem__((7, 1), np.nan), "array 'velocities': particle 7 is not finite"),
    "negative_mass": (lambda a: a["masses"].__setitem__(3, -1.0), "array 'masses': particle 3 has mass <= 0"),
    "outside_box": (lambda a: a["positions"].__setitem__((5, 0), 1.5), "particle 5 lies outside the periodic box"),
    "no_masses": (lambda a: a.pop("masses"), "has no array 'masses'"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_files_name_scene_file_and_the_array(case, tmp_path):
    arrays = lattice()
    change, message = BAD[case]
    change(arrays)
    config = load_config(write_config(tmp_path, arrays))
    with pytest.raises(ConfigError) as info:
        build_scene(config)
    assert info.value.key == "scene.file" and message in str(info.value), str(info.value)


def test_missing_file_and_mismatched_box(tmp_path):
    with pytest.raises(ConfigError, match="scene.file.*file not found"):
        build_scene(load_config(write_config(tmp_path, None, file="nothing.npz")))
    with pytest.raises(ConfigError, match="scene.box_upper.*expected 2 components"):
        build_scene(load_config(write_config(tmp_path, lattice(), box_upper=[1.0, 1.0, 1.0])))
    (tmp_path / "notes.txt").write_text("x")
    with pytest.raises(ConfigError, match="must be a .npz or .vtp file"):
        build_scene(load_config(write_config(tmp_path, None, file="notes.txt")))
