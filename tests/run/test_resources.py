"""Size and resources before anything is allocated: particle counts from each scene's parameters, the
memory estimate against what is free (a memory limit set in the test: RLIMIT_AS on a subprocess, or
WARP_SPH_MEMORY_LIMIT), the timed sample and disk of `check`, absurd output plans, devices."""

from __future__ import annotations

import contextlib
import importlib
import io
import os
import math
import re
import resource
import subprocess
import sys
import tracemalloc
from pathlib import Path

import pytest
import warp as wp

from warp_sph import resources
from warp_sph.cli import EXIT_BAD_CONFIG, main
from warp_sph.config import load_config
from warp_sph.scenes import SCENES, build_scene

REPO = Path(__file__).resolve().parents[2]
CONFIGS = REPO / "configs"

# (config, resolutions): every scene type at small sizes.
COUNT_CASES = [("sod", [48, 100, 401]), ("toro_5", [100]), ("kelvin_helmholtz", [8, 24, 33]), ("sedov_2d", [8, 9]),
               ("sedov_3d", [8]), ("noh_2d", [8, 17]), ("gresho", [16]), ("evrard", [4, 8, 13]),
               ("polytrope", [8, 11]), ("hydrostatic_atmosphere", [24, 40]), ("rayleigh_taylor", [16, 32])]


