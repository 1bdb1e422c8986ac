"""Regenerate the pictures under docs/images/ (shown in README.md).

    python docs/make_images.py            # runs ~4 min on a CPU; needs matplotlib, and pvpython for the ParaView one
    python docs/make_images.py rayleigh_taylor    # only the pictures named (sod, kelvin_helmholtz, rayleigh_taylor)

1. Sod, the full shipped config (`warp-sph run configs/sod.toml`): profiles at t = 0.2 over the
   exact solution -> docs/images/sod_profiles.png
2. Kelvin-Helmholtz at resolution 64 to t = 0.5: the density map -> docs/images/kh_density.png and
   the conserved totals -> docs/images/kh_totals.png
3. The same run in ParaView (docs/paraview_screenshot.py: Point Gaussian, coloured by
   density) -> docs/images/paraview_kh_density.png (skipped with a message without pvpython)
4. Rayleigh-Taylor, the shipped config at resolution 96 to t = 5 (6144 particles, frozen walls
   included; ~2.5 min on 2 CPU cores): the density map -> docs/images/rayleigh_taylor.png

Runs go to runs/docs/ (git-ignored). PNGs are reduced to a 256-colour palette to stay small.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
IMAGES = REPO / "docs" / "images"
RUNS = REPO / "runs" / "docs"
DPI = 90


def _shrink(path: Path) -> None:
    from PIL import Image

    with Image.open(path) as image:
        small = image.convert("RGB").quantize(colors=256)
    small.save(path, optimize=True)
    print(f"{path.relative_to(REPO)}: {path.stat().st_size / 1024:.0f} kB")


def _run(config: str, name: str, *overrides: str) -> Path:
    from warp_sph.cli import main

    out = RUNS / name
    argv = ["run", str(REPO / "configs" / config), "--out", str(out), "--overwrite", "--quiet"]
    for item in overrides:
        argv += ["--set", item]
    if main(argv) != 0:
        raise SystemExit(f"warp-sph {' '.join(argv)} failed")
    return out


def main(names=()) -> int:
    from warp_sph.plot import map_figure, profile_figure, totals_figure

    wanted = set(names) or {"sod", "kelvin_helmholtz", "rayleigh_taylor"}
    IMAGES.mkdir(parents=True, exist_ok=True)
    if "sod" in wanted:
        sod = _run("sod.toml", "sod")
        profile_figure(sod, -1).savefig(IMAGES / "sod_profiles.png", dpi=DPI)
        _shrink(IMAGES / "sod_profiles.png")

    if "rayleigh_taylor" in wanted:
        from matplotlib.figure import Figure

        from warp_sph.plot import draw_map, load_run

        rt = load_run(_run("rayleigh_taylor.toml", "rayleigh_taylor", "scene.resolution=96", "output.interval=0.5"))
        # A figure of the column's aspect (the default map size suits square boxes).
        fig = Figure(figsize=(4.0, 6.4), layout="constrained")
        draw_map(fig, rt, len(rt.entries) - 1, "density")
        fig.savefig(IMAGES / "rayleigh_taylor.png", dpi=DPI)
        _shrink(IMAGES / "rayleigh_taylor.png")

    if "kelvin_helmholtz" not in wanted:
        return 0
    kh = _run("kelvin_helmholtz.toml", "kelvin_helmholtz", "scene.resolution=64", "time.t_end=0.5",
              "output.interval=0.05")
    map_figure(kh, -1, "density").savefig(IMAGES / "kh_density.png", dpi=DPI)
    _shrink(IMAGES / "kh_density.png")
    totals_figure(kh).savefig(IMAGES / "kh_totals.png", dpi=DPI)
    _shrink(IMAGES / "kh_totals.png")

    if shutil.which("pvpython") is None:
        print("pvpython not found: docs/images/paraview_kh_density.png not regenerated", file=sys.stderr)
        return 0
    shot = IMAGES / "paraview_kh_density.png"
    subprocess.run([sys.executable, str(REPO / "docs" / "paraview_screenshot.py"), str(kh), str(shot),
                    "--size", "720x540"], check=True)
    _shrink(shot)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
