"""output.fields: state fields a run allocates, added to its snapshots (.vtp and .hdf5) under their own
names and equal to Simulation.get(name); a name the run does not allocate is refused before anything is
written, with the key, the value and the names this run allows."""

from __future__ import annotations

import contextlib
import io
from pathlib import Path

import numpy as np
import pytest

from warp_sph.cli import EXIT_BAD_CONFIG, main
from warp_sph.io.vtk import read_snapshot
from warp_sph.runner import write_run
from warp_sph.schedules import OutputConfig
from warp_sph.schema import ConfigError, parse
from warp_sph.simulation import Simulation

REPO = Path(__file__).resolve().parents[2]
SOD = str(REPO / "configs" / "sod.toml")
FIELDS = ["alpha", "velocity_divergence", "acceleration", "omega", "signal_velocity"]


def run_cli(*argv: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(list(argv))
    return rc, out.getvalue(), err.getvalue()


def test_snapshots_hold_the_chosen_fields_equal_to_get(tmp_path):
    formats = '["vtk", "hdf5"]' if _has_h5py() else '["vtk"]'
    sim = Simulation.from_config(SOD, device="cpu", overrides=[
        "scene.resolution=50", "time.t_end=0.01", f"output.fields={FIELDS!r}".replace("'", '"'),
        f"output.formats={formats}"])
    write_run(sim, tmp_path / "run", interval=0.005)
    last = tmp_path / "run" / "snapshots" / "snapshot_00002.vtp"
    _, data, t = read_snapshot(last)
    assert t == sim.time == 0.01
    n = sim.particle_total
    for name in FIELDS:
        assert name in data, sorted(data)
        expected = sim.get(name)
        written = data[name]
        if expected.ndim == 2:  # vectors padded to 3 components
            np.testing.assert_array_equal(written[:, : expected.shape[1]], expected, err_msg=name)
            assert not written[:, expected.shape[1]:].any()
        else:
            np.testing.assert_array_equal(written, expected, err_msg=name)
        assert len(written) == n
    assert np.ptp(data["alpha"]) > 0.0 and np.abs(data["acceleration"]).max() > 0.0  # not a default fill
    if _has_h5py():
        import h5py

        with h5py.File(last.with_suffix(".hdf5"), "r") as f:
            gas = f["PartType0"]
            np.testing.assert_array_equal(gas["alpha"][...], sim.get("alpha"))
            np.testing.assert_array_equal(gas["acceleration"][:, 0], sim.get("acceleration")[:, 0])
            assert gas["acceleration"].attrs["U_t exponent"][0] == -2.0


def test_a_field_the_run_does_not_allocate_is_refused_naming_the_allowed(tmp_path):
    out = tmp_path / "run"
    rc, _, stderr = run_cli("run", SOD, "--device", "cpu", "--out", str(out), "--set", "scene.resolution=50",
                            "--set", 'output.fields=["alpha", "gravity_potential"]')
    assert rc == EXIT_BAD_CONFIG, stderr
    assert "output.fields" in stderr and "'gravity_potential'" in stderr
    assert "velocity_divergence" in stderr and "acceleration" in stderr  # what this run allows
    assert not out.exists()


@pytest.mark.parametrize("fields, message", [(["density"], "in every snapshot already"),
                                             (["alpha", "alpha"], "at most once")])
def test_the_config_check_of_output_fields(fields, message):
    with pytest.raises(ConfigError, match=message) as err:
        parse(OutputConfig, {"fields": fields}, "output")
    assert err.value.key == "output.fields"


def _has_h5py() -> bool:
    try:
        import h5py  # noqa: F401
    except ImportError:
        return False
    return True
