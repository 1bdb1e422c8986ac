"""The conservation budget: what boundaries and external fields put into a run, so that the summary
reports the change of the totals that is an error, not physical work.

Pair forces (pressure, viscosity, self-gravity) are antisymmetric, so they sum to zero over all
particles, and the SPH energy equation makes sum_i m_i (v_i . a_i,pair + du_i/dt) = 0. What is left
is what acts from outside the moving gas:

    dP/dt = M g - sum_frozen m_i a_i                   (uniform external field g; frozen particles
                                                        feel a_i but keep their velocity)
    dE/dt = - sum_frozen m_i v_i . a_i                  (E = kinetic + thermal + potential energy)

A frozen particle i (shock-tube buffers, stratified walls) is pushed by the gas with m_i a_i but is
never kicked, so the reaction is missing from the momentum, and the power m_i v_i . a_i is missing
from the energy when the buffer moves: a tube's end buffers push with (P_L - P_R) per unit area
(Sod: 0.9 t on momentum), moving buffers do work P u (Toro's test 5); walls at rest hold the gas up
against gravity and do no work. With uniform gravity and no walls dP/dt = M g; the external potential
is in the energy (diagnostics.conserved_totals).

The rates are reduced on the device at every host check (the accelerations are current there) and
integrated over time with the trapezoidal rule; the budget is stored in checkpoints, so a resumed run
continues it. The residual, change minus budget, is normalised by the momentum scale
sum_i m_i (|v_i| + c_i) (the momentum of the flow if every particle moved at its signal speed: non-zero
for gas at rest) and the energy scale E_kin + E_th (+ |E_pot| with self-gravity; the external potential
has an arbitrary zero), both at t = 0 (a collapse deepens |E_pot|: a scale taken at the end would
dilute the error the collapse made).

Tolerances (RESIDUAL_TOLERANCE): mass never changes (particle masses are constant): any relative
change above round-off is a bug. Momentum is conserved to round-off by the antisymmetric pairs: 1e-6
of the scale is ~100 times the float32 round-off of the shipped configs (measured: 1e-8 in float32,
1e-14 in float64); where a boundary push varies between host checks (walls ringing with sound waves)
the budget's own uncertainty, half the difference of its left and right Riemann sums, is added.
Energy is conserved only to the time integration's error (dt^2 on smooth flows): the tolerance is
1e-3 of the energy scale, over the run and between two snapshots. Measured on the shipped configs at
small resolution (residual of the total energy over the run): Sod 2e-6, Toro 1-5 at most 2e-4 (test
2, moving buffers; 3e-5 in test 5 once the buffers' work of 326 is accounted for), Gresho 2e-7,
Kelvin-Helmholtz 4e-7, Noh 6e-5, Sedov 3D 2e-4, the atmosphere and Rayleigh-Taylor 5e-8, the
polytrope 1.5e-6, the Evrard collapse 5e-4 to t = 1 (0.7 % through its bounce to t = 3 at N = 4185,
which the warning then reports); the Sedov 2D point explosion gains 6e-3 in its first interval at
time.cfl = 0.25 and 4e-5 at 0.1: its unresolved start is what the warning is for.
"""


import functools
import math

import numpy as np
import warp as wp

from .precision import scalar_type, vector_type

RESIDUAL_TOLERANCE = {"mass": 1e-12, "momentum": 1e-6, "energy": 1e-3}
"""Largest |residual| / scale that counts as conserved (see the module docstring)."""


@functools.cache
def _frozen_kernel(dimension: int, precision: str):
    scalar = scalar_type(precision)
    vec = vector_type(dimension, precision)

    @wp.kernel(module="unique", enable_backward=False)
    def reduce_frozen_push(
        mass: wp.array(dtype=scalar), velocity: wp.array(dtype=vec), acceleration: wp.array(dtype=vec),
        frozen: wp.array(dtype=wp.int32), out: wp.array(dtype=wp.float64),
    ):
        i = wp.tid()
        if frozen[i] == 0:
            return
        m = wp.float64(mass[i])
        power = wp.float64(0.0)
        for axis in range(wp.static(dimension)):
            a = wp.float64(acceleration[i][axis])
            wp.atomic_add(out, axis, m * a)
            power += m * a * wp.float64(velocity[i][axis])
        wp.atomic_add(out, wp.static(dimension), power)

    return reduce_frozen_push


