"""The physics of a run: the enabled terms, compiled into two neighbour sweeps.

Sweep 1 (`density.py`): density by summation, then the equation of state.
Sweep 2 (`forces.py`): pressure force, artificial viscosity and its entropy generation, and the
signal velocity for the time step.
Each sweep is generated from a `PhysicsSpec` (all compile-time choices), so a term that a scene does
not enable is not in the generated code.
"""

from .spec import PhysicsSpec, physics_parameters_type
from .solver import HydroSolver

__all__ = ["HydroSolver", "PhysicsSpec", "physics_parameters_type"]
