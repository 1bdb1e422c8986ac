"""The parallel engine's pieces in one process: the state's capacity (owned particles, then ghosts),
the halo field lists the terms declare (every neighbour read in a sweep is declared), and the whole
distributed path (decomposition, migration into curve order, plan, capacity, rebuilds past
skin / 2, collective checks, checkpoint state) run on one rank against the serial engine."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
import warp as wp
from conftest import CONFIGS

from warp_sph import Simulation
from warp_sph.config import load_config
from warp_sph.parallel import SerialComm
from warp_sph.parallel.distributed import halo_fields, share_of
from warp_sph.physics.spec import TERMS, plan_run
from warp_sph.state import SWEEPS
from warp_sph.scenes import build_scene
from warp_sph.state import CORE_FIELDS, ENTROPY_RATE, FROZEN, ParticleState, StateLayout

PHYSICS = Path(__file__).resolve().parents[2] / "warp_sph" / "physics"
SWEEP_SOURCES = {"density": PHYSICS / "density.py", "forces": PHYSICS / "forces.py"}


def declared_fields():
    fields = list(CORE_FIELDS) + [ENTROPY_RATE, FROZEN]
    for term in TERMS:
        fields += list(term.fields)
    return {f.name: f for f in fields}


def test_every_field_a_sweep_reads_of_a_neighbour_declares_it():
    """A sweep reads neighbour j's values as `name[j]`; on several processes a ghost's copy is only
    current if the field says which sweep first reads it (Field.neighbours), at or before that sweep,
    or the term whose code reads it declares it (Term.reads_of_neighbours: a core field read of j
    only by that term, e.g. the pressure-entropy weights' A_j)."""
    fields = declared_fields()
    by_terms = {name: sweep for term in TERMS for name, sweep in term.reads_of_neighbours}
    seen = set()
    for sweep, path in SWEEP_SOURCES.items():
        for name in sorted(set(re.findall(r"\b(\w+)\[j\]", path.read_text()))):
            if name not in fields:
                continue
            seen.add(name)
            first = fields[name].neighbours or by_terms.get(name)
            assert first is not None, f"{path.name} reads {name}[j] but the field does not declare `neighbours`"
            assert SWEEPS.index(first) <= SWEEPS.index(sweep), (name, first, sweep)
    # The scan finds the reads it must (it could otherwise pass by finding nothing).
    assert {"position", "mass", "density", "pressure", "sound_speed", "omega", "velocity_divergence"} <= seen
    # And nothing only read of particle i is exchanged.
    for name in ("entropy", "particle_id", "frozen", "acceleration", "entropy_rate", "alpha_rate"):
        assert fields[name].neighbours is None, name


def test_pressure_entropy_exchanges_the_entropy_before_the_density_sweep():
    """Its weights read A_j in the density sweep, its forces a_j and G_j: exchanged only in its runs."""
    lists = {}
    for formulation in ("density_entropy", "pressure_entropy"):
        config = load_config(CONFIGS / "square_contact.toml",
                             overrides=["scene.resolution=16", f"physics.formulation={formulation}"])
        lists[formulation] = halo_fields(plan_run(config, build_scene(config).initial_conditions).layout)
    assert "entropy" not in lists["density_entropy"]["density"] + lists["density_entropy"]["forces"]
    assert set(lists["pressure_entropy"]["density"]) == set(lists["density_entropy"]["density"]) | {"entropy"}
    assert {"entropy_weight", "pressure_grad_h"} <= set(lists["pressure_entropy"]["forces"])
    assert not {"entropy_weight", "pressure_grad_h"} & set(lists["density_entropy"]["forces"])


def test_halo_fields_follow_the_compiled_terms():
    config = load_config(CONFIGS / "kelvin_helmholtz.toml",
                         overrides=["scene.resolution=16", "physics.viscosity.switch=balsara"])
    plan = plan_run(config, build_scene(config).initial_conditions)
    lists = halo_fields(plan.layout)
    assert lists["density"] == ("position", "velocity", "mass")
    assert set(lists["forces"]) == {"smoothing_length", "density", "pressure", "sound_speed", "omega",
                                    "velocity_divergence", "velocity_curl", "gradient_matrix"}
    # The integral gradient's matrix C_j is read of neighbours in the forces, and only exists with it.
    config = load_config(CONFIGS / "kelvin_helmholtz.toml",
                         overrides=["scene.resolution=16", "physics.viscosity.switch=balsara", "smoothing.gradient=kernel"])
    assert "gradient_matrix" not in halo_fields(plan_run(config, build_scene(config).initial_conditions).layout)["forces"]
    # Cullen-Dehnen reads the previous acceleration of neighbours in the density sweep, alpha in the forces.
    config = load_config(CONFIGS / "kelvin_helmholtz.toml",
                         overrides=["scene.resolution=16", "physics.viscosity.switch=cullen_dehnen"])
    lists = halo_fields(plan_run(config, build_scene(config).initial_conditions).layout)
    assert lists["density"] == ("position", "velocity", "mass", "previous_acceleration")
    assert {"alpha", "omega"} <= set(lists["forces"])
    # The reconstruction reads the neighbours' velocity gradient (a tensor field) in the forces.
    config = load_config(CONFIGS / "kelvin_helmholtz.toml",
                         overrides=["scene.resolution=16", "physics.viscosity.reconstruction=limited"])
    assert "velocity_gradient" in halo_fields(plan_run(config, build_scene(config).initial_conditions).layout)["forces"]
    config = load_config(CONFIGS / "kelvin_helmholtz.toml",
                         overrides=["scene.resolution=16", "physics.viscosity.reconstruction=none"])
    assert "velocity_gradient" not in halo_fields(plan_run(config, build_scene(config).initial_conditions).layout)["forces"]
    # The conductivity's switch reads the neighbours' alpha_u (and u) in the forces.
    config = load_config(CONFIGS / "kelvin_helmholtz.toml",
                         overrides=["scene.resolution=16", "physics.conductivity.switch=laplacian"])
    assert {"specific_energy", "conduction_alpha"} <= set(
        halo_fields(plan_run(config, build_scene(config).initial_conditions).layout)["forces"])
    config = load_config(CONFIGS / "sod.toml", overrides=["smoothing.h_mode=uniform", "physics.viscosity.switch=none",
                                                          "smoothing.gradient=kernel"])
    plan = plan_run(config, build_scene(config).initial_conditions)
    assert set(halo_fields(plan.layout)["forces"]) == {"smoothing_length", "density", "pressure", "sound_speed"}


def test_share_of_covers_every_particle_once():
    for count, size in ((10, 3), (0, 2), (5, 8), (1000, 7)):
        parts = [share_of(count, r, size) for r in range(size)]
        covered = np.concatenate([np.arange(count)[s] for s in parts])
        assert np.array_equal(covered, np.arange(count))


def test_state_capacity_holds_owned_then_ghosts():
    layout = StateLayout(2, "float64", tuple(CORE_FIELDS), frozenset(f.name for f in CORE_FIELDS))
    state = ParticleState(layout, 3, "cpu", capacity=4)
    assert (state.owned_count, state.ghost_count, state.capacity, state.generation) == (3, 0, 4, 0)
    state.set_field("mass", [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="expected shape"):
        state.set_field("mass", [1.0, 2.0, 3.0, 4.0])  # owned particles only
    assert not state.set_counts(3, 1)  # fits: same arrays
    state.mass.numpy()[3] = 9.0  # a ghost's slot
    assert np.array_equal(state.get_field("mass"), [1.0, 2.0, 3.0])
    assert state.total_count == 4 and state.particle_count == 3
    assert state.set_counts(4, 6, headroom=1.5)  # grows: reallocated, owned values kept, generation bumped
    assert state.capacity == 15 and state.generation == 1
    assert np.array_equal(state.get_field("mass")[:3], [1.0, 2.0, 3.0])
    state.set_counts(0, 0)
    assert state.get_field("position").shape == (0, 2)


@pytest.mark.parametrize("config, overrides, steps", [
    ("sod.toml", ["scene.resolution=100"], 60),
    ("kelvin_helmholtz.toml", ["scene.resolution=16", "run.precision=float64"], 8),
], ids=["sod", "kelvin_helmholtz"])
def test_distributed_path_on_one_process_matches_the_serial_engine(config, overrides, steps):
    serial = Simulation.from_config(CONFIGS / config, overrides=overrides, device="cpu")
    distributed = Simulation.from_config(CONFIGS / config, overrides=overrides, device="cpu", comm=SerialComm())
    assert distributed.parallel is None  # one process: the serial engine unless asked
    parsed = load_config(CONFIGS / config, overrides=overrides)
    distributed = Simulation(build_scene(parsed).initial_conditions, parsed, comm=SerialComm(), distributed=True)
    assert distributed.parallel is not None and not distributed.integrator.use_graph
    serial.step(steps)
    distributed.step(steps)
    for name in ("position", "velocity", "density", "pressure", "smoothing_length"):
        a, b = serial.get(name), distributed.get(name)
        assert np.abs(a - b).max() <= 1e-12 * np.abs(a).max(), name
    # Migration sorted the owned particles by curve key, then id: memory order differs from the input.
    ids = distributed.get("particle_id", order="memory")
    assert sorted(ids) == list(range(len(ids)))
    for key, value in serial.totals().items():
        assert distributed.totals()[key] == pytest.approx(value, rel=1e-12, abs=1e-14)
    if config == "sod.toml":
        assert distributed.parallel.rebuilds > 1  # the gas moved more than skin / 2: rebuilt
    assert distributed.parallel.plan.ghost_count == 0 and distributed.state.ghost_count == 0


def test_distributed_checks_and_checkpoint_state_on_one_process():
    config = load_config(CONFIGS / "sod.toml", overrides=["scene.resolution=100"])
    scene = build_scene(config)
    sim = Simulation(scene.initial_conditions, config, comm=SerialComm(), distributed=True, keep_last_good=True)
    sim.step(10)
    saved = sim.state_dict()
    assert saved["scalars"]["particle_count"] == sim.particle_total
    assert "parallel/send_index" in saved["arrays"] and "splitters" in saved["scalars"]["parallel"]
    expected = sim.get("density")
    sim.step(5)
    sim.load_state_dict(saved)
    assert sim.step_count == 10 and np.array_equal(sim.get("density"), expected)
    # A NaN is found by the collective guard, named by particle id, and the last good state restores.
    velocity = sim.state.velocity.numpy()
    velocity[3] = np.nan
    sim.state.velocity.assign(wp.array(velocity, dtype=sim.state.velocity.dtype, device="cpu"))
    pid = int(sim.state.get_field("particle_id")[3])
    from warp_sph.simulation import NonFiniteStateError

    with pytest.raises(NonFiniteStateError, match="non-finite") as err:
        sim.check_finite()
    assert err.value.particle_id == pid
    assert sim.restore_last_good()
    sim.step(2)
    assert np.isfinite(sim.get("velocity")).all()


def test_one_process_never_imports_mpi4py(tmp_path):
    """A plain process builds, steps and writes a run without loading MPI (mpi4py's import is what
    makes a process an MPI process)."""
    import subprocess
    import sys

    code = (
        "import sys\n"
        "from warp_sph.cli import main\n"
        f"assert main(['run', {str(CONFIGS / 'sod.toml')!r}, '--out', {str(tmp_path / 'run')!r}, '--quiet',\n"
        "             '--set', 'scene.resolution=50', '--max-steps', '3']) == 0\n"
        "from warp_sph import Simulation\n"
        f"sim = Simulation.from_config({str(CONFIGS / 'sod.toml')!r}, overrides=['scene.resolution=50'])\n"
        "assert sim.parallel is None and sim.comm.size == 1\n"
        "print('mpi4py' in sys.modules)\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    assert result.stdout.strip().splitlines()[-1] == "False"
