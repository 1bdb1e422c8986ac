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
(warp_sph.neighbours). Consequently a rank never needs a ghost of its own particle, even when its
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

    def device_index(self, device) -> wp.array:
        key = str(device)
        if key not in self._device_index:
            self._device_index[key] = wp.array(self.send_index.astype(np.int32), dtype=wp.int32, device=device)
        return self._device_index[key]


def halo_destinations(decomposition: Decomposition, positions: np.ndarray, radius: float,
                      own_rank: int) -> tuple[np.ndarray, np.ndarray]:
    """(particle index, destination rank) for every owned particle and every other rank with a cell
    within `radius` of it; unique pairs, sorted by destination then index.

    Two levels, so that the cost follows the domain's surface, not its volume: first, for each
    occupied cell, the stencil cells (2k + 1 per axis, k = ceil(radius / width)) that belong to
    another rank (curve keys and ranks of cells only); then, for the particles of those cells only,
    the exact distance from the particle to each such foreign cell."""
    grid = decomposition.grid
    d = grid.dimension
    x = np.asarray(positions, dtype=np.float64).reshape(-1, d)
    n = len(x)
    empty = np.zeros(0, dtype=np.int64)
    if n == 0 or decomposition.size == 1:
        return empty, empty
    if not radius > 0.0:
        raise ValueError(f"halo radius = {radius}: must be > 0")
    cells = grid.cell_coordinates(x)
    linear = np.zeros(n, dtype=np.int64)
    for a in range(d - 1, -1, -1):
        linear = linear * grid.counts[a] + cells[:, a]
    unique_linear, first, particle_cell = np.unique(linear, return_index=True, return_inverse=True)
    particle_cell = particle_cell.reshape(-1)
    occupied = cells[first]  # (M, d) cell coordinates of the occupied cells
    reach = [int(np.ceil(radius / grid.width[a])) for a in range(d)]
    offsets = np.array([o for o in itertools.product(*(range(-r, r + 1) for r in reach)) if any(o)], dtype=np.int64)
    # Stencil cells of every occupied cell: (M, S, d), wrapped on periodic axes, invalid beyond open edges.
    neighbours = occupied[:, None, :] + offsets[None, :, :]
    valid = np.ones(neighbours.shape[:2], dtype=bool)
    for a in range(d):
        if grid.periodic[a]:
            neighbours[..., a] = np.mod(neighbours[..., a], grid.counts[a])
        else:
            valid &= (neighbours[..., a] >= 0) & (neighbours[..., a] < grid.counts[a])
    cell_index, stencil_index = np.nonzero(valid)
    ranks = decomposition.rank_of_cells(neighbours[cell_index, stencil_index])
    foreign = ranks != own_rank
    cell_index, stencil_index, ranks = cell_index[foreign], stencil_index[foreign], ranks[foreign]
    if len(cell_index) == 0:
        return empty, empty
    # Particles of the boundary cells, paired with each foreign stencil cell of their cell.
    by_cell = np.argsort(particle_cell, kind="stable")
    cell_start = np.searchsorted(particle_cell[by_cell], np.arange(len(occupied) + 1))
    per_cell = cell_start[cell_index + 1] - cell_start[cell_index]
    pair_cell = np.repeat(np.arange(len(cell_index)), per_cell)
    within = np.arange(len(pair_cell)) - np.repeat(np.cumsum(per_cell) - per_cell, per_cell)
    particle = by_cell[cell_start[cell_index[pair_cell]] + within]
    offset = offsets[stencil_index[pair_cell]]
    own_cell = cells[particle]
    gap2 = np.zeros(len(particle))
    for a in range(d):
        lower = grid.lower[a] + (own_cell[:, a] + offset[:, a]) * grid.width[a]
        o = offset[:, a]
        # Distance along the axis from x to the stencil cell's interval (unwrapped: its periodic image
        # next to the particle's own cell).
        gap = np.where(o > 0, lower - x[particle, a], np.where(o < 0, x[particle, a] - (lower + grid.width[a]), 0.0))
        gap2 += np.maximum(gap, 0.0) ** 2
    hit = gap2 < radius * radius
    code = np.unique(ranks[pair_cell[hit]] * np.int64(n) + particle[hit])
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

    def __init__(self, comm, arrays: Mapping[str, wp.array], names: Sequence[str], device, headroom: float = 1.25,
                 staged: bool = False):
        """staged: through host buffers even where MPI could take the device buffer (records.DeviceRecords)."""
        self.comm = comm
        self.staged = bool(staged)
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
        return DeviceRecords(self.layout, capacity, self.device, self.warp_types, self.comm.cuda_aware, self.staged)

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
