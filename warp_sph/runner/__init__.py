"""Run a config end to end: size it, build the scene, step it, write snapshots, the .pvd, the totals and
restart checkpoints; show progress; resume from a checkpoint (see warp_sph.checkpoint).

    run_config(config, ...)           what `warp-sph run` does
    write_run(sim, directory, ...)    the same run directory from a Simulation made in Python

Before anything is allocated: run.device must exist (warp_sph.devices), the output plan must be
sane (output.max_snapshots) and the estimated memory must fit (warp_sph.resources); the output
directory must be writable. After the scene is built, degenerate input is refused
(warp_sph.input_checks). Failures and signals:

- a non-finite state or a collapsed time step (simulation.NonFiniteStateError): the last state that
  passed the check is restored and written as a final snapshot; status "failed";
- SIGINT / SIGTERM (warp_sph.interrupts): the batch in flight finishes, a checkpoint of that state is
  written and interrupts.Interrupted is raised carrying the resume command; status "interrupted".

`metadata.json` holds `status` (running, finished, interrupted, failed) with steps, simulated time and
wall time, rewritten at every snapshot and checkpoint, so another process can tell a finished run
from a killed one (a killed run stays "running": its `pid` and `host` say where it ran).
The end-of-run conservation errors account for boundary work and external fields (warp_sph.budget).

On several processes (`comm`, e.g. `mpiexec -n 4 warp-sph run ...`) every process runs this
function alike: rank 0 owns the run directory (config.toml, metadata.json with the rank count,
totals.csv, sim.pvd) and prints, every rank writes its piece of each snapshot and checkpoint
(warp_sph.parallel.output, warp_sph.checkpoint), and every decision is taken alike everywhere
(a signal stops every process at the same host check).

Modules: this one (the entry points and the run loop), preflight.py (what is checked and built
before anything is written), recorder.py (what a run writes while it steps and when it ends).
"""

from __future__ import annotations

import contextlib
import json
import sys
from pathlib import Path

from .. import checkpoint as ckpt
from .. import resources
from ..config import Config
from ..devices import CompileNotice, resolve
from ..interrupts import InterruptGuard, Interrupted
from ..parallel.comm import world
from ..parallel.output import shared_run_directory
from ..schema import ConfigError, to_dict
from ..simulation import NonFiniteStateError, Simulation
from .preflight import (
    SetupError,
    build_simulation,
    check_output_fields,
    check_writable,
    config_header,
    default_output_directory,
    lock_run_directory,
    on_rank_zero,
    open_resume,
    setup_config,
)
from .recorder import (
    ENERGY_REFERENCE,
    MOMENTUM_REFERENCE,
    STATUSES,
    RunRecorder,
    RunSummary,
    domain_record,
    resume_command,
)

