"""No host read inside the steps of a batch, for every shipped config.

A batch is `Simulation.step(k)`: k integrator steps launched without waiting for the device, then
one host check (clock read, NaN guard, grid adaptation), which reads the device on purpose. After
the first steps (compilation, first-time set-up) the test counts, with warp_sph.launch_counter,
what each integrator step of a batch asks of Warp: kernel launches, device-to-host reads
(`.numpy()`, `.list()`, `.to("cpu")`, ...) and synchronisations. On the CPU device nothing is
copied, but each such call would be a synchronous copy on a GPU, so one inside a step fails the
test, naming the line that made it. Reads of the host check itself are reported, not failed.

Launches per step are printed (pytest -s, or -rP) and stand in every assertion message.
"""

from __future__ import annotations

import importlib.util
import tomllib
from pathlib import Path

import pytest

from warp_sph.launch_counter import HOST_READS, LaunchCounter
from warp_sph.simulation import Simulation

REPO = Path(__file__).resolve().parents[2]
CONFIGS = sorted((REPO / "configs").glob("*.toml"))


def _small_resolutions() -> dict:
    """The smoke test's small resolution per scene type (one list to extend for a new scene)."""
    spec = importlib.util.spec_from_file_location("configs_smoke", REPO / "tests" / "scenes" / "test_configs_smoke.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.SMALL_RESOLUTION


SMALL_RESOLUTION = _small_resolutions()
SORT_INTERVAL = 4
"""The shipped configs sort every 25 steps; every 4th here, so that the counted batch holds sort steps."""
WARMUP_STEPS = SORT_INTERVAL
"""Steps before counting: the first step of each launch sequence (with and without the sort) compiles."""
CASES = [(path, []) for path in CONFIGS] + [(REPO / "configs" / "evrard.toml", ["physics.gravity.method=tree"])]
"""Every shipped config, and Evrard with tree gravity (the one solver no shipped config takes)."""


def _case_id(case) -> str:
    path, overrides = case
    return path.stem + "".join(f"[{o}]" for o in overrides)


def build(path: Path, overrides, device) -> Simulation:
    with open(path, "rb") as f:
        scene_type = tomllib.load(f)["scene"]["type"]
    assert scene_type in SMALL_RESOLUTION, f"add a small test resolution for scene type {scene_type!r}"
    resolution = SMALL_RESOLUTION[scene_type]
    overrides = list(overrides) + [f"run.sort_interval={SORT_INTERVAL}"] + (
        [] if resolution is None else [f"scene.resolution={resolution}"])
    return Simulation.from_config(path, overrides=overrides, device=device)


def count_batch(sim: Simulation) -> tuple[LaunchCounter, int]:
    """One batch of run.check_interval steps, counted; the steps' events have phase "step", the
    host check's "check"."""
    batch = sim.config.run.check_interval
    with LaunchCounter() as counter, counter.phase_of(sim.integrator, "step"), counter.phase_named("check"):
        sim.step(batch)
    return counter, batch


def summary(name: str, sim: Simulation, counter: LaunchCounter) -> str:
    per_step = counter.per_call("step")
    check = counter.totals("check")
    kernels = ", ".join(f"{k.rpartition('__locals__')[2]} {n / counter.calls['step']:g}"
                        for k, (n, _) in counter.by_name("step").items())
    return (f"{name} (N = {sim.state.particle_count}, {sim.integrator.scheme}): per step "
            f"{per_step['launch']:.2f} launches, {per_step['native']:.2f} native ops, {per_step['copy']:.2f} copies, "
            f"{per_step['memset']:.2f} memsets, {per_step['d2h']:g} host reads, {per_step['sync']:g} syncs, "
            f"{per_step['h2d']:g} host writes, {per_step['alloc']:g} allocations; host check: {check['d2h']} reads, "
            f"{check['launch']} launches; kernels/step: {kernels}")


@pytest.mark.parametrize("case", CASES, ids=[_case_id(c) for c in CASES])
def test_no_host_read_inside_the_steps_of_a_batch(case, device):
    path, overrides = case
    sim = build(path, overrides, device)
    sim.step(WARMUP_STEPS)
    counter, batch = count_batch(sim)
    line = summary(_case_id(case), sim, counter)
    print("\n" + line)
    assert counter.calls["step"] == batch, line
    assert counter.per_call("step")["launch"] >= 3, "the counter saw no launches: " + line
    reads = counter.events("step", HOST_READS)
    assert not reads, (f"{len(reads)} host reads/syncs inside the {batch} steps of a batch:\n"
                       f"{counter.describe(reads)}\n{line}")


def test_the_counter_sees_a_read_inside_a_step(device):
    """The check can fail: a `.numpy()` slipped into a step is caught and located."""
    sim = build(REPO / "configs" / "sod.toml", [], device)
    sim.step(WARMUP_STEPS)
    integrator = sim.integrator
    choose = integrator._choose_time_step

    def choose_and_peek():
        choose()
        integrator.clock.numpy()  # the read a careless change might add

    integrator._choose_time_step = choose_and_peek
    try:
        counter, batch = count_batch(sim)
    finally:
        del integrator._choose_time_step
    reads = counter.events("step", "d2h")
    assert len(reads) == batch
    assert reads[0].name == "array.numpy" and reads[0].where.startswith("warp_sph/integrators.py:")
    assert reads[0].stack[0].startswith("warp_sph/simulation.py:") and "in step" in reads[0].stack[0]
    assert counter.events("check", "d2h"), "the host check reads the clock"


def test_the_counter_restores_warp():
    import warp as wp

    launch, numpy = wp.launch, wp.array.numpy
    with LaunchCounter():
        assert wp.launch is not launch and wp.array.numpy is not numpy
    assert wp.launch is launch and wp.array.numpy is numpy
