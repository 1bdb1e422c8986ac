"""Time integration: leapfrog kick-drift-kick (symplectic; the default without viscosity) and
second-order Runge-Kutta (midpoint; the default with viscosity), with a CFL time step chosen on the
device.

Leapfrog (KDK), one force evaluation per step:
    v += a dt/2;  A += dA/dt dt/2;  x += v dt;  [new a, dA/dt];  v += a dt/2;  A += dA/dt dt/2
RK2 (midpoint), two evaluations per step, y = (x, v, A):
    k1 = f(y0);  y_half = y0 + dt/2 k1;  k2 = f(y_half);  y1 = y0 + dt k2

Time step: dt = C_cfl * min_i h_i / v_sig,i (Monaghan 1997), or a fixed dt; in both cases clipped so
that the step lands exactly on the next stop time (output or end). The clock (t, dt, stop time)
lives in a float64 device array: the host never reads it inside a step, only between batches.

It reads the `[integrator]` and `[time]` tables (run_tables.py).
"""

import functools
import math
import warnings

import numpy as np
import warp as wp

from .precision import scalar_type, vector_type
from .run_tables import INTEGRATORS, TimeConfig
from .space import space_functions
from .state import ParticleState

# clock layout (float64): time, dt of the current step, stop time, 1.0 when this step lands on it,
# and the last non-zero dt (steps launched after the stop time is reached have dt = 0)
TIME, DT, STOP, LANDS, LAST_DT = 0, 1, 2, 3, 4


@functools.cache
def _time_step_kernels(precision: str):
    scalar = scalar_type(precision)

    @wp.kernel(module="unique", enable_backward=False)
    def reduce_cfl_time_step(
        smoothing_length: wp.array(dtype=scalar),
        signal_velocity: wp.array(dtype=scalar),
        cfl: wp.float64,
        candidate: wp.array(dtype=wp.float64),
    ):
        i = wp.tid()
        v_sig = wp.float64(signal_velocity[i])
        if v_sig > wp.float64(0.0):
            wp.atomic_min(candidate, 0, cfl * wp.float64(smoothing_length[i]) / v_sig)

    @wp.kernel(module="unique", enable_backward=False)
    def choose_time_step(
        candidate: wp.array(dtype=wp.float64), fixed_dt: wp.float64, max_dt: wp.float64,
        clock: wp.array(dtype=wp.float64),
    ):
        dt = fixed_dt
        if dt <= wp.float64(0.0):
            dt = wp.min(candidate[0], max_dt)
        remaining = clock[STOP] - clock[TIME]
        # No CFL constraint at all (cold gas, nothing approaching): free particles move exactly,
        # so step to the stop time; without one the host reports the missing constraint.
        if dt >= wp.float64(1.0e299):
            if remaining < wp.float64(1.0e299):
                dt = remaining
            else:
                dt = wp.float64(0.0)
        lands = wp.float64(0.0)
        if dt >= remaining:
            dt = wp.max(remaining, wp.float64(0.0))
            lands = wp.float64(1.0)
        clock[DT] = dt
        clock[LANDS] = lands
        candidate[0] = wp.float64(1.0e300)

    @wp.kernel(module="unique", enable_backward=False)
    def advance_clock(clock: wp.array(dtype=wp.float64), steps: wp.array(dtype=wp.int64)):
        if clock[DT] > wp.float64(0.0):
            steps[0] = steps[0] + wp.int64(1)
            clock[LAST_DT] = clock[DT]
        if clock[LANDS] > wp.float64(0.0):
            clock[TIME] = clock[STOP]
        else:
            clock[TIME] = clock[TIME] + clock[DT]

    return reduce_cfl_time_step, choose_time_step, advance_clock


