"""Particle snapshots as VTK XML PolyData (``.vtp``) files.

Each snapshot holds one vertex cell per particle, so ParaView renders the
particles under any representation (Points, Surface, Point Gaussian) without a
Glyph filter. Points are always 3D: 1D and 2D positions, and vectors of the same
dimension, are padded with zeros because VTK has no lower-dimensional points.
The simulation time is stored as field data ``TimeValue``, the name ParaView
and VTK readers recognise.

Files are written atomically: VTK writes a temporary file in the target
directory, which is fsynced and then renamed over the final name with
``os.replace``. A crash or a full disk therefore never leaves a truncated
snapshot under the real name; at worst a hidden temporary file remains.
:func:`atomic_output` is shared with the ``.pvd`` and run-directory writers.
"""

from __future__ import annotations

import contextlib
import os
import secrets
from collections.abc import Iterator, Mapping
from pathlib import Path

import numpy as np
import pyvista as pv
from vtkmodules.util.numpy_support import numpy_to_vtk, vtk_to_numpy

__all__ = ["TMP_MARKER", "atomic_output", "read_snapshot", "write_snapshot"]

# Appears in every temporary file name, so a run directory can be cleaned of
# leftovers from interrupted writes without touching anything else.
TMP_MARKER = ".warp_sph_tmp_"

TIME_FIELD = "TimeValue"


def _fsync_path(path: Path) -> None:
    with open(path, "rb") as f:
        os.fsync(f.fileno())


def _fsync_dir(directory: Path) -> None:
    # Makes the rename itself durable; not possible on every platform/filesystem.
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_output(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; on success move it into place.

    The temporary name is hidden, contains :data:`TMP_MARKER` and keeps the
    suffix of ``path`` (writers such as VTK's pick the format from it). It lives
    in the same directory so ``os.replace`` is an atomic rename on one
    filesystem. If the body raises, the temporary file is removed and the
    existing ``path`` (if any) is left untouched.
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}{TMP_MARKER}{secrets.token_hex(4)}{path.suffix}")
    try:
        yield tmp
        _fsync_path(tmp)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise
    _fsync_dir(path.parent)


def _vtk_array(name: str, values: np.ndarray):
    # Built through the VTK API rather than pyvista's point_data, because
    # pyvista refuses empty arrays and N = 0 must still produce a valid file.
    values = np.ascontiguousarray(values)
    arr = numpy_to_vtk(values, deep=True)
    if values.ndim == 2:  # keeps the component count right even for zero rows
        arr.SetNumberOfComponents(values.shape[1])
    arr.SetName(name)
    return arr


def _check_positions(positions) -> np.ndarray:
    pos = np.asarray(positions)
    if pos.ndim != 2 or pos.shape[1] not in (1, 2, 3):
        raise ValueError(f"positions must have shape (N, d) with d in 1, 2, 3; got shape {pos.shape}")
    if not (np.issubdtype(pos.dtype, np.floating) or np.issubdtype(pos.dtype, np.integer)):
        raise ValueError(f"positions must be a real numeric array; got dtype {pos.dtype}")
    if not np.issubdtype(pos.dtype, np.floating):
        pos = pos.astype(np.float64)
    return pos


def _pad3(values: np.ndarray) -> np.ndarray:
    d = values.shape[1]
    if d == 3:
        return values
    out = np.zeros((values.shape[0], 3), dtype=values.dtype)
    out[:, :d] = values
    return out


def write_snapshot(
    path: str | os.PathLike,
    positions: np.ndarray,
    point_data: Mapping[str, np.ndarray],
    time: float,
) -> None:
    """Write particles to a binary, zlib-compressed ``.vtp`` file, atomically.

    ``positions`` has shape (N, d), d in 1, 2, 3. Each ``point_data`` array has
    shape (N,) or (N, d); vectors are padded to 3 components. Array names are
    kept verbatim; dtypes are kept (booleans are stored as uint8, which VTK
    supports portably). ``time`` is stored as float64 field data ``TimeValue``.

    Raises ValueError, naming the offending array, on any shape mismatch.
    """
    path = Path(path)
    if path.suffix != ".vtp":
        raise ValueError(f"snapshot path must end in .vtp; got {str(path)!r}")
    pos = _check_positions(positions)
    n, d = pos.shape
    time = float(time)

    arrays: list[tuple[str, np.ndarray]] = []
    for name, values in point_data.items():
        if not isinstance(name, str) or not name:
            raise ValueError(f"point_data names must be non-empty strings; got {name!r}")
        a = np.asarray(values)
        if a.dtype == np.bool_:
            a = a.astype(np.uint8)
        if not (np.issubdtype(a.dtype, np.floating) or np.issubdtype(a.dtype, np.integer)):
            raise ValueError(f"point_data array {name!r} must be real numeric; got dtype {a.dtype}")
        if a.shape == (n,):
            arrays.append((name, a))
        elif a.shape == (n, d):
            arrays.append((name, _pad3(a)))
        else:
            raise ValueError(
                f"point_data array {name!r} has shape {a.shape}; expected ({n},) or ({n}, {d}) "
                f"to match positions {pos.shape}"
            )

    mesh = pv.PolyData()
    mesh.points = _pad3(pos)
    # Legacy cell-array layout: [1, i] per particle, one vertex cell each.
    verts = np.empty((n, 2), dtype=np.int64)
    verts[:, 0] = 1
    verts[:, 1] = np.arange(n, dtype=np.int64)
    mesh.verts = verts.ravel()
    pd = mesh.GetPointData()
    for name, a in arrays:
        pd.AddArray(_vtk_array(name, a))
    mesh.GetFieldData().AddArray(_vtk_array(TIME_FIELD, np.array([time], dtype=np.float64)))

    with atomic_output(path) as tmp:
        mesh.save(tmp, binary=True, compression="zlib")


def read_snapshot(path: str | os.PathLike) -> tuple[np.ndarray, dict[str, np.ndarray], float]:
    """Read a snapshot written by :func:`write_snapshot`.

    Returns ``(positions (N, 3), point_data, time)``; vectors come back with 3
    components (padding is not undone) and ``time`` is NaN if the file has no
    ``TimeValue`` field.
    """
    mesh = pv.read(Path(path))
    positions = np.array(mesh.points)
    pd = mesh.GetPointData()
    point_data: dict[str, np.ndarray] = {}
    for i in range(pd.GetNumberOfArrays()):
        arr = pd.GetArray(i)
        point_data[arr.GetName()] = np.array(vtk_to_numpy(arr))
    fd = mesh.GetFieldData()
    t = fd.GetArray(TIME_FIELD)
    time = float(vtk_to_numpy(t)[0]) if t is not None and t.GetNumberOfTuples() > 0 else float("nan")
    return positions, point_data, time
