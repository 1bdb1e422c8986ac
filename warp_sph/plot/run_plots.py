"""`warp-sph plot RUN_DIR`: the figures of a run directory, chosen by its scene and dimension
(plot_kinds), with colour and axis limits shared by all the snapshots of one call, and the movie."""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import numpy as np

from ..io.run_directory import PLOT_DIR
from .common import PlotError, RunData, field_values, load_run, merge_limits, require_matplotlib, require_pillow
from .evrard import EVRARD_SIZE, draw_evrard_energies
from .kh_mode import KH_SIZE, draw_kh_mode, kh_mode_series
from .maps import (
    DEFAULT_PIXELS,
    MAP_MODES,
    check_positive,
    draw_map,
    map_frame,
    map_size,
    positive_limits,
    render_snapshot,
)
from .profiles_1d import PROFILE_FIELDS, PROFILE_SIZE, draw_profiles, profile_limits
from .radial import RADIAL_SCENES, draw_radial_profiles, radial_limits, radial_profiles, radial_spec
from .totals import TOTALS_SIZE, draw_totals


def select_snapshots(spec: str, count: int) -> list[int]:
    """``all``, ``last``, ``few`` (first, last and two between) or comma-separated indices (negative from the end)."""
    spec = spec.strip()
    if spec == "all":
        return list(range(count))
    if spec == "last":
        return [count - 1]
    if spec == "few":
        return sorted({int(round(i)) for i in np.linspace(0, count - 1, min(count, 4))})
    try:
        indices = [int(part) for part in spec.split(",") if part.strip()]
    except ValueError:
        indices = None
    if not indices:
        raise PlotError(f"--snapshots {spec!r}: expected all, last, few or comma-separated indices such as 0,5,-1")
    bad = [i for i in indices if not -count <= i < count]
    if bad:
        raise PlotError(f"--snapshots {spec!r}: the run has {count} snapshots (indices 0..{count - 1}); got {bad}")
    return sorted({i % count for i in indices})


def plot_kinds(run: RunData) -> list[str]:
    """What `warp-sph plot` draws for this run: "profiles" (1D), "maps", "radial" (also the atmosphere's
    height profile), "kh_mode", "evrard", "totals"."""
    kinds = ["profiles"] if run.dimension == 1 else ["maps"]
    if run.scene_type in RADIAL_SCENES and run.config is not None:
        kinds.append("radial")
    if run.scene_type == "kelvin_helmholtz":
        kinds.append("kh_mode")
    if run.scene_type == "evrard" and run.config is not None:
        kinds.append("evrard")
    return kinds + ["totals"]


class _Output:
    def __init__(self, out_dir: Path, dpi: int, log):
        self.out_dir, self.dpi, self.log = out_dir, dpi, log
        self.files: list[str] = []

    def save(self, fig, name: str) -> str:
        path = self.out_dir / name
        fig.savefig(path, dpi=self.dpi)
        self.wrote(path)
        return str(path)

    def wrote(self, path, note: str = "") -> None:
        self.files.append(str(path))
        if self.log is not None:
            print(f"wrote {path}{note}", file=self.log)


