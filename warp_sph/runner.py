"""Run a config end to end: build the scene, step it, write snapshots, the .pvd and the totals."""

from __future__ import annotations

import sys
import time as wallclock
from dataclasses import dataclass
from pathlib import Path

import warp as wp

from .config import Config
from .scene import build_scene
from .schema import ConfigError
from .simulation import NonFiniteStateError, Simulation


class SetupError(ValueError):
    """The config is valid but its scene cannot be set up (e.g. a periodic box too small for h)."""


@dataclass
class RunSummary:
    steps: int
    time: float
    wall_seconds: float
    particle_count: int
    snapshots: int
    output_directory: Path | None
    completed: bool
    device: str

    @property
    def particle_steps_per_second(self) -> float:
        return self.steps * self.particle_count / self.wall_seconds if self.wall_seconds > 0 else 0.0


def default_output_directory(config: Config) -> Path:
    return Path(config.output.directory) if config.output.directory else Path("runs") / config.name


def run_config(
    config: Config,
    output_directory: str | Path | None = None,
    write_output: bool = True,
    overwrite: bool = False,
    max_steps: int | None = None,
    log=sys.stdout,
) -> RunSummary:
    from . import __version__

    # Everything that can fail on the input happens before the run directory is touched.
    try:
        scene = build_scene(config)
        sim = Simulation(scene.initial_conditions, scene.solver_options, device=config.run.device, scene=scene,
                         keep_last_good=write_output)
    except ConfigError:
        raise
    except ValueError as err:
        raise SetupError(str(err)) from err
    run_dir = None
    if write_output:
        from .io.run_directory import RunDirectory

        run_dir = RunDirectory(output_directory or default_output_directory(config), overwrite=overwrite)
        run_dir.write_config(config.to_dict())
    metadata = {}
    if run_dir is not None:
        metadata = {
            "warp_version": wp.__version__,
            "warp_sph_version": __version__,
            "device": str(sim.device),
            "device_name": sim.device.name,
            "precision": config.run.precision,
            "scene": config.scene_type,
            "particle_count": sim.state.particle_count,
            "integrator": sim.integrator.scheme,
            "compiled_terms": compiled_terms(sim.options, sim.spec.frozen_particles),
        }
        run_dir.write_metadata(metadata)
    snapshots = 0

    def write_snapshot(s: Simulation):
        nonlocal snapshots
        if run_dir is not None:
            run_dir.write_snapshot(snapshots, s.time, s.get("position"), s.snapshot_fields())
            run_dir.append_totals({"time": s.time, "step": s.step_count, **s.totals()})
            label = f"snapshot {snapshots:4d}"
        else:
            label = "progress"
        snapshots += 1
        if log is not None:
            print(f"{label}  t = {s.time:.6g}  step {s.step_count}  dt = {s.dt:.3g}", file=log)

    start = wallclock.perf_counter()
    try:
        completed = sim.run(config.time.t_end, config.output_interval, on_snapshot=write_snapshot, max_steps=max_steps)
    except NonFiniteStateError as err:
        # Everything already written stays as it is; the bad state itself is never written, but the
        # last state that passed the check is, as a final snapshot, so the failure can be inspected.
        if run_dir is not None and sim.restore_last_good():
            last = run_dir.pvd.entries()[-1][0] if run_dir.pvd.entries() else None
            if last is None or sim.time > last:
                write_snapshot(sim)
            run_dir.write_metadata({**metadata, "failed": str(err), "last_good_time": sim.time,
                                    "last_good_step": sim.step_count})
        raise
    wall = wallclock.perf_counter() - start
    return RunSummary(
        steps=sim.step_count,
        time=sim.time,
        wall_seconds=wall,
        particle_count=sim.state.particle_count,
        snapshots=snapshots,
        output_directory=None if run_dir is None else run_dir.path,
        completed=completed,
        device=str(sim.device),
    )


def compiled_terms(options, frozen_particles: bool) -> list[str]:
    """What a run's kernels contain (for metadata and `warp-sph check`)."""
    terms = ["density_summation", "entropy_eos", "pressure_force", "cfl_signal_velocity"]
    if options.viscosity is not None:
        terms += [f"viscosity:{options.viscosity.model}", "viscous_entropy_rate"]
        if options.viscosity.switch != "none":
            terms.append(f"viscosity_switch:{options.viscosity.switch}")
    if options.adaptive_h:
        terms += ["adaptive_smoothing_length", "grad_h_terms"]
    if frozen_particles:
        terms.append("frozen_buffer_particles")
    return terms
