"""Equal-mass particle spheres with a given cumulative mass profile, by radial stretching.

A cubic lattice of `resolution` points across the diameter, cut to the unit ball, is a uniform
sphere. Each point keeps its direction and moves to the radius that encloses the same mass
fraction in the target profile: r_i = r(q_i), with q_i = (rank_i + 1/2) / N the point's enclosed
fraction in the lattice (shared by points at one radius), so that the discrete M(r) of the result
follows the target to within one particle mass (measured: at most 0.76 m). For M(r) ~ r^2 (Evrard) the map is
r = sqrt(q) = r0^(3/2) of the uniform sphere.

The lattice is offset from the centre by a generic fraction of a spacing per axis (LATTICE_OFFSET).
A lattice centred on the origin puts whole families of points at one radius (sums of three squares:
up to 168 of 2176 points, 8 % of the mass, on one sphere at resolution 16), so the stretched sphere
would be a set of thin shells with M(r) rising in steps; the offset leaves at most 4 points per
radius. The cut ball is shifted to its centre of mass before stretching (residual offset < 0.003 R).
"""

from __future__ import annotations

import numpy as np

from ..schema import ConfigError


LATTICE_OFFSET = (0.137, 0.271, 0.419)
"""Offset of the lattice from the centre, in spacings per axis (generic: no two axes alike)."""


def lattice_ball(resolution: int) -> np.ndarray:
    """Cubic lattice points (spacing 2 / resolution, offset by LATTICE_OFFSET spacings) inside the
    unit ball, shifted to their centre of mass, (N, 3). No point sits at the centre."""
    spacing = 2.0 / resolution
    axis = (np.arange(resolution) + 0.5) * spacing - 1.0
    points = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1).reshape(-1, 3)
    points = points + np.asarray(LATTICE_OFFSET) * spacing
    points = points[np.linalg.norm(points, axis=1) < 1.0]
    return points - points.mean(axis=0)


def lattice_ball_count(resolution: int) -> int:
    """len(lattice_ball(resolution)) without making the points: per (x, y) column of the lattice,
    the z indices inside the ball, O(resolution^2) (points within round-off of the sphere aside)."""
    spacing = 2.0 / resolution
    offset = np.asarray(LATTICE_OFFSET) * spacing
    axis = (np.arange(resolution) + 0.5) * spacing - 1.0
    x = axis + offset[0]
    y = axis + offset[1]
    r2 = 1.0 - x[:, None] ** 2 - y[None, :] ** 2
    inside = r2 > 0.0
    b = np.sqrt(np.where(inside, r2, 0.0))
    z0 = axis[0] + offset[2]
    # z_k = z0 + k spacing with -b < z_k < b, k in [0, resolution)
    k_min = np.maximum(np.floor((-b - z0) / spacing) + 1, 0)
    k_max = np.minimum(np.ceil((b - z0) / spacing) - 1, resolution - 1)
    counts = np.where(inside, np.maximum(k_max - k_min + 1, 0), 0)
    return int(counts.sum())


def enclosed_fraction(points: np.ndarray) -> np.ndarray:
    """(rank + 1/2) / N of each point by distance from the origin, averaged over points at one radius."""
    r = np.linalg.norm(points, axis=1)
    # Lattice shells hold points at exactly one radius up to round-off: group them.
    shells, shell_of = np.unique(np.round(r, 12), return_inverse=True)
    order = np.argsort(shell_of, kind="stable")
    rank = np.empty(len(r))
    rank[order] = np.arange(len(r))
    mean_rank = np.bincount(shell_of, weights=rank) / np.bincount(shell_of)
    return (mean_rank[shell_of] + 0.5) / len(r)


def stretched_sphere(resolution: int, radius_of_fraction, key: str = "scene.resolution") -> np.ndarray:
    """Positions (N, 3) of a lattice ball stretched so that particle i sits at radius_of_fraction(q_i)."""
    points = lattice_ball(resolution)
    if len(points) < 8:
        raise ConfigError(key, resolution, "too few lattice points inside the sphere: use at least 4")
    r0 = np.linalg.norm(points, axis=1)
    if r0.min() <= 0.0:
        raise ValueError("a lattice point sits at the centre: it has no direction to stretch along")
    radius = np.asarray(radius_of_fraction(enclosed_fraction(points)), dtype=float)
    return points * (radius / r0)[:, None]
