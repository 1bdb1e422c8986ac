"""Start-up cost of a run: import, Warp init, construction and the first step, in a fresh process.

    python benchmarks/start_time.py [--device cuda:0] [--particles 32768]

Run it twice: the first run on an empty kernel cache measures the cold start (compilation
included); the second, with the cache filled by the first, measures the warm start. Prints one
JSON line. Uses the 3D box of throughput.py (float32, uniform h, signal-velocity viscosity).
"""

import argparse
import json
import time

START = time.perf_counter()

import warp as wp  # noqa: E402  (after START: the import is part of the start time)


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--device", default=None)
    parser.add_argument("--particles", type=float, default=32768)
    args = parser.parse_args()
    wp.config.quiet = True
    wp.init()
    imported = time.perf_counter() - START
    device = wp.get_device(args.device or ("cuda:0" if wp.is_cuda_available() else "cpu"))
    from throughput import build  # the benchmark's box

    t0 = time.perf_counter()
    with wp.ScopedDevice(device):
        sim = build(int(args.particles), "float32", "uniform", device)
        sim.step(1)
        wp.synchronize()
    first_step = time.perf_counter() - t0
    print(json.dumps({"device": str(device), "name": device.name, "particles": sim.state.particle_count,
                      "import_and_init_s": imported, "build_and_first_step_s": first_step,
                      "total_s": time.perf_counter() - START}), flush=True)


if __name__ == "__main__":
    main()
