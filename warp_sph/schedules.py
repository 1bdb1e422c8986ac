"""Schedules for everything periodic in a run, and the `[output]` table that sets them.

In the manner of Oceananigans' `Callback(func, schedule)` (Utils/schedules.jl): a run holds one
list of callbacks (snapshots, checkpoints, progress; warp_sph.runner builds it) and, at every host
check, runs each callback whose schedule is due, in list order. Host checks happen where the host
reads the device clock anyway: after every batch of `run.check_interval` steps, and at every stop
time (a batch is cut short to land on one), so a schedule costs no extra synchronisation.

    TimeInterval(dt)            at the first host check at or past each multiple of dt of simulated
                                time; aligned=True also makes those times stop times, so that a step
                                lands exactly on them (snapshots), aligned=False never shortens a step
                                (checkpoints by simulated time)
    IterationInterval(n)        at the first host check at least n steps after it last ran
                                (n = 1: every host check)
    WallTimeInterval(seconds)   at the first host check `seconds` of wall-clock time after it last ran
    AnyOf(a, b, ...)            when any of them is due (each restarts when the callback runs)

The NaN guard is not a callback: it runs at every host check before the neighbour grid adapts (a
NaN smoothing length must be reported as a non-finite state, not reach the grid), see
Simulation.advance_to.
"""

from __future__ import annotations

import importlib.util
import math
import time as wallclock
from dataclasses import dataclass, field
from decimal import Decimal
from typing import Callable

from pydantic import model_validator

from .schema import Check, Table, at_least, invalid, option, positive

TIME_TOLERANCE = 1e-12
"""Relative: a time this close below a multiple of an interval counts as on it."""


def multiple(k: int, interval: float) -> float:
    """k * interval as the decimal product of k and the shortest decimal form of `interval`, so that the
    3rd multiple of 0.1 is 0.3 (the float nearest 0.3), not 0.30000000000000004: the times a run lands on
    and writes (.pvd, totals.csv, log lines) are the ones the user wrote."""
    return float(Decimal(k) * Decimal(repr(float(interval))))


def next_multiple(time: float, interval: float) -> float:
    """The first multiple of `interval` after `time` (a time within 1e-9 intervals of one counts as on it)."""
    return multiple(math.floor(time / interval + 1e-9) + 1, interval)


class Schedule:
    """When a callback runs. `start(sim)` anchors it at the start of a run, `due(sim)` is asked at each
    host check, `actuated(sim)` is told when the callback ran, `next_stop(time)` is the next time a
    step must land on (None: none)."""

    def start(self, sim) -> None:
        self.actuated(sim)

    def due(self, sim) -> bool:
        raise NotImplementedError

    def actuated(self, sim) -> None:
        pass

    def next_stop(self, time: float) -> float | None:
        return None


class TimeInterval(Schedule):
    def __init__(self, interval: float, aligned: bool = True):
        if not interval > 0.0:
            raise ValueError(f"TimeInterval: interval = {interval}: must be > 0")
        self.interval = float(interval)
        self.aligned = aligned
        self.last_time = 0.0

    def actuated(self, sim) -> None:
        self.last_time = sim.time

    def due(self, sim) -> bool:
        return sim.time >= next_multiple(self.last_time, self.interval) * (1.0 - TIME_TOLERANCE)

    def next_stop(self, time: float) -> float | None:
        return next_multiple(time, self.interval) if self.aligned else None

    def __repr__(self) -> str:
        return f"TimeInterval({self.interval!r}, aligned={self.aligned})"


class IterationInterval(Schedule):
    def __init__(self, interval: int):
        if interval < 1:
            raise ValueError(f"IterationInterval: interval = {interval}: must be >= 1")
        self.interval = int(interval)
        self.last_step = 0

    def actuated(self, sim) -> None:
        self.last_step = sim.step_count

    def due(self, sim) -> bool:
        return sim.step_count - self.last_step >= self.interval

    def __repr__(self) -> str:
        return f"IterationInterval({self.interval})"


class WallTimeInterval(Schedule):
    def __init__(self, seconds: float, clock: Callable[[], float] = wallclock.perf_counter):
        if not seconds > 0.0:
            raise ValueError(f"WallTimeInterval: seconds = {seconds}: must be > 0")
        self.seconds = float(seconds)
        self.clock = clock
        self.last_wall = clock()

    def actuated(self, sim) -> None:
        self.last_wall = self.clock()

    def due(self, sim) -> bool:
        return self.clock() - self.last_wall >= self.seconds

    def __repr__(self) -> str:
        return f"WallTimeInterval({self.seconds!r})"


