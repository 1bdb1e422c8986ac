"""Progress output and the end-of-run summary: one line per snapshot when stdout is not a terminal, a
bar (updated between batches only) when it is, only the summary with --quiet; the summary's
conservation errors (mass exactly conserved in a closed periodic box)."""

from __future__ import annotations

import contextlib
import io
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from warp_sph.cli import main
from warp_sph.config import load_config
from warp_sph.progress import RunProgress, choose_mode, format_summary
from warp_sph.schedules import Callback, IterationInterval, TimeInterval
from warp_sph.runner import run_config
from warp_sph.simulation import Simulation

REPO = Path(__file__).resolve().parents[2]
KH = str(REPO / "configs" / "kelvin_helmholtz.toml")
# Periodic unit square, 832 particles, ~27 steps per output interval.
KH_ARGS = ["--device", "cpu", "--set", "scene.resolution=24", "--set", "time.t_end=0.1",
           "--set", "output.interval=0.025"]
KH_OVERRIDES = [a for a in KH_ARGS[2:] if a != "--set"]
SUMMARY_PREFIXES = ("finished:", "stopped at --max-steps:", "resumed from", "conservation", "output:", "files:")


class FakeTerminal(io.StringIO):
    def isatty(self):
        return True


def run_cli(*argv: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(list(argv))
    return rc, out.getvalue(), err.getvalue()


def pvd_times(run_dir: Path) -> list[float]:
    return [float(ds.get("timestep")) for ds in ET.parse(run_dir / "sim.pvd").getroot().iter("DataSet")]


def test_not_a_terminal_logs_one_line_per_snapshot(tmp_path):
    out = tmp_path / "run"
    rc, stdout, stderr = run_cli("run", KH, "--out", str(out), *KH_ARGS)
    assert rc == 0, stderr
    lines = stdout.splitlines()
    snapshot_lines = [line for line in lines if line.startswith("snapshot")]
    times = pvd_times(out)
    assert len(snapshot_lines) == len(times) == 5
    for line, t in zip(snapshot_lines, times):
        assert f"t = {t:.6g}  step" in line
    assert [line for line in lines if line not in snapshot_lines and not line.startswith(SUMMARY_PREFIXES)] == []
    assert "\r" not in stdout and "%|" not in stdout and "particle-steps/s]" not in stdout, "no bar off a terminal"


def test_quiet_prints_only_the_summary(tmp_path):
    rc, stdout, stderr = run_cli("run", KH, "--out", str(tmp_path / "run"), "--quiet", *KH_ARGS)
    assert rc == 0, stderr
    lines = stdout.splitlines()
    assert lines[0].startswith("finished: t = 0.1 after ")
    assert all(line.startswith(SUMMARY_PREFIXES) for line in lines), lines
    assert [line.split()[0] for line in lines] == ["finished:", "conservation", "output:", "files:"]
    assert "checkpoints/checkpoint_" in lines[-1] and "totals.csv" in lines[-1]


def test_summary_reports_conservation_errors(tmp_path):
    config = load_config(KH, overrides=KH_OVERRIDES)
    summary = run_config(config, output_directory=tmp_path / "run", log=None)
    c = summary.conservation
    assert set(c) == {"mass", "momentum_x", "momentum_y", "total_energy"}
    assert c["mass"] == 0.0, "mass is exactly conserved in a closed periodic box"
    # Pairwise forces: momentum to float32 round-off of sum m|v|; viscosity keeps the total energy.
    assert abs(c["momentum_x"]) < 1e-5 and abs(c["momentum_y"]) < 1e-5
    assert 0 < abs(c["total_energy"]) < 1e-4
    assert summary.momentum_reference == "sum m(|v| + c)" and summary.scales["momentum"] > 0
    assert summary.budget == {} and summary.violations == [], "a closed periodic box: nothing from outside"
    assert summary.initial_totals["mass"] == summary.final_totals["mass"]
    assert summary.steps_taken == summary.steps > 0 and summary.particle_steps_per_second > 0
    names = {p.name for p in summary.files}
    assert {"sim.pvd", "totals.csv", "config.toml", "metadata.json"} <= names
    assert sum(p.suffix == ".vtp" for p in summary.files) == summary.snapshots == 5
    assert all(p.is_file() for p in summary.files)
    text = "\n".join(format_summary(summary))
    assert "mass 0 (relative)" in text and "of sum m(|v| + c) = " in text and "total energy" in text
    assert "accounted for" not in text and "warning" not in text


def test_bar_on_a_terminal(tmp_path):
    config = load_config(KH, overrides=KH_OVERRIDES)
    terminal = FakeTerminal()
    summary = run_config(config, output_directory=tmp_path / "run", log=terminal)
    text = terminal.getvalue()
    assert "100%|" in text and "t = 0.1/0.1" in text
    assert "particle-steps/s" in text and f"step {summary.steps}" in text and "dt " in text
    assert "snapshot " not in text, "a terminal gets the bar instead of snapshot lines"


def test_callbacks_run_at_host_checks_and_snapshots_land_on_their_times():
    """Progress (IterationInterval(1)) runs at every host check, after the clock read; snapshots
    (an aligned TimeInterval) land exactly on their times, plus the start and the end."""
    sim = Simulation.from_config(KH, overrides=KH_OVERRIDES)
    seen, snapshots = [], []
    callbacks = [Callback(lambda s: snapshots.append(s.time), TimeInterval(0.025), at_start=True, at_end=True),
                 Callback(lambda s: seen.append((s.time, s.step_count)), IterationInterval(1))]
    assert sim.run(0.1, callbacks)
    # The times a user wrote: 3 x 0.025 is 0.075, not the float product 0.07500000000000001.
    assert snapshots == [0.0, 0.025, 0.05, 0.075, 0.1]
    batch = sim.config.run.check_interval
    steps = [0] + [n for _, n in seen]
    assert steps[-1] == sim.step_count
    assert all(0 < b - a <= batch for a, b in zip(steps, steps[1:]))
    # Every stop time was a host check; batches between them are whole except the one cut short.
    assert set(snapshots[1:]) <= {t for t, _ in seen}
    assert len(seen) <= math.ceil(sim.step_count / batch) + len(snapshots)


def test_progress_modes():
    assert choose_mode(None) == "off"
    assert choose_mode(io.StringIO()) == "lines"
    assert choose_mode(FakeTerminal()) == "bar"
    assert choose_mode(FakeTerminal(), "lines") == "lines"
    with pytest.raises(ValueError):
        choose_mode(io.StringIO(), "fancy")
    progress = RunProgress(None, "auto", 1.0, 10)
    progress.close()


def test_summary_says_how_long_the_process_took():
    """The stepping wall time leaves out imports, set-up and the first compile; the summary gives the
    process's own wall time too (today: 1.8 s printed for a 14.6 s command)."""
    import time as _time

    from warp_sph.progress import process_seconds

    first = process_seconds()
    assert first is not None and first > 0
    _time.sleep(0.05)
    assert process_seconds() >= first + 0.04
