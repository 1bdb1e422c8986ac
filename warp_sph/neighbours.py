"""Neighbour search: a `wp.HashGrid` over the particles, sized so that periodic axes tile exactly.

The grid's cell width is at least the query radius, so a query visits at most 3 cells per axis.
Warp hashes cell coordinates modulo the grid dimensions; when `dim * cell_width` equals the box
length on a periodic axis, a query that runs past a face lands in the cells of the opposite face,
which is exactly the periodic image. One HashGrid has one cell width for all axes, so the grid
works in a scaled space: grid_point = (x - lower) * scale, with scale = 1 on every axis whenever the
box allows it (cubes, 1D, 2D with commensurate sides). Open axes get enough cells to cover the box
plus a margin; particles beyond it alias onto existing cells, which costs time but never correctness
because every kernel tests the true distance.

Axes beyond the problem's dimension get one cell and coordinate 0.
"""


import functools
import math

import numpy as np
import warp as wp

from .precision import grid_vector_type, scalar_type, vector_type
from .initial_conditions import Domain

MAX_GRID_CELLS = 1 << 26
"""Upper bound on hashed cells (two int32 per cell): 512 MiB of cell tables at most."""


MAX_CELLS_PER_RADIUS = 4096
"""Finest cells relative to the largest interaction radius (cells_for_h_range may choose up to this)."""

CELL_VISIT_COST = 4.0
"""Cost of visiting one grid cell in a query, in candidate-distance tests (cells_for_h_range)."""

H_SPREAD_FOR_FINE_CELLS = 4.0
"""cells_for_h_range keeps the configured cells unless h spans more than this factor (10th
percentile to maximum): below it the cost model's gain is small and the results stay those of the
configured grid."""


def cells_for_h_range(h_bins: np.ndarray, counts: np.ndarray, h_cap: float, dimension: int, eta: float,
                      support: float, configured: float, lengths, periodic) -> float:
    """Cells per interaction radius (radius = support x h_cap) that minimise the expected query cost
    of particles with the h histogram (h_bins, counts).

    A particle of h (query radius r = support h) in cells of width W visits (2 r / W + 1)^d cells
    and tests the (eta / h)^d (2 r + W)^d particles in them: wide cells waste tests on particles
    with a small h, narrow ones waste cell visits on those with a large one. Returns `configured`
    when h spans less than H_SPREAD_FOR_FINE_CELLS, or when the optimum is not finer than it.
    """
    counts = np.asarray(counts, dtype=np.float64)
    total = counts.sum()
    if total <= 0:
        return configured
    cumulative = np.cumsum(counts) / total
    h_low = float(h_bins[np.searchsorted(cumulative, 0.1)])
    if h_cap / h_low < H_SPREAD_FOR_FINE_CELLS * 1.3:  # the grid's headroom is not spread
        return configured
    q = np.asarray(h_bins, dtype=np.float64) / h_cap
    best_k, best_cost = configured, math.inf
    k = float(configured)
    while k <= MAX_CELLS_PER_RADIUS:
        width = support * h_cap / k
        cells = math.prod(max(1.0, lengths[a] / width) for a in range(dimension))
        if cells > MAX_GRID_CELLS:
            break
        visits = (2.0 * k * q + 1.0) ** dimension
        tests = (eta * support * (2.0 + 1.0 / (k * q))) ** dimension
        cost = float(np.sum(counts * (CELL_VISIT_COST * visits + tests))) + cells / 8.0
        if cost < best_cost:
            best_k, best_cost = k, cost
        k *= 2.0
    return best_k


class GridTooLargeError(ValueError):
    """The interaction radius is so small against a periodic box that the cells would not fit."""