class AnyOf(Schedule):
    def __init__(self, *schedules: Schedule):
        self.schedules = schedules

    def start(self, sim) -> None:
        for schedule in self.schedules:
            schedule.start(sim)

    def actuated(self, sim) -> None:
        for schedule in self.schedules:
            schedule.actuated(sim)

    def due(self, sim) -> bool:
        return any(schedule.due(sim) for schedule in self.schedules)

    def next_stop(self, time: float) -> float | None:
        stops = [s for s in (schedule.next_stop(time) for schedule in self.schedules) if s is not None]
        return min(stops) if stops else None

    def __repr__(self) -> str:
        return "AnyOf(" + ", ".join(map(repr, self.schedules)) + ")"


class Resumed(Schedule):
    """`schedule` as it stood when the run it continues last ran the callback, at simulated `time` and
    step `step` (stored in a checkpoint): a resumed run takes the same decisions as one never stopped."""

    def __init__(self, schedule: Schedule, time: float, step: int):
        self.schedule, self.time, self.step = schedule, float(time), int(step)

    def start(self, sim) -> None:
        self.schedule.start(sim)
        self.schedule.actuated(_Moment(self.time, self.step))

    def actuated(self, sim) -> None:
        self.schedule.actuated(sim)

    def due(self, sim) -> bool:
        return self.schedule.due(sim)

    def next_stop(self, time: float) -> float | None:
        return self.schedule.next_stop(time)

    def __repr__(self) -> str:
        return f"Resumed({self.schedule!r}, time={self.time!r}, step={self.step})"


@dataclass(frozen=True)
class _Moment:
    """What a schedule reads of a simulation: its clock."""

    time: float
    step_count: int


@dataclass
class Callback:
    """`func(sim)` on `schedule`; also once at the start of a run from t = 0 (`at_start`) and at its
    end, wherever that is (t_end, --max-steps), unless it just ran at that time (`at_end`)."""

    func: Callable
    schedule: Schedule
    name: str = ""
    at_start: bool = False
    at_end: bool = False
    last_time: float | None = field(default=None, repr=False)
    """Simulated time it last ran."""

    def __call__(self, sim) -> None:
        self.func(sim)
        self.schedule.actuated(sim)
        self.last_time = sim.time


def run_due(callbacks, sim, final: bool = False, agree=None) -> None:
    """One host check: each callback in list order whose schedule is due (or, at the end of the run,
    that wants to run there and has not yet at this time).

    agree: on several processes, turns this process's list of decisions into everyone's (rank 0's):
    wall-clock schedules differ between processes, and a callback that writes collectively must run
    on all of them or on none."""
    def wanted(callback) -> bool:
        return callback.schedule.due(sim) or (final and callback.at_end and callback.last_time != sim.time)

    if agree is None:
        for callback in callbacks:
            if wanted(callback):
                callback(sim)
        return
    for callback, run in zip(callbacks, agree([wanted(c) for c in callbacks])):
        if run:
            callback(sim)


def next_stop(callbacks, time: float, t_end: float) -> float:
    """The next time a step must land on: the earliest aligned schedule time before t_end, else t_end."""
    stops = [s for s in (c.schedule.next_stop(time) for c in callbacks) if s is not None]
    stops = [s for s in stops if s < t_end * (1.0 - TIME_TOLERANCE)]
    return min(stops) if stops else t_end


SNAPSHOT_FORMATS = ("vtk", "hdf5")
"""vtk: .vtp per snapshot and sim.pvd (ParaView; warp_sph.io.vtk); hdf5: the SWIFT layout that yt opens
(warp_sph.io.hdf5)."""


@dataclass(frozen=True)
class _FormatsCheck(Check):
    """output.formats: known names, each once, "vtk" among them (sim.pvd indexes the run: read_run,
    `warp-sph plot` and --resume read the .vtp snapshots)."""

    def __call__(self, value) -> str | None:
        allowed = ", ".join(repr(f) for f in SNAPSHOT_FORMATS)
        unknown = [f for f in value if f not in SNAPSHOT_FORMATS]
        if unknown:
            return f"{unknown[0]!r} is not a snapshot format: each must be one of {allowed}"
        if len(set(value)) != len(value):
            return "each format at most once"
        if "vtk" not in value:
            return ("must include 'vtk': sim.pvd and the .vtp snapshots are what read_run, `warp-sph plot` and "
                    "--resume read (add 'hdf5' next to it)")
        return None


SNAPSHOT_FIELDS = ("velocity", "density", "pressure", "entropy", "internal_energy", "mass", "smoothing_length",
                   "particle_id")
"""The point arrays of every snapshot (and `frozen` where the scene has buffer particles); output.fields adds
others."""


@dataclass(frozen=True)
class _FieldsCheck(Check):
    """output.fields: distinct names, none of those every snapshot has. Whether the run allocates them is
    known once it is built (warp_sph.runner.preflight.check_output_fields)."""

    def __call__(self, value) -> str | None:
        always = [f for f in value if f in SNAPSHOT_FIELDS + ("frozen", "position")]
        if always:
            return f"{always[0]!r} is in every snapshot already: list only the fields to add"
        if len(set(value)) != len(value):
            return "each field at most once"
        return None


