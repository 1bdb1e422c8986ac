"""Run a config end to end: build the scene, step it, write snapshots, the .pvd, the totals and
restart checkpoints; show progress; resume from a checkpoint (see warp_sph.checkpoint).

On several processes (`comm`, e.g. `mpiexec -n 4 warp-sph run ...`) every process runs this
function alike: rank 0 owns the run directory (config.toml, metadata.json with the rank count,
totals.csv, sim.pvd) and prints, every rank writes its piece of each snapshot and checkpoint
(warp_sph.parallel.output, warp_sph.checkpoint), and every decision is taken alike everywhere.
"""

from __future__ import annotations

import json
import math
import sys
import time as wallclock
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import tomli_w
import warp as wp

from .config import Config
from .parallel.comm import world
from .parallel.output import shared_run_directory
from .scenes import build_scene
from .schedules import Callback, IterationInterval
from .schema import ConfigError
from .simulation import NonFiniteStateError, Simulation


class SetupError(ValueError):
    """The config is valid but its scene cannot be set up (e.g. a periodic box too small for h)."""


MOMENTUM_REFERENCE = "sum m|v| at t = 0"


@dataclass
class RunSummary:
    steps: int
    """Steps from t = 0 (a resumed run counts the steps before the checkpoint too)."""
    time: float
    wall_seconds: float
    """Wall time of this invocation (building the scene excluded)."""
    particle_count: int
    snapshots: int
    output_directory: Path | None
    completed: bool
    device: str
    steps_taken: int = 0
    """Steps taken by this invocation."""
    start_time: float = 0.0
    start_step: int = 0
    resumed_from: Path | None = None
    """The checkpoint this invocation continued from, or None."""
    initial_totals: dict = field(default_factory=dict)
    final_totals: dict = field(default_factory=dict)
    conservation: dict = field(default_factory=dict)
    """Relative errors at the end against t = 0: mass (M - M0) / M0; momentum_<axis> (P - P0) / S with S
    the momentum reference (MOMENTUM_REFERENCE; the final sum m|v| if that is 0; 1 if both are);
    total_energy (E - E0) / |E0|."""
    momentum_reference: str = MOMENTUM_REFERENCE
    files: list = field(default_factory=list)
    """Every file the run directory holds for this run (absolute paths), checkpoints last."""
    checkpoints: list = field(default_factory=list)
    ranks: int = 1
    """MPI processes of the run (rank 0's device is `device`)."""

    @property
    def particle_steps_per_second(self) -> float:
        return self.steps_taken * self.particle_count / self.wall_seconds if self.wall_seconds > 0 else 0.0


def default_output_directory(config: Config) -> Path:
    return Path(config.output.directory) if config.output.directory else Path("runs") / config.name


def momentum_scale(sim: Simulation) -> float:
    """sum_i m_i |v_i| (float64, on the host; over all processes)."""
    m = sim.get("mass", order="memory").astype(np.float64)
    v = sim.get("velocity", order="memory").astype(np.float64).reshape(len(m), -1)
    return float(sim.allreduce(float(np.sum(m * np.linalg.norm(v, axis=1))), "sum"))


def conservation_errors(initial: dict, final: dict, scale: float) -> dict[str, float]:
    """Relative errors of the conserved totals (see RunSummary.conservation)."""
    if not initial or not final:
        return {}
    out = {"mass": (final["mass"] - initial["mass"]) / initial["mass"] if initial["mass"] else 0.0}
    scale = scale if scale > 0 else 1.0
    for key in initial:
        if key.startswith("momentum_"):
            out[key] = (final[key] - initial[key]) / scale
    e0 = initial["total_energy"]
    out["total_energy"] = (final["total_energy"] - e0) / abs(e0) if e0 else final["total_energy"] - e0
    return out


