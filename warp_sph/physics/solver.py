"""HydroSolver: owns the neighbour grid and the generated sweeps, and evaluates the time derivatives.

On several processes (warp_sph/parallel/distributed.py) two hooks connect it to the other ranks:
`halo` (begin an evaluation: migrate and re-plan if particles moved too far; before each sweep:
refresh the ghosts' copies of the fields that sweep is the first to read of neighbours, see
physics/terms.py `Field.neighbours`) and `reduce` (an allreduce, so that the adaptive-h grid is
resized alike everywhere). One process has neither.
"""

import functools
import inspect
import math

import numpy as np

import warp as wp

from ..neighbours import NeighbourGrid, cells_for_h_range
from ..precision import scalar_type
from ..smoothing import get_smoothing_kernel
from ..initial_conditions import Domain
from ..state import ParticleState
from .density import density_kernel
from .forces import force_kernel
from .gravity.shared import TERM as gravity_term
from .gravity.solver import GravitySolver
from .reach import reach_kernel
from .smoothing_length import AT_CAP, UNCONVERGED
from .smoothing_length import TERM as adaptive_h_term
from .spec import RunPlan, physics_parameters, sweep_arrays

H_HEADROOM = 1.3
"""Adaptive h: the grid reaches this factor beyond the largest h, so h can grow for a batch of steps."""

H_BINS = 48
"""Adaptive h: half-octave bins of the h histogram below the grid's cap (24 octaves)."""


@functools.cache
def argument_names(kernel) -> tuple[str, ...]:
    """A kernel's argument names, in order: the sweeps name their arrays after the state fields."""
    return tuple(inspect.signature(kernel.func).parameters)


