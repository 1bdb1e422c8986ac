"""Output settings: the `[output]` table (snapshots and restart checkpoints)."""

from __future__ import annotations

from .schema import Table, at_least, option, positive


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
