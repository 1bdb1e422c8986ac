"""Parallel snapshots: each rank writes its piece, rank 0 the ``.pvtp`` over them and the ``.pvd``.

Layout of snapshot k in a run directory's ``snapshots/``::

    snapshot_0000k.pvtp              the index (listed in sim.pvd, paths relative)
    snapshot_0000k/piece_0000r.vtp   rank r's particles (an empty piece is valid)

Every rank checks that all pieces carry the same arrays with the same types (allgather of the
descriptors): a mismatch raises on every rank alike, never on one rank while the others wait. The
index is written only after every piece is on disk (the allgather orders it), atomically, so a
crash leaves the snapshots before it readable.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from ..io.pvtp import array_descriptors, write_pvtp
from ..io.vtk import write_snapshot

__all__ = ["piece_path", "write_parallel_snapshot"]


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
