"""The statistics log of a run, ``<run>/statistics.csv``: one row of conserved totals and extremes at a
finer cadence than the snapshots (Phantom's ``.ev`` file, SWIFT's ``statistics.txt``).

Columns, in this order (those in brackets only where the run has them)::

    time, step, dt                 simulated time, steps from t = 0, the last step taken (0 at t = 0)
    mass, momentum_x[, _y, _z]     sum m, sum m v
    kinetic_energy, thermal_energy[, potential_energy], total_energy
                                   as totals.csv (warp_sph.diagnostics.conserved_totals)
    [budget_momentum_x ..., budget_energy]
                                   what boundaries and external fields put in since t = 0
                                   (warp_sph.budget.ConservationBudget.expected; runs with frozen
                                   particles or uniform gravity): total minus budget is what is conserved
    max_speed, min_density, max_density
                                   max |v|, min and max rho over the particles

Rows come from the host checks between batches (warp_sph.schedules), never from inside a step: one at
t = 0, one at the first host check at or past each multiple of output.log_interval (and every
output.log_every_steps steps), one at each snapshot (its totals are those of totals.csv) and one at the
end. Each row is appended, flushed and fsynced as it is written (a crashed run keeps its rows); a
resumed run cuts the rows after its checkpoint and continues the file (warp_sph.checkpoint).

A row reads the totals (one reduction) and the extremes (one more); where a step left the density
stale (leapfrog with viscosity, RK2) it first evaluates the forces at the current positions, as a
snapshot does, without changing the trajectory (integrators.refresh_derived_fields).
"""

# No `from __future__ import annotations`: Warp reads the kernel's annotations, closure types included.
import functools

import numpy as np
import warp as wp

from ..precision import scalar_type, vector_type


@functools.cache
def _extremes_kernel(dimension: int, precision: str):
    scalar = scalar_type(precision)
    vec = vector_type(dimension, precision)

    @wp.kernel(module="unique", enable_backward=False)
    def reduce_extremes(velocity: wp.array(dtype=vec), density: wp.array(dtype=scalar),
                        out: wp.array(dtype=wp.float64)):
        # out: max |v|, -min rho, max rho (a max of the negative: one atomic kind)
        i = wp.tid()
        speed2 = wp.float64(0.0)
        for axis in range(wp.static(dimension)):
            speed2 += wp.float64(velocity[i][axis]) * wp.float64(velocity[i][axis])
        rho = wp.float64(density[i])
        wp.atomic_max(out, 0, wp.sqrt(speed2))
        wp.atomic_max(out, 1, -rho)
        wp.atomic_max(out, 2, rho)

    return reduce_extremes


def extremes(sim) -> dict[str, float]:
    """max_speed, min_density, max_density of the whole run (collective on several processes); the
    density must be current (Simulation.totals() makes it so)."""
    state = sim.state
    out = wp.full(3, -np.inf, dtype=wp.float64, device=state.device)
    if state.particle_count:
        wp.launch(_extremes_kernel(state.layout.dimension, state.layout.precision), dim=state.particle_count,
                  inputs=[state.velocity, state.density], outputs=[out], device=state.device)
    values = out.numpy()
    if sim.parallel is not None:
        values = sim.allreduce(np.asarray(values, dtype=np.float64), "max")
    return {"max_speed": float(values[0]), "min_density": float(-values[1]), "max_density": float(values[2])}


def statistics_row(sim, budget, totals: dict | None = None) -> dict[str, float]:
    """One row of statistics.csv at the current host check (see the module docstring); `totals`:
    sim.totals() of this state, if the caller has them (a snapshot's, so the two files agree)."""
    row = {"time": sim.time, "step": sim.step_count, "dt": sim.dt, **(totals if totals is not None else sim.totals())}
    if budget.active:
        row.update({f"budget_{k}" if k.startswith("momentum") else "budget_energy": v
                    for k, v in budget.expected().items()})
    row.update(extremes(sim))
    return row
