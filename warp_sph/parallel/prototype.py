"""PROTOTYPE (phase 1 of issue 15): a distributed run through the existing HydroSolver, to prove the
design of warp_sph.parallel before the Simulation is built on it. Not the production path: phase 2
moves this into the Simulation/Integrator (docs/parallel.md, "Phase 2").

    mpiexec -n 4 python -m warp_sph.parallel.prototype configs/sod.toml --steps 150 --out result.npz

What it does per rank, with the kernels of one process unchanged:
- state: a ParticleState of owned + ghost particles, owned first (rebuilt when the halo plan is);
  the sweeps run over all of them (ghosts' own results are garbage and ignored: the wasted work of
  not skipping i >= owned_count, which phase 2 removes), the updates (kick, drift, RK2 stages)
  over the owned ones only (dim = owned_count: those kernels index by thread id);
- halo plan with a skin: radius = interaction radius + skin, rebuilt (after a migration, and a new
  decomposition when max/mean load > the threshold) only when some particle has moved more than
  skin / 2 since the last rebuild (Verlet criterion, one allreduce of the largest displacement);
- each evaluation: exchange 1 (what the sweeps read of neighbours before the density sweep), the
  density sweep, exchange 2 (what the density sweep produced), the force sweep;
- dt: the owned particles' CFL minimum, allreduced (min), clock on the host.
Supported: constant h (uniform or per particle), viscosity with any switch, conductivity, frozen
buffers, leapfrog and RK2. Not: adaptive h (the grid cap needs an allreduce), gravity, internal
energies at t = 0 (they need one more exchange).
"""

from __future__ import annotations

import argparse
import math
import sys
import time as wallclock

import numpy as np
import warp as wp

from ..integrators import _update_kernels
from ..physics import HydroSolver, PhysicsSpec
from ..simulation import InitialConditions, SolverOptions, plan_run, resolve_device
from ..state import PERSISTENT_FIELDS, ParticleState
from .comm import install_abort_on_exception, select_device, world
from .decomposition import REBALANCE_THRESHOLD, build_decomposition, needs_rebalance
from .halo import HaloExchanger, build_halo_plan
from .migration import migrate

__all__ = ["PrototypeRun", "halo_fields"]