def run_config(
    config: Config,
    output_directory: str | Path | None = None,
    write_output: bool = True,
    overwrite: bool = False,
    max_steps: int | None = None,
    log=sys.stdout,
    resume: str | Path | None = None,
    progress: str = "auto",
    comm=None,
) -> RunSummary:
    """Run `config`; `log` gets the progress (a bar on a terminal, else a line per snapshot; None: nothing).

    resume: a run directory to continue from its last checkpoint (see warp_sph.checkpoint); without a
    checkpoint the run starts again from t = 0 in that directory. max_steps counts from t = 0.
    progress: "auto" (bar if `log` is a terminal), "bar", "lines" or "off".
    comm: the processes of the run (default warp_sph.parallel.world()); only rank 0 logs.
    """
    from . import __version__
    from . import checkpoint as ckpt
    from .progress import RunProgress

    comm = world() if comm is None else comm
    root = comm.rank == 0
    if not root:
        log = None
    checkpoint = None
    if resume is not None:
        checkpoint = _open_resume(config, resume, output_directory, write_output, overwrite, comm)
        output_directory = resume
        overwrite = checkpoint is None  # no checkpoint: start again in that directory

    # Everything that can fail on the input happens before the run directory is touched.
    try:
        scene = build_scene(config)
        sim = Simulation(scene.initial_conditions, config, scene=scene, keep_last_good=write_output, comm=comm)
    except ConfigError:
        raise
    except ValueError as err:
        raise SetupError(str(err)) from err
    if checkpoint is not None:
        try:
            sim.load_state_dict(checkpoint.state)
        except ValueError as err:
            raise ConfigError("--resume", str(resume), "", message=(
                f"--resume: the config sets up a different simulation from {checkpoint.path.name}: {err} "
                f"(a scene's set-up may depend on time.t_end, e.g. riemann_1d's extended domain)")) from err

    if checkpoint is None:
        initial_totals, scale = sim.totals(), momentum_scale(sim)  # t = 0: derived fields are current
        snapshots, start_index = 0, 0
    else:
        initial_totals, scale = checkpoint.run["initial_totals"], float(checkpoint.run["momentum_scale"])
        snapshots, start_index = int(checkpoint.run["snapshots"]), checkpoint.index + 1
    config_text = tomli_w.dumps(config.to_dict())

    run_dir = None
    metadata = {}
    if write_output:
        from .io.run_directory import METADATA_NAME, RunDirectory

        path = Path(output_directory or default_output_directory(config))
        if checkpoint is None:
            def make():
                made = RunDirectory(path, overwrite=overwrite)
                ckpt.remove_checkpoints(made.path)  # --overwrite keeps no stale checkpoint to resume from
                return made
        else:
            previous = {}
            try:
                previous = json.loads((path / METADATA_NAME).read_text())
            except (OSError, ValueError):
                pass
            metadata["created"] = previous.get("created")
            metadata["resumes"] = list(previous.get("resumes", [])) + [ckpt.resume_record(checkpoint)]

            def make():
                return ckpt.reopen_run_directory(path, checkpoint)
        # Rank 0 makes (or cuts back) the directory; its error, if any, is raised on every rank.
        run_dir = shared_run_directory(comm, path, make)
        run_dir.write_config(config.to_dict())
        metadata = {
            **{k: v for k, v in metadata.items() if v is not None},
            "warp_version": wp.__version__,
            "warp_sph_version": __version__,
            "device": str(sim.device),
            "device_name": sim.device.name,
            "precision": config.run.precision,
            "scene": config.scene_type,
            "particle_count": sim.particle_total,
            "ranks": comm.size,
            "integrator": sim.integrator.scheme,
            "compiled_terms": sim.spec.compiled_terms,
            # The box, for readers of the run (warp_sph.read_run, the maps of `warp-sph plot`).
            "domain": domain_record(scene.initial_conditions.domain),
        }
        if sim.parallel is not None:
            metadata["devices"] = [str(d) for d in comm.allgather(str(sim.device))]
        run_dir.write_metadata(metadata)

    writer = None if run_dir is None else ckpt.CheckpointWriter(run_dir.path, next_index=start_index)
    last_written = [sim.time if checkpoint is not None else None]
    start = wallclock.perf_counter()
    start_time, start_step = sim.time, sim.step_count
    display = RunProgress(log, progress, config.time.t_end, sim.particle_total, start_time, start_step)

    def save_checkpoint(s: Simulation):
        writer.save(s, {
            "snapshots": snapshots,
            "next_output_index": math.floor(s.time / config.output_interval + 1e-9) + 1,
            "output_interval": config.output_interval,
            "t_end": config.time.t_end,
            "config": config_text,
            "initial_totals": initial_totals,
            "momentum_scale": scale,
            "warp_sph_version": __version__,
            "warp_version": wp.__version__,
            "device": str(s.device),
            "wall_seconds": wallclock.perf_counter() - start,
        })

    def write_snapshot(s: Simulation):
        nonlocal snapshots
        if last_written[0] is not None and s.time <= last_written[0]:
            return  # e.g. resumed with --max-steps already reached: this time is on disk
        if run_dir is not None:
            positions, fields = s.snapshot()  # this process's particles (all of them in one process)
            run_dir.write_snapshot(snapshots, s.time, positions, fields)
            run_dir.append_totals({"time": s.time, "step": s.step_count, **s.totals()})
            label = f"snapshot {snapshots:4d}"
            last_written[0] = s.time
        else:
            label = "progress"
        snapshots += 1
        display.snapshot(s, label)

    # Everything periodic, in the order it runs at a host check: a checkpoint counts the snapshot
    # taken at the same time. The end of a run is always resumable (a longer t_end continues it).
    callbacks = [Callback(write_snapshot, config.output.snapshot_schedule(config.time.t_end), "snapshot",
                          at_start=True, at_end=True)]
    checkpoint_schedule = config.output.checkpoint_schedule(config.time.t_end)
    if writer is not None and checkpoint_schedule is not None:
        callbacks.append(Callback(save_checkpoint, checkpoint_schedule, "checkpoint", at_end=True))
    callbacks.append(Callback(display.batch, IterationInterval(1), "progress"))

    try:
        if sim.time >= config.time.t_end:
            completed = True  # resumed at the end: nothing left to do
        elif max_steps is not None and sim.step_count >= max_steps:
            completed = False
        else:
            completed = sim.run(config.time.t_end, callbacks, max_steps=max_steps)
    except NonFiniteStateError as err:
        display.close()
        # Everything already written stays as it is; the bad state itself is never written, but the
        # last state that passed the check is, as a final snapshot, so the failure can be inspected.
        if run_dir is not None and sim.restore_last_good():
            last = run_dir.pvd.entries()[-1][0] if run_dir.pvd.entries() else None
            note = {}
            if last is None or sim.time > last:
                try:
                    write_snapshot(sim)
                except NonFiniteStateError as again:
                    # The last checked state fails at its own positions (RK2 midpoint passed): keep
                    # the snapshots as they are and say so.
                    note = {"last_good_not_written": str(again)}
            run_dir.write_metadata({**metadata, "failed": str(err), "last_good_time": sim.time,
                                    "last_good_step": sim.step_count, **note})
        raise
    finally:
        display.close()
    wall = wallclock.perf_counter() - start
    final_totals = sim.totals()

    files, checkpoints = [], []
    if run_dir is not None:
        from .io.run_directory import CONFIG_NAME, METADATA_NAME, TOTALS_NAME

        files = [run_dir.path / name for name in (CONFIG_NAME, METADATA_NAME, TOTALS_NAME)]
        files.append(run_dir.pvd_path)
        files += [run_dir.pvd_path.parent / rel for _, rel in run_dir.pvd.entries()]
        checkpoints = [p for _, p in ckpt.list_checkpoints(run_dir.path)]
        files += checkpoints
    return RunSummary(
        steps=sim.step_count,
        time=sim.time,
        wall_seconds=wall,
        particle_count=sim.particle_total,
        snapshots=snapshots,
        output_directory=None if run_dir is None else run_dir.path,
        completed=completed,
        device=str(sim.device),
        steps_taken=sim.step_count - start_step,
        start_time=start_time,
        start_step=start_step,
        resumed_from=None if checkpoint is None else checkpoint.path,
        initial_totals=dict(initial_totals),
        final_totals=final_totals,
        conservation=conservation_errors(initial_totals, final_totals, scale),
        momentum_reference=MOMENTUM_REFERENCE if scale > 0 else "nothing: absolute, the gas starts at rest",
        files=files,
        checkpoints=checkpoints,
        ranks=comm.size,
    )


