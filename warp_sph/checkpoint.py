"""Restart checkpoints: the full simulation state between two batches, and resuming a run directory.

Format: ``<run>/checkpoints/checkpoint_NNNNN.npz``, numbered 0, 1, 2, ... in the order written; the
last :data:`KEEP` are kept. Each is an uncompressed numpy ``.npz`` (no pickles; numpy alone reads
it), written atomically (temporary file, fsync, ``os.replace``), so a killed run leaves only whole
checkpoints. Members:

    state/<field>            every allocated ParticleState array, in memory order (the order the
                             kernels see; ``state/particle_id`` maps it to particle ids)
    integrator/clock         float64 [time, dt, stop time, lands, last dt] (integrators.TIME, ...)
    integrator/steps         int64 [steps taken]
    integrator/dt_candidate  float64 [CFL reduction scratch]
    solver/h_status          int32 adaptive-h counters not yet read
    meta                     JSON text: format version; ``simulation`` (Simulation.state_dict scalars:
                             host clock, launched steps (sort cadence), derived-fields flag, the
                             neighbour grid's h cap, the layout); ``run`` (what resuming reads
                             back, runner/recorder.py: snapshot counter, initial totals,
                             conservation scales and budget, the resolved config as TOML text,
                             wall time, the checkpoint's index)

A run on several processes writes ``<run>/checkpoints/checkpoint_NNNNN/`` instead: one
``rank_RRRRR.npz`` per process (the members above for its owned particles; the clock is the same
everywhere) and, after all of them, ``manifest.json`` (rank 0, atomically: the process count, the
pieces and their particle counts, the field types, ``simulation`` with the global particle count,
``run``). A folder without a manifest is an unfinished checkpoint and is ignored. Any number of
processes resumes it: process r of P' reads the pieces r, r + P', ... (one process reads all
of them) and the parallel layer then decomposes and migrates; P' = P continues bitwise.

When (the runner's schedule, OutputConfig.checkpoint_schedule in warp_sph.schedules): at host checks
only (the host already holds the clock there; checkpoints never add stop times, so they never change
the trajectory): after a snapshot by default (`output.checkpoint_interval` unset), or at the first
host check at or past each multiple of `output.checkpoint_interval`, and/or when
`output.checkpoint_wall_seconds` passed since the last one; and at the end of a run. Never at step 0
(nothing to save).

Resume (``warp-sph run CONFIG --resume RUN_DIR``): the newest checkpoint that loads (an unreadable
one is skipped with a warning) is restored into a Simulation built from CONFIG. CONFIG, after
``--set``/``--device``/``--precision``, must resolve to the checkpoint's config except for the keys
in :data:`RESUME_MAY_CHANGE` (a longer ``time.t_end`` continues a finished run, a smaller
``time.cfl`` a crashed one); pass ``RUN_DIR/config.toml`` to continue exactly as started. Then ``sim.pvd``, ``totals.csv`` and ``statistics.csv`` are
cut to times <= the checkpoint time, snapshot files past the checkpoint's snapshot counter, newer
checkpoints and temporaries are removed, ``config.toml`` is rewritten and ``metadata.json`` gains a
``resumes`` entry. On the same device the continuation is bitwise identical to an uninterrupted run
(tests/test_restart.py). A run directory without a checkpoint starts again from t = 0.
"""

from __future__ import annotations

import contextlib
import csv
import datetime as _dt
import io
import json
import os
import re
import shutil
import sys
import tomllib
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import tomli_w

from .io.pvd import PvdCollection
from .io.run_directory import PVD_NAME, SNAPSHOT_DIR, STATISTICS_NAME, TOTALS_NAME, RunDirectory, remove_pieces
from .io.vtk import TMP_MARKER, atomic_output
from .schema import ConfigError

__all__ = [
    "CHECKPOINT_DIR", "KEEP", "RESUME_MAY_CHANGE", "Checkpoint", "CheckpointWriter", "config_differences",
    "latest_checkpoint", "list_checkpoints", "load_checkpoint", "reopen_run_directory", "save_checkpoint",
    "truncate_totals",
]

CHECKPOINT_DIR = "checkpoints"
KEEP = 2
FORMAT_VERSION = 1
_NAME = re.compile(r"checkpoint_(\d{5,})\.npz")
_FOLDER = re.compile(r"checkpoint_(\d{5,})")
MANIFEST = "manifest.json"
"""A parallel checkpoint's index of its pieces (the checkpoint exists once it does)."""

