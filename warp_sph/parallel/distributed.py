"""One Engine spread over several processes: the parallel layer between the engine and MPI.

`DistributedParticles` owns what one process needs to advance its share of a run exactly as one
process would advance all of it (docs/parallel.md):

- the decomposition (Hilbert-curve ranges of cells balanced by particle count) and the halo plan
  with a skin: plan radius = the neighbour grid's interaction radius + skin, skin = skin_factor x
  that radius. A rebuild (a new decomposition if max / mean load > the threshold, then migration
  of the owned particles with their persistent fields and a new plan) happens at the start of an
  evaluation when some particle moved more than skin / 2 since the last one (Verlet's criterion:
  then no pair within the radius can have entered from outside the plan), when the interaction
  radius changed (adaptive h resized the grid), or when asked (a restored or loaded state). This is
  where one process sorts particles: migration leaves the owned particles in curve order.
- the halo exchanges: before each sweep, the fields that sweep is the first to read of a
  neighbour j (physics/terms.py `Field.neighbours`), from their owners into the ghost slots behind
  the owned particles (state.py), on device buffers (records.DeviceRecords).
- the reductions: the time-step candidate (global minimum, so every process takes the same dt and
  the device clocks agree), and whatever the Simulation reduces (totals, the NaN guard, the grid cap).

Every method is collective unless it says otherwise: all processes call it in the same order.
Times spent exchanging halos, migrating (decomposition, migration, plan) and reducing (dt, the
rebuild check, the grid cap, totals) are kept in `timers`; waiting for a slower process shows in
the collective that waits.
WARP_SPH_HALO_STAGED=1 sends halos through host staging buffers even where MPI could take the
device buffers (the path of GPUs without CUDA-aware MPI; the CPU tests run it with this).
"""


import functools
import os
import time as wallclock

import numpy as np
import warp as wp

from ..state import SWEEPS
from ..precision import vector_type
from ..space import space_functions
from .decomposition import REBALANCE_THRESHOLD, CellGrid, Decomposition, build_decomposition, needs_rebalance
from .halo import HaloExchanger, HaloPlan, build_halo_plan
from .migration import migrate

__all__ = ["DEFAULT_SKIN", "DistributedParticles", "halo_fields", "share_of"]

DEFAULT_SKIN = 0.5
"""Skin / interaction radius: larger skins rebuild less often but exchange more ghosts."""

CELLS_PER_PROCESS_AXIS = 4
"""The decomposition's cells are at most the halo radius wide and narrower where that would leave
fewer than this many cells per process along the widest axis (4 P^(1/d) cells): a domain is a
whole number of cells, so few wide cells balance badly (small runs with a large h)."""

MAX_CELL_DIVISIONS = 4
"""Cells are at least halo radius / this: the halo search visits (2k + 1)^d stencil cells."""


def halo_fields(layout) -> dict[str, tuple[str, ...]]:
    """For each sweep (SWEEPS order), the allocated fields it is the first to read of neighbours."""
    names = {sweep: [] for sweep in SWEEPS}
    for field in layout.fields:
        if field.neighbours is not None:
            names[field.neighbours].append(field.name)
    return {sweep: tuple(v) for sweep, v in names.items()}


def share_of(count: int, rank: int, size: int) -> slice:
    """The contiguous block of `count` items that process `rank` of `size` takes before the first migration."""
    bounds = np.linspace(0, count, size + 1).round().astype(np.int64)
    return slice(int(bounds[rank]), int(bounds[rank + 1]))


@functools.cache
def _displacement_kernel(dimension: int, precision: str, periodic: tuple[bool, ...]):
    vec = vector_type(dimension, precision)
    displacement, _ = space_functions(dimension, precision, periodic)

    @wp.kernel(module="unique", enable_backward=False)
    def largest_displacement(position: wp.array(dtype=vec), reference: wp.array(dtype=vec), box_length: vec,
                             result: wp.array(dtype=wp.float64)):
        i = wp.tid()
        d = displacement(position[i], reference[i], box_length)
        wp.atomic_max(result, 0, wp.float64(wp.dot(d, d)))

    return largest_displacement


