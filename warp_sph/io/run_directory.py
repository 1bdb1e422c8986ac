"""The output directory of one simulation run.

Layout::

    <run>/sim.pvd                       time series index, open this in ParaView
    <run>/snapshots/snapshot_00000.vtp  one file per output time (a run on several processes:
                                        snapshot_00000.pvtp over snapshot_00000/piece_RRRRR.vtp,
                                        one piece per process, see warp_sph.parallel.output)
    <run>/snapshots/snapshot_00000.hdf5 the same snapshot for yt, with output.formats = ["vtk", "hdf5"]
                                        (warp_sph.io.hdf5)
    <run>/config.toml                   the configuration the run used
    <run>/metadata.json                 versions, device, precision, git revision
    <run>/totals.csv                    one row of conserved totals per output
    <run>/statistics.csv                the statistics log: totals, budget and extremes at a finer
                                        cadence (output.log_interval; warp_sph.runner.statistics)
    <run>/plots/                        pictures of `warp-sph plot` (PNG, GIF)
    <run>/.warp_sph.lock                the lock of the process writing the run (RunLock)

Every file is written so that a crash leaves it usable: snapshots, the
``.pvd``, the config and the metadata are replaced atomically (temporary file
+ ``os.replace``), and ``totals.csv`` and ``statistics.csv`` are appended,
flushed and fsynced one row at a time.

A non-empty directory is only reused with ``overwrite=True``, and even then
only files warp_sph writes are removed (see :data:`OWNED_FILES`, and the
PNG/GIF pictures in ``plots/``, which would otherwise show the old run);
anything else the user keeps in the directory survives.

One process writes a run directory at a time: :class:`RunLock` holds an exclusive ``flock`` on
``.warp_sph.lock`` (which names its pid and host) for the life of the run. The kernel drops the lock
when its process dies, so the lock of a killed run is taken over; a second live writer is refused
(:class:`RunDirectoryBusyError`) before it removes or writes anything.
"""

from __future__ import annotations

import csv
import datetime as _dt
import errno
import fcntl
import io
import json
import os
import socket
import subprocess
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from warp_sph.io import vtk
from warp_sph.io.pvd import PvdCollection
from warp_sph.io.vtk import TMP_MARKER, atomic_output

__all__ = ["LOCK_NAME", "OWNED_FILES", "PLOT_DIR", "RunDirectory", "RunDirectoryBusyError", "RunLock"]

PVD_NAME = "sim.pvd"
SNAPSHOT_DIR = "snapshots"
CONFIG_NAME = "config.toml"
METADATA_NAME = "metadata.json"
TOTALS_NAME = "totals.csv"
STATISTICS_NAME = "statistics.csv"
PLOT_DIR = "plots"
PLOT_FILES = ("*.png", "*.gif")
LOCK_NAME = ".warp_sph.lock"
LOG_NAME = "run.log"

# Top-level glob patterns removed by overwrite=True. The snapshots/ folder is
# cleaned of *.vtp, *.pvtp, *.hdf5, the pieces snapshot_*/piece_*.vtp (and temporaries),
# plots/ of PLOT_FILES; each is removed only if that empties it.
OWNED_FILES = ("*.vtp", "*.pvd", CONFIG_NAME, METADATA_NAME, TOTALS_NAME, STATISTICS_NAME, LOG_NAME,
               f".*{TMP_MARKER}*")


class RunDirectoryBusyError(FileExistsError):
    """Another live process holds the run directory's lock (its pid and host are in the message)."""


