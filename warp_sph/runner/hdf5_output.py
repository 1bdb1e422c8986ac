"""The HDF5 snapshot of a run (output.formats = [..., "hdf5"]): what warp_sph.io.hdf5 writes, collected from
the Simulation and its config (the domain, gamma, the smoothing kernel, versions, the resolved config)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import warp as wp

from .. import __version__
from ..config import Config
from ..io import hdf5
from ..schema import to_dict
from ..smoothing import get_smoothing_kernel


def write_hdf5_snapshot(run_path: Path, index: int, sim, config, positions: np.ndarray, fields: dict) -> Path:
    """``<run>/snapshots/snapshot_{index:05d}.hdf5`` of the state `positions`/`fields` (Simulation.snapshot():
    this process's particles; collective on several processes, where rank 0 writes them all)."""
    kernel = config.smoothing.kernel
    domain = sim.domain
    comm = sim.comm if sim.parallel is not None else None
    parameters = config.to_dict() if isinstance(config, Config) else to_dict(config)
    return hdf5.write_gathered_snapshot(
        comm, hdf5.snapshot_path(run_path, index), positions, fields, sim.time,
        lower=domain.lower, upper=domain.upper, periodic=domain.periodic, gamma=float(sim.gamma), kernel=kernel,
        kernel_support=float(get_smoothing_kernel(kernel).support), parameters=parameters,
        code={"warp_sph version": __version__, "Warp version": wp.__version__})