@functools.cache
def _scale_kernel(dimension: int, precision: str):
    scalar = scalar_type(precision)
    vec = vector_type(dimension, precision)

    @wp.kernel(module="unique", enable_backward=False)
    def reduce_momentum_scale(mass: wp.array(dtype=scalar), velocity: wp.array(dtype=vec),
                              sound_speed: wp.array(dtype=scalar), out: wp.array(dtype=wp.float64)):
        i = wp.tid()
        speed2 = wp.float64(0.0)
        for axis in range(wp.static(dimension)):
            speed2 += wp.float64(velocity[i][axis]) * wp.float64(velocity[i][axis])
        wp.atomic_add(out, 0, wp.float64(mass[i]) * (wp.sqrt(speed2) + wp.float64(sound_speed[i])))

    return reduce_momentum_scale


def momentum_scale(sim) -> float:
    """sum_i m_i (|v_i| + c_i), reduced on the device (sound speeds current)."""
    sim.refresh()
    state = sim.state
    out = wp.zeros(1, dtype=wp.float64, device=state.device)
    wp.launch(_scale_kernel(state.layout.dimension, state.layout.precision), dim=state.particle_count,
              inputs=[state.mass, state.velocity, state.sound_speed], outputs=[out], device=state.device)
    return float(_allreduce(sim, float(out.numpy()[0])))


def _allreduce(sim, value):
    """The sum over the processes of a run (the value itself in one process)."""
    reduce = getattr(sim, "allreduce", None)
    return value if reduce is None else reduce(value, "sum")


def energy_scale(totals: dict, self_gravity: bool) -> float:
    scale = totals.get("kinetic_energy", 0.0) + totals.get("thermal_energy", 0.0)
    if self_gravity:
        scale += abs(totals.get("potential_energy", 0.0))
    return scale


