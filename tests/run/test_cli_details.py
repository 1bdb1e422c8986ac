"""The small things a new user notices: --version, output times as written (0.3, not
0.30000000000000004), a rerun from a run directory's config.toml writing there, an unwritable --out,
no CUDA-driver warning when the CPU was asked for, the "compiling kernels" line, presets recorded,
units and presets documented, write_run for a run made in Python, wall clock and ETA per snapshot."""

from __future__ import annotations

import contextlib
import csv
import io
import json
import os
import subprocess
import sys
import threading
import time
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import warp as wp

from warp_sph import read_run
from warp_sph.cli import EXIT_BAD_CONFIG, main
from warp_sph.config import load_config
from warp_sph.devices import CompileNotice
from warp_sph.runner import write_run
from warp_sph.simulation import Simulation

REPO = Path(__file__).resolve().parents[2]
SOD = str(REPO / "configs" / "sod.toml")
SMALL = ["--device", "cpu", "--set", "scene.resolution=100"]


def run_cli(*argv: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(list(argv))
    return rc, out.getvalue(), err.getvalue()


def test_version(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    from warp_sph import __version__

    assert out.startswith(f"warp-sph {__version__} (Warp {wp.__version__}, Python ")


def test_output_times_are_the_ones_written(tmp_path):
    """3 x 0.1 is written 0.3 in the .pvd, totals.csv and the log (it was 0.30000000000000004)."""
    run = tmp_path / "run"
    rc, out, err = run_cli("run", SOD, "--out", str(run), *SMALL, "--set", "time.t_end=0.4",
                           "--set", "output.interval=0.1")
    assert rc == 0, err
    pvd = [ds.get("timestep") for ds in ET.parse(run / "sim.pvd").getroot().iter("DataSet")]
    assert pvd == ["0.0", "0.1", "0.2", "0.3", "0.4"]
    with open(run / "totals.csv", newline="") as f:
        assert [row["time"] for row in csv.DictReader(f)] == ["0.0", "0.1", "0.2", "0.3", "0.4"]
    assert "t = 0.3  step" in out and "0.30000000000000004" not in out + (run / "sim.pvd").read_text()


def test_rerun_from_a_run_directory_writes_there(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc, _, err = run_cli("run", SOD, *SMALL, "--set", "time.t_end=0.01", "--quiet")
    assert rc == 0, err
    first = tmp_path / "runs" / "sod"
    assert (first / "config.toml").is_file()
    rc, out, err = run_cli("run", "runs/sod/config.toml", "--overwrite", "--quiet")
    assert rc == 0, err
    assert f"output: {first}/sim.pvd" in out
    assert not (tmp_path / "runs" / "config").exists()
    assert load_config(first / "config.toml").name == "sod"


def test_unwritable_out_is_a_clean_error(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a directory")
    rc, _, err = run_cli("run", SOD, *SMALL, "--out", str(blocker / "run"), "--quiet")
    assert rc == EXIT_BAD_CONFIG
    assert f"--out '{blocker / 'run'}': cannot write the run directory there" in err
    assert "Traceback" not in err
    if os.geteuid() != 0:  # root writes anywhere
        locked = tmp_path / "locked"
        locked.mkdir(mode=0o500)
        rc, _, err = run_cli("run", SOD, *SMALL, "--out", str(locked / "run"), "--quiet")
        assert rc == EXIT_BAD_CONFIG and "Permission denied" in err


def _has_cuda_driver() -> bool:
    import ctypes.util

    return ctypes.util.find_library("cuda") is not None


@pytest.mark.skipif(_has_cuda_driver(), reason="a CUDA driver is installed: Warp has nothing to warn about")
def test_no_cuda_driver_warning_when_the_cpu_was_asked_for():
    args = [sys.executable, "-m", "warp_sph", "check", SOD, "--set", "scene.resolution=100"]
    quiet = subprocess.run(args + ["--device", "cpu"], cwd=REPO, capture_output=True, text=True, timeout=300)
    assert quiet.returncode == 0, quiet.stderr
    assert "CUDA" not in quiet.stderr, quiet.stderr
    # With "auto" Warp still says that no GPU will be used.
    auto = subprocess.run(args + ["--device", "auto"], cwd=REPO, capture_output=True, text=True, timeout=300)
    assert "CUDA driver" in auto.stderr


def _salted_kernel(salt: float):
    """A kernel whose source hash includes `salt` (a closure constant): one no cache holds yet."""
    @wp.kernel(module="unique", enable_backward=False)
    def fresh(out: wp.array(dtype=wp.float32)):
        out[wp.tid()] = wp.float32(salt)

    return fresh


def test_compile_notice_sees_this_process_compile_and_nothing_else():
    stream = io.StringIO()
    salt = float(time.time_ns() % 1_000_003)
    kernel = _salted_kernel(salt)
    out = wp.zeros(4, dtype=wp.float32, device="cpu")
    with CompileNotice(stream, interval=0.01) as notice:
        wp.launch(kernel, dim=4, outputs=[out], device="cpu")
        time.sleep(0.05)
    assert out.numpy()[0] == salt
    assert notice.printed and stream.getvalue().startswith("compiling kernels (first run only")
    # A cached kernel: no notice.
    stream = io.StringIO()
    with CompileNotice(stream, interval=0.01) as notice:
        wp.launch(kernel, dim=4, outputs=[out], device="cpu")
        time.sleep(0.05)
    assert not notice.printed and stream.getvalue() == ""
    # Another process compiling (a build folder with another pid) is not this run's compile.
    stream = io.StringIO()
    other = Path(wp.config.kernel_cache_dir) / f"wp_someone_else_0000000_p{os.getpid() + 1}_t{threading.get_ident()}"
    other.mkdir()
    try:
        with CompileNotice(stream, interval=0.01) as notice:
            time.sleep(0.05)
    finally:
        other.rmdir()
    assert not notice.printed


def test_preset_is_recorded_in_the_resolved_config_and_metadata(tmp_path):
    run = tmp_path / "run"
    rc, _, err = run_cli("run", SOD, "--out", str(run), *SMALL, "--set", "time.t_end=0.01", "--quiet",
                         "--set", "preset=fast", "--set", "time.cfl=0.1")
    assert rc == 0, err
    text = (run / "config.toml").read_text()
    assert text.splitlines()[0].startswith("# Resolved with preset = 'fast'")
    resolved = tomllib.loads(text)
    assert "preset" not in resolved, "the keys are applied: a preset key would apply it again over --set"
    assert resolved["time"]["cfl"] == 0.1 and resolved["run"]["precision"] == "float32"
    assert json.loads((run / "metadata.json").read_text())["preset"] == "fast"
    assert load_config(run / "config.toml").to_dict() == resolved


def test_units_and_presets_are_documented():
    readme = (REPO / "README.md").read_text()
    reference = (REPO / "docs" / "config_reference.md").read_text()
    for text in (readme, reference):
        assert "code units" in text and "G = 1" in text
    assert "## preset" in reference
    for name in ("fast", "balanced", "accurate"):
        assert f"| **{name}** |" in reference


def test_write_run_from_a_python_simulation(tmp_path):
    """A Simulation made from arrays writes a run directory that read_run and `warp-sph plot` read."""
    n = 64
    x = ((np.arange(n) + 0.5) / n).reshape(-1, 1)
    sim = Simulation.from_arrays(x, 0.01 * np.sin(2 * np.pi * x), np.full(n, 1.0 / n), np.full(n, 0.6), 1.2 / n,
                                 box_lower=[0.0], box_upper=[1.0], periodic=[True], precision="float64",
                                 device="cpu")
    summary = write_run(sim, tmp_path / "wave", t_end=0.1, interval=0.025)
    assert summary.completed and summary.snapshots == 5
    run = read_run(tmp_path / "wave")
    assert list(run.times) == [0.0, 0.025, 0.05, 0.075, 0.1]
    assert run.metadata["status"] == "finished" and run.metadata["domain"]["periodic"] == [True]
    assert np.allclose(run[-1]["density"], sim.get("density"))
    assert len(run.totals()["time"]) == 5


def test_snapshot_lines_carry_wall_clock_and_eta(tmp_path):
    rc, out, err = run_cli("run", SOD, "--out", str(tmp_path / "run"), *SMALL, "--set", "time.t_end=0.02",
                           "--set", "output.interval=0.005")
    assert rc == 0, err
    lines = [line for line in out.splitlines() if line.startswith("snapshot")]
    assert len(lines) == 5
    for line in lines[1:]:
        assert " wall " in line and " ETA " in line
    assert lines[-1].endswith("ETA 0 s")
