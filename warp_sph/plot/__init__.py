"""Pictures of a run directory (`warp-sph plot RUN_DIR`): profiles, maps, radial profiles against
exact solutions, the Kelvin-Helmholtz mode amplitude, conserved totals, movies.

    warp-sph plot runs/sod                      # 1D: density/velocity/pressure/internal energy profiles
    warp-sph plot runs/kelvin_helmholtz         # 2D: a density map per snapshot and M(t)
    warp-sph plot runs/sedov_3d --field pressure --snapshots last
    warp-sph plot runs/sedov_3d --map column    # 3D: column-integrated maps instead of slices
    warp-sph plot runs/kelvin_helmholtz --movie # also an animated GIF of the maps

What is drawn depends on the scene (config.toml) and the dimension:

* 1D (``riemann_1d`` and any 1D run): one figure per snapshot with the density, velocity, pressure
  and specific internal energy profiles (plus ``--field`` if it is another array), over the exact
  solution for ``riemann_1d`` (:class:`warp_sph.analysis.riemann.ExactRiemannSolution`). Frozen
  buffer particles are grey.
* 2D and 3D: a map per snapshot of ``--field``, rendered by SPH interpolation onto pixels
  (:mod:`warp_sph.analysis.render`, as SPLASH does): the 2D interpolant in 2D, a cross section
  through the middle of the box in 3D (``--map column``: the column integral along z). The frame
  is the box: periodic axes are filled to the edges (periodic images included), open axes span the
  particles. Frozen wall particles are included in the interpolation and their region is hatched.
* ``sedov``, ``noh``, ``gresho``, ``polytrope``: also radial profiles per snapshot against the
  analytic solution, built from the run's config.toml (Sedov: density, pressure, radial velocity
  against :class:`warp_sph.analysis.sedov.SedovSolution`; Noh: density (post-shock 16 in 2D,
  pre-shock (1 + t/r)^(d-1)), radial velocity, pressure; Gresho: v_phi and pressure; polytrope:
  density and pressure against Lane-Emden n = 1). Particles are dots, binned means a line with
  markers, the exact solution a black line.
* ``hydrostatic_atmosphere`` (1D and 2D): also ``height_NNNNN.png``, density, pressure and vertical
  velocity against the height over the isothermal equilibrium rho0 exp(-y/H), P = rho c^2, at rest.
* ``evrard``: also ``energies.png``, the kinetic, thermal, potential and total energy against time
  (from statistics.csv where the run has it, else totals.csv) over the 1D reference of
  :func:`warp_sph.analysis.self_gravity.evrard_reference_1d`.
* ``kelvin_helmholtz``: also ``kh_mode.png``, the McNally et al. (2012) mode amplitude M(t) of
  every snapshot on a log axis, over the reference points of their Fig. 4.
* Always: ``totals.png``, the conserved totals of ``totals.csv`` over time.

Colour and axis limits are shared by all the snapshots of one call, so the pictures (and the
movie frames) are comparable. ``--field`` takes any point array of the snapshots; a vector array
(``velocity``) gives its magnitude in 2D/3D and its x component in 1D, ``velocity_x``/``_y``/``_z``
one component. Maps of fields other than density are normalised interpolants (a constant field is
drawn exactly). Files go to ``RUN_DIR/plots`` unless ``--out`` says otherwise; ``warp-sph run
--overwrite`` removes that folder's pictures with the rest of the old run.

matplotlib is an optional dependency (``pip install 'warp-sph[plot]'``); ``--movie`` also needs
pillow, which matplotlib itself depends on. Only ``matplotlib.figure.Figure`` is used, never
pyplot, so plotting never changes the caller's matplotlib backend. Rendering uses Warp on its
default device (the CPU without a GPU).

Modules, one per figure kind: profiles_1d.py, maps.py, radial.py, kh_mode.py, evrard.py, totals.py; common.py
(RunData, the errors, labels and limits they share); run_plots.py (plot_run: which figures a run gets).
"""

from __future__ import annotations

from .common import (
    LABELS,
    MissingDependencyError,
    PlotError,
    RunData,
    UNITS,
    exact_solution,
    field_label,
    field_values,
    load_run,
)
from .profiles_1d import (
    PROFILE_FIELDS,
    PROFILE_SIZE,
    draw_profiles,
    profile_figure,
)
from .maps import (
    DEFAULT_PIXELS,
    MAP_MODES,
    MAP_SIZE,
    MapFrame,
    RenderedSnapshot,
    draw_map,
    map_figure,
    map_frame,
    map_size,
    render_snapshot,
)
from .radial import (
    RADIAL_SCENES,
    RadialPanel,
    RadialSpec,
    draw_radial_profiles,
    radial_figure,
    radial_profiles,
    radial_spec,
)
from .kh_mode import (
    KH_REFERENCE,
    KH_REFERENCE_SETUP,
    KH_SIZE,
    draw_kh_mode,
    kh_mode_figure,
    kh_mode_series,
)
from .evrard import (
    EVRARD_SIZE,
    draw_evrard_energies,
    evrard_energies,
    evrard_figure,
)
from .totals import (
    TOTALS_SIZE,
    draw_totals,
    totals_figure,
)
from .run_plots import (
    plot_kinds,
    plot_run,
    select_snapshots,
)

# Every figure kind's public names, as `from warp_sph.plot import ...` found them in the one module.
__all__ = [
    "DEFAULT_PIXELS",
    "draw_evrard_energies",
    "draw_kh_mode",
    "draw_map",
    "draw_profiles",
    "draw_radial_profiles",
    "draw_totals",
    "evrard_energies",
    "evrard_figure",
    "EVRARD_SIZE",
    "exact_solution",
    "field_label",
    "field_values",
    "kh_mode_figure",
    "kh_mode_series",
    "KH_REFERENCE",
    "KH_REFERENCE_SETUP",
    "KH_SIZE",
    "LABELS",
    "load_run",
    "map_figure",
    "map_frame",
    "MAP_MODES",
    "MAP_SIZE",
    "map_size",
    "MapFrame",
    "MissingDependencyError",
    "plot_kinds",
    "plot_run",
    "PlotError",
    "PROFILE_FIELDS",
    "profile_figure",
    "PROFILE_SIZE",
    "radial_figure",
    "radial_profiles",
    "RADIAL_SCENES",
    "radial_spec",
    "RadialPanel",
    "RadialSpec",
    "render_snapshot",
    "RenderedSnapshot",
    "RunData",
    "select_snapshots",
    "totals_figure",
    "TOTALS_SIZE",
    "UNITS",
]
