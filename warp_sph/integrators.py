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
from dataclasses import dataclass

import numpy as np
import warp as wp

from .precision import scalar_type, vector_type
from .run_tables import INTEGRATORS, TimeConfig
from .space import space_functions
from .state import Field, ParticleState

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


@dataclass(frozen=True)
class Evolution:
    """What a run's steps do besides moving the particles, read from the state's Field declarations:
    the fields advanced with their rates (Field.integrated), the fields copied at the start of a step
    (Field.kept_from) and the RK2 start copies of fields that are not integrated."""

    integrated: tuple[tuple[Field, bool], ...]
    """Each integrated field, and whether its `raised_to` field is allocated."""
    kept: tuple[Field, ...]
    copied_at_start: tuple[str, ...]
    """RK2: fields copied to start_<name> that are neither moved nor integrated."""

    @classmethod
    def of(cls, layout) -> "Evolution":
        integrated = tuple((f, f.integrated.raised_to is not None and layout.has(f.integrated.raised_to))
                           for f in layout.fields if f.integrated is not None and layout.has(f.integrated.rate))
        names = {f.name for f, _ in integrated} | {"position", "velocity"}
        copied = tuple(f.name for f in layout.fields if f.rk2_start and f.name not in names
                       and layout.has(f"start_{f.name}"))
        return cls(integrated, tuple(f for f in layout.fields if f.kept_from is not None), copied)

    @property
    def flags(self) -> tuple[tuple[bool, bool], ...]:
        """(bounded, raised) of each integrated field: what the generated updates compile in."""
        return tuple((f.integrated.bounded, raised) for f, raised in self.integrated)


@functools.cache
def _integrated_arrays_type(precision: str):
    scalar = scalar_type(precision)

    @wp.struct
    class IntegratedArrays:
        """One integrated field's arrays and bounds (an array of these is what the updates loop over)."""

        value: wp.array(dtype=scalar)
        rate: wp.array(dtype=scalar)
        start: wp.array(dtype=scalar)
        raised_to: wp.array(dtype=scalar)
        lower: scalar
        upper: scalar

    return IntegratedArrays


