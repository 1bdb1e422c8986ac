"""Run progress and the end-of-run summary.

On a terminal a run shows a tqdm bar: simulated time against t_end, step, dt, particle-steps/s and
the ETA (from the simulated-time rate). Elsewhere (CI, a redirected stdout) it logs one line per
snapshot instead. `--quiet` shows neither. Everything here reads only what the host already holds
after a batch (time, dt, steps): progress adds no device synchronisation.
"""

from __future__ import annotations

import time as wallclock
from pathlib import Path

MODES = ("auto", "bar", "lines", "off")


def choose_mode(stream, requested: str = "auto") -> str:
    """"bar" on a terminal, "lines" elsewhere, "off" without a stream."""
    if requested not in MODES:
        raise ValueError(f"progress = {requested!r}: must be one of {', '.join(MODES)}")
    if stream is None or requested == "off":
        return "off"
    if requested != "auto":
        return requested
    isatty = getattr(stream, "isatty", None)
    try:
        return "bar" if isatty is not None and isatty() else "lines"
    except (ValueError, OSError):  # a closed stream
        return "lines"


class RunProgress:
    """Feed it `batch(sim)` between batches and `snapshot(sim, label)` after each snapshot; `close()` at the end."""

    def __init__(self, stream, mode: str, t_end: float, particle_count: int, start_time: float = 0.0,
                 start_step: int = 0, clock=wallclock.perf_counter):
        self.stream = stream
        self.mode = choose_mode(stream, mode)
        self.t_end = float(t_end)
        self.particle_count = int(particle_count)
        self.start_step = int(start_step)
        self.start_time = float(start_time)
        self._clock = clock
        self._start = clock()
        self.updates = 0
        self._bar = None
        if self.mode == "bar":
            from tqdm import tqdm

            self._bar = tqdm(
                total=self.t_end, initial=float(start_time), file=stream, dynamic_ncols=True, leave=True,
                mininterval=0.2, smoothing=0.1,
                bar_format="{percentage:3.0f}%|{bar}| t = {n:.4g}/{total:.4g} [{elapsed}<{remaining}{postfix}]",
            )

    def _rate(self, steps: int) -> float:
        wall = self._clock() - self._start
        return (steps - self.start_step) * self.particle_count / wall if wall > 0 else 0.0

    def batch(self, sim) -> None:
        if self._bar is None:
            return
        self.updates += 1
        self._bar.set_postfix_str(
            f"step {sim.step_count}, dt {sim.dt:.3g}, {self._rate(sim.step_count):.3g} particle-steps/s", refresh=False
        )
        self._bar.update(min(sim.time, self.t_end) - self._bar.n)

    def eta_seconds(self, time: float) -> float | None:
        """Wall seconds left at the simulated-time rate since the start (None before any progress)."""
        wall = self._clock() - self._start
        done = time - self.start_time
        if done <= 0.0 or wall <= 0.0:
            return None
        return max(0.0, (self.t_end - time) * wall / done)

    def line(self, sim, label: str, dt: float | None = None) -> str:
        """The line of a snapshot, as "lines" mode prints it (and run.log keeps it); dt: the step the run
        is taking (Simulation.time_step(); default sim.dt, the last step, shortened to land on the output)."""
        wall = self._clock() - self._start
        eta = self.eta_seconds(sim.time)
        dt = sim.dt if dt is None else dt
        return (f"{label}  t = {sim.time:.6g}  step {sim.step_count}  dt = {dt:.3g}  "
                f"wall {format_duration(wall)}  ETA {'?' if eta is None else format_duration(eta)}")

    def snapshot(self, sim, label: str, dt: float | None = None) -> None:
        if self.mode == "lines":
            print(self.line(sim, label, dt), file=self.stream, flush=True)
        elif self.mode == "bar":
            self.batch(sim)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.refresh()
            self._bar.close()
            self._bar = None


