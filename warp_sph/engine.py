"""The engine of a run: particle state, neighbour grid and sweeps (HydroSolver) and integrator on one device.

    Engine(initial_conditions, config)   # config: the validated tables (warp_sph.config)

It translates the config once (physics/spec.py: compile key, state layout, parameters), allocates
and fills the state, sorts the particles and evaluates density, pressure and forces of the initial
state. A Simulation is an Engine with a host clock and a run loop; scenes that need the SPH density
of their particles (the stratified ones) evaluate an Engine directly. It reads the `[run]` table
(run_tables.py: device and execution) and sets Warp's global options when it is built
(devices.configure_warp).

On several processes (`comm` of more than one rank, warp_sph.parallel) every process builds the
same initial conditions, takes a contiguous share of them, and the parallel layer
(parallel/distributed.py) decomposes the box and migrates the particles to their owners; the state
then holds the owned particles and the ghost slots of the halo. Each process takes the device
`cuda:<node-local rank>` (run.device = auto) or the CPU. The neighbour sort gives way to the
migration's curve order, and steps are not captured as graphs (the halo exchanges and the dt
reduction are host calls inside a step).
"""

from __future__ import annotations

import numpy as np
import warp as wp

from .devices import configure_warp, resolve_device
from .initial_conditions import InitialConditions
from .integrators import Integrator
from .physics.solver import HydroSolver
from .physics.spec import TERMS, plan_run
from .parallel.comm import SerialComm
from .parallel.distributed import DistributedParticles, share_of
from .parallel.gravity import DistributedGravity
from .physics.terms import table_of
from .state import ParticleState

class Engine:
    """The particles of one run on one Warp device, evaluated at their initial state."""

    def __init__(self, initial: InitialConditions, config, device=None, comm=None, distributed: bool | None = None):
        """config: validated tables (warp_sph.config.Tables or Config); device: None takes run.device.

        comm: the processes of the run (warp_sph.parallel.world(); default one process). Every
        process passes the same initial conditions. distributed: run through the parallel layer
        (default: when comm has more than one process; True also on one, to test that path)."""
        configure_warp()
        self.config = config
        self.initial = initial
        self.comm = SerialComm() if comm is None else comm
        self.distributed = self.comm.size > 1 if distributed is None else bool(distributed)
        self.device = resolve_device(config.run.device if device is None else device,
                                     self.comm if self.distributed else None)
        self.dimension = initial.domain.dimension
        self.domain = initial.domain
        plan = plan_run(config, initial)
        self.plan = plan
        self.spec, self.layout = plan.spec, plan.layout
        n = initial.particle_count
        self.particle_total = n
        """Particles of the whole run (all processes)."""
        run = config.run
        self.parallel = None
        with wp.ScopedDevice(self.device):
            fields = {
                "position": initial.domain.wrap_numpy(initial.positions), "velocity": initial.velocities,
                "mass": initial.masses, "entropy": initial.entropies, "smoothing_length": initial.smoothing_lengths,
                "particle_id": np.arange(n, dtype=np.int32),
            }
            if self.layout.has("frozen"):
                fields["frozen"] = initial.frozen.astype(np.int32)
            for term in TERMS:
                for field in term.fields:
                    if field.initial is not None and self.layout.has(field.name):
                        fields[field.name] = np.full(n, field.initial(table_of(config, term.table)))
            if not self.distributed:
                self.state = ParticleState(self.layout, n, self.device)
                for name, values in fields.items():
                    self.state.set_field(name, values)
                self.solver = HydroSolver(plan, initial.domain, float(initial.smoothing_lengths.max()), n,
                                          self.device, run.grid_cells_per_radius)
            else:
                self.solver = HydroSolver(plan, initial.domain, float(initial.smoothing_lengths.max()), n,
                                          self.device, run.grid_cells_per_radius, capacity=1)
                self.parallel = DistributedParticles(self.comm, initial.domain, self.layout, self.solver, self.device,
                                                     plan.scheme)
                share = share_of(n, self.comm.rank, self.comm.size)
                owned, ghosts = self.parallel.distribute({name: np.asarray(v)[share] for name, v in fields.items()})
                self.state = ParticleState(self.layout, 0, self.device,
                                           capacity=int(np.ceil((len(owned["position"]) + ghosts) * 1.25)))
                self.parallel.attach(self.state, owned)
                if self.solver.gravity is not None and self.spec.gravity.self_gravity:
                    self.solver.gravity = DistributedGravity(self.solver.gravity, self.comm, self.dimension,
                                                             self.spec.precision, self.device, n,
                                                             self.parallel.timers)
            use_graph = not self.distributed and (run.graph == "on" or (run.graph == "auto" and self.device.is_cuda))
            self.integrator = Integrator(plan.scheme, self.solver, self.state, config.time,
                                         0 if self.distributed else run.sort_interval, use_graph=use_graph)
            if self.parallel is not None:
                self.integrator.reduce_time_step = self.parallel.reduce_time_step
            self.integrator.set_clock(0.0, 0.0)
            self.integrator.initialize()
            # Adaptive h: the initial guess may need a wider grid; settle it before the first step.
            for _ in range(8):
                if not self.solver.adapt_grid(self.state):
                    break
                self.solver.evaluate(self.state)
            if initial.internal_energies is not None or initial.pressures is not None:
                # The density depends on positions and masses only (h too): set A from u (or P), then
                # recompute pressures and forces with it.
                gamma = config.eos.gamma
                rho = self.state.get_field("density").astype(np.float64)
                ids = self.state.get_field("particle_id")
                if initial.internal_energies is not None:
                    entropy = (gamma - 1.0) * initial.internal_energies[ids] / rho ** (gamma - 1.0)
                else:
                    entropy = initial.pressures[ids] / rho**gamma
                self.state.set_field("entropy", entropy)
                self.solver.evaluate(self.state)

    @property
    def gamma(self) -> float:
        return self.config.eos.gamma

    def refresh(self):
        """Recompute density, pressure and forces for the current positions if a step left them stale."""
        with wp.ScopedDevice(self.device):
            self.integrator.refresh_derived_fields()

    def get(self, name: str, order: str = "id") -> np.ndarray:
        """A field as numpy; order="id" sorts by particle_id (stable across reordering), "memory" as stored.

        On several processes "id" gives every particle of the run on every process (collective: all
        call it), "memory" this process's owned particles as stored."""
        if order not in ("id", "memory"):
            raise ValueError(f"order = {order!r}: must be 'id' or 'memory'")
        if name in ("density", "pressure", "sound_speed", "acceleration", "signal_velocity", "gravity_potential"):
            self.refresh()
        if name == "internal_energy":
            gamma = self.gamma
            values = self.get("entropy", order="memory") * self.get("density", order="memory") ** (
                gamma - 1.0
            ) / (gamma - 1.0)
        else:
            values = self.state.get_field(name)
        if order == "id":
            ids = self.state.get_field("particle_id")
            if self.parallel is not None:
                return self.parallel.gather_by_id(values, ids, self.particle_total)
            out = np.empty_like(values)
            out[ids] = values
            return out
        return values
