"""Read a whole run directory back as a time series.

    from warp_sph import read_run

    run = read_run("runs/kelvin_helmholtz")
    run.times                          # array of the snapshot times (the .pvd's timesteps)
    for snap in run:                   # one Snapshot per .pvd entry, read from disk when asked for
        snap.time, snap.positions      # positions (N, d), d the run's dimension
        snap["density"]                # point arrays; vectors (N, d) ("velocity")
    run[-1].fields                     # the last snapshot's arrays as a dict
    run.totals()                       # totals.csv as a dict of arrays
    run.statistics()                   # statistics.csv (the statistics log) as a dict of arrays
    run.config, run.metadata, run.domain

``pyvista.read("sim.pvd")`` returns the first time step only (pyvista's PVD reader starts at
t = 0 and ``read`` never advances it), which looks like a run that never moved; this module
reads every ``.vtp`` that the ``.pvd`` lists, with the time the ``.pvd`` gives it (the snapshot's
own ``TimeValue`` is checked against it). ``run.dataset(i)`` gives snapshot ``i`` as the
pyvista PolyData that ParaView sees.

A run on several processes lists ``.pvtp`` snapshots (one piece per process): they read the same
way, every piece together, with the particles sorted by ``particle_id`` as a one-process run
writes them, so the two compare particle by particle; ``metadata["ranks"]`` says how many wrote it.

The box (``run.domain``, a :class:`warp_sph.space.Domain`) comes from ``metadata.json`` (runs
written by this version record it); for older runs it is rebuilt from ``config.toml`` by setting
the scene up again, and is None when neither works (plots then frame the particles).
"""

from __future__ import annotations

import csv
import functools
import json
import math
import os
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["RunReadError", "RunSeries", "Snapshot", "read_run"]


class RunReadError(ValueError):
    """The path is not a readable run directory (no sim.pvd, missing snapshot files, broken XML)."""


@dataclass(frozen=True)
class Snapshot:
    """One snapshot of a run: ``index`` (position in sim.pvd), ``time``, ``positions`` (N, d) and
    ``fields`` (point arrays by name; vectors trimmed to d components, scalars (N,))."""

    index: int
    time: float
    path: Path
    positions: np.ndarray
    fields: dict[str, np.ndarray]

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.fields[name]
        except KeyError:
            raise KeyError(f"snapshot {self.index} has no array {name!r}; it has {', '.join(sorted(self.fields))}") from None

    def __contains__(self, name: str) -> bool:
        return name in self.fields

    def __repr__(self) -> str:
        # Short: the dataclass default would print every array (a notebook cell showing a snapshot).
        return (f"Snapshot(index={self.index}, time={self.time:.6g}, particles={self.particle_count}, "
                f"fields=[{', '.join(sorted(self.fields))}], path={str(self.path)!r})")

    @property
    def particle_count(self) -> int:
        return len(self.positions)


