"""`warp-sph check` is the validator `run` is: the same input is refused by both with the same message
and exit code (they share runner.preflight), its timed sample respects the scene's own minimum
resolution, and its time per step scales as the step does (N^2 with direct self-gravity)."""

from __future__ import annotations

import contextlib
import io
from pathlib import Path

import pytest

from warp_sph import resources
from warp_sph.cli import EXIT_BAD_CONFIG, main
from warp_sph.config import load_config

REPO = Path(__file__).resolve().parents[2]
SOD = str(REPO / "configs" / "sod.toml")
EVRARD = str(REPO / "configs" / "evrard.toml")


def run_cli(*argv: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(list(argv))
    return rc, out.getvalue(), err.getvalue()


def errors(text: str) -> list[str]:
    return [line for line in text.splitlines() if line.startswith("warp-sph: error:")]


@pytest.mark.parametrize("overrides, key", [
    # check: a traceback (rc 1) where run names the key
    (["eos.gamma=1e6"], "eos.gamma"),
    # check: rc 0 (its timed sample hit NaN) where run refuses
    (["smoothing.h=1e-5", "smoothing.h_mode=uniform"], "smoothing.h"),
    (["smoothing.eta=0.1"], "smoothing.eta"),
    # refused before anything is built, by both
    (["scene.resolution=10"], "scene.resolution"),
    (["output.interval=1e-9"], "output.interval"),
], ids=["gamma", "h", "eta", "resolution", "output-plan"])
def test_check_and_run_refuse_the_same_input_alike(overrides, key):
    sets = [a for o in ["scene.resolution=100", *overrides] for a in ("--set", o)]
    rc_check, _, err_check = run_cli("check", SOD, "--device", "cpu", *sets)
    rc_run, _, err_run = run_cli("run", SOD, "--device", "cpu", "--no-output", "--quiet", *sets)
    assert rc_check == rc_run == EXIT_BAD_CONFIG, (err_check, err_run)
    assert errors(err_check) == errors(err_run) and len(errors(err_run)) == 1, (err_check, err_run)
    assert key in errors(err_run)[0]
    assert "Traceback" not in err_check


def test_check_samples_a_large_contrast_at_the_scenes_minimum_resolution():
    """A 1000:1 contact needs scene.resolution >= 5000 with Sod's eta = 1 (each state spans 2.5 h); the
    timed sample of check must not go below it (today: the sample was refused and the time was not
    measured)."""
    from warp_sph.scenes.riemann_1d import check_resolution
    from warp_sph.schema import ConfigError

    contact = ["scene.right.density=0.001"]
    config = load_config(SOD, overrides=contact)
    lowest = resources.minimum_resolution(config)
    assert lowest == 5000
    check_resolution(resources.with_resolution(config, lowest))
    with pytest.raises(ConfigError, match=f"scene.resolution >= {lowest}"):
        check_resolution(resources.with_resolution(config, lowest - 1))
    assert resources.sample_config(resources.with_resolution(config, 8000)).scene.resolution == lowest
    rc, out, err = run_cli("check", SOD, "--device", "cpu", "--set", contact[0], "--set", f"scene.resolution={lowest}")
    assert rc == 0, err
    assert "# time per step  ~" in out and "not measured" not in out


def test_time_per_step_scales_as_n_squared_with_direct_gravity():
    assert resources.step_cost_exponent(load_config(EVRARD)) == 2.0
    assert resources.step_cost_exponent(load_config(EVRARD, overrides=["physics.gravity.method=tree"])) == 1.0
    assert resources.step_cost_exponent(load_config(SOD)) == 1.0
    rc, out, err = run_cli("check", EVRARD, "--device", "cpu", "--set", "scene.resolution=10")
    assert rc == 0, err
    assert "scaled as N^2 (direct self-gravity" in out


def test_the_user_guide_states_sods_minimum_resolution_as_the_code_has_it():
    import re

    text = (REPO / "docs" / "user-guide.md").read_text()
    stated = int(re.search(r"\(`configs/sod.toml`: (\d+); the error stops converging", text).group(1))
    assert stated == resources.minimum_resolution(load_config(SOD))
    rc, _, err = run_cli("run", SOD, "--no-output", "--quiet", "--set", f"scene.resolution={stated - 1}")
    assert rc == EXIT_BAD_CONFIG and f"use scene.resolution >= {stated}" in err
