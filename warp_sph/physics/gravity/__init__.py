"""Gravity: a uniform field, a fixed point mass and self-gravity (direct summation or a Barnes-Hut tree).

Compiled only when `[physics.gravity]` is present; one thread per particle adds, after the hydro
force sweep, the external field and the self-gravity (open boundaries only: no Ewald summation).

    shared.py   the [physics.gravity] table, its compile key and fields, the parameters, the softened
                pair function, external fields and the time step (used by both solvers)
    direct.py   exact O(N^2) summation (method = "direct", the reference)
    tree.py     Barnes-Hut octree/quadtree rebuilt on the device at every evaluation (method = "tree")
    solver.py   the dispatcher, the only module that imports both solvers
"""

from .shared import DEFAULT_OPENING_ANGLE, EXTERNAL_FIELDS, GRAVITY_METHODS, SOFTENING_KINDS, GravityConfig, GravitySpec
from .solver import GravitySolver

__all__ = ["DEFAULT_OPENING_ANGLE", "EXTERNAL_FIELDS", "GRAVITY_METHODS", "GravityConfig", "GravitySolver",
           "GravitySpec", "SOFTENING_KINDS"]
