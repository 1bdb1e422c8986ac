"""The gravity dispatcher: the one module that knows both solvers (direct.py and tree.py).

The PhysicsSpec's gravity key picks the generated kernels (external field kind, self-gravity on/off,
softening kind, method); method = "tree" compiles nothing of the direct sum and method = "direct"
nothing of the tree.
"""

import warp as wp

from .direct import gravity_block_kernel, gravity_kernel
from ..terms import struct_value
from .shared import TERM, GravityConfig, GravitySpec, gravity_key, gravity_time_step_kernel
from .tree import TreeGravity


class GravitySolver:
    """Holds the runtime parameters and launches the gravity sweep and its time-step reduction.

    method = "tree" builds a `TreeGravity` (its kernels and arrays, sized for `particle_count`);
    the direct kernel is then never generated, and with method = "direct" nothing of the tree is.
    """

    def __init__(self, params, values: dict, key: GravitySpec, dimension: int, precision: str, device,
                 particle_count: int):
        """params: the gravity parameter struct of the run (PhysicsParameters.gravity); values: the
        same parameters as host values (physics/spec.py RunPlan.parameter_values)."""
        self.values = values
        self.key = key
        self.device = device
        self.dimension = dimension
        self.precision = precision
        self.params = params
        self.tree = None
        self._kernel = None
        if key.self_gravity and key.method == "tree":
            self.tree = TreeGravity(dimension, precision, particle_count, device, key.softening_kind, key.external,
                                    values["opening_angle"], values["softening"])
        else:
            self._kernel = gravity_kernel(dimension, precision, key.external, key.self_gravity, key.softening_kind)
        self._time_step = gravity_time_step_kernel(precision, dimension)

    @classmethod
    def from_table(cls, table: GravityConfig, dimension: int, precision: str, device, particle_count: int):
        """A solver of its own, outside a run (tests, benchmarks): the parameters from `table`."""
        struct_type = TERM.parameters_type(dimension, precision)
        params = struct_type()
        values = TERM.parameter_values(table)
        for name, value in values.items():
            setattr(params, name, struct_value(struct_type.vars[name].type, value))
        return cls(params, values, gravity_key(table), dimension, precision, device, particle_count)

    def apply(self, state) -> None:
        """Add the gravitational acceleration to `state.acceleration` and store the potentials."""
        if self.tree is not None:
            self.tree.apply(self.params, state)
            return
        wp.launch(self._kernel, dim=state.particle_count,
                  inputs=[self.params, state.particle_count, state.position, state.mass],
                  outputs=[state.acceleration, state.gravity_potential, state.gravity_energy], device=self.device)

    def apply_block(self, state, source_position, source_mass, offset: int) -> None:
        """Several processes: the self-gravity of this process's owned particles, sources offset ...
        offset + owned - 1 of `source_position` / `source_mass` (every process's particles, in process
        order), from all the sources; and the external field. Same kernels as `apply` otherwise."""
        count = state.particle_count
        if count == 0:
            return
        outputs = [state.acceleration, state.gravity_potential, state.gravity_energy]
        if self.tree is not None:
            self.tree.apply_block(self.params, source_position, source_mass, offset, count, *outputs)
            return
        kernel = gravity_block_kernel(self.dimension, self.precision, self.key.external, self.key.softening_kind)
        wp.launch(kernel, dim=count, inputs=[self.params, int(offset), int(source_position.shape[0]), source_position,
                                            source_mass], outputs=outputs, device=self.device)

    def reduce_time_step(self, state, candidate) -> None:
        wp.launch(self._time_step, dim=state.particle_count,
                  inputs=[state.acceleration, float(self.values["softening"]), float(self.values["dt_factor"])],
                  outputs=[candidate], device=self.device)
