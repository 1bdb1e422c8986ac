"""What is checked and built before a run writes anything: the output directory, the scene and its
Simulation, the --resume arguments. What cannot run is a ConfigError (exit code 2, naming the key or
flag) or a SetupError; a file-system probe runs on rank 0 and its error is raised on every rank.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np

from .. import checkpoint as ckpt
from ..config import Config
from ..initial_conditions import InitialConditionsError
from ..input_checks import check_initial_conditions, check_neighbours, explain_build_error
from ..neighbours import GridTooLargeError
from ..scenes import build_scene
from ..schema import ConfigError
from ..simulation import NonFiniteStateError, Simulation


class SetupError(ValueError):
    """The config is valid but its scene cannot be set up (e.g. a periodic box too small for h)."""


def default_output_directory(config: Config) -> Path:
    """output.directory, else the run directory a config.toml was read from (so that repeating a run
    writes where it ran), else runs/<config name>."""
    if config.output.directory:
        return Path(config.output.directory)
    source = getattr(config, "source_run_directory", None)
    if source is not None:
        return Path(source)
    return Path("runs") / config.name


def check_writable(path: Path) -> None:
    """ConfigError naming --out when the run directory cannot be created or written."""
    probe = None
    try:
        if path.exists() and not path.is_dir():
            raise FileExistsError(f"output path {str(path)!r} exists and is not a directory; choose another --out")
        existed = path.is_dir()
        path.mkdir(parents=True, exist_ok=True)
        probe = path / f".warp_sph_write_test_{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
        if not existed:
            path.rmdir()  # RunDirectory makes it again; a failed set-up leaves nothing behind
    except FileExistsError:
        raise
    except OSError as err:
        raise ConfigError("--out", str(path), "", message=(
            f"--out {str(path)!r}: cannot write the run directory there ({err.strerror or err}): choose a "
            f"writable --out (or output.directory)")) from None


def config_header(config) -> str:
    preset = getattr(config, "preset", None)
    if not preset:
        return ""
    return (f"# Resolved with preset = {preset!r}: its keys are set below (a preset line here would apply it "
            f"again over them, and over the --set values that followed it).\n")


def on_rank_zero(comm, check) -> None:
    """Run `check` on rank 0 only (a file-system probe); its exception is raised on every rank alike."""
    error = None
    if comm.rank == 0:
        try:
            check()
        except (ConfigError, OSError) as err:
            error = err
    if comm.size > 1:
        from ..parallel.output import picklable

        error = comm.bcast(None if error is None else picklable(error), root=0)
    if error is not None:
        raise error


def lock_run_directory(comm, path: Path):
    """The run directory's RunLock, held by rank 0 (a no-op to release elsewhere); RunDirectoryBusyError
    (exit code 2) on every rank when another live process holds it."""
    from ..io.run_directory import RunLock

    lock = RunLock(path)
    on_rank_zero(comm, lock.acquire)
    return lock


def build_simulation(config, device, keep_last_good: bool, comm=None):
    """The scene and its Simulation, with the input checks; ConfigError/SetupError for what cannot run."""
    try:
        with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
            scene = build_scene(config)
        check_initial_conditions(config, scene.initial_conditions)
        sim = Simulation(scene.initial_conditions, config, device=device, scene=scene, keep_last_good=keep_last_good,
                         comm=comm)
    except ConfigError:
        raise
    except InitialConditionsError as err:
        explained = explain_build_error(config, err)
        raise (explained or SetupError(str(err))) from err
    except NonFiniteStateError as err:
        raise SetupError(f"the initial state is not valid: {err}") from err
    except GridTooLargeError as err:
        key = "smoothing.h" if config.smoothing.h is not None else "smoothing.eta"
        raise ConfigError(key, config.smoothing.h or config.smoothing.eta, (
            f"the smoothing length is too small for the box ({err}): particles would have no neighbours; "
            f"h ~ 1.2 particle spacings is usual")) from err
    except ValueError as err:
        raise SetupError(str(err)) from err
    check_neighbours(sim, config)
    check_output_fields(sim, config.output)
    return sim, scene


def check_output_fields(sim, output) -> None:
    """output.fields must name fields this run allocates (which depends on the enabled physics)."""
    allowed = sim.output_field_names()
    missing = [name for name in output.fields if name not in allowed]
    if missing:
        import difflib

        near = difflib.get_close_matches(missing[0], allowed, n=1)
        hint = f"did you mean {near[0]!r}? " if near else ""
        raise ConfigError("output.fields", list(output.fields), (
            f"this run has no field {missing[0]!r} to write ({hint}the fields this run can add to its snapshots: "
            f"{', '.join(allowed)}; others need the physics that computes them)"))


def open_resume(config: Config, resume, output_directory, write_output: bool, overwrite: bool, comm=None):
    """Check the --resume arguments and the run directory; the checkpoint to continue from, or None."""
    from ..io.run_directory import CONFIG_NAME

    if not write_output:
        raise ConfigError("--no-output", True, "", message="--no-output cannot be combined with --resume")
    if overwrite:
        raise ConfigError("--overwrite", True, "", message="--overwrite cannot be combined with --resume "
                          "(it would discard the run being resumed)")
    path = Path(resume)
    if output_directory is not None and Path(output_directory).absolute() != path.absolute():
        raise ConfigError("--out", str(output_directory), "", message=f"--out {output_directory} cannot be "
                          f"combined with --resume {resume}: a resumed run writes to its own run directory")
    if not (path / CONFIG_NAME).is_file():
        raise ConfigError("--resume", str(resume), "", message=f"--resume {resume}: not a run directory written "
                          f"by `warp-sph run` (no {CONFIG_NAME})")
    checkpoint = ckpt.latest_checkpoint(path, comm=comm)
    if checkpoint is None:
        if comm is None or comm.rank == 0:
            print(f"warp-sph: note: no checkpoint in {path}: starting again from t = 0", file=sys.stderr)
        return None
    ckpt.check_resumable(checkpoint, config)
    return checkpoint


def setup_t_end(checkpoint) -> float | None:
    """The time.t_end the checkpoint's run was set up for (its scene built with): the run record's
    "setup_t_end", else (a checkpoint written before it was recorded) that of its config."""
    import tomllib

    run = checkpoint.run
    if run.get("setup_t_end") is not None:
        return float(run["setup_t_end"])
    try:
        return float(tomllib.loads(run["config"])["time"]["t_end"])
    except (KeyError, TypeError, ValueError):
        return None


def setup_config(config: Config, checkpoint, announce: bool = True) -> Config:
    """`config` with the time.t_end its run was set up for, to build the scene a checkpoint continues
    (the run itself goes on to config's t_end)."""
    t_end = setup_t_end(checkpoint)
    if t_end is None or t_end == config.time.t_end:
        return config
    if announce:
        print(f"warp-sph: note: continuing to time.t_end = {config.time.t_end:g}; the scene is set up as the run "
              f"was, for time.t_end = {t_end:g} (its particle layout depends on it)", file=sys.stderr)
    return config.model_copy(update={"time": config.time.model_copy(update={"t_end": t_end})})
