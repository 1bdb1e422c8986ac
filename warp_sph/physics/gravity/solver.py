"""The gravity dispatcher: the one module that knows both solvers (direct.py and tree.py).

The PhysicsSpec keys the generated kernels (external field kind, self-gravity on/off, softening kind,
method); method = "tree" compiles nothing of the direct sum and method = "direct" nothing of the tree.
"""

import warp as wp

from ...precision import scalar_type, vector_type
from .direct import gravity_kernel
from .shared import GravityOptions, gravity_parameters_type, gravity_time_step_kernel
from .tree import TreeGravity


class GravitySolver:
    """Holds the runtime parameters and launches the gravity sweep and its time-step reduction.

    method = "tree" builds a `TreeGravity` (its kernels and arrays, sized for `particle_count`);
    the direct kernel is then never generated, and with method = "direct" nothing of the tree is.
    """

    def __init__(self, options: GravityOptions, dimension: int, precision: str, periodic, device,
                 particle_count: int | None = None):
        options.validate(dimension, periodic)
        self.options = options
        self.device = device
        self.dimension = dimension
        scalar = scalar_type(precision)
        vec = vector_type(dimension, precision)
        params = gravity_parameters_type(dimension, precision)()
        params.G = scalar(options.G)
        params.softening = scalar(options.softening)
        params.g = vec(*options.g) if options.external == "uniform" else vec()
        params.point_mass = scalar(options.point_mass)
        params.point_position = vec(*options.point_position) if options.external == "point_mass" else vec()
        self.params = params
        self.tree = None
        self._kernel = None
        if options.self_gravity and options.method == "tree":
            if particle_count is None:
                raise ValueError("GravitySolver: method = 'tree' needs the particle count (its arrays' capacity)")
            self.tree = TreeGravity(dimension, precision, particle_count, device, options.softening_kind,
                                    options.external, options.opening_angle, options.softening)
        else:
            self._kernel = gravity_kernel(dimension, precision, options.external, bool(options.self_gravity),
                                          options.softening_kind)
        self._time_step = gravity_time_step_kernel(precision, dimension)

    def apply(self, state) -> None:
        """Add the gravitational acceleration to `state.acceleration` and store the potentials."""
        if self.tree is not None:
            self.tree.apply(self.params, state)
            return
        wp.launch(self._kernel, dim=state.particle_count,
                  inputs=[self.params, state.particle_count, state.position, state.mass],
                  outputs=[state.acceleration, state.gravity_potential, state.gravity_energy], device=self.device)

    def reduce_time_step(self, state, candidate) -> None:
        wp.launch(self._time_step, dim=state.particle_count,
                  inputs=[state.acceleration, float(self.options.softening), float(self.options.dt_factor)],
                  outputs=[candidate], device=self.device)
