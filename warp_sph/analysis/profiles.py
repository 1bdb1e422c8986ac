"""Reference profiles for standard SPH validation problems: Gresho-Chan vortex, Noh implosion,
and the Kelvin-Helmholtz mode-amplitude diagnostic.

Gresho-Chan vortex (Gresho, P. M. & Chan, S. T. 1990, Int. J. Numer. Methods Fluids 11, 621;
setup as in Springel, V. 2010, MNRAS 401, 791, §8.3): a stationary, rigidly balanced vortex with
rho = 1, gamma = 5/3, centred in the periodic unit square::

    v_phi(r) = 5 r                      r < 0.2
               2 - 5 r                  0.2 <= r < 0.4
               0                        r >= 0.4
    P(r)     = 5 + 12.5 r^2                          r < 0.2
               9 + 12.5 r^2 - 20 r + 4 ln(5 r)       0.2 <= r < 0.4
               3 + 4 ln 2                            r >= 0.4

Both are continuous, and dP/dr = rho v_phi^2 / r (radial force balance) holds in every band.
Distances use the minimum-image convention of the periodic box (``box_size``, default 1).

Noh implosion (Noh, W. F. 1987, J. Comput. Phys. 72, 78): cold gas (p = 0) of density rho0
streaming radially inwards with speed |u0| in d = 1, 2, 3 dimensions (planar, cylindrical,
spherical).  A shock leaves the origin at u_s = (gamma - 1) |u0| / 2 (= 1/3 for gamma = 5/3)::

    r <  u_s t :  rho = rho0 ((gamma + 1) / (gamma - 1))^d,  u = 0,
                  p   = (gamma - 1) rho |u0|^2 / 2     (all kinetic energy thermalised)
    r >= u_s t :  rho = rho0 (1 + |u0| t / r)^(d - 1),   u = -|u0|,   p = 0

so the jump densities are 4, 16, 64 for gamma = 5/3, and the mass inside a radius R beyond the
shock equals the initial mass within R + |u0| t.

Kelvin-Helmholtz mode amplitude (McNally, C. P., Lyra, W. & Passy, J.-C. 2012, ApJS 201, 18,
§3): with interfaces at y = 0.25 and 0.75 in the unit box and k = 2 pi * wavenumber (4 pi for
their seeded wavenumber 2)::

    w_i = exp(-k |y_i - 0.25|)        (y_i <  0.5)
          exp(-k |(1 - y_i) - 0.25|)  (y_i >= 0.5)
    s = sum v_y,i V_i sin(k x_i) w_i,  c = sum v_y,i V_i cos(k x_i) w_i,  d = sum V_i w_i
    M = 2 sqrt((s / d)^2 + (c / d)^2)

For v_y = A sin(k x + phi), sampled uniformly in x, M = A for every phase phi.  The same k sets
the transverse weight (the decay of the linear eigenmode away from the interface).  The growth
rate is the least-squares slope of ln M against t over a chosen window.

numpy only.
"""

from __future__ import annotations

import math

import numpy as np

from ._inputs import real_number as _real

__all__ = [
    "gresho_azimuthal_velocity",
    "gresho_pressure_profile",
    "gresho_velocity",
    "gresho_pressure",
    "noh_shock_speed",
    "noh_solution",
    "kh_mode_amplitude",
    "fit_growth_rate",
]

def _gamma(gamma) -> float:
    g = _real(gamma, "gamma")
    if g <= 1.0:
        raise ValueError(f"gamma must be > 1, got {g!r}")
    return g


