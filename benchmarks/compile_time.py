"""Cold-cache kernel compile time of shipped configs: this tree against another (a ratio).

    python benchmarks/compile_time.py --baseline .baseline [--configs sod,kelvin_helmholtz] [--repeats 2]

`--baseline` is a folder holding an earlier `warp_sph` package (e.g. `git archive REV warp_sph | tar -x -C
.baseline`). Each measurement is a fresh process with an empty Warp kernel cache that builds the
config's Simulation at a small resolution and takes two steps (every kernel of a step compiled),
timed from before the import; runs alternate between the trees so machine load hits both alike.
Prints a table (device CPU: Warp compiles CPU kernels with its bundled clang).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
SMALL = {"sod": "scene.resolution=100", "kelvin_helmholtz": "scene.resolution=24", "sedov_3d": "scene.resolution=8",
         "gresho": "scene.resolution=16", "evrard": "scene.resolution=8"}
CHILD = """
import sys, time
t0 = time.perf_counter()
from warp_sph.simulation import Simulation
sim = Simulation.from_config(sys.argv[1], overrides=[sys.argv[2], "run.device=cpu"])
sim.step(2)
print(time.perf_counter() - t0)
"""


def measure(tree: Path, config: str) -> float:
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, PYTHONPATH=str(tree), WARP_CACHE_PATH=cache)
        out = subprocess.run([sys.executable, "-c", CHILD, str(REPO / "configs" / f"{config}.toml"), SMALL[config]],
                             env=env, capture_output=True, text=True, check=True, cwd=tree)
        return float(out.stdout.strip().splitlines()[-1])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", type=Path, required=True)
    parser.add_argument("--configs", default="sod,kelvin_helmholtz,sedov_3d,gresho")
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()
    trees = {"baseline": args.baseline.resolve(), "this tree": REPO}
    print("| config | tree | cold start + 2 steps (s), median | ratio to baseline |\n| --- | --- | ---: | ---: |")
    started = time.perf_counter()
    for config in args.configs.split(","):
        times = {name: [] for name in trees}
        for _ in range(args.repeats):
            for name, tree in trees.items():
                times[name].append(measure(tree, config))
        base = statistics.median(times["baseline"])
        for name in trees:
            value = statistics.median(times[name])
            print(f"| {config} | {name} | {value:.2f} | {value / base:.2f} |", flush=True)
    print(f"\ndevice: CPU ({os.cpu_count()} cores); {time.perf_counter() - started:.0f} s in all")
    return 0


if __name__ == "__main__":
    sys.exit(main())
