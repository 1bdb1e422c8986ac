"""warp_sph.schedules: when snapshots, checkpoints and progress run (host checks only)."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from warp_sph.schedules import (
    AnyOf,
    Callback,
    IterationInterval,
    OutputConfig,
    TimeInterval,
    WallTimeInterval,
    next_stop,
    run_due,
)


@dataclass
class Clock:
    """What a schedule reads of a simulation at a host check."""

    time: float = 0.0
    step_count: int = 0


def test_time_interval_is_due_at_the_first_check_at_or_past_each_multiple():
    sim = Clock()
    schedule = TimeInterval(0.3, aligned=False)
    schedule.start(sim)
    for time, due in ((0.1, False), (0.2999999999999, True), (0.31, True)):
        sim.time = time
        assert schedule.due(sim) == due, time
    schedule.actuated(sim)  # ran at 0.31: next at 0.6, not 0.31 + 0.3
    sim.time = 0.5
    assert not schedule.due(sim)
    sim.time = 0.6
    assert schedule.due(sim)
    assert schedule.next_stop(0.31) is None  # unaligned: never shortens a step
    assert TimeInterval(0.02).next_stop(0.18) == pytest.approx(0.2)
    # A resumed run anchored mid-interval waits for the next multiple.
    resumed = TimeInterval(0.02)
    resumed.start(Clock(time=0.05))
    assert not resumed.due(Clock(time=0.059)) and resumed.due(Clock(time=0.06))


def test_aligned_stops_are_the_multiples_then_t_end():
    snapshot = Callback(lambda s: None, TimeInterval(0.02))
    stops, time = [], 0.0
    while time < 0.1:
        time = next_stop([snapshot], time, 0.1)
        stops.append(time)
    assert stops == [k * 0.02 for k in range(1, 5)] + [0.1]
    assert next_stop([], 0.03, 0.1) == 0.1


def test_iteration_and_wall_time_intervals():
    sim = Clock()
    every_four = IterationInterval(4)
    every_four.start(sim)
    sim.step_count = 3
    assert not every_four.due(sim)
    sim.step_count = 5
    assert every_four.due(sim)
    now = [100.0]
    wall = WallTimeInterval(5.0, clock=lambda: now[0])
    wall.start(sim)
    now[0] = 104.0
    assert not wall.due(sim)
    now[0] = 105.0
    assert wall.due(sim)
    with pytest.raises(ValueError):
        IterationInterval(0)
    with pytest.raises(ValueError):
        TimeInterval(0.0)


def test_callbacks_run_in_list_order_and_once_more_at_the_end():
    sim = Clock()
    ran = []
    snapshot = Callback(lambda s: ran.append(("snapshot", s.time)), TimeInterval(0.1), at_start=True, at_end=True)
    checkpoint = Callback(lambda s: ran.append(("checkpoint", s.time)), TimeInterval(0.1, aligned=False), at_end=True)
    for callback in (snapshot, checkpoint):
        callback.schedule.start(sim)
    sim.time, sim.step_count = 0.1, 10
    run_due([snapshot, checkpoint], sim)
    assert ran == [("snapshot", 0.1), ("checkpoint", 0.1)]
    sim.time, sim.step_count = 0.13, 13  # --max-steps stopped here: the end of the run
    run_due([snapshot, checkpoint], sim)
    assert len(ran) == 2
    run_due([snapshot, checkpoint], sim, final=True)
    assert ran[2:] == [("snapshot", 0.13), ("checkpoint", 0.13)]
    run_due([snapshot, checkpoint], sim, final=True)  # not twice at one time
    assert len(ran) == 4


def test_checkpoint_schedule_of_the_output_table():
    now = [0.0]

    def schedule(**keys):
        return OutputConfig(**keys).checkpoint_schedule(t_end=1.0, clock=lambda: now[0])

    sim = Clock()
    # Unset: at every snapshot (t_end / 10 by default), never between them.
    at_snapshots = schedule()
    at_snapshots.start(sim)
    assert isinstance(at_snapshots, TimeInterval) and not at_snapshots.aligned
    sim.time = 0.05
    assert not at_snapshots.due(sim)
    sim.time = 0.1
    assert at_snapshots.due(sim)
    assert schedule(interval=0.25).interval == 0.25
    # By simulated time, at the first host check past each multiple.
    by_time = schedule(checkpoint_interval=0.3)
    by_time.start(Clock())
    assert not by_time.due(Clock(time=0.2)) and by_time.due(Clock(time=0.3))
    # 0 switches the time schedule off; with wall seconds only wall time remains; with neither, nothing.
    assert schedule(checkpoint_interval=0) is None
    wall = schedule(checkpoint_interval=0, checkpoint_wall_seconds=5.0)
    wall.start(Clock())
    assert isinstance(wall, WallTimeInterval) and not wall.due(Clock(time=1.0))
    now[0] = 5.0
    assert wall.due(Clock(time=0.01))
    both = schedule(checkpoint_interval=0.3, checkpoint_wall_seconds=5.0)
    assert isinstance(both, AnyOf) and len(both.schedules) == 2