@functools.cache
def _update_kernels(spec, flags: tuple[tuple[bool, bool], ...]):
    """Kick/drift and RK2 stage kernels for a PhysicsSpec and the integrated fields' `flags`
    (Evolution.flags); the fields' arrays come in an array of IntegratedArrays in the same order."""
    scalar = scalar_type(spec.precision)
    vec = vector_type(spec.dimension, spec.precision)
    arrays_type = _integrated_arrays_type(spec.precision)
    _, wrap = space_functions(spec.dimension, spec.precision, spec.periodic)
    frozen_particles = spec.frozen_particles
    half = scalar(0.5)

    # One wp.func per integrated field, chained: Warp hashes a function's closure constants and the
    # functions it calls, so each set of flags gets its own kernels (a wp.static loop over a tuple
    # of flags would be resolved only at code generation, after the kernel cache key is taken).
    def field_update(bounded: bool, raised: bool, from_start: bool):
        @wp.func
        def update(f: arrays_type, i: int, step: scalar):
            """value = (value, or its start copy, raised to its trigger) + rate step, within its bounds."""
            if wp.static(from_start):
                value = f.start[i]
            else:
                value = f.value[i]
            if wp.static(raised):
                value = wp.max(value, f.raised_to[i])
            value = value + f.rate[i] * step
            if wp.static(bounded):
                value = wp.clamp(value, f.lower, f.upper)
            f.value[i] = value

        return update

    def start_copy(raised: bool):
        @wp.func
        def keep(f: arrays_type, i: int, step: scalar):
            """RK2: start = value (raised to its trigger), the base of the corrector."""
            value = f.value[i]
            if wp.static(raised):
                value = wp.max(value, f.raised_to[i])
            f.start[i] = value

        return keep

    @wp.func
    def nothing(fields: wp.array(dtype=arrays_type), i: int, step: scalar):
        return

    def chain(functions):
        """A wp.func applying functions[k] to fields[k], k = 0, 1, ..."""
        rest = nothing
        for index in reversed(range(len(functions))):
            rest = link(functions[index], rest, index)
        return rest

    def link(first, rest, index: int):
        @wp.func
        def apply(fields: wp.array(dtype=arrays_type), i: int, step: scalar):
            first(fields[index], i, step)
            rest(fields, i, step)

        return apply

    advance = chain([field_update(b, r, False) for b, r in flags])
    advance_from_start = chain([field_update(b, r, True) for b, r in flags])
    keep_start_values = chain([start_copy(r) for _, r in flags])

    @wp.kernel(module="unique", enable_backward=False)
    def kick_drift(
        clock: wp.array(dtype=wp.float64), box_lower: vec, box_length: vec,
        acceleration: wp.array(dtype=vec), frozen: wp.array(dtype=wp.int32), fields: wp.array(dtype=arrays_type),
        position: wp.array(dtype=vec), velocity: wp.array(dtype=vec),
    ):
        i = wp.tid()
        dt = scalar(clock[DT])
        moving = True
        if wp.static(frozen_particles):
            moving = frozen[i] == 0
        v = velocity[i]
        if moving:
            v = v + acceleration[i] * (half * dt)
            velocity[i] = v
            advance(fields, i, half * dt)
        position[i] = wrap(position[i] + v * dt, box_lower, box_length)

    @wp.kernel(module="unique", enable_backward=False)
    def kick(
        clock: wp.array(dtype=wp.float64),
        acceleration: wp.array(dtype=vec), frozen: wp.array(dtype=wp.int32), fields: wp.array(dtype=arrays_type),
        velocity: wp.array(dtype=vec),
    ):
        i = wp.tid()
        dt = scalar(clock[DT])
        moving = True
        if wp.static(frozen_particles):
            moving = frozen[i] == 0
        if moving:
            velocity[i] = velocity[i] + acceleration[i] * (half * dt)
            advance(fields, i, half * dt)

    @wp.kernel(module="unique", enable_backward=False)
    def rk2_predict(
        clock: wp.array(dtype=wp.float64), box_lower: vec, box_length: vec,
        acceleration: wp.array(dtype=vec), frozen: wp.array(dtype=wp.int32), fields: wp.array(dtype=arrays_type),
        position: wp.array(dtype=vec), velocity: wp.array(dtype=vec),
        start_position: wp.array(dtype=vec), start_velocity: wp.array(dtype=vec),
    ):
        i = wp.tid()
        dt = scalar(clock[DT])
        x = position[i]
        v = velocity[i]
        start_position[i] = x
        start_velocity[i] = v
        keep_start_values(fields, i, dt)
        moving = True
        if wp.static(frozen_particles):
            moving = frozen[i] == 0
        position[i] = wrap(x + v * (half * dt), box_lower, box_length)
        if moving:
            velocity[i] = v + acceleration[i] * (half * dt)
            advance(fields, i, half * dt)

    @wp.kernel(module="unique", enable_backward=False)
    def rk2_correct(
        clock: wp.array(dtype=wp.float64), box_lower: vec, box_length: vec,
        acceleration: wp.array(dtype=vec), frozen: wp.array(dtype=wp.int32), fields: wp.array(dtype=arrays_type),
        position: wp.array(dtype=vec), velocity: wp.array(dtype=vec),
        start_position: wp.array(dtype=vec), start_velocity: wp.array(dtype=vec),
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
            advance_from_start(fields, i, dt)

    return kick_drift, kick, rk2_predict, rk2_correct


class Integrator:
    """Advances a ParticleState with one HydroSolver; `scheme` is "leapfrog" or "rk2".

    `time` is the [time] table (cfl, dt). Besides moving the particles, a step advances the fields
    that the state's Field declarations mark as integrated (with their rates, within their bounds)
    and copies the kept ones: the integrator names no term.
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
        self.evolution = Evolution.of(state.layout)
        self._kick_drift, self._kick, self._predict, self._correct = _update_kernels(spec, self.evolution.flags)
        self._integrated_arrays = None
        self._integrated_key = None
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

    def _integrated(self) -> wp.array:
        """The integrated fields' arrays and bounds as the update kernels read them, rebuilt when the
        state's arrays are replaced (it grows, or particles migrate between the RK2 stages)."""
        s = self.state
        arrays = [(getattr(s, f.name), getattr(s, f.integrated.rate), getattr(s, f"start_{f.name}", None),
                   getattr(s, f.integrated.raised_to) if raised else None) for f, raised in self.evolution.integrated]
        key = tuple(None if a is None else a.ptr for group in arrays for a in group)
        if key != self._integrated_key:
            struct_type = _integrated_arrays_type(self.solver.spec.precision)
            scalar = scalar_type(self.solver.spec.precision)
            records = []
            for (f, _), (value, rate, start, raised_to) in zip(self.evolution.integrated, arrays):
                record = struct_type()
                record.value, record.rate = value, rate
                if start is not None:
                    record.start = start
                if raised_to is not None:
                    record.raised_to = raised_to
                if f.integrated.bounded:
                    record.lower = scalar(self._parameter(f.integrated.lower))
                    record.upper = scalar(self._parameter(f.integrated.upper))
                records.append(record)
            self._integrated_arrays = wp.array(records, dtype=struct_type, device=self.device)
            self._integrated_key = key
        return self._integrated_arrays

    def _parameter(self, path: str):
        return functools.reduce(getattr, path.split("."), self.solver.params)

    def _keep_fields(self):
        """Copy the kept fields (Field.kept_from) at the start of a step."""
        for f in self.evolution.kept:
            wp.copy(getattr(self.state, f.name), getattr(self.state, f.kept_from), count=self.state.particle_count)

    def set_clock(self, time: float, stop: float):
        self.clock.assign(np.array([time, 0.0, stop, 0.0, 0.0], dtype=np.float64))

    def set_stop(self, stop: float):
        self.clock[STOP : STOP + 1].fill_(stop)

    def initialize(self):
        """Sort, then compute density, forces and signal velocities of the initial state."""
        if self.sort_interval > 0:
            self.solver.sort_particles(self.state, self._sort_scratch)
        self.solver.evaluate(self.state)
        if self.evolution.kept:
            # A kept field's reader (a switch's time derivative: Cullen-Dehnen's d(div v)/dt reads the
            # acceleration of the step before) gets a real value at t = 0 from a second evaluation.
            # A resumed run overwrites all of this with the checkpoint.
            self._keep_fields()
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
            self._keep_fields()
            wp.launch(self._kick_drift, dim=s.particle_count,
                      inputs=[self.clock, self.box_lower, self.box_length, s.acceleration, s.frozen,
                              self._integrated()],
                      outputs=[s.position, s.velocity], device=self.device)
            if sort:
                self.solver.sort_particles(s, self._sort_scratch)
            self.solver.evaluate(s)
            wp.launch(self._kick, dim=s.particle_count,
                      inputs=[self.clock, s.acceleration, s.frozen, self._integrated()],
                      outputs=[s.velocity], device=self.device)
        else:
            if sort:
                self.solver.sort_particles(s, self._sort_scratch)
            if evaluate_first:
                self.solver.evaluate(s)
            self._choose_time_step()

            def rk2_arguments():
                # After an evaluation, on several processes, the particles may have migrated (other
                # counts) into reallocated arrays: look them up again.
                inputs = [self.clock, self.box_lower, self.box_length, s.acceleration, s.frozen, self._integrated()]
                return inputs, [s.position, s.velocity, s.start_position, s.start_velocity]

            self._keep_fields()
            for name in self.evolution.copied_at_start:
                wp.copy(getattr(s, f"start_{name}"), getattr(s, name), count=s.particle_count)
            inputs, outputs = rk2_arguments()
            wp.launch(self._predict, dim=s.particle_count, inputs=inputs, outputs=outputs, device=self.device)
            self.solver.evaluate(s)
            inputs, outputs = rk2_arguments()
            wp.launch(self._correct, dim=s.particle_count, inputs=inputs, outputs=outputs, device=self.device)
        wp.launch(self._advance, dim=1, inputs=[self.clock, self.steps], device=self.device)

    def _kick_inputs(self) -> list[str]:
        """What the next leapfrog kick reads of the last evaluation: the accelerations, the rates and
        triggers of the integrated fields, the signal velocities (dt) and h (the next h solve's start)."""
        names = ["smoothing_length", "acceleration", "signal_velocity"]
        for f, raised in self.evolution.integrated:
            names += [f.integrated.rate] + ([f.integrated.raised_to] if raised else [])
        return names

    def refresh_derived_fields(self):
        """Make density, pressure and sound speed match the state (for output and checks).

        Leapfrog's next kick reads the accelerations and rates of the evaluation inside the last step
        (at the drifted positions, before the closing kick), and the adaptive-h solve starts from the
        last h: an evaluation for output would replace both, so that where a run writes output would
        change its trajectory (and a resume from a checkpoint between snapshots would not be bit for
        bit). They are put back after it, also on several processes unless that evaluation migrated
        particles (then the run goes on from it: round-off differences to one process).
        """
        if not self.derived_fields_current:
            keep = []
            if self.kick_inputs_pending:
                keep = [(name, wp.clone(getattr(self.state, name))) for name in self._kick_inputs()]
            rebuilds = self._rebuilds()
            self.solver.evaluate(self.state)
            # On several processes the evaluation may have migrated particles (a rebuild): then the
            # copies no longer match the slots, and the run goes on from the new evaluation.
            if self._rebuilds() == rebuilds:
                for name, copy in keep:
                    wp.copy(getattr(self.state, name), copy)
            self._derived_current = True

    def _rebuilds(self) -> int:
        """Migrations of the parallel layer so far (0 in one process)."""
        return getattr(self.solver.halo, "rebuilds", 0)
