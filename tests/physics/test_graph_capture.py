"""Graph replay of whole steps (run.graph): same results as eager launches, bit for bit."""

import numpy as np
import pytest

from warp_sph import Simulation

CASES = [
    ("sod.toml", []),  # RK2 with viscosity; sorted every 25 steps
    ("sod.toml", ["integrator.scheme=leapfrog", "run.sort_interval=7"]),
    ("kelvin_helmholtz.toml", ["scene.resolution=24"]),  # adaptive h, Balsara switch
    ("sedov_2d.toml", ["scene.resolution=16", "run.check_interval=4"]),  # the blast resizes the grid
]


@pytest.mark.parametrize("config,overrides", CASES, ids=["sod-rk2", "sod-leapfrog", "kh-adaptive", "sedov-resized-grid"])
def test_graph_replay_matches_eager_launches(configs_dir, config, overrides):
    runs = {}
    for mode in ("off", "on"):
        sim = Simulation.from_config(configs_dir / config, overrides=overrides + [f"run.graph={mode}"], device="cpu")
        generation = sim.solver.grid_generation
        sim.advance_to(0.05)
        sim.step(3)
        runs[mode] = sim
        resized = sim.solver.grid_generation > generation
    eager, graph = runs["off"], runs["on"]
    assert eager.integrator.graph_replays == 0
    assert graph.integrator.graph_replays > graph.step_count // 2
    assert graph.step_count == eager.step_count and graph.time == eager.time
    if "sedov" in config:
        assert resized, "the case must exercise graphs captured before a grid resize"
    for field in ("position", "velocity", "entropy", "density"):
        np.testing.assert_array_equal(graph.get(field), eager.get(field), err_msg=field)


def test_graph_mode_is_checked(configs_dir):
    with pytest.raises(ValueError, match="run.graph"):
        Simulation.from_config(configs_dir / "sod.toml", overrides=["run.graph=sometimes"], device="cpu")
