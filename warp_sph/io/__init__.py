"""Writers for particle snapshots (VTK .vtp), time series (.pvd) and the run directory; `read_run`
reads a run directory back as a time series."""

from .read import RunReadError, RunSeries, Snapshot, read_run

__all__ = ["RunReadError", "RunSeries", "Snapshot", "read_run"]
