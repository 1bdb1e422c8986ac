"""Reference solutions of the self-gravitating scenes: the Evrard (1988) sphere and the Lane-Emden
n = 1 polytrope, plus the helpers the validation uses on them (energies against time, binned
density error). numpy only, except `energy_history`, which drives a Simulation it is given.

Evrard collapse (Evrard, A. E. 1988, MNRAS 235, 911; the set-up of Hernquist & Katz 1989 and
Springel 2005, MNRAS 364, 1105): a gas sphere of mass M and radius R at rest with

    rho(r) = M / (2 pi R^2 r)   (r < R),   M(r) = M (r / R)^2,   u = 0.05 G M / R,   gamma = 5/3,

so that W = -int_0^R G M(r) dM(r) / r = -(2/3) G M^2 / R, E_th = 0.05 G M^2 / R and
E = -0.617 G M^2 / R (docs/references.md). A uniform sphere (M(r0) = M (r0/R)^3) maps onto it by
r = R (r0 / R)^(3/2).

Lane-Emden n = 1 polytrope (Chandrasekhar 1939, ch. IV): P = K rho^2 in hydrostatic equilibrium,

    rho(r) = rho_c sin(xi) / xi,   xi = r / alpha,   alpha^2 = K / (2 pi G),   R = pi alpha,
    M(r) = 4 pi alpha^3 rho_c (sin xi - xi cos xi),   M = 4 pi^2 alpha^3 rho_c,

hence, for given M and R: alpha = R / pi, K = 2 G R^2 / pi, rho_c = pi M / (4 R^3) (= (pi^2 / 3)
times the mean density), and W = -(3/4) G M^2 / R (the n = 1 case of -3/(5 - n) G M^2 / R). The
dynamical time used by the validation is t_dyn = 1 / sqrt(G rho_mean), rho_mean = 3 M / (4 pi R^3).
"""

from __future__ import annotations

import math

import numpy as np

from ._inputs import real_number as _real

__all__ = [
    "EVRARD_LITERATURE",
    "LaneEmden1",
    "energy_extrema",
    "energy_history",
    "evrard_density",
    "evrard_enclosed_mass",
    "evrard_potential_energy",
    "evrard_radius",
    "evrard_reference_1d",
    "polytrope_density_error",
]


def _positive(value, name: str) -> float:
    v = _real(value, name)
    if v <= 0.0:
        raise ValueError(f"{name} must be > 0, got {v!r}")
    return v


def _radii(r) -> np.ndarray:
    arr = np.asarray(r, dtype=float)
    if not np.all(np.isfinite(arr)) or np.any(arr < 0.0):
        raise ValueError("r must be finite and >= 0")
    return arr


# ------------------------------------------------------------------------------------ Evrard
EVRARD_LITERATURE = {
    "potential_energy_min": -2.9, "potential_energy_min_time": 1.1,
    "thermal_energy_max": 1.5, "kinetic_energy_max": (1.0, 1.1), "kinetic_energy_max_time": 1.0,
    "total_energy_drift": 0.01,
    "source": "approximate values of the published energy curves (Evrard 1988; Springel 2005, GADGET-2; "
              "Price & Monaghan 2007) as quoted in docs/references.md for M = R = G = 1; not checked against the papers "
              "here, and not matched by the converged 1D reference (evrard_reference_1d). Exact: W(0) = -2/3, "
              "E = -0.617 (docs/references.md).",
}
"""Reference values of the Evrard energies (G = M = R = 1) for reports; see `source`."""


def evrard_density(r, mass: float = 1.0, radius: float = 1.0) -> np.ndarray:
    """rho(r) = M / (2 pi R^2 r) inside R, 0 outside (inf at r = 0)."""
    r = _radii(r)
    mass, radius = _positive(mass, "mass"), _positive(radius, "radius")
    with np.errstate(divide="ignore"):
        return np.where(r < radius, mass / (2.0 * math.pi * radius**2 * r), 0.0)


def evrard_enclosed_mass(r, mass: float = 1.0, radius: float = 1.0) -> np.ndarray:
    """M(r) = M (r / R)^2 inside R, M outside."""
    r = _radii(r)
    mass, radius = _positive(mass, "mass"), _positive(radius, "radius")
    return mass * np.minimum(r / radius, 1.0) ** 2


