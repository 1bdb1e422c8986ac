"""Glass initial conditions: a relaxed, uniform, isotropic particle distribution in a periodic box.

A cubic lattice is uniform but anisotropic: a shock travelling along an axis meets rows of particles,
one travelling along a diagonal does not, so a spherical blast or implosion is no longer spherical,
and a lattice is only marginally stable under pair forces. A glass has no preferred direction.

`make_glass(d, n)` relaxes n^d equal-mass particles in the periodic unit box with the project's own
SPH (an Engine: adaptive h, the Wendland C2 kernel, isentropic gas, artificial viscosity):
from random points stratified in blocks of 2^d lattice cells, the pressure force pushes particles out
of overdense clumps, and the velocities are set to zero every `damp_every` steps so that the gas
settles instead of ringing.
`glass_positions(d, n)` returns the cached result (generated once per dimension and n, written as
``glass_<d>d_<n>.npz`` in `glass_directory()`), in the unit box; scenes scale it to their box
(scene.lattice = "glass" on the sedov, gresho and noh scenes). The command
``warp-sph glass --dimension 3 --resolution 64`` makes one ahead of a run (on the GPU for large n).

Quality reported with each glass (`glass_quality`): the relative rms scatter of the SPH density
about its mean, the nearest-neighbour distance (mean and smallest) over the mean spacing, and the
cubic order of the nearest-neighbour bonds, (<sum_k n_k^4> - iso) / (1 - iso) with iso its mean over
all directions (3/4 in 2D, 3/5 in 3D): 1 on the cubic lattice, 0 for an isotropic distribution.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import warp as wp

GLASS_VERSION = 2
"""Bumped when the relaxation changes: cached files of another version are made again."""

RELAX_KERNEL = "wendland_c2"
"""The kernel the glass is relaxed with (eta 1.2). Measured at 16^3 (40 cycles): Wendland C2 density
scatter 0.0045, nearest neighbour at least 0.79 mean spacings; the cubic spline at eta 1.2 pairs
particles (0.0046 but nearest 0.20: the pairing instability of M4 with ~58 neighbours), at eta 1.0
0.0051 and 0.74. 2D, 64^2, 60 cycles: Wendland C2 0.0081 and 0.84, the cubic spline 0.0073 and 0.57.
The quality is measured with the cubic spline at eta 1.2, the box scenes' kernel."""

BLOCK = 2
"""Lattice cells per block side of the stratified random start (`_stratified_random`). Measured at 64^2
after 60 cycles: density scatter / cubic order 0.0073 / -0.012 (block 2), 0.0078 / -0.008 (4),
0.0102 / 0.027 (8); one random point per cell (block 1) 0.0052 / 0.45 (it crystallises back into
the square lattice; 0.32 after 20 cycles, 0.48 after 100 at 32^2)."""

DEFAULT_CYCLES = 60
"""Damping cycles (each `damp_every` = 10 steps, then v = 0). Measured at 64^2 from the block-2 start:
density scatter 0.0102, 0.0077, 0.0073 after 20, 40, 60 cycles (the lattice: 0; the start: 0.48;
independent uniform points relax slower: 0.022 after 60 cycles)."""


def glass_directory() -> Path:
    """Where glasses are cached: $WARP_SPH_GLASS_DIR, else ~/.cache/warp_sph/glass."""
    env = os.environ.get("WARP_SPH_GLASS_DIR")
    return Path(env) if env else Path.home() / ".cache" / "warp_sph" / "glass"


def glass_path(dimension: int, resolution: int) -> Path:
    return glass_directory() / f"glass_{dimension}d_{resolution}.npz"


