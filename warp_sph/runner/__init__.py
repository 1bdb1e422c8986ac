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
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import os
import shlex
import socket
import sys
import time as wallclock
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import tomli_w
import warp as wp

from .. import budget as budgets
from .. import resources
from ..config import Config
from ..devices import CompileNotice, resolve
from ..initial_conditions import InitialConditionsError
from ..input_checks import check_initial_conditions, check_neighbours, explain_build_error
from ..interrupts import InterruptGuard, Interrupted
from ..neighbors import GridTooLargeError
from ..parallel.comm import world
from ..parallel.output import shared_run_directory
from ..scenes import build_scene
from ..schedules import Callback, IterationInterval
from ..schema import ConfigError, to_dict
from ..simulation import NonFiniteStateError, Simulation


class SetupError(ValueError):
    """The config is valid but its scene cannot be set up (e.g. a periodic box too small for h)."""


STATUSES = ("running", "finished", "interrupted", "failed")
MOMENTUM_REFERENCE = "sum m(|v| + c)"
ENERGY_REFERENCE = "E_kin + E_th"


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
    """Residuals at the end against t = 0, what is an error once the budget is accounted for:
    mass (M - M0) / M0; momentum_<axis> (P - P0 - budget) / S_p; total_energy (E - E0 - budget) / S_E
    (warp_sph.budget; the scales are in `scales`)."""
    budget: dict = field(default_factory=dict)
    """The change of momentum_<axis> and total_energy put in by boundaries and external fields."""
    budget_description: str = ""
    budget_uncertainty: dict = field(default_factory=dict)
    """How far the budget may be off: the trapezoid's half difference of left and right sums over the
    host checks (budget.ConservationBudget.uncertainty)."""
    scales: dict = field(default_factory=dict)
    """"momentum": sum m(|v| + c), "energy": E_kin + E_th (+ |E_pot| with self-gravity)."""
    violations: list = field(default_factory=list)
    """(quantity, residual, tolerance) of what was not conserved (budget.RESIDUAL_TOLERANCE)."""
    momentum_reference: str = MOMENTUM_REFERENCE
    energy_reference: str = ENERGY_REFERENCE
    files: list = field(default_factory=list)
    """Every file the run directory holds for this run (absolute paths), checkpoints last."""
    checkpoints: list = field(default_factory=list)
    ranks: int = 1
    """MPI processes of the run (rank 0's device is `device`)."""

    @property
    def particle_steps_per_second(self) -> float:
        return self.steps_taken * self.particle_count / self.wall_seconds if self.wall_seconds > 0 else 0.0


def default_output_directory(config: Config) -> Path:
    """output.directory, else the run directory a config.toml was read from (so that repeating a run
    writes where it ran), else runs/<config name>."""
    if config.output.directory:
        return Path(config.output.directory)
    source = getattr(config, "source_run_directory", None)
    if source is not None:
        return Path(source)
    return Path("runs") / config.name


def _shown_path(path: Path) -> str:
    try:
        relative = os.path.relpath(path)
    except ValueError:
        relative = str(path)
    return shlex.quote(relative if not relative.startswith("..") else str(path))


def resume_command(run_dir: Path) -> str:
    """The command that continues the run in `run_dir` from its last checkpoint."""
    from ..io.run_directory import CONFIG_NAME

    return f"warp-sph run {_shown_path(Path(run_dir) / CONFIG_NAME)} --resume {_shown_path(Path(run_dir))}"


