"""Parallel PolyData (``.pvtp``): one snapshot made of several ``.vtp`` pieces, one per rank.

A ``.pvtp`` is a small XML index (``VTKFile type="PPolyData"``): the point-data arrays every piece
holds, with their VTK types and component counts, the points' type, and one ``<Piece Source=...>``
per piece, relative to the ``.pvtp``'s directory. ParaView and VTK's XMLPPolyDataReader (pyvista's
``read``) load it as one data set with every particle of every piece; listed in a ``.pvd`` it is one
time step, exactly like a serial ``.vtp``. Pieces are written by warp_sph.io.vtk.write_snapshot; an
empty piece (a rank without particles) is a valid file. The index is written atomically.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from .vtk import atomic_output

__all__ = ["VTK_TYPES", "array_descriptors", "read_dataset", "read_any", "read_pvtp", "write_pvtp"]

VTK_TYPES = {
    np.dtype(np.int8): "Int8", np.dtype(np.uint8): "UInt8", np.dtype(np.int16): "Int16",
    np.dtype(np.uint16): "UInt16", np.dtype(np.int32): "Int32", np.dtype(np.uint32): "UInt32",
    np.dtype(np.int64): "Int64", np.dtype(np.uint64): "UInt64", np.dtype(np.float32): "Float32",
    np.dtype(np.float64): "Float64",
}


def _vtk_type(dtype) -> str:
    dtype = np.dtype(dtype).newbyteorder("=")
    if dtype == np.dtype(np.bool_):
        return "UInt8"  # write_snapshot stores booleans as uint8
    try:
        return VTK_TYPES[dtype]
    except KeyError:
        raise ValueError(f"no VTK type for numpy dtype {dtype}") from None


def array_descriptors(positions: np.ndarray, point_data: Mapping[str, np.ndarray]) -> dict:
    """What a piece written by write_snapshot holds: {"points": vtk type, "arrays": [(name, type, components)]}.

    Vectors with the points' dimension are written with 3 components; (N,) arrays with 1."""
    pos = np.asarray(positions)
    d = pos.shape[1] if pos.ndim == 2 else 1
    points_type = _vtk_type(pos.dtype if np.issubdtype(pos.dtype, np.floating) else np.float64)
    arrays = []
    for name, values in point_data.items():
        a = np.asarray(values)
        components = 1 if a.ndim == 1 else 3 if a.shape[1] == d else a.shape[1]
        arrays.append((str(name), _vtk_type(a.dtype), int(components)))
    return {"points": points_type, "arrays": arrays}


def write_pvtp(path: str | os.PathLike, pieces: Sequence[str | os.PathLike], descriptors: Mapping) -> Path:
    """Write the ``.pvtp`` index over `pieces` (paths; stored relative to the index's directory)."""
    path = Path(path).absolute()
    if path.suffix != ".pvtp":
        raise ValueError(f"parallel snapshot path must end in .pvtp; got {str(path)!r}")
    if not pieces:
        raise ValueError("a .pvtp needs at least one piece")
    root = ET.Element("VTKFile", type="PPolyData", version="1.0", byte_order="LittleEndian",
                      header_type="UInt64")
    poly = ET.SubElement(root, "PPolyData", GhostLevel="0")
    point_data = ET.SubElement(poly, "PPointData")
    for name, vtk_type, components in descriptors["arrays"]:
        ET.SubElement(point_data, "PDataArray", type=vtk_type, Name=name, NumberOfComponents=str(components))
    points = ET.SubElement(poly, "PPoints")
    ET.SubElement(points, "PDataArray", type=descriptors["points"], NumberOfComponents="3")
    for piece in pieces:
        rel = os.path.relpath(Path(piece).absolute(), path.parent)
        ET.SubElement(poly, "Piece", Source=Path(rel).as_posix())
    ET.indent(root)
    data = ET.tostring(root, encoding="utf-8", xml_declaration=True) + b"\n"
    with atomic_output(path) as tmp:
        tmp.write_bytes(data)
    return path


def read_dataset(path: str | os.PathLike):
    """A ``.vtp`` or ``.pvtp`` snapshot as the pyvista PolyData ParaView reads (a ``.pvtp`` through VTK's
    XMLPPolyDataReader, which pyvista's ``read`` has no entry for: every piece, in piece order)."""
    import pyvista as pv

    path = Path(path)
    if path.suffix != ".pvtp":
        return pv.read(path)
    from vtkmodules.vtkIOXML import vtkXMLPPolyDataReader

    if not path.is_file():
        raise FileNotFoundError(f"no parallel snapshot {str(path)!r}")
    reader = vtkXMLPPolyDataReader()
    reader.SetFileName(str(path))
    reader.Update()
    return pv.wrap(reader.GetOutput())


def read_any(path: str | os.PathLike) -> tuple[np.ndarray, dict[str, np.ndarray], float]:
    """A ``.vtp`` (warp_sph.io.vtk.read_snapshot) or ``.pvtp`` (read_pvtp) snapshot."""
    if Path(path).suffix == ".pvtp":
        return read_pvtp(path)
    from .vtk import read_snapshot

    return read_snapshot(path)


def read_pvtp(path: str | os.PathLike) -> tuple[np.ndarray, dict[str, np.ndarray], float]:
    """Read a ``.pvtp`` with VTK's XMLPPolyDataReader (pyvista's ``read`` has no .pvtp entry): every
    piece's particles in piece order, as warp_sph.io.vtk.read_snapshot returns them."""
    from vtkmodules.util.numpy_support import vtk_to_numpy

    path = Path(path)
    if path.suffix != ".pvtp":
        raise ValueError(f"parallel snapshot path must end in .pvtp; got {str(path)!r}")
    mesh = read_dataset(path)
    pd = mesh.GetPointData()
    arrays = [pd.GetArray(i) for i in range(pd.GetNumberOfArrays())]
    point_data = {a.GetName(): np.array(vtk_to_numpy(a)) for a in arrays}
    t = mesh.GetFieldData().GetArray("TimeValue")
    time = float(vtk_to_numpy(t)[0]) if t is not None and t.GetNumberOfTuples() > 0 else float("nan")
    positions = np.array(mesh.points) if mesh.n_points else np.zeros((0, 3))
    return positions, point_data, time
