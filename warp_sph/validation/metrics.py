"""Error metrics of the validation runner (numpy only, no Warp).

Definitions used in every report:

* L1 error of a field f over a set S of particles: ``mean_{i in S} |f_i - f_exact(x_i)|``, a plain
  particle average, *unnormalised* (in the units of f; not divided by the mean of |f_exact|).
* Convergence order between resolutions N1 < N2: ``log(L1(N1) / L1(N2)) / log(N2 / N1)``; for the
  doubling sequences used here that is ``log2(L1(N) / L1(2N))``.
* Radial profile: particles binned in r (equal-width bins); each bin holds the plain mean of the
  particle values in it (empty bins are NaN).
* Shock radius from a peak (Sedov): the centre of the bin with the largest binned value, refined
  by the vertex of the parabola through it and its two neighbours (clipped to +- half a bin).
* Shock radius from a threshold (Noh; the Sedov front): the outermost radius where the binned profile
  falls from >= threshold to < threshold going outwards, linearly interpolated between the two bin centres.
* Shocked-mass radius (Sedov): the radius of the d-ball of ambient density that holds the mass of the
  particles selected as shocked (their entropy above half the current post-shock entropy). No bins:
  it counts particles, so it does not move with the width of a smeared shock.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "L1_DEFINITION",
    "azimuthal_velocity",
    "convergence_orders",
    "l1_error",
    "mass_radius",
    "peak_radius",
    "radial_distance",
    "radial_profile",
    "threshold_radius",
]

L1_DEFINITION = (
    "L1(f) = mean over the measured particles of |f_i - f_exact(x_i)| (a plain particle average, "
    "unnormalised: in the units of f). Order between N and 2N = log2(L1(N) / L1(2N)) "
    "(in general log(L1(N1)/L1(N2)) / log(N2/N1))."
)


def l1_error(values, exact, mask=None) -> float:
    """Mean of |values - exact| over the particles selected by the boolean `mask` (all if None).

    NaN if the selection is empty; NaN/Inf values propagate (a non-finite run has no error).
    """
    values = np.asarray(values, dtype=np.float64).reshape(-1)
    exact = np.asarray(exact, dtype=np.float64).reshape(-1)
    if values.shape != exact.shape:
        raise ValueError(f"values {values.shape} and exact {exact.shape} differ in shape")
    if mask is not None:
        mask = np.asarray(mask, dtype=bool).reshape(-1)
        if mask.shape != values.shape:
            raise ValueError(f"mask {mask.shape} and values {values.shape} differ in shape")
        values, exact = values[mask], exact[mask]
    if values.size == 0:
        return math.nan
    return float(np.mean(np.abs(values - exact)))


def convergence_orders(resolutions, errors) -> list[float]:
    """Order between consecutive entries: log(e_k / e_{k+1}) / log(N_{k+1} / N_k).

    One value fewer than the inputs; NaN where an error is not finite and positive.
    """
    resolutions = [float(n) for n in resolutions]
    errors = [float(e) if e is not None else math.nan for e in errors]
    if len(resolutions) != len(errors):
        raise ValueError(f"{len(resolutions)} resolutions but {len(errors)} errors")
    orders = []
    for (n1, e1), (n2, e2) in zip(zip(resolutions, errors), zip(resolutions[1:], errors[1:])):
        ok = all(math.isfinite(v) and v > 0.0 for v in (e1, e2)) and n2 > 0 and n1 > 0 and n2 != n1
        orders.append(math.log(e1 / e2) / math.log(n2 / n1) if ok else math.nan)
    return orders


def radial_distance(positions, centre) -> np.ndarray:
    """|x_i - centre| for positions (N, d)."""
    positions = np.asarray(positions, dtype=np.float64)
    centre = np.asarray(centre, dtype=np.float64).reshape(1, -1)
    return np.linalg.norm(positions - centre, axis=1)


def radial_profile(r, values, r_max: float, bins: int):
    """Equal-width bins on [0, r_max]: (bin centres, mean of values per bin, particle count per bin)."""
    r = np.asarray(r, dtype=np.float64).reshape(-1)
    values = np.asarray(values, dtype=np.float64).reshape(-1)
    if bins < 1 or not r_max > 0.0:
        raise ValueError(f"bins = {bins}, r_max = {r_max}: need bins >= 1 and r_max > 0")
    edges = np.linspace(0.0, r_max, bins + 1)
    inside = (r >= 0.0) & (r < r_max)
    index = np.clip((r[inside] / r_max * bins).astype(np.int64), 0, bins - 1)
    counts = np.bincount(index, minlength=bins)
    sums = np.bincount(index, weights=values[inside], minlength=bins)
    with np.errstate(invalid="ignore", divide="ignore"):
        means = np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)
    centres = 0.5 * (edges[:-1] + edges[1:])
    return centres, means, counts


def peak_radius(centres, profile) -> float:
    """Radius of the maximum of a binned profile, refined by a parabola through the peak bin and its
    neighbours (the shift is clipped to half a bin). NaN if the profile has no finite value."""
    centres = np.asarray(centres, dtype=np.float64)
    profile = np.asarray(profile, dtype=np.float64)
    finite = np.isfinite(profile)
    if not finite.any():
        return math.nan
    k = int(np.nanargmax(np.where(finite, profile, -np.inf)))
    r = float(centres[k])
    if 0 < k < len(profile) - 1 and finite[k - 1] and finite[k + 1]:
        a, b, c = profile[k - 1], profile[k], profile[k + 1]
        curvature = a - 2.0 * b + c
        if curvature < 0.0:
            width = float(centres[k + 1] - centres[k])
            shift = 0.5 * (a - c) / curvature
            r += float(np.clip(shift, -0.5, 0.5)) * width
    return r


def threshold_radius(centres, profile, threshold: float) -> float:
    """Outermost radius where the binned profile drops from >= threshold to < threshold going outwards,
    linearly interpolated between the two bin centres (empty bins are skipped). NaN if none."""
    centres = np.asarray(centres, dtype=np.float64)
    profile = np.asarray(profile, dtype=np.float64)
    finite = np.isfinite(profile)
    c, p = centres[finite], profile[finite]
    above = p >= threshold
    crossings = np.flatnonzero(above[:-1] & ~above[1:])
    if len(crossings) == 0:
        return math.nan
    k = int(crossings[-1])
    p0, p1 = p[k], p[k + 1]
    frac = (p0 - threshold) / (p0 - p1) if p0 != p1 else 0.5
    return float(c[k] + frac * (c[k + 1] - c[k]))


def mass_radius(masses, selected, density: float, dimension: int) -> float:
    """Radius of the d-ball (d = 1: the half-length of a slab of unit cross-section) of uniform `density`
    whose mass is that of the selected particles: (M / (density * V_d(1)))^(1/d), V_d(1) = 2, pi, 4 pi / 3."""
    if dimension not in (1, 2, 3):
        raise ValueError(f"dimension = {dimension}: 1, 2 or 3")
    if not density > 0.0:
        raise ValueError(f"density = {density}: must be > 0")
    masses = np.asarray(masses, dtype=np.float64).reshape(-1)
    selected = np.asarray(selected, dtype=bool).reshape(-1)
    if masses.shape != selected.shape:
        raise ValueError(f"masses {masses.shape} and selected {selected.shape} differ in shape")
    unit = {1: 2.0, 2: math.pi, 3: 4.0 * math.pi / 3.0}[dimension]
    return float((masses[selected].sum() / (density * unit)) ** (1.0 / dimension))


def azimuthal_velocity(positions, velocities, centre) -> tuple[np.ndarray, np.ndarray]:
    """(r, v_phi) of 2D particles about `centre`: v_phi = (dx v_y - dy v_x) / r (0 at r = 0)."""
    positions = np.asarray(positions, dtype=np.float64)
    velocities = np.asarray(velocities, dtype=np.float64)
    d = positions[:, :2] - np.asarray(centre, dtype=np.float64).reshape(1, -1)[:, :2]
    r = np.hypot(d[:, 0], d[:, 1])
    cross = d[:, 0] * velocities[:, 1] - d[:, 1] * velocities[:, 0]
    vphi = np.divide(cross, r, out=np.zeros_like(r), where=r > 0.0)
    return r, vphi