def run_cli(*argv: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(list(argv))
    return rc, out.getvalue(), err.getvalue()


def cli_process(*argv: str, address_space: int | None = None, env: dict | None = None, timeout: float = 300):
    """`python -m warp_sph ARGV` with an optional RLIMIT_AS (bytes) set in the child before it starts."""
    def limit():
        if address_space is not None:
            resource.setrlimit(resource.RLIMIT_AS, (address_space, address_space))

    return subprocess.run([sys.executable, "-m", "warp_sph", *argv], cwd=REPO, capture_output=True, text=True,
                          timeout=timeout, preexec_fn=limit, env={**os.environ, **(env or {})})


@pytest.mark.parametrize("name,resolutions", COUNT_CASES, ids=[c[0] for c in COUNT_CASES])
def test_particle_count_without_building_matches_the_build(name, resolutions):
    for resolution in resolutions:
        config = load_config(CONFIGS / f"{name}.toml", overrides=[f"scene.resolution={resolution}"])
        count, exact = resources.particle_count(config)
        built = build_scene(config).initial_conditions.particle_count
        if exact:
            assert count == built, (name, resolution)
        else:
            # The stratified scenes estimate from the column's mass: a few rows off at most.
            assert abs(count - built) <= 0.1 * built, (name, resolution, count, built)


def test_every_scene_type_counts_its_particles():
    for scene in SCENES.values():
        assert callable(scene.particle_count), scene.name


def test_setup_bound_holds_the_measured_peak_of_every_lattice_scene():
    """The host bound of a scene's set-up (SETUP_FLOATS per particle) against tracemalloc's peak."""
    for name, resolution in (("sod", 20000), ("sedov_3d", 30), ("sedov_2d", 160), ("kelvin_helmholtz", 128),
                             ("noh_2d", 80), ("gresho", 160), ("evrard", 36), ("polytrope", 36)):
        config = load_config(CONFIGS / f"{name}.toml", overrides=[f"scene.resolution={resolution}"])
        tracemalloc.start()
        try:
            scene = build_scene(config)
            _, peak = tracemalloc.get_traced_memory()
        finally:
            tracemalloc.stop()
        n = scene.initial_conditions.particle_count
        d = scene.initial_conditions.domain.dimension
        bound = (resources.SETUP_FLOATS_PER_AXIS * d + resources.SETUP_FLOATS) * 8
        assert peak / n <= bound, (name, peak / n, bound)


def test_estimate_holds_every_allocated_array():
    """The particle-state part of the estimate is exactly what the engine allocates."""
    from warp_sph.simulation import Simulation

    config = load_config(CONFIGS / "kelvin_helmholtz.toml", overrides=["scene.resolution=16"])
    scene = build_scene(config)
    sim = Simulation(scene.initial_conditions, config, scene=scene, keep_last_good=True)
    estimate = resources.estimate_memory(config, sim.state.particle_count, sample=scene.initial_conditions,
                                         device="cpu")
    assert estimate.parts["particle state"][0] == sim.state.memory_bytes()
    assert estimate.parts["last-good copy"][0] == sum(a.capacity for a in sim._last_good.values())


def test_check_of_a_huge_scene_counts_without_building_under_a_memory_limit():
    """Sedov 3D at 1000^3 = 10^9 particles: counted from the parameters, refused with the largest
    resolution that fits, in seconds and under a 3 GiB address-space limit (today: OOM-killed)."""
    res = cli_process("check", str(CONFIGS / "sedov_3d.toml"), "--device", "cpu", "--set", "scene.resolution=1000",
                      address_space=3 * 2**30)
    assert res.returncode == EXIT_BAD_CONFIG, res.stderr
    assert "Traceback" not in res.stderr
    assert "# particles      1000000000" in res.stdout
    message = res.stderr.strip().splitlines()[-1]
    assert "config key 'scene.resolution' = 1000" in message and "1,000,000,000 particles" in message
    assert "RLIMIT_AS" in message and "is free" in message
    largest = int(re.search(r"the largest scene.resolution that fits is (\d+)", message).group(1))
    assert 50 < largest < 300


def test_run_too_large_for_the_memory_limit_exits_2_before_allocating(tmp_path):
    """Sod at 2e8 particles per length under RLIMIT_AS: exit 2 naming the key, the count, the estimate,
    what is free and the largest resolution that fits; nothing written (today: exit 137 or a traceback)."""
    out = tmp_path / "run"
    res = cli_process("run", str(CONFIGS / "sod.toml"), "--device", "cpu", "--out", str(out),
                      "--set", "scene.resolution=200000000", address_space=3 * 2**30)
    assert res.returncode == EXIT_BAD_CONFIG, res.stderr
    assert "Traceback" not in res.stderr
    message = res.stderr.strip().splitlines()[-1]
    match = re.search(r"'scene.resolution' = 200000000: ([\d,]+) particles need an estimated ([\d.]+) GiB on the "
                      r"host .*but only ([\d.]+) (MiB|GiB) is free \(the RLIMIT_AS limit.*the largest "
                      r"scene.resolution that fits is (\d+)", message)
    assert match, message
    assert int(match.group(1).replace(",", "")) > 10**8
    assert not out.exists()
    # The resolution it suggests does fit the same limit.
    largest = int(match.group(5))
    ok = cli_process("check", str(CONFIGS / "sod.toml"), "--device", "cpu", "--set", f"scene.resolution={largest}",
                     "--set", "output.interval=0.2", address_space=3 * 2**30)
    assert ok.returncode == 0, ok.stderr[-2000:]


def test_memory_limit_variable_and_the_largest_resolution(monkeypatch):
    monkeypatch.setenv(resources.MEMORY_LIMIT_VARIABLE, "400M")
    config = load_config(CONFIGS / "kelvin_helmholtz.toml", overrides=["scene.resolution=2000"])
    device = wp.get_device("cpu")
    with pytest.raises(resources.ConfigError) as info:
        resources.check_memory(config, device)
    message = str(info.value)
    assert info.value.key == "scene.resolution" and "WARP_SPH_MEMORY_LIMIT=400M" in message
    largest = int(re.search(r"fits is (\d+)", message).group(1))
    fits = resources.with_resolution(config, largest)
    estimate = resources.check_memory(fits, device)
    assert estimate is not None and estimate.on("host") <= 400 * 2**20
    # It is the largest within the suggestion's margin: with the margin given back (KH: N ~ resolution^2,
    # plus 5 %) the run no longer fits.
    too_big = math.ceil(largest * (1.0 / resources.SUGGESTION_MARGIN) ** 0.5 * 1.05)
    with pytest.raises(resources.ConfigError):
        resources.check_memory(resources.with_resolution(config, too_big), device)


def test_check_prints_count_memory_time_per_step_and_disk():
    rc, out, err = run_cli("check", str(CONFIGS / "sod.toml"), "--device", "cpu", "--set", "scene.resolution=100")
    assert rc == 0, err
    lines = {line.split()[1]: line for line in out.splitlines() if line.startswith("# ")}
    # The count check prints is the number of particles the scene builds.
    from warp_sph.config import load_config
    from warp_sph.scenes import build_scene
    built = build_scene(load_config(CONFIGS / "sod.toml", overrides=["scene.resolution=100"]))
    count = built.initial_conditions.particle_count
    assert lines["particles"].split()[-1] == str(count)
    assert re.search(r"# memory +~[\d.]+ KiB on cpu \(particle state .*free: .* on the host", lines["memory"])
    assert re.search(rf"from a timed sample: \d+ steps of {count} particles, [\d.e+]+ particle-steps/s", lines["time"])
    assert re.search(r"# disk +11 snapshots x [\d.]+ KiB", lines["disk"])


def test_absurd_output_plans_are_refused_unless_allowed():
    rc, _, err = run_cli("check", str(CONFIGS / "sod.toml"), "--device", "cpu", "--set", "output.interval=1e-7")
    assert rc == EXIT_BAD_CONFIG
    assert "'output.interval' = 1e-07: plans 2,000,001 snapshots" in err and "GiB of snapshot files" in err
    assert "output.max_snapshots = 10000" in err
    rc, _, err = run_cli("run", str(CONFIGS / "sod.toml"), "--device", "cpu", "--no-output",
                         "--set", "output.interval=1e-7")
    assert rc == EXIT_BAD_CONFIG and "plans 2,000,001 snapshots" in err
    rc, _, err = run_cli("check", str(CONFIGS / "sod.toml"), "--device", "cpu", "--set", "output.interval=1e-7",
                         "--set", "output.max_snapshots=3000000")
    assert rc == 0, err


def test_snapshot_count_counts_the_start_and_the_end():
    def count(t_end, interval):
        return resources.snapshot_count(load_config(CONFIGS / "sod.toml", overrides=[
            f"time.t_end={t_end}", f"output.interval={interval}"]))

    assert count(0.2, 0.02) == 11
    assert count(0.3, 0.1) == 4
    assert count(0.25, 0.1) == 4  # 0, 0.1, 0.2 and the end 0.25


@pytest.mark.skipif(wp.is_cuda_available(), reason="the machine has a GPU")
def test_check_on_cuda_without_a_gpu_says_so():
    rc, out, err = run_cli("check", str(CONFIGS / "sod.toml"), "--device", "cuda", "--set", "scene.resolution=100")
    assert rc == EXIT_BAD_CONFIG
    assert "'run.device' = 'cuda'" in err and "no CUDA device" in err and "--device cpu" in err
    assert "# particles" not in out, "nothing is estimated for a device that is not there"


def test_scene_modules_state_their_minimum():
    for scene in SCENES.values():
        module = importlib.import_module(scene.build.__module__)
        if "resolution" in module.SceneConfig.model_fields and scene.name != "riemann_1d":
            assert scene.min_resolution, scene.name
