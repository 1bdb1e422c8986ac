"""HydroSolver: owns the neighbour grid and the generated sweeps, and evaluates the time derivatives."""

import functools

import warp as wp

from ..neighbors import NeighborGrid
from ..precision import scalar_type, vector_type
from ..smoothing import get_smoothing_kernel
from ..space import Domain
from ..state import PERSISTENT_FIELDS, ParticleState
from .density import density_kernel
from .forces import force_kernel
from .spec import PhysicsSpec, physics_parameters_type


class HydroSolver:
    """Density, pressure, accelerations, entropy rates and signal velocities of a ParticleState."""

    def __init__(
        self,
        spec: PhysicsSpec,
        domain: Domain,
        gamma: float,
        max_smoothing_length: float,
        particle_count: int,
        device,
        viscosity_alpha: float = 0.0,
        viscosity_beta: float = 0.0,
        viscosity_epsilon: float = 0.01,
    ):
        self.spec = spec
        self.domain = domain
        self.device = device
        smoothing = get_smoothing_kernel(spec.smoothing_kernel)
        self.interaction_radius = smoothing.support * max_smoothing_length
        self.grid = NeighborGrid(domain, self.interaction_radius, spec.precision, particle_count, device)
        params_type = physics_parameters_type(spec.dimension, spec.precision)
        vec = vector_type(spec.dimension, spec.precision)
        scalar = scalar_type(spec.precision)
        params = params_type()
        params.gamma = scalar(gamma)
        params.viscosity_alpha = scalar(viscosity_alpha)
        params.viscosity_beta = scalar(viscosity_beta)
        params.viscosity_epsilon = scalar(viscosity_epsilon)
        params.box_lower = vec(*domain.lower)
        params.box_length = vec(*domain.lengths)
        params.grid_lower = self.grid.grid_lower
        params.grid_scale = self.grid.grid_scale
        params.query_radius = scalar(self.grid.query_radius)
        self.params = params
        self._density = density_kernel(spec)
        self._forces = force_kernel(spec)
        self._gather = {}

    def update_neighbors(self, state: ParticleState):
        self.grid.build(state.position)

    def compute_density(self, state: ParticleState):
        wp.launch(
            self._density,
            dim=state.particle_count,
            inputs=[self.grid.id, self.params, state.position, state.mass, state.smoothing_length, state.entropy],
            outputs=[state.density, state.pressure, state.sound_speed],
            device=self.device,
        )

    def compute_forces(self, state: ParticleState):
        wp.launch(
            self._forces,
            dim=state.particle_count,
            inputs=[
                self.grid.id,
                self.params,
                state.position,
                state.velocity,
                state.mass,
                state.smoothing_length,
                state.density,
                state.pressure,
                state.sound_speed,
            ],
            outputs=[state.acceleration, state.signal_velocity, state.entropy_rate],
            device=self.device,
        )

    def evaluate(self, state: ParticleState):
        """Rebuild the grid from the current positions and run both sweeps."""
        self.update_neighbors(state)
        self.compute_density(state)
        self.compute_forces(state)

    def sort_particles(self, state: ParticleState, scratch: dict):
        """Reorder the persistent arrays into hash-grid cell order (memory locality of the sweeps).

        Uses the grid built from the current positions; rebuilds it afterwards so that point ids are
        again (nearly) the identity. `scratch` maps dtype -> a spare array, reused between sorts.
        """
        self.update_neighbors(state)
        for name in PERSISTENT_FIELDS:
            array = getattr(state, name)
            if array is None:
                continue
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
        self.update_neighbors(state)


@functools.cache
def _gather_kernel(dtype):
    @wp.kernel(module="unique", enable_backward=False)
    def gather_in_cell_order(grid: wp.uint64, source: wp.array(dtype=dtype), target: wp.array(dtype=dtype)):
        tid = wp.tid()
        target[tid] = source[wp.hash_grid_point_id(grid, tid)]

    return gather_in_cell_order
