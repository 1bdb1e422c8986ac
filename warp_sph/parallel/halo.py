"""Halos: the ghost particles each rank needs so that its sweeps see every neighbour they would see
in one process.

Rule (sender side, exact at cell level): owned particle j goes to rank q != rank(j) when some cell
of q lies within `radius` of j (Euclidean distance from j to the cell's box, with periodic images),
once per destination however many images or cells qualify. Then every particle of q (which lies in
q's cells when the plan is built: build it right after `migration.migrate`) that is within
`radius` of j finds j among its ghosts, and no particle appears twice on a rank: owned particles
are never sent to their own rank, and each (j, q) pair is sent once.

Periodic boxes need no image copies: every rank's neighbour grid covers the whole periodic box and
the sweeps use the minimum-image displacement (warp_sph.space), exactly as in one process, so a
ghost keeps its wrapped position and the grid's periodic cell tiling finds it across the face
(warp_sph.neighbors). Consequently a rank never needs a ghost of its own particle, even when its
domain wraps around the box.

Radius: the largest distance at which a sweep reads a neighbour: support x the largest h the sweeps
can reach before the plan is rebuilt, i.e. the neighbour grid's radius (`HydroSolver.interaction_radius`,
which with adaptive h includes the headroom the h solve may grow into), plus a skin if the plan is
kept for several steps (rebuild when a particle has moved more than skin / 2 since).

Two exchanges per force evaluation move the values of the plan's particles, with field lists given
by name (they change with the terms that are compiled in): before the density sweep what it and
the force sweep read of neighbours and that does not change during the evaluation (position,
velocity, mass, h, ...); before the force sweep what the density sweep produced (density,
pressure, sound speed, omega, h when adaptive, velocity divergence and curl, ...).
Ghosts are stored after the owned particles, grouped by source rank in rank order, each group in
the sender's particle order.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import warp as wp

from .decomposition import Decomposition
from .records import DeviceRecords, RecordLayout, pack

__all__ = ["HaloExchanger", "HaloPlan", "build_halo_plan", "exchange_host", "halo_destinations"]


@dataclass
class HaloPlan:
    rank: int
    radius: float
    owned_count: int
    peers: np.ndarray
    """Ranks this rank sends to or receives from, ascending."""
    send_counts: np.ndarray
    """Particles sent to each peer."""
    recv_counts: np.ndarray
    """Ghosts received from each peer."""
    send_index: np.ndarray
    """int64 indices of owned particles, grouped by peer in peer order."""
    _device_index: dict = field(default_factory=dict, repr=False)

    @property
    def ghost_count(self) -> int:
        return int(self.recv_counts.sum())

    @property
    def send_count(self) -> int:
        return int(self.send_counts.sum())

    def ghost_sources(self) -> np.ndarray:
        """The rank each ghost came from (ghost order)."""
        return np.repeat(self.peers, self.recv_counts)

    def device_index(self, device) -> wp.array:
        key = str(device)
        if key not in self._device_index:
            self._device_index[key] = wp.array(self.send_index.astype(np.int32), dtype=wp.int32, device=device)
        return self._device_index[key]


def halo_destinations(decomposition: Decomposition, positions: np.ndarray, radius: float,
                      own_rank: int) -> tuple[np.ndarray, np.ndarray]:
    """(particle index, destination rank) for every owned particle and every other rank with a cell
    within `radius` of it; unique pairs, sorted by destination then index."""
    grid = decomposition.grid
    d = grid.dimension
    x = np.asarray(positions, dtype=np.float64).reshape(-1, d)
    n = len(x)
    if n == 0 or decomposition.size == 1:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    if not radius > 0.0:
        raise ValueError(f"halo radius = {radius}: must be > 0")
    cells = grid.cell_coordinates(x)
    # Per axis: the offsets o whose cell (c + o) can lie within the radius, and the gap from x to it.
    reach = [int(np.ceil(radius / grid.width[a])) for a in range(d)]
    gaps_by_axis = []
    for a in range(d):
        lower = grid.lower[a] + cells[:, a] * grid.width[a]
        options = {}
        for o in range(-reach[a], reach[a] + 1):
            if o == 0:
                gap = np.zeros(n)
            elif o > 0:
                gap = lower + o * grid.width[a] - x[:, a]
            else:
                gap = x[:, a] - (lower + (o + 1) * grid.width[a])
            neighbour = cells[:, a] + o
            if grid.periodic[a]:
                valid = np.ones(n, dtype=bool)
                neighbour = np.mod(neighbour, grid.counts[a])
            else:
                valid = (neighbour >= 0) & (neighbour < grid.counts[a])
            options[o] = (np.maximum(gap, 0.0), neighbour, valid)
        gaps_by_axis.append(options)
    radius2 = radius * radius
    index_parts, cell_parts = [], []
    for offset in itertools.product(*(range(-r, r + 1) for r in reach)):
        if all(o == 0 for o in offset):
            continue  # the particle's own cell: its own rank
        gap2 = np.zeros(n)
        valid = np.ones(n, dtype=bool)
        for a, o in enumerate(offset):
            gap, _, ok = gaps_by_axis[a][o]
            gap2 += gap * gap
            valid &= ok
        hit = np.flatnonzero(valid & (gap2 < radius2))
        if len(hit) == 0:
            continue
        neighbour = np.stack([gaps_by_axis[a][o][1][hit] for a, o in enumerate(offset)], axis=1)
        index_parts.append(hit)
        cell_parts.append(neighbour)
    if not index_parts:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    index = np.concatenate(index_parts)
    neighbour_cells = np.concatenate(cell_parts)
    # Ranks of the distinct cells only: far fewer than the (particle, cell) pairs.
    linear = np.zeros(len(neighbour_cells), dtype=np.int64)
    for a in range(d - 1, -1, -1):
        linear = linear * grid.counts[a] + neighbour_cells[:, a]
    unique_cells, first, inverse = np.unique(linear, return_index=True, return_inverse=True)
    ranks = decomposition.rank_of_cells(neighbour_cells[first])[inverse.reshape(-1)]
    other = ranks != own_rank
    code = np.unique(ranks[other] * np.int64(n) + index[other])
    return code % n, code // n


def build_halo_plan(comm, decomposition: Decomposition, positions: np.ndarray, radius: float) -> HaloPlan:
    """Collective: every rank builds its plan from its owned positions (N, d)."""
    index, destination = halo_destinations(decomposition, positions, radius, comm.rank)
    counts = np.bincount(destination, minlength=comm.size).astype(np.int64)
    recv = comm.alltoall_counts(counts)
    peers = np.flatnonzero((counts > 0) | (recv > 0))
    return HaloPlan(comm.rank, float(radius), int(len(np.asarray(positions))), peers.astype(np.int64),
                    counts[peers], recv[peers], index)


def exchange_host(comm, plan: HaloPlan, arrays: Mapping[str, np.ndarray], names: Sequence[str]) -> dict:
    """Host version: the ghosts' values of `names`, as numpy arrays of plan.ghost_count rows."""
    layout = RecordLayout.from_arrays(arrays, names)
    send = pack(layout, arrays, plan.send_index)
    recv = np.empty(plan.ghost_count, dtype=layout.dtype)
    comm.exchange(plan.peers.tolist(), send, plan.send_counts, recv, plan.recv_counts, layout.itemsize)
    return {name: np.ascontiguousarray(recv[name]) for name in names}