RESUME_MAY_CHANGE = (
    "time.t_end",
    "time.cfl",
    "time.dt",
    "output.interval",
    "output.directory",
    "output.checkpoint_interval",
    "output.checkpoint_wall_seconds",
    "output.max_snapshots",
    "run.device",
    "run.check_interval",
    "run.sort_interval",
    "run.graph",
    "run.grid_cells_per_radius",
)
"""Config keys a resumed run may change: they do not change the model (the time step control, the
output cadence, where and how it runs; e.g. a crashed run continues with a smaller time.cfl). Every
other key must equal the checkpoint's. A change leaves the continuation a different (valid) run, no
longer bitwise equal to the uninterrupted one."""


@dataclass
class Checkpoint:
    path: Path
    index: int
    state: dict
    """Simulation.state_dict() form: {"arrays": {...}, "scalars": {...}}."""
    run: dict
    """What the runner stored (RunRecorder.run_record): snapshots, config, initial_totals, scales, budget,
    wall_seconds, index."""

    @property
    def time(self) -> float:
        return float(self.state["scalars"]["time"])

    @property
    def step(self) -> int:
        return int(self.state["scalars"]["steps"])


def checkpoint_path(run_dir: str | os.PathLike, index: int) -> Path:
    return Path(run_dir) / CHECKPOINT_DIR / f"checkpoint_{index:05d}.npz"


def list_checkpoints(run_dir: str | os.PathLike) -> list[tuple[int, Path]]:
    """(index, path) of the checkpoints in a run directory, oldest first: ``.npz`` files, and the
    folders of parallel checkpoints that have their manifest."""
    folder = Path(run_dir) / CHECKPOINT_DIR
    found = []
    if folder.is_dir():
        for p in folder.iterdir():
            m = _NAME.fullmatch(p.name)
            if m and p.is_file():
                found.append((int(m.group(1)), p))
            m = _FOLDER.fullmatch(p.name)
            if m and p.is_dir() and (p / MANIFEST).is_file():
                found.append((int(m.group(1)), p))
    return sorted(found)


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        with contextlib.suppress(FileNotFoundError):
            path.unlink()


def save_checkpoint(path: str | os.PathLike, sim, run: dict | None = None) -> Path:
    """Write `sim`'s full state (and the runner's `run` info) to `path` atomically. On several
    processes (collective) the folder `path` without its suffix, one piece per process."""
    path = Path(path)
    if getattr(sim, "parallel", None) is not None:
        return _save_pieces(path.with_suffix(""), sim, run)
    data = sim.state_dict()
    meta = {"format": FORMAT_VERSION, "simulation": data["scalars"], "run": dict(run or {})}
    members = dict(data["arrays"])
    members["meta"] = np.array(json.dumps(meta, allow_nan=True))
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_output(path) as tmp:
        with open(tmp, "wb") as f:
            np.savez(f, **members)
    return path


def _save_pieces(folder: Path, sim, run: dict | None) -> Path:
    comm = sim.comm
    data = sim.state_dict()
    members = dict(data["arrays"])
    members["meta"] = np.array(json.dumps({"format": FORMAT_VERSION, "rank": comm.rank, "ranks": comm.size},
                                          allow_nan=True))
    piece = folder / f"rank_{comm.rank:05d}.npz"
    error = None
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with atomic_output(piece) as tmp:
            with open(tmp, "wb") as f:
                np.savez(f, **members)
    except OSError as err:
        error = f"rank {comm.rank}: {err}"
    outcome = comm.allgather((error, len(data["arrays"]["state/particle_id"])))
    errors = [e for e, _ in outcome if e is not None]
    if errors:
        raise OSError(f"checkpoint {folder.name} not written: " + "; ".join(errors))
    if comm.rank == 0:
        fields = {name[len("state/"):]: [str(a.dtype), list(a.shape[1:])]
                  for name, a in data["arrays"].items() if name.startswith("state/")}
        manifest = {"format": FORMAT_VERSION, "ranks": comm.size,
                    "pieces": [f"rank_{r:05d}.npz" for r in range(comm.size)], "counts": [c for _, c in outcome],
                    "fields": fields, "simulation": data["scalars"], "run": dict(run or {})}
        with atomic_output(folder / MANIFEST) as tmp:
            tmp.write_text(json.dumps(manifest, indent=1, allow_nan=True), encoding="utf-8")
    comm.barrier()
    return folder


