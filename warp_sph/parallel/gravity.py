"""Self-gravity across processes: every process gathers all positions and masses, then computes the
self-gravity of its own particles from all of them, with the solver the config chose.

    direct (method = "direct"): a_i = -G sum_{j != i} m_j grad phi(r_ij, eps) over all N sources,
        for the owned i only: O(N x N_owned) work per process, the exact sum of one process in
        another summation order (round-off differences);
    tree (method = "tree"): every process builds the Barnes-Hut tree over all N gathered particles
        (O(N log N) each, the same tree everywhere) and walks it for its owned particles only
        (O(N_owned log N)).

Cost per evaluation and process: an allgather of N (position, mass) records (N (d + 1) 8 bytes in
float64, through the host), N-sized device arrays, and for the tree a full build. That is simple
and exact, and fine to ~1e7 particles; beyond that the gather and the replicated tree dominate. A
locally essential tree (Salmon 1991; Warren & Salmon 1993, as in GADGET and ChaNGa) would exchange
only what each process's walk opens of the others' trees: each process builds the tree of its own
particles, sends every other process the nodes that pass the opening criterion for that process's
bounding box (top nodes far away, leaves nearby), and walks the union; communication then grows
like the surface of the domains instead of N.

External fields need no communication; with self_gravity = false the serial GravitySolver runs
unchanged on the owned particles.
"""

from __future__ import annotations

import time as wallclock

import numpy as np
import warp as wp

from ..precision import numpy_dtype, scalar_type, vector_type

__all__ = ["DistributedGravity"]


class DistributedGravity:
    """Wraps a GravitySolver (physics/gravity/solver.py) of `total_count` particles for one process."""

    def __init__(self, gravity, comm, dimension: int, precision: str, device, total_count: int, timers=None):
        self.inner = gravity
        self.key = gravity.key
        self.params = gravity.params
        self.tree = gravity.tree
        self.comm = comm
        self.dimension = dimension
        self.precision = precision
        self.device = device
        self.total_count = int(total_count)
        self.timers = timers if timers is not None else {}
        self.timers.setdefault("gravity_gather", 0.0)
        self._position = wp.zeros(max(self.total_count, 1), dtype=vector_type(dimension, precision), device=device)
        self._mass = wp.zeros(max(self.total_count, 1), dtype=scalar_type(precision), device=device)
        self._dtype = numpy_dtype(precision)

    def apply(self, state) -> None:
        start = wallclock.perf_counter()
        n = state.owned_count
        x = state.get_field("position").reshape(n, self.dimension)
        m = state.get_field("mass")
        counts = self.comm.allgather(n)
        offset = int(sum(counts[: self.comm.rank]))
        positions = self.comm.allgatherv(np.ascontiguousarray(x, dtype=self._dtype))
        masses = self.comm.allgatherv(np.ascontiguousarray(m, dtype=self._dtype))
        if len(masses) != self.total_count:
            raise RuntimeError(f"self-gravity: the processes own {len(masses)} particles, the run has {self.total_count}")
        self._position.assign(wp.array(positions, dtype=self._position.dtype, device="cpu"))
        self._mass.assign(wp.array(masses, dtype=self._mass.dtype, device="cpu"))
        self.timers["gravity_gather"] += wallclock.perf_counter() - start
        self.inner.apply_block(state, self._position, self._mass, offset)

    def reduce_time_step(self, state, candidate) -> None:
        self.inner.reduce_time_step(state, candidate)