def _check_writable(path: Path) -> None:
    """ConfigError naming --out when the run directory cannot be created or written."""
    probe = None
    try:
        if path.exists() and not path.is_dir():
            raise FileExistsError(f"output path {str(path)!r} exists and is not a directory; choose another --out")
        existed = path.is_dir()
        path.mkdir(parents=True, exist_ok=True)
        probe = path / f".warp_sph_write_test_{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
        if not existed:
            path.rmdir()  # RunDirectory makes it again; a failed set-up leaves nothing behind
    except FileExistsError:
        raise
    except OSError as err:
        raise ConfigError("--out", str(path), "", message=(
            f"--out {str(path)!r}: cannot write the run directory there ({err.strerror or err}): choose a "
            f"writable --out (or output.directory)")) from None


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
    from .. import checkpoint as ckpt

    if comm.rank != 0:
        log = None
    checkpoint = None
    if resume is not None:
        checkpoint = _open_resume(config, resume, output_directory, write_output, overwrite, comm)
        output_directory = resume
        overwrite = checkpoint is None  # no checkpoint: start again in that directory

    # Everything that can fail on the input happens before the run directory is touched, and the
    # sizes before anything is allocated.
    device = resolve(config)
    particles, _ = resources.particle_count(config)
    resources.check_output_plan(config, particles)
    resources.check_memory(config, device, write_output=write_output, particles=particles)
    path = Path(output_directory or default_output_directory(config)) if write_output else None
    if path is not None:
        _on_rank_zero(comm, lambda: _check_writable(path))

    with CompileNotice(log if progress != "off" else None):
        # On several processes each one takes its own device (cuda:<node-local rank>, engine.resolve_device).
        sim, scene = _build(config, device if comm.size == 1 else None, keep_last_good=write_output, comm=comm)
        if checkpoint is not None:
            try:
                sim.load_state_dict(checkpoint.state)
            except ValueError as err:
                raise ConfigError("--resume", str(resume), "", message=(
                    f"--resume: the config sets up a different simulation from {checkpoint.path.name}: {err} "
                    f"(a scene's set-up may depend on time.t_end, e.g. riemann_1d's extended domain)")) from err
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
            run_dir.write_config(config.to_dict(), header=_config_header(config))
            metadata = {k: v for k, v in metadata.items() if v is not None}
        return _execute(sim, config, config.time.t_end, run_dir=run_dir, metadata=metadata, checkpoint=checkpoint,
                        max_steps=max_steps, log=log, progress=progress, guard=guard, checkpoints=True)


def _config_header(config) -> str:
    preset = getattr(config, "preset", None)
    if not preset:
        return ""
    return (f"# Resolved with preset = {preset!r}: its keys are set below (a preset line here would apply it "
            f"again over them, and over the --set values that followed it).\n")


def _on_rank_zero(comm, check) -> None:
    """Run `check` on rank 0 only (a file-system probe); its exception is raised on every rank alike."""
    error = None
    if comm.rank == 0:
        try:
            check()
        except (ConfigError, OSError) as err:
            error = err
    if comm.size > 1:
        from ..parallel.output import picklable

        error = comm.bcast(None if error is None else picklable(error), root=0)
    if error is not None:
        raise error