def evrard_radius(mass_fraction) -> np.ndarray:
    """Radius (in units of R) enclosing `mass_fraction` of the mass: sqrt(q)."""
    q = np.asarray(mass_fraction, dtype=float)
    if np.any(~np.isfinite(q)) or np.any(q < 0.0) or np.any(q > 1.0):
        raise ValueError("mass_fraction must lie in [0, 1]")
    return np.sqrt(q)


def evrard_potential_energy(mass: float = 1.0, radius: float = 1.0, G: float = 1.0) -> float:
    """W = -(2/3) G M^2 / R of the rho ~ 1/r sphere."""
    mass, radius, G = _positive(mass, "mass"), _positive(radius, "radius"), _positive(G, "G")
    return -2.0 / 3.0 * G * mass**2 / radius


def evrard_reference_1d(shells: int = 800, t_end: float = 3.0, sample_interval: float = 0.01,
                        internal_energy: float = 0.05, gamma: float = 5.0 / 3.0, cfl: float = 0.3,
                        quadratic_viscosity: float = 2.0, linear_viscosity: float = 0.3) -> dict[str, np.ndarray]:
    """Energies of the Evrard collapse (M = R = G = 1) from a spherically symmetric Lagrangian
    hydro solver: the 1D reference against which the 3D SPH runs are compared (the role of the 1D
    PPM runs of Steinmetz & Mueller 1993).

    `shells` equal-mass shells between interfaces r_0 = 0 < r_1 < ... < r_N (initially
    r_i = sqrt(i / N), so M(r) = r^2 exactly); velocities live on the interfaces, density and u in
    the shells. Interface i (mass m_i^n = (m_(i-1) + m_i) / 2, enclosed mass M_i) obeys

        dv_i/dt = 4 pi r_i^2 (P~_(i-1) - P~_i) / m_i^n - G M_i / r_i^2,   P~ = P + q,  P = (gamma-1) rho u
        du_j/dt = -P~_j dV_j/dt / m_j,   q_j = rho_j (C_q^2 dv_j^2 + C_l c_j |dv_j|) when dv_j < 0

    (von Neumann-Richtmyer viscosity, dv_j = v_(j+1) - v_j; vacuum outside: P~_N = 0). The
    gravitational energy W = -sum_i G M_i m_i^n / r_i is the potential of exactly these forces, so the
    semi-discrete scheme conserves K + U + W; the kick-drift-kick steps with a time-centred work term
    keep it to ~1e-4 (measured: 6e-5 at 800 shells). Converged: 800 and 1600 shells give
    W_min = -2.536 / -2.543 (t = 1.05), U_max = 1.753 / 1.758 (t = 1.07), K_max = 0.448 / 0.450
    (t = 0.88); C_q = 1, C_l = 0.1 gives the same to 0.5 %. Returns the energy_history dict plus
    "shells". numpy only; about 3 s for 800 shells to t = 3.
    """
    if shells < 50:
        raise ValueError(f"shells = {shells}: use at least 50")
    G = 1.0
    m = np.full(shells, 1.0 / shells)
    enclosed = np.concatenate([[0.0], np.cumsum(m)])
    r = np.sqrt(enclosed / enclosed[-1])
    v = np.zeros(shells + 1)
    node_mass = np.zeros(shells + 1)
    node_mass[1:] += 0.5 * m
    node_mass[:-1] += 0.5 * m
    u = np.full(shells, float(internal_energy))

    def volumes(radii):
        return 4.0 * math.pi / 3.0 * (radii[1:] ** 3 - radii[:-1] ** 3)

    def forces(radii, velocity, energy):
        rho = m / volumes(radii)
        pressure = (gamma - 1.0) * rho * energy
        c = np.sqrt(gamma * np.maximum(pressure, 0.0) / rho)
        dv = velocity[1:] - velocity[:-1]
        q = np.where(dv < 0.0, rho * (quadratic_viscosity**2 * dv**2 - linear_viscosity * c * dv), 0.0)
        total = pressure + q
        a = np.zeros_like(radii)
        inner = total
        outer = np.concatenate([total[1:], [0.0]])
        a[1:] = 4.0 * math.pi * radii[1:] ** 2 * (inner - outer) / node_mass[1:] - G * enclosed[1:] / radii[1:] ** 2
        return a, total, c, dv

    def energies(radii, velocity, energy):
        return (0.5 * np.sum(node_mass[1:] * velocity[1:] ** 2), float(np.sum(m * energy)),
                -G * float(np.sum(enclosed[1:] * node_mass[1:] / radii[1:])))

    t, next_sample, rows = 0.0, 0.0, []
    a, total, c, dv = forces(r, v, u)
    while True:
        if t >= next_sample - 1e-12:
            rows.append((t,) + energies(r, v, u))
            next_sample += sample_interval
        if t >= t_end - 1e-12:
            break
        dt = cfl * float(np.min((r[1:] - r[:-1]) / (c + 2.0 * np.abs(np.minimum(dv, 0.0)) + 1e-300)))
        dt = min(dt, next_sample - t, t_end - t)
        v_half = v + 0.5 * dt * a
        v_half[0] = 0.0
        r_new = r + dt * v_half
        if np.any(np.diff(r_new) <= 0.0):
            raise FloatingPointError(f"shells crossed at t = {t:.4f}: use more shells or a smaller cfl")
        dV = volumes(r_new) - volumes(r)
        # Work term centred in time: predict u with the old P~, correct with the mean of old and new.
        _, predicted, _, _ = forces(r_new, v_half, u - total * dV / m)
        u = u - 0.5 * (total + predicted) * dV / m
        r = r_new
        a, total, c, dv = forces(r, v_half, u)
        v = v_half + 0.5 * dt * a
        v[0] = 0.0
        a, total, c, dv = forces(r, v, u)
        t += dt
        if not np.all(np.isfinite(u)) or np.any(u < 0.0):
            raise FloatingPointError(f"non-physical internal energy at t = {t:.4f}: use more shells")
    data = np.array(rows)
    out = {"time": data[:, 0], "kinetic": data[:, 1], "thermal": data[:, 2], "potential": data[:, 3]}
    out["total"] = out["kinetic"] + out["thermal"] + out["potential"]
    out["shells"] = shells
    return out