def _load_pieces(folder: Path, comm=None) -> Checkpoint:
    """A parallel checkpoint: the pieces this process takes (all of them without `comm`), concatenated."""
    try:
        manifest = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError) as err:
        raise ValueError(f"{str(folder)!r} is not a readable checkpoint: {err}") from err
    if manifest.get("format") != FORMAT_VERSION:
        raise ValueError(f"{str(folder)!r}: checkpoint format {manifest.get('format')!r}, "
                         f"this warp_sph reads {FORMAT_VERSION}")
    pieces = list(manifest["pieces"])
    mine = pieces if comm is None else pieces[comm.rank :: comm.size]
    parts = []
    for name in mine:
        try:
            with np.load(folder / name, allow_pickle=False) as z:
                parts.append({key: z[key] for key in z.files if key != "meta"})
        except (OSError, ValueError, EOFError, zipfile.BadZipFile) as err:
            raise ValueError(f"{str(folder / name)!r} is not a readable checkpoint piece: {err}") from err
    arrays = {}
    for field, (dtype, shape) in manifest["fields"].items():
        key = f"state/{field}"
        arrays[key] = (np.concatenate([p[key] for p in parts]) if parts
                       else np.zeros((0, *shape), dtype=np.dtype(dtype)))
    reference = parts[0] if parts else None
    if reference is None:  # a process with no piece (more processes than pieces) takes the first one's clock
        with np.load(folder / pieces[0], allow_pickle=False) as z:
            reference = {key: z[key] for key in z.files if key.startswith(("integrator/", "solver/"))}
        reference["solver/h_status"] = np.zeros_like(reference["solver/h_status"])
    for key in ("integrator/clock", "integrator/steps", "integrator/dt_candidate"):
        arrays[key] = reference[key]
    if len(parts) == 1:  # one piece per process: its halo plan, for a bitwise continuation on as many
        arrays.update({key: value for key, value in parts[0].items() if key.startswith("parallel/")})
    # Counters not yet read by the grid adaptation: the pieces' sum (0 at checkpoint times).
    arrays["solver/h_status"] = (sum(p["solver/h_status"] for p in parts) if parts else reference["solver/h_status"])
    scalars = dict(manifest["simulation"])
    scalars["pieces"] = {"ranks": int(manifest["ranks"]), "read": mine, "counts": manifest["counts"]}
    m = _FOLDER.fullmatch(folder.name)
    index = int(m.group(1)) if m else int(manifest["run"].get("index", -1))
    return Checkpoint(path=folder, index=index, state={"arrays": arrays, "scalars": scalars}, run=manifest["run"])


