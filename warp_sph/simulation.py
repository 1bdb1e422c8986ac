"""Simulation: an Engine with a host clock, time stepping, the NaN guard and checkpoint state.

Build it from a config (`Simulation.from_config`) or from numpy arrays (`Simulation.from_arrays`),
then `step()`, `advance_to(t)` or `run(t_end, ...)`, and read fields back with `get(name)`.
Steps are launched in batches without host synchronisation; between batches the host reads the
clock (a few bytes) and runs the non-finite guard.

On several processes (`comm`, default `warp_sph.parallel.world()`: the processes an MPI launcher
started) every process holds its share of the particles (engine.py) and every check is
collective: the time step is the global minimum, the NaN guard and the collapse check raise the
same error on every process (naming the particle wherever it lives), the adaptive-h grid follows
the global largest h, totals are global sums and schedules follow rank 0's decisions. `get(name)`
gathers every particle on every process; `snapshot_fields()` gives this process's own.
"""

from __future__ import annotations

import math

import numpy as np
import warp as wp

from .config import load_config, load_tables
from .diagnostics import conserved_totals, describe_particle, first_bad_particle
from .engine import Engine
from .initial_conditions import Domain, InitialConditions
from .integrators import LAST_DT, TIME
from .parallel.comm import world
from .physics.conductivity import ConductivityConfig
from .physics.gravity import GravityConfig
from .physics.viscosity import ViscosityConfig
from .precision import numpy_dtype
from .scenes import build_scene
from .schedules import SNAPSHOT_FIELDS, next_stop, run_due
from .schema import to_dict


class NonFiniteStateError(RuntimeError):
    """A particle's state became NaN/Inf (or its density non-positive): the run cannot continue."""

    def __init__(self, message: str, step: int, time: float, particle_id: int):
        super().__init__(message)
        self.step = step
        self.time = time
        self.particle_id = particle_id


class TimeStepCollapseError(NonFiniteStateError):
    """The CFL time step fell by many orders of magnitude: the run is unstable (velocities running away)
    even though every value is still finite. Handled like a non-finite state (exit code 3)."""


COLLAPSE_FACTOR = 1e-10
"""A CFL time step this much smaller than the span being advanced counts as a collapse (10^10 steps)."""

LAST_GOOD_DROP = 1e3
"""A host check whose CFL time step fell by more than this factor since the previous one does not become
the last good state (restored on a failure). Flows change dt by far less between checks (at most
run.check_interval steps); a run blowing up divides it by ~10-20 every step (Sod at time.cfl = 4:
the state after 4 steps has max |v| 2e5 and P 9e7, its dt 1e-6 against 0.16 at t = 0)."""

RELEARN_CHECKS = 8
"""Host checks after which a smaller time step that did not fail is the flow's own (see LAST_GOOD_DROP)."""

ARRAY_OPTIONS = {
    "integrator": "integrator.scheme",
    "cfl": "time.cfl",
    "fixed_dt": "time.dt",
    "precision": "run.precision",
    "sort_interval": "run.sort_interval",
    "check_interval": "run.check_interval",
    "graph": "run.graph",
    "grid_cells_per_radius": "run.grid_cells_per_radius",
    "smoothing_kernel": "smoothing.kernel",
    "eta": "smoothing.eta",
    "formulation": "physics.formulation",
    "h_tolerance": "smoothing.tolerance",
    "h_iterations": "smoothing.max_iterations",
    "gradient": "smoothing.gradient",
}
"""Simulation.from_arrays keyword -> the config key it sets."""


def _table(value, table_type) -> dict:
    return to_dict(value) if isinstance(value, table_type) else dict(value)


