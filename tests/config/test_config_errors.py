"""Bad configs through the CLI: exit code 2, a message naming key, value and what is allowed,
and nothing written or launched before the error is reported."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
import warp as wp

from warp_sph.cli import EXIT_BAD_CONFIG, main

REPO = Path(__file__).resolve().parents[2]
SOD = str(REPO / "configs" / "sod.toml")


class KernelLaunched(Exception):
    """Raised by the patched wp.launch: a kernel ran although the config was bad.

    Deliberately not a ValueError/ConfigError, so the CLI cannot turn it into exit code 2."""


@pytest.fixture(autouse=True)
def no_kernel_launches(monkeypatch):
    def refuse(*args, **kwargs):
        raise KernelLaunched("wp.launch called before the config error was reported")

    monkeypatch.setattr(wp, "launch", refuse)


def run_bad(capsys, out: Path, *args: str) -> str:
    """Run the CLI, require exit code 2 and no output directory, return stderr."""
    rc = main(["run", *args, "--out", str(out), "--quiet"])
    captured = capsys.readouterr()
    assert rc == EXIT_BAD_CONFIG, f"exit code {rc}, stderr: {captured.err!r}"
    assert captured.err.startswith("warp-sph: error: "), captured.err
    assert not out.exists(), f"a bad config created {out}: {sorted(p.name for p in out.rglob('*'))}"
    return captured.err


# (overrides, substrings the message must contain: the dotted key, the value as shown, what is allowed)
BAD_OVERRIDES = {
    "unknown_key": (["physics.viscosty.alpha=1"], ["'physics.viscosty'", "did you mean 'physics.viscosity'"]),
    "wrong_type": (['time.t_end="abc"'], ["'time.t_end'", "'abc'", "expected a number"]),
    "wrong_type_bare_string": (["time.t_end=abc"], ["'time.t_end'", "'abc'", "expected a number"]),
    "bool_for_number": (["time.t_end=true"], ["'time.t_end'", "True", "expected a number"]),
    "float_for_int": (["scene.resolution=100.5"], ["'scene.resolution'", "100.5", "expected an integer"]),
    "negative_density": (["scene.left.density=-1"], ["'scene.left.density'", "-1", "must be > 0"]),
    "zero_density_vacuum": (["scene.right.density=0"], ["'scene.right.density'", "= 0", "must be > 0"]),
    "negative_pressure": (["scene.right.pressure=-0.5"], ["'scene.right.pressure'", "-0.5", "must be >= 0"]),
    "h_zero": (["smoothing.h=0"], ["'smoothing.h'", "= 0", "must be > 0"]),
    "h_negative": (["smoothing.h=-0.1"], ["'smoothing.h'", "-0.1", "must be > 0"]),
    "decreasing_domain": (["scene.domain=[1.0, 0.0]"], ["'scene.domain'", "[1.0, 0.0]", "strictly increasing"]),
    "empty_domain": (["scene.domain=[0.5, 0.5]"], ["'scene.domain'", "[0.5, 0.5]", "strictly increasing"]),
    "domain_wrong_length": (["scene.domain=[0.0]"], ["'scene.domain'", "[0.0]", "list of 2 numbers"]),
    "gamma_one": (["eos.gamma=1.0"], ["'eos.gamma'", "1.0", "must be > 1"]),
    "t_end_zero": (["time.t_end=0"], ["'time.t_end'", "= 0", "must be > 0"]),
    "t_end_negative": (["time.t_end=-1"], ["'time.t_end'", "-1", "must be > 0"]),
    "t_end_infinite": (["time.t_end=inf"], ["'time.t_end'", "inf", "must be finite"]),
    "unknown_scene_type": (
        ["scene.type=blast"], ["'scene.type'", "'blast'", "'riemann_1d'", "'kelvin_helmholtz'", "'sedov'"],
    ),
    "bad_choice": (["run.precision=float16"], ["'run.precision'", "'float16'", "'float32'", "'float64'"]),
    "bad_device_name": (["run.device=gpu"], ["'run.device'", "'gpu'", "cuda:N"]),
    "x0_outside_domain": (["scene.x0=2.0"], ["'scene.x0'", "2.0", "inside scene.domain (0.0, 1.0)"]),
    "x0_on_domain_edge": (["scene.x0=0.0"], ["'scene.x0'", "0.0", "inside scene.domain"]),
    "h_with_per_particle": (
        ["smoothing.h_mode=per_particle", "smoothing.h=0.1"], ["'smoothing.h'", "0.1", "h_mode = 'uniform'"],
    ),
    "scalar_for_table": (["scene.left=1"], ["'scene.left'", "1", "expected a table"]),
    "set_below_scalar": (["eos.gamma.x=1"], ["'eos.gamma'", "cannot set 'eos.gamma.x'"]),
    "malformed_set_no_equals": (["time.t_end"], ["--set", "'time.t_end'", "KEY=VALUE"]),
    "malformed_set_empty_key": (["=3"], ["--set", "'=3'", "KEY=VALUE"]),
}


@pytest.mark.parametrize("overrides, expected", list(BAD_OVERRIDES.values()), ids=list(BAD_OVERRIDES))
def test_bad_override(capsys, tmp_path, overrides, expected):
    args = [SOD]
    for item in overrides:
        args += ["--set", item]
    err = run_bad(capsys, tmp_path / "out", *args)
    for text in expected:
        assert text in err, f"{text!r} missing from {err!r}"


def test_max_steps_zero(capsys, tmp_path):
    err = run_bad(capsys, tmp_path / "out", SOD, "--max-steps", "0")
    assert "'--max-steps'" in err and "= 0" in err and "must be >= 1" in err


def test_missing_required_table(capsys, tmp_path):
    text = Path(SOD).read_text()
    head, tail = text.split("[time]")
    # Drop the [time] table (up to the next table header) and keep the rest.
    rest = tail[tail.index("\n[") :]
    cfg = tmp_path / "no_time.toml"
    cfg.write_text(head + rest)
    assert "t_end" not in cfg.read_text()
    err = run_bad(capsys, tmp_path / "out", str(cfg))
    assert "'time'" in err and "required" in err


def test_missing_required_key(capsys, tmp_path):
    cfg = tmp_path / "no_left_density.toml"
    cfg.write_text(Path(SOD).read_text().replace("left = { density = 1.0, ", "left = { "))
    err = run_bad(capsys, tmp_path / "out", str(cfg))
    assert "'scene.left.density'" in err and "required" in err


def test_toml_syntax_error_names_file_and_line(capsys, tmp_path):
    cfg = tmp_path / "broken.toml"
    cfg.write_text('[scene]\ntype = "riemann_1d"\nleft = { density = 1.0\n')
    err = run_bad(capsys, tmp_path / "out", str(cfg))
    assert str(cfg) in err
    assert "invalid TOML" in err
    assert re.search(r"line 3", err), err


def test_missing_file(capsys, tmp_path):
    missing = tmp_path / "does_not_exist.toml"
    err = run_bad(capsys, tmp_path / "out", str(missing))
    assert str(missing) in err and "not found" in err


def test_check_command_reports_config_errors_too(capsys):
    rc = main(["check", SOD, "--set", "eos.gamma=0.5"])
    captured = capsys.readouterr()
    assert rc == EXIT_BAD_CONFIG
    assert "'eos.gamma'" in captured.err and "0.5" in captured.err and "must be > 1" in captured.err
    assert captured.out == ""


def test_bad_config_with_overwrite_keeps_previous_output(capsys, tmp_path):
    """--overwrite must not clean a run directory for a config that is then rejected."""
    out = tmp_path / "out"
    (out / "snapshots").mkdir(parents=True)
    old = out / "snapshots" / "snapshot_00000.vtp"
    old.write_text("previous run")
    (out / "sim.pvd").write_text("previous run")
    rc = main(["run", SOD, "--out", str(out), "--overwrite", "--set", "scene.x0=5.0"])
    captured = capsys.readouterr()
    assert rc == EXIT_BAD_CONFIG
    assert "'scene.x0'" in captured.err
    assert old.read_text() == "previous run"
    assert (out / "sim.pvd").read_text() == "previous run"
    assert sorted(p.name for p in out.iterdir()) == ["sim.pvd", "snapshots"]


def test_unavailable_device_writes_nothing(capsys, tmp_path):
    """A device that does not exist is a bad argument: exit 2 before the run directory is made."""
    out = tmp_path / "out"
    rc = main(["run", SOD, "--out", str(out), "--device", "cuda:99", "--set", "scene.resolution=100"])
    captured = capsys.readouterr()
    assert rc == EXIT_BAD_CONFIG, captured.err
    assert "'cuda:99'" in captured.err and "not available" in captured.err
    assert not out.exists(), f"unavailable device left {sorted(p.name for p in out.rglob('*'))} behind"


def test_launch_guard_is_effective(tmp_path):
    """The patched wp.launch really fires for a valid config, so the tests above can fail."""
    with pytest.raises(KernelLaunched):
        main(["run", SOD, "--no-output", "--quiet", "--set", "scene.resolution=100"])