def halo_fields(spec: PhysicsSpec) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(before the density sweep, before the force sweep): the fields the sweeps read of a neighbour j.

    Phase 2: each term declares what it reads of neighbours, and these lists are their union."""
    first = ["position", "mass", "velocity"]
    if not spec.single_h and not spec.adaptive_h:
        first.append("smoothing_length")  # adaptive h: the density sweep solves it; exchange 2 sends it
    if spec.time_dependent_alpha:
        first.append("alpha")
    second = ["density", "pressure", "sound_speed"]
    if spec.adaptive_h:
        second += ["smoothing_length", "omega"]
    if spec.velocity_gradients:
        second += ["velocity_divergence", "velocity_curl"]
    if spec.conductivity:
        second.append("specific_energy")
    return tuple(first), tuple(second)


class PrototypeRun:
    def __init__(self, comm, initial: InitialConditions, options: SolverOptions, device=None,
                 skin_factor: float = 0.5, rebalance_threshold: float = REBALANCE_THRESHOLD):
        options.validate()
        if options.gravity is not None or initial.internal_energies is not None:
            raise NotImplementedError("prototype: gravity and internal energies at t = 0 are phase 2")
        self.comm = comm
        self.options = options
        self.domain = initial.domain
        self.device = resolve_device(device or select_device(comm))
        self.spec, self.layout = plan_run(initial, options)
        self.scheme = options.resolved_integrator
        self.threshold = rebalance_threshold
        viscosity = options.viscosity
        self.exchange_names = halo_fields(self.spec)
        self.persistent = tuple(n for n in PERSISTENT_FIELDS if n in self.layout.field_names)
        n = initial.particle_count
        mine = np.arange(n) % comm.size == comm.rank
        fields = {
            "position": initial.domain.wrap_numpy(initial.positions), "velocity": initial.velocities,
            "mass": initial.masses, "entropy": initial.entropies, "smoothing_length": initial.smoothing_lengths,
            "particle_id": np.arange(n, dtype=np.int32),
        }
        if self.layout.frozen:
            fields["frozen"] = initial.frozen.astype(np.int32)
        if self.layout.time_dependent_alpha:
            fields["alpha"] = np.full(n, viscosity.alpha)
        self.fields = {k: np.asarray(v)[mine] for k, v in fields.items()}
        with wp.ScopedDevice(self.device):
            self.solver = HydroSolver(
                self.spec, initial.domain, gamma=options.gamma,
                max_smoothing_length=float(initial.smoothing_lengths.max()), particle_count=1, device=self.device,
                viscosity_alpha=0.0 if viscosity is None else viscosity.alpha,
                viscosity_beta=0.0 if viscosity is None else viscosity.beta,
                viscosity_epsilon=0.01 if viscosity is None else viscosity.epsilon,
                eta=options.eta, h_tolerance=options.h_tolerance, h_iterations=options.h_iterations,
                alpha_min=0.1 if viscosity is None else viscosity.alpha_min,
                alpha_decay=0.1 if viscosity is None else viscosity.decay,
                conductivity_alpha=options.conductivity or 0.0, cells_per_radius=options.grid_cells_per_radius,
            )
            self._kick_drift, self._kick, self._predict, self._correct = _update_kernels(
                self.spec, self.spec.entropy_changes)
        self.radius = self.solver.interaction_radius
        self.skin_factor = skin_factor
        self.skin = skin_factor * self.radius
        self.alpha_range = (0.0, 0.0) if viscosity is None else (viscosity.alpha_min, viscosity.alpha)
        self.time = 0.0
        self.steps = 0
        self.decomposition = None
        self.timers = {"rebuild": 0.0, "exchange": 0.0, "compute": 0.0}
        self.rebuilds = 0
        self._rebuild()
        self._evaluate()
        for _ in range(8):  # as Simulation.__init__: adaptive h may need a wider grid at once
            if not self.adapt_grid():
                break
            self._evaluate()
        self.derived_current = True

    # --- plan, state and exchanges -----------------------------------------------------------
    def _rebuild(self):
        start = wallclock.perf_counter()
        comm = self.comm
        if self.decomposition is None or needs_rebalance(comm, len(self.fields["position"]), self.threshold):
            self.decomposition = build_decomposition(comm, self.fields["position"], self.domain,
                                                     self.radius + self.skin)
        self.fields = migrate(comm, self.decomposition, self.fields)
        self.plan = build_halo_plan(comm, self.decomposition, self.fields["position"], self.radius + self.skin)
        owned, total = self.plan.owned_count, self.plan.owned_count + self.plan.ghost_count
        with wp.ScopedDevice(self.device):
            # At least one slot: Warp launches need a non-empty array (an empty domain is legal).
            self.state = ParticleState(self.layout, max(total, 1), self.device)
            for name, values in self.fields.items():
                full = np.zeros((max(total, 1),) + values.shape[1:], dtype=values.dtype)
                full[:owned] = values
                self.state.set_field(name, full)
            self.solver.particle_count = max(total, 1)
            self.solver._resize_grid(self.solver.h_cap)
            arrays = self.state.arrays()
            self.exchangers = [HaloExchanger(comm, arrays, names, self.device) for names in self.exchange_names]
        self.reference_positions = self.fields["position"].copy()
        self.rebuilds += 1
        self.timers["rebuild"] += wallclock.perf_counter() - start

    def _owned_fields(self, names) -> dict[str, np.ndarray]:
        n = self.plan.owned_count
        return {name: self.state.get_field(name)[:n] for name in names}

    def _max_displacement(self) -> float:
        n = self.plan.owned_count
        x = self.state.get_field("position")[:n].reshape(n, -1)
        local = 0.0
        if n:
            d = self.domain.displacement_numpy(x, self.reference_positions.reshape(n, -1))
            local = float(np.sqrt((d**2).sum(axis=1)).max())
        return float(self.comm.allreduce(local, "max"))

    def _evaluate(self):
        arrays = self.state.arrays()
        with wp.ScopedDevice(self.device):
            start = wallclock.perf_counter()
            self.exchangers[0].exchange(self.plan, arrays)
            middle = wallclock.perf_counter()
            self.solver.update_neighbors(self.state)
            self.solver.compute_density(self.state)
            wp.synchronize_device(self.device)
            after_density = wallclock.perf_counter()
            self.exchangers[1].exchange(self.plan, arrays)
            after_exchange = wallclock.perf_counter()
            self.solver.compute_forces(self.state)
            wp.synchronize_device(self.device)
            end = wallclock.perf_counter()
        self.timers["exchange"] += (middle - start) + (after_exchange - after_density)
        self.timers["compute"] += (after_density - middle) + (end - after_exchange)

    # --- time step ---------------------------------------------------------------------------
    def _time_step(self) -> float:
        n = self.plan.owned_count
        if self.options.fixed_dt is not None:
            return float(self.options.fixed_dt)
        h = self.state.get_field("smoothing_length")[:n].astype(np.float64)
        v_sig = self.state.get_field("signal_velocity")[:n].astype(np.float64)
        local = math.inf
        moving = v_sig > 0
        if np.any(moving):
            local = float(np.min(self.options.cfl * h[moving] / v_sig[moving]))
        dt = float(self.comm.allreduce(local, "min"))
        return min(dt, self.options.max_dt)

    def _launch(self, kernel, with_start: bool, dt: float):
        s = self.state
        clock = wp.array([self.time, dt, math.inf, 0.0, dt], dtype=wp.float64, device=self.device)
        scalar = wp.float64 if self.layout.precision == "float64" else wp.float32
        alpha = [s.alpha_rate, s.alpha, scalar(self.alpha_range[0]), scalar(self.alpha_range[1])]
        box = [self.solver.params.box_lower, self.solver.params.box_length]
        if kernel is self._kick:
            inputs = [clock, s.acceleration, s.entropy_rate, s.frozen, s.velocity, s.entropy] + alpha
        elif with_start:
            inputs = [clock, *box, s.acceleration, s.entropy_rate, s.frozen, s.position, s.velocity, s.entropy,
                      s.start_position, s.start_velocity, s.start_entropy] + alpha + [s.start_alpha]
        else:
            inputs = [clock, *box, s.acceleration, s.entropy_rate, s.frozen, s.position, s.velocity, s.entropy] + alpha
        if self.plan.owned_count:
            wp.launch(kernel, dim=self.plan.owned_count, inputs=inputs, device=self.device)

    def step(self):
        if self.scheme == "rk2":
            if self._max_displacement() > 0.5 * self.skin:
                self.fields = self._owned_fields(self.persistent)
                self._rebuild()
                self.derived_current = False
            if not self.derived_current:
                self._evaluate()
            dt = self._time_step()
            self._launch(self._predict, True, dt)
            if self._max_displacement() > 0.5 * self.skin:
                # Mid-step: the start-of-step values travel too (the corrector reads them).
                start = tuple(n for n in ("start_position", "start_velocity", "start_entropy", "start_alpha")
                              if n in self.layout.field_names)
                self.fields = self._owned_fields(self.persistent + start)
                self._rebuild()
            self._evaluate()
            self._launch(self._correct, True, dt)
            self.derived_current = False
        else:
            dt = self._time_step()
            self._launch(self._kick_drift, False, dt)
            if self._max_displacement() > 0.5 * self.skin:
                self.fields = self._owned_fields(self.persistent)
                self._rebuild()
            self._evaluate()
            self._launch(self._kick, False, dt)
            self.derived_current = not self.spec.entropy_changes
        self.time += dt
        self.steps += 1
        self.adapt_grid()

    def adapt_grid(self) -> bool:
        """HydroSolver.adapt_grid with global values: every rank resizes its grid to the same h cap
        (the halo radius follows it), from the largest owned h of all ranks. True if it changed.

        The solver's capped-solve counter also counts ghosts (their truncated neighbourhoods push h
        to the cap), so capped owned particles are counted here from their h instead."""
        if not self.spec.adaptive_h:
            return False
        from ..physics.solver import H_HEADROOM

        n = self.plan.owned_count
        h = self.state.get_field("smoothing_length")[:n].astype(np.float64)
        self.solver.h_status.zero_()
        cap = self.solver.h_cap
        at_cap = int(self.comm.allreduce(int(np.count_nonzero(h >= cap * 0.999)), "sum"))
        h_max = float(self.comm.allreduce(float(h.max()) if n else 0.0, "max"))
        near_cap = h_max > cap / (0.5 * (1.0 + H_HEADROOM)) and cap < self.solver.h_limit
        if at_cap > 0 or near_cap or h_max < 0.5 * cap:
            with wp.ScopedDevice(self.device):
                self.solver._resize_grid(h_max * H_HEADROOM)
            self.radius = self.solver.interaction_radius
            self.skin = self.skin_factor * self.radius
            self.fields = self._owned_fields(self.persistent)
            self._rebuild()
            self.derived_current = False
            return True
        return False

    def refresh(self):
        if not self.derived_current:
            self._evaluate()
            self.derived_current = True

    def gather(self, names=("position", "velocity", "entropy", "density", "pressure", "particle_id")):
        """Every rank's owned values of `names`, concatenated in particle-id order (on every rank)."""
        self.refresh()
        n = self.plan.owned_count
        local = {name: self.state.get_field(name)[:n] for name in names}
        parts = self.comm.allgather(local)
        ids = np.concatenate([p["particle_id"] for p in parts])
        order = np.argsort(ids)
        return {name: np.concatenate([p[name] for p in parts])[order] for name in names}

    def totals(self) -> dict[str, float]:
        self.refresh()
        n = self.plan.owned_count
        m = self.state.get_field("mass")[:n].astype(np.float64)
        v = self.state.get_field("velocity")[:n].astype(np.float64).reshape(n, -1)
        a = self.state.get_field("entropy")[:n].astype(np.float64)
        rho = self.state.get_field("density")[:n].astype(np.float64)
        g = self.options.gamma
        local = np.array([m.sum(), *(m[:, None] * v).sum(axis=0), 0.5 * (m * (v**2).sum(axis=1)).sum(),
                          (m * a * rho ** (g - 1) / (g - 1)).sum()])
        t = self.comm.allreduce(local, "sum")
        d = self.domain.dimension
        out = {"mass": float(t[0])}
        out.update({f"momentum_{'xyz'[k]}": float(t[1 + k]) for k in range(d)})
        out["kinetic_energy"], out["thermal_energy"] = float(t[1 + d]), float(t[2 + d])
        out["total_energy"] = out["kinetic_energy"] + out["thermal_energy"]
        return out


