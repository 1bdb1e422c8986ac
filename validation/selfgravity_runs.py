"""The long self-gravity validation runs: Evrard to t = 3 and the polytrope over several dynamical times.

    python validation/selfgravity_runs.py [--device cpu] [--evrard 12,16,20] [--polytrope 12,16,20]
                                          [--polytrope-t-dyn 3] [--out validation/selfgravity]

Runs `warp_sph.validation.validate_evrard` / `validate_polytrope` (configs/evrard.toml,
configs/polytrope.toml) at the given resolutions and writes to OUT:
  report.md, results.json, evrard.png, polytrope.png   (the validation report of these two problems)
  evrard_energy.csv        resolution, particles, t, kinetic, thermal, potential, total per sample
  evrard_reference_1d.csv  the same columns for the 1D Lagrangian reference (resolution = shells)
  polytrope_l1.csv         resolution, particles, t / t_dyn, binned relative L1 density error
and copies evrard.png to docs/images/evrard_energy.png (256 colours with PIL). An empty list (--evrard "") skips a problem.
"""

import argparse
import csv
import shutil
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

import warp as wp  # noqa: E402

from warp_sph.validation import validate_evrard, validate_polytrope  # noqa: E402
from warp_sph.validation.report import default_meta, format_table, write_report  # noqa: E402


def _ints(text: str):
    return tuple(int(x) for x in text.split(",") if x.strip())


def _git_revision() -> str:
    try:
        rev = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                             text=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10).stdout.strip()
        return (rev + ("+dirty" if dirty else "")) or "unknown"
    except Exception:
        return "unknown"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--evrard", default="12,16,20", help="resolutions (lattice points across the diameter)")
    parser.add_argument("--polytrope", default="12,16,20", help="resolutions")
    parser.add_argument("--polytrope-t-dyn", type=float, default=3.0, help="polytrope end time in dynamical times")
    parser.add_argument("--out", default=str(ROOT / "validation" / "selfgravity"))
    args = parser.parse_args(argv)
    wp.config.quiet = True
    wp.init()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    log = lambda m: print(m, flush=True)  # noqa: E731
    results, start = [], time.perf_counter()
    if _ints(args.evrard):
        t0 = time.perf_counter()
        result = validate_evrard(resolutions=_ints(args.evrard), device=args.device, configs_dir=ROOT / "configs", log=log)
        result["problem_wall_s"] = time.perf_counter() - t0
        results.append(result)
        with open(out / "evrard_energy.csv", "w", newline="") as f:
            writer = csv.writer(f)
            writer.writerow(["resolution", "particles", "t", "kinetic", "thermal", "potential", "total"])
            for run in result["runs"]:
                for row in zip(run["times"], run["kinetic"], run["thermal"], run["potential"], run["total"]):
                    writer.writerow([run["resolution"], run["particles"]] + [f"{v:.8g}" for v in row])
        ref = result["plot"]["reference"]
        with open(out / "evrard_reference_1d.csv", "w", newline="") as f:
            writer = csv.writer(f)
            writer.writerow(["shells", "t", "kinetic", "thermal", "potential", "total"])
            for row in zip(ref["time"], ref["kinetic"], ref["thermal"], ref["potential"], ref["total"]):
                writer.writerow([ref["shells"]] + [f"{v:.8g}" for v in row])
    if _ints(args.polytrope):
        t0 = time.perf_counter()
        result = validate_polytrope(resolutions=_ints(args.polytrope), device=args.device, configs_dir=ROOT / "configs",
                                    log=log,
                                    t_end_dynamical=args.polytrope_t_dyn)
        result["problem_wall_s"] = time.perf_counter() - t0
        results.append(result)
        with open(out / "polytrope_l1.csv", "w", newline="") as f:
            writer = csv.writer(f)
            writer.writerow(["resolution", "particles", "t_over_t_dyn", "l1_relative_density"])
            for run in result["runs"]:
                for t, err in zip(run["times"], run["l1_series"]):
                    writer.writerow([run["resolution"], run["particles"], f"{t / result['dynamical_time']:.6g}",
                                     f"{err:.6g}"])
    total = time.perf_counter() - start
    meta = default_meta(args.device, False, [r["problem"] for r in results],
                        {"git": _git_revision(), "total_wall_s": f"{total:.1f}",
                         "command": "python validation/selfgravity_runs.py " + " ".join(argv or sys.argv[1:])})
    path = write_report(results, out, meta)
    if (out / "evrard.png").exists():
        images = ROOT / "docs" / "images"
        images.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(out / "evrard.png", images / "evrard_energy.png")
        try:  # a 256-colour palette keeps the README picture small (as docs/make_images.py does)
            from PIL import Image

            with Image.open(images / "evrard_energy.png") as image:
                small = image.convert("RGB").quantize(colors=256)
            small.save(images / "evrard_energy.png", optimize=True)
        except ImportError:
            pass
    for result in results:
        print(f"## {result['problem']} (t_end = {result['t_end']:g})")
        print(format_table(result))
        print()
    print(f"report: {path} (total {total:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