__all__ = [
    "ENERGY_REFERENCE", "MOMENTUM_REFERENCE", "STATUSES", "RunRecorder", "RunSummary", "SetupError",
    "default_output_directory", "domain_record", "resume_command", "run_config", "write_run",
]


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
    Raises ConfigError/SetupError before anything is written for input that cannot run, NonFiniteStateError
    when the state fails, interrupts.Interrupted on SIGINT/SIGTERM (after writing a checkpoint).
    """
    with InterruptGuard() as guard:
        return _run_config(config, output_directory, write_output, overwrite, max_steps, log, resume, progress,
                           guard, world() if comm is None else comm)


def _run_config(config, output_directory, write_output, overwrite, max_steps, log, resume, progress, guard, comm):
    # The run directory's lock (rank 0 holds it) is taken before anything in it is read or removed,
    # and held until the run has ended, however it ends.
    with contextlib.ExitStack() as held:
        return _run_locked(config, output_directory, write_output, overwrite, max_steps, log, resume, progress,
                           guard, comm, held)


def _run_locked(config, output_directory, write_output, overwrite, max_steps, log, resume, progress, guard, comm,
                held):
    if comm.rank != 0:
        log = None
    checkpoint = None
    locked = False
    if resume is not None and write_output and Path(resume).is_dir():
        held.callback(lock_run_directory(comm, Path(resume)).release)
        locked = True
    if resume is not None:
        checkpoint = open_resume(config, resume, output_directory, write_output, overwrite, comm)
        output_directory = resume
        overwrite = checkpoint is None  # no checkpoint: start again in that directory
    # A resumed scene is set up as the run was at t = 0: a scene's layout may depend on time.t_end
    # (riemann_1d extends its tube by the distance a signal travels by t_end), and a longer t_end
    # continues the particles of the checkpoint.
    setup = config if checkpoint is None else setup_config(config, checkpoint, announce=comm.rank == 0)

    # Everything that can fail on the input happens before the run directory is touched, and the
    # sizes before anything is allocated.
    device = resolve(config)
    particles, _ = resources.particle_count(setup)
    resources.check_output_plan(config, particles)
    resources.check_memory(setup, device, write_output=write_output, particles=particles)
    path = Path(output_directory or default_output_directory(config)) if write_output else None
    if path is not None:
        on_rank_zero(comm, lambda: check_writable(path))
        if not locked:
            held.callback(lock_run_directory(comm, path).release)

    with CompileNotice(log if progress != "off" else None):
        # On several processes each one takes its own device (cuda:<node-local rank>, devices.resolve_device).
        sim, scene = build_simulation(setup, device if comm.size == 1 else None, keep_last_good=write_output, comm=comm)
        if checkpoint is not None:
            try:
                sim.load_state_dict(checkpoint.state)
            except ValueError as err:
                raise ConfigError("--resume", str(resume), "", message=(
                    f"--resume: the config sets up a different simulation from {checkpoint.path.name}: {err}"
                )) from err
        run_dir = None
        metadata = {}
        if path is not None:
            from ..io.run_directory import METADATA_NAME, RunDirectory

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
            run_dir.write_config(config.to_dict(), header=config_header(config))
            metadata = {k: v for k, v in metadata.items() if v is not None}
        return _execute(sim, config, config.time.t_end, run_dir=run_dir, metadata=metadata, checkpoint=checkpoint,
                        max_steps=max_steps, log=log, progress=progress, guard=guard, checkpoints=True,
                        setup_t_end=setup.time.t_end)


def write_run(sim: Simulation, directory: str | Path, t_end: float | None = None, *, interval: float | None = None,
              overwrite: bool = False, max_steps: int | None = None, log=None, progress: str = "auto",
              checkpoints: bool = False) -> RunSummary:
    """Advance a Simulation made in Python to `t_end` (default time.t_end of its config) and write a run
    directory as `warp-sph run` does: snapshots every `interval` (default output.interval, else
    t_end / 10) in sim.pvd, totals.csv, metadata.json (status, domain, versions) and the config tables
    in config.toml; `warp_sph.read_run(directory)` and `warp-sph plot` read it back. checkpoints: also
    write restart checkpoints (resumable with `warp-sph run` only when the config is a whole config file
    with a scene).
    """
    from ..io.run_directory import RunLock

    config = sim.config
    t_end = t_end if t_end is not None else config.time.t_end
    if t_end is None:
        raise ValueError("write_run: give t_end (the simulation's config has no time.t_end)")
    if not t_end > sim.time:
        raise ValueError(f"write_run: t_end = {t_end} must be after the current time {sim.time}")
    lock = RunLock(directory).acquire()
    try:
        return _write_run_locked(sim, config, directory, t_end, interval, overwrite, max_steps, log, progress,
                                 checkpoints)
    finally:
        lock.release()


def _write_run_locked(sim, config, directory, t_end, interval, overwrite, max_steps, log, progress, checkpoints):
    from ..io.run_directory import RunDirectory

    check_output_fields(sim, config.output)  # before anything is written
    run_dir = RunDirectory(directory, overwrite=overwrite)
    data = config.to_dict() if isinstance(config, Config) else to_dict(config)
    data.setdefault("time", {})["t_end"] = float(t_end)
    if interval is not None:
        data.setdefault("output", {})["interval"] = float(interval)
    run_dir.write_config(data)
    output = config.output if interval is None else config.output.model_copy(update={"interval": float(interval)})
    with InterruptGuard() as guard:
        return _execute(sim, config, float(t_end), run_dir=run_dir, metadata={}, checkpoint=None, max_steps=max_steps,
                        log=log, progress=progress, guard=guard, checkpoints=checkpoints, output=output)


def _execute(sim: Simulation, config, t_end: float, *, run_dir, metadata: dict, checkpoint, max_steps, log,
             progress, guard, checkpoints: bool, output=None, setup_t_end: float | None = None) -> RunSummary:
    """The run loop shared by run_config and write_run: the schedules call the recorder between
    batches; how the run ends (finished, failed, interrupted) is the recorder's to write."""
    recorder = RunRecorder(sim, config, t_end, run_dir=run_dir, metadata=metadata, checkpoint=checkpoint,
                           output=output if output is not None else config.output, checkpoints=checkpoints,
                           log=log, progress=progress, setup_t_end=setup_t_end)
    callbacks = recorder.callbacks(_interrupt_check(guard, sim))
    guard.running()
    try:
        if sim.time >= t_end:
            completed = True  # resumed at the end: nothing left to do
        elif max_steps is not None and sim.step_count >= max_steps:
            completed = False
        else:
            completed = sim.run(t_end, callbacks, max_steps=max_steps)
    except NonFiniteStateError as err:
        recorder.failed(sim, err)
        raise
    except Interrupted as interrupt:
        recorder.interrupted(sim, interrupt, guard)
        raise
    except BaseException as err:
        recorder.crashed(sim, err)
        raise
    finally:
        recorder.display.close()
    return recorder.finished(sim, completed)


def _interrupt_check(guard, sim):
    """The host-check test for a signal. On several processes a signal may reach the ranks at different
    batches: they agree (a max over the ranks) so that every rank stops at the same check."""
    if sim.parallel is None:
        return guard.check

    def check(s):
        signum = s.allreduce(guard.signum if guard.signum is not None and guard.phase == "running" else 0, "max")
        if signum:
            guard.signum = int(signum)
        guard.check(s)

    return check
