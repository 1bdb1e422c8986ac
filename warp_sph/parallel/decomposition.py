"""Work-balanced spatial domains: contiguous ranges of a space-filling curve over cells.

The cell grid covers the global box: on a periodic axis it tiles [lower, upper) exactly with
floor(L / cell_size) cells (each at least `cell_size` wide), on an open axis it starts at the
global minimum of the particle positions (allreduced) with cells exactly `cell_size` wide, enough
to reach the global maximum; particles that later leave it belong to the edge cell (its outer
side reaches to infinity), so every position has a cell at every time. Cells get a Hilbert (or
Morton) key on the enclosing 2^bits cube.

Rank r owns the cells with keys in [splitters[r], splitters[r + 1]): the cell -> rank map is a
binary search in P + 1 keys, the same on every rank, so no rank stores a table of all cells
(1e8 cells at 1e9 particles). Splitters cut the cumulative particle weight (counts, or a measured
cost per particle) into P equal parts, at cell granularity (a cell is never split, so the load of a
rank is within one cell's weight of the mean); they are found by a bisection on the key, all P - 1
at once, with one allreduce of P - 1 integers per key bit (at most 63), whatever N is. Weights are
quantised to integers first, so every rank takes the same branch of the bisection (a float sum
could differ in its last bit between ranks). A rank whose key range holds no particle has an empty
domain; that is legal everywhere in this package.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .sfc import CURVES, max_bits, sfc_keys

__all__ = ["CellGrid", "Decomposition", "build_decomposition", "imbalance", "needs_rebalance"]

REBALANCE_THRESHOLD = 1.1
"""Rebalance when the most loaded rank carries more than this times the mean load."""


@dataclass(frozen=True)
class CellGrid:
    """Cells of the decomposition: per axis the lower edge, the cell width and the cell count."""

    lower: tuple[float, ...]
    width: tuple[float, ...]
    counts: tuple[int, ...]
    periodic: tuple[bool, ...]
    bits: int
    """Bits per axis of the curve's cube: 2^bits >= every count."""

    @property
    def dimension(self) -> int:
        return len(self.lower)

    @classmethod
    def build(cls, comm, positions: np.ndarray, domain, cell_size: float) -> CellGrid:
        """The grid for the particles of all ranks (`positions` are this rank's; the open-axis extent
        is allreduced). `domain` has lower, upper and periodic (warp_sph.space.Domain)."""
        if not cell_size > 0.0 or not math.isfinite(cell_size):
            raise ValueError(f"decomposition cell size = {cell_size}: must be finite and > 0")
        d = domain.dimension
        x = np.asarray(positions, dtype=np.float64).reshape(-1, d)
        local_lo = x.min(axis=0) if len(x) else np.full(d, np.inf)
        local_hi = x.max(axis=0) if len(x) else np.full(d, -np.inf)
        lo = comm.allreduce(local_lo, "min")
        hi = comm.allreduce(local_hi, "max")
        bits = max_bits(d)
        lower, width, counts = [], [], []
        for axis in range(d):
            if domain.periodic[axis]:
                length = domain.upper[axis] - domain.lower[axis]
                n = max(1, int(math.floor(length / (cell_size * (1.0 + 1e-12)))))
                n = min(n, 1 << bits)
                lower.append(float(domain.lower[axis]))
                width.append(length / n)
            else:
                if not np.isfinite(lo[axis]):  # no particle anywhere: any grid does
                    lo[axis], hi[axis] = domain.lower[axis], domain.upper[axis]
                w = cell_size
                n = int(math.floor((hi[axis] - lo[axis]) / w)) + 1
                if n > (1 << bits):
                    n = 1 << bits
                    w = (hi[axis] - lo[axis]) / (n - 1) * (1.0 + 1e-12)
                lower.append(float(lo[axis]))
                width.append(float(w))
            counts.append(n)
        needed = max(1, max(int(math.ceil(math.log2(n))) if n > 1 else 1 for n in counts))
        return cls(tuple(lower), tuple(width), tuple(counts), tuple(map(bool, domain.periodic)), needed)

    def cell_coordinates(self, positions: np.ndarray) -> np.ndarray:
        """(N, d) int64 cell of each position: wrapped on periodic axes, clamped to the edge cells on open ones."""
        x = np.asarray(positions, dtype=np.float64).reshape(-1, self.dimension)
        cells = np.empty(x.shape, dtype=np.int64)
        for axis in range(self.dimension):
            c = np.floor((x[:, axis] - self.lower[axis]) / self.width[axis])
            if self.periodic[axis]:
                c = np.mod(c, self.counts[axis])
            cells[:, axis] = np.clip(c, 0, self.counts[axis] - 1)
        return cells

    def keys(self, cells: np.ndarray, curve: str) -> np.ndarray:
        return sfc_keys(cells, self.bits, curve).astype(np.int64)

    @property
    def key_end(self) -> int:
        return 1 << (self.dimension * self.bits)