class _Relaxation:
    """The particles in the periodic unit box on an Engine of their own: the tables come from their
    owners' modules (not warp_sph.config, which meets the scene registry that calls this module)."""

    def __init__(self, positions, dimension: int, device, kernel: str = "cubic_spline", eta: float = 1.2):
        from .engine import Engine
        from .initial_conditions import Domain, InitialConditions
        from .physics.eos import EosConfig
        from .physics.viscosity import ViscosityConfig
        from .run_tables import IntegratorConfig, RunConfig, TimeConfig
        from .smoothing.config import SmoothingConfig

        count = len(positions)
        tables = SimpleNamespace(
            run=RunConfig(device="auto" if device is None else str(device), precision="float64"),
            smoothing=SmoothingConfig(kernel=kernel, eta=eta, h_mode="adaptive"),
            physics=SimpleNamespace(viscosity=ViscosityConfig(model="signal_velocity", alpha=1.0, beta=2.0),
                                    conductivity=None, gravity=None, formulation="density_entropy"),
            eos=EosConfig(gamma=5.0 / 3.0), integrator=IntegratorConfig(scheme="leapfrog"),
            time=TimeConfig(cfl=0.25))
        domain = Domain(lower=(0.0,) * dimension, upper=(1.0,) * dimension, periodic=(True,) * dimension)
        initial = InitialConditions(domain=domain, positions=np.asarray(positions, dtype=np.float64),
                                    velocities=np.zeros((count, dimension)), masses=np.full(count, 1.0 / count),
                                    entropies=np.ones(count),
                                    smoothing_lengths=np.full(count, eta / count ** (1.0 / dimension)))
        self.engine = Engine(initial, tables)
        self.engine.integrator.set_clock(0.0, math.inf)

    def step(self, count: int):
        engine = self.engine
        with wp.ScopedDevice(engine.device):
            for _ in range(count):
                engine.integrator.step()
            if engine.solver.adapt_grid(engine.state):  # adaptive h: the grid follows the largest h
                engine.integrator.invalidate_after_regrid()

    @property
    def time(self) -> float:
        return float(self.engine.integrator.clock.numpy()[0])


def glass_quality(positions, dimension: int, device=None) -> dict:
    """Of positions in the periodic unit box: density scatter (rms of rho / mean - 1, adaptive-h SPH
    density with the cubic spline at eta 1.2), nearest-neighbour distance over the mean spacing
    (smallest and mean) and the cubic order of the nearest-neighbour bonds (module docstring)."""
    positions = np.asarray(positions, dtype=np.float64)
    engine = _Relaxation(positions, dimension, device).engine
    engine.refresh()
    rho = engine.get("density")
    count = len(positions)
    spacing = count ** (-1.0 / dimension)
    bonds = _nearest_bonds(np.mod(positions, 1.0), dimension)
    nearest = np.linalg.norm(bonds, axis=1)
    quartic = np.sum((bonds / nearest[:, None]) ** 4, axis=1).mean()
    isotropic = {2: 0.75, 3: 0.6}[dimension]  # mean of sum n_k^4 over directions
    return {"density_scatter": float(np.std(rho) / np.mean(rho)),
            "min_distance": float(nearest.min() / spacing),
            "mean_nearest": float(nearest.mean() / spacing),
            "cubic_order": float((quartic - isotropic) / (1.0 - isotropic))}


