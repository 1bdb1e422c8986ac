"""Every shipped config runs a few steps on the CPU at a small resolution and stays finite."""

from __future__ import annotations

import contextlib
import csv
import io
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from warp_sph.cli import main
from warp_sph.io.vtk import read_snapshot

REPO = Path(__file__).resolve().parents[2]
CONFIGS = sorted((REPO / "configs").glob("*.toml"))
STEPS = 3
# Small enough to take seconds on 2 CPU cores; a new scene type needs an entry here.
SMALL_RESOLUTION = {"riemann_1d": 100, "kelvin_helmholtz": 24, "sedov": 8, "gresho": 16, "noh": 16,
                    "hydrostatic_atmosphere": 24, "rayleigh_taylor": 16, "evrard": 8, "polytrope": 8, "square_contact": 16,
                    "particles_file": None}
"""None: a scene without a resolution (its size is its file's)."""


def test_configs_exist():
    assert len(CONFIGS) >= 3, CONFIGS


@pytest.mark.parametrize("config", CONFIGS, ids=[p.name for p in CONFIGS])
def test_config_runs_a_few_steps(config, tmp_path):
    with open(config, "rb") as f:
        scene_type = tomllib.load(f)["scene"]["type"]
    assert scene_type in SMALL_RESOLUTION, f"add a small test resolution for scene type {scene_type!r}"
    out = tmp_path / "run"
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        resolution = SMALL_RESOLUTION[scene_type]
        rc = main(["run", str(config), "--out", str(out), "--max-steps", str(STEPS), "--quiet"]
                  + ([] if resolution is None else ["--set", f"scene.resolution={resolution}"]))
    assert rc == 0, stderr.getvalue()
    assert "stopped at --max-steps" in stdout.getvalue()

    datasets = list(ET.parse(out / "sim.pvd").getroot().iter("DataSet"))
    times = [float(ds.get("timestep")) for ds in datasets]
    assert times[0] == 0.0 and times[-1] > 0.0
    assert all(a < b for a, b in zip(times, times[1:])), times
    positions, data, t = read_snapshot(out / datasets[-1].get("file"))
    assert t == times[-1]
    assert len(positions) > 0 and np.all(np.isfinite(positions))
    density = data["density"]
    assert len(density) == len(positions)
    assert np.all(np.isfinite(density)) and np.all(density > 0)
    for name in ("velocity", "pressure", "entropy", "internal_energy"):
        assert np.all(np.isfinite(data[name])), name
    with open(out / "totals.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert int(rows[-1]["step"]) == STEPS
