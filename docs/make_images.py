"""Regenerate the pictures under docs/images/ (shown in README.md).

    python docs/make_images.py            # runs ~1 min on a CPU; needs matplotlib, and pvpython for the last one

1. Sod, the full shipped config (`warp-sph run configs/sod.toml`): profiles at t = 0.2 over the
   exact solution -> docs/images/sod_profiles.png
2. Kelvin-Helmholtz at resolution 64 to t = 0.5: the density map -> docs/images/kh_density.png and
   the conserved totals -> docs/images/kh_totals.png
3. The same run in ParaView (benchmarks/paraview_screenshot.py: Point Gaussian, coloured by
   density) -> docs/images/paraview_kh_density.png (skipped with a message without pvpython)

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


def main() -> int:
    sys.path.insert(0, str(REPO))
    from warp_sph.plot import map_figure, profile_figure, totals_figure

    IMAGES.mkdir(parents=True, exist_ok=True)
    sod = _run("sod.toml", "sod")
    profile_figure(sod, -1).savefig(IMAGES / "sod_profiles.png", dpi=DPI)
    _shrink(IMAGES / "sod_profiles.png")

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
    subprocess.run([sys.executable, str(REPO / "benchmarks" / "paraview_screenshot.py"), str(kh), str(shot),
                    "--size", "720x540"], check=True)
    _shrink(shot)
    return 0


if __name__ == "__main__":
    sys.exit(main())