@functools.cache
def _update_kernels(spec, has_entropy_rate: bool):
    """Kick/drift and RK2 stage kernels for a PhysicsSpec. A time-dependent viscosity alpha and the
    conductivity switch's alpha_u are integrated like the entropy and kept within their ranges."""
    scalar = scalar_type(spec.precision)
    has_alpha = spec.viscosity is not None and spec.viscosity.time_dependent_alpha
    has_alpha_u = spec.conductivity is not None and spec.conductivity.switched
    # Cullen-Dehnen: alpha jumps up to the sweep's alpha_local, then decays; the step keeps the
    # acceleration its trigger reads next (so an extra evaluation, e.g. for output, changes nothing).
    cullen_dehnen = spec.viscosity is not None and spec.viscosity.cullen_dehnen

    @wp.func
    def advanced(value: scalar, rate: scalar, step: scalar, lo: scalar, hi: scalar):
        """A switch's value after `step` of its rate, kept within [lo, hi]."""
        return wp.clamp(value + rate * step, lo, hi)

    @wp.func
    def raised(alpha: scalar, alpha_local: scalar):
        if wp.static(cullen_dehnen):
            return wp.max(alpha, alpha_local)
        return alpha
    vec = vector_type(spec.dimension, spec.precision)
    _, wrap = space_functions(spec.dimension, spec.precision, spec.periodic)
    frozen_particles = spec.frozen_particles
    half = scalar(0.5)

    @wp.kernel(module="unique", enable_backward=False)
    def kick_drift(
        clock: wp.array(dtype=wp.float64), box_lower: vec, box_length: vec,
        acceleration: wp.array(dtype=vec), entropy_rate: wp.array(dtype=scalar), frozen: wp.array(dtype=wp.int32),
        position: wp.array(dtype=vec), velocity: wp.array(dtype=vec), entropy: wp.array(dtype=scalar),
        alpha_rate: wp.array(dtype=scalar), alpha: wp.array(dtype=scalar), alpha_min: scalar, alpha_max: scalar,
        alpha_local: wp.array(dtype=scalar), previous_acceleration: wp.array(dtype=vec),
        alpha_u_rate: wp.array(dtype=scalar), alpha_u: wp.array(dtype=scalar), alpha_u_min: scalar,
        alpha_u_max: scalar,
    ):
        i = wp.tid()
        dt = scalar(clock[DT])
        moving = True
        if wp.static(frozen_particles):
            moving = frozen[i] == 0
        v = velocity[i]
        if wp.static(cullen_dehnen):
            previous_acceleration[i] = acceleration[i]
        if moving:
            v = v + acceleration[i] * (half * dt)
            velocity[i] = v
            if wp.static(has_entropy_rate):
                entropy[i] = entropy[i] + entropy_rate[i] * (half * dt)
            if wp.static(has_alpha):
                alpha[i] = advanced(raised(alpha[i], alpha_local[i]), alpha_rate[i], half * dt, alpha_min, alpha_max)
            if wp.static(has_alpha_u):
                alpha_u[i] = advanced(alpha_u[i], alpha_u_rate[i], half * dt, alpha_u_min, alpha_u_max)
        position[i] = wrap(position[i] + v * dt, box_lower, box_length)

    @wp.kernel(module="unique", enable_backward=False)
    def kick(
        clock: wp.array(dtype=wp.float64),
        acceleration: wp.array(dtype=vec), entropy_rate: wp.array(dtype=scalar), frozen: wp.array(dtype=wp.int32),
        velocity: wp.array(dtype=vec), entropy: wp.array(dtype=scalar),
        alpha_rate: wp.array(dtype=scalar), alpha: wp.array(dtype=scalar), alpha_min: scalar, alpha_max: scalar,
        alpha_local: wp.array(dtype=scalar), previous_acceleration: wp.array(dtype=vec),
        alpha_u_rate: wp.array(dtype=scalar), alpha_u: wp.array(dtype=scalar), alpha_u_min: scalar,
        alpha_u_max: scalar,
    ):
        i = wp.tid()
        dt = scalar(clock[DT])
        moving = True
        if wp.static(frozen_particles):
            moving = frozen[i] == 0
        if moving:
            velocity[i] = velocity[i] + acceleration[i] * (half * dt)
            if wp.static(has_entropy_rate):
                entropy[i] = entropy[i] + entropy_rate[i] * (half * dt)
            if wp.static(has_alpha):
                alpha[i] = advanced(raised(alpha[i], alpha_local[i]), alpha_rate[i], half * dt, alpha_min, alpha_max)
            if wp.static(has_alpha_u):
                alpha_u[i] = advanced(alpha_u[i], alpha_u_rate[i], half * dt, alpha_u_min, alpha_u_max)

    @wp.kernel(module="unique", enable_backward=False)
    def rk2_predict(
        clock: wp.array(dtype=wp.float64), box_lower: vec, box_length: vec,
        acceleration: wp.array(dtype=vec), entropy_rate: wp.array(dtype=scalar), frozen: wp.array(dtype=wp.int32),
        position: wp.array(dtype=vec), velocity: wp.array(dtype=vec), entropy: wp.array(dtype=scalar),
        start_position: wp.array(dtype=vec), start_velocity: wp.array(dtype=vec), start_entropy: wp.array(dtype=scalar),
        alpha_rate: wp.array(dtype=scalar), alpha: wp.array(dtype=scalar), alpha_min: scalar, alpha_max: scalar,
        alpha_local: wp.array(dtype=scalar), previous_acceleration: wp.array(dtype=vec),
        alpha_u_rate: wp.array(dtype=scalar), alpha_u: wp.array(dtype=scalar), alpha_u_min: scalar,
        alpha_u_max: scalar, start_alpha: wp.array(dtype=scalar), start_alpha_u: wp.array(dtype=scalar),
    ):
        i = wp.tid()
        dt = scalar(clock[DT])
        x = position[i]
        v = velocity[i]
        start_position[i] = x
        start_velocity[i] = v
        start_entropy[i] = entropy[i]
        if wp.static(has_alpha):
            start_alpha[i] = raised(alpha[i], alpha_local[i])
        if wp.static(has_alpha_u):
            start_alpha_u[i] = alpha_u[i]
        if wp.static(cullen_dehnen):
            previous_acceleration[i] = acceleration[i]
        moving = True
        if wp.static(frozen_particles):
            moving = frozen[i] == 0
        position[i] = wrap(x + v * (half * dt), box_lower, box_length)
        if moving:
            velocity[i] = v + acceleration[i] * (half * dt)
            if wp.static(has_entropy_rate):
                entropy[i] = entropy[i] + entropy_rate[i] * (half * dt)
            if wp.static(has_alpha):
                alpha[i] = advanced(raised(alpha[i], alpha_local[i]), alpha_rate[i], half * dt, alpha_min, alpha_max)
            if wp.static(has_alpha_u):
                alpha_u[i] = advanced(alpha_u[i], alpha_u_rate[i], half * dt, alpha_u_min, alpha_u_max)

    @wp.kernel(module="unique", enable_backward=False)
    def rk2_correct(
        clock: wp.array(dtype=wp.float64), box_lower: vec, box_length: vec,
        acceleration: wp.array(dtype=vec), entropy_rate: wp.array(dtype=scalar), frozen: wp.array(dtype=wp.int32),
        position: wp.array(dtype=vec), velocity: wp.array(dtype=vec), entropy: wp.array(dtype=scalar),
        start_position: wp.array(dtype=vec), start_velocity: wp.array(dtype=vec), start_entropy: wp.array(dtype=scalar),
        alpha_rate: wp.array(dtype=scalar), alpha: wp.array(dtype=scalar), alpha_min: scalar, alpha_max: scalar,
        alpha_local: wp.array(dtype=scalar), previous_acceleration: wp.array(dtype=vec),
        alpha_u_rate: wp.array(dtype=scalar), alpha_u: wp.array(dtype=scalar), alpha_u_min: scalar,
        alpha_u_max: scalar, start_alpha: wp.array(dtype=scalar), start_alpha_u: wp.array(dtype=scalar),
    ):
        i = wp.tid()
        dt = scalar(clock[DT])
        moving = True
        if wp.static(frozen_particles):
            moving = frozen[i] == 0
        v_mid = velocity[i]
        position[i] = wrap(start_position[i] + v_mid * dt, box_lower, box_length)
        if moving:
            velocity[i] = start_velocity[i] + acceleration[i] * dt
            if wp.static(has_entropy_rate):
                entropy[i] = start_entropy[i] + entropy_rate[i] * dt
            if wp.static(has_alpha):
                alpha[i] = advanced(raised(start_alpha[i], alpha_local[i]), alpha_rate[i], dt, alpha_min, alpha_max)
            if wp.static(has_alpha_u):
                alpha_u[i] = advanced(start_alpha_u[i], alpha_u_rate[i], dt, alpha_u_min, alpha_u_max)

    return kick_drift, kick, rk2_predict, rk2_correct


