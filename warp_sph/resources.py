"""Size and resources of a run, known before anything is allocated.

    particle_count(config)       the particle count from the scene's own parameters (no particles made)
    estimate_memory(config, ...) what a run allocates: device state, the last-good copy, sort scratch,
                                 the neighbour grid, the gravity tree; on the host the scene's set-up
                                 arrays and the output buffers of a snapshot or checkpoint
    available_memory(device)     free host memory (MemAvailable, a cgroup limit, RLIMIT_AS/RLIMIT_DATA,
                                 WARP_SPH_MEMORY_LIMIT) and, for CUDA, the device's free memory
    check_memory(config, ...)    ConfigError (exit 2) naming scene.resolution, the count, the estimate,
                                 what is free and the largest resolution that fits
    output_plan(config, count)   snapshots, their disk and the checkpoints'; check_output_plan refuses
                                 more than output.max_snapshots
    time_per_step(config)        a timed sample of a small version of the scene (`warp-sph check`)

How the estimate is made: every per-particle array is counted from the run's state layout (the one
translation, physics/spec.py, applied to a small version of the scene: the layout does not depend
on the particle count), and so is the neighbour grid, whose cell count is scaled from the small
version (cells ~ 1 / h^d ~ N at a fixed box) and capped as neighbours.MAX_GRID_CELLS caps it. The
host side uses a per-particle bound on what a scene's set-up holds at its peak, measured with
tracemalloc on every lattice scene (tests/run/test_resources.py keeps the bound above the
measurement) and the copies a snapshot makes on its way to the file.
"""

from __future__ import annotations

import math
import os
import re
import resource
import time as wallclock
from dataclasses import dataclass, field

from .config import load_config
from .neighbours import MAX_GRID_CELLS
from .physics.solver import H_HEADROOM
from .physics.spec import plan_run
from .scenes import SCENES, build_scene
from .schema import ConfigError

MEMORY_LIMIT_VARIABLE = "WARP_SPH_MEMORY_LIMIT"
"""An environment variable that caps the memory a run may use (bytes, or with a K/M/G/T suffix):
below what the machine has free it is what the check compares with (also on a GPU)."""

SAMPLE_PARTICLES = 4096
"""The small version of a scene (layout, grid, timed sample) has at most about this many particles."""

HEADROOM_FRACTION = 0.05
HEADROOM_BYTES = 128 * 2**20
"""Kept free beyond the estimate: Warp's kernel compiler, Python and the loaded kernels need room too."""

QUICK_BYTES_PER_PARTICLE = 4096
"""Above what any run needs per particle (3D, float64, RK2, a gravity tree: ~1.5 KiB): a run whose
count times this (plus the largest grid) fits needs no detailed estimate."""

SETUP_FLOATS_PER_AXIS, SETUP_FLOATS = 6, 8
"""The host arrays a scene's set-up holds at its peak: (6 d + 8) float64 per particle. Measured peaks
(tracemalloc, ~2e4 particles): riemann_1d 74 B, sedov 116 B (2D) and 140 B (3D), kelvin_helmholtz 132 B,
noh 80 B, gresho 112 B, evrard and polytrope 122 B; the bound is 112, 160 and 208 B in 1D, 2D and 3D."""


OUTPUT_COPIES = 4
"""Copies of a snapshot's arrays alive while it is written. Estimates against the measured peak
resident memory of 3-step runs that write snapshots (CPU, beyond the memory after the imports):
Sod at 8.3e5 particles (float64) 546 MiB estimated, 460 MiB measured; Kelvin-Helmholtz at 3.7e5
(float32, adaptive h) 188 and 190 MiB; Sedov 3D at 2.6e5 (float32) 131 and 151 MiB: within 15 %
either way, the rest is what HEADROOM_BYTES keeps (libraries VTK loads at the first snapshot)."""


