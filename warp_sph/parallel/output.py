"""Parallel snapshots: each rank writes its piece, rank 0 the ``.pvtp`` over them and the ``.pvd``.

Layout of snapshot k in a run directory's ``snapshots/``::

    snapshot_0000k.pvtp              the index (listed in sim.pvd, paths relative)
    snapshot_0000k/piece_0000r.vtp   rank r's particles (an empty piece is valid)

Every rank checks that all pieces carry the same arrays with the same types (allgather of the
descriptors): a mismatch raises on every rank alike, never on one rank while the others wait. The
index is written only after every piece is on disk (the allgather orders it), atomically, so a
crash leaves the snapshots before it readable.

`shared_run_directory` gives the runner one object with the interface of io.run_directory's
RunDirectory on every rank: rank 0 owns the directory (config.toml, metadata.json, totals.csv,
sim.pvd), every rank writes its piece of each snapshot.
"""

from __future__ import annotations

import os
import pickle
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from ..io.pvtp import array_descriptors, write_pvtp
from ..io.vtk import write_snapshot

__all__ = ["SharedRunDirectory", "piece_path", "shared_run_directory", "write_parallel_snapshot"]


def piece_path(snapshot_dir: str | os.PathLike, index: int, rank: int) -> Path:
    return Path(snapshot_dir) / f"snapshot_{int(index):05d}" / f"piece_{int(rank):05d}.vtp"


def write_parallel_snapshot(comm, snapshot_dir: str | os.PathLike, index: int, time: float, positions: np.ndarray,
                            point_data: Mapping[str, np.ndarray], pvd=None) -> Path:
    """Collective: write this rank's piece; rank 0 writes the ``.pvtp`` (and adds it to `pvd`, a
    PvdCollection, if given). Returns the ``.pvtp`` path on every rank."""
    snapshot_dir = Path(snapshot_dir)
    index_path = snapshot_dir / f"snapshot_{int(index):05d}.pvtp"
    piece = piece_path(snapshot_dir, index, comm.rank)
    piece.parent.mkdir(parents=True, exist_ok=True)
    descriptor = array_descriptors(positions, point_data)
    error = None
    try:
        write_snapshot(piece, positions, point_data, time)
    except (OSError, ValueError) as exc:
        error = f"rank {comm.rank}: {type(exc).__name__}: {exc}"
    everything = comm.allgather((descriptor, error))
    errors = [e for _, e in everything if e is not None]
    if errors:
        raise RuntimeError(f"parallel snapshot {index}: " + "; ".join(errors))
    different = [r for r, (d, _) in enumerate(everything) if d != everything[0][0]]
    if different:
        raise ValueError(f"parallel snapshot {index}: ranks {different} write other arrays than rank 0 "
                         f"({everything[different[0]][0]} against {everything[0][0]})")
    if comm.rank == 0:
        write_pvtp(index_path, [piece_path(snapshot_dir, index, r) for r in range(comm.size)], descriptor)
        if pvd is not None:
            pvd.add(time, index_path)
    comm.barrier()
    return index_path


class _SharedPvd:
    """sim.pvd as every rank sees it: rank 0's collection, its entries broadcast (collective)."""

    def __init__(self, comm, pvd, path: Path):
        self._comm = comm
        self._pvd = pvd
        self.path = path

    def entries(self) -> list[tuple[float, str]]:
        return self._comm.bcast(self._pvd.entries() if self._pvd is not None else None, root=0)


class SharedRunDirectory:
    """The run directory of a run on several processes, on every rank (see the module docstring).

    Methods are called by all ranks alike: those of rank 0's files do nothing elsewhere, and
    `write_snapshot` is collective (each rank its piece, rank 0 the ``.pvtp`` and the ``.pvd``)."""

    def __init__(self, comm, path: Path, local):
        self.comm = comm
        self._path = Path(path).absolute()
        self._local = local
        """The RunDirectory on rank 0, None elsewhere."""
        self._pvd = _SharedPvd(comm, None if local is None else local.pvd, self._path / "sim.pvd")

    @property
    def path(self) -> Path:
        return self._path

    @property
    def pvd_path(self) -> Path:
        return self._pvd.path

    @property
    def pvd(self) -> _SharedPvd:
        return self._pvd

    def write_config(self, config, **options):
        return None if self._local is None else self._local.write_config(config, **options)

    def write_metadata(self, info):
        return None if self._local is None else self._local.write_metadata(info)

    def append_totals(self, row) -> None:
        if self._local is not None:
            self._local.append_totals(row)

    def append_statistics(self, row) -> None:
        if self._local is not None:
            self._local.append_statistics(row)

    def write_snapshot(self, index: int, time: float, positions, point_data) -> Path:
        """Collective: this rank's particles as its piece of snapshot `index`."""
        return write_parallel_snapshot(self.comm, self._path / "snapshots", index, time, positions, point_data,
                                       pvd=None if self._local is None else self._local.pvd)


def picklable(error: BaseException) -> BaseException:
    """`error` if it survives a pickle round trip (to be raised on other ranks), else a RuntimeError
    with its type and message."""
    try:
        pickle.loads(pickle.dumps(error))
        return error
    except Exception:  # noqa: BLE001 - whatever stops the round trip
        return RuntimeError(f"{type(error).__name__}: {error}")


def shared_run_directory(comm, path, make):
    """Collective: `make()` (a callable returning a RunDirectory) runs on rank 0; an error it raises
    is raised on every rank alike (same type and message), so that no rank waits for the others.
    Returns `make()`'s RunDirectory itself in one process, else a SharedRunDirectory."""
    if comm.size == 1:
        return make()
    local, error = None, None
    if comm.rank == 0:
        try:
            local = make()
        except (OSError, ValueError) as exc:  # FileExistsError, ConfigError (a ValueError), ...
            error = picklable(exc)
    error = comm.bcast(error, root=0)
    if error is not None:
        raise error
    return SharedRunDirectory(comm, Path(path), local)
