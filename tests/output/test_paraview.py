"""ParaView itself opens a run: pvpython reads sim.pvd with its PVD reader and steps through every time.

Skipped only when `pvpython` is not on PATH (CI installs it with apt-get when it can, see .ci/run).
The pvpython script prints one JSON line; the test compares it with the .pvd and with the snapshots
as warp_sph reads them: the times, the point counts, the array names and components, the
TimeValue field data and the density sum/min/max of every time (so each time shows its own file).
A run on 2 MPI ranks (one .pvtp of two pieces per time, `mpiexec` of the test extra's mpich) must
open exactly as a serial one does.
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
import json
import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from warp_sph.cli import main
from warp_sph.io.pvtp import read_any

REPO = Path(__file__).resolve().parents[2]
PVPYTHON = shutil.which("pvpython")
POINT_ARRAYS = {"density": 1, "velocity": 3, "pressure": 1, "entropy": 1, "internal_energy": 1, "mass": 1,
                "smoothing_length": 1, "particle_id": 1}
MARKER = "WARP_SPH_PARAVIEW "

pytestmark = pytest.mark.skipif(
    PVPYTHON is None,
    reason="pvpython not found on PATH (ParaView is not installed; e.g. apt-get install paraview): "
           "the ParaView reader test is skipped",
)

# Runs inside pvpython (ParaView's Python): no numpy or warp_sph there.
PV_SCRIPT = r'''
import json
import sys

from paraview import servermanager
from paraview.simple import GetParaViewVersion, OpenDataFile, UpdatePipeline

reader = OpenDataFile(sys.argv[1])
out = {"paraview": str(GetParaViewVersion()), "reader": reader.GetXMLName(),
       "times": [float(t) for t in reader.TimestepValues], "steps": []}
for t in reader.TimestepValues:
    UpdatePipeline(time=t, proxy=reader)
    data = servermanager.Fetch(reader)
    pd = data.GetPointData()
    arrays = {pd.GetArray(i).GetName(): pd.GetArray(i).GetNumberOfComponents() for i in range(pd.GetNumberOfArrays())}
    rho = pd.GetArray("density")
    values = [rho.GetValue(i) for i in range(rho.GetNumberOfTuples())] if rho is not None else []
    tv = data.GetFieldData().GetArray("TimeValue")
    out["steps"].append({
        "time": float(t),
        "class": data.GetClassName(),
        "points": data.GetNumberOfPoints(),
        "cells": data.GetNumberOfCells(),
        "arrays": arrays,
        "time_value": tv.GetValue(0) if tv is not None else None,
        "density_sum": sum(values),
        "density_min": min(values) if values else None,
        "density_max": max(values) if values else None,
    })
print("WARP_SPH_PARAVIEW " + json.dumps(out))
'''


def _run_cli(*argv: str) -> None:
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(list(argv)) == 0


@pytest.fixture(scope="module", params=["sod_1d", "kelvin_helmholtz_2d", "kelvin_helmholtz_2d_2ranks"])
def run_dir(request, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp(request.param) / "run"
    kh = ["run", str(REPO / "configs" / "kelvin_helmholtz.toml"), "--out", str(out), "--quiet",
          "--set", "scene.resolution=16", "--set", "output.interval=0.001", "--max-steps", "2"]
    if request.param == "sod_1d":
        _run_cli("run", str(REPO / "configs" / "sod.toml"), "--out", str(out), "--quiet",
                 "--set", "scene.resolution=50", "--set", "time.t_end=0.01", "--set", "output.interval=0.005")
    elif request.param == "kelvin_helmholtz_2d":
        _run_cli(*kh)
    else:
        pytest.importorskip("mpi4py", reason="mpi4py is not installed: pip install -e \".[test]\"")
        spec = importlib.util.spec_from_file_location("mpi_launch", REPO / "tests" / "parallel" / "mpi_launch.py")
        launcher = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(launcher)
        mpiexec, launch_environment = launcher.mpiexec, launcher.launch_environment

        if mpiexec() is None:
            pytest.skip("no mpiexec: pip install -e \".[test]\" brings the mpich wheel")
        result = subprocess.run([mpiexec(), "-n", "2", sys.executable, "-m", "warp_sph", *kh], capture_output=True,
                                text=True, timeout=300, env=launch_environment(2), cwd=REPO)
        assert result.returncode == 0, result.stderr[-3000:]
        assert all(ds.get("file").endswith(".pvtp") for ds in ET.parse(out / "sim.pvd").getroot().iter("DataSet"))
    return out


def _pvpython(pvd: Path, tmp_path: Path) -> dict:
    script = tmp_path / "check_pvd.py"
    script.write_text(PV_SCRIPT)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")}
    res = subprocess.run([PVPYTHON, str(script), str(pvd)], capture_output=True, text=True, timeout=300, env=env)
    lines = [line for line in res.stdout.splitlines() if line.startswith(MARKER)]
    assert res.returncode == 0 and lines, f"pvpython failed (rc {res.returncode}):\n{res.stdout}\n{res.stderr}"
    return json.loads(lines[-1][len(MARKER):])


def test_paraview_reads_every_time_of_the_pvd(run_dir, tmp_path):
    pvd = run_dir / "sim.pvd"
    entries = [(float(ds.get("timestep")), ds.get("file")) for ds in ET.parse(pvd).getroot().iter("DataSet")]
    assert len(entries) >= 3
    result = _pvpython(pvd, tmp_path)

    assert result["reader"] == "PVDReader"
    assert result["times"] == [t for t, _ in entries]  # repr-written timesteps round-trip exactly
    assert len(result["steps"]) == len(entries)
    for step, (time, rel) in zip(result["steps"], entries):
        positions, data, file_time = read_any(run_dir / rel)
        n = len(positions)
        assert step["time"] == time
        assert step["class"] == "vtkPolyData"
        assert step["points"] == n and step["cells"] == n  # one vertex cell per particle
        for name, components in POINT_ARRAYS.items():
            assert step["arrays"].get(name) == components, (name, step["arrays"])
        assert step["time_value"] == time == file_time
        rho = data["density"]
        assert step["density_sum"] == pytest.approx(float(np.sum(rho, dtype=np.float64)), rel=1e-12)
        assert step["density_min"] == float(rho.min()) and step["density_max"] == float(rho.max())
