"""The Python API's small courtesies: get() of a misspelt name lists the valid ones and suggests the
nearest, advance_to() into the past is an error, a snapshot prints in one line."""

from __future__ import annotations

from pathlib import Path

import pytest

from warp_sph import read_run
from warp_sph.runner import write_run
from warp_sph.simulation import Simulation

SOD = Path(__file__).resolve().parents[2] / "configs" / "sod.toml"


@pytest.fixture(scope="module")
def sim():
    return Simulation.from_config(SOD, overrides=["scene.resolution=50", "time.t_end=0.01"], device="cpu")


def test_get_names_the_valid_fields(sim):
    with pytest.raises(KeyError, match=r"no field 'densty'; did you mean 'density'\? valid names: .*pressure"):
        sim.get("densty")
    assert sim.get("density").shape == (sim.particle_total,)
    assert "internal_energy" in sim.field_names() and sim.get("internal_energy").min() > 0


def test_advance_to_the_past_is_an_error(sim):
    sim.advance_to(0.002)
    with pytest.raises(ValueError, match="cannot step back"):
        sim.advance_to(0.001)
    assert sim.time == 0.002
    sim.advance_to(0.002)  # where it is: nothing to do


def test_snapshot_repr_is_short(tmp_path):
    run_sim = Simulation.from_config(SOD, overrides=["scene.resolution=50", "time.t_end=0.004"], device="cpu")
    write_run(run_sim, tmp_path / "run", interval=0.002)
    snap = read_run(tmp_path / "run")[-1]
    text = repr(snap)
    assert text.startswith("Snapshot(index=2, time=0.004, particles=") and "density" in text
    assert len(text) < 400 and "array(" not in text