class Integrator:
    """Advances a ParticleState with one HydroSolver; `scheme` is "leapfrog" or "rk2".

    `time` is the [time] table (cfl, dt); a time-dependent viscosity alpha is clamped to the
    viscosity parameters' [alpha_min, alpha].
    """

    def __init__(self, scheme: str, solver, state: ParticleState, time: TimeConfig, sort_interval: int = 0,
                 use_graph: bool = False):
        if scheme not in INTEGRATORS:
            raise ValueError(f"integrator {scheme!r}: must be one of {', '.join(INTEGRATORS)}")
        if scheme == "rk2" and state.start_position is None:
            raise ValueError("rk2 needs a state allocated with rk2=True")
        self.scheme = scheme
        self.solver = solver
        self.state = state
        self.time = time
        self.sort_interval = int(sort_interval)
        self.device = state.device
        spec = solver.spec
        vec = vector_type(spec.dimension, spec.precision)
        self.box_lower = vec(*solver.domain.lower)
        self.box_length = vec(*solver.domain.lengths)
        self._reduce_dt, self._choose_dt, self._advance = _time_step_kernels(spec.precision)
        self._kick_drift, self._kick, self._predict, self._correct = _update_kernels(
            spec, state.entropy_rate is not None
        )
        scalar = scalar_type(spec.precision)
        viscosity = solver.params.viscosity
        self._alpha_range = [scalar(viscosity.alpha_min), scalar(viscosity.alpha)]
        conductivity = solver.params.conductivity
        self._alpha_u_range = [scalar(conductivity.alpha_min), scalar(conductivity.alpha)]
        self.reduce_time_step = None
        """On several processes: makes the dt candidate (a float64 device array) the minimum over all
        of them, between the local reduction and the choice of dt (None in one process)."""
        self.clock = wp.zeros(5, dtype=wp.float64, device=self.device)
        self.steps = wp.zeros(1, dtype=wp.int64, device=self.device)
        self.dt_candidate = wp.full(1, 1.0e300, dtype=wp.float64, device=self.device)
        self._sort_scratch = {}
        self._launched_steps = 0
        self._derived_current = False
        self.kick_inputs_pending = False
        """Leapfrog after a step: the next kick reads this step's accelerations and rates, which an
        evaluation for output must not replace (refresh_derived_fields)."""
        # Graph replay of whole steps: one graph per launch sequence (see _launch). Launch
        # arguments are captured by value, so the graphs belong to one grid generation and one
        # state generation, and are dropped when the solver resizes its grid (new ids and
        # parameters) or the state reallocates its arrays.
        self.use_graph = bool(use_graph)
        self._graphs = {}
        self._launched_once = set()
        self._graph_generation = None
        self.graph_replays = 0

    @property
    def derived_fields_current(self) -> bool:
        """Density, pressure, forces and rates match the state. Setting it (False) from outside
        says the state itself changed: the next evaluation's results are the kick's inputs."""
        return self._derived_current

    @derived_fields_current.setter
    def derived_fields_current(self, value: bool):
        self._derived_current = bool(value)
        self.kick_inputs_pending = False

    def invalidate_after_regrid(self):
        """The neighbour grid changed between steps: derived fields are stale, the kick's inputs are not."""
        self._derived_current = False

    @property
    def _alpha_args(self) -> list:
        # Looked up at each launch: the state's arrays are replaced when it grows.
        return ([self.state.alpha_rate, self.state.alpha] + self._alpha_range
                + [self.state.alpha_local, self.state.previous_acceleration]
                + [self.state.conduction_alpha_rate, self.state.conduction_alpha] + self._alpha_u_range)

    def set_clock(self, time: float, stop: float):
        self.clock.assign(np.array([time, 0.0, stop, 0.0, 0.0], dtype=np.float64))

    def set_stop(self, stop: float):
        self.clock[STOP : STOP + 1].fill_(stop)

    def initialize(self):
        """Sort, then compute density, forces and signal velocities of the initial state."""
        if self.sort_interval > 0:
            self.solver.sort_particles(self.state, self._sort_scratch)
        self.solver.evaluate(self.state)
        viscosity = self.solver.spec.viscosity
        if viscosity is not None and viscosity.cullen_dehnen:
            # Its trigger reads the acceleration a step keeps (previous_acceleration): a second
            # evaluation gives the switch a real d(div v)/dt at t = 0 (alpha starts at alpha_min). A
            # resumed run overwrites all of this with the checkpoint.
            wp.copy(self.state.previous_acceleration, self.state.acceleration)
            self.solver.evaluate(self.state)
        self.derived_fields_current = True

    def _choose_time_step(self):
        s = self.state
        fixed = self.time.dt if self.time.dt is not None else 0.0
        if fixed <= 0.0:
            wp.launch(self._reduce_dt, dim=s.particle_count,
                      inputs=[s.smoothing_length, s.signal_velocity, float(self.time.cfl)],
                      outputs=[self.dt_candidate], device=self.device)
            if self.solver.gravity is not None:
                # dt <= C sqrt(eps / |a_i|), combined with the CFL candidate on the device.
                self.solver.gravity.reduce_time_step(s, self.dt_candidate)
            if self.reduce_time_step is not None:
                self.reduce_time_step(self.dt_candidate)
        # No cap on dt beyond the CFL and fixed ones: the kernel's max_dt stays infinite.
        wp.launch(self._choose_dt, dim=1, inputs=[self.dt_candidate, float(fixed), math.inf],
                  outputs=[self.clock], device=self.device)

    def _sort_due(self) -> bool:
        return self.sort_interval > 0 and self._launched_steps % self.sort_interval == 0

    def step(self):
        """Launch one step (no host synchronisation)."""
        s = self.state
        self._launched_steps += 1
        sort = self._sort_due()
        if self.scheme == "leapfrog":
            variant = ("leapfrog", sort, False)
            # Density and pressure were computed at the new positions with the pre-kick entropy;
            # entropy changes only through viscosity, so they are current unless it is enabled.
            current_after = s.entropy_rate is None
        else:
            variant = ("rk2", sort, sort or not self.derived_fields_current)
            current_after = False
        self._launch(variant)
        self._derived_current = current_after
        self.kick_inputs_pending = self.scheme == "leapfrog" and not current_after

    def _launch(self, variant):
        if not self.use_graph:
            self._launch_step(*variant)
            return
        generation = (self.solver.grid_generation, self.state.generation)
        if self._graph_generation != generation:
            self._graphs.clear()
            self._launched_once.clear()
            self._graph_generation = generation
        graph = self._graphs.get(variant)
        if graph is not None:
            wp.capture_launch(graph)
            self.graph_replays += 1
            return
        if variant not in self._launched_once:
            # The first launch of a sequence runs eagerly: it loads (compiles) the kernels' modules,
            # which must not happen inside a capture.
            self._launched_once.add(variant)
            self._launch_step(*variant)
            return
        try:
            with wp.ScopedCapture(device=self.device, force_module_load=False) as capture:
                self._launch_step(*variant)
        except Exception as exc:  # a launch Warp cannot capture: keep stepping eagerly
            warnings.warn(f"graph capture failed ({type(exc).__name__}: {exc}); stepping without graphs",
                          RuntimeWarning, stacklevel=3)
            self.use_graph = False
            self._graphs.clear()
            self._launch_step(*variant)
            return
        self._graphs[variant] = capture.graph
        wp.capture_launch(capture.graph)
        self.graph_replays += 1

    def _launch_step(self, scheme: str, sort: bool, evaluate_first: bool):
        s = self.state
        if scheme == "leapfrog":
            self._choose_time_step()
            wp.launch(self._kick_drift, dim=s.particle_count,
                      inputs=[self.clock, self.box_lower, self.box_length, s.acceleration, s.entropy_rate, s.frozen],
                      outputs=[s.position, s.velocity, s.entropy] + self._alpha_args, device=self.device)
            if sort:
                self.solver.sort_particles(s, self._sort_scratch)
            self.solver.evaluate(s)
            wp.launch(self._kick, dim=s.particle_count,
                      inputs=[self.clock, s.acceleration, s.entropy_rate, s.frozen],
                      outputs=[s.velocity, s.entropy] + self._alpha_args, device=self.device)
        else:
            if sort:
                self.solver.sort_particles(s, self._sort_scratch)
            if evaluate_first:
                self.solver.evaluate(s)
            self._choose_time_step()

            def rk2_arguments():
                # After an evaluation, on several processes, the particles may have migrated (other
                # counts) into reallocated arrays: look them up again.
                start = ([s.start_position, s.start_velocity, s.start_entropy] + self._alpha_args
                         + [s.start_alpha, s.start_conduction_alpha])
                inputs = [self.clock, self.box_lower, self.box_length, s.acceleration, s.entropy_rate, s.frozen]
                return inputs, [s.position, s.velocity, s.entropy] + start

            inputs, outputs = rk2_arguments()
            wp.launch(self._predict, dim=s.particle_count, inputs=inputs, outputs=outputs, device=self.device)
            self.solver.evaluate(s)
            inputs, outputs = rk2_arguments()
            wp.launch(self._correct, dim=s.particle_count, inputs=inputs, outputs=outputs, device=self.device)
        wp.launch(self._advance, dim=1, inputs=[self.clock, self.steps], device=self.device)

    def refresh_derived_fields(self):
        """Make density, pressure and sound speed match the state (for output and checks).

        Leapfrog's next kick reads the accelerations and rates of the evaluation inside the last step
        (at the drifted positions, before the closing kick), and the adaptive-h solve starts from the
        last h: an evaluation for output would replace both, so that where a run writes output would
        change its trajectory (and a resume from a checkpoint between snapshots would not be bit for
        bit). In one process they are put back after it; on several, migration may reorder the
        particles in the evaluation, and they are not (round-off differences).
        """
        if not self.derived_fields_current:
            keep = []
            if self.kick_inputs_pending and self.solver.halo is None:
                names = ("smoothing_length", "acceleration", "entropy_rate", "alpha_rate", "alpha_local",
                         "conduction_alpha_rate", "signal_velocity")
                keep = [(array, wp.clone(array)) for array in (getattr(self.state, n, None) for n in names)
                        if array is not None]
            self.solver.evaluate(self.state)
            for array, copy in keep:
                wp.copy(array, copy)
            self._derived_current = True