class DistributedParticles:
    """The parallel layer of one Engine (see the module docstring)."""

    def __init__(self, comm, domain, layout, solver, device, scheme: str, skin_factor: float = DEFAULT_SKIN,
                 rebalance_threshold: float = REBALANCE_THRESHOLD, curve: str = "hilbert"):
        if not skin_factor > 0.0:
            raise ValueError(f"halo skin factor = {skin_factor}: must be > 0")
        self.comm = comm
        self.domain = domain
        self.layout = layout
        self.solver = solver
        self.device = device
        self.skin_factor = float(skin_factor)
        self.threshold = float(rebalance_threshold)
        self.curve = curve
        self.staged = os.environ.get("WARP_SPH_HALO_STAGED") == "1"
        self.exchange_names = halo_fields(layout)
        # What follows a particle to its new owner: the persistent fields, and with RK2 the
        # start-of-step copies (a rebuild in the middle of a step, before the corrector reads them).
        # Everything else is recomputed by the evaluation that the rebuild starts.
        start = tuple(f.name for f in layout.fields if f.name.startswith("start_")) if scheme == "rk2" else ()
        self.migrated = tuple(layout.persistent_names) + start
        self.decomposition = None
        self.plan = None
        self.plan_radius = None
        """The interaction radius the plan was built for (its halo reaches that + the skin)."""
        self.rebuilds = 0
        self.rebalances = 0
        self.timers = {"exchange": 0.0, "migration": 0.0, "reduction": 0.0}
        self._exchangers = {}
        self._reference = None
        self._force_rebuild = False
        self._new_decomposition = False
        self._displacement = wp.zeros(1, dtype=wp.float64, device=device)
        self._box_length = vector_type(domain.dimension, layout.precision)(*domain.lengths)
        self._kernel = _displacement_kernel(domain.dimension, layout.precision, tuple(domain.periodic))
        solver.halo = self
        solver.reduce = self.allreduce

    # --- sizes ------------------------------------------------------------------------------------
    @property
    def interaction_radius(self) -> float:
        return self.solver.interaction_radius

    @property
    def skin(self) -> float:
        return self.skin_factor * self.plan_radius

    @property
    def halo_radius(self) -> float:
        """Ghosts are the particles within this distance of a process's cells."""
        return self.plan_radius * (1.0 + self.skin_factor)

    # --- placing particles --------------------------------------------------------------------------
    def distribute(self, fields: dict[str, np.ndarray]) -> tuple[dict[str, np.ndarray], int]:
        """This process's share of particles (host arrays, any share) -> the particles it owns after a
        decomposition and migration, and the ghost count of the new plan. The state is then sized
        for them and `attach`ed."""
        start = wallclock.perf_counter()
        self.plan_radius = self.interaction_radius
        if self.decomposition is None or self._new_decomposition or needs_rebalance(
                self.comm, len(fields["position"]), self.threshold):
            self.rebalances += self.decomposition is not None
            self.decomposition = build_decomposition(self.comm, fields["position"], self.domain,
                                                     self._cell_size(fields["position"]), curve=self.curve)
            self._new_decomposition = False
        owned = migrate(self.comm, self.decomposition, fields)
        self.plan = build_halo_plan(self.comm, self.decomposition, owned["position"], self.halo_radius)
        self.rebuilds += 1
        self.timers["migration"] += wallclock.perf_counter() - start
        return owned, self.plan.ghost_count

    def _cell_size(self, positions: np.ndarray) -> float:
        """The decomposition's cell width: the halo radius, or a whole fraction of it (see
        CELLS_PER_PROCESS_AXIS)."""
        d = self.domain.dimension
        x = np.asarray(positions, dtype=np.float64).reshape(-1, d)
        lo = self.comm.allreduce(x.min(axis=0) if len(x) else np.full(d, np.inf), "min")
        hi = self.comm.allreduce(x.max(axis=0) if len(x) else np.full(d, -np.inf), "max")
        extent = max((self.domain.lengths[a] if self.domain.periodic[a] else float(hi[a] - lo[a])) for a in range(d))
        wanted = CELLS_PER_PROCESS_AXIS * self.comm.size ** (1.0 / d)
        radius = self.halo_radius
        divisions = int(np.clip(np.ceil(wanted * radius / extent), 1, MAX_CELL_DIVISIONS)) if extent > 0 else 1
        return radius / divisions

    def attach(self, state, owned: dict[str, np.ndarray]):
        """Put the owned particles of `distribute` into `state` (resized for them and the plan's ghosts)."""
        start = wallclock.perf_counter()
        state.set_counts(len(owned["position"]), self.plan.ghost_count)
        for name, values in owned.items():
            state.set_field(name, values)
        if self._reference is None or self._reference.shape[0] < state.capacity:
            self._reference = wp.empty(state.capacity, dtype=state.position.dtype, device=self.device)
        if state.owned_count:
            wp.copy(self._reference, state.position, count=state.owned_count)
        self.timers["migration"] += wallclock.perf_counter() - start

    def rebuild(self, state, names=None):
        """Migrate the owned particles (with `names`, default the persistent and RK2 start fields) and
        re-plan the halo."""
        names = self.migrated if names is None else tuple(names)
        fields = {name: state.get_field(name) for name in names}
        owned, _ = self.distribute(fields)
        self.attach(state, owned)

    def request_rebuild(self, new_decomposition: bool = False):
        """Rebuild at the next evaluation (the particles are not where the plan thinks: a restored or
        loaded state); with a new decomposition if asked (another number of processes wrote it)."""
        self._force_rebuild = True
        self._new_decomposition = self._new_decomposition or new_decomposition

    def moved_beyond_skin(self, state) -> bool:
        """Whether some particle of any process moved more than skin / 2 since the last rebuild."""
        start = wallclock.perf_counter()
        self._displacement.zero_()
        if state.owned_count:
            wp.launch(self._kernel, dim=state.owned_count,
                      inputs=[state.position, self._reference, self._box_length], outputs=[self._displacement],
                      device=self.device)
        local = float(self._displacement.numpy()[0])
        moved = float(self.comm.allreduce(local, "max")) > (0.5 * self.skin) ** 2
        self.timers["reduction"] += wallclock.perf_counter() - start
        return moved

    # --- the solver's hooks ------------------------------------------------------------------------
    def begin(self, state):
        """Start of an evaluation: rebuild if the plan no longer covers every pair within the radius."""
        rebuild = self._force_rebuild or self.interaction_radius != self.plan_radius
        if not rebuild:
            rebuild = self.moved_beyond_skin(state)
        if rebuild:
            self._force_rebuild = False
            self.rebuild(state)

    def before_sweep(self, sweep: str, state):
        names = self.exchange_names.get(sweep, ())
        if not names:
            return
        start = wallclock.perf_counter()
        arrays = state.arrays()
        exchanger = self._exchangers.get(sweep)
        if exchanger is None:
            exchanger = self._exchangers[sweep] = HaloExchanger(self.comm, arrays, names, self.device,
                                                                staged=self.staged)
        exchanger.exchange(self.plan, arrays)
        self.timers["exchange"] += wallclock.perf_counter() - start

    def reduce_time_step(self, candidate: wp.array):
        """The integrator's hook: the dt candidate becomes the minimum over all processes."""
        start = wallclock.perf_counter()
        local = float(candidate.numpy()[0])
        smallest = float(self.comm.allreduce(local, "min"))
        if smallest != local:
            candidate.fill_(smallest)
        self.timers["reduction"] += wallclock.perf_counter() - start

    # --- reductions and gathers ----------------------------------------------------------------------
    def allreduce(self, value, op: str = "sum"):
        start = wallclock.perf_counter()
        out = self.comm.allreduce(value, op)
        self.timers["reduction"] += wallclock.perf_counter() - start
        return out

    def gather_by_id(self, values: np.ndarray, ids: np.ndarray, total: int) -> np.ndarray:
        """Every process's owned `values`, placed by particle id (on every process)."""
        all_values = self.comm.allgatherv(np.ascontiguousarray(values))
        all_ids = self.comm.allgatherv(np.ascontiguousarray(ids))
        if len(all_ids) != total or len(np.unique(all_ids)) != total:
            raise RuntimeError(f"the processes own {len(all_ids)} particles ({len(np.unique(all_ids))} distinct ids) "
                               f"of {total}: a particle was lost or duplicated")
        out = np.empty((total,) + all_values.shape[1:], dtype=all_values.dtype)
        out[all_ids] = all_values
        return out

    # --- checkpoints --------------------------------------------------------------------------------
    def state_dict(self, state) -> tuple[dict[str, np.ndarray], dict]:
        """What a continuation on as many processes needs to take the same steps bit for bit: this
        process's plan and reference positions (arrays), and the decomposition (the same everywhere)."""
        plan = self.plan
        arrays = {"parallel/reference": self._reference.numpy()[: state.owned_count].copy(),
                  "parallel/peers": plan.peers, "parallel/send_counts": plan.send_counts,
                  "parallel/recv_counts": plan.recv_counts, "parallel/send_index": plan.send_index}
        grid = self.decomposition.grid
        scalars = {"plan_radius": self.plan_radius, "rebuilds": self.rebuilds, "curve": self.decomposition.curve,
                   "splitters": self.decomposition.splitters.tolist(), "loads": self.decomposition.loads.tolist(),
                   "grid": {"lower": list(grid.lower), "width": list(grid.width), "counts": list(grid.counts),
                            "periodic": list(grid.periodic), "bits": grid.bits}}
        return arrays, scalars

    def load_state_dict(self, state, arrays: dict, scalars: dict):
        """Put back `state_dict()` after the state's owned particles were restored in the same order
        (the same number of processes, each its own piece); the ghost slots fill at the next exchanges."""
        g = scalars["grid"]
        grid = CellGrid(tuple(g["lower"]), tuple(g["width"]), tuple(g["counts"]), tuple(map(bool, g["periodic"])),
                        int(g["bits"]))
        self.decomposition = Decomposition(grid, np.asarray(scalars["splitters"], dtype=np.int64), scalars["curve"],
                                           np.asarray(scalars["loads"], dtype=np.int64))
        self.plan = HaloPlan(self.comm.rank, float(scalars["plan_radius"]) * (1.0 + self.skin_factor),
                             state.owned_count, *(np.asarray(arrays[f"parallel/{k}"], dtype=np.int64)
                                                  for k in ("peers", "send_counts", "recv_counts", "send_index")))
        self.plan_radius = float(scalars["plan_radius"])
        self.rebuilds = int(scalars["rebuilds"])
        state.set_counts(state.owned_count, self.plan.ghost_count)
        if self._reference is None or self._reference.shape[0] < state.capacity:
            self._reference = wp.empty(state.capacity, dtype=state.position.dtype, device=self.device)
        reference = np.asarray(arrays["parallel/reference"])
        if state.owned_count:
            wp.copy(self._reference, wp.array(reference, dtype=self._reference.dtype, device="cpu"),
                    count=state.owned_count)
        self._force_rebuild = False
        self._new_decomposition = False

    def counts(self, state) -> list[tuple[int, int]]:
        """(owned, ghosts) of every process."""
        return [tuple(c) for c in self.comm.allgather((state.owned_count, state.ghost_count))]
