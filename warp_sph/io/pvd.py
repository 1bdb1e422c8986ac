"""ParaView ``.pvd`` collections: the index that turns snapshots into a time series.

A ``.pvd`` is a small XML file (``VTKFile type="Collection"``) listing one
``<DataSet timestep=... file=...>`` per snapshot. ParaView opens it as a single
time-dependent source.

* File names are stored relative to the ``.pvd``'s directory, so a run
  directory can be moved, copied or downloaded and still opens.
* Timesteps are written with ``repr(float)``, which round-trips exactly; the
  times ParaView shows are the simulation's times, not rounded ones.
* The whole file is rewritten atomically (temporary file + ``os.replace``)
  after every change, so an interrupted run leaves a valid collection listing
  every snapshot finished so far.
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from pathlib import Path

from warp_sph.io.vtk import atomic_output

__all__ = ["PvdCollection"]


class PvdCollection:
    """In-memory list of ``(time, relative file)`` entries mirrored to a ``.pvd``.

    Times must be strictly increasing: ParaView misbehaves with repeated or
    unsorted timesteps, and a non-increasing time almost always means a resumed
    run forgot to call :meth:`truncate_after`.
    """

    def __init__(self, path: str | os.PathLike):
        # Nothing is written until the first add/truncate: an empty collection
        # is valid XML but some readers reject it.
        self._path = Path(path).absolute()
        self._entries: list[tuple[float, str]] = []

    @property
    def path(self) -> Path:
        return self._path

    @classmethod
    def load(cls, path: str | os.PathLike) -> PvdCollection:
        """Parse an existing ``.pvd`` (e.g. to resume a run)."""
        coll = cls(path)
        root = ET.parse(coll._path).getroot()
        if root.tag != "VTKFile" or root.get("type") != "Collection":
            raise ValueError(f"{str(coll._path)!r} is not a VTK Collection (.pvd) file")
        collection = root.find("Collection")
        for ds in collection.iter("DataSet") if collection is not None else ():
            t, f = ds.get("timestep"), ds.get("file")
            if t is None or f is None:
                raise ValueError(f"{str(coll._path)!r}: DataSet without timestep or file attribute")
            coll._entries.append((float(t), f))
        # Loaded files are kept in their order; sorting would hide a broken file.
        return coll

    def entries(self) -> list[tuple[float, str]]:
        """Copy of the ``(time, path relative to the .pvd directory)`` entries."""
        return list(self._entries)

    def add(self, time: float, snapshot_path: str | os.PathLike) -> None:
        """Append a snapshot and rewrite the ``.pvd``.

        ``snapshot_path`` is an ordinary path (relative ones are relative to the
        current working directory); it is stored relative to the ``.pvd``'s
        directory with forward slashes, as ParaView expects on every platform.
        """
        time = float(time)
        if not math.isfinite(time):
            raise ValueError(f"snapshot time must be finite; got {time!r}")
        if self._entries and time <= self._entries[-1][0]:
            raise ValueError(
                f"snapshot time {time!r} is not after the last time {self._entries[-1][0]!r} "
                f"in {str(self._path)!r}; call truncate_after() first when resuming"
            )
        rel = os.path.relpath(Path(snapshot_path).absolute(), self._path.parent)
        self._entries.append((time, Path(rel).as_posix()))
        self.save()

    def truncate_after(self, time: float) -> None:
        """Drop entries with timestep > ``time`` and rewrite the ``.pvd``.

        Only the index changes; snapshot files are left on disk (a resumed run
        overwrites them by name).
        """
        time = float(time)
        self._entries = [(t, f) for t, f in self._entries if t <= time]
        self.save()

    def save(self) -> None:
        """Atomically rewrite the ``.pvd`` from the in-memory entries."""
        root = ET.Element("VTKFile", type="Collection", version="0.1", byte_order="LittleEndian")
        coll = ET.SubElement(root, "Collection")
        for t, f in self._entries:
            ET.SubElement(coll, "DataSet", timestep=repr(t), group="", part="0", file=f)
        ET.indent(root)
        data = ET.tostring(root, encoding="utf-8", xml_declaration=True) + b"\n"
        self._path.parent.mkdir(parents=True, exist_ok=True)
        with atomic_output(self._path) as tmp:
            tmp.write_bytes(data)
