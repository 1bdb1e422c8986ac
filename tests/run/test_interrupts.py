"""SIGINT and SIGTERM stop a run cleanly: the batch finishes, a checkpoint of that state is written, one
line gives the exact resume command, the exit status is 130 / 143 and metadata.json says
"interrupted"; while the run goes, metadata.json says "running" with its steps and times. The runs
are subprocesses that get the signal from the test."""

from __future__ import annotations

import json
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from warp_sph.checkpoint import latest_checkpoint

REPO = Path(__file__).resolve().parents[2]
KH = str(REPO / "configs" / "kelvin_helmholtz.toml")
# ~15 steps per snapshot interval and far from the end: the signal always lands inside the run.
LONG = ["--device", "cpu", "--set", "scene.resolution=16", "--set", "time.t_end=50", "--set", "output.interval=0.05"]


def metadata(run: Path) -> dict:
    try:
        return json.loads((run / "metadata.json").read_text())
    except (OSError, ValueError):
        return {}


def start_run(run: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "warp_sph", "run", KH, "--out", str(run), *LONG], cwd=REPO,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def wait_until_running(process: subprocess.Popen, run: Path, timeout: float = 240.0) -> dict:
    """Until metadata.json shows the run past its second snapshot (it is rewritten at each one)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        meta = metadata(run)
        if meta.get("status") == "running" and meta.get("steps", 0) > 0 and meta.get("time", 0) >= 0.1:
            return meta
        if process.poll() is not None:
            pytest.fail(f"the run ended early: {process.communicate()}")
        time.sleep(0.1)
    process.kill()
    pytest.fail("the run did not start in time")


@pytest.mark.parametrize("signum,code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)], ids=["SIGINT", "SIGTERM"])
def test_signal_writes_a_checkpoint_and_prints_the_resume_command(signum, code, tmp_path):
    run = tmp_path / "run"
    process = start_run(run)
    running = wait_until_running(process, run)
    assert running["pid"] == process.pid and running["wall_seconds"] > 0 and running["t_end"] == 50
    process.send_signal(signum)
    stdout, stderr = process.communicate(timeout=120)
    assert process.returncode == code, stderr
    assert "Traceback" not in stderr
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1, stderr
    name = signal.Signals(signum).name
    assert lines[0].startswith(f"warp-sph: interrupted by {name} at t = ")
    command = lines[0].split("resume with: ", 1)[1]
    assert command == f"warp-sph run {shlex.quote(str(run / 'config.toml'))} --resume {shlex.quote(str(run))}"
    meta = metadata(run)
    assert meta["status"] == "interrupted" and meta["interrupted_by"] == name
    checkpoint = latest_checkpoint(run)
    assert checkpoint is not None and checkpoint.time == meta["time"] and checkpoint.step == meta["steps"]
    assert meta["checkpoint"] == f"checkpoints/{checkpoint.path.name}"
    # At the signal or later (a signal right after a snapshot finds the run still at its time), never older.
    assert checkpoint.time >= running["time"], "the checkpoint holds the state at the signal, not an older one"
    # The printed command continues the run (a few steps here).
    argv = shlex.split(command)[2:] + ["--max-steps", str(checkpoint.step + 5), "--quiet"]
    resumed = subprocess.run([sys.executable, "-m", "warp_sph", "run", *argv], cwd=REPO, capture_output=True,
                             text=True, timeout=240)
    assert resumed.returncode == 0, resumed.stderr
    assert f"resumed from {checkpoint.path.name}" in resumed.stdout
    assert metadata(run)["status"] == "finished" and metadata(run)["steps"] == checkpoint.step + 5


def test_finished_run_metadata_records_status_steps_wall_time_and_final_time(tmp_path):
    run = tmp_path / "run"
    res = subprocess.run([sys.executable, "-m", "warp_sph", "run", KH, "--out", str(run), "--quiet", "--device",
                          "cpu", "--set", "scene.resolution=16", "--set", "time.t_end=0.05"], cwd=REPO,
                         capture_output=True, text=True, timeout=240)
    assert res.returncode == 0, res.stderr
    meta = metadata(run)
    assert meta["status"] == "finished" and meta["completed"] is True
    assert meta["time"] == 0.05 and meta["steps"] > 0 and meta["wall_seconds"] > 0
    assert isinstance(meta["pid"], int)
    assert meta["host"] and meta["updated"] >= meta["created"]


def test_on_several_processes_one_line_names_mpiexec(monkeypatch, tmp_path, capsys):
    """Every rank is interrupted alike: only rank 0 prints the line, and its resume command runs the
    checkpoint on as many processes (mpiexec -n N) as wrote it."""
    import warp_sph.runner as runner
    from warp_sph.cli import main
    from warp_sph.interrupts import Interrupted
    from warp_sph.runner import resume_command

    run = tmp_path / "run"
    assert resume_command(run, 4).startswith("mpiexec -n 4 warp-sph run ")
    assert resume_command(run, 4).endswith(resume_command(run)) and resume_command(run).startswith("warp-sph run")

    def interrupted(config, **kwargs):
        err = Interrupted(signal.SIGTERM)
        err.run_directory, err.time, err.step = run, 0.5, 10
        err.resume_command = resume_command(run, 2)
        raise err

    monkeypatch.setattr(runner, "run_config", interrupted)
    for rank, printed in (("1", ""), ("0", "resume with: mpiexec -n 2 warp-sph run")):
        monkeypatch.setenv("PMI_RANK", rank)
        assert main(["run", KH, "--device", "cpu", "--out", str(run)]) == 143
        err = capsys.readouterr().err
        assert (printed in err) if printed else "interrupted" not in err, err