def _build(config, device, keep_last_good: bool, comm=None):
    """The scene and its Simulation, with the input checks; ConfigError/SetupError for what cannot run."""
    try:
        with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
            scene = build_scene(config)
        check_initial_conditions(config, scene.initial_conditions)
        sim = Simulation(scene.initial_conditions, config, device=device, scene=scene, keep_last_good=keep_last_good,
                         comm=comm)
    except ConfigError:
        raise
    except InitialConditionsError as err:
        explained = explain_build_error(config, err)
        raise (explained or SetupError(str(err))) from err
    except NonFiniteStateError as err:
        raise SetupError(f"the initial state is not valid: {err}") from err
    except GridTooLargeError as err:
        key = "smoothing.h" if config.smoothing.h is not None else "smoothing.eta"
        raise ConfigError(key, config.smoothing.h or config.smoothing.eta, (
            f"the smoothing length is too small for the box ({err}): particles would have no neighbours; "
            f"h ~ 1.2 particle spacings is usual")) from err
    except ValueError as err:
        raise SetupError(str(err)) from err
    check_neighbours(sim, config)
    return sim, scene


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
    from ..io.run_directory import RunDirectory

    config = sim.config
    t_end = t_end if t_end is not None else config.time.t_end
    if t_end is None:
        raise ValueError("write_run: give t_end (the simulation's config has no time.t_end)")
    if not t_end > sim.time:
        raise ValueError(f"write_run: t_end = {t_end} must be after the current time {sim.time}")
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
             progress, guard, checkpoints: bool, output=None) -> RunSummary:
    """The run loop shared by run_config and write_run."""
    from .. import __version__
    from .. import checkpoint as ckpt
    from ..progress import RunProgress

    output = output if output is not None else config.output
    interval = output.snapshot_interval(t_end)
    gravity = config.physics.gravity
    self_gravity = gravity is not None and gravity.self_gravity
    budget = budgets.ConservationBudget(sim)
    if checkpoint is None:
        initial_totals = sim.totals()  # t = 0: derived fields are current
        scales = {"momentum": budgets.momentum_scale(sim),
                  "energy": budgets.energy_scale(initial_totals, self_gravity)}
        snapshots, start_index = 0, 0
    else:
        run = checkpoint.run
        initial_totals = run["initial_totals"]
        scales = dict(run.get("scales") or {"momentum": float(run.get("momentum_scale", 0.0)),
                                            "energy": budgets.energy_scale(initial_totals, self_gravity)})
        budget.load_state_dict(run.get("budget"))
        snapshots, start_index = int(run["snapshots"]), checkpoint.index + 1
    config_text = tomli_w.dumps(config.to_dict()) if isinstance(config, Config) else ""

    if run_dir is not None:
        metadata = {
            **metadata,
            "warp_version": wp.__version__,
            "warp_sph_version": __version__,
            "device": str(sim.device),
            "device_name": sim.device.name,
            "precision": config.run.precision,
            "scene": getattr(config, "scene_type", None),
            "preset": getattr(config, "preset", None),
            "particle_count": sim.particle_total,
            "ranks": 1 if sim.parallel is None else sim.comm.size,
            "integrator": sim.integrator.scheme,
            "compiled_terms": sim.spec.compiled_terms,
            # The box, for readers of the run (warp_sph.read_run, the maps of `warp-sph plot`).
            "domain": domain_record(sim.domain),
            "t_end": float(t_end),
            "pid": os.getpid(),
            "host": socket.gethostname(),
        }
        if sim.parallel is not None:
            metadata["devices"] = [str(d) for d in sim.comm.allgather(str(sim.device))]
        # created and the git revision once: every status update rewrites the file.
        first = {**metadata, "status": "running", "steps": sim.step_count, "time": sim.time}
        written_path = run_dir.write_metadata(first)  # rank 0 only writes (None elsewhere)
        if written_path is not None:
            written = json.loads(written_path.read_text())
            metadata["created"] = written.get("created")
            metadata["git_revision"] = written.get("git_revision")

    writer = None if run_dir is None or not checkpoints else ckpt.CheckpointWriter(run_dir.path, next_index=start_index)
    last_written = [sim.time if checkpoint is not None else None]
    start = wallclock.perf_counter()
    start_time, start_step = sim.time, sim.step_count
    prior_wall = float(checkpoint.run.get("wall_seconds", 0.0)) if checkpoint is not None else 0.0
    display = RunProgress(log, progress, t_end, sim.particle_total, start_time, start_step)
    warned: set[str] = set()
    # The interval a snapshot judges starts at the previous snapshot (a resumed run: at the checkpoint).
    interval_start = [dict(initial_totals) if checkpoint is None else sim.totals(), dict(budget.expected()),
                      dict(budget.uncertainty())]

    def update_status(status: str, s: Simulation, **extra):
        if run_dir is None:
            return
        info = {**metadata, "status": status, "steps": s.step_count, "time": s.time,
                "wall_seconds": prior_wall + wallclock.perf_counter() - start,
                "updated": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"), **extra}
        run_dir.write_metadata({k: v for k, v in info.items() if v is not None})

    def run_record(s: Simulation) -> dict:
        return {
            "snapshots": snapshots,
            "next_output_index": math.floor(s.time / interval + 1e-9) + 1,
            "output_interval": interval,
            "t_end": t_end,
            "config": config_text,
            "initial_totals": initial_totals,
            "momentum_scale": scales["momentum"],
            "scales": scales,
            "budget": budget.state_dict(),
            "warp_sph_version": __version__,
            "warp_version": wp.__version__,
            "device": str(s.device),
            "wall_seconds": prior_wall + wallclock.perf_counter() - start,
        }

    last_checkpoint_time = [None]

    def save_checkpoint(s: Simulation):
        writer.save(s, run_record(s))
        last_checkpoint_time[0] = s.time
        update_status("running", s)

    def judge_interval(s: Simulation, totals: dict):
        """Warn (once per quantity) when the interval since the last snapshot was not conserving."""
        expected_now = budget.expected()
        uncertainty_now = budget.uncertainty()
        before, expected_before, uncertainty_before = interval_start
        change = {k: expected_now.get(k, 0.0) - expected_before.get(k, 0.0) for k in expected_now}
        spread = {k: uncertainty_now.get(k, 0.0) - uncertainty_before.get(k, 0.0) for k in uncertainty_now}
        residual = budgets.residuals(before, totals, change, scales)
        interval_start[:] = [dict(totals), dict(expected_now), dict(uncertainty_now)]
        for key, value, tolerance in budgets.violations(residual, budget.point_mass, spread, scales):
            if key in warned:
                continue
            warned.add(key)
            hint = (f"the time step may be too coarse for this flow (time.cfl = {config.time.cfl}): try a smaller "
                    "time.cfl" if key == "total_energy" else "this should not happen: please report it")
            print(f"warp-sph: warning: {key.replace('_', ' ')} changed by {value:+.3g} of its scale between "
                  f"t = {before_time[0]:.6g} and {s.time:.6g} (beyond the tolerance {tolerance:.3g} of "
                  f"{_scale_name(key)}; boundary work and external fields accounted for): {hint}",
                  file=sys.stderr, flush=True)
        before_time[0] = s.time

    before_time = [sim.time]

    def write_snapshot(s: Simulation):
        nonlocal snapshots
        if last_written[0] is not None and s.time <= last_written[0]:
            return  # e.g. resumed with --max-steps already reached: this time is on disk
        totals = None
        if run_dir is not None:
            positions, fields = s.snapshot()  # this process's particles (all of them in one process)
            run_dir.write_snapshot(snapshots, s.time, positions, fields)
            totals = s.totals()
            run_dir.append_totals({"time": s.time, "step": s.step_count, **totals})
            label = f"snapshot {snapshots:4d}"
            last_written[0] = s.time
        else:
            label = "progress"
        snapshots += 1
        if s.step_count > 0:
            judge_interval(s, totals if totals is not None else s.totals())
        display.snapshot(s, label)
        update_status("running", s)

    # Everything periodic, in the order it runs at a host check: the budget first (the totals of a
    # snapshot at this check include it), a checkpoint counts the snapshot taken at the same time,
    # the interrupt check last. The end of a run is always resumable (a longer t_end continues it).
    callbacks = [Callback(budget.sample, IterationInterval(1), "budget", at_start=True, at_end=True),
                 Callback(write_snapshot, output.snapshot_schedule(t_end), "snapshot", at_start=True, at_end=True)]
    checkpoint_schedule = output.checkpoint_schedule(t_end)
    if writer is not None and checkpoint_schedule is not None:
        callbacks.append(Callback(save_checkpoint, checkpoint_schedule, "checkpoint", at_end=True))
    callbacks.append(Callback(display.batch, IterationInterval(1), "progress"))
    callbacks.append(Callback(_interrupt_check(guard, sim), IterationInterval(1), "interrupt"))
    if checkpoint is not None:
        budget.sample(sim)  # the checkpoint's last sample is at this time: restart the trapezoid here

    guard.running()
    try:
        if sim.time >= t_end:
            completed = True  # resumed at the end: nothing left to do
        elif max_steps is not None and sim.step_count >= max_steps:
            completed = False
        else:
            completed = sim.run(t_end, callbacks, max_steps=max_steps)
    except NonFiniteStateError as err:
        display.close()
        # Everything already written stays as it is; the bad state itself is never written, but the
        # last state that passed the check is, as a final snapshot, so the failure can be inspected.
        note = {}
        if run_dir is not None and sim.restore_last_good():
            last = run_dir.pvd.entries()[-1][0] if run_dir.pvd.entries() else None
            if last is None or sim.time > last:
                try:
                    write_snapshot(sim)
                except NonFiniteStateError as again:
                    # The last checked state fails at its own positions (RK2 midpoint passed): keep
                    # the snapshots as they are and say so.
                    note = {"last_good_not_written": str(again)}
            note.update({"last_good_time": sim.time, "last_good_step": sim.step_count})
        update_status("failed", sim, failed=str(err), error=str(err), **note)
        raise
    except Interrupted as interrupt:
        display.close()
        guard.saving()
        written = None
        if not interrupt.abandoned and writer is not None and sim.step_count > 0:
            if last_checkpoint_time[0] != sim.time:
                save_checkpoint(sim)
            written = writer.written[-1]
        elif writer is not None:
            found = ckpt.list_checkpoints(run_dir.path)
            written = found[-1][1] if found else None
        interrupt.checkpoint = written
        interrupt.run_directory = None if run_dir is None else run_dir.path
        interrupt.resume_command = resume_command(run_dir.path) if written is not None else None
        interrupt.time, interrupt.step = sim.time, sim.step_count
        update_status("interrupted", sim, interrupted_by=interrupt.signal_name, abandoned=interrupt.abandoned,
                      checkpoint=None if written is None else str(Path(written).relative_to(run_dir.path)))
        raise
    except BaseException as err:
        display.close()
        update_status("failed", sim, error=f"{type(err).__name__}: {err}")
        raise
    finally:
        display.close()
    wall = wallclock.perf_counter() - start
    final_totals = sim.totals()
    final_scales = {"momentum": max(scales["momentum"], budgets.momentum_scale(sim)),
                    "energy": max(scales["energy"], budgets.energy_scale(final_totals, self_gravity))}
    expected = budget.expected()
    residual = budgets.residuals(initial_totals, final_totals, expected, final_scales)
    update_status("finished", sim, completed=bool(completed), t_end_reached=bool(completed))

    files, checkpoint_files = [], []
    if run_dir is not None:
        from ..io.run_directory import CONFIG_NAME, METADATA_NAME, TOTALS_NAME

        files = [run_dir.path / name for name in (CONFIG_NAME, METADATA_NAME, TOTALS_NAME)]
        files.append(run_dir.pvd_path)
        files += [run_dir.pvd_path.parent / rel for _, rel in run_dir.pvd.entries()]
        checkpoint_files = [p for _, p in ckpt.list_checkpoints(run_dir.path)]
        files += checkpoint_files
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
        conservation=residual,
        budget=expected if budget.active else {},
        budget_description=budget.describe(),
        budget_uncertainty=budget.uncertainty() if budget.active else {},
        scales=final_scales,
        violations=budgets.violations(residual, budget.point_mass, budget.uncertainty(), final_scales),
        energy_reference=ENERGY_REFERENCE + (" + |E_pot|" if self_gravity else ""),
        files=files,
        checkpoints=checkpoint_files,
        ranks=1 if sim.parallel is None else sim.comm.size,
    )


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


def _scale_name(key: str) -> str:
    if key == "mass":
        return "the mass"
    if key.startswith("momentum"):
        return MOMENTUM_REFERENCE
    return ENERGY_REFERENCE


def _open_resume(config: Config, resume, output_directory, write_output: bool, overwrite: bool, comm=None):
    """Check the --resume arguments and the run directory; the checkpoint to continue from, or None."""
    from .. import checkpoint as ckpt
    from ..io.run_directory import CONFIG_NAME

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