class ConservationBudget:
    """Integrates the external momentum and energy input of a run over its host checks."""

    def __init__(self, sim):
        self.dimension = sim.dimension
        self.axes = "xyz"[: self.dimension]
        gravity = sim.config.physics.gravity
        self.uniform_g = None
        if gravity is not None and gravity.external == "uniform":
            self.uniform_g = np.asarray(gravity.g, dtype=np.float64)
        self.point_mass = gravity is not None and gravity.external == "point_mass"
        self.self_gravity = gravity is not None and gravity.self_gravity
        self.has_frozen = sim.layout.has("frozen")
        masses = sim.get("mass", order="memory").astype(np.float64)
        self.total_mass = float(_allreduce(sim, float(masses.sum())))
        self.impulse = np.zeros(self.dimension)
        self.work = 0.0
        self.impulse_uncertainty = np.zeros(self.dimension)
        self.work_uncertainty = 0.0
        """Half the difference of the left and right Riemann sums: what the trapezoid cannot resolve of a
        rate that changes between host checks (a wall push that rings with sound waves)."""
        self._last = None
        """(time, momentum rate, power) at the last host check."""

    @property
    def active(self) -> bool:
        return self.has_frozen or self.uniform_g is not None

    def rates(self, sim) -> tuple[np.ndarray, float]:
        """(dP/dt, dE/dt) from outside the moving gas at the current state."""
        force = np.zeros(self.dimension)
        power = 0.0
        if self.uniform_g is not None:
            force += self.total_mass * self.uniform_g
        if self.has_frozen:
            sim.refresh()
            state = sim.state
            out = wp.zeros(self.dimension + 1, dtype=wp.float64, device=state.device)
            wp.launch(_frozen_kernel(self.dimension, state.layout.precision), dim=state.particle_count,
                      inputs=[state.mass, state.velocity, state.acceleration, state.frozen], outputs=[out],
                      device=state.device)
            values = _allreduce(sim, out.numpy())
            force -= values[: self.dimension]
            power -= float(values[self.dimension])
        return force, power

    def sample(self, sim) -> None:
        """At a host check: add the trapezoid since the last one."""
        if not self.active:
            return
        force, power = self.rates(sim)
        if self._last is not None:
            t0, f0, p0 = self._last
            span = sim.time - t0
            if span > 0.0:
                self.impulse += 0.5 * (f0 + force) * span
                self.work += 0.5 * (p0 + power) * span
                self.impulse_uncertainty += 0.5 * np.abs(force - f0) * span
                self.work_uncertainty += 0.5 * abs(power - p0) * span
        self._last = (sim.time, force, power)

    def expected(self) -> dict[str, float]:
        """The change of each total that the budget accounts for (momentum_<axis>, total_energy)."""
        out = {f"momentum_{a}": float(self.impulse[k]) for k, a in enumerate(self.axes)}
        out["total_energy"] = float(self.work)
        return out

    def uncertainty(self) -> dict[str, float]:
        """How far the budget of each total may be off (absolute; see impulse_uncertainty)."""
        out = {f"momentum_{a}": float(self.impulse_uncertainty[k]) for k, a in enumerate(self.axes)}
        out["total_energy"] = float(self.work_uncertainty)
        return out

    def describe(self) -> str:
        """What the budget holds, for the summary."""
        parts = []
        if self.has_frozen:
            parts.append("the push and work of the frozen particles")
        if self.uniform_g is not None:
            parts.append("uniform gravity M g t")
        return " and ".join(parts)

    def state_dict(self) -> dict:
        last = None if self._last is None else [self._last[0], list(map(float, self._last[1])), self._last[2]]
        return {"impulse": list(map(float, self.impulse)), "work": float(self.work),
                "impulse_uncertainty": list(map(float, self.impulse_uncertainty)),
                "work_uncertainty": float(self.work_uncertainty), "last": last}

    def load_state_dict(self, data: dict | None) -> None:
        if not data:
            return
        self.impulse = np.asarray(data["impulse"], dtype=np.float64)
        self.work = float(data["work"])
        self.impulse_uncertainty = np.asarray(data.get("impulse_uncertainty", np.zeros(self.dimension)),
                                              dtype=np.float64)
        self.work_uncertainty = float(data.get("work_uncertainty", 0.0))
        last = data.get("last")
        self._last = None if last is None else (float(last[0]), np.asarray(last[1], dtype=np.float64),
                                                float(last[2]))


def residuals(initial: dict, final: dict, expected: dict, scales: dict) -> dict[str, float]:
    """(change - budget) / scale of mass, momentum_<axis> and total_energy."""
    if not initial or not final:
        return {}
    out = {"mass": (final["mass"] - initial["mass"]) / initial["mass"] if initial["mass"] else 0.0}
    for key in initial:
        if key.startswith("momentum_"):
            out[key] = (final[key] - initial[key] - expected.get(key, 0.0)) / (scales["momentum"] or 1.0)
    change = final["total_energy"] - initial["total_energy"] - expected.get("total_energy", 0.0)
    out["total_energy"] = change / (scales["energy"] or 1.0)
    return out


def violations(residual: dict, point_mass: bool = False, uncertainty: dict | None = None,
               scales: dict | None = None) -> list[tuple[str, float, float]]:
    """(quantity, residual, tolerance) of what is not conserved: |residual| beyond RESIDUAL_TOLERANCE plus
    the budget's own uncertainty (ConservationBudget.uncertainty over the scale). An external point
    mass exchanges momentum with the gas (not in the budget): its momentum is not judged."""
    out = []
    for key, value in residual.items():
        kind = "mass" if key == "mass" else "energy" if key == "total_energy" else "momentum"
        if kind == "momentum" and point_mass:
            continue
        tolerance = RESIDUAL_TOLERANCE[kind]
        if uncertainty and scales and kind != "mass":
            tolerance += uncertainty.get(key, 0.0) / (scales[kind] or 1.0)
        if not math.isfinite(value) or abs(value) > tolerance:
            out.append((key, float(value), tolerance))
    return out