def _nearest_bonds(positions, dimension: int) -> np.ndarray:
    """Vector from each point to its nearest neighbour in the periodic unit box (numpy, cells of about
    two mean spacings; the nearest neighbour of a glass point is within one cell of its own)."""
    count = len(positions)
    cells = max(1, int(count ** (1.0 / dimension)) // 2)
    index = np.minimum((positions * cells).astype(np.int64), cells - 1)
    flat = np.ravel_multi_index(index.T, (cells,) * dimension)
    order = np.argsort(flat, kind="stable")
    starts = np.searchsorted(flat[order], np.arange(cells**dimension + 1))
    best = np.full(count, np.inf)
    bonds = np.zeros((count, dimension))
    offsets = np.stack(np.meshgrid(*([np.arange(-1, 2)] * dimension), indexing="ij"), axis=-1).reshape(-1, dimension)
    for cell in range(cells**dimension):
        mine = order[starts[cell]:starts[cell + 1]]
        if len(mine) == 0:
            continue
        home = np.array(np.unravel_index(cell, (cells,) * dimension))
        others = np.concatenate([order[starts[c]:starts[c + 1]] for c in
                                 {int(np.ravel_multi_index(tuple((home + o) % cells), (cells,) * dimension))
                                  for o in offsets}])
        delta = positions[mine, None, :] - positions[None, others, :]
        delta -= np.round(delta)
        dist = np.sqrt(np.sum(delta * delta, axis=-1))
        dist[mine[:, None] == others[None, :]] = np.inf
        k = dist.argmin(axis=1)
        best[mine] = dist[np.arange(len(mine)), k]
        bonds[mine] = delta[np.arange(len(mine)), k]
    return bonds


def _stratified_random(dimension: int, resolution: int, block: int, rng) -> np.ndarray:
    """resolution^d points: the box cut into blocks of about `block`^d lattice cells, each block holding
    its share of points at independent uniform positions. Random within a block (no lattice order to
    crystallise back into: one point per cell relaxes to the square lattice again), and without the
    density fluctuations of independent points on scales above a block (which take a sound
    crossing of the box to even out)."""
    blocks = max(1, resolution // max(1, block))
    edges = np.round(np.linspace(0, resolution, blocks + 1)).astype(np.int64)
    parts = []
    for index in np.ndindex(*([blocks] * dimension)):
        lo = np.array([edges[i] for i in index], dtype=np.float64)
        hi = np.array([edges[i + 1] for i in index], dtype=np.float64)
        count = int(np.prod(hi - lo))
        parts.append((lo + (hi - lo) * rng.random((count, dimension))) / resolution)
    return np.concatenate(parts)


def make_glass(dimension: int, resolution: int, *, seed: int = 0, cycles: int = DEFAULT_CYCLES,
               damp_every: int = 10, block: int = BLOCK, kernel: str = RELAX_KERNEL, device=None,
               log=None) -> np.ndarray:
    """Relax resolution^dimension particles in the periodic unit box into a glass: (N, d) positions in [0, 1)."""
    if dimension not in (2, 3):
        raise ValueError(f"dimension = {dimension}: glasses are made in 2D and 3D")
    if resolution < 4:
        raise ValueError(f"resolution = {resolution}: need at least 4 particles per axis")
    positions = _stratified_random(dimension, resolution, block, np.random.default_rng(seed))
    relaxation = _Relaxation(positions, dimension, device, kernel)
    engine = relaxation.engine
    zeros = np.zeros((len(positions), dimension))
    for cycle in range(cycles):
        relaxation.step(damp_every)
        engine.state.set_field("velocity", zeros)
        engine.integrator.derived_fields_current = False
        if log is not None and (cycle + 1) % 10 == 0:
            engine.refresh()
            rho = engine.get("density")
            log(f"glass {dimension}D {resolution}: cycle {cycle + 1}/{cycles}, t = {relaxation.time:.4g}, "
                f"density scatter {np.std(rho) / np.mean(rho):.4f}")
    return np.mod(engine.get("position"), 1.0)


def glass_positions(dimension: int, resolution: int, *, device=None, log=None, regenerate: bool = False) -> np.ndarray:
    """The cached glass of resolution^dimension particles in the unit box (made and written if missing)."""
    path = glass_path(dimension, resolution)
    if path.is_file() and not regenerate:
        with np.load(path) as data:
            if int(data["version"]) == GLASS_VERSION and data["positions"].shape == (resolution**dimension, dimension):
                return np.array(data["positions"], dtype=np.float64)
    positions = make_glass(dimension, resolution, device=device, log=log)
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_suffix(f".{os.getpid()}.tmp.npz")
    np.savez(temporary, positions=positions, version=GLASS_VERSION, dimension=dimension, resolution=resolution)
    temporary.replace(path)
    return positions


def box_positions(dimension: int, resolution: int, lattice: str, lower, size: float, **kwargs) -> np.ndarray:
    """resolution^dimension positions filling the box [lower, lower + size)^d: the cubic lattice (cell
    centres) or the cached glass scaled to the box."""
    lower = np.asarray(lower, dtype=np.float64).reshape(-1)
    if lattice == "cubic":
        spacing = size / resolution
        axes = [lower[k] + (np.arange(resolution) + 0.5) * spacing for k in range(dimension)]
        return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, dimension)
    if lattice == "glass":
        return lower + size * glass_positions(dimension, resolution, **kwargs)
    raise ValueError(f"lattice = {lattice!r}: cubic or glass")


__all__ = ["GLASS_VERSION", "box_positions", "glass_directory", "glass_path", "glass_positions", "glass_quality",
           "make_glass"]
