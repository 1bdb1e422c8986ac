"""SPH interpolation of particle data onto a pixel grid (maps, slices, column integrals), with Warp.

The rendering of SPLASH (Price, D. J. 2007, PASA 24, 159, §3): the SPH interpolant evaluated at
each pixel centre x_p,

    A(x_p) = sum_j (m_j / rho_j) A_j W(|x_p - x_j|, h_j)                                     (1)

* ``mode="map"`` (2D data): W is the 2D kernel.
* ``mode="slice"`` (3D data, a cross section at depth z_s): W is the 3D kernel at the distance
  sqrt(|x_p - x_j|^2 + (z_j - z_s)^2) (Price 2007, eq. 9).
* ``mode="column"`` (3D data): W is replaced by the kernel integrated along the line of sight,
  Y(R, h) = int W(sqrt(R^2 + z^2), h) dz = sigma_3 F(R / h) / h^2 with F(q) = int f(sqrt(q^2 + u^2)) du
  (Price 2007, eq. 10), so that for A = rho the map is the surface density int rho dz, and its
  integral over the frame is the total mass in it.
* ``normalise=True`` divides (1) by sum_j (m_j / rho_j) W (Shepard normalisation; Price 2007, eq. 7):
  a constant field is then reproduced exactly and edges of the gas do not fall off. It is the right
  choice for fields other than density; density maps are left unnormalised so that a free surface
  (a star, the Noh outskirts) shows where the gas ends.

Smoothing lengths below ``pixel / support`` are raised to it (SPLASH's h_min = pixel / 2 for the M4
kernel), so every particle reaches at least one pixel centre and none drops out of a coarse map.

Periodic axes wrap: when the frame is the periodic box on an axis, a particle near one edge also
contributes to the pixels beyond the opposite edge (its periodic images), so the frame is filled
to its edges.

Implementation: one Warp kernel, a thread per particle that splats onto the pixels within its
support with atomic adds (no neighbour grid: each particle visits only the pixels it covers, so a
wide range of h costs nothing extra). The kernel shape comes from a table of f(q) (2D, 3D) or
F(q) (column) tabulated in float64 from the smoothing kernel's numpy reference, linearly
interpolated (relative error < 1e-6 at 4096 intervals): one compiled kernel then serves every
smoothing kernel, dimension and mode, instead of one compile per combination, which on the CPU
costs seconds each. The pixel sums are float64.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import warp as wp

from ..smoothing import get_smoothing_kernel

__all__ = ["RenderedMap", "column_kernel_table", "kernel_table", "periodic_frame", "render"]

MODES = ("map", "slice", "column")
TABLE_INTERVALS = 4096


@dataclass(frozen=True)
class RenderedMap:
    """A rendered field: ``values`` (ny, nx), row 0 at the bottom (y0), column 0 on the left (x0);
    ``weights`` the normalisation sum_j (m_j / rho_j) W at each pixel (0 where no particle reaches);
    ``extent`` (x0, x1, y0, y1) of the frame (pixel edges)."""

    values: np.ndarray
    weights: np.ndarray
    extent: tuple[float, float, float, float]
    mode: str
    normalised: bool
    axes: tuple[int, int]
    """The particle coordinates drawn horizontally and vertically (0, 1, 2 = x, y, z)."""
    depth_axis: int | None
    slice_position: float | None

    def __array__(self, dtype=None, copy=None):
        """np.asarray(rendered) is the picture itself, `values`."""
        return np.asarray(self.values, dtype=dtype)

    @property
    def pixel_size(self) -> tuple[float, float]:
        x0, x1, y0, y1 = self.extent
        ny, nx = self.values.shape
        return (x1 - x0) / nx, (y1 - y0) / ny

    @property
    def pixel_centres(self) -> tuple[np.ndarray, np.ndarray]:
        """(x of each column, y of each row)."""
        x0, x1, y0, y1 = self.extent
        ny, nx = self.values.shape
        return x0 + (np.arange(nx) + 0.5) * (x1 - x0) / nx, y0 + (np.arange(ny) + 0.5) * (y1 - y0) / ny


# --------------------------------------------------------------------------------------------------
# kernel tables


@functools.cache
def kernel_table(kernel_name: str, dimension: int) -> tuple[np.ndarray, float]:
    """(sigma_d f(q) at q = k * support / TABLE_INTERVALS, k = 0..TABLE_INTERVALS; support)."""
    kernel = get_smoothing_kernel(kernel_name)
    q = np.linspace(0.0, kernel.support, TABLE_INTERVALS + 1)
    f, _ = kernel.shape_numpy_for(dimension)(q)
    table = kernel.sigma(dimension) * np.asarray(f, dtype=np.float64)
    table[-1] = 0.0
    return table, float(kernel.support)


_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(8)


@functools.cache
def column_kernel_table(kernel_name: str) -> tuple[np.ndarray, float]:
    """(sigma_3 F(q), support): the 3D kernel integrated along a line at impact parameter q h,
    F(q) = 2 int_0^sqrt(s^2 - q^2) f(sqrt(q^2 + u^2)) du, by 256-panel 8-point Gauss-Legendre
    (the kernels are piecewise polynomials of q with continuous low derivatives: error ~1e-12)."""
    kernel = get_smoothing_kernel(kernel_name)
    support = float(kernel.support)
    shape = kernel.shape_numpy_for(3)
    q = np.linspace(0.0, support, TABLE_INTERVALS + 1)
    u_max = np.sqrt(np.maximum(support**2 - q**2, 0.0))
    panels = 256
    edges = np.linspace(0.0, 1.0, panels + 1)
    # Nodes in units of u_max: (panels * 8,) fractions in (0, 1), the same for every q.
    frac = (0.5 * (edges[:-1, None] + edges[1:, None]) + 0.5 * (edges[1:, None] - edges[:-1, None]) * _GL_NODES).ravel()
    weight = (0.5 * (edges[1:, None] - edges[:-1, None]) * _GL_WEIGHTS).ravel()
    total = np.zeros_like(q)
    for start in range(0, len(q), 512):
        qs, um = q[start:start + 512, None], u_max[start:start + 512, None]
        u = frac[None, :] * um
        f, _ = shape(np.sqrt(qs**2 + u**2))
        total[start:start + 512] = 2.0 * um[:, 0] * (np.asarray(f) @ weight)
    table = kernel.sigma(3) * total
    table[-1] = 0.0
    return table, support


# --------------------------------------------------------------------------------------------------
# the Warp kernel


@wp.func
def _table_lookup(table: wp.array(dtype=wp.float64), q: wp.float64, inverse_step: wp.float64):
    s = q * inverse_step
    k = wp.int32(s)
    if k >= table.shape[0] - 1:
        return wp.float64(0.0)
    t = s - wp.float64(k)
    return table[k] * (wp.float64(1.0) - t) + table[k + 1] * t


@wp.func
def _wrapped(i: wp.int32, n: wp.int32):
    return ((i % n) + n) % n


@wp.kernel(enable_backward=False)
def _splat(
    # particles (model)
    points: wp.array(dtype=wp.vec3d),
    smoothing_length: wp.array(dtype=wp.float64),
    volume: wp.array(dtype=wp.float64),
    value: wp.array(dtype=wp.float64),
    # kernel shape
    table: wp.array(dtype=wp.float64),
    inverse_step: wp.float64,
    support: wp.float64,
    h_power: wp.int32,
    h_min: wp.float64,
    # pixel grid
    origin_x: wp.float64,
    origin_y: wp.float64,
    pixel_x: wp.float64,
    pixel_y: wp.float64,
    wrap_x: wp.int32,
    wrap_y: wp.int32,
    use_depth: wp.int32,
    depth_position: wp.float64,
    depth_period: wp.float64,
    # out
    numerator: wp.array2d(dtype=wp.float64),
    denominator: wp.array2d(dtype=wp.float64),
):
    j = wp.tid()
    p = points[j]
    h = wp.max(smoothing_length[j], h_min)
    radius = support * h
    dz2 = wp.float64(0.0)
    if use_depth != 0:
        dz = p[2] - depth_position
        if depth_period > wp.float64(0.0):
            dz = dz - depth_period * wp.round(dz / depth_period)
        dz2 = dz * dz
        if dz2 >= radius * radius:
            return
    ny = numerator.shape[0]
    nx = numerator.shape[1]
    # Pixel i has its centre at origin + (i + 1/2) pixel: the range whose centres may lie within radius.
    i0 = wp.int32(wp.floor((p[0] - radius - origin_x) / pixel_x - wp.float64(0.5)))
    i1 = wp.int32(wp.ceil((p[0] + radius - origin_x) / pixel_x - wp.float64(0.5)))
    k0 = wp.int32(wp.floor((p[1] - radius - origin_y) / pixel_y - wp.float64(0.5)))
    k1 = wp.int32(wp.ceil((p[1] + radius - origin_y) / pixel_y - wp.float64(0.5)))
    if wrap_x == 0:
        i0 = wp.max(i0, 0)
        i1 = wp.min(i1, nx - 1)
    if wrap_y == 0:
        k0 = wp.max(k0, 0)
        k1 = wp.min(k1, ny - 1)
    inv_h = wp.float64(1.0) / h
    scale = inv_h * inv_h
    if h_power == 3:
        scale = scale * inv_h
    w_volume = volume[j]
    w_value = value[j]
    for k in range(k0, k1 + 1):
        dy = origin_y + (wp.float64(k) + wp.float64(0.5)) * pixel_y - p[1]
        row = k
        if wrap_y != 0:
            row = _wrapped(k, ny)
        for i in range(i0, i1 + 1):
            dx = origin_x + (wp.float64(i) + wp.float64(0.5)) * pixel_x - p[0]
            r2 = dx * dx + dy * dy + dz2
            if r2 < radius * radius:
                w = scale * _table_lookup(table, wp.sqrt(r2) * inv_h, inverse_step)
                column = i
                if wrap_x != 0:
                    column = _wrapped(i, nx)
                wp.atomic_add(denominator, row, column, w_volume * w)
                wp.atomic_add(numerator, row, column, w_volume * w_value * w)


# --------------------------------------------------------------------------------------------------
# the Python entry point


def _pixel_counts(extent, pixels) -> tuple[int, int]:
    x0, x1, y0, y1 = extent
    if isinstance(pixels, (tuple, list)):
        nx, ny = (int(p) for p in pixels)
    else:
        long_side = int(pixels)
        width, height = x1 - x0, y1 - y0
        if width >= height:
            nx, ny = long_side, max(1, int(round(long_side * height / width)))
        else:
            nx, ny = max(1, int(round(long_side * width / height))), long_side
    if nx < 1 or ny < 1:
        raise ValueError(f"pixels must be >= 1 along each axis; got {pixels!r}")
    return nx, ny


def render(
    positions,
    values,
    masses,
    densities,
    smoothing_lengths,
    *,
    extent,
    pixels=512,
    kernel: str = "cubic_spline",
    mode: str | None = None,
    normalise: bool = False,
    periodic=(False, False),
    depth_axis: int = 2,
    slice_position: float | None = None,
    depth_period: float | None = None,
    device=None,
) -> RenderedMap:
    """Interpolate particle ``values`` onto a pixel grid by (1) of the module docstring.

    positions (N, 2) for ``mode="map"`` (the default in 2D) or (N, 3) for ``"slice"`` (the default
    in 3D) and ``"column"``; values, masses, densities, smoothing_lengths (N,). ``extent`` =
    (x0, x1, y0, y1) of the frame in the drawn coordinates; ``pixels`` the count along the longer
    side (square pixels) or (nx, ny). ``kernel`` a smoothing-kernel name (the run's). ``periodic``:
    per drawn axis, whether it wraps; the frame must then be the periodic box on that axis.
    3D: ``depth_axis`` is the slice normal / line of sight (the drawn axes are the other two, in
    order), ``slice_position`` the slice's depth (default: the middle of the particles' range),
    ``depth_period`` the box length along it if it is periodic (minimum-image depth distance).
    """
    pos = np.asarray(positions, dtype=np.float64)
    if pos.ndim != 2 or pos.shape[1] not in (2, 3):
        raise ValueError(f"positions must have shape (N, 2) or (N, 3); got {pos.shape}")
    count, d = pos.shape
    mode = mode or ("map" if d == 2 else "slice")
    if mode not in MODES:
        raise ValueError(f"mode {mode!r}: must be one of {', '.join(MODES)}")
    if (mode == "map") != (d == 2):
        raise ValueError(f"mode {mode!r} needs positions of shape (N, {2 if mode == 'map' else 3}); got {pos.shape}")
    arrays = {}
    for name, a in (("values", values), ("masses", masses), ("densities", densities),
                    ("smoothing_lengths", smoothing_lengths)):
        a = np.broadcast_to(np.asarray(a, dtype=np.float64), (count,)) if np.ndim(a) == 0 else np.asarray(a, np.float64)
        if a.shape != (count,):
            raise ValueError(f"{name} must have shape ({count},); got {a.shape}")
        arrays[name] = a
    if np.any(arrays["densities"] <= 0.0):
        raise ValueError("densities must be > 0 (particle volumes m / rho)")
    x0, x1, y0, y1 = (float(e) for e in extent)
    if not (x1 > x0 and y1 > y0):
        raise ValueError(f"extent (x0, x1, y0, y1) = {extent!r} must have x1 > x0 and y1 > y0")
    nx, ny = _pixel_counts((x0, x1, y0, y1), pixels)
    pixel_x, pixel_y = (x1 - x0) / nx, (y1 - y0) / ny

    if d == 2:
        axes, depth = (0, 1), None
        drawn = np.column_stack([pos, np.zeros(count)])
    else:
        if depth_axis not in (0, 1, 2):
            raise ValueError(f"depth_axis must be 0, 1 or 2; got {depth_axis!r}")
        axes = tuple(a for a in range(3) if a != depth_axis)
        depth = depth_axis
        drawn = pos[:, [axes[0], axes[1], depth_axis]]
    if mode == "slice" and slice_position is None:
        z = drawn[:, 2]
        slice_position = 0.5 * (float(z.min()) + float(z.max())) if count else 0.0

    if mode == "column":
        table, support = column_kernel_table(kernel)
        h_power, use_depth = 2, 0
    else:
        table, support = kernel_table(kernel, 2 if mode == "map" else 3)
        h_power, use_depth = (2, 0) if mode == "map" else (3, 1)
    h_min = max(pixel_x, pixel_y) / support

    device = wp.get_device(device)
    numerator = np.zeros((ny, nx))
    denominator = np.zeros((ny, nx))
    if count:
        with wp.ScopedDevice(device):
            num = wp.zeros((ny, nx), dtype=wp.float64)
            den = wp.zeros((ny, nx), dtype=wp.float64)
            wp.launch(
                _splat,
                dim=count,
                inputs=[
                    wp.array(np.ascontiguousarray(drawn), dtype=wp.vec3d),
                    wp.array(arrays["smoothing_lengths"], dtype=wp.float64),
                    wp.array(arrays["masses"] / arrays["densities"], dtype=wp.float64),
                    wp.array(arrays["values"], dtype=wp.float64),
                    wp.array(table, dtype=wp.float64),
                    float((len(table) - 1) / support),
                    support,
                    h_power,
                    h_min,
                    x0,
                    y0,
                    pixel_x,
                    pixel_y,
                    int(bool(periodic[0])),
                    int(bool(periodic[1])),
                    use_depth,
                    float(slice_position or 0.0),
                    float(depth_period or 0.0),
                ],
                outputs=[num, den],
            )
            numerator, denominator = num.numpy(), den.numpy()
    if normalise:
        with np.errstate(invalid="ignore", divide="ignore"):
            result = np.where(denominator > 0.0, numerator / np.where(denominator > 0.0, denominator, 1.0), np.nan)
    else:
        result = numerator
    return RenderedMap(result, denominator, (x0, x1, y0, y1), mode, bool(normalise), axes, depth,
                       None if mode != "slice" else float(slice_position))


def periodic_frame(domain, axes) -> tuple[list[tuple[float, float] | None], tuple[bool, bool]]:
    """Per drawn axis: (lower, upper) of the box where the domain is periodic (else None), and the flags."""
    limits, flags = [], []
    for a in axes:
        periodic = domain is not None and a < domain.dimension and bool(domain.periodic[a])
        limits.append((float(domain.lower[a]), float(domain.upper[a])) if periodic else None)
        flags.append(periodic)
    return limits, (flags[0], flags[1])