class HydroSolver:
    """Density, pressure, accelerations, entropy rates and signal velocities of a ParticleState."""

    def __init__(self, plan: RunPlan, domain: Domain, max_smoothing_length: float, particle_count: int, device,
                 cells_per_radius: int = 1, capacity: int | None = None):
        """particle_count: the particles of the run (self-gravity sizes its sources by it); capacity:
        the slots the grid hashes at first (default particle_count; it follows the state's)."""
        spec = plan.spec
        self.spec = spec
        self.configured_cells_per_radius = cells_per_radius
        self.cells_per_radius = cells_per_radius
        """Cells per interaction radius of the current grid (adaptive h may choose finer ones)."""
        # eta sizes the grid's cells for the adaptive-h distribution (cells_for_h_range).
        self.eta = float(plan.parameter_values(adaptive_h_term)["eta"]) if spec.adaptive_h else None
        self.domain = domain
        self.device = device
        self.particle_count = particle_count
        self.capacity = max(int(particle_count if capacity is None else capacity), 1)
        """Slots the neighbour grid can hash (the state's capacity: owned particles and ghosts)."""
        self.halo = None
        """The parallel layer's hooks (None in one process): begin(state) and before_sweep(name, state)."""
        self.reduce = None
        """allreduce(value, op) over all processes (None in one process)."""
        self.smoothing = get_smoothing_kernel(spec.smoothing_kernel)
        self.scalar = scalar_type(spec.precision)
        self.params = physics_parameters(plan, domain)
        # Periodic minimum image needs the box to be at least two interaction radii long.
        periodic_lengths = [length for length, p in zip(domain.lengths, domain.periodic) if p]
        self.h_limit = (min(periodic_lengths) / (2.0 * self.smoothing.support * (1.0 + 1e-6))
                        if periodic_lengths else math.inf)
        self.grid = None
        self.grid_generation = 0
        """Counts grid replacements: captured graphs hold the old grid's id and parameters."""
        self._resize_grid(max_smoothing_length * (H_HEADROOM if spec.adaptive_h else 1.0))
        self._density = density_kernel(spec)
        self._forces = force_kernel(spec)
        self._reach = (reach_kernel(spec.dimension, spec.precision, spec.smoothing_kernel, spec.periodic)
                       if spec.adaptive_h else None)
        # Gravity: nothing compiled, nothing launched without its table.
        self.gravity = None
        if spec.gravity is not None:
            self.gravity = GravitySolver(self.params.gravity, plan.parameter_values(gravity_term), spec.gravity,
                                         spec.dimension, spec.precision, device, particle_count)
        self.h_status = wp.zeros(2, dtype=wp.int32, device=device)
        self._sweep_arrays_key = None
        self._sweep_arrays_value = None
        self._h_max_buffer = wp.zeros(1, dtype=wp.float64, device=device)
        self._h_counts = wp.zeros(H_BINS, dtype=wp.int32, device=device) if spec.adaptive_h else None
        self.h_cap_hits = 0
        self.h_unconverged = 0

    @property
    def interaction_radius(self) -> float:
        return self.grid.radius

    def _resize_grid(self, h_cap: float):
        if self.spec.adaptive_h:
            h_cap = min(h_cap, self.h_limit)
        self.grid = NeighbourGrid(self.domain, self.smoothing.support * h_cap, self.spec.precision,
                                 self.capacity, self.device, self.cells_per_radius)
        s = self.scalar
        core = self.params.core
        core.grid_lower = self.grid.grid_lower
        core.grid_scale = self.grid.grid_scale
        core.query_radius = s(self.grid.query_radius)
        core.grid_max_scale = s(self.grid.max_scale)
        core.h_max = s(h_cap)
        # Per-particle force queries pay off where the cells are finer than the largest radius; on
        # several processes the ghosts' h would have to reach the scatter first (not done).
        core.local_reach = int(self.spec.adaptive_h and self.cells_per_radius > 3 and self.halo is None)
        self.h_cap = h_cap
        self.grid_generation += 1

    def update_neighbours(self, state: ParticleState):
        if state.capacity > self.capacity:  # the state grew (more ghosts): so must the grid's tables
            self.capacity = state.capacity
            self._resize_grid(self.h_cap)
        self.grid.build(state.position, state.total_count)

    def _launch(self, kernel, state: ParticleState):
        """Launch a sweep with its arguments looked up by name: the grid, the parameters, the solver's
        h-status counters, and otherwise the state field of that name (None where not allocated).
        Threads cover owned particles and ghosts (the grid's points); ghosts return at once."""
        self.params.core.owned_count = state.owned_count
        special = {"grid": self.grid.id, "params": self.params, "h_status": self.h_status,
                   "fields": self._sweep_arrays(state)}
        arguments = [special[name] if name in special else state.array(name) for name in argument_names(kernel)]
        wp.launch(kernel, dim=state.total_count, inputs=arguments, device=self.device)

    def _sweep_arrays(self, state: ParticleState):
        """The state's arrays as the sweeps' one `fields` argument, rebuilt when the arrays change."""
        key = tuple(getattr(state, f.name).ptr for f in state.layout.fields)
        if key != self._sweep_arrays_key:
            self._sweep_arrays_value = sweep_arrays(state, self.spec.dimension, self.spec.precision)
            self._sweep_arrays_key = key
        return self._sweep_arrays_value

    def compute_density(self, state: ParticleState):
        self._launch(self._density, state)

    def compute_forces(self, state: ParticleState):
        self._launch(self._forces, state)

    def before_sweep(self, sweep: str, state: ParticleState):
        """On several processes: refresh the ghosts' copies of what `sweep` is the first to read of
        neighbours (a new sweep calls this with its name, and its fields declare it)."""
        if self.halo is not None:
            self.halo.before_sweep(sweep, state)

    def evaluate(self, state: ParticleState):
        """Rebuild the grid from the current positions and run both sweeps."""
        if self.halo is not None:
            self.halo.begin(state)
        self.before_sweep("density", state)
        self.update_neighbours(state)
        self.compute_density(state)
        if self._reach is not None and self.params.core.local_reach:
            self._launch(self._reach, state)
        self.before_sweep("forces", state)
        self.compute_forces(state)
        if self.gravity is not None:
            self.gravity.apply(state)

    def adapt_grid(self, state: ParticleState) -> bool:
        """Adaptive h, between batches: resize the grid to the current largest h. True if it changed.

        Grows when the largest h nears the cap (or particles hit it), shrinks when h has fallen well
        below it (a coarse grid costs time). Counts of capped and unconverged solves are kept.
        """
        if not self.spec.adaptive_h:
            return False
        # copy(): on the CPU numpy() is a view of the array that is zeroed next.
        status = self.h_status.numpy().copy()
        self.h_status.zero_()
        if self.reduce is not None:
            status = self.reduce(status, "sum")
        self.h_cap_hits += int(status[AT_CAP])
        self.h_unconverged += int(status[UNCONVERGED])
        self._h_max_buffer.zero_()
        wp.launch(_max_kernel(self.spec.precision), dim=state.particle_count,
                  inputs=[state.smoothing_length], outputs=[self._h_max_buffer], device=self.device)
        h_max = float(self._h_max_buffer.numpy()[0])
        if self.reduce is not None:  # every process resizes its grid alike
            h_max = float(self.reduce(h_max, "max"))
        near_cap = h_max > self.h_cap / (0.5 * (1.0 + H_HEADROOM)) and self.h_cap < self.h_limit
        resize = status[AT_CAP] > 0 or near_cap or h_max < 0.5 * self.h_cap
        h_cap = min(h_max * H_HEADROOM, self.h_limit) if resize else self.h_cap
        cells = self._cells_for(state, h_cap)
        if resize or cells != self.cells_per_radius:
            self.cells_per_radius = cells
            self._resize_grid(h_cap)
            return True
        return False

    def _cells_for(self, state: ParticleState, h_cap: float) -> float:
        """Cells per radius for the current h distribution (neighbours.py: cells_for_h_range)."""
        self._h_counts.zero_()
        wp.launch(_h_histogram_kernel(self.spec.precision), dim=state.particle_count,
                  inputs=[state.smoothing_length, h_cap], outputs=[self._h_counts], device=self.device)
        counts = self._h_counts.numpy().astype(np.float64)
        if self.reduce is not None:
            counts = np.asarray(self.reduce(counts, "sum"), dtype=np.float64)
        centres = h_cap * 2.0 ** (-(np.arange(H_BINS) + 0.5) / 2.0)
        return cells_for_h_range(centres[::-1], counts[::-1], h_cap, self.spec.dimension, self.eta,
                                 self.smoothing.support, self.configured_cells_per_radius, self.domain.lengths,
                                 self.domain.periodic)

    def sort_particles(self, state: ParticleState, scratch: dict):
        """Reorder the persistent arrays into hash-grid cell order (memory locality of the sweeps).

        Uses the grid built from the current positions; rebuilds it afterwards so that point ids are
        again (nearly) the identity. `scratch` maps dtype -> a spare array, reused between sorts.
        """
        self.update_neighbours(state)
        for name in state.layout.persistent_names:
            array = getattr(state, name)
            spare = scratch.get(array.dtype)
            if spare is None:
                spare = wp.empty_like(array)
                scratch[array.dtype] = spare
            wp.launch(
                _gather_kernel(array.dtype), dim=state.particle_count, inputs=[self.grid.id, array],
                outputs=[spare], device=self.device,
            )
            # Copy back rather than swap, so array addresses stay fixed (CUDA graph capture).
            wp.copy(array, spare)
        self.update_neighbours(state)