def energy_extrema(history: dict) -> dict[str, float]:
    """Minimum of the potential and maxima of the kinetic and thermal energy, with their times, and
    the largest relative total-energy change max_t |E(t) - E(0)| / |E(0)| of an energy history."""
    t = np.asarray(history["time"])
    out = {}
    for key, name, pick in (("potential", "potential_energy_min", np.argmin),
                            ("kinetic", "kinetic_energy_max", np.argmax),
                            ("thermal", "thermal_energy_max", np.argmax)):
        values = np.asarray(history[key])
        k = int(pick(values))
        out[name] = float(values[k])
        out[name + "_time"] = float(t[k])
    total = np.asarray(history["total"])
    out["energy_drift_max"] = float(np.max(np.abs(total - total[0])) / abs(total[0]))
    out["energy_drift_end"] = float((total[-1] - total[0]) / abs(total[0]))
    return out


# ------------------------------------------------------------------------------------ polytrope
class LaneEmden1:
    """The n = 1 polytrope of mass M and radius R (gravitational constant G): see the module docstring."""

    def __init__(self, mass: float = 1.0, radius: float = 1.0, G: float = 1.0):
        self.mass = _positive(mass, "mass")
        self.radius = _positive(radius, "radius")
        self.G = _positive(G, "G")
        self.alpha = self.radius / math.pi
        self.K = 2.0 * math.pi * self.G * self.alpha**2
        self.central_density = self.mass / (4.0 * math.pi**2 * self.alpha**3)
        self.mean_density = 3.0 * self.mass / (4.0 * math.pi * self.radius**3)
        self.dynamical_time = 1.0 / math.sqrt(self.G * self.mean_density)
        self.potential_energy = -0.75 * self.G * self.mass**2 / self.radius

    def density(self, r) -> np.ndarray:
        """rho_c sin(xi) / xi inside R, 0 outside."""
        xi = _radii(r) / self.alpha
        theta = np.where(xi > 0.0, np.sin(xi) / np.where(xi > 0.0, xi, 1.0), 1.0)
        return np.where(xi < math.pi, self.central_density * theta, 0.0)

    def pressure(self, r) -> np.ndarray:
        return self.K * self.density(r) ** 2

    def enclosed_mass(self, r) -> np.ndarray:
        """4 pi alpha^3 rho_c (sin xi - xi cos xi), M beyond R."""
        xi = np.minimum(_radii(r) / self.alpha, math.pi)
        return 4.0 * math.pi * self.alpha**3 * self.central_density * (np.sin(xi) - xi * np.cos(xi))

    def radius_of_mass_fraction(self, mass_fraction, iterations: int = 64) -> np.ndarray:
        """The radius enclosing `mass_fraction` of M: (sin xi - xi cos xi) / pi = q solved for xi in
        [0, pi] by bisection (the left side grows monotonically: its derivative is xi sin xi / pi).
        64 halvings of [0, pi] reach double precision."""
        q = np.asarray(mass_fraction, dtype=float)
        if np.any(~np.isfinite(q)) or np.any(q < 0.0) or np.any(q > 1.0):
            raise ValueError("mass_fraction must lie in [0, 1]")
        lo = np.zeros_like(q)
        hi = np.full_like(q, math.pi)
        for _ in range(iterations):
            mid = 0.5 * (lo + hi)
            below = (np.sin(mid) - mid * np.cos(mid)) / math.pi < q
            lo = np.where(below, mid, lo)
            hi = np.where(below, hi, mid)
        return 0.5 * (lo + hi) * self.alpha