def _open_resume(config: Config, resume, output_directory, write_output: bool, overwrite: bool, comm=None):
    """Check the --resume arguments and the run directory; the checkpoint to continue from, or None."""
    from . import checkpoint as ckpt
    from .io.run_directory import CONFIG_NAME

    if not write_output:
        raise ConfigError("--no-output", True, "", message="--no-output cannot be combined with --resume")
    if overwrite:
        raise ConfigError("--overwrite", True, "", message="--overwrite cannot be combined with --resume "
                          "(it would discard the run being resumed)")
    path = Path(resume)
    if output_directory is not None and Path(output_directory).absolute() != path.absolute():
        raise ConfigError("--out", str(output_directory), "", message=f"--out {output_directory} cannot be "
                          f"combined with --resume {resume}: a resumed run writes to its own run directory")
    if not (path / CONFIG_NAME).is_file():
        raise ConfigError("--resume", str(resume), "", message=f"--resume {resume}: not a run directory written "
                          f"by `warp-sph run` (no {CONFIG_NAME})")
    checkpoint = ckpt.latest_checkpoint(path, comm=comm)
    if checkpoint is None:
        if comm is None or comm.rank == 0:
            print(f"warp-sph: note: no checkpoint in {path}: starting again from t = 0", file=sys.stderr)
        return None
    ckpt.check_resumable(checkpoint, config)
    return checkpoint


def domain_record(domain) -> dict:
    """The simulation box as metadata.json holds it (read back by warp_sph.read_run)."""
    return {"lower": [float(v) for v in domain.lower], "upper": [float(v) for v in domain.upper],
            "periodic": [bool(v) for v in domain.periodic]}