def process_seconds() -> float | None:
    """Wall seconds since this process started (Linux /proc; None elsewhere): what a user timing the
    command sees, imports, set-up and the first kernel compilation included."""
    import os

    try:
        with open("/proc/self/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        with open("/proc/uptime") as f:
            uptime = float(f.read().split()[0])
        return max(0.0, uptime - int(fields[19]) / os.sysconf("SC_CLK_TCK"))
    except (OSError, ValueError, IndexError):
        return None


def format_duration(seconds: float) -> str:
    """12 ms, 1.2 s, 3 min 05 s, 2 h 10 min, 3.5 days."""
    if seconds <= 0.0:
        return "0 s"
    if seconds < 0.1:
        return f"{seconds * 1e3:.2g} ms"
    if seconds < 60:
        return f"{seconds:.1f} s"
    if seconds < 3600:
        return f"{int(seconds // 60)} min {int(seconds % 60):02d} s"
    if seconds < 48 * 3600:
        return f"{int(seconds // 3600)} h {int(seconds % 3600 // 60):02d} min"
    return f"{seconds / 86400:.3g} days"


def _fmt(value: float) -> str:
    return "0" if value == 0 else f"{value:.3g}"


def _ranks_text(ranks: int) -> str:
    return f" x {ranks} ranks" if ranks > 1 else ""


def smaller_step_advice(fixed_dt: float | None, cfl: float) -> str:
    """What to lower when the time step is too coarse: time.cfl sets the step only without a fixed time.dt."""
    if fixed_dt is not None:
        return f"a smaller time.dt (time.dt = {fixed_dt:g} is fixed: time.cfl does not set it)"
    return f"a smaller time.cfl (time.cfl = {cfl:g})"


def format_summary(summary) -> list[str]:
    """The CLI's end-of-run lines for a runner.RunSummary."""
    state = "finished" if summary.completed else "stopped at --max-steps"
    lines = [
        f"{state}: t = {summary.time:.6g} after {summary.steps} steps, {summary.particle_count} particles on "
        f"{summary.device}{_ranks_text(getattr(summary, 'ranks', 1))}, {summary.wall_seconds:.2f} s wall "
        f"({summary.particle_steps_per_second:.3g} particle-steps/s)"
        + (f"; {summary.process_seconds:.1f} s since the process started (imports, set-up, kernel compilation)"
           if getattr(summary, "process_seconds", None) is not None else "")
    ]
    if summary.resumed_from is not None:
        lines.append(f"resumed from {summary.resumed_from.name} at t = {summary.start_time:.6g}, step "
                     f"{summary.start_step}: {summary.steps_taken} steps in this run")
    c = summary.conservation
    if c:
        axes = [k.removeprefix("momentum_") for k in c if k.startswith("momentum_")]
        momentum = ", ".join(_fmt(c[f"momentum_{a}"]) for a in axes)
        text = (f"conservation (t = {summary.time:.6g} vs t = 0): mass {_fmt(c['mass'])} (relative), "
                f"momentum ({', '.join(axes)}) [{momentum}] (of {summary.momentum_reference} = "
                f"{summary.scales.get('momentum', 0):.4g}), total energy {_fmt(c['total_energy'])} "
                f"(of {summary.energy_reference} = {summary.scales.get('energy', 0):.4g})")
        lines.append(text)
        if summary.budget:
            b = summary.budget
            pushed = ", ".join(_fmt(b[f"momentum_{a}"]) for a in axes)
            lines.append(f"  accounted for: {summary.budget_description}: momentum ({', '.join(axes)}) "
                         f"[{pushed}], total energy {_fmt(b['total_energy'])} (absolute; the errors above are "
                         f"what is left of the change)")
        advice = smaller_step_advice(getattr(summary, "fixed_dt", None), getattr(summary, "cfl", 0.0))
        for key, value, tolerance in summary.violations:
            lines.append(f"  warning: {key.replace('_', ' ')} is not conserved: {value:+.3g}, beyond the tolerance "
                         f"{tolerance:g}" + (f" ({advice} conserves it better)" if key == "total_energy" else ""))
    if summary.output_directory is not None:
        lines.append(f"output: {summary.output_directory}/sim.pvd ({summary.snapshots} snapshots)")
        lines.append("files: " + _files_text(summary.output_directory, summary.files))
    return lines


def _files_text(root: Path, files: list[Path]) -> str:
    names = [str(Path(f).relative_to(root)) if Path(f).is_relative_to(root) else str(f) for f in files]
    snapshots = [n for n in names if n.startswith("snapshots/")]
    others = [n for n in names if not n.startswith("snapshots/")]
    parts = [n for n in others if not n.startswith("checkpoints/")]
    for suffix in dict.fromkeys(Path(n).suffix for n in snapshots):  # .vtp (or .pvtp), then .hdf5
        group = [n for n in snapshots if Path(n).suffix == suffix]
        parts.append(group[0] if len(group) == 1 else f"{group[0]} .. {Path(group[-1]).name} ({len(group)} files)")
    parts += [n for n in others if n.startswith("checkpoints/")]
    return ", ".join(parts)


def stop_lines(err, config) -> list[str]:
    """What a run stopped by a non-finite state or a collapsed time step prints (on stderr)."""
    lines = [f"warp-sph: run stopped: {err}"]
    if config.time.dt is not None:
        lines.append(f"warp-sph: hint: the fixed time step may be too large for this flow: try "
                     f"{smaller_step_advice(config.time.dt, config.time.cfl)}, or leave time.dt unset for the "
                     f"CFL step")
    return lines


def interrupt_line(err) -> str:
    """The one line an interrupted run prints (interrupts.Interrupted, as the runner completed it)."""
    where = getattr(err, "time", None)
    at = "" if where is None else f" at t = {where:.6g}, step {err.step}"
    command = getattr(err, "resume_command", None)
    if getattr(err, "run_directory", None) is None and where is None:
        return f"warp-sph: interrupted by {err.signal_name} during set-up: nothing to resume, run it again"
    if command is None:
        if getattr(err, "run_directory", None) is None:
            return f"warp-sph: interrupted by {err.signal_name}{at}: --no-output wrote no checkpoint, nothing to resume"
        return f"warp-sph: interrupted by {err.signal_name}{at} before the first checkpoint: run it again"
    if err.abandoned:
        return (f"warp-sph: interrupted by {err.signal_name}{at}, the step abandoned; resume from the last "
                f"checkpoint with: {command}")
    return f"warp-sph: interrupted by {err.signal_name}{at}: checkpoint written; resume with: {command}"
