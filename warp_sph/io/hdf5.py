"""Particle snapshots as HDF5 files in the SWIFT snapshot layout, which yt opens as they are.

``output.formats = ["vtk", "hdf5"]`` writes ``snapshots/snapshot_NNNNN.hdf5`` next to each ``.vtp``.
The layout is that of a SWIFT (Schaller et al. 2024, MNRAS 530, 2378) snapshot, itself the
GADGET-2 HDF5 layout plus unit and provenance groups, because the analysis tools of the field read it
as it is: ``yt.load(path)`` picks yt's "swift" frontend (it looks for ``Header/Code = "SWIFT"``) with
no further arguments, and the units come from the file rather than from GADGET's cosmological
defaults that yt's "gadget_hdf5" frontend assumes::

    /Header         Time, BoxSize (3), Dimension = 3, NumPart_ThisFile / NumPart_Total (6; gas only),
                    NumPart_Total_HighWord, MassTable (zeros: masses are per particle),
                    NumFilesPerSnapshot = 1, Redshift = 0, Scale-factor = 1, Code = "SWIFT" (the layout
                    tag yt's frontend selection reads; the producer is in /Code), BoxLower (3)
    /Units          Unit length/mass/time/current/temperature in cgs: all 1.0, see below
    /Cosmology      Cosmological run = 0
    /Policy         cosmological integration = 0
    /Code           Code = "warp_sph", warp_sph and Warp versions
    /HydroScheme    Adiabatic index, Kernel function, Kernel gamma (support radius / h), Dimension
    /SubgridScheme  empty (yt's frontend opens it)
    /Parameters     the run's resolved config flattened to "table:key" strings (SWIFT keeps its
                    parameter file there), plus InitialConditions:periodic (1 only if every axis
                    is periodic, SWIFT's all-or-nothing) and warp_sph:domain_periodic (per axis)
    /PartType0      Coordinates (N, 3), Velocities (N, 3), Masses, Densities, Pressures,
                    InternalEnergies, Entropies, SmoothingLengths, ParticleIDs (and Frozen, 1 for
                    the buffer particles of a boundary, where the scene has them), and the
                    fields of output.fields under their state names (alpha, acceleration, ...)

Each dataset carries SWIFT's unit attributes (``U_L exponent`` ... and ``Conversion factor to CGS
(not including cosmological corrections)``) and a ``Description``.

Conventions, where they differ from the ``.vtp`` file of the same snapshot:

- **Code units.** warp_sph is unit-free: lengths, masses and times are whatever the config's numbers
  mean. The file says so by giving every base unit as 1 cgs unit, so yt shows code lengths as cm,
  masses as g and times as s. To attach physical units, use yt's ``units_override``, e.g.
  ``yt.load(path, units_override={"length_unit": (1.0, "kpc"), "mass_unit": ..., "time_unit": ...})``.
- **Coordinates start at 0.** SWIFT's box is [0, BoxSize) on every axis and yt's frontend places the
  domain there, so Coordinates are the positions minus the domain's lower corner, ``Header/BoxLower``.
  Add it back to compare with the ``.vtp`` points.
- **Always three axes.** yt's particle index needs three (it fails on a SWIFT file with Dimension =
  1), so Header/Dimension is 3 and the run's dimension is HydroScheme/Dimension. 1D and 2D runs put
  the missing axes at the middle of a BoxSize of 1 (0.5, where yt's default slices cut), and pad
  vectors with 0.
- **Smoothing lengths are warp_sph's h** (the kernel reaches to ``Kernel gamma * h``, 2h for the
  cubic spline), as SWIFT also writes h rather than the support radius. yt's SPH interpolation
  (slices, projections) treats SmoothingLengths as the support radius, like SWIFT's h; the raw
  particle fields (``ds.all_data()["PartType0", "Densities"]``) are unaffected.
- Particles are in particle-id order, as in the ``.vtp``.

A run on several processes gathers the particles (rank 0 writes one file): a snapshot for analysis
is one file, as SWIFT's default is, rather than one piece per process as the ``.vtp`` snapshots are.
Every rank then holds all particles for the moment of the write (the gather is an allgather).

Other readers: swiftsimio (12.x) reads the same groups but wants every attribute as a one-element
array, as SWIFT writes them; yt 4.4 calls float() on them, which NumPy 2.4 refuses for arrays, so
the attributes here are scalars and the files are for yt. sarracen reads Phantom's format, not this.

Files are written atomically (a temporary file renamed into place, warp_sph.io.vtk.atomic_output).
h5py is an optional dependency (``pip install 'warp-sph[hdf5]'``); the config check refuses
``"hdf5"`` in output.formats when it is missing (warp_sph.schedules.OutputConfig), before the run
starts. warp_sph.runner.hdf5_output collects what a run's snapshot needs from the Simulation.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from .vtk import atomic_output

__all__ = ["FIELD_NAMES", "gather", "snapshot_path", "write_gathered_snapshot", "write_snapshot"]

# state field -> (SWIFT dataset name, (U_M, U_L, U_t) exponents, description). Entropy is A = P / rho^gamma:
# its exponents depend on gamma and are filled in by _exponents.
FIELD_NAMES: dict[str, tuple[str, tuple[float, float, float] | None, str]] = {
    "velocity": ("Velocities", (0.0, 1.0, -1.0), "Peculiar velocities of the particles (code units)"),
    "mass": ("Masses", (1.0, 0.0, 0.0), "Masses of the particles (code units)"),
    "density": ("Densities", (1.0, -3.0, 0.0), "SPH density of the particles (code units)"),
    "pressure": ("Pressures", (1.0, -1.0, -2.0), "Pressures of the particles (code units)"),
    "internal_energy": ("InternalEnergies", (0.0, 2.0, -2.0),
                        "Specific internal energies of the particles (code units)"),
    "entropy": ("Entropies", None, "Entropic function A = P / rho^gamma of the particles (code units)"),
    "smoothing_length": ("SmoothingLengths", (0.0, 1.0, 0.0),
                         "Smoothing lengths h of the particles: the kernel reaches to HydroScheme/'Kernel gamma' "
                         "times h (code units)"),
    "particle_id": ("ParticleIDs", (0.0, 0.0, 0.0), "Unique IDs of the particles (stable over the run)"),
    "frozen": ("Frozen", (0.0, 0.0, 0.0), "1 for the buffer particles of a boundary (they keep their velocity "
                                          "and entropy), else 0"),
}

EXTRA_EXPONENTS: dict[str, tuple[float, float, float]] = {
    "acceleration": (0.0, 1.0, -2.0),
    "gravity_potential": (0.0, 2.0, -2.0),
    "velocity_divergence": (0.0, 0.0, -1.0),
    "velocity_curl": (0.0, 0.0, -1.0),
    "signal_velocity": (0.0, 1.0, -1.0),
    "sound_speed": (0.0, 1.0, -1.0),
}
"""The (U_M, U_L, U_t) exponents of fields output.fields may add (they keep their state names); others
(alpha, omega, ...) are dimensionless or written as such."""

_UNITS_NOTE = ("warp_sph runs in code units (it has no physical unit system): every base unit is written as 1 cgs "
               "unit, so yt shows code lengths as cm, masses as g and times as s; pass units_override to yt.load "
               "to give them physical values")


def snapshot_path(run_dir: str | os.PathLike, index: int) -> Path:
    """``<run>/snapshots/snapshot_{index:05d}.hdf5``, next to the ``.vtp`` of the same index."""
    return Path(run_dir) / "snapshots" / f"snapshot_{int(index):05d}.hdf5"


def _exponents(name: str, gamma: float) -> tuple[float, float, float]:
    exponents = FIELD_NAMES[name][1] if name in FIELD_NAMES else EXTRA_EXPONENTS.get(name)
    if exponents is not None:
        return exponents
    if name == "entropy":  # P / rho^gamma: M^(1 - gamma) L^(3 gamma - 1) t^-2
        return (1.0 - gamma, 3.0 * gamma - 1.0, -2.0)
    return (0.0, 0.0, 0.0)


def _unit_attributes(dataset, exponents: tuple[float, float, float], description: str) -> None:
    mass, length, time = exponents
    dataset.attrs["Description"] = np.bytes_(description)
    dataset.attrs["U_M exponent"] = np.array([mass], dtype=np.float32)
    dataset.attrs["U_L exponent"] = np.array([length], dtype=np.float32)
    dataset.attrs["U_t exponent"] = np.array([time], dtype=np.float32)
    dataset.attrs["U_I exponent"] = np.array([0.0], dtype=np.float32)
    dataset.attrs["U_T exponent"] = np.array([0.0], dtype=np.float32)
    dataset.attrs["a-scale exponent"] = np.array([0.0], dtype=np.float32)
    dataset.attrs["h-scale exponent"] = np.array([0.0], dtype=np.float32)
    dataset.attrs["Conversion factor to CGS (not including cosmological corrections)"] = np.array([1.0])
    dataset.attrs["Conversion factor to physical CGS (including cosmological corrections)"] = np.array([1.0])
    parts = [f"{unit}^{e:g}" for unit, e in (("U_M", mass), ("U_L", length), ("U_t", time)) if e != 0.0]
    dataset.attrs["Expression for physical CGS units"] = np.bytes_(" ".join(parts) + " [ cgs ]" if parts
                                                                   else "[ - ] ")


def _pad3(values: np.ndarray, fill: float = 0.0) -> np.ndarray:
    out = np.full((values.shape[0], 3), fill, dtype=values.dtype)
    out[:, : values.shape[1]] = values
    return out


def _flat_parameters(data: Mapping, prefix: str = "") -> dict[str, str]:
    out: dict[str, str] = {}
    for key, value in data.items():
        name = f"{prefix}:{key}" if prefix else str(key)
        if isinstance(value, Mapping):
            out.update(_flat_parameters(value, name))
        else:
            out[name] = str(value)
    return out


def write_snapshot(
    path: str | os.PathLike,
    positions: np.ndarray,
    fields: Mapping[str, np.ndarray],
    time: float,
    *,
    lower,
    upper,
    periodic,
    gamma: float,
    kernel: str = "",
    kernel_support: float = 0.0,
    parameters: Mapping | None = None,
    code: Mapping[str, str] | None = None,
) -> Path:
    """Write one snapshot in the SWIFT layout (see the module docstring), atomically; return its path.

    positions: (N, d), d in 1, 2, 3; fields: state field name -> (N,) or (N, d) array (names of
    :data:`FIELD_NAMES` get SWIFT's dataset names, others keep theirs); lower, upper, periodic: the
    domain (d entries each); gamma: the adiabatic index; kernel, kernel_support: the smoothing
    kernel's name and support radius in units of h; parameters: the resolved config as nested tables
    (written flat to /Parameters); code: extra /Code attributes (versions).
    """
    import h5py

    path = Path(path)
    if path.suffix != ".hdf5":
        raise ValueError(f"HDF5 snapshot path must end in .hdf5; got {str(path)!r}")
    pos = np.asarray(positions, dtype=np.float64)
    if pos.ndim != 2 or pos.shape[1] not in (1, 2, 3):
        raise ValueError(f"positions must have shape (N, d) with d in 1, 2, 3; got shape {pos.shape}")
    n, d = pos.shape
    lower = np.asarray(lower, dtype=np.float64).reshape(-1)
    upper = np.asarray(upper, dtype=np.float64).reshape(-1)
    if lower.shape != (d,) or upper.shape != (d,) or len(tuple(periodic)) != d:
        raise ValueError(f"the domain must have {d} entries per corner (positions are {d}D); got lower {lower}, "
                         f"upper {upper}, periodic {tuple(periodic)}")
    box = np.ones(3)
    box[:d] = upper - lower
    origin = np.zeros(3)
    origin[:d] = lower
    counts = np.zeros(6, dtype=np.int64)
    counts[0] = n

    arrays = []
    for name, values in fields.items():
        a = np.asarray(values)
        if a.dtype == np.bool_:
            a = a.astype(np.uint8)
        if a.shape == (n, d):
            a = _pad3(a)
        elif a.shape != (n,):
            raise ValueError(f"field {name!r} has shape {a.shape}; expected ({n},) or ({n}, {d}) to match positions "
                             f"{pos.shape}")
        arrays.append((name, a))

    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_output(path) as tmp:
        with h5py.File(tmp, "w") as f:
            header = f.create_group("Header")
            header.attrs["Time"] = np.float64(time)
            header.attrs["BoxSize"] = box
            header.attrs["BoxLower"] = origin
            # 3 whatever the run's dimension (HydroScheme/Dimension): yt's particle index needs three axes.
            header.attrs["Dimension"] = np.int32(3)
            header.attrs["NumPart_ThisFile"] = counts
            header.attrs["NumPart_Total"] = counts.astype(np.uint32)
            header.attrs["NumPart_Total_HighWord"] = (counts >> 32).astype(np.uint32)
            header.attrs["MassTable"] = np.zeros(6)
            header.attrs["NumFilesPerSnapshot"] = np.int32(1)
            header.attrs["ThisFile"] = np.int32(0)
            header.attrs["Redshift"] = np.float64(0.0)
            header.attrs["Scale-factor"] = np.float64(1.0)
            header.attrs["Flag_Entropy_ICs"] = np.zeros(6, dtype=np.int32)
            # yt's swift frontend selects itself by this tag (and decodes it: it must be bytes).
            header.attrs["Code"] = np.bytes_("SWIFT")

            units = f.create_group("Units")
            for label, symbol in (("length", "L"), ("mass", "M"), ("time", "t"), ("current", "I"),
                                  ("temperature", "T")):
                units.attrs[f"Unit {label} in cgs (U_{symbol})"] = np.float64(1.0)
            units.attrs["Note"] = np.bytes_(_UNITS_NOTE)
            f.create_group("InternalCodeUnits").attrs.update(dict(units.attrs))

            f.create_group("Cosmology").attrs["Cosmological run"] = np.array([0], dtype=np.int32)
            f.create_group("Policy").attrs["cosmological integration"] = np.int32(0)
            code_group = f.create_group("Code")
            code_group.attrs["Code"] = np.bytes_("warp_sph")
            for key, value in (code or {}).items():
                code_group.attrs[key] = np.bytes_(str(value))

            hydro = f.create_group("HydroScheme")
            hydro.attrs["Scheme"] = np.bytes_("warp_sph")
            hydro.attrs["Adiabatic index"] = np.array([gamma], dtype=np.float64)
            hydro.attrs["Dimension"] = np.array([d], dtype=np.int32)
            hydro.attrs["Kernel function"] = np.bytes_(kernel)
            hydro.attrs["Kernel gamma"] = np.array([kernel_support], dtype=np.float64)
            f.create_group("SubgridScheme")

            params = f.create_group("Parameters")
            flat = _flat_parameters(parameters or {})
            flat["InitialConditions:periodic"] = "1" if all(periodic) else "0"
            flat["warp_sph:domain_periodic"] = " ".join(str(int(bool(p))) for p in periodic)
            for key, value in flat.items():
                params.attrs[key] = np.bytes_(value)

            gas = f.create_group("PartType0")
            coordinates = gas.create_dataset("Coordinates", data=_pad3(pos - lower, fill=0.5))
            _unit_attributes(coordinates, (0.0, 1.0, 0.0),
                             "Co-moving positions of the particles: the run's positions minus Header/BoxLower")
            for name, a in arrays:
                dataset_name, _, description = FIELD_NAMES.get(name, (name, None, f"the state field {name!r}"))
                dataset = gas.create_dataset(dataset_name, data=a)
                _unit_attributes(dataset, _exponents(name, gamma), description)
    return path


def gather(comm, positions: np.ndarray, fields: Mapping[str, np.ndarray]) -> tuple[np.ndarray, dict]:
    """Collective: every process's particles (positions, fields) on every process, in particle-id order."""
    positions = comm.allgatherv(np.ascontiguousarray(positions))
    fields = {name: comm.allgatherv(np.ascontiguousarray(values)) for name, values in fields.items()}
    order = np.argsort(fields["particle_id"], kind="stable")
    return positions[order], {name: values[order] for name, values in fields.items()}


def write_gathered_snapshot(comm, path: str | os.PathLike, positions: np.ndarray, fields: Mapping[str, np.ndarray],
                            time: float, **attributes) -> Path:
    """:func:`write_snapshot` of a run on one or several processes (comm None or of size 1: this one).

    On several processes the call is collective: the particles are gathered (:func:`gather`), rank 0
    writes the file, and an error there is raised on every rank alike (a RuntimeError carrying its
    type and message), so that no rank goes on alone. Returns the path on every rank."""
    path = Path(path)
    if comm is None or comm.size == 1:
        return write_snapshot(path, positions, fields, time, **attributes)
    positions, fields = gather(comm, positions, fields)
    error = None
    if comm.rank == 0:
        try:
            write_snapshot(path, positions, fields, time, **attributes)
        except (OSError, ValueError) as exc:
            error = f"{type(exc).__name__}: {exc}"
    error = comm.bcast(error, root=0)
    if error is not None:
        raise RuntimeError(f"HDF5 snapshot {path.name} (written by rank 0): {error}")
    return path
