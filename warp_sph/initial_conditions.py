"""What a scene makes: the box, the particles at t = 0 and what is known about them (numpy only).

    Domain              the box: lower and upper corners, periodic flag per axis
    InitialConditions   positions, velocities, masses, entropies, smoothing lengths (validated arrays)
    Scene               initial conditions, an exact solution if there is one, and scene information

Scenes (warp_sph.scenes) build these from their config table; the Engine turns them into device state.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Domain:
    lower: tuple[float, ...]
    upper: tuple[float, ...]
    periodic: tuple[bool, ...]

    def __post_init__(self):
        if not (len(self.lower) == len(self.upper) == len(self.periodic)):
            raise ValueError("domain lower, upper and periodic must have one entry per dimension")
        for axis, (lo, hi) in enumerate(zip(self.lower, self.upper)):
            if not hi > lo:
                raise ValueError(f"domain axis {axis}: upper {hi} must be greater than lower {lo}")

    @property
    def dimension(self) -> int:
        return len(self.lower)

    @property
    def lengths(self) -> tuple[float, ...]:
        return tuple(hi - lo for lo, hi in zip(self.lower, self.upper))

    def wrap_numpy(self, positions: np.ndarray) -> np.ndarray:
        """Map positions into the box along periodic axes (numpy reference)."""
        out = np.array(positions, dtype=np.float64, copy=True).reshape(len(positions), self.dimension)
        for axis, periodic in enumerate(self.periodic):
            if periodic:
                out[:, axis] = self.lower[axis] + np.mod(out[:, axis] - self.lower[axis], self.lengths[axis])
        return out

    def displacement_numpy(self, xi: np.ndarray, xj: np.ndarray) -> np.ndarray:
        """Minimum-image xi - xj (numpy reference for tests)."""
        d = np.asarray(xi, dtype=np.float64) - np.asarray(xj, dtype=np.float64)
        for axis, periodic in enumerate(self.periodic):
            if periodic:
                length = self.lengths[axis]
                d[..., axis] -= length * np.round(d[..., axis] / length)
        return d


class InitialConditionsError(ValueError):
    """A particle array is invalid: `array` names it, `index` the first bad particle, `value` its value."""

    def __init__(self, message: str, array: str, index: int | None = None, value=None):
        super().__init__(message)
        self.array = array
        self.index = index
        self.value = value


@dataclass
class InitialConditions:
    """Particle data at t = 0. Shapes: positions and velocities (N, d); the rest (N,)."""

    positions: np.ndarray
    velocities: np.ndarray
    masses: np.ndarray
    entropies: np.ndarray
    smoothing_lengths: np.ndarray
    domain: Domain
    frozen: np.ndarray | None = None
    extra: dict = field(default_factory=dict)
    """Scene-specific information (e.g. the exact solution's parameters) for analysis and output."""
    internal_energies: np.ndarray | None = None
    """Optional specific internal energies u_i (N,). When given, the entropies are replaced once at
    t = 0 by A_i = (gamma - 1) u_i / rho_i^(gamma - 1) with the SPH density of the initial positions
    (the GADGET-2 convention for initial conditions given in u), so that E_th(0) = sum m_i u_i exactly;
    `entropies` then only needs to be a valid placeholder."""
    pressures: np.ndarray | None = None
    """Optional pressures P_i (N,), the same way: A_i = P_i / rho_i^gamma with the SPH density at t = 0."""

    def __post_init__(self):
        d = self.domain.dimension
        self.positions = _as_2d(self.positions, d, "positions")
        n = len(self.positions)
        self.velocities = _as_2d(self.velocities, d, "velocities")
        self.masses = _as_1d(self.masses, n, "masses")
        self.entropies = _as_1d(self.entropies, n, "entropies")
        self.smoothing_lengths = _as_1d(self.smoothing_lengths, n, "smoothing_lengths")
        if len(self.velocities) != n:
            raise ValueError(f"velocities: expected {n} rows (one per particle), got {len(self.velocities)}")
        if self.internal_energies is not None:
            self.internal_energies = _as_1d(self.internal_energies, n, "internal_energies")
            bad = np.flatnonzero(~(np.isfinite(self.internal_energies) & (self.internal_energies >= 0)))
            if len(bad):
                raise ValueError(f"internal_energies[{bad[0]}] = {self.internal_energies[bad[0]]}: must be finite "
                                 f"and >= 0 ({len(bad)} particles fail)")
        if self.pressures is not None:
            if self.internal_energies is not None:
                raise ValueError("give internal_energies or pressures, not both")
            self.pressures = _as_1d(self.pressures, n, "pressures")
            bad = np.flatnonzero(~(np.isfinite(self.pressures) & (self.pressures >= 0)))
            if len(bad):
                raise InitialConditionsError(f"pressures[{bad[0]}] = {self.pressures[bad[0]]}: must be finite and >= 0 "
                                             f"({len(bad)} particles fail)", "pressures", int(bad[0]),
                                             self.pressures[bad[0]])
        if self.frozen is not None:
            self.frozen = np.asarray(self.frozen, dtype=bool).reshape(-1)
            if len(self.frozen) != n:
                raise ValueError(f"frozen: expected {n} entries, got {len(self.frozen)}")
        if n == 0:
            raise ValueError("initial conditions hold no particles: at least 1 is needed")
        for name in ("positions", "velocities", "masses", "entropies", "smoothing_lengths"):
            values = getattr(self, name)
            bad = np.flatnonzero(~np.isfinite(values).reshape(n, -1).all(axis=1))
            if len(bad):
                raise InitialConditionsError(f"{name}[{bad[0]}] = {values[bad[0]]}: must be finite", name,
                                             int(bad[0]), values[bad[0]])
        for name, allowed, ok in (
            ("masses", "> 0", self.masses > 0),
            ("entropies", ">= 0", self.entropies >= 0),
            ("smoothing_lengths", "> 0", self.smoothing_lengths > 0),
        ):
            bad = np.flatnonzero(~ok)
            if len(bad):
                raise InitialConditionsError(
                    f"{name}[{bad[0]}] = {getattr(self, name)[bad[0]]}: must be {allowed} ({len(bad)} particles fail)",
                    name, int(bad[0]), getattr(self, name)[bad[0]])

    @property
    def particle_count(self) -> int:
        return len(self.positions)


def _as_2d(values, dimension: int, name: str) -> np.ndarray:
    a = np.asarray(values, dtype=np.float64)
    if a.ndim == 1 and dimension == 1:
        a = a.reshape(-1, 1)
    if a.ndim != 2 or a.shape[1] != dimension:
        raise ValueError(f"{name}: expected shape (N, {dimension}), got {a.shape}")
    return a


def _as_1d(values, count: int, name: str) -> np.ndarray:
    a = np.asarray(values, dtype=np.float64)
    if a.ndim == 0:
        a = np.full(count, float(a))
    if a.shape != (count,):
        raise ValueError(f"{name}: expected shape ({count},), got {a.shape}")
    return a


@dataclass
class Scene:
    """What a scene builds: particles, not solver settings."""

    initial_conditions: InitialConditions
    exact_solution: object | None = None
    """An object with sample(x, t) -> (density, velocity, pressure), for 1D scenes that have one."""
    info: dict = field(default_factory=dict)
    """Scene-specific values for analysis (profiles, centres, growth rates...)."""
    config: object | None = None
    """The validated config it was built from (set by warp_sph.scenes.build_scene)."""
    description: str = ""
