"""Regenerate the pictures under docs/images/ (shown in README.md).

    python docs/make_images.py            # ~10 min on a busy 2-core CPU; needs matplotlib, and pvpython for the ParaView one
    python docs/make_images.py rayleigh_taylor sedov    # only the pictures named (names below)

Run times measured on the shared 2-core development CPU (under load from other jobs): Sedov 3D 25 s,
Sedov 2D 37 s, Noh 46 s, Gresho 4 s, polytrope 14 s, Rayleigh-Taylor 112 s, Kelvin-Helmholtz 244 s
(the longest: 6234 particles to t = 1.5, to compare M(t) with the whole reference).

* ``sod``: the full shipped config (`warp-sph run configs/sod.toml`): profiles at t = 0.2 over the
  exact solution -> sod_profiles.png
* ``kelvin_helmholtz``: resolution 64 to t = 1.5 (the end of McNally et al.'s Fig. 4): the density
  map at t = 0.5 -> kh_density.png, the mode amplitude M(t) of every snapshot against the reference
  -> kh_mode.png, the conserved totals -> kh_totals.png; the same run at t = 0.5 in ParaView
  (docs/paraview_screenshot.py: Point Gaussian, coloured by density) ->
  paraview_kh_density.png (skipped with a message without pvpython)
* ``sedov``: 3D at resolution 24 to t = 0.03: the density slice through the centre ->
  sedov3d_slice.png and the radial profiles -> sedov3d_radial.png; 2D at resolution 64 to t = 0.1:
  the radial profiles -> sedov2d_radial.png
* ``noh``: 2D at 40 particles per unit length to t = 0.6: radial profiles -> noh_radial.png
* ``gresho``: resolution 32 to t = 1: v_phi(r) and P(r) -> gresho_radial.png
* ``polytrope``: the shipped config (2144 particles) to t = 2: radial profiles -> polytrope_radial.png
* ``rayleigh_taylor``: the shipped config at resolution 64 to t = 5 (frozen walls hatched): the
  density map -> rayleigh_taylor.png

Runs go to runs/docs/ (git-ignored). PNGs are reduced to a 256-colour palette to stay small.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
IMAGES = REPO / "docs" / "images"
RUNS = REPO / "runs" / "docs"
DPI = 90
NAMES = ("sod", "kelvin_helmholtz", "sedov", "noh", "gresho", "polytrope", "rayleigh_taylor")


def _shrink(path: Path) -> None:
    from PIL import Image

    with Image.open(path) as image:
        small = image.convert("RGB").quantize(colors=256)
    small.save(path, optimize=True)
    print(f"{path.relative_to(REPO)}: {path.stat().st_size / 1024:.0f} kB")


def _save(fig, name: str) -> None:
    fig.savefig(IMAGES / name, dpi=DPI)
    _shrink(IMAGES / name)


def _run(config: str, name: str, *overrides: str) -> Path:
    from warp_sph.cli import main

    out = RUNS / name
    argv = ["run", str(REPO / "configs" / config), "--out", str(out), "--overwrite", "--quiet"]
    for item in overrides:
        argv += ["--set", item]
    start = time.perf_counter()
    if main(argv) != 0:
        raise SystemExit(f"warp-sph {' '.join(argv)} failed")
    print(f"{name}: run took {time.perf_counter() - start:.0f} s")
    return out


def _index_at(run, t: float) -> int:
    return min(range(len(run.times)), key=lambda i: abs(run.times[i] - t))


def main(names=()) -> int:
    from warp_sph.plot import kh_mode_figure, load_run, map_figure, profile_figure, radial_figure, totals_figure

    unknown = set(names) - set(NAMES)
    if unknown:
        raise SystemExit(f"unknown picture set(s) {sorted(unknown)}: choose from {', '.join(NAMES)}")
    wanted = set(names) or set(NAMES)
    IMAGES.mkdir(parents=True, exist_ok=True)
    if "sod" in wanted:
        sod = _run("sod.toml", "sod")
        _save(profile_figure(sod, -1), "sod_profiles.png")

    if "sedov" in wanted:
        sedov3 = load_run(_run("sedov_3d.toml", "sedov_3d", "scene.resolution=24", "time.t_end=0.03"))
        _save(map_figure(sedov3, -1, "density"), "sedov3d_slice.png")
        _save(radial_figure(sedov3, -1), "sedov3d_radial.png")
        sedov2 = _run("sedov_2d.toml", "sedov_2d", "scene.resolution=64")
        _save(radial_figure(sedov2, -1), "sedov2d_radial.png")

    if "noh" in wanted:
        noh = _run("noh_2d.toml", "noh_2d", "scene.resolution=40")
        _save(radial_figure(noh, -1), "noh_radial.png")

    if "gresho" in wanted:
        gresho = _run("gresho.toml", "gresho", "scene.resolution=32")
        _save(radial_figure(gresho, -1), "gresho_radial.png")

    if "polytrope" in wanted:
        star = _run("polytrope.toml", "polytrope", "time.t_end=2.0")
        _save(radial_figure(star, -1), "polytrope_radial.png")

    if "rayleigh_taylor" in wanted:
        rt = _run("rayleigh_taylor.toml", "rayleigh_taylor", "scene.resolution=64", "output.interval=0.5")
        _save(map_figure(rt, -1, "density"), "rayleigh_taylor.png")

    if "kelvin_helmholtz" not in wanted:
        return 0
    kh = load_run(_run("kelvin_helmholtz.toml", "kelvin_helmholtz", "scene.resolution=64", "time.t_end=1.5",
                       "output.interval=0.05"))
    _save(map_figure(kh, _index_at(kh, 0.5), "density"), "kh_density.png")
    _save(kh_mode_figure(kh), "kh_mode.png")
    _save(totals_figure(kh), "kh_totals.png")

    if shutil.which("pvpython") is None:
        print("pvpython not found: docs/images/paraview_kh_density.png not regenerated", file=sys.stderr)
        return 0
    shot = IMAGES / "paraview_kh_density.png"
    subprocess.run([sys.executable, str(REPO / "docs" / "paraview_screenshot.py"), str(kh.path), str(shot),
                    "--size", "720x540", "--time", "0.5"], check=True)
    _shrink(shot)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