def main(argv=None) -> int:
    from ..config import load_config
    from ..scene import build_scene

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("config")
    parser.add_argument("--set", action="append", default=[], dest="overrides")
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--skin", type=float, default=0.5, help="skin / interaction radius")
    parser.add_argument("--out", help="rank 0 writes the gathered fields here (.npz)")
    parser.add_argument("--snapshot", help="directory for a parallel snapshot (.pvtp + pieces) at the end")
    args = parser.parse_args(argv)
    comm = world()
    install_abort_on_exception(comm)
    scene = build_scene(load_config(args.config, args.overrides, device="cpu"))
    run = PrototypeRun(comm, scene.initial_conditions, scene.solver_options, skin_factor=args.skin)
    start = wallclock.perf_counter()
    for _ in range(args.steps):
        run.step()
    wall = wallclock.perf_counter() - start
    fields = run.gather()
    totals = run.totals()
    counts = comm.allgather((run.plan.owned_count, run.plan.ghost_count))
    timers = comm.allgather(run.timers)
    if args.snapshot:
        from .output import write_parallel_snapshot

        n = run.plan.owned_count
        data = {name: run.state.get_field(name)[:n] for name in ("velocity", "density", "pressure", "particle_id")}
        write_parallel_snapshot(comm, args.snapshot, 0, run.time, run.state.get_field("position")[:n], data)
    if comm.rank == 0:
        if args.out:
            np.savez(args.out, time=run.time, steps=run.steps, rebuilds=run.rebuilds,
                     counts=np.array(counts), **fields, **{f"total_{k}": v for k, v in totals.items()})
        worst = {k: max(t[k] for t in timers) for k in timers[0]}
        print(f"{comm.size} ranks, {run.steps} steps to t = {run.time:.6g} in {wall:.2f} s; {run.rebuilds} rebuilds; "
              f"owned/ghosts per rank {counts}; slowest rank: " + ", ".join(f"{k} {v:.3f} s" for k, v in worst.items()),
              file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