def polytrope_density_error(r, density, profile: LaneEmden1, bins: int, r_max_fraction: float = 0.8):
    """Binned relative L1 error of an SPH density against the Lane-Emden profile.

    Particles with r < r_max_fraction R go into `bins` equal-width radial bins; per bin the mean SPH
    density and the mean exact density of the same particles (so that a steep bin is not biased by
    where its centre lies) are compared:

        L1_rel = sum_k |<rho>_k - <rho_exact>_k| / sum_k <rho_exact>_k     (empty bins skipped).

    The surface (r > r_max_fraction R, 4 % of the mass for 0.8) is left out: there rho -> 0 and every
    SPH estimate is smoothed over a kernel that reaches into vacuum. Returns (L1_rel, bin centres,
    binned SPH density, binned exact density, counts).
    """
    r = np.asarray(r, dtype=float).reshape(-1)
    density = np.asarray(density, dtype=float).reshape(-1)
    if bins < 1 or not 0.0 < r_max_fraction <= 1.0:
        raise ValueError(f"bins = {bins}, r_max_fraction = {r_max_fraction}: need bins >= 1 and 0 < fraction <= 1")
    r_max = r_max_fraction * profile.radius
    inside = r < r_max
    index = np.clip((r[inside] / r_max * bins).astype(np.int64), 0, bins - 1)
    counts = np.bincount(index, minlength=bins)
    sph = np.bincount(index, weights=density[inside], minlength=bins)
    exact = np.bincount(index, weights=profile.density(r[inside]), minlength=bins)
    filled = counts > 0
    with np.errstate(invalid="ignore", divide="ignore"):
        sph_mean = np.where(filled, sph / np.maximum(counts, 1), np.nan)
        exact_mean = np.where(filled, exact / np.maximum(counts, 1), np.nan)
    if not filled.any():
        error = math.nan
    else:
        error = float(np.sum(np.abs(sph_mean[filled] - exact_mean[filled])) / np.sum(exact_mean[filled]))
    centres = (np.arange(bins) + 0.5) * r_max / bins
    return error, centres, sph_mean, exact_mean, counts


# ------------------------------------------------------------------------------------ energies
def energy_history(sim, times, on_sample=None) -> dict[str, np.ndarray]:
    """Advance `sim` (a warp_sph Simulation with gravity) through increasing `times` and return
    {"time", "kinetic", "thermal", "potential", "total"} (numpy arrays) from sim.totals() at each.
    A time at or before the current one samples the current state. on_sample(sim) runs after each."""
    rows = []
    for t in times:
        if t > sim.time:
            sim.advance_to(float(t))
        e = sim.totals()
        rows.append((sim.time, e["kinetic_energy"], e["thermal_energy"], e.get("potential_energy", 0.0),
                     e["total_energy"]))
        if on_sample is not None:
            on_sample(sim)
    data = np.array(rows, dtype=float).reshape(-1, 5)
    return {key: data[:, k] for k, key in enumerate(("time", "kinetic", "thermal", "potential", "total"))}
