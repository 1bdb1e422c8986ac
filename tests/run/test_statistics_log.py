"""The statistics log, statistics.csv (output.log_interval, output.log_every_steps; warp_sph.runner.statistics):
its rows' cadence, their agreement with totals.csv at the snapshots, the budget columns, and a resumed
run continuing the file without duplicates (equal to the file of a run never stopped)."""

from __future__ import annotations

import contextlib
import csv
import io
import math
import shutil
from pathlib import Path

import pytest

from warp_sph.checkpoint import list_checkpoints, load_checkpoint
from warp_sph.cli import main

REPO = Path(__file__).resolve().parents[2]
SOD = str(REPO / "configs" / "sod.toml")
# 100 particles, dt ~ 0.001: every multiple of log_interval = 0.002 gets its own host check.
SOD_ARGS = ["--device", "cpu", "--set", "scene.resolution=100", "--set", "time.t_end=0.02",
            "--set", "output.interval=0.004", "--set", "run.check_interval=1", "--set", "output.log_interval=0.002"]
TOTALS = ("mass", "momentum_x", "kinetic_energy", "thermal_energy", "total_energy")


def run_cli(*argv: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(list(argv))
    return rc, out.getvalue(), err.getvalue()


def rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def sod_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("statistics") / "sod"
    rc, _, stderr = run_cli("run", SOD, "--out", str(out), "--quiet", *SOD_ARGS)
    assert rc == 0, stderr
    return out


def test_one_row_per_log_interval_with_monotone_times(sod_run):
    log = rows(sod_run / "statistics.csv")
    times = [float(r["time"]) for r in log]
    assert times[0] == 0.0 and times[-1] == 0.02
    assert all(a < b for a, b in zip(times, times[1:])), times
    steps = [int(r["step"]) for r in log]
    assert all(a < b for a, b in zip(steps, steps[1:])), steps
    # t = 0 and the first host check at or past each of the 10 multiples of 0.002 (the snapshots at the
    # multiples of 0.004 land on theirs exactly).
    assert len(log) == 11, times
    assert [math.floor(t / 0.002 + 1e-9) for t in times] == list(range(11))
    for name in ("budget_momentum_x", "budget_energy", "max_speed", "min_density", "max_density", "dt"):
        assert name in log[0], list(log[0])
    assert float(log[-1]["max_speed"]) > 0.0 and float(log[-1]["min_density"]) < float(log[-1]["max_density"])
    assert float(log[1]["dt"]) > 0.0


def test_rows_at_snapshots_hold_the_totals_of_totals_csv(sod_run):
    log = {r["time"]: r for r in rows(sod_run / "statistics.csv")}
    totals = rows(sod_run / "totals.csv")
    assert len(totals) == 6
    for row in totals:
        assert row["time"] in log, (row["time"], sorted(log))
        assert {k: log[row["time"]][k] for k in TOTALS + ("step",)} == {k: row[k] for k in TOTALS + ("step",)}


def test_rows_every_n_steps(tmp_path):
    out = tmp_path / "steps"
    rc, _, stderr = run_cli("run", SOD, "--out", str(out), "--quiet", *SOD_ARGS, "--set", "output.log_interval=0",
                            "--set", "output.log_every_steps=5", "--set", "run.check_interval=2")
    assert rc == 0, stderr
    log = rows(out / "statistics.csv")
    snapshot_times = {r["time"] for r in rows(out / "totals.csv")}
    assert int(log[0]["step"]) == 0
    # The log's own rows (the snapshots' come besides): at the first host check 5 steps after the
    # previous one (checks are at most 2 steps apart).
    own = [0] + [int(r["step"]) for r in log if r["time"] not in snapshot_times]
    assert len(own) > 3, own
    assert all(5 <= b - a <= 6 for a, b in zip(own, own[1:])), own


def test_no_log_when_both_cadences_are_off(tmp_path):
    out = tmp_path / "off"
    rc, stdout, stderr = run_cli("run", SOD, "--out", str(out), *SOD_ARGS, "--set", "output.log_interval=0")
    assert rc == 0, stderr
    assert not (out / "statistics.csv").exists()
    assert "statistics.csv" not in stdout


def test_a_resumed_run_continues_the_log_without_duplicates(sod_run, tmp_path):
    """The newest checkpoint is corrupt: the run resumes from the one before; the rows after it (and a
    torn one) go, and the continued file equals that of the run never stopped."""
    run = tmp_path / "run"
    shutil.copytree(sod_run, run)
    (_, previous), (_, newest) = list_checkpoints(run)
    newest.write_bytes(b"not a checkpoint")
    with open(run / "statistics.csv", "a") as f:
        f.write("0.0")  # a row torn by a kill mid-append
    at = load_checkpoint(previous).time
    assert 0.0 < at < 0.02
    rc, _, stderr = run_cli("run", str(run / "config.toml"), "--resume", str(run), "--quiet")
    assert rc == 0, stderr
    assert rows(run / "statistics.csv") == rows(sod_run / "statistics.csv")
