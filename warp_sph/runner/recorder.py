"""What a run writes while it steps: the RunRecorder, and the RunSummary it hands back at the end.

The runner (warp_sph.runner._execute) makes one RunRecorder per invocation and wires the schedules to
its methods (RunRecorder.callbacks); the recorder holds what these callbacks share between host checks
(the snapshot counter, the time of the last snapshot on disk and of the last checkpoint, the
conservation interval being judged, the warnings already given) and the run's metadata, so that the
end of a run (finished, failed or interrupted) writes the same files whichever way it ends.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import shlex
import socket
import sys
import time as wallclock
from dataclasses import dataclass, field
from pathlib import Path

import tomli_w
import warp as wp

from .. import budget as budgets
from .. import checkpoint as ckpt
from ..config import Config
from ..progress import (
    RunProgress,
    format_summary,
    interrupt_line,
    process_seconds,
    smaller_step_advice,
    stop_lines,
)
from ..schedules import Callback, IterationInterval, Resumed
from ..simulation import NonFiniteStateError, Simulation
from .hdf5_output import write_hdf5_snapshot
from .statistics import statistics_row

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
    warnings: list = field(default_factory=list)
    """The warnings the run printed while it stepped (a resumed run: those before its checkpoint too)."""
    process_seconds: float | None = None
    """Wall time since the process started (progress.process_seconds): imports, set-up and the first
    kernel compilation included, which wall_seconds leaves out; None where unknown."""
    fixed_dt: float | None = None
    """time.dt of the run (None: the CFL step), for the advice on a coarse step."""
    cfl: float = 0.0

    @property
    def particle_steps_per_second(self) -> float:
        return self.steps_taken * self.particle_count / self.wall_seconds if self.wall_seconds > 0 else 0.0


def domain_record(domain) -> dict:
    """The simulation box as metadata.json holds it (read back by warp_sph.read_run)."""
    return {"lower": [float(v) for v in domain.lower], "upper": [float(v) for v in domain.upper],
            "periodic": [bool(v) for v in domain.periodic]}


def _shown_path(path: Path) -> str:
    try:
        relative = os.path.relpath(path)
    except ValueError:
        relative = str(path)
    return shlex.quote(relative if not relative.startswith("..") else str(path))


def resume_command(run_dir: Path, ranks: int = 1) -> str:
    """The command that continues the run in `run_dir` from its last checkpoint (on `ranks` processes:
    under mpiexec -n ranks, as a checkpoint of several processes is read back by as many)."""
    from ..io.run_directory import CONFIG_NAME

    launcher = f"mpiexec -n {int(ranks)} " if ranks > 1 else ""
    return (f"{launcher}warp-sph run {_shown_path(Path(run_dir) / CONFIG_NAME)} "
            f"--resume {_shown_path(Path(run_dir))}")


def _scale_name(key: str) -> str:
    if key == "mass":
        return "the mass"
    if key.startswith("momentum"):
        return MOMENTUM_REFERENCE
    return ENERGY_REFERENCE


class RunRecorder:
    """The writers of one run and the state they share between host checks.

    run_dir: the RunDirectory (None: nothing is written, snapshots only show progress); metadata: the
    entries metadata.json starts with (created, resumes of a resumed run); checkpoint: the one this run
    continues from, or None; checkpoints: whether restart checkpoints are written.
    """

    def __init__(self, sim: Simulation, config, t_end: float, *, run_dir, metadata: dict, checkpoint, output,
                 checkpoints: bool, log, progress: str, setup_t_end: float | None = None):
        self.sim, self.config, self.t_end, self.run_dir, self.output = sim, config, t_end, run_dir, output
        self.checkpoint = checkpoint
        self.setup_t_end = float(setup_t_end if setup_t_end is not None else t_end)
        """The time.t_end the scene was built for (a resume rebuilds it so: runner.preflight.setup_config)."""
        gravity = config.physics.gravity
        self.self_gravity = gravity is not None and gravity.self_gravity
        self.budget = budgets.ConservationBudget(sim)
        if checkpoint is None:
            self.initial_totals = sim.totals()  # t = 0: derived fields are current
            self.scales = {"momentum": budgets.momentum_scale(sim),
                           "energy": budgets.energy_scale(self.initial_totals, self.self_gravity)}
            self.snapshots, start_index = 0, 0
        else:
            run = checkpoint.run
            self.initial_totals = run["initial_totals"]
            # "momentum_scale" alone: a checkpoint written before the scales were stored together.
            self.scales = dict(run.get("scales") or {
                "momentum": float(run.get("momentum_scale", 0.0)),
                "energy": budgets.energy_scale(self.initial_totals, self.self_gravity)})
            self.budget.load_state_dict(run.get("budget"))
            self.snapshots, start_index = int(run["snapshots"]), checkpoint.index + 1
        # What --resume compares its config with (checkpoint.check_resumable).
        self.config_text = tomli_w.dumps(config.to_dict()) if isinstance(config, Config) else ""
        self.metadata = self._first_metadata(metadata) if run_dir is not None else {}

        self.writer = (ckpt.CheckpointWriter(run_dir.path, next_index=start_index)
                       if run_dir is not None and checkpoints else None)
        self.last_written = sim.time if checkpoint is not None else None
        """Time of the last snapshot on disk (a resumed run: the checkpoint's, written before it)."""
        self.last_checkpoint_time = None
        self.log_schedule = output.log_schedule(t_end) if run_dir is not None else None
        """The statistics log's rows (statistics.csv; None: no log), besides those at the snapshots."""
        last_row = checkpoint.run.get("statistics") if checkpoint is not None else None
        self.last_row = (float(last_row["time"]), int(last_row["step"])) if last_row else (
            (sim.time, sim.step_count) if checkpoint is not None else None)
        """(time, step) of the last statistics row on disk (a resumed run: as the checkpoint stored it)."""
        self.start = wallclock.perf_counter()
        self.start_time, self.start_step = sim.time, sim.step_count
        self.prior_wall = float(checkpoint.run.get("wall_seconds", 0.0)) if checkpoint is not None else 0.0
        self.display = RunProgress(log, progress, t_end, sim.particle_total, self.start_time, self.start_step)
        # The warnings given (kept in checkpoints, so that a resumed run neither repeats nor forgets them).
        self.warnings: list[dict] = list(checkpoint.run.get("warnings", [])) if checkpoint is not None else []
        self.warned: set[str] = {w["quantity"] for w in self.warnings}
        self.rank_zero = sim.parallel is None or sim.comm.rank == 0
        self._log_start(checkpoint)
        # The interval a snapshot judges starts at the previous snapshot (a resumed run: at the checkpoint).
        self.interval_start = (dict(self.initial_totals) if checkpoint is None else sim.totals(),
                               dict(self.budget.expected()), dict(self.budget.uncertainty()))
        self.interval_start_time = sim.time

    def _first_metadata(self, metadata: dict) -> dict:
        """Write metadata.json with status "running"; the entries every later status update repeats."""
        from .. import __version__

        sim, config = self.sim, self.config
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
            "t_end": float(self.t_end),
            "pid": os.getpid(),
            "host": socket.gethostname(),
        }
        if sim.parallel is not None:
            metadata["devices"] = [str(d) for d in sim.comm.allgather(str(sim.device))]
        # created and the git revision once: every status update rewrites the file.
        first = {**metadata, "status": "running", "steps": sim.step_count, "time": sim.time}
        written_path = self.run_dir.write_metadata(first)  # rank 0 only writes (None elsewhere)
        if written_path is not None:
            written = json.loads(written_path.read_text())
            metadata["created"] = written.get("created")
            metadata["git_revision"] = written.get("git_revision")
        return metadata

    def _log_start(self, checkpoint) -> None:
        """run.log: a line for each invocation, then what the terminal shows (snapshot lines, warnings,
        the summary or how the run stopped), appended as it goes."""
        from .. import __version__

        where = (f"resumed from {checkpoint.path.name} at t = {checkpoint.time:.6g}, step {checkpoint.step}"
                 if checkpoint is not None else "started at t = 0")
        self.log(f"# {_dt.datetime.now(_dt.timezone.utc).isoformat(timespec='seconds')} warp-sph {__version__}: "
                 f"{shlex.join(sys.argv)} (pid {os.getpid()} on {socket.gethostname()}): {where}")

    def log(self, *lines: str) -> None:
        """Append lines to the run directory's run.log (rank 0; nothing without a run directory)."""
        if self.run_dir is None or not self.rank_zero:
            return
        from ..io.run_directory import LOG_NAME

        with open(self.run_dir.path / LOG_NAME, "a", encoding="utf-8") as f:
            f.write("".join(line + "\n" for line in lines))

    def callbacks(self, interrupt_check) -> list[Callback]:
        """Everything periodic, in the order it runs at a host check: the budget first (the totals of a
        snapshot at this check include it), a checkpoint counts the snapshot taken at the same time,
        the interrupt check last. The end of a run is always resumable (a longer t_end continues it)."""
        callbacks = [Callback(self.budget.sample, IterationInterval(1), "budget", at_start=True, at_end=True),
                     Callback(self.write_snapshot, self.output.snapshot_schedule(self.t_end), "snapshot",
                              at_start=True, at_end=True)]
        if self.log_schedule is not None:
            # After the snapshot (whose row it is, the state current), before the checkpoint (which
            # then holds the row of its own time).
            schedule = self.log_schedule
            if self.checkpoint is not None and self.last_row is not None:
                schedule = Resumed(schedule, *self.last_row)
            callbacks.append(Callback(self.write_statistics, schedule, "statistics", at_start=True, at_end=True))
        checkpoint_schedule = self.output.checkpoint_schedule(self.t_end)
        if self.writer is not None and checkpoint_schedule is not None:
            callbacks.append(Callback(self.save_checkpoint, checkpoint_schedule, "checkpoint", at_end=True))
        callbacks.append(Callback(self.display.batch, IterationInterval(1), "progress"))
        callbacks.append(Callback(interrupt_check, IterationInterval(1), "interrupt"))
        if self.checkpoint is not None:
            self.budget.sample(self.sim)  # the checkpoint's last sample is at this time: restart the trapezoid here
        return callbacks

    def wall_seconds(self) -> float:
        """Wall time of the run so far, the invocations before a resume included."""
        return self.prior_wall + wallclock.perf_counter() - self.start

    def update_status(self, status: str, s: Simulation, **extra) -> None:
        if self.run_dir is None:
            return
        info = {**self.metadata, "status": status, "steps": s.step_count, "time": s.time,
                "wall_seconds": self.wall_seconds(),
                "warnings": [w["message"] for w in self.warnings] or None,
                "updated": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"), **extra}
        self.run_dir.write_metadata({k: v for k, v in info.items() if v is not None})

    def run_record(self) -> dict:
        """The checkpoint's "run" entry: what resuming reads back (RunRecorder.__init__, checkpoint.py's
        check_resumable and reopen_run_directory) and nothing else."""
        return {
            "snapshots": self.snapshots,
            "config": self.config_text,
            "initial_totals": self.initial_totals,
            "scales": self.scales,
            "budget": self.budget.state_dict(),
            "wall_seconds": self.wall_seconds(),
            "setup_t_end": self.setup_t_end,
            "warnings": self.warnings,
            "statistics": None if self.last_row is None else {"time": self.last_row[0], "step": self.last_row[1]},
        }

    def save_checkpoint(self, s: Simulation) -> None:
        self.writer.save(s, self.run_record())
        self.last_checkpoint_time = s.time
        self.update_status("running", s)

    def write_snapshot(self, s: Simulation) -> None:
        if self.last_written is not None and s.time <= self.last_written:
            return  # e.g. resumed with --max-steps already reached: this time is on disk
        totals = None
        if self.run_dir is not None:
            # This process's particles (all of them in one process).
            positions, fields = s.snapshot(self.output.fields)
            self.run_dir.write_snapshot(self.snapshots, s.time, positions, fields)
            if "hdf5" in self.output.formats:
                write_hdf5_snapshot(self.run_dir.path, self.snapshots, s, self.config, positions, fields)
            totals = s.totals()
            self.run_dir.append_totals({"time": s.time, "step": s.step_count, **totals})
            label = f"snapshot {self.snapshots:4d}"
            self.last_written = s.time
            self.write_statistics(s, totals)  # the log has every snapshot's row, with the totals of totals.csv
        else:
            label = "progress"
        self.snapshots += 1
        if s.step_count > 0:
            self._judge_interval(s, totals if totals is not None else s.totals())
        dt = s.time_step()  # the step the run is taking, not the last one shortened to land here
        self.display.snapshot(s, label, dt)
        self.log(self.display.line(s, label, dt))
        self.update_status("running", s)

    def write_statistics(self, s: Simulation, totals: dict | None = None) -> None:
        """A row of statistics.csv (warp_sph.runner.statistics), once per simulated time; `totals`: those
        of the state, if already reduced."""
        if self.log_schedule is None or (self.last_row is not None and s.time <= self.last_row[0]):
            return
        self.run_dir.append_statistics(statistics_row(s, self.budget, totals))
        self.last_row = (s.time, s.step_count)

    def _judge_interval(self, s: Simulation, totals: dict) -> None:
        """Warn (once per quantity) when the interval since the last snapshot was not conserving."""
        expected_now = self.budget.expected()
        uncertainty_now = self.budget.uncertainty()
        before, expected_before, uncertainty_before = self.interval_start
        change = {k: expected_now.get(k, 0.0) - expected_before.get(k, 0.0) for k in expected_now}
        spread = {k: uncertainty_now.get(k, 0.0) - uncertainty_before.get(k, 0.0) for k in uncertainty_now}
        residual = budgets.residuals(before, totals, change, self.scales)
        self.interval_start = (dict(totals), dict(expected_now), dict(uncertainty_now))
        for key, value, tolerance in budgets.violations(residual, self.budget.point_mass, spread, self.scales):
            if key in self.warned:
                continue
            self.warned.add(key)
            hint = ("the time step may be too coarse for this flow: try "
                    + smaller_step_advice(self.config.time.dt, self.config.time.cfl)
                    if key == "total_energy" else "this should not happen: please report it")
            message = (f"warp-sph: warning: {key.replace('_', ' ')} changed by {value:+.3g} of its scale between "
                       f"t = {self.interval_start_time:.6g} and {s.time:.6g} (beyond the tolerance {tolerance:.3g} "
                       f"of {_scale_name(key)}; boundary work and external fields accounted for): {hint}")
            self.warnings.append({"quantity": key, "time": s.time, "message": message})
            if self.rank_zero:
                print(message, file=sys.stderr, flush=True)
            self.log(message)
        self.interval_start_time = s.time

    # --- how the run ended ----------------------------------------------------------------------

    def failed(self, s: Simulation, err: NonFiniteStateError) -> None:
        """A non-finite state: everything already written stays as it is; the bad state itself is never
        written, but the last state that passed the check is, as a final snapshot, so that the failure
        can be inspected."""
        self.display.close()
        note = {}
        if self.run_dir is not None and s.restore_last_good():
            entries = self.run_dir.pvd.entries()
            last = entries[-1][0] if entries else None
            if last is None or s.time > last:
                try:
                    self.write_snapshot(s)
                except NonFiniteStateError as again:
                    # The last checked state fails at its own positions (RK2 midpoint passed): keep
                    # the snapshots as they are and say so.
                    note = {"last_good_not_written": str(again)}
            note.update({"last_good_time": s.time, "last_good_step": s.step_count})
        self.update_status("failed", s, failed=str(err), error=str(err), **note)
        self.log(*stop_lines(err, self.config))

    def interrupted(self, s: Simulation, interrupt, guard) -> None:
        """SIGINT/SIGTERM: a checkpoint of the state reached (unless abandoned or at step 0), and what
        the CLI needs to tell the user how to resume, on `interrupt`."""
        self.display.close()
        guard.saving()
        written = None
        if not interrupt.abandoned and self.writer is not None and s.step_count > 0:
            if self.last_checkpoint_time != s.time:
                self.save_checkpoint(s)
            written = self.writer.written[-1]
        elif self.writer is not None:
            found = ckpt.list_checkpoints(self.run_dir.path)
            written = found[-1][1] if found else None
        run_path = None if self.run_dir is None else self.run_dir.path
        interrupt.checkpoint = written
        interrupt.run_directory = run_path
        ranks = 1 if s.parallel is None else s.comm.size
        interrupt.resume_command = resume_command(run_path, ranks) if written is not None else None
        interrupt.time, interrupt.step = s.time, s.step_count
        self.update_status("interrupted", s, interrupted_by=interrupt.signal_name, abandoned=interrupt.abandoned,
                           checkpoint=None if written is None else str(Path(written).relative_to(run_path)))
        self.log(interrupt_line(interrupt))

    def crashed(self, s: Simulation, err: BaseException) -> None:
        """Any other exception: the status says what it was."""
        self.display.close()
        self.update_status("failed", s, error=f"{type(err).__name__}: {err}")
        self.log(f"warp-sph: error: {type(err).__name__}: {err}")

    def finished(self, s: Simulation, completed: bool) -> RunSummary:
        """The end of the run (t_end or --max-steps): the status, the conservation residuals against t = 0."""
        wall = wallclock.perf_counter() - self.start
        budget, scales = self.budget, self.scales
        final_totals = s.totals()
        # The scales at t = 0 judge the whole run as they judge each interval: a collapse that deepens
        # |E_pot| must not dilute the error it made (Evrard: 4.3e-3 of the t = 0 scale read as < 1e-3 of
        # the scale at the bounce); the scale now only where t = 0's is zero.
        final_scales = {"momentum": scales["momentum"] or budgets.momentum_scale(s),
                        "energy": scales["energy"] or budgets.energy_scale(final_totals, self.self_gravity)}
        expected = budget.expected()
        residual = budgets.residuals(self.initial_totals, final_totals, expected, final_scales)
        violations = budgets.violations(residual, budget.point_mass, budget.uncertainty(), final_scales)
        files, checkpoint_files = self._files()
        summary = RunSummary(
            steps=s.step_count,
            time=s.time,
            wall_seconds=wall,
            particle_count=s.particle_total,
            snapshots=self.snapshots,
            output_directory=None if self.run_dir is None else self.run_dir.path,
            completed=completed,
            device=str(s.device),
            steps_taken=s.step_count - self.start_step,
            start_time=self.start_time,
            start_step=self.start_step,
            resumed_from=None if self.checkpoint is None else self.checkpoint.path,
            initial_totals=dict(self.initial_totals),
            final_totals=final_totals,
            conservation=residual,
            budget=expected if budget.active else {},
            budget_description=budget.describe(),
            budget_uncertainty=budget.uncertainty() if budget.active else {},
            scales=final_scales,
            violations=violations,
            energy_reference=ENERGY_REFERENCE + (" + |E_pot|" if self.self_gravity else ""),
            files=files,
            checkpoints=checkpoint_files,
            ranks=1 if s.parallel is None else s.comm.size,
            fixed_dt=self.config.time.dt,
            cfl=float(self.config.time.cfl),
            warnings=[w["message"] for w in self.warnings],
            process_seconds=process_seconds(),
        )
        lines = format_summary(summary)
        conservation = {
            "time": s.time,
            "residuals": residual,
            "scales": final_scales,
            "budget": summary.budget,
            "budget_description": summary.budget_description if budget.active else None,
            "violations": [{"quantity": k, "residual": v, "tolerance": t} for k, v, t in violations],
        }
        self.update_status("finished", s, completed=bool(completed), t_end_reached=bool(completed),
                           conservation={k: v for k, v in conservation.items() if v is not None},
                           summary=lines)
        self.log(*lines)
        return summary

    def _files(self) -> tuple[list[Path], list[Path]]:
        """(every file of the run directory for this run, its checkpoints): RunSummary.files/checkpoints."""
        if self.run_dir is None:
            return [], []
        from ..io.run_directory import CONFIG_NAME, LOG_NAME, METADATA_NAME, STATISTICS_NAME, TOTALS_NAME

        run_dir = self.run_dir
        files = [run_dir.path / name for name in (CONFIG_NAME, METADATA_NAME, TOTALS_NAME, LOG_NAME)]
        if (run_dir.path / STATISTICS_NAME).is_file():
            files.append(run_dir.path / STATISTICS_NAME)
        files.append(run_dir.pvd_path)
        snapshots = [run_dir.pvd_path.parent / rel for _, rel in run_dir.pvd.entries()]
        files += snapshots
        if "hdf5" in self.output.formats:
            files += [p for p in (snapshot.with_suffix(".hdf5") for snapshot in snapshots) if p.is_file()]
        checkpoint_files = [p for _, p in ckpt.list_checkpoints(run_dir.path)]
        return files + checkpoint_files, checkpoint_files
