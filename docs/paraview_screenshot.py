"""Render a 2D run's density in ParaView (Point Gaussian, coloured by density) to a PNG, off screen.

    python docs/paraview_screenshot.py RUN_DIR OUT.png [--time T] [--size 800x600] [--field density]
    pvpython docs/paraview_screenshot.py RUN_DIR OUT.png          # the same, already in ParaView

Made for the Kelvin-Helmholtz run (docs/images/paraview_kh_density.png):

    warp-sph run configs/kelvin_helmholtz.toml --out runs/kh64 --set scene.resolution=64 \
        --set time.t_end=0.5 --set output.interval=0.05
    python docs/paraview_screenshot.py runs/kh64 docs/images/paraview_kh_density.png

The render is what a user gets in the GUI with File > Open sim.pvd, the Point Gaussian
representation, Coloring: density, at the last time (or --time): particles as splats of the
particles' radius, the default colour map, a colour legend, the camera looking down z.

Run under plain Python, the script starts ParaView's `pvpython` on itself (from PATH, or $PVPYTHON).
Rendering needs an OpenGL context: ParaView builds with EGL or OSMesa render off screen anywhere
(`--force-offscreen-rendering` is passed); an X build (Debian's `paraview` package) needs a
display, so without $DISPLAY the script wraps pvpython in `xvfb-run -a` when xvfb-run exists
(apt-get install xvfb).
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path


def _arguments(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", help="run directory written by `warp-sph run` (holds sim.pvd)")
    parser.add_argument("out", help="PNG to write")
    parser.add_argument("--time", type=float, help="simulation time to show (default: the last snapshot)")
    parser.add_argument("--size", default="800x600", help="image size WIDTHxHEIGHT in pixels (default 800x600)")
    parser.add_argument("--field", default="density", help="point array to colour by (default density)")
    return parser.parse_args(argv)


def _in_paraview() -> bool:
    try:
        import paraview.simple  # noqa: F401
    except ImportError:
        return False
    return True


def _relaunch(argv) -> int:
    """Plain Python: run this script again under pvpython (with xvfb-run when there is no display)."""
    pvpython = os.environ.get("PVPYTHON") or shutil.which("pvpython")
    if pvpython is None:
        print("paraview_screenshot: pvpython not found; install ParaView (e.g. apt-get install paraview) "
              "or set $PVPYTHON", file=sys.stderr)
        return 2
    command = [pvpython, "--force-offscreen-rendering", str(Path(__file__).resolve()), *argv]
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")}
    if os.environ.get("DISPLAY") or not shutil.which("xvfb-run"):
        return subprocess.call(command, env=env)
    # An Xvfb that is not ready yet ("bad X server connection") happens now and then: try again.
    for attempt in range(3):
        rc = subprocess.call(["xvfb-run", "-a", "-s", "-screen 0 1600x1200x24", *command], env=env)
        if rc == 0:
            break
        print(f"paraview_screenshot: pvpython under xvfb-run failed (exit {rc}), attempt {attempt + 1} of 3",
              file=sys.stderr)
    return rc


def _pvd_times(pvd: Path) -> list[float]:
    return [float(ds.get("timestep")) for ds in ET.parse(pvd).getroot().iter("DataSet")]


def render(run_dir: str, out: str, time: float | None = None, size: str = "800x600", field: str = "density") -> None:
    from paraview import simple

    pvd = Path(run_dir) / "sim.pvd"
    if not pvd.is_file():
        raise SystemExit(f"paraview_screenshot: {pvd} not found")
    times = _pvd_times(pvd)
    t = times[-1] if time is None else min(times, key=lambda s: abs(s - time))
    width, height = (int(v) for v in size.lower().split("x"))

    reader = simple.OpenDataFile(str(pvd))
    reader.UpdatePipeline(t)
    view = simple.CreateRenderView()
    view.ViewSize = [width, height]
    view.ViewTime = t
    view.OrientationAxesVisibility = 0
    view.Background = [1.0, 1.0, 1.0]
    if hasattr(view, "UseColorPaletteForBackground"):
        view.UseColorPaletteForBackground = 0
    display = simple.Show(reader, view)
    display.SetRepresentationType("Point Gaussian")
    # Splat radius ~ half the particle spacing: smoothing_length / (2 eta) with eta ~ 1.2.
    h = reader.PointData["smoothing_length"].GetRange()
    display.GaussianRadius = 0.55 * h[0] / 1.2
    display.ShaderPreset = "Plain circle"
    simple.ColorBy(display, ("POINTS", field))
    display.RescaleTransferFunctionToDataRange(True, False)
    display.SetScalarBarVisibility(view, True)
    bar = simple.GetScalarBar(simple.GetColorTransferFunction(field), view)
    bar.Title = field
    bar.ComponentTitle = ""
    bar.TitleColor = bar.LabelColor = [0.0, 0.0, 0.0]
    bar.WindowLocation = "Any Location"
    bar.Orientation = "Vertical"
    bar.Position = [0.85, 0.1]
    bar.HorizontalTitle = 1
    bar.ScalarBarLength = 0.7
    text = simple.Text(Text=f"{Path(run_dir).resolve().name}  t = {t:.3g}  ({field}, Point Gaussian)")
    label = simple.Show(text, view)
    label.Color = [0.0, 0.0, 0.0]
    label.FontSize = 14
    label.WindowLocation = "Upper Center"
    view.InteractionMode = "2D"
    simple.ResetCamera(view)
    x0, x1, y0, y1, _, _ = reader.GetDataInformation().GetBounds()
    # The particles sit left of centre, leaving the right margin to the colour legend.
    centre = [0.5 * (x0 + x1) + 0.15 * (x1 - x0), 0.5 * (y0 + y1)]
    view.CameraPosition = [*centre, 10.0 * max(x1 - x0, y1 - y0, 1e-30)]
    view.CameraFocalPoint = [*centre, 0.0]
    view.CameraViewUp = [0.0, 1.0, 0.0]
    simple.ResetCamera(view)
    view.CameraParallelScale = 0.6 * max(y1 - y0, (x1 - x0) * height / width)
    simple.Render(view)
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    simple.SaveScreenshot(str(out), view, ImageResolution=[width, height], TransparentBackground=0)
    print(f"wrote {out} (t = {t:g}, {reader.GetDataInformation().GetNumberOfPoints()} particles)")
    # Release the view (and its OpenGL context) before the interpreter exits: tearing it down at exit
    # fails with GLXBadContext under Xvfb.
    simple.Delete(view)
    del view


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    args = _arguments(argv)
    if not _in_paraview():
        return _relaunch(argv)
    render(args.run_dir, args.out, args.time, args.size, args.field)
    return 0


if __name__ == "__main__":
    sys.exit(main())