class Simulation(Engine):
    """An SPH gas simulation on one Warp device."""

    def __init__(self, initial: InitialConditions, config, device=None, scene=None, keep_last_good: bool = False,
                 comm=None, distributed: bool | None = None):
        """config: validated tables (warp_sph.config.Config or Tables); device: None takes run.device.

        keep_last_good: keep a device copy of the state from the last passed NaN check (costs the
        memory of the persistent fields), so that a failed run can still write its last good state.
        comm: the processes of the run (default warp_sph.parallel.world()); every process passes the
        same initial conditions and config. distributed: see Engine."""
        super().__init__(initial, config, device, comm=world() if comm is None else comm, distributed=distributed)
        self.scene = scene
        self._time = 0.0
        self._dt = 0.0
        self._steps = 0
        self._last_good = None
        self._good_dts, self._suspect_checks = [], 0
        if keep_last_good:
            self._last_good = {name: wp.empty_like(getattr(self.state, name)) for name in self.layout.persistent_names}
            self._cfl_probe = wp.zeros(1, dtype=wp.float64, device=self.device)
        self.check_finite()
        if keep_last_good:
            self._good_dts = [self._cfl_time_step()]

    def allreduce(self, value, op: str = "sum"):
        """`value` reduced over the processes of the run (itself in one process)."""
        return value if self.parallel is None else self.parallel.allreduce(value, op)

    # --- construction -------------------------------------------------------------------------
    @classmethod
    def from_config(cls, config, overrides=(), device=None, precision=None, keep_last_good: bool = False,
                    comm=None, distributed: bool | None = None) -> Simulation:
        """From a TOML path, a config dict or a parsed `Config`; overrides are "dotted.key=value".
        comm: the processes of the run (default warp_sph.parallel.world()); distributed: see Engine."""
        parsed = load_config(config, overrides=overrides, device=device, precision=precision)
        scene = build_scene(parsed)
        return cls(scene.initial_conditions, parsed, scene=scene, keep_last_good=keep_last_good, comm=comm,
                   distributed=distributed)

    @classmethod
    def from_arrays(
        cls,
        positions,
        velocities,
        masses,
        entropies,
        smoothing_length,
        *,
        box_lower,
        box_upper,
        periodic,
        gamma: float = 5.0 / 3.0,
        viscosity: ViscosityConfig | dict | None = None,
        conductivity: ConductivityConfig | dict | float | None = None,
        gravity: GravityConfig | dict | None = None,
        adaptive_h: bool = False,
        frozen=None,
        device=None,
        comm=None,
        **options,
    ) -> Simulation:
        """From numpy arrays: positions/velocities (N, d), masses/entropies (N,), smoothing_length (N,) or scalar.

        `periodic` is one bool per axis. `viscosity`, `conductivity` (or its alpha) and `gravity` are
        the keys of their [physics.*] tables; `adaptive_h` solves h with the density; `options` are
        integrator, cfl, fixed_dt, precision, sort_interval, check_interval, graph,
        grid_cells_per_radius, smoothing_kernel, eta, h_tolerance, h_iterations, gradient. Everything is
        validated as a config file is (ConfigError names the config key). On several processes
        (`comm`) every process passes all the particles of the run.
        """
        unknown = sorted(set(options) - set(ARRAY_OPTIONS))
        if unknown:
            raise TypeError(f"Simulation.from_arrays() got unexpected keyword arguments {', '.join(unknown)}: "
                            f"choose from {', '.join(ARRAY_OPTIONS)}")
        data: dict = {"eos": {"gamma": gamma}, "smoothing": {"h_mode": "adaptive" if adaptive_h else "per_particle"},
                      "physics": {}}
        if viscosity is not None:
            data["physics"]["viscosity"] = _table(viscosity, ViscosityConfig)
        if conductivity is not None:
            is_alpha = isinstance(conductivity, (int, float)) and not isinstance(conductivity, bool)
            data["physics"]["conductivity"] = {"alpha": conductivity} if is_alpha else _table(conductivity,
                                                                                            ConductivityConfig)
        if gravity is not None:
            data["physics"]["gravity"] = _table(gravity, GravityConfig)
        for name, value in options.items():
            table, key = ARRAY_OPTIONS[name].split(".")
            data.setdefault(table, {})[key] = value
        config = load_tables(data)
        domain = Domain(tuple(map(float, box_lower)), tuple(map(float, box_upper)), tuple(map(bool, periodic)))
        initial = InitialConditions(positions, velocities, masses, entropies, smoothing_length, domain, frozen)
        return cls(initial, config, device=device, comm=comm)

    # --- clock --------------------------------------------------------------------------------
    @property
    def time(self) -> float:
        return self._time

    @property
    def dt(self) -> float:
        """The last (non-zero) time step taken (the one before an output time is shortened to land on it:
        time_step() is the step the run is taking)."""
        return self._dt

    def field_names(self) -> list[str]:
        """The names get() accepts in this run: every allocated state array (also those checkpoints
        leave out, such as gravity_potential) and internal_energy."""
        return [f.name for f in self.layout.fields] + ["internal_energy"]

    def get(self, name: str, order: str = "id") -> np.ndarray:
        """A field as numpy; order="id" sorts by particle_id (stable across reordering), "memory" as stored.
        A name this run does not hold is a KeyError listing the valid ones (and the nearest)."""
        names = self.field_names()
        if name not in names:
            import difflib

            near = difflib.get_close_matches(str(name), names, n=1)
            hint = f"did you mean {near[0]!r}? " if near else ""
            raise KeyError(f"get({name!r}): this run has no field {name!r}; {hint}valid names: {', '.join(names)}")
        return super().get(name, order)

    def time_step(self) -> float:
        """The time step the run is taking: time.dt when fixed, else the CFL step C min_i h_i / v_sig,i of
        the current state, before it is shortened to land on an output time (one reduction; on several
        processes a collective). inf when nothing constrains it."""
        if self.config.time.dt is not None:
            return float(self.config.time.dt)
        if getattr(self, "_cfl_probe", None) is None:
            self._cfl_probe = wp.zeros(1, dtype=wp.float64, device=self.device)
        with wp.ScopedDevice(self.device):
            self.refresh()
            dt = self.allreduce(self._cfl_time_step(), "min")
        return math.inf if dt >= 1.0e299 else dt

    @property
    def step_count(self) -> int:
        return self._steps

    def _read_clock(self):
        clock = self.integrator.clock.numpy()
        self._time = float(clock[TIME])
        self._dt = float(clock[LAST_DT])
        self._steps = int(self.integrator.steps.numpy()[0])

    # --- stepping -----------------------------------------------------------------------------
    def step(self, count: int = 1):
        """Take `count` steps with the configured dt policy (no stop time)."""
        steps_before = self._steps
        with wp.ScopedDevice(self.device):
            self.integrator.set_stop(math.inf)
            for _ in range(count):
                self.integrator.step()
            self._read_clock()
            if self.solver.adapt_grid(self.state):
                self.integrator.invalidate_after_regrid()
        self.check_finite()
        self._check_time_step(steps_before)

    def advance_to(self, t_stop: float, max_steps: int | None = None, callbacks=(), t_end: float | None = None) -> bool:
        """Step until time t_stop exactly (the last step is shortened). False if max_steps stopped it first.

        At every host check (after each batch: clock read, NaN guard, grid adaptation) the
        `callbacks` whose schedules are due run (warp_sph.schedules); the check that ends the run
        (t_end, default t_stop, or max_steps) also runs those that want the end.
        """
        if not t_stop >= self._time:
            raise ValueError(f"advance_to({t_stop!r}): the simulation is at t = {self._time!r} already; it "
                             f"cannot step back in time")
        batch = self.config.run.check_interval
        start_time = self._time
        t_end = t_stop if t_end is None else t_end
        with wp.ScopedDevice(self.device):
            self.integrator.set_stop(t_stop)
            while self._time < t_stop:
                if max_steps is not None and self._steps >= max_steps:
                    return False
                count = batch
                if self._dt > 0.0:
                    count = min(batch, max(1, math.ceil((t_stop - self._time) / self._dt)))
                if max_steps is not None:
                    count = min(count, max_steps - self._steps)
                steps_before = self._steps
                for _ in range(count):
                    self.integrator.step()
                self._read_clock()
                if self.integrator.scheme == "rk2":
                    # RK2 leaves the midpoint density: check the state at its own positions. The next
                    # step reuses this evaluation, so it costs nothing.
                    self.integrator.refresh_derived_fields()
                # The NaN guard: before the grid adapts, so that a NaN h is reported as what it is.
                # A state is remembered as the last good one only once the time step passed too.
                self.check_finite(remember=False)
                if self._time < t_stop:
                    self._check_collapse(t_stop - start_time)
                if self._time_step_healthy():
                    self._save_last_good()
                if self.solver.adapt_grid(self.state):
                    self.integrator.invalidate_after_regrid()
                if self._steps == steps_before and self._time < t_stop:
                    raise RuntimeError(f"time step collapsed to {self._dt:g} at t = {self._time:g}")
                final = self._time >= t_end or (max_steps is not None and self._steps >= max_steps)
                run_due(callbacks, self, final=final, agree=None if self.parallel is None else self._agree)
        return True

    def _agree(self, decisions: list) -> list:
        """Several processes: rank 0's decisions (wall-clock schedules differ between processes)."""
        return self.comm.bcast(list(decisions), root=0)

    def _cfl_time_step(self) -> float:
        """C min_i h_i / v_sig,i of the current state (one reduction; 1e300 when nothing moves)."""
        probe = self._cfl_probe
        probe.fill_(1.0e300)
        s = self.state
        wp.launch(self.integrator._reduce_dt, dim=s.particle_count,
                  inputs=[s.smoothing_length, s.signal_velocity, float(self.config.time.cfl)], outputs=[probe],
                  device=self.device)
        return float(probe.numpy()[0])

    def _time_step_healthy(self) -> bool:
        """False when the CFL time step of the state fell by more than LAST_GOOD_DROP below that of the
        last good state: the signature of a run blowing up (velocities growing every step) long before
        the collapse check fires, so that state is not remembered as the last good one. A flow that
        keeps the smaller time step for RELEARN_CHECKS host checks without failing is taken as it is
        (the reference: the largest dt of the last RELEARN_CHECKS good checks).
        Only with keep_last_good (one reduction per host check)."""
        if self._last_good is None:
            return True
        dt = self.allreduce(self._cfl_time_step(), "min")
        # The reference is the largest dt of the last good checks: a blow-up shrinks dt at every step,
        # so a run checked every step must not ratchet its reference down with it.
        reference = max(self._good_dts, default=None)
        if reference is None or dt >= 1.0e299 or dt * LAST_GOOD_DROP >= reference:
            self._good_dts.append(dt)
            del self._good_dts[:-RELEARN_CHECKS]
            self._suspect_checks = 0
            return True
        self._suspect_checks += 1
        if self._suspect_checks >= RELEARN_CHECKS:
            self._good_dts, self._suspect_checks = [dt], 0
            return True
        return False

    def _check_collapse(self, span: float):
        if self._dt <= 0.0 or self.config.time.dt is not None:
            return
        if self._dt < COLLAPSE_FACTOR * span:  # dt is the same on every process
            n = self.state.particle_count
            speed = np.linalg.norm(self.state.get_field("velocity").reshape(n, -1), axis=1)
            index = int(np.argmax(speed)) if n else None
            found = (-1.0, 0, "") if index is None else (float(speed[index]), int(
                self.state.particle_id[index : index + 1].numpy()[0]), describe_particle(self.state, index))
            if self.parallel is not None:  # the fastest of all processes
                found = max(self.comm.allgather(found))
            _, pid, details = found
            raise TimeStepCollapseError(
                f"time step collapsed to {self._dt:.3g} (advancing {span:.3g}) at step {self._steps}, "
                f"t = {self._time:.6g}: the run is unstable (is time.cfl = {self.config.time.cfl} too large?); "
                f"fastest particle {details}",
                step=self._steps, time=self._time, particle_id=pid,
            )

    def _check_time_step(self, steps_before: int | None = None):
        if steps_before is not None and self._steps == steps_before:
            raise RuntimeError(
                "no time-step constraint: every signal velocity is zero (cold gas at rest or receding); "
                "set time.dt (fixed_dt) or give the gas a pressure"
            )

    def check_finite(self, remember: bool = True):
        """Raise NonFiniteStateError naming the first bad particle, if any (on several processes: on
        every process, naming the bad particle of lowest id wherever it lives); `remember`: keep a
        passing state as the last good one (keep_last_good)."""
        index = first_bad_particle(self.state)
        if self.parallel is not None:
            found = None if index is None else (int(self.state.particle_id[index : index + 1].numpy()[0]),
                                                describe_particle(self.state, index))
            bad = [f for f in self.comm.allgather(found) if f is not None]
            if not bad:
                if remember:
                    self._save_last_good()
                return
            pid, details = min(bad)
            raise NonFiniteStateError(
                f"non-finite or non-positive state at step {self._steps}, t = {self._time:.6g}: particle {details}",
                step=self._steps, time=self._time, particle_id=pid,
            )
        if index is None:
            if remember:
                self._save_last_good()
            return
        details = describe_particle(self.state, index)
        pid = int(self.state.particle_id[index : index + 1].numpy()[0])
        raise NonFiniteStateError(
            f"non-finite or non-positive state at step {self._steps}, t = {self._time:.6g}: particle {details}",
            step=self._steps, time=self._time, particle_id=pid,
        )

    def _save_last_good(self):
        if self._last_good is None:
            return
        n = self.state.owned_count
        for name in list(self._last_good):
            source = getattr(self.state, name)
            if self._last_good[name].shape[0] < source.shape[0]:  # the state grew (several processes)
                self._last_good[name] = wp.empty_like(source)
            if self.parallel is None:
                wp.copy(self._last_good[name], source)
            elif n:
                wp.copy(self._last_good[name], source, count=n)
        self._last_good_count = n
        self._last_good_clock = (self._time, self._dt, self._steps)

    def restore_last_good(self) -> bool:
        """Put back the state of the last passed NaN check (needs keep_last_good=True). False if none."""
        if self._last_good is None or not hasattr(self, "_last_good_clock"):
            return False
        with wp.ScopedDevice(self.device):
            if self.parallel is None:
                for name, copy in self._last_good.items():
                    wp.copy(getattr(self.state, name), copy)
            else:
                # The particles this process owned then (migrations since moved others here).
                n = self._last_good_count
                self.state.set_counts(n, 0)
                for name, copy in self._last_good.items():
                    if n:
                        wp.copy(getattr(self.state, name), copy, count=n)
                self.parallel.request_rebuild()
            self._time, self._dt, self._steps = self._last_good_clock
            self.integrator.set_clock(self._time, self._time)
            self.integrator.steps.fill_(self._steps)
            self.integrator.derived_fields_current = False
            self.refresh()
        return True

    # --- reading state ------------------------------------------------------------------------
    SNAPSHOT_FIELDS = SNAPSHOT_FIELDS

    def output_field_names(self) -> list[str]:
        """The fields output.fields may add to the snapshots in this run: every allocated scalar, vector or
        integer field besides those every snapshot has (not the RK2 start copies; tensors are not written)."""
        skip = set(self.SNAPSHOT_FIELDS) | {"position", "frozen"}
        return [f.name for f in self.layout.fields
                if f.name not in skip and f.kind != "tensor" and not f.name.startswith("start_")]

    def snapshot_fields(self) -> dict[str, np.ndarray]:
        """The fields written to every snapshot, in particle-id order (on several processes: this
        process's particles, ordered by id).

        Density and pressure are recomputed at the current positions first (RK2 leaves the midpoint
        ones) and checked again, so a snapshot never holds NaN/Inf."""
        return self.snapshot()[1]

    def snapshot(self, extra=()) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """(positions, snapshot_fields()): what a snapshot file holds, in particle-id order (on several
        processes: this process's own particles, its piece of the snapshot); `extra`: more fields
        (output.fields, names of output_field_names()), after those."""
        self.refresh()
        self.check_finite()
        names = self.SNAPSHOT_FIELDS + (("frozen",) if self.layout.has("frozen") else ()) + tuple(extra)
        if self.parallel is None:
            return self.get("position"), {name: self.get(name) for name in names}
        order = np.argsort(self.state.get_field("particle_id"), kind="stable")
        return (self.get("position", order="memory")[order],
                {name: self.get(name, order="memory")[order] for name in names})

    def totals(self) -> dict[str, float]:
        """Conserved totals of the whole run (collective on several processes)."""
        self.refresh()
        totals = conserved_totals(self.state, self.gamma)
        if self.parallel is None:
            return totals
        keys = [k for k in totals if k != "total_energy"]
        summed = self.allreduce(np.array([totals[k] for k in keys], dtype=np.float64), "sum")
        out = {k: float(v) for k, v in zip(keys, summed)}
        out["total_energy"] = out["kinetic_energy"] + out["thermal_energy"] + out.get("potential_energy", 0.0)
        # The serial order of keys: total_energy after thermal_energy, potential_energy (gravity) last.
        return {k: out[k] for k in totals}

    # --- running with schedules ---------------------------------------------------------------
    def run(self, t_end: float, callbacks=(), max_steps: int | None = None) -> bool:
        """Advance to t_end, running each callback (warp_sph.schedules.Callback) when its schedule is due.

        Aligned time schedules (snapshots) add stop times that steps land on exactly. From step 0 the
        callbacks that want the start run first; at the end (t_end, or max_steps, which returns
        False) those that want the end run unless they just did at that time.
        """
        if not t_end > self._time:
            raise ValueError(f"t_end = {t_end}: must be after the current time {self._time}")
        callbacks = list(callbacks)
        for callback in callbacks:
            callback.schedule.start(self)
        if self._steps == 0:
            for callback in callbacks:
                if callback.at_start:
                    callback(self)
        while self._time < t_end:
            stop = next_stop(callbacks, self._time, t_end)
            if not self.advance_to(stop, max_steps=max_steps, callbacks=callbacks, t_end=t_end):
                # --max-steps may stop exactly on a schedule time: the last host check ran the end.
                return False
            if max_steps is not None and self._steps >= max_steps and self._time < t_end:
                return False
        return True

    # --- checkpoints (warp_sph.checkpoint writes them to disk) -----------------------------------
    def state_dict(self) -> dict:
        """Everything the continuation depends on, copied to host numpy; nothing is recomputed.

        "arrays": every allocated state array in memory order ("state/<field>"), the device clock,
        step counter, dt candidate and adaptive-h status; "scalars": the host clock, the integrator's
        launched steps (sort cadence) and derived-fields flag, the neighbour-grid h cap and the layout.
        On several processes: this process's owned particles, its halo plan and reference positions
        ("parallel/..."), the global particle count and the decomposition ("parallel").
        """
        arrays = {f"state/{name}": self.state.get_field(name) for name in self.layout.field_names}
        arrays["integrator/clock"] = self.integrator.clock.numpy().copy()
        arrays["integrator/steps"] = self.integrator.steps.numpy().copy()
        arrays["integrator/dt_candidate"] = self.integrator.dt_candidate.numpy().copy()
        arrays["solver/h_status"] = self.solver.h_status.numpy().copy()
        scalars = {
            "time": self._time, "dt": self._dt, "steps": self._steps,
            "launched_steps": int(self.integrator._launched_steps),
            "derived_fields_current": bool(self.integrator.derived_fields_current),
            "kick_inputs_pending": bool(self.integrator.kick_inputs_pending),
            "h_cap": float(self.solver.h_cap), "h_cap_hits": int(self.solver.h_cap_hits),
            "h_unconverged": int(self.solver.h_unconverged),
            "scheme": self.integrator.scheme, "fields": list(self.layout.field_names),
            "particle_count": self.particle_total, "dimension": self.dimension,
            "precision": self.config.run.precision,
            "domain": [list(map(float, self.domain.lower)), list(map(float, self.domain.upper)),
                       list(map(bool, self.domain.periodic))],
        }
        if self.parallel is not None:
            plan_arrays, scalars["parallel"] = self.parallel.state_dict(self.state)
            arrays.update(plan_arrays)
        return {"arrays": arrays, "scalars": scalars}

    def load_state_dict(self, data: dict):
        """Put back a `state_dict()` (of a Simulation built from the same config); ValueError if it cannot fit.

        On several processes (collective) `data` holds this process's share of the particles (any
        share: warp_sph.checkpoint gives each process some pieces of a parallel checkpoint, or all of
        a serial one to the first); the parallel layer then decomposes and migrates them, or, when
        the same number of processes wrote them, restores their plan and continues bit for bit."""
        arrays, scalars = data["arrays"], data["scalars"]
        for key, expected in (("particle_count", self.particle_total), ("dimension", self.dimension),
                              ("precision", self.config.run.precision), ("scheme", self.integrator.scheme),
                              ("fields", list(self.layout.field_names)),
                              ("domain", [list(map(float, self.domain.lower)), list(map(float, self.domain.upper)),
                                          list(map(bool, self.domain.periodic))])):
            if scalars.get(key) != expected:
                raise ValueError(f"checkpoint {key} = {scalars.get(key)!r} does not match this simulation's "
                                 f"{expected!r}")
        n, d = self.state.particle_count, self.dimension
        same_processes = False
        if self.parallel is not None:
            n = len(arrays["state/particle_id"])
            if int(self.allreduce(n, "sum")) != self.particle_total:
                raise ValueError(f"checkpoint pieces hold {int(self.allreduce(n, 'sum'))} particles, "
                                 f"the simulation {self.particle_total}")
            pieces = scalars.get("pieces", {})
            mine = (pieces.get("ranks") == self.comm.size and len(pieces.get("read", ())) == 1
                    and "parallel/send_index" in arrays and "parallel" in scalars)
            same_processes = bool(self.allreduce(int(mine), "min"))
        for name in self.layout.field_names:
            kind = self.layout.field(name).kind
            values = np.asarray(arrays[f"state/{name}"])
            dtype = np.dtype(np.int32 if kind == "int" else numpy_dtype(self.config.run.precision))
            shape = {"vector": (n, d), "tensor": (n, d * d)}.get(kind, (n,))
            if values.dtype != dtype or values.shape != shape:
                raise ValueError(f"checkpoint field {name}: {values.dtype} {values.shape}, expected {dtype} {shape}")
        with wp.ScopedDevice(self.device):
            if self.parallel is None:
                for name in self.layout.field_names:
                    target = getattr(self.state, name)
                    target.assign(wp.array(arrays[f"state/{name}"], dtype=target.dtype, device="cpu"))
            else:
                self.state.set_counts(n, 0)
                for name in self.layout.field_names:
                    self.state.set_field(name, arrays[f"state/{name}"])
                if same_processes:
                    self.parallel.load_state_dict(self.state, arrays, scalars["parallel"])
                else:
                    self.parallel.request_rebuild(new_decomposition=True)
            for key, target in (("integrator/clock", self.integrator.clock),
                                ("integrator/steps", self.integrator.steps),
                                ("integrator/dt_candidate", self.integrator.dt_candidate),
                                ("solver/h_status", self.solver.h_status)):
                target.assign(wp.array(np.asarray(arrays[key], dtype=target.numpy().dtype), dtype=target.dtype,
                                       device="cpu"))
            self.integrator._launched_steps = int(scalars["launched_steps"])
            self.integrator.derived_fields_current = bool(scalars["derived_fields_current"])
            self.integrator.kick_inputs_pending = bool(scalars.get("kick_inputs_pending", False))
            if float(scalars["h_cap"]) != self.solver.h_cap:
                self.solver._resize_grid(float(scalars["h_cap"]))
            self.solver.h_cap_hits = int(scalars["h_cap_hits"])
            self.solver.h_unconverged = int(scalars["h_unconverged"])
        self._time, self._dt, self._steps = float(scalars["time"]), float(scalars["dt"]), int(scalars["steps"])
        self.check_finite()