def _units(count: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB"):
        if abs(count) < 1024 or unit == "TiB":
            return f"{count:.0f} {unit}" if unit == "B" else f"{count:.3g} {unit}"
        count /= 1024.0
    return f"{count:.3g} TiB"


format_bytes = _units


def parse_bytes(text: str) -> int:
    """'2G', '512M', '1.5e9' -> bytes (binary multiples)."""
    match = re.fullmatch(r"\s*([0-9.eE+]+)\s*([kKmMgGtT]?)i?[bB]?\s*", text)
    if not match:
        raise ValueError(f"{text!r} is not a size (e.g. 4G, 512M, 1e9)")
    scale = {"": 1, "k": 2**10, "m": 2**20, "g": 2**30, "t": 2**40}[match.group(2).lower()]
    return int(float(match.group(1)) * scale)


# --- the particle count ------------------------------------------------------------------------


def particle_count(config) -> tuple[int, bool]:
    """(count, exact) for a validated config, from the scene's `particle_count` (no particles made)."""
    scene = SCENES[config.scene_type]
    return int(scene.particle_count(config)), not scene.count_is_estimate


def has_resolution(config) -> bool:
    return "resolution" in type(config.scene).model_fields


def with_resolution(config, resolution: int):
    """The same config at another scene.resolution (validated again)."""
    data = config.to_dict()
    data["scene"]["resolution"] = int(resolution)
    out = load_config(data)
    out._name = config.name
    return out


def _count_at(config, resolution: int) -> int:
    try:
        return particle_count(with_resolution(config, resolution))[0]
    except ConfigError:
        return 0


def largest_resolution(config, particles: float, lower: int = 1) -> int | None:
    """The largest scene.resolution whose particle count is <= `particles` (None if even `lower` has more)."""
    if not has_resolution(config):
        return None
    if _count_at(config, lower) > particles:
        return None
    hi = max(lower + 1, int(config.scene.resolution))
    while _count_at(config, hi) <= particles:
        lo, hi = hi, hi * 2
        if hi > 2**40:
            return lo
    lo = lower
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if _count_at(config, mid) <= particles:
            lo = mid
        else:
            hi = mid
    return lo


def minimum_resolution(config) -> int:
    """The least scene.resolution the scene accepts with the config's other keys."""
    scene = SCENES[config.scene_type]
    lowest = int(scene.min_resolution or 1)
    if scene.minimum_resolution is not None:
        lowest = max(lowest, int(scene.minimum_resolution(config)))
    return lowest


def step_cost_exponent(config) -> float:
    """How the cost of a step grows with the particle count N: N^2 with direct self-gravity (every pair
    is summed), else N (neighbour sweeps, and the tree's N log N taken as N)."""
    gravity = config.physics.gravity
    if gravity is not None and gravity.self_gravity and gravity.method == "direct":
        return 2.0
    return 1.0


def sample_config(config):
    """A small version of the scene: the largest resolution <= the config's with at most
    SAMPLE_PARTICLES particles and at least the scene's minimum resolution (the config itself when it
    is small already or has no resolution)."""
    if not has_resolution(config):
        return config
    count, _ = particle_count(config)
    if count <= SAMPLE_PARTICLES:
        return config
    lowest = minimum_resolution(config)
    resolution = largest_resolution(config, SAMPLE_PARTICLES, lower=lowest) or lowest
    return with_resolution(config, min(resolution, config.scene.resolution))


# --- memory ------------------------------------------------------------------------------------


@dataclass
class MemoryEstimate:
    particles: int
    device: str
    """The Warp device the state lives on ("cpu" or "cuda:N")."""
    parts: dict = field(default_factory=dict)
    """name -> (bytes, "device" | "host", transient): transient parts (the scene's set-up, the buffers
    of one snapshot) are not alive at the same time; the peak holds the largest of them."""
    fixed: dict = field(default_factory=dict)
    """name -> bytes of a part that does not grow with N (a neighbour grid at its cell cap)."""

    def _memory_of(self, where: str) -> str:
        # On the CPU device the device memory is host memory.
        return where if self.device.startswith("cuda") else "host"

    def on(self, memory: str) -> int:
        """Peak bytes in one memory, "host" or "device" (on the CPU device everything is "host")."""
        kept = sum(b for b, w, transient in self.parts.values() if self._memory_of(w) == memory and not transient)
        passing = [b for b, w, transient in self.parts.values() if self._memory_of(w) == memory and transient]
        return int(kept + max(passing, default=0))

    def fixed_on(self, memory: str) -> int:
        return int(sum(b for name, b in self.fixed.items() if self._memory_of(self.parts[name][1]) == memory))

    def total(self) -> int:
        return self.on("host") + (self.on("device") if self.device.startswith("cuda") else 0)

    def per_particle(self, memory: str) -> float:
        """Bytes per particle of the peak in `memory`, without the fixed parts."""
        return (self.on(memory) - self.fixed_on(memory)) / max(self.particles, 1)

    def describe(self) -> str:
        return ", ".join(f"{name} {_units(b)}" + (" (at set-up or output only)" if transient else "")
                         for name, (b, _, transient) in self.parts.items() if b > 0)


def _field_bytes(kind: str, dimension: int, scalar: int) -> int:
    return {"vector": scalar * dimension, "scalar": scalar, "int": 4, "tensor": scalar * dimension ** 2}[kind]


def _grid_cells(sample_initial, radius: float, cells_per_radius: int) -> int:
    """The cell count of the neighbour grid over the sample (NeighbourGrid's own rule, no allocation)."""
    domain = sample_initial.domain
    cell_target = radius / cells_per_radius
    dims = [1, 1, 1]
    first_periodic = next((a for a in range(domain.dimension) if domain.periodic[a]), None)
    if first_periodic is not None:
        cell_width = domain.lengths[first_periodic] / max(
            1, int(math.floor(domain.lengths[first_periodic] / (cell_target * (1.0 + 1e-6)))))
    else:
        cell_width = cell_target
    for axis in range(domain.dimension):
        length = domain.lengths[axis]
        if domain.periodic[axis]:
            dims[axis] = max(1, int(math.floor(length / (cell_target * (1.0 + 1e-6)))))
        else:
            dims[axis] = int(math.ceil(length / cell_width)) + 4
    return dims[0] * dims[1] * dims[2]


def estimate_memory(config, particles: int | None = None, sample=None, write_output: bool = True,
                    device: str | None = None) -> MemoryEstimate:
    """What a run of `config` allocates (see the module docstring). `sample`: the small version's
    InitialConditions, built here if not given; `device`: the resolved device name."""
    from .physics.gravity.tree import moment_count

    if particles is None:
        particles, _ = particle_count(config)
    if sample is None:
        sample = build_scene(sample_config(config)).initial_conditions
    n = int(particles)
    device = device or ("cpu" if config.run.device == "cpu" else config.run.device)
    plan = plan_run(config, sample)
    layout, spec = plan.layout, plan.spec
    d = layout.dimension
    scalar = 4 if layout.precision == "float32" else 8
    estimate = MemoryEstimate(particles=n, device=device)
    parts = estimate.parts

    state = sum(_field_bytes(f.kind, d, scalar) for f in layout.fields)
    persistent = [f for f in layout.fields if f.persistent]
    last_good = sum(_field_bytes(f.kind, d, scalar) for f in persistent) if write_output else 0
    # The sort keeps one spare array per dtype of the persistent fields.
    scratch = sum(_field_bytes(kind, d, scalar) for kind in {f.kind for f in persistent}) \
        if config.run.sort_interval > 0 else 0
    grid_scalar = 4 if layout.precision == "float32" else 8
    # HashGrid.reserve: point cells and ids, 2 x 1.5 N int32 each; plus the grid-space points.
    grid_points = 24 + 3 * grid_scalar
    from .smoothing import get_smoothing_kernel

    support = get_smoothing_kernel(config.smoothing.kernel).support
    h_max = float(sample.smoothing_lengths.max()) * (H_HEADROOM if spec.adaptive_h else 1.0)
    sample_n = sample.particle_count
    try:
        cells_sample = _grid_cells(sample, support * h_max, config.run.grid_cells_per_radius)
    except (ValueError, ZeroDivisionError):
        cells_sample = sample_n
    cells = min(MAX_GRID_CELLS, int(math.ceil(cells_sample * n / max(sample_n, 1))))
    # Adaptive h replaces the grid while the old one is alive: two grids at that moment.
    grids = 2 if spec.adaptive_h else 1
    tree = 0
    if spec.gravity is not None and spec.gravity.self_gravity and spec.gravity.method == "tree":
        mc = moment_count(d)
        tree = 16 + 8 + (d * scalar + scalar) + 2 * mc * 8 + mc * 8 + 8 + 4 + 4 + (d + 2 + d * d) * scalar
    # Host: the initial conditions the engine keeps (positions, velocities, masses, entropies, h,
    # frozen); while the scene is built, its peak temporaries and the per-field copies into the state.
    kept = (2 * d + 3) * 8 + 1
    setup = (SETUP_FLOATS_PER_AXIS * d + SETUP_FLOATS) * 8 + 2 * d * 8
    # A snapshot: each field fetched (a copy, then ordered by id), padded to 3 components, copied
    # into VTK and compressed: about four copies of the snapshot's arrays (measured with the peak RSS,
    # see OUTPUT_COPIES); a checkpoint copies the saved state once.
    snapshot = snapshot_bytes_per_particle(config, layout)
    saved = sum(_field_bytes(f.kind, d, scalar) for f in layout.fields if f.saved)
    output = max(OUTPUT_COPIES * snapshot, saved + snapshot) if write_output else 2 * snapshot

    parts["particle state"] = (state * n, "device", False)
    parts["last-good copy"] = (last_good * n, "device", False)
    parts["sort scratch"] = (scratch * n, "device", False)
    parts["neighbour grid"] = (grids * (grid_points * n + 8 * cells), "device", False)
    if cells >= MAX_GRID_CELLS:
        estimate.fixed["neighbour grid"] = grids * 8 * cells
    parts["gravity tree"] = (tree * n, "device", False)
    parts["initial conditions"] = (kept * n, "host", False)
    parts["scene set-up"] = (setup * n, "host", True)
    if SCENES[config.scene_type].setup_evaluates:
        # The scene evaluates an engine of its own particles (the stratified ones' SPH density).
        parts["set-up evaluation"] = ((state + grid_points) * n + 8 * cells, "device", True)
    parts["output buffers"] = (output * n, "host", True)
    return estimate


def snapshot_bytes_per_particle(config, layout=None) -> int:
    """Bytes per particle of one .vtp snapshot before compression: points and velocity as 3 components,
    density, pressure, entropy, internal energy, mass, h in the run's precision, the int32 id, frozen."""
    scalar = 4 if config.run.precision == "float32" else 8
    frozen = 1 if layout is None or layout.has("frozen") else 0
    return 3 * 8 + 3 * scalar + 6 * scalar + 4 + frozen * 4


# --- free memory -------------------------------------------------------------------------------


def _read(path: str) -> str | None:
    try:
        with open(path, encoding="ascii") as f:
            return f.read().strip()
    except OSError:
        return None


def _proc_status(key: str) -> int | None:
    text = _read("/proc/self/status")
    if text is None:
        return None
    match = re.search(rf"^{key}:\s+(\d+)\s*kB", text, flags=re.M)
    return int(match.group(1)) * 1024 if match else None


def _cgroup_limits() -> list[tuple[int, str]]:
    out = []
    membership = _read("/proc/self/cgroup") or ""
    paths = []
    for line in membership.splitlines():
        parts = line.split(":", 2)
        if len(parts) == 3 and parts[0] == "0":
            paths.append("/sys/fs/cgroup" + parts[2].rstrip("/"))
    paths.append("/sys/fs/cgroup")
    for base in paths:
        limit, used = _read(f"{base}/memory.max"), _read(f"{base}/memory.current")
        if limit and limit != "max" and used is not None:
            out.append((int(limit) - int(used), f"the cgroup memory limit ({_units(int(limit))}, {base}/memory.max)"))
            break
    limit, used = _read("/sys/fs/cgroup/memory/memory.limit_in_bytes"), _read(
        "/sys/fs/cgroup/memory/memory.usage_in_bytes")
    if limit and used and int(limit) < 2**60:
        out.append((int(limit) - int(used), f"the cgroup (v1) memory limit ({_units(int(limit))})"))
    return out


def host_memory_available() -> tuple[int, str]:
    """(bytes this process may still allocate on the host, what limits it)."""
    candidates = []
    meminfo = _read("/proc/meminfo")
    if meminfo:
        match = re.search(r"^MemAvailable:\s+(\d+)\s*kB", meminfo, flags=re.M)
        if match:
            candidates.append((int(match.group(1)) * 1024, "available host memory (MemAvailable)"))
    if not candidates:
        try:
            candidates.append((os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"), "free host memory"))
        except (ValueError, OSError, AttributeError):
            pass
    candidates += _cgroup_limits()
    for limit, status, name in ((resource.RLIMIT_AS, "VmSize", "RLIMIT_AS"),
                                (resource.RLIMIT_DATA, "VmData", "RLIMIT_DATA")):
        soft, _ = resource.getrlimit(limit)
        if soft != resource.RLIM_INFINITY:
            used = _proc_status(status) or 0
            candidates.append((soft - used, f"the {name} limit ({_units(soft)}, {_units(used)} in use)"))
    override = os.environ.get(MEMORY_LIMIT_VARIABLE)
    if override:
        candidates.append((parse_bytes(override), f"{MEMORY_LIMIT_VARIABLE}={override}"))
    if not candidates:
        return 2**62, "unknown (no limit found)"
    return min(candidates, key=lambda c: c[0])


def available_memory(device) -> dict[str, tuple[int, str]]:
    """{"host": (bytes, why)} and, for a CUDA device, {"device": (bytes, why)}."""
    out = {"host": host_memory_available()}
    if getattr(device, "is_cuda", False):
        free = int(device.free_memory)
        why = f"free memory of {device} ({device.name})"
        override = os.environ.get(MEMORY_LIMIT_VARIABLE)
        if override and parse_bytes(override) < free:
            free, why = parse_bytes(override), f"{MEMORY_LIMIT_VARIABLE}={override}"
        out["device"] = (free, why)
    return out


def _usable(free: int) -> int:
    return int(free - HEADROOM_FRACTION * max(free, 0) - HEADROOM_BYTES)


SUGGESTION_MARGIN = 0.9
"""The resolution an out-of-memory message suggests uses this share of the memory left."""


def check_memory(config, device, write_output: bool = True, particles: int | None = None) -> MemoryEstimate | None:
    """Raise ConfigError if the run cannot fit in the free memory of `device` (a Warp device); returns the
    detailed estimate when one was made (None when the count alone shows that it fits)."""
    if particles is None:
        particles, _ = particle_count(config)
    free = available_memory(device)
    quick = particles * QUICK_BYTES_PER_PARTICLE + 2 * 8 * MAX_GRID_CELLS + HEADROOM_BYTES
    if all(quick <= _usable(b) for b, _ in free.values()):
        return None
    estimate = estimate_memory(config, particles, write_output=write_output, device=str(device))
    for memory, (available, why) in free.items():
        needed = estimate.on(memory)
        if needed <= _usable(available):
            continue
        where = "on the host" if memory == "host" else f"on {device}"
        budget = _usable(available) - estimate.fixed_on(memory)
        share = estimate.per_particle(memory)
        # 10 % below the edge: what a process has in use before it allocates (imports, threads, the
        # address space a limit counts) differs between a `check` and a `run` of the same config.
        largest = largest_resolution(config, SUGGESTION_MARGIN * budget / share) if share > 0 and budget > 0 else None
        if has_resolution(config):
            key, value = "scene.resolution", config.scene.resolution
            hint = (f"the largest scene.resolution that fits is {largest}" if largest else
                    "even the smallest resolution does not fit")
        else:
            key = "scene.file" if hasattr(config.scene, "file") else "scene"
            value = getattr(config.scene, "file", config.scene_type)
            hint = f"at most ~{int(max(budget, 0) / share):,} particles fit" if share > 0 else ""
        raise ConfigError(key, value, "", message=(
            f"config key '{key}' = {value!r}: {particles:,} particles need an estimated {_units(needed)} {where} "
            f"({estimate.describe()}), but only {_units(max(available, 0))} is free ({why}; "
            f"{_units(HEADROOM_BYTES)} + {HEADROOM_FRACTION:.0%} kept in reserve); {hint}"))
    return estimate


# --- output ------------------------------------------------------------------------------------


@dataclass
class OutputPlan:
    snapshots: int
    snapshot_bytes: int
    checkpoints: int
    checkpoint_bytes: int


def snapshot_count(config) -> int:
    """Output times from t = 0 to t_end: the multiples of output.interval and t_end itself."""
    interval, t_end = config.output_interval, config.time.t_end
    multiples = math.floor(t_end / interval * (1.0 + 1e-12) + 1e-9)
    on_end = abs(multiples * interval - t_end) <= 1e-9 * max(t_end, interval)
    return multiples + 1 + (0 if on_end else 1)


def output_plan(config, particles: int, layout=None) -> OutputPlan:
    from .checkpoint import KEEP

    scalar = 4 if config.run.precision == "float32" else 8
    d_guess = 3
    saved = (layout.bytes_per_particle() if layout is not None else (6 * d_guess + 10) * scalar)
    return OutputPlan(snapshot_count(config), snapshot_bytes_per_particle(config, layout) * particles,
                      KEEP, saved * particles)


def check_output_plan(config, particles: int) -> OutputPlan:
    """ConfigError naming output.interval for plans of more snapshots than output.max_snapshots."""
    plan = output_plan(config, particles)
    limit = config.output.max_snapshots
    if plan.snapshots > limit:
        raise ConfigError("output.interval", config.output_interval, "", message=(
            f"config key 'output.interval' = {config.output_interval!r}: plans {plan.snapshots:,} snapshots "
            f"(time.t_end = {config.time.t_end!r}), about {_units(plan.snapshots * plan.snapshot_bytes)} of "
            f"snapshot files for {particles:,} particles, and every one a stop the time step must land on; "
            f"that is more than output.max_snapshots = {limit}: raise output.interval, or raise "
            f"output.max_snapshots if you mean it"))
    return plan


# --- time --------------------------------------------------------------------------------------


@dataclass
class StepTiming:
    particles: int
    """Particles of the timed sample."""
    steps: int
    seconds: float
    dt: float
    """The sample's last time step."""

    @property
    def rate(self) -> float:
        """particle-steps per second of the sample."""
        return self.steps * self.particles / self.seconds if self.seconds > 0 else math.inf


def time_per_step(config, device=None, min_seconds: float = 0.3, max_steps: int = 200, sim=None) -> StepTiming:
    """Time steps of the small version of the scene (sample_config; or `sim`, a Simulation of it, as the
    run would build it) on `device`, after warm-up steps that compile the kernels (a sort every
    run.sort_interval steps included)."""
    from .simulation import Simulation

    small = sample_config(config) if sim is None else sim.config
    if sim is None:
        scene = build_scene(small)
        sim = Simulation(scene.initial_conditions, small, device=device, scene=scene)
    sim.step(max(2, small.run.sort_interval + 1))
    steps, start = 0, wallclock.perf_counter()
    batch = max(1, small.run.check_interval)
    while steps < max_steps and wallclock.perf_counter() - start < min_seconds:
        sim.step(batch)
        steps += batch
    return StepTiming(sim.state.particle_count, steps, wallclock.perf_counter() - start, sim.dt)
