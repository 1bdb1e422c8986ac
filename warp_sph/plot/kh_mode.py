"""Kelvin-Helmholtz runs: the McNally et al. (2012) mode amplitude M(t) of every snapshot over the
reference points of their Fig. 4."""

from __future__ import annotations

import math

import numpy as np

from .common import UNITS, RunData, as_run_data, new_figure

KH_SIZE = (6.4, 4.6)

KH_REFERENCE = ((0.0, 0.0100), (0.18, 0.0081), (0.5, 0.0105), (0.8, 0.0269), (1.0, 0.0475), (1.2, 0.0798),
                (1.5, 0.148))
"""(t, M) of McNally, Lyra & Passy (2012, ApJS 201, 18) Fig. 4, the 4096^2 Pencil Code run, as digitised
(docs/references.md): M(0), the minimum near t = 0.18, then up to t = 1.5 where the paper stops."""

KH_REFERENCE_SETUP = {"density_outer": 1.0, "density_inner": 2.0, "velocity_outer": 0.5, "velocity_inner": -0.5,
                      "pressure": 2.5, "interface_width": 0.025, "perturbation": 0.01, "wavenumber": 2}
"""The scene keys of McNally et al.'s set-up (with gamma = 5/3): the reference holds for these only."""


def kh_mode_series(run: RunData) -> tuple[np.ndarray, np.ndarray]:
    """(times, M) of every snapshot: :func:`warp_sph.analysis.profiles.kh_mode_amplitude` with the
    particle volumes m / rho and the config's seed wavenumber, as the validation runner measures it."""
    from ..analysis.profiles import kh_mode_amplitude

    wavenumber = run.config.scene.wavenumber if run.config is not None and run.scene_type == "kelvin_helmholtz" else 2
    times, amplitudes = [], []
    for snap in run.series:
        times.append(snap.time)
        amplitudes.append(kh_mode_amplitude(snap.positions[:, :2], snap["velocity"][:, 1],
                                            snap["mass"] / snap["density"], wavenumber=wavenumber))
    return np.array(times), np.array(amplitudes)


def _kh_standard_setup(run: RunData) -> bool:
    config = run.config
    if config is None or config.scene_type != "kelvin_helmholtz":
        return False
    same = all(math.isclose(getattr(config.scene, key), value, rel_tol=1e-9) for key, value in KH_REFERENCE_SETUP.items())
    return same and math.isclose(config.eos.gamma, 5.0 / 3.0, rel_tol=1e-9)


def draw_kh_mode(fig, run: RunData, series: tuple[np.ndarray, np.ndarray] | None = None) -> dict:
    """M(t) of the run (line with markers, gid ``"sph"``) over McNally et al.'s reference points
    (gid ``"reference"``), log y axis. Returns ``{"times", "amplitudes", "reference", "standard_setup"}``."""
    times, amplitudes = series if series is not None else kh_mode_series(run)
    fig.clf()
    ax = fig.add_subplot()
    config = run.config
    resolution = f", resolution {config.scene.resolution}" if config is not None and config.scene_type == "kelvin_helmholtz" else ""
    (sph,) = ax.plot(times, amplitudes, "-o", ms=3, lw=1.3, color="tab:blue", label=f"{run.name}{resolution}")
    sph.set_gid("sph")
    standard = _kh_standard_setup(run)
    ref_t, ref_m = np.array(KH_REFERENCE).T
    label = "McNally et al. (2012) Fig. 4, 4096$^2$ Pencil Code (digitised)"
    if not standard:
        label += "\nfor their set-up, which this run's differs from"
    (ref,) = ax.plot(ref_t, ref_m, "s--", ms=5, lw=0.8, color="black", mfc="none", label=label)
    ref.set_gid("reference")
    ax.set_yscale("log")
    ax.set_xlabel("t")
    ax.set_ylabel(f"mode amplitude M ({UNITS})")
    ax.grid(alpha=0.3, which="both")
    ax.legend(loc="upper left", fontsize="small")
    ax.set_title(f"{run.name}: Kelvin-Helmholtz mode amplitude M(t)", fontsize="medium")
    return {"times": times, "amplitudes": amplitudes, "reference": KH_REFERENCE, "standard_setup": standard}


def kh_mode_figure(run):
    """A matplotlib Figure of the Kelvin-Helmholtz mode amplitude M(t) of every snapshot."""
    run = as_run_data(run)
    fig = new_figure(KH_SIZE)
    fig.warp_sph_info = draw_kh_mode(fig, run)
    return fig