def load_checkpoint(path: str | os.PathLike, comm=None) -> Checkpoint:
    """Read a checkpoint; ValueError if it is not one (or not this format). A parallel checkpoint (a
    folder) gives the pieces that process comm.rank takes (all of them without `comm`); a
    one-process checkpoint on several processes gives every particle to the first."""
    path = Path(path)
    if path.is_dir():
        return _load_pieces(path, comm)
    try:
        with np.load(path, allow_pickle=False) as z:
            members = {name: z[name] for name in z.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as err:
        raise ValueError(f"{str(path)!r} is not a readable checkpoint: {err}") from err
    if "meta" not in members:
        raise ValueError(f"{str(path)!r} is not a warp_sph checkpoint (no meta member)")
    meta = json.loads(members.pop("meta").item())
    if meta.get("format") != FORMAT_VERSION:
        raise ValueError(f"{str(path)!r}: checkpoint format {meta.get('format')!r}, "
                         f"this warp_sph reads {FORMAT_VERSION}")
    if comm is not None and comm.size > 1:
        # A one-process checkpoint resumed on several: the first process takes every particle (the
        # parallel layer then distributes them), the others none.
        if comm.rank > 0:
            members = {k: (v[:0] if k.startswith("state/") else v) for k, v in members.items()}
            members["solver/h_status"] = np.zeros_like(members["solver/h_status"])
        meta["simulation"] = {**meta["simulation"], "pieces": {"ranks": 1, "read": ["all"] if comm.rank == 0 else []}}
    m = _NAME.fullmatch(path.name)
    index = int(m.group(1)) if m else int(meta["run"].get("index", -1))
    return Checkpoint(path=path, index=index, state={"arrays": members, "scalars": meta["simulation"]},
                      run=meta["run"])


def latest_checkpoint(run_dir: str | os.PathLike, warn=None, comm=None) -> Checkpoint | None:
    """The newest checkpoint that loads (unreadable ones are skipped, warning on `warn`, default stderr), or None.

    comm: the processes resuming it (each reads its pieces of a parallel checkpoint); they agree on
    the checkpoint: one that some process cannot read is skipped by all."""
    for _, path in reversed(list_checkpoints(run_dir)):
        error = None
        try:
            checkpoint = load_checkpoint(path, comm)
        except (ValueError, KeyError) as err:
            checkpoint, error = None, str(err)
        if comm is not None and comm.size > 1:
            errors = [e for e in comm.allgather(error) if e is not None]
            error = errors[0] if errors else None
        if error is None:
            return checkpoint
        if comm is None or comm.rank == 0:
            print(f"warp-sph: warning: skipping checkpoint {path.name}: {error}", file=warn or sys.stderr)
    return None


class CheckpointWriter:
    """Writes, numbers and rotates the checkpoints of one run directory (when: the runner's schedule,
    warp_sph.schedules and OutputConfig.checkpoint_schedule)."""

    def __init__(self, run_dir: str | os.PathLike, next_index: int = 0, keep: int = KEEP):
        self.run_dir = Path(run_dir)
        self.keep = keep
        self.next_index = next_index
        self.written: list[Path] = []

    def save(self, sim, run: dict) -> Path:
        index = self.next_index
        path = save_checkpoint(checkpoint_path(self.run_dir, index), sim, {**run, "index": index})
        self.next_index = index + 1
        self.written.append(path)
        # Only after the new one is in place: there is always a whole checkpoint on disk. On several
        # processes rank 0 rotates (save_checkpoint returned after every piece was written).
        comm = getattr(sim, "comm", None)
        if comm is None or comm.rank == 0:
            for _, old in list_checkpoints(self.run_dir)[: -self.keep]:
                _remove(old)
        return path

    def current(self) -> list[Path]:
        return [p for _, p in list_checkpoints(self.run_dir)]


def remove_checkpoints(run_dir: str | os.PathLike, after_index: int = -1) -> None:
    """Remove checkpoints numbered above `after_index` (all by default) and checkpoint temporaries."""
    folder = Path(run_dir) / CHECKPOINT_DIR
    for index, path in list_checkpoints(run_dir):
        if index > after_index:
            _remove(path)
    if folder.is_dir():
        for p in folder.glob(f".*{TMP_MARKER}*"):
            with contextlib.suppress(FileNotFoundError):
                p.unlink()
        for p in folder.iterdir():  # parallel checkpoints a killed run left without their manifest
            m = _FOLDER.fullmatch(p.name)
            if m and p.is_dir() and not (p / MANIFEST).is_file() and int(m.group(1)) > after_index:
                _remove(p)
        if after_index < 0 and not any(folder.iterdir()):
            folder.rmdir()


# --- resume -----------------------------------------------------------------------------------------


def _flatten(data: dict, prefix: str = "") -> dict:
    out = {}
    for key, value in data.items():
        dotted = f"{prefix}.{key}" if prefix else key
        if isinstance(value, dict):
            out.update(_flatten(value, dotted))
        else:
            out[dotted] = value
    return out


def config_differences(saved_text: str, config) -> list[tuple[str, object, object]]:
    """(dotted key, checkpoint value, config value) for every key that differs, except RESUME_MAY_CHANGE."""
    saved = _flatten(tomllib.loads(saved_text))
    now = _flatten(tomllib.loads(tomli_w.dumps(config.to_dict())))
    missing = object()
    diffs = []
    for key in sorted(set(saved) | set(now)):
        a, b = saved.get(key, missing), now.get(key, missing)
        if a != b and key not in RESUME_MAY_CHANGE:
            diffs.append((key, None if a is missing else a, None if b is missing else b))
    return diffs


def check_resumable(checkpoint: Checkpoint, config) -> None:
    """ConfigError unless `config` may continue `checkpoint` (see the module docstring)."""
    diffs = config_differences(checkpoint.run["config"], config)
    if diffs:
        shown = "; ".join(f"{k}: checkpoint {a!r}, now {b!r}" for k, a, b in diffs[:6])
        more = f" (and {len(diffs) - 6} more)" if len(diffs) > 6 else ""
        raise ConfigError(
            "--resume", str(checkpoint.path), "", message=(
                f"--resume: the config does not match checkpoint {checkpoint.path.name}: {shown}{more}. "
                f"Only {', '.join(RESUME_MAY_CHANGE)} may change; pass the run directory's config.toml "
                f"to continue as started"))
    if not config.time.t_end >= checkpoint.time:
        raise ConfigError("time.t_end", config.time.t_end,
                          f"must be >= the checkpoint time {checkpoint.time!r} to resume from {checkpoint.path.name}")


def truncate_totals(path: str | os.PathLike, time: float) -> list[str] | None:
    """Keep the header and the rows of `totals.csv` with time <= `time` (rewritten atomically).

    A torn last row (a run killed mid-append) is dropped. Returns the header, or None without a file.
    """
    path = Path(path)
    if not path.is_file():
        return None
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    if not rows or "time" not in rows[0]:
        return None
    header = rows[0]
    column = header.index("time")
    keep = []
    for row in rows[1:]:
        if len(row) != len(header):
            continue
        try:
            t = float(row[column])
        except ValueError:
            continue
        if t <= time:
            keep.append(row)
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)
    writer.writerows(keep)
    with atomic_output(path) as tmp:
        tmp.write_text(buf.getvalue(), encoding="utf-8")
    return header


