"""Migration: particles whose cell belongs to another rank move to that rank, all their fields with
them (particle_id included, so outputs and checkpoints stay comparable).

One collective per call: the counts each rank sends to every other (MPI_Alltoall), then the
records (MPI_Alltoallv), one buffer of all fields per destination. The particles a rank keeps
travel through the same call (a local copy inside MPI). Afterwards the owned particles are sorted
by (curve key, particle_id): neighbours in space are neighbours in memory (what `sort_particles`
does for one process), and the order depends only on where the particles are, not on where they
came from. A rank may receive nothing and end with no particle: an empty domain is legal.

Call it where the serial code sorts particles: after the drift, before the density sweep's halo
exchange, so that accelerations and rates, which the next evaluation recomputes, need not travel.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from .decomposition import Decomposition
from .records import RecordLayout, pack

__all__ = ["migrate"]

KEY = "_curve_key"


def migrate(comm, decomposition: Decomposition, arrays: Mapping[str, np.ndarray], names: Sequence[str] | None = None,
            position: str = "position", order_by: str | None = "particle_id") -> dict[str, np.ndarray]:
    """Collective: send every particle to the owner of its cell; returns this rank's new particles.

    arrays: host numpy arrays of this rank's particles, (N,) or (N, d); names: the fields that travel
    (default: all of `arrays`). order_by: a field that breaks ties of the curve key (None: keep the
    order of arrival, by source rank).
    """
    names = tuple(arrays) if names is None else tuple(names)
    if position not in names:
        raise ValueError(f"migration needs the {position!r} field among the fields it moves: got {names}")
    if KEY in names:
        raise ValueError(f"{KEY!r} is the migration's own field; rename the array")
    x = np.asarray(arrays[position])
    keys = decomposition.keys_of(x)
    # The curve key travels with the particle (8 bytes), so the receiver sorts without recomputing it.
    layout = RecordLayout.from_arrays({**arrays, KEY: keys}, names + (KEY,))
    destination = decomposition.rank_of_keys(keys)
    order = np.argsort(destination, kind="stable")
    counts = np.bincount(destination, minlength=comm.size).astype(np.int64)
    records = comm.alltoallv(pack(layout, {**arrays, KEY: keys}, order), counts)
    if order_by is not None and len(records):
        records = records[np.lexsort((records[order_by], records[KEY]))]
    return {name: np.ascontiguousarray(records[name]) for name in names}