def _h5py_installed() -> bool:
    return importlib.util.find_spec("h5py") is not None  # without importing it: loading a config stays light


class OutputConfig(Table):
    """[output]: snapshots and restart checkpoints."""

    interval: float | None = option(None, "simulated time between snapshots (default: t_end / 10)", unit="time",
                                    check=positive)
    directory: str = option("", "run directory (default: runs/<config name>); --out overrides it")
    checkpoint_interval: float | None = option(
        None,
        "simulated time between restart checkpoints in <run>/checkpoints (default: at every snapshot; "
        "0: none by simulated time); taken between batches, never shortening a step",
        unit="time", check=at_least(0.0),
    )
    checkpoint_wall_seconds: float | None = option(
        None, "also checkpoint when this much wall-clock time passed since the last one", unit="s", check=positive)
    log_interval: float | None = option(
        None,
        "simulated time between rows of the statistics log <run>/statistics.csv: totals, conservation budget, "
        "max |v|, min/max density (default: the snapshot interval / 10; 0: none by time); a row is written at "
        "the first host check at or past each multiple (every run.check_interval steps at most), never "
        "shortening a step, and at t = 0, at every snapshot and at the end",
        unit="time", check=at_least(0.0),
    )
    log_every_steps: int | None = option(
        None, "also a statistics row every this many steps (counted at the host checks: rows at most every "
        "run.check_interval steps)", check=at_least(1))
    max_snapshots: int = option(10000, "a run that plans more snapshots than this (t_end / interval) is refused "
                                "before it starts: each is a file and a stop the time step must land on",
                                check=at_least(1))
    formats: tuple[str, ...] = option(
        ("vtk",), "snapshot file formats: \"vtk\" (.vtp files and sim.pvd, for ParaView; always) and \"hdf5\" "
        "(snapshots/snapshot_NNNNN.hdf5 in the SWIFT layout that yt opens; needs h5py: pip install "
        "'warp-sph[hdf5]'; see docs/user-guide.md)",
        check=_FormatsCheck("a list of distinct 'vtk', 'hdf5' that includes 'vtk'", lambda value: True))

    fields: tuple[str, ...] = option(
        (), "state fields to add to every snapshot (.vtp and .hdf5, under their own names), e.g. [\"alpha\", "
        "\"velocity_divergence\", \"acceleration\", \"gravity_potential\"]: any scalar or vector field the run "
        "allocates (a name it does not is refused, listing those it does)",
        check=_FieldsCheck("a list of distinct state field names", lambda value: True))

    @model_validator(mode="after")
    def _hdf5_writer_installed(self):
        if "hdf5" in self.formats and not _h5py_installed():
            raise invalid("formats", list(self.formats), "'hdf5' needs h5py, which is not installed: "
                          "pip install 'warp-sph[hdf5]' (or pip install h5py)")
        return self

    def snapshot_interval(self, t_end: float) -> float:
        return self.interval if self.interval is not None else t_end / 10.0

    def snapshot_schedule(self, t_end: float) -> TimeInterval:
        """Snapshots land exactly on every multiple of the interval (and the run's start and end)."""
        return TimeInterval(self.snapshot_interval(t_end), aligned=True)

    def log_schedule(self, t_end: float) -> Schedule | None:
        """The statistics log's own rows (the runner adds those at snapshots): at the first host check
        past each multiple of log_interval (default the snapshot interval / 10) without shortening a
        step, and/or every log_every_steps steps; None if neither (log_interval = 0 without steps)."""
        interval = self.snapshot_interval(t_end) / 10.0 if self.log_interval is None else self.log_interval
        parts = [TimeInterval(interval, aligned=False)] if interval > 0.0 else []
        if self.log_every_steps is not None:
            parts.append(IterationInterval(self.log_every_steps))
        if not parts:
            return None
        return parts[0] if len(parts) == 1 else AnyOf(*parts)

    def checkpoint_schedule(self, t_end: float, clock: Callable[[], float] = wallclock.perf_counter) -> Schedule | None:
        """At every snapshot (interval unset), at each multiple of checkpoint_interval without shortening a
        step, and/or by wall time; None if neither (checkpoint_interval = 0 without wall seconds)."""
        if self.checkpoint_interval is None:
            by_time = TimeInterval(self.snapshot_interval(t_end), aligned=False)
        elif self.checkpoint_interval > 0.0:
            by_time = TimeInterval(self.checkpoint_interval, aligned=False)
        else:
            by_time = None
        by_wall = None if self.checkpoint_wall_seconds is None else WallTimeInterval(self.checkpoint_wall_seconds,
                                                                                      clock)
        parts = [s for s in (by_time, by_wall) if s is not None]
        if not parts:
            return None
        return parts[0] if len(parts) == 1 else AnyOf(*parts)