def totals_row_count(path: str | os.PathLike) -> int:
    with open(path, newline="", encoding="utf-8") as f:
        return max(0, sum(1 for _ in csv.reader(f)) - 1)


class _ReopenedRunDirectory(RunDirectory):
    """A RunDirectory over existing output (RunDirectory() itself insists on an empty directory).

    Sets the attributes RunDirectory.__init__ sets; keep in step with warp_sph/io/run_directory.py.
    """

    def __init__(self, path: Path, pvd: PvdCollection, totals_keys: list[str] | None,
                 statistics_keys: list[str] | None = None):
        self._path = Path(path).absolute()
        self._snapshot_dir = self._path / SNAPSHOT_DIR
        self._pvd = pvd
        self._totals_keys = totals_keys
        self._statistics_keys = statistics_keys


def reopen_run_directory(path: str | os.PathLike, checkpoint: Checkpoint) -> RunDirectory:
    """Cut a run directory's output back to `checkpoint` and return a RunDirectory that appends to it."""
    path = Path(path).absolute()
    t = checkpoint.time
    snapshots = int(checkpoint.run["snapshots"])
    pvd_path = path / PVD_NAME
    pvd = PvdCollection.load(pvd_path) if pvd_path.is_file() else PvdCollection(pvd_path)
    pvd.truncate_after(t)
    listed = len(pvd.entries())
    keys = truncate_totals(path / TOTALS_NAME, t)
    rows = totals_row_count(path / TOTALS_NAME) if keys is not None else 0
    # The statistics log (output.log_interval) is cut as totals.csv is; it may be missing (turned off).
    statistics_keys = truncate_totals(path / STATISTICS_NAME, t)
    if listed != snapshots or rows != snapshots:
        raise ConfigError("--resume", str(path), "", message=(
            f"--resume: {path} does not match checkpoint {checkpoint.path.name} (t = {t!r}, {snapshots} snapshots): "
            f"{PVD_NAME} lists {listed} and {TOTALS_NAME} has {rows} rows at or before that time"))
    snap_dir = path / SNAPSHOT_DIR
    if snap_dir.is_dir():
        for p in snap_dir.glob("snapshot_*.*"):  # .vtp, and .hdf5 of output.formats = [..., "hdf5"]
            m = re.fullmatch(r"snapshot_(\d+)\.(vtp|hdf5)", p.name)
            if m and int(m.group(1)) >= snapshots:
                p.unlink()
        remove_pieces(snap_dir, from_index=snapshots)
    for folder in (path, snap_dir):
        if folder.is_dir():
            for p in folder.glob(f".*{TMP_MARKER}*"):
                with contextlib.suppress(FileNotFoundError):
                    p.unlink()
    remove_checkpoints(path, after_index=checkpoint.index)
    return _ReopenedRunDirectory(path, pvd, keys, statistics_keys)


def resume_record(checkpoint: Checkpoint) -> dict:
    """The metadata.json entry describing one resume."""
    return {
        "checkpoint": f"{CHECKPOINT_DIR}/{checkpoint.path.name}",
        "time": checkpoint.time,
        "step": checkpoint.step,
        "resumed": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
    }
