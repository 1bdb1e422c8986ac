"""The glass against the cubic lattice on the box scenes: validation problems run on both.

    python validation/glass_effect.py --runs sedov_2d:64,128 noh_2d:30,50 gresho:32,64 sedov_3d:16,24 [--quick]
        [--device cuda:0] [--json OUT.json]

Each problem (warp_sph.validation problems) runs at its listed resolutions twice: with its shipped
config (scene.lattice = "cubic") and with a copy whose [scene] table sets lattice = "glass" (the
glass of as many particles per axis, made and cached on first use: warp_sph/glass.py; noh_2d at
resolution r uses the glass of 2 r per axis, its box being 2 units wide). --quick uses the problems'
quick end times (gresho 0.2, noh_2d 0.3). Prints both report tables per problem.
"""

import argparse
import json
import re
import sys
import tempfile
from pathlib import Path

import warp as wp

from warp_sph.validation import run_problem
from warp_sph.validation.report import format_table, json_ready

ROOT = Path(__file__).resolve().parent.parent


def glass_configs(directory: Path, names) -> Path:
    """Copies of configs/<name>.toml with lattice = "glass" added to their [scene] table."""
    for name in names:
        text = (ROOT / "configs" / f"{name}.toml").read_text()
        text, count = re.subn(r"^\[scene\]\s*$", '[scene]\nlattice = "glass"', text, count=1, flags=re.M)
        if count != 1:
            raise SystemExit(f"configs/{name}.toml has no [scene] table")
        (directory / f"{name}.toml").write_text(text)
    return directory


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", nargs="+", required=True, metavar="PROBLEM:N1,N2")
    parser.add_argument("--device", default=None)
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    wp.config.quiet = True
    wp.init()
    device = args.device or ("cuda:0" if wp.is_cuda_available() else "cpu")
    runs = [(spec.split(":")[0], tuple(int(n) for n in spec.split(":")[1].split(","))) for spec in args.runs]
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        glass_dir = glass_configs(Path(tmp), [name for name, _ in runs])
        for name, resolutions in runs:
            for lattice, configs in (("cubic", ROOT / "configs"), ("glass", glass_dir)):
                print(f"{name} on the {lattice} lattice, resolutions {resolutions}", flush=True)
                result = run_problem(name, device=device, quick=args.quick, resolutions=resolutions,
                                     configs_dir=configs, log=lambda m: print(m, flush=True))
                result["lattice"] = lattice
                print(format_table(result), flush=True)
                results.append(result)
    if args.json:
        for r in results:
            r.pop("plot", None)
        Path(args.json).write_text(json.dumps(json_ready(results), indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