def plot_run(
    run_dir: str | os.PathLike,
    field: str = "density",
    snapshots: str = "all",
    movie: bool = False,
    out: str | os.PathLike | None = None,
    fps: float = 4.0,
    dpi: int = 110,
    log=None,
    map_mode: str = "slice",
    pixels=DEFAULT_PIXELS,
    device=None,
    log_scale: bool = False,
) -> dict:
    """Write the PNGs (and with ``movie``, a GIF of the maps or 1D profiles) of a run directory.

    The summary dict has ``run_directory``, ``out_directory``, ``dimension``, ``scene``, ``kinds``
    (:func:`plot_kinds`), ``field``, ``exact_solution`` (bool, 1D), ``frames`` (one dict per map or
    1D profile picture: ``index``, ``time``, ``file``, ``particles`` and, in 1D, ``exact`` and
    ``l1_density``), ``radial`` (one dict per radial-profile picture: ``index``, ``time``, ``file``,
    ``l1`` per panel), ``kh_mode`` (the M(t) PNG or None) and ``kh_series`` ((times, M) or None),
    ``evrard`` (the energies PNG of an evrard run or None), ``totals`` (the totals PNG or None), ``movie`` (the GIF or None) and ``files`` (every file written).
    ``log_scale``: a logarithmic colour scale for the maps (2D and 3D runs; a field with values <= 0 is a
    PlotError before anything is written).
    """
    Figure = require_matplotlib()
    if movie:
        require_pillow()
    run = load_run(run_dir)
    out_dir = Path(out) if out is not None else run.path / PLOT_DIR
    indices = select_snapshots(snapshots, len(run.entries))
    kinds = plot_kinds(run)
    # Fail on a bad --field or --map before anything is written.
    field_values(run.snapshot(indices[0]).fields, field, run.dimension)
    if map_mode not in MAP_MODES:
        raise PlotError(f"--map {map_mode!r}: choose one of {', '.join(MAP_MODES)}")
    if log_scale and run.dimension == 1:
        raise PlotError("--log: the log colour scale is for the maps of 2D and 3D runs; a 1D run draws profiles")
    if log_scale:
        for i in indices:  # every snapshot drawn, before anything is written
            check_positive(run.snapshot(i), field, run.dimension)
    out_dir.mkdir(parents=True, exist_ok=True)
    output = _Output(out_dir, dpi, log)

    frames: list[dict] = []
    movie_path = None
    one_d = run.dimension == 1
    if one_d:
        extra = None if field in PROFILE_FIELDS else field
        limits = profile_limits(run, indices, extra)
        fig = Figure(figsize=PROFILE_SIZE, layout="constrained")
        stem = "profiles"

        def draw(i):
            info = draw_profiles(fig, run, i, extra, limits)
            return {"exact": any(p["exact"] for p in info["panels"].values()), "l1_density": info["l1_density"],
                    "particles": info["particles"], "time": info["time"]}
    else:
        frame = map_frame(run, indices, map_mode)
        stem = field if frame.mode == "map" else f"{field}_{frame.mode}"
        # Rendered first so that the colour scale spans every frame; float32 copies are kept
        # (2 MB a frame at 512^2) rather than reading and rendering each snapshot twice.
        rendered = {}
        colour: dict = {}
        for i in indices:
            r = render_snapshot(run, run.snapshot(i), field, frame, pixels, device=device)
            merge_limits(colour, "map", r.image.values if not log_scale else
                         [v for v in positive_limits(r.image.values) or ()])
            r.image = dataclasses.replace(r.image, values=r.image.values.astype(np.float32),
                                          weights=r.image.weights.astype(np.float32))
            rendered[i] = r
        limits = colour.get("map")
        fig = Figure(figsize=map_size(frame.extent), layout="constrained")

        def draw(i):
            info = draw_map(fig, run, i, field, limits, frame, rendered=rendered.pop(i), log=log_scale)
            return {"particles": info["particles"], "time": info["time"]}

    writer = None
    if movie:
        from matplotlib.animation import PillowWriter

        movie_path = out_dir / f"{stem}.gif"
        writer = PillowWriter(fps=fps)
        writer.setup(fig, str(movie_path), dpi=dpi)
    try:
        for i in indices:
            frame_info = {"index": i, **draw(i)}
            frame_info["file"] = output.save(fig, f"{stem}_{i:05d}.png")
            if writer is not None:
                writer.grab_frame()
            frames.append(frame_info)
    finally:
        if writer is not None:
            writer.finish()
    if movie_path is not None:
        output.wrote(movie_path, f" ({len(indices)} frames, {fps:g} frames/s)")

    radial = []
    if "radial" in kinds:
        spec = radial_spec(run)
        datas = [radial_profiles(run, i, spec) for i in indices]
        limits = radial_limits(datas)
        fig = Figure(figsize=(6.4, 2.3 * len(spec.panels) + 1.0), layout="constrained")
        for data in datas:
            draw_radial_profiles(fig, run, data["index"], limits, data=data)
            path = output.save(fig, f"{data['stem']}_{data['index']:05d}.png")
            radial.append({"index": data["index"], "time": data["time"], "file": path,
                           "l1": {name: p["l1"] for name, p in data["panels"].items()}})

    kh_path, kh_series = None, None
    if "kh_mode" in kinds:
        fig = Figure(figsize=KH_SIZE, layout="constrained")
        kh_series = kh_mode_series(run)
        draw_kh_mode(fig, run, kh_series)
        kh_path = output.save(fig, "kh_mode.png")

    evrard_path = None
    if "evrard" in kinds:
        fig = Figure(figsize=EVRARD_SIZE, layout="constrained")
        draw_evrard_energies(fig, run)
        evrard_path = output.save(fig, "energies.png")

    totals_path = None
    totals_fig = Figure(figsize=TOTALS_SIZE, layout="constrained")
    if draw_totals(totals_fig, run) is not None:
        totals_path = output.save(totals_fig, "totals.png")
    return {
        "run_directory": str(run.path),
        "out_directory": str(out_dir),
        "dimension": run.dimension,
        "scene": run.scene_type,
        "kinds": kinds,
        "config_error": run.config_error,
        "field": field,
        "log_scale": bool(log_scale),
        "exact_solution": run.exact_solution is not None,
        "frames": frames,
        "radial": radial,
        "kh_mode": kh_path,
        "kh_series": kh_series,
        "evrard": evrard_path,
        "totals": totals_path,
        "movie": None if movie_path is None else str(movie_path),
        "files": output.files,
    }
