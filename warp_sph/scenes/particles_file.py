"""Particles read from a file: custom initial conditions for `warp-sph run`.

    [scene]
    type = "particles_file"
    file = "my_particles.npz"          # relative to the config file (the resolved config holds it absolute)
    box_lower = [0.0, 0.0]
    box_upper = [1.0, 1.0]
    periodic = [true, true]

`.npz` (numpy.savez): `positions` (N, d) and `masses` (N,), `velocities` (N, d) (zero if absent) and
exactly one of `entropies` (A = P / rho^gamma), `internal_energies` (u) or `pressures` (P); optional
`smoothing_lengths` (N,), `densities` (N,) and `frozen` (N,) (1 for particles that keep their state).
`.vtp` (a snapshot of `warp-sph run`, or any PolyData pyvista reads): the points (the first d
coordinates, d from the box keys) and point arrays of the same meanings under the names a snapshot
uses: `velocity`, `mass`, `entropy` / `internal_energy` / `pressure` (the first of them present),
`smoothing_length`, `density`, `frozen`; a snapshot written by a run therefore restarts as a new run
(its entropies are used).

Thermal state: entropies are used as they are; internal energies and pressures become entropies at
t = 0 with the SPH density of the particles (InitialConditions.internal_energies / .pressures), or with
the file's `densities` when given. Smoothing lengths: the file's, else those of the [smoothing] table
from the file's `densities`, else from the mean density of the box (exact for a uniform lattice; an
adaptive h solves its own from this first guess).
"""

from __future__ import annotations

import re
import zipfile
from pathlib import Path

import numpy as np

from ..initial_conditions import Domain, InitialConditions, Scene
from ..schema import REQUIRED, ConfigError, Table, option
from ..smoothing.config import smoothing_lengths

NAME = "particles_file"
DESCRIPTION = "particles read from a .npz or .vtp file (custom initial conditions)"
PATH_KEYS = ("file",)
"""Keys that are paths, resolved against the config file's folder when it is read."""

THERMAL = {"entropies": "entropy", "internal_energies": "internal_energy", "pressures": "pressure"}
"""npz name -> vtp (snapshot) name of the three ways to give the thermal state."""
OPTIONAL = {"velocities": "velocity", "smoothing_lengths": "smoothing_length", "densities": "density",
            "frozen": "frozen"}
REQUIRED_ARRAYS = {"positions": "points", "masses": "mass"}


class SceneConfig(Table):
    file: str = option(REQUIRED, ".npz with arrays positions (N, d), masses, velocities (optional) and one of "
                       "entropies, internal_energies, pressures (optional: smoothing_lengths, densities, frozen), or a "
                       ".vtp such as a run's snapshot (point arrays velocity, mass, entropy / internal_energy / "
                       "pressure, ...); relative to the config file")
    box_lower: tuple[float, ...] = option(REQUIRED, "lower corner of the box, one value per axis (the "
                                          "dimension of the run)", unit="length")
    box_upper: tuple[float, ...] = option(REQUIRED, "upper corner of the box", unit="length")
    periodic: tuple[bool, ...] = option(REQUIRED, "periodic flag per axis (open axes are unbounded; the box "
                                        "sizes the neighbour grid there)")


def _fail(s, text: str) -> ConfigError:
    return ConfigError("scene.file", s.file, text)


def _domain(s) -> Domain:
    d = len(s.box_lower)
    if d not in (1, 2, 3):
        raise ConfigError("scene.box_lower", list(s.box_lower), "expected 1, 2 or 3 components (one per axis)")
    for key in ("box_upper", "periodic"):
        if len(getattr(s, key)) != d:
            raise ConfigError(f"scene.{key}", list(getattr(s, key)), f"expected {d} components, as scene.box_lower")
    for axis, (lo, hi) in enumerate(zip(s.box_lower, s.box_upper)):
        if not hi > lo:
            raise ConfigError("scene.box_upper", list(s.box_upper), f"must be > scene.box_lower on axis {axis}")
    return Domain(tuple(map(float, s.box_lower)), tuple(map(float, s.box_upper)), tuple(map(bool, s.periodic)))


def _path(s) -> Path:
    path = Path(s.file)
    if not path.is_file():
        raise _fail(s, "file not found")
    if path.suffix not in (".npz", ".vtp"):
        raise _fail(s, f"must be a .npz or .vtp file (got {path.suffix or 'no suffix'!r})")
    return path


def _npz_count(path: Path) -> int:
    """Rows of `positions` in an .npz from its header (the arrays are not read)."""
    try:
        with zipfile.ZipFile(path) as z, z.open("positions.npy") as f:
            version = np.lib.format.read_magic(f)
            read = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
            shape, _, _ = read(f)
    except KeyError:
        raise ValueError("no array 'positions'") from None
    except (OSError, ValueError, zipfile.BadZipFile) as err:
        raise ValueError(f"not a readable .npz ({err})") from None
    return int(shape[0]) if shape else 0


def _vtp_count(path: Path) -> int:
    with open(path, "rb") as f:
        head = f.read(1 << 16).decode("latin-1")
    match = re.search(r'NumberOfPoints="(\d+)"', head)
    if match is None:
        raise ValueError("no NumberOfPoints in its XML header: not a VTK PolyData (.vtp) file")
    return int(match.group(1))


def particle_count(config) -> int:
    """From the file's header: the rows of `positions` (.npz) or NumberOfPoints (.vtp)."""
    s = config.scene
    path = _path(s)
    try:
        return _npz_count(path) if path.suffix == ".npz" else _vtp_count(path)
    except ValueError as err:
        raise _fail(s, str(err)) from None