@functools.cache
def _gather_kernel(dtype):
    @wp.kernel(module="unique", enable_backward=False)
    def gather_in_cell_order(grid: wp.uint64, source: wp.array(dtype=dtype), target: wp.array(dtype=dtype)):
        tid = wp.tid()
        target[tid] = source[wp.hash_grid_point_id(grid, tid)]

    return gather_in_cell_order


@functools.cache
def _h_histogram_kernel(precision: str):
    scalar = scalar_type(precision)

    @wp.kernel(module="unique", enable_backward=False)
    def h_histogram(h: wp.array(dtype=scalar), h_cap: float, counts: wp.array(dtype=wp.int32)):
        # Half-octave bins below the cap: bin k holds h in (h_cap 2^-(k+1)/2, h_cap 2^-k/2].
        k = int(wp.floor(2.0 * wp.log2(h_cap / float(h[wp.tid()]))))
        wp.atomic_add(counts, wp.clamp(k, 0, wp.static(H_BINS - 1)), 1)

    return h_histogram


@functools.cache
def _max_kernel(precision: str):
    scalar = scalar_type(precision)

    @wp.kernel(module="unique", enable_backward=False)
    def reduce_max(values: wp.array(dtype=scalar), result: wp.array(dtype=wp.float64)):
        wp.atomic_max(result, 0, wp.float64(values[wp.tid()]))

    return reduce_max