@dataclass(frozen=True)
class Decomposition:
    grid: CellGrid
    splitters: np.ndarray
    """int64 (P + 1,): rank r owns keys in [splitters[r], splitters[r + 1])."""
    curve: str
    loads: np.ndarray
    """Weight of each rank's key range at the time of the split (quantised units)."""

    @property
    def size(self) -> int:
        return len(self.splitters) - 1

    def rank_of_keys(self, keys: np.ndarray) -> np.ndarray:
        return (np.searchsorted(self.splitters, np.asarray(keys, dtype=np.int64), side="right") - 1).astype(np.int64)

    def rank_of_cells(self, cells: np.ndarray) -> np.ndarray:
        return self.rank_of_keys(self.grid.keys(cells, self.curve))

    def rank_of(self, positions: np.ndarray) -> np.ndarray:
        """The rank that owns each position (its cell's rank)."""
        return self.rank_of_cells(self.grid.cell_coordinates(positions))

    def keys_of(self, positions: np.ndarray) -> np.ndarray:
        return self.grid.keys(self.grid.cell_coordinates(positions), self.curve)


def _quantise(comm, weights: np.ndarray, total_count: int) -> np.ndarray:
    """Non-negative float weights -> int64 units, the same scale on every rank, total < 2^62."""
    w = np.asarray(weights, dtype=np.float64)
    if w.size and (not np.all(np.isfinite(w)) or w.min() < 0):
        raise ValueError("decomposition weights must be finite and >= 0")
    w_max = float(comm.allreduce(float(w.max()) if w.size else 0.0, "max"))
    if w_max == 0.0:
        return np.ones(len(w), dtype=np.int64)
    scale = float(2**61) / (max(total_count, 1) * w_max)
    return np.floor(w * scale).astype(np.int64)


def build_decomposition(comm, positions: np.ndarray, domain, cell_size: float, weights: np.ndarray | None = None,
                        curve: str = "hilbert") -> Decomposition:
    """Split the particles of all ranks into comm.size domains of equal weight (default: one per particle).

    positions: this rank's particles (N, d); weights: (N,) >= 0. Collective: every rank calls it.
    """
    if curve not in CURVES:
        raise ValueError(f"decomposition curve = {curve!r}: must be one of {', '.join(CURVES)}")
    grid = CellGrid.build(comm, positions, domain, cell_size)
    x = np.asarray(positions, dtype=np.float64).reshape(-1, grid.dimension)
    keys = grid.keys(grid.cell_coordinates(x), curve)
    total_count = int(comm.allreduce(int(len(x)), "sum"))
    if weights is None:
        units = np.ones(len(x), dtype=np.int64)
    else:
        weights = np.asarray(weights, dtype=np.float64).reshape(-1)
        if len(weights) != len(x):
            raise ValueError(f"decomposition weights: expected {len(x)} (one per particle), got {len(weights)}")
        units = _quantise(comm, weights, total_count)
    order = np.argsort(keys, kind="stable")
    sorted_keys = keys[order]
    cumulative = np.concatenate(([0], np.cumsum(units[order])))
    total = int(comm.allreduce(int(cumulative[-1]), "sum"))

    def weight_below(candidates: np.ndarray) -> np.ndarray:
        local = cumulative[np.searchsorted(sorted_keys, candidates, side="left")].astype(np.int64)
        return comm.allreduce(local, "sum")

    size = comm.size
    # Splitter k: the smallest key s with weight(keys < s) >= k * total / P. Integer targets
    # (ceil) keep the comparison exact.
    targets = -(-np.arange(1, size, dtype=np.int64) * total // size)
    lo = np.zeros(size - 1, dtype=np.int64)
    hi = np.full(size - 1, grid.key_end, dtype=np.int64)
    while size > 1 and np.any(lo < hi):
        mid = lo + (hi - lo) // 2
        enough = weight_below(mid) >= targets
        hi = np.where(enough, mid, hi)
        lo = np.where(enough, lo, mid + 1)
    splitters = np.concatenate(([0], lo, [grid.key_end])).astype(np.int64)
    below = weight_below(splitters) if size > 1 else np.array([0, total], dtype=np.int64)
    return Decomposition(grid, splitters, curve, np.diff(below))


def imbalance(comm, local_weight: float) -> float:
    """max / mean of the ranks' weights (1.0 = perfect; 1.0 when there is no weight at all)."""
    total = float(comm.allreduce(float(local_weight), "sum"))
    largest = float(comm.allreduce(float(local_weight), "max"))
    return largest * comm.size / total if total > 0 else 1.0


def needs_rebalance(comm, local_weight: float, threshold: float = REBALANCE_THRESHOLD) -> bool:
    if not threshold >= 1.0:
        raise ValueError(f"rebalance threshold = {threshold}: must be >= 1 (max / mean load)")
    return imbalance(comm, local_weight) > threshold