def _read_arrays(s, path: Path, dimension: int) -> dict[str, np.ndarray]:
    """The arrays by their npz names."""
    if path.suffix == ".npz":
        try:
            with np.load(path, allow_pickle=False) as z:
                return {name: np.asarray(z[name]) for name in z.files}
        except (OSError, ValueError, zipfile.BadZipFile) as err:
            raise _fail(s, f"not a readable .npz ({err})") from None
    import pyvista as pv

    try:
        mesh = pv.read(path)
    except Exception as err:  # VTK's readers raise many types
        raise _fail(s, f"not a readable .vtp ({err})") from None
    data = {"positions": np.asarray(mesh.points)[:, :dimension]}
    # A snapshot holds all three thermal arrays: the entropy, then u, then P (the first one found).
    thermal = next(({k: v} for k, v in THERMAL.items() if v in mesh.point_data), {})
    for npz_name, vtp_name in {**REQUIRED_ARRAYS, **thermal, **OPTIONAL}.items():
        if vtp_name in mesh.point_data:
            values = np.asarray(mesh.point_data[vtp_name])
            data[npz_name] = values[:, :dimension] if values.ndim == 2 else values
    return data


def _check_shape(s, name: str, values: np.ndarray, shape: tuple) -> np.ndarray:
    values = np.asarray(values)
    if values.ndim == 1 and len(shape) == 2 and shape[1] == 1:
        values = values.reshape(-1, 1)
    if values.shape != shape:
        what = f"({shape[0]}, {shape[1]}): one row of {shape[1]} per particle" if len(shape) == 2 else (
            f"({shape[0]},): one value per particle")
        raise _fail(s, f"array {name!r} has shape {values.shape}, expected {what} (N from 'positions')")
    if not np.issubdtype(values.dtype, np.number) and values.dtype != np.bool_:
        raise _fail(s, f"array {name!r} has dtype {values.dtype}: expected numbers")
    values = values.astype(np.float64)
    bad = np.flatnonzero(~np.isfinite(values).reshape(shape[0], -1).all(axis=1))
    if len(bad):
        raise _fail(s, f"array {name!r}: particle {bad[0]} is not finite ({values[bad[0]]})")
    return values


def build(config) -> Scene:
    s = config.scene
    domain = _domain(s)
    d = domain.dimension
    path = _path(s)
    data = _read_arrays(s, path, d)
    for name in REQUIRED_ARRAYS:
        if name not in data:
            raise _fail(s, f"has no array {name!r} (found: {', '.join(sorted(data)) or 'none'})")
    positions = np.asarray(data["positions"])
    if positions.ndim != 2 or positions.shape[1] != d:
        raise _fail(s, f"array 'positions' has shape {positions.shape}, expected (N, {d}): {d} from scene.box_lower")
    n = len(positions)
    if n == 0:
        raise _fail(s, "holds no particles")
    positions = _check_shape(s, "positions", positions, (n, d))
    masses = _check_shape(s, "masses", data["masses"], (n,))
    if np.any(masses <= 0):
        raise _fail(s, f"array 'masses': particle {int(np.flatnonzero(masses <= 0)[0])} has mass <= 0")
    velocities = (_check_shape(s, "velocities", data["velocities"], (n, d)) if "velocities" in data
                  else np.zeros((n, d)))
    given = [name for name in THERMAL if name in data]
    if len(given) != 1:
        raise _fail(s, "needs exactly one of the arrays " + ", ".join(repr(t) for t in THERMAL)
                    + (f" (found {', '.join(given)})" if given else " (found none)"))
    thermal = _check_shape(s, given[0], data[given[0]], (n,))
    if np.any(thermal < 0):
        raise _fail(s, f"array {given[0]!r}: particle {int(np.flatnonzero(thermal < 0)[0])} is negative")
    for axis in range(d):
        if not domain.periodic[axis]:
            continue
        outside = (positions[:, axis] < domain.lower[axis]) | (positions[:, axis] >= domain.upper[axis])
        if np.any(outside):
            i = int(np.flatnonzero(outside)[0])
            raise _fail(s, f"particle {i} lies outside the periodic box on axis {axis} ({positions[i, axis]:.6g} "
                        f"not in [{domain.lower[axis]:g}, {domain.upper[axis]:g})): fix scene.box_lower/box_upper")
    densities = _check_shape(s, "densities", data["densities"], (n,)) if "densities" in data else None
    if densities is not None and np.any(densities <= 0):
        raise _fail(s, f"array 'densities': particle {int(np.flatnonzero(densities <= 0)[0])} is <= 0")
    if "smoothing_lengths" in data:
        h = _check_shape(s, "smoothing_lengths", data["smoothing_lengths"], (n,))
        if np.any(h <= 0):
            raise _fail(s, f"array 'smoothing_lengths': particle {int(np.flatnonzero(h <= 0)[0])} is <= 0")
    else:
        rho = densities if densities is not None else np.full(n, masses.sum() / np.prod(domain.lengths))
        h = smoothing_lengths(config.smoothing, masses, rho, d)
    frozen = _check_shape(s, "frozen", data["frozen"], (n,)) != 0 if "frozen" in data else None
    gamma = config.eos.gamma
    entropies, internal, pressures = np.ones(n), None, None
    if given[0] == "entropies":
        entropies = thermal
    elif densities is not None:
        entropies = (thermal / densities**gamma if given[0] == "pressures"
                     else (gamma - 1.0) * thermal / densities ** (gamma - 1.0))
    elif given[0] == "internal_energies":
        internal = thermal
    else:
        pressures = thermal
    initial = InitialConditions(positions, velocities, masses, entropies, h, domain, frozen,
                                internal_energies=internal, pressures=pressures)
    return Scene(initial, info={"file": str(path), "thermal": given[0]})