def _radii(r) -> np.ndarray:
    arr = np.asarray(r, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise ValueError("r must be finite")
    if np.any(arr < 0.0):
        raise ValueError(f"r must be >= 0, got min {float(arr.min())!r}")
    return arr


def _positions_2d(positions, name: str = "positions") -> np.ndarray:
    pos = np.asarray(positions, dtype=float)
    if pos.ndim != 2 or pos.shape[1] != 2:
        raise ValueError(f"{name} must have shape (N, 2), got {pos.shape}")
    if not np.all(np.isfinite(pos)):
        raise ValueError(f"{name} must be finite")
    return pos


def _out(a: np.ndarray):
    return a[()] if a.ndim == 0 else a


# ---------------------------------------------------------------------------- Gresho-Chan vortex
def gresho_azimuthal_velocity(r):
    """v_phi(r) of the Gresho-Chan vortex (continuous at r = 0.2 and 0.4)."""
    r = _radii(r)
    v = np.where(r < 0.2, 5.0 * r, np.where(r < 0.4, 2.0 - 5.0 * r, 0.0))
    return _out(v)


def gresho_pressure_profile(r):
    """P(r) of the Gresho-Chan vortex; dP/dr = rho v_phi^2 / r with rho = 1."""
    r = _radii(r)
    inner = 5.0 + 12.5 * r**2
    with np.errstate(divide="ignore"):
        ring = 9.0 + 12.5 * r**2 - 20.0 * r + 4.0 * np.log(5.0 * r)
    p = np.where(r < 0.2, inner, np.where(r < 0.4, ring, 3.0 + 4.0 * math.log(2.0)))
    return _out(p)


def _gresho_offsets(positions, centre, box_size):
    pos = _positions_2d(positions)
    c = np.asarray(centre, dtype=float)
    if c.shape != (2,) or not np.all(np.isfinite(c)):
        raise ValueError(f"centre must be two finite numbers, got {centre!r}")
    d = pos - c
    if box_size is not None:
        box = _real(box_size, "box_size")
        if box <= 0.0:
            raise ValueError(f"box_size must be > 0, got {box!r}")
        d = d - box * np.round(d / box)
    return d


def gresho_velocity(positions, centre=(0.5, 0.5), box_size: float | None = 1.0) -> np.ndarray:
    """(N, 2) velocity v_phi(r) e_phi of the vortex centred at ``centre`` (anticlockwise).

    Offsets use the minimum image of a periodic square of side ``box_size`` (None: no wrapping).
    The velocity at the centre itself is 0.
    """
    d = _gresho_offsets(positions, centre, box_size)
    r = np.hypot(d[:, 0], d[:, 1])
    vphi = gresho_azimuthal_velocity(r)
    # v_phi / r is 5 near the centre and finite everywhere; guard r = 0 explicitly.
    scale = np.divide(vphi, r, out=np.zeros_like(r), where=r > 0.0)
    return np.stack([-d[:, 1] * scale, d[:, 0] * scale], axis=1)


def gresho_pressure(positions, centre=(0.5, 0.5), box_size: float | None = 1.0) -> np.ndarray:
    """(N,) pressure of the vortex centred at ``centre`` (minimum-image distance as above)."""
    d = _gresho_offsets(positions, centre, box_size)
    return np.asarray(gresho_pressure_profile(np.hypot(d[:, 0], d[:, 1])))


# ---------------------------------------------------------------------------- Noh implosion
def noh_shock_speed(gamma: float = 5.0 / 3.0, speed: float = 1.0) -> float:
    """Outward shock speed u_s = (gamma - 1) |u0| / 2."""
    g = _gamma(gamma)
    u0 = _real(speed, "speed")
    if u0 <= 0.0:
        raise ValueError(f"speed must be > 0, got {u0!r}")
    return 0.5 * (g - 1.0) * u0


def noh_solution(r, t: float, dimension: int, gamma: float = 5.0 / 3.0, *, density: float = 1.0, speed: float = 1.0):
    """(density, radial velocity, pressure) of the Noh problem at radii ``r`` >= 0 and time t >= 0.

    ``density`` is rho0 and ``speed`` the inflow speed |u0| (the radial velocity is -|u0|
    outside the shock).  Points with r < u_s t are post-shock; r == 0 at t == 0 gets rho0.
    """
    if isinstance(dimension, bool) or not isinstance(dimension, (int, np.integer)) or int(dimension) not in (1, 2, 3):
        raise ValueError(f"dimension must be 1, 2 or 3, got {dimension!r}")
    d = int(dimension)
    g = _gamma(gamma)
    rho0 = _real(density, "density")
    if rho0 <= 0.0:
        raise ValueError(f"density must be > 0, got {rho0!r}")
    u_s = noh_shock_speed(g, speed)
    u0 = float(speed)
    t = _real(t, "t")
    if t < 0.0:
        raise ValueError(f"t must be >= 0, got {t!r}")
    r = _radii(r)

    post = r < u_s * t
    rho_post = rho0 * ((g + 1.0) / (g - 1.0)) ** d
    with np.errstate(divide="ignore", invalid="ignore"):
        compression = np.where(r > 0.0, 1.0 + u0 * t / np.where(r > 0.0, r, 1.0), 1.0)
    rho = np.where(post, rho_post, rho0 * compression ** (d - 1))
    vel = np.where(post, 0.0, -u0)
    pres = np.where(post, 0.5 * (g - 1.0) * rho_post * u0**2, 0.0)
    return _out(rho), _out(vel), _out(pres)


# ---------------------------------------------------------------------------- Kelvin-Helmholtz
def kh_mode_amplitude(positions, vy, volumes, wavenumber: int = 2) -> float:
    """McNally, Lyra & Passy (2012) amplitude M of the seeded KH mode from particle data.

    ``positions`` (N, 2) in the unit box with interfaces at y = 0.25, 0.75; ``vy`` (N,) the
    y velocities; ``volumes`` (N,) particle volumes (m / rho).  ``wavenumber`` n sets
    k = 2 pi n in both sin/cos(k x) and the transverse weight exp(-k |y - y_interface|).
    """
    pos = _positions_2d(positions)
    n = pos.shape[0]
    v = np.asarray(vy, dtype=float).reshape(-1)
    vol = np.asarray(volumes, dtype=float).reshape(-1)
    if v.shape != (n,):
        raise ValueError(f"vy must have shape ({n},), got {np.shape(vy)}")
    if vol.shape != (n,):
        raise ValueError(f"volumes must have shape ({n},), got {np.shape(volumes)}")
    if not np.all(np.isfinite(v)):
        raise ValueError("vy must be finite")
    if not np.all(np.isfinite(vol)) or np.any(vol < 0.0):
        raise ValueError("volumes must be finite and >= 0")
    k = 2.0 * math.pi * _real(wavenumber, "wavenumber")
    if k <= 0.0:
        raise ValueError(f"wavenumber must be > 0, got {wavenumber!r}")
    x, y = pos[:, 0], pos[:, 1]
    dist = np.where(y < 0.5, np.abs(y - 0.25), np.abs((1.0 - y) - 0.25))
    w = vol * np.exp(-k * dist)
    d = float(np.sum(w))
    if not d > 0.0:
        raise ValueError("volumes sum to zero: no particles carry weight")
    s = float(np.sum(v * np.sin(k * x) * w))
    c = float(np.sum(v * np.cos(k * x) * w))
    return 2.0 * math.hypot(s / d, c / d)


def shear_flow_fluctuation_energy(positions, velocities, masses, bins: int) -> float:
    """Kinetic energy of the motion about the mean shear flow: sum_i m_i |v_i - <v>(y_i)|^2 / 2, with
    <v>(y) the mass-weighted mean velocity of the `bins` equal strips in y of the unit box.

    In Kelvin-Helmholtz it holds the seeded mode and any particle noise; set against the mode's own
    energy it shows noise that a scheme's forces feed (an energy error, or heat turned into motion).
    """
    pos = _positions_2d(positions)
    v = np.asarray(velocities, dtype=float)
    m = np.asarray(masses, dtype=float).reshape(-1)
    if v.ndim != 2 or v.shape[0] != pos.shape[0] or m.shape != (pos.shape[0],):
        raise ValueError(f"velocities must have shape ({pos.shape[0]}, d) and masses ({pos.shape[0]},), "
                         f"got {v.shape} and {m.shape}")
    if int(bins) != bins or bins < 1:
        raise ValueError(f"bins must be a positive integer, got {bins!r}")
    strip = np.clip((np.mod(pos[:, 1], 1.0) * bins).astype(int), 0, bins - 1)
    strip_mass = np.bincount(strip, m, bins)
    mean = np.stack([np.bincount(strip, m * v[:, k], bins) for k in range(v.shape[1])], axis=1)
    mean /= np.where(strip_mass > 0.0, strip_mass, 1.0)[:, None]
    return float(0.5 * np.sum(m * np.sum((v - mean[strip]) ** 2, axis=1)))


def fit_growth_rate(times, amplitudes, t_min: float, t_max: float) -> float:
    """Least-squares slope of ln(M) against t for t_min <= t <= t_max (the e-folding rate)."""
    t = np.asarray(times, dtype=float).reshape(-1)
    m = np.asarray(amplitudes, dtype=float).reshape(-1)
    if t.shape != m.shape:
        raise ValueError(f"times and amplitudes must have the same length, got {t.size} and {m.size}")
    lo, hi = _real(t_min, "t_min"), _real(t_max, "t_max")
    if hi <= lo:
        raise ValueError(f"t_max must be > t_min, got t_min={lo!r}, t_max={hi!r}")
    sel = (t >= lo) & (t <= hi)
    if np.count_nonzero(sel) < 2:
        raise ValueError(f"need at least 2 samples with {lo!r} <= t <= {hi!r}, got {int(np.count_nonzero(sel))}")
    ts, ms = t[sel], m[sel]
    if not np.all(np.isfinite(ts)):
        raise ValueError("times must be finite")
    if not np.all(np.isfinite(ms) & (ms > 0.0)):
        raise ValueError("amplitudes must be finite and > 0 in the fit window")
    tc = ts - ts.mean()
    denom = float(np.sum(tc * tc))
    if denom == 0.0:
        raise ValueError("times in the fit window must not all be equal")
    return float(np.sum(tc * np.log(ms)) / denom)