class HaloExchanger:
    """Device version for one plan and one field list: gathers the plan's particles of `arrays`
    (wp.arrays on one device) into a record buffer, exchanges it, and writes the ghosts into
    arrays[name][plan.owned_count : plan.owned_count + plan.ghost_count].

    Buffers are kept between calls and replaced only when a plan needs more room (capacity grows by
    `headroom`), so the arrays MPI and the kernels see stay put while plans keep their size.
    """

    def __init__(self, comm, arrays: Mapping[str, wp.array], names: Sequence[str], device, headroom: float = 1.25):
        self.comm = comm
        self.names = tuple(names)
        self.device = wp.get_device(device)
        self.layout = RecordLayout.from_arrays(arrays, self.names)
        self.warp_types = {name: arrays[name].dtype for name in self.names}
        self.headroom = float(headroom)
        self.send = None
        self.recv = None

    def _buffer(self, current: DeviceRecords | None, count: int) -> DeviceRecords:
        if current is not None and current.capacity >= count:
            return current
        capacity = max(int(count * self.headroom), 16)
        return DeviceRecords(self.layout, capacity, self.device, self.warp_types, self.comm.cuda_aware)

    def exchange(self, plan: HaloPlan, arrays: Mapping[str, wp.array]):
        ghosts = plan.ghost_count
        for name in self.names:
            if arrays[name].shape[0] < plan.owned_count + ghosts:
                raise ValueError(f"halo: array {name!r} holds {arrays[name].shape[0]} particles, "
                                 f"fewer than {plan.owned_count} owned + {ghosts} ghosts")
        self.send = self._buffer(self.send, plan.send_count)
        self.recv = self._buffer(self.recv, ghosts)
        self.send.gather(arrays, plan.device_index(self.device), plan.send_count)
        self.send.to_host(plan.send_count)
        if self.device.is_cuda:
            # MPI reads the buffer from the host thread: the gather (and staging copy) must be done.
            wp.synchronize_device(self.device)
        self.comm.exchange(plan.peers.tolist(), self.send.message_buffer(), plan.send_counts,
                           self.recv.message_buffer(), plan.recv_counts, self.layout.itemsize)
        self.recv.to_device(ghosts)
        self.recv.scatter(arrays, plan.owned_count, ghosts)
