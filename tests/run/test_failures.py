"""Failure paths: a collapsed time step restores and writes the last state that passed the check (not
the blown-up one), metadata.json records the failure, and a crashed or stopped run resumes with a
smaller time.cfl or another output cadence (keys that do not change the model), other keys refused
by name."""

from __future__ import annotations

import contextlib
import io
import json
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from warp_sph.checkpoint import RESUME_MAY_CHANGE
from warp_sph.cli import EXIT_BAD_CONFIG, EXIT_NON_FINITE, main
from warp_sph.io.vtk import read_snapshot

REPO = Path(__file__).resolve().parents[2]
SOD = str(REPO / "configs" / "sod.toml")


def run_cli(*argv: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(list(argv))
    return rc, out.getvalue(), err.getvalue()


def snapshots(run: Path):
    entries = [(float(ds.get("timestep")), ds.get("file")) for ds in ET.parse(run / "sim.pvd").getroot().iter("DataSet")]
    return [(t, read_snapshot(run / f)[1]) for t, f in entries]


def test_collapsed_time_step_writes_the_last_good_state_not_the_blown_up_one(tmp_path):
    """Sod at time.cfl = 4 (twice the RK2 limit) blows up within ~10 steps: velocities grow 10-20x per
    step while every value stays finite, until dt collapses. Measured with a check every 2 steps: the
    state of step 4 already has max |v| ~ 2e5 and P ~ 9e7 (it passed the NaN guard: the old code wrote
    such a state, or one with P ~ 1e20); the last state whose time step had not fallen 1000-fold is
    step 2's (max P 1.04)."""
    run = tmp_path / "run"
    rc, _, err = run_cli("run", SOD, "--device", "cpu", "--out", str(run), "--quiet", "--set", "scene.resolution=200",
                         "--set", "time.cfl=4", "--set", "output.interval=0.1", "--set", "run.check_interval=2",
                         # the seed's scheme (uniform h, constant alpha), with which these steps were measured
                         "--set", "smoothing.h_mode=uniform", "--set", "smoothing.eta=1.2", "--set", "smoothing.gradient=kernel",
                         "--set", "physics.viscosity.switch=none", "--set", "physics.viscosity.alpha=1.0")
    assert rc == EXIT_NON_FINITE, err
    assert "time step collapsed" in err
    meta = json.loads((run / "metadata.json").read_text())
    assert meta["status"] == "failed" and "time step collapsed" in meta["error"]
    written = snapshots(run)
    assert len(written) == 2 and written[-1][0] == meta["last_good_time"] > 0
    last = written[-1][1]
    assert last["pressure"].max() < 2.0 and np.abs(last["velocity"]).max() < 10.0, (
        last["pressure"].max(), np.abs(last["velocity"]).max())


def test_non_finite_run_records_failed_status(tmp_path):
    run = tmp_path / "run"
    rc, _, err = run_cli("run", SOD, "--device", "cpu", "--out", str(run), "--quiet", "--set", "scene.resolution=100",
                         "--set", "scene.left.pressure=1e30", "--set", "time.t_end=4", "--set", "time.dt=1",
                         "--set", "output.interval=1")
    assert rc == EXIT_NON_FINITE, err
    meta = json.loads((run / "metadata.json").read_text())
    assert meta["status"] == "failed" and "non-finite" in meta["error"]
    assert meta["last_good_time"] == snapshots(run)[-1][0]
    # Under a fixed time.dt the advice is to lower time.dt: time.cfl does not set the step.
    assert "try a smaller time.dt (time.dt = 1 is fixed: time.cfl does not set it)" in err
    assert "smaller time.cfl" not in err


def test_resume_may_change_the_time_step_and_output_cadence(tmp_path):
    """A run stopped early continues with a smaller time.cfl and a finer output.interval (today: refused);
    a key that changes the model is refused by name."""
    run = tmp_path / "run"
    base = ["--device", "cpu", "--set", "scene.resolution=100", "--set", "time.t_end=0.02",
            "--set", "output.interval=0.002"]
    rc, _, err = run_cli("run", SOD, "--out", str(run), "--quiet", "--max-steps", "3", *base)
    assert rc == 0, err
    stopped = snapshots(run)[-1][0]
    assert 0 < stopped < 0.012
    config = str(run / "config.toml")
    rc, _, err = run_cli("run", config, "--resume", str(run), "--quiet", "--set", "eos.gamma=1.5")
    assert rc == EXIT_BAD_CONFIG and "eos.gamma: checkpoint 1.4, now 1.5" in err
    assert "time.cfl" in err, "the message lists what may change"
    rc, out, err = run_cli("run", config, "--resume", str(run), "--quiet", "--set", "time.cfl=0.1",
                           "--set", "output.interval=0.0025", "--set", "run.check_interval=4")
    assert rc == 0, err
    assert "resumed from" in out and "finished: t = 0.02" in out
    times = [t for t, _ in snapshots(run)]
    assert times == sorted(times) and times[-1] == 0.02
    after = [t for t in times if t > stopped]
    expected = [round(0.0025 * k, 12) for k in range(1, 9) if 0.0025 * k > stopped + 1e-12]
    assert after == expected, (stopped, times)
    assert {"time.cfl", "time.dt", "output.interval", "run.device", "run.check_interval"} <= set(RESUME_MAY_CHANGE)