class RunLock:
    """An exclusive lock on a run directory for one writing process: ``acquire()`` ... ``release()``
    (or ``with RunLock(path):``). acquire creates the directory if needed (release removes it again if
    the lock file was all it held) and raises RunDirectoryBusyError when another process holds it.
    """

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path).absolute()
        self.lock_path = self.path / LOCK_NAME
        self._fd: int | None = None
        self._made_directory = False

    @property
    def held(self) -> bool:
        return self._fd is not None

    def acquire(self) -> RunLock:
        if self._fd is not None:
            return self
        if not self.path.is_dir():
            self.path.mkdir(parents=True, exist_ok=True)
            self._made_directory = True
        while True:
            fd = os.open(self.lock_path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as err:
                os.close(fd)
                if err.errno not in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
                    raise
                raise RunDirectoryBusyError(self._busy_message()) from None
            # The file may have been removed (a holder's release) between open and flock: then this
            # lock is on a file nobody else sees; try again on the one at the path.
            try:
                same = os.path.samestat(os.fstat(fd), os.stat(self.lock_path))
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        holder = {"pid": os.getpid(), "host": socket.gethostname(),
                  "started": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
                  "command": " ".join(sys.argv)}
        os.ftruncate(fd, 0)
        os.write(fd, (json.dumps(holder) + "\n").encode("utf-8"))
        self._fd = fd
        return self

    def holder(self) -> dict:
        """What the lock file says about the process that holds (or last held) it; {} if unreadable."""
        try:
            return json.loads(self.lock_path.read_text(encoding="utf-8") or "{}")
        except (OSError, ValueError):
            return {}

    def _busy_message(self) -> str:
        h = self.holder()
        who = f"pid {h.get('pid', '?')} on host {h.get('host', '?')}"
        if h.get("started"):
            who += f", since {h['started']}"
        if h.get("command"):
            who += f": {h['command']}"
        return (f"run directory {str(self.path)!r} is in use by another warp-sph process ({who}); wait for it "
                f"to end or stop it, or choose another --out")

    def release(self) -> None:
        if self._fd is None:
            return
        fd, self._fd = self._fd, None
        try:
            # Unlink while still holding the lock, so that no newcomer locks a file about to vanish.
            self.lock_path.unlink(missing_ok=True)
        finally:
            os.close(fd)
        if self._made_directory:
            try:
                self.path.rmdir()  # only if the lock file was all a failed set-up left there
            except OSError:
                pass

    def __enter__(self) -> RunLock:
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()


def _git_revision() -> str | None:
    """``git rev-parse HEAD`` in the current directory, or None; never raises."""
    try:
        res = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            timeout=10,
            check=False,
        )
    except (OSError, subprocess.SubprocessError, ValueError):
        return None
    rev = res.stdout.strip()
    return rev if res.returncode == 0 and rev else None


def _package_version() -> str:
    try:
        from importlib.metadata import PackageNotFoundError, version

        return version("warp-sph")
    except PackageNotFoundError:
        return "unknown"
    except Exception:  # broken metadata must not stop a run
        return "unknown"


def _json_default(obj: Any) -> Any:
    # Callers naturally pass numpy scalars/arrays and paths in the metadata.
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    raise TypeError(f"metadata value of type {type(obj).__name__} is not JSON serialisable")


def _format_total(key: str, value: Any) -> str:
    if isinstance(value, (bool, np.bool_)):
        return str(int(value))
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    try:
        return repr(float(value))  # shortest string that round-trips exactly
    except (TypeError, ValueError):
        raise ValueError(f"totals column {key!r}: value {value!r} is not a number") from None


def remove_pieces(snapshot_dir: Path, from_index: int = 0) -> None:
    """Remove the pieces (``snapshot_K/piece_*.vtp`` and temporaries) of parallel snapshots K >=
    ``from_index`` and their ``.pvtp`` indexes; a piece folder goes only if that empties it."""
    if not snapshot_dir.is_dir():
        return
    for folder in snapshot_dir.glob("snapshot_*"):
        name = folder.name.removesuffix(".pvtp")
        if not name[len("snapshot_"):].isdigit() or int(name[len("snapshot_"):]) < from_index:
            continue
        if folder.is_dir() and not folder.is_symlink():
            for p in list(folder.glob("piece_*.vtp")) + list(folder.glob(f".*{TMP_MARKER}*")):
                if p.is_symlink() or p.is_file():
                    p.unlink()
            if not any(folder.iterdir()):
                folder.rmdir()
        elif folder.suffix == ".pvtp" and folder.is_file():
            folder.unlink()