class NeighbourGrid:
    """Owns the HashGrid (keep the Python object alive while kernels use its id)."""

    def __init__(self, domain: Domain, radius: float, precision: str, capacity: int, device,
                 cells_per_radius: int = 1):
        if not radius > 0.0 or not math.isfinite(radius):
            raise ValueError(f"neighbour search radius = {radius}: must be finite and > 0")
        if not 1 <= cells_per_radius <= MAX_CELLS_PER_RADIUS:
            raise ValueError(f"cells_per_radius = {cells_per_radius}: must be in [1, {MAX_CELLS_PER_RADIUS}]")
        self.domain = domain
        self.radius = float(radius)
        self.cells_per_radius = cells_per_radius
        # Narrower cells than the radius: a query's cells hug the sphere more tightly (fewer
        # candidates tested), at the cost of more cells to visit and a larger cell table.
        cell_target = self.radius / cells_per_radius
        self.precision = precision
        self.device = device
        dimension = domain.dimension

        # Cells per axis and the per-axis scale to grid space.
        dims = [1, 1, 1]
        scale = [1.0, 1.0, 1.0]
        lengths = domain.lengths
        periodic_cells = [
            max(1, int(math.floor(lengths[a] / (cell_target * (1.0 + 1e-6)))))
            for a in range(dimension)
            if domain.periodic[a]
        ]
        for axis in range(dimension):
            if domain.periodic[axis] and lengths[axis] < 2.0 * self.radius:
                raise ValueError(
                    f"periodic axis {axis} of length {lengths[axis]:.6g} is shorter than two interaction radii "
                    f"({2 * self.radius:.6g}): use more particles or a smaller eta"
                )
        # The common cell width: the widest that tiles the first periodic axis; other periodic axes
        # are rescaled to it. With no periodic axis the width is the radius itself.
        if periodic_cells:
            first = next(a for a in range(dimension) if domain.periodic[a])
            cell_width = lengths[first] / periodic_cells[0]
        else:
            cell_width = cell_target
        self.cell_width = cell_width
        for axis in range(dimension):
            if domain.periodic[axis]:
                cells = max(1, int(math.floor(lengths[axis] / (cell_target * (1.0 + 1e-6)))))
                dims[axis] = cells
                scale[axis] = cells * cell_width / lengths[axis]
            else:
                dims[axis] = int(math.ceil(lengths[axis] / cell_width)) + 4
        # Bound the cell table; open axes shrink first (aliasing is harmless).
        while dims[0] * dims[1] * dims[2] > MAX_GRID_CELLS:
            open_axes = [a for a in range(dimension) if not domain.periodic[a] and dims[a] > 3]
            if not open_axes:
                raise GridTooLargeError(f"neighbour grid of {dims} cells is too large: use fewer particles or a "
                                        f"larger h")
            widest = max(open_axes, key=lambda a: dims[a])
            dims[widest] = max(3, dims[widest] // 2)
        self.dims = tuple(dims)
        self.scale = tuple(scale)
        self.max_scale = max(scale[:dimension])
        self.query_radius = self.radius * self.max_scale

        grid_vec = grid_vector_type(precision)
        self.grid_lower = grid_vec(*(list(domain.lower) + [0.0] * (3 - dimension)))
        self.grid_scale = grid_vec(*scale)
        # A separate array of grid points is needed unless the state's positions already are
        # 3-vectors in grid space.
        self.uses_position_array = dimension == 3 and all(s == 1.0 for s in scale) and all(
            lo == 0.0 for lo in domain.lower
        )
        self.points = None if self.uses_position_array else wp.zeros(capacity, dtype=grid_vec, device=device)
        self.grid = wp.HashGrid(*self.dims, device=device, dtype=scalar_type(precision))
        self.grid.reserve(capacity)
        self._to_grid_space = _grid_points_kernel(dimension, precision)

    @property
    def id(self):
        return self.grid.id

    def build(self, positions: wp.array, count: int | None = None):
        """Hash the first `count` positions (default: all): owned particles and ghosts, not the spare
        capacity behind them."""
        count = positions.shape[0] if count is None else int(count)
        if self.uses_position_array:
            points = positions
        else:
            points = self.points
            wp.launch(
                self._to_grid_space,
                dim=count,
                inputs=[positions, self.grid_lower, self.grid_scale],
                outputs=[points],
                device=self.device,
            )
        if count != points.shape[0]:
            points = points[:count]
        self.grid.build(points, self.cell_width)

    def memory_bytes(self) -> int:
        cells = self.dims[0] * self.dims[1] * self.dims[2]
        points = 0 if self.points is None else self.points.capacity
        return 8 * cells + points


def grid_point_function(dimension: int, precision: str):
    """wp.func mapping a state position to the 3-vector the grid hashes (used by the queries)."""
    return _grid_point_function(dimension, precision)


@functools.cache
def _grid_point_function(dimension: int, precision: str):
    vec = vector_type(dimension, precision)
    grid_vec = grid_vector_type(precision)
    scalar = scalar_type(precision)
    zero = scalar(0.0)

    @wp.func
    def grid_point(x: vec, lower: grid_vec, scale: grid_vec):
        p = grid_vec(zero, zero, zero)
        for axis in range(wp.static(dimension)):
            p[axis] = (x[axis] - lower[axis]) * scale[axis]
        return p

    return grid_point


@functools.cache
def _grid_points_kernel(dimension: int, precision: str):
    vec = vector_type(dimension, precision)
    grid_vec = grid_vector_type(precision)
    grid_point = _grid_point_function(dimension, precision)

    @wp.kernel(module="unique", enable_backward=False)
    def to_grid_space(
        positions: wp.array(dtype=vec), lower: grid_vec, scale: grid_vec, points: wp.array(dtype=grid_vec)
    ):
        i = wp.tid()
        points[i] = grid_point(positions[i], lower, scale)

    return to_grid_space


def brute_force_pairs(domain: Domain, positions: np.ndarray, radius: float) -> set[tuple[int, int]]:
    """O(N^2) reference: all ordered pairs (i, j), i != j, closer than `radius` (minimum image)."""
    x = np.asarray(positions, dtype=np.float64).reshape(len(positions), domain.dimension)
    d = domain.displacement_numpy(x[:, None, :], x[None, :, :])
    r = np.sqrt((d**2).sum(axis=-1))
    i, j = np.nonzero((r < radius) & ~np.eye(len(x), dtype=bool))
    return set(zip(i.tolist(), j.tolist()))