class RunSeries(Sequence):
    """A run directory as a sequence of :class:`Snapshot` in time order (see the module docstring).

    Snapshots are read from disk on every access (a long run does not fit in memory at once);
    keep the Snapshot you are working with.
    """

    def __init__(self, path: Path, entries: list[tuple[float, Path]], metadata: dict, config, config_error):
        self.path = path
        self._entries = entries
        self.metadata = metadata
        """metadata.json as a dict ({} if missing or unreadable)."""
        self.config = config
        """config.toml as a :class:`warp_sph.config.Config`, or None (missing, or invalid for this schema)."""
        self.config_error = config_error
        """Why ``config`` is None (None when it loaded)."""

    # --- the time series ---------------------------------------------------------------------------
    @property
    def times(self) -> np.ndarray:
        return np.array([t for t, _ in self._entries], dtype=np.float64)

    @property
    def files(self) -> list[Path]:
        """The snapshot files in time order (absolute paths)."""
        return [f for _, f in self._entries]

    def __len__(self) -> int:
        return len(self._entries)

    def __getitem__(self, index):
        if isinstance(index, slice):
            return [self[i] for i in range(*index.indices(len(self)))]
        count = len(self._entries)
        if not -count <= index < count:
            raise IndexError(f"snapshot index {index} out of range: the run has {count} snapshots")
        index %= count
        return self._read(index)

    def __iter__(self) -> Iterator[Snapshot]:
        for i in range(len(self)):
            yield self._read(i)

    def _read(self, index: int) -> Snapshot:
        from .io.pvtp import read_any

        time, path = self._entries[index]
        positions, data, file_time = read_any(path)
        if path.suffix == ".pvtp" and "particle_id" in data:  # pieces in process order: back to id order
            order = np.argsort(data["particle_id"], kind="stable")
            positions, data = positions[order], {name: a[order] for name, a in data.items()}
        if math.isfinite(file_time) and not math.isclose(file_time, time, rel_tol=1e-12, abs_tol=1e-300):
            raise RunReadError(f"{str(path)!r}: TimeValue {file_time!r} differs from its sim.pvd time {time!r}")
        d = self.dimension
        fields = {name: (a[:, :d] if a.ndim == 2 and a.shape[1] == 3 else a) for name, a in data.items()}
        return Snapshot(index, time, path, positions[:, :d], fields)

    def dataset(self, index: int):
        """Snapshot ``index`` as a pyvista PolyData (3D points, as ParaView reads it)."""
        from .io.pvtp import read_dataset

        return read_dataset(self._entries[index % len(self._entries)][1])

    def field(self, name: str) -> list[np.ndarray]:
        """``name`` of every snapshot (reads them all)."""
        return [snap[name] for snap in self]

    # --- what the run is ---------------------------------------------------------------------------
    @property
    def scene_type(self) -> str | None:
        if self.config is not None:
            return self.config.scene_type
        return self.metadata.get("scene")

    @functools.cached_property
    def domain(self):
        """The simulation box (:class:`warp_sph.space.Domain`), or None if it cannot be found out."""
        from .initial_conditions import Domain

        recorded = self.metadata.get("domain")
        if isinstance(recorded, dict):
            try:
                return Domain(tuple(map(float, recorded["lower"])), tuple(map(float, recorded["upper"])),
                              tuple(map(bool, recorded["periodic"])))
            except (KeyError, TypeError, ValueError):
                pass
        if self.config is None:
            return None
        try:  # a run written before metadata.json recorded the box: set the scene up again
            from .scenes import build_scene

            return build_scene(self.config).initial_conditions.domain
        except Exception:  # noqa: BLE001 - a scene that no longer builds leaves the box unknown
            return None

    @functools.cached_property
    def dimension(self) -> int:
        """From the recorded box; else from the first snapshot (VTK pads with zeros: z = 0 in 2D)."""
        recorded = self.metadata.get("domain")
        if isinstance(recorded, dict) and isinstance(recorded.get("lower"), list) and recorded["lower"]:
            return len(recorded["lower"])
        from .io.pvtp import read_any

        positions, _, _ = read_any(self._entries[0][1])
        if positions.shape[0] == 0:
            return 3
        if not np.any(positions[:, 2]):
            return 1 if not np.any(positions[:, 1]) else 2
        return 3

    def totals(self) -> dict[str, np.ndarray] | None:
        """The columns of totals.csv as float arrays, or None if the run has none."""
        return self._columns("totals.csv")

    def statistics(self) -> dict[str, np.ndarray] | None:
        """The columns of statistics.csv (the statistics log, finer than the snapshots: output.log_interval)
        as float arrays, or None if the run has none."""
        return self._columns("statistics.csv")

    def _columns(self, name: str) -> dict[str, np.ndarray] | None:
        path = self.path / name
        if not path.is_file():
            return None
        with open(path, newline="", encoding="utf-8") as f:
            rows = list(csv.DictReader(f))
        if not rows:
            return None
        return {key: np.array([float(row[key]) for row in rows]) for key in rows[0]}

    def __repr__(self) -> str:
        span = f"t = {self._entries[0][0]:g} .. {self._entries[-1][0]:g}"
        return f"RunSeries({str(self.path)!r}, {len(self)} snapshots, {span}, scene {self.scene_type!r})"


def read_run(run_dir: str | os.PathLike) -> RunSeries:
    """Open a run directory written by `warp-sph run` (or its sim.pvd) as a :class:`RunSeries`.

    Raises :class:`RunReadError` when there is no such directory, no sim.pvd, a broken one, or one
    that lists no snapshot or a missing file. A config.toml that no longer loads is not an error:
    ``config`` is None and ``config_error`` says why.
    """
    from .io.pvd import PvdCollection

    path = Path(run_dir)
    if path.is_file() and path.suffix == ".pvd":
        pvd, path = path, path.parent
    else:
        pvd = path / "sim.pvd"
    if not path.is_dir():
        raise RunReadError(f"run directory {str(path)!r} does not exist")
    if not pvd.is_file():
        raise RunReadError(f"{str(path)!r} has no sim.pvd: is it a run directory written by `warp-sph run`?")
    try:
        entries = [(t, pvd.parent / f) for t, f in PvdCollection.load(pvd).entries()]
    except Exception as err:  # broken XML
        raise RunReadError(f"cannot read {str(pvd)!r}: {err}") from err
    if not entries:
        raise RunReadError(f"{str(pvd)!r} lists no snapshots")
    missing = [str(f) for _, f in entries if not f.is_file()]
    if missing:
        raise RunReadError(f"{str(pvd)!r} lists snapshots that do not exist: {', '.join(missing[:3])}")

    metadata: dict[str, Any] = {}
    try:
        metadata = json.loads((path / "metadata.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        pass
    config, config_error = None, None
    config_path = path / "config.toml"
    if config_path.is_file():
        from .config import load_config
        from .schema import ConfigError

        try:
            config = load_config(config_path)
        except ConfigError as err:  # e.g. a run written by an older schema
            config_error = str(err)
    else:
        config_error = f"{str(config_path)!r} not found"
    return RunSeries(path.absolute(), entries, metadata if isinstance(metadata, dict) else {}, config, config_error)
