"""Degenerate input that a valid config can describe: each stops with exit code 2 before the run,
with a message naming the key to change (and never a traceback)."""

from __future__ import annotations

import contextlib
import io
from pathlib import Path

import numpy as np
import pytest

from warp_sph.cli import EXIT_BAD_CONFIG, main
from warp_sph.config import load_config
from warp_sph.scenes import build_scene
from warp_sph.simulation import Simulation

CONFIGS = Path(__file__).resolve().parents[2] / "configs"

CASES = {
    # Sod at resolution 1: one live particle, h = 9.6 spanning the domain.
    "sod_resolution_1": ("sod", ["scene.resolution=1"], "'scene.resolution' = 1: too low",
                         "use scene.resolution >= 40"),
    "sedov_resolution_1": ("sedov_2d", ["scene.resolution=1"], "'scene.resolution' = 1: must be >= 8",
                           "blast wave does not form"),
    "sedov_3d_resolution_1": ("sedov_3d", ["scene.resolution=1"], "'scene.resolution' = 1: must be >= 8", ""),
    "noh_resolution_1": ("noh_2d", ["scene.resolution=1"], "'scene.resolution' = 1: must be >= 8",
                         "shocked region"),
    # The atmosphere accepted >= 4 and hung (the top wall could not be placed) below 8 in 1D ...
    "atmosphere_resolution_4": ("hydrostatic_atmosphere", ["scene.resolution=4"],
                                "'scene.resolution' = 4: must be >= 8", "wall layers"),
    "atmosphere_1d_tall_column": ("hydrostatic_atmosphere", ["scene.resolution=8", "scene.dimension=1",
                                                               "physics.gravity.g=[-1.0]", "scene.height=6.0"],
                                   "'scene.resolution' = 8: too low", "more mass than the atmosphere holds"),
    # ... and failed on scene.width below 20 in 2D.
    "atmosphere_resolution_12": ("hydrostatic_atmosphere", ["scene.resolution=12"],
                                 "'scene.resolution' = 12: too low in 2D: 6 columns", ">= 19"),
    "rayleigh_taylor_resolution_10": ("rayleigh_taylor", ["scene.resolution=10"],
                                      "'scene.resolution' = 10: must be >= 14", "periodic limit"),
    # No particle has a neighbour: 17851 steps of nothing before.
    "h_too_small": ("sod", ["smoothing.h_mode=uniform", "smoothing.h=1e-5"], "'smoothing.h' = 1e-05: the smoothing length is too small",
                    "no neighbour"),
    "eta_too_small": ("kelvin_helmholtz", ["scene.resolution=16", "smoothing.eta=0.3"],
                      "'smoothing.eta' = 0.3: the smoothing length is too small", ""),
    # Overflow: named eos.gamma, not `entropies[1076] = inf`.
    "gamma_overflow_at_set_up": ("sod", ["eos.gamma=1e6"], "'eos.gamma' = 1000000.0: the initial entropies",
                                 "floating-point range"),
    "gamma_overflow_in_the_run": ("sedov_2d", ["scene.resolution=16", "eos.gamma=1e6"],
                                  "'eos.gamma' = 1000000.0: P = A rho^gamma overflows float32", "below about"),
    "gamma_overflow_float32": ("sod", ["eos.gamma=60", "run.precision=float32"], "'eos.gamma' = 60.0",
                               "run.precision = 'float64'"),
    # h larger than the domain.
    "h_beyond_the_tube": ("sod", ["smoothing.h_mode=uniform", "smoothing.h=1.0"], "'smoothing.h' = 1.0: too large for scene.domain",
                          "smoothing.h <= 0.2"),
    "h_beyond_the_periodic_box": ("sedov_2d", ["scene.resolution=16", "smoothing.h_mode=uniform", "smoothing.h=0.4"],
                                  "'smoothing.h' = 0.4: the smoothing length is larger than the domain",
                                  "half the periodic box"),
    "h_beyond_the_particles": ("noh_2d", ["scene.resolution=16", "smoothing.h_mode=uniform", "smoothing.h=5"],
                               "'smoothing.h' = 5.0: the smoothing length is larger than the domain",
                               "extent of the particles"),
}


def run_cli(*argv: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(list(argv))
    return rc, out.getvalue(), err.getvalue()


@pytest.mark.parametrize("case", sorted(CASES))
def test_degenerate_input_exits_2_naming_the_key(case, tmp_path):
    config, overrides, message, detail = CASES[case]
    argv = ["run", str(CONFIGS / f"{config}.toml"), "--device", "cpu", "--out", str(tmp_path / "run"), "--quiet"]
    for item in overrides:
        argv += ["--set", item]
    rc, _, err = run_cli(*argv)
    assert rc == EXIT_BAD_CONFIG, err
    assert message in err and detail in err, err
    assert "Traceback" not in err and "RuntimeWarning" not in err
    assert not (tmp_path / "run").exists(), "refused before the run directory is made"


def test_the_stated_minimum_builds():
    """Each minimum is the smallest resolution that builds (the one below fails, above)."""
    # Sod's minimum: the right state spans 2.5 h of its own spacing (adaptive h, eta 1.0).
    for config, overrides in (("sod", ["scene.resolution=40"]), ("sedov_2d", ["scene.resolution=8"]),
                              ("noh_2d", ["scene.resolution=8"]), ("hydrostatic_atmosphere", ["scene.resolution=20"]),
                              ("hydrostatic_atmosphere", ["scene.resolution=8", "scene.dimension=1",
                                                          "physics.gravity.g=[-1.0]"]),
                              ("rayleigh_taylor", ["scene.resolution=14"])):
        scene = build_scene(load_config(CONFIGS / f"{config}.toml", overrides=overrides))
        assert scene.initial_conditions.particle_count > 0
    with pytest.raises(Exception, match="scene.resolution >= 40"):
        build_scene(load_config(CONFIGS / "sod.toml", overrides=["scene.resolution=39"]))


def test_some_lonely_particles_are_a_warning(capsys):
    """A box where most particles see neighbours and a few stand apart: a warning naming the key."""
    from warp_sph.input_checks import check_neighbours

    dense = ((np.arange(400) + 0.5) * 0.5 / 400).reshape(-1, 1)
    sparse = 0.55 + 0.09 * np.arange(5).reshape(-1, 1)
    x = np.concatenate([dense, sparse])
    sim = Simulation.from_arrays(x, np.zeros_like(x), np.full(len(x), 1e-3), np.ones(len(x)), 0.004,
                                 box_lower=[0.0], box_upper=[1.0], periodic=[True], device="cpu")
    check_neighbours(sim, sim.config)
    assert capsys.readouterr().err == "", "5 of 405 alone is below the warning's fraction"
    far = 0.52 + 0.01 * np.arange(100).reshape(-1, 1)
    x = np.concatenate([dense[:200], far])
    sim = Simulation.from_arrays(x, np.zeros_like(x), np.full(len(x), 1e-3), np.ones(len(x)), 0.004,
                                 box_lower=[0.0], box_upper=[1.6], periodic=[True], device="cpu")
    check_neighbours(sim, sim.config)
    err = capsys.readouterr().err
    assert "warning: 100 of 300 particles have no neighbour" in err and "smoothing.eta" in err