class RunDirectory:
    """Create (or, with ``overwrite=True``, clean and reuse) a run directory."""

    def __init__(self, path: str | os.PathLike, overwrite: bool = False):
        self._path = Path(path).absolute()
        if self._path.exists() and not self._path.is_dir():
            raise FileExistsError(f"output path {str(self._path)!r} exists and is not a directory; choose another --out")
        if self._path.is_dir() and any(p.name != LOCK_NAME for p in self._path.iterdir()):
            if not overwrite:
                raise FileExistsError(
                    f"output directory {str(self._path)!r} already exists and is not empty; "
                    f"pass --overwrite to replace its warp_sph output, or choose another --out"
                )
            self._remove_owned_files()
        self._path.mkdir(parents=True, exist_ok=True)
        self._snapshot_dir = self._path / SNAPSHOT_DIR
        self._pvd = PvdCollection(self._path / PVD_NAME)
        self._totals_keys: list[str] | None = None
        self._statistics_keys: list[str] | None = None

    def _remove_owned_files(self) -> None:
        # Only regular files (or symlinks, which unlink removes without
        # following) matching our names; user files and directories stay.
        for pattern in OWNED_FILES:
            for p in self._path.glob(pattern):
                if p.is_symlink() or p.is_file():
                    p.unlink()
        remove_pieces(self._path / SNAPSHOT_DIR)
        for folder, patterns in ((SNAPSHOT_DIR, ("*.vtp", "*.pvtp", "*.hdf5", f".*{TMP_MARKER}*")),
                                 (PLOT_DIR, PLOT_FILES)):
            sub = self._path / folder
            if sub.is_dir() and not sub.is_symlink():
                for pattern in patterns:
                    for p in sub.glob(pattern):
                        if p.is_symlink() or p.is_file():
                            p.unlink()
                if not any(sub.iterdir()):
                    sub.rmdir()

    @property
    def path(self) -> Path:
        return self._path

    @property
    def pvd_path(self) -> Path:
        return self._pvd.path

    @property
    def pvd(self) -> PvdCollection:
        return self._pvd

    def write_config(self, config: Mapping[str, Any], header: str = "") -> Path:
        """Write ``config.toml`` (atomically) and return its path; ``header``: comment lines put first."""
        data = (header + tomli_w.dumps(dict(config))).encode("utf-8")
        out = self._path / CONFIG_NAME
        with atomic_output(out) as tmp:
            tmp.write_bytes(data)
        return out

    def write_metadata(self, info: Mapping[str, Any]) -> Path:
        """Write ``metadata.json`` (atomically, indent 2) and return its path.

        Adds ``warp_sph_version``, ``created`` (ISO 8601 UTC) and
        ``git_revision`` (of the current working directory, None outside a git
        repository); keys given in ``info`` take precedence.
        """
        meta = {
            "warp_sph_version": _package_version(),
            "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            "git_revision": _git_revision(),
            **info,
        }
        data = (json.dumps(meta, indent=2, default=_json_default, allow_nan=True) + "\n").encode("utf-8")
        out = self._path / METADATA_NAME
        with atomic_output(out) as tmp:
            tmp.write_bytes(data)
        return out

    def write_snapshot(self, index: int, time: float, positions, point_data) -> Path:
        """Write ``snapshots/snapshot_{index:05d}.vtp``, add it to ``sim.pvd``, return its path."""
        index = int(index)
        if index < 0:
            raise ValueError(f"snapshot index must be >= 0; got {index}")
        self._snapshot_dir.mkdir(exist_ok=True)
        out = self._snapshot_dir / f"snapshot_{index:05d}.vtp"
        vtk.write_snapshot(out, positions, point_data, time)
        self._pvd.add(time, out)
        return out

    def append_totals(self, row: Mapping[str, Any]) -> None:
        """Append one row to ``totals.csv``; flushed and fsynced before returning.

        The first row fixes the header (its key order); later rows must have
        the same keys (in any order) or ValueError is raised and nothing is
        written.
        """
        self._totals_keys = self._append_row(TOTALS_NAME, row, self._totals_keys, "totals")

    def append_statistics(self, row: Mapping[str, Any]) -> None:
        """Append one row to ``statistics.csv``, as :meth:`append_totals` does to ``totals.csv``."""
        self._statistics_keys = self._append_row(STATISTICS_NAME, row, self._statistics_keys, "statistics")

    def _append_row(self, name: str, row: Mapping[str, Any], known: list[str] | None, what: str) -> list[str]:
        """Append `row` to the CSV file `name` whose header is `known` (None: write the file afresh with
        the row's keys as header); returns the header."""
        if not row:
            raise ValueError(f"{what} row is empty")
        if known is None:
            if not all(isinstance(k, str) and k for k in row):
                raise ValueError(f"{what} column names must be non-empty strings; got {list(row)}")
            keys = list(row)
            header = keys
        else:
            keys = known
            if set(row) != set(keys):
                missing = [k for k in keys if k not in row]
                extra = [k for k in row if k not in keys]
                raise ValueError(f"{what} row keys differ from the header: missing {missing}, unexpected {extra}")
            header = None
        values = [_format_total(k, row[k]) for k in keys]

        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        if header is not None:
            writer.writerow(header)
        writer.writerow(values)
        # "w" on the first row: a fresh RunDirectory owns the file.
        with open(self._path / name, "w" if header is not None else "a", encoding="utf-8", newline="") as f:
            f.write(buf.getvalue())
            f.flush()
            os.fsync(f.fileno())
        return keys
