"""On-device diagnostics: conserved totals and the non-finite-state guard.

Totals (reduced in float64 whatever the precision):
    M = sum m_i,  P = sum m_i v_i,  E_kin = sum m_i |v_i|^2 / 2,
    E_th = sum m_i u_i with u_i = A_i rho_i^(gamma-1) / (gamma - 1),
    E_pot = sum m_i (phi_self,i / 2 + phi_ext,i) with gravity (added to the total energy).
The guard flags the lowest index of a particle with a NaN or Inf in position, velocity, entropy,
density or pressure, or a non-positive density; the host reads one integer.
"""

import functools

import numpy as np
import warp as wp

from .precision import scalar_type, vector_type
from .state import ParticleState

NO_BAD_PARTICLE = 2**31 - 1


@functools.cache
def _kernels(dimension: int, precision: str):
    scalar = scalar_type(precision)
    vec = vector_type(dimension, precision)

    @wp.kernel(module="unique", enable_backward=False)
    def accumulate_totals(
        gamma: wp.float64, mass: wp.array(dtype=scalar), velocity: wp.array(dtype=vec),
        entropy: wp.array(dtype=scalar), density: wp.array(dtype=scalar), totals: wp.array(dtype=wp.float64),
    ):
        i = wp.tid()
        m = wp.float64(mass[i])
        v = velocity[i]
        speed2 = wp.float64(0.0)
        for axis in range(wp.static(dimension)):
            component = wp.float64(v[axis])
            wp.atomic_add(totals, 1 + axis, m * component)
            speed2 += component * component
        u = wp.float64(entropy[i]) * wp.pow(wp.float64(density[i]), gamma - wp.float64(1.0)) / (gamma - wp.float64(1.0))
        wp.atomic_add(totals, 0, m)
        wp.atomic_add(totals, 4, wp.float64(0.5) * m * speed2)
        wp.atomic_add(totals, 5, m * u)

    @wp.kernel(module="unique", enable_backward=False)
    def find_bad_particle(
        position: wp.array(dtype=vec), velocity: wp.array(dtype=vec), entropy: wp.array(dtype=scalar),
        density: wp.array(dtype=scalar), pressure: wp.array(dtype=scalar), first_bad: wp.array(dtype=wp.int32),
    ):
        i = wp.tid()
        ok = wp.isfinite(entropy[i]) and wp.isfinite(density[i]) and wp.isfinite(pressure[i])
        ok = ok and density[i] > scalar(0.0)
        for axis in range(wp.static(dimension)):
            ok = ok and wp.isfinite(position[i][axis]) and wp.isfinite(velocity[i][axis])
        if not ok:
            wp.atomic_min(first_bad, 0, i)

    @wp.kernel(module="unique", enable_backward=False)
    def accumulate_potential_energy(mass: wp.array(dtype=scalar), energy: wp.array(dtype=scalar),
                                    totals: wp.array(dtype=wp.float64)):
        i = wp.tid()
        wp.atomic_add(totals, 0, wp.float64(mass[i]) * wp.float64(energy[i]))

    _kernels_potential[(dimension, precision)] = accumulate_potential_energy
    return accumulate_totals, find_bad_particle


_kernels_potential = {}


def conserved_totals(state: ParticleState, gamma: float) -> dict[str, float]:
    """mass, momentum_x/y/z, kinetic, thermal and total energy (density must be current)."""
    accumulate, _ = _kernels(state.layout.dimension, state.layout.precision)
    totals = wp.zeros(6, dtype=wp.float64, device=state.device)
    wp.launch(accumulate, dim=state.particle_count,
              inputs=[float(gamma), state.mass, state.velocity, state.entropy, state.density],
              outputs=[totals], device=state.device)
    t = totals.numpy()
    out = {"mass": float(t[0])}
    for axis, name in enumerate("xyz"[: state.layout.dimension]):
        out[f"momentum_{name}"] = float(t[1 + axis])
    out["kinetic_energy"] = float(t[4])
    out["thermal_energy"] = float(t[5])
    out["total_energy"] = float(t[4] + t[5])
    energy = getattr(state, "gravity_energy", None)
    if energy is not None:
        # Gravity: E_pot = sum_i m_i (phi_self,i / 2 + phi_ext,i) (current with the forces).
        potential = wp.zeros(1, dtype=wp.float64, device=state.device)
        wp.launch(_kernels_potential[(state.layout.dimension, state.layout.precision)], dim=state.particle_count,
                  inputs=[state.mass, energy], outputs=[potential], device=state.device)
        out["potential_energy"] = float(potential.numpy()[0])
        out["total_energy"] += out["potential_energy"]
    return out


def first_bad_particle(state: ParticleState) -> int | None:
    """Index of the first particle with a non-finite field or non-positive density, or None."""
    _, find = _kernels(state.layout.dimension, state.layout.precision)
    flag = wp.full(1, NO_BAD_PARTICLE, dtype=wp.int32, device=state.device)
    wp.launch(find, dim=state.particle_count,
              inputs=[state.position, state.velocity, state.entropy, state.density, state.pressure],
              outputs=[flag], device=state.device)
    index = int(flag.numpy()[0])
    return None if index == NO_BAD_PARTICLE else index


def describe_particle(state: ParticleState, index: int) -> str:
    fields = ("particle_id", "position", "velocity", "mass", "entropy", "smoothing_length", "density", "pressure")
    parts = []
    for name in fields:
        value = getattr(state, name)[index : index + 1].numpy()[0]
        parts.append(f"{name}={np.array2string(np.asarray(value), precision=6)}")
    return ", ".join(parts)
