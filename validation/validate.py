"""Validation runner: every problem at several resolutions, errors against exact solutions, cost next to error.

    python validation/validate.py [--device cpu|cuda:0] [--quick] [--only sod,toro_3,...] [--out validation_report]

Writes OUT/report.md (one markdown table per problem), OUT/results.json and OUT/<problem>.png (plots
need matplotlib; without it they are skipped with a note). Prints the tables at the end.
Problems: sod, toro_1..toro_5, sedov_2d, sedov_3d, noh_2d, gresho, kelvin_helmholtz, evrard, polytrope
(definitions in warp_sph/validation/metrics.py and problems/). --quick: small sizes (about 2-3
minutes on a 2-core CPU with a warm kernel cache).
"""

import argparse
import subprocess
import sys
import time
import traceback
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

import warp as wp  # noqa: E402

from warp_sph.validation import PROBLEMS, run_problem  # noqa: E402
from warp_sph.validation.report import default_meta, format_table, write_report  # noqa: E402


def _git_revision() -> str:
    try:
        rev = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                             text=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain"], capture_output=True, text=True,
                               timeout=10).stdout.strip()
        return (rev + ("+dirty" if dirty else "")) or "unknown"
    except Exception:
        return "unknown"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", default=None, help="cpu, cuda, cuda:N (default: cuda:0 if present, else cpu)")
    parser.add_argument("--quick", action="store_true", help="small resolutions and short runs")
    parser.add_argument("--only", default=None, help="comma-separated problems: " + ",".join(PROBLEMS))
    parser.add_argument("--out", default="validation_report", help="report directory (created)")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    args = parser.parse_args(argv)

    wp.config.quiet = True
    wp.init()
    device = args.device or ("cuda:0" if wp.is_cuda_available() else "cpu")
    names = list(PROBLEMS) if not args.only else [n.strip() for n in args.only.split(",") if n.strip()]
    unknown = [n for n in names if n not in PROBLEMS]
    if unknown:
        parser.error(f"unknown problem(s) {', '.join(unknown)}: choose from {', '.join(PROBLEMS)}")

    dev = wp.get_device(device)
    print(f"validate: device {dev} ({dev.name}), warp {wp.__version__}, {'quick' if args.quick else 'default'} "
          f"settings, problems {', '.join(names)}", flush=True)
    start = time.perf_counter()
    results = []
    for name in names:
        t0 = time.perf_counter()
        print(f"{name} ...", flush=True)
        try:
            result = run_problem(name, device=device, quick=args.quick, configs_dir=ROOT / "configs",
                                 log=lambda m: print(m, flush=True))
        except Exception as exc:  # one broken problem must not lose the others' report
            traceback.print_exc()
            result = {"problem": name, "kind": "error", "error": f"{type(exc).__name__}: {exc}", "runs": [],
                      "columns": []}
        result["problem_wall_s"] = time.perf_counter() - t0
        print(f"{name}: done in {result['problem_wall_s']:.1f} s", flush=True)
        results.append(result)
    total = time.perf_counter() - start
    meta = default_meta(device, args.quick, names, {"git": _git_revision(), "total_wall_s": f"{total:.1f}"})
    path = write_report(results, Path(args.out), meta, plots=not args.no_plots)

    print()
    for result in results:
        print(f"## {result['problem']}" + (f" (t_end = {result['t_end']:g})" if result.get("t_end") else ""))
        print(f"failed: {result['error']}" if result.get("error") else format_table(result))
        print()
    print(f"report: {path} (total {total:.1f} s)")
    return 1 if any(r.get("error") for r in results) else 0


if __name__ == "__main__":
    sys.exit(main())
