"""Kelvin-Helmholtz at 192^2 on the CPU: constant alpha against the Balsara switch to t = 1.5, with
density maps at t = 1 and 1.5 (docs/images/kh_192.png). About 35-45 minutes per variant on a
2-core CPU; run the two variants in parallel:

    python validation/kh_switch_cpu.py run alpha &  python validation/kh_switch_cpu.py run balsara
    python validation/kh_switch_cpu.py plot docs/images/kh_192.png

Results go to runs/cpu_kh/kh192_<variant>.json and _maps.npz (the validation result of
validate_kelvin_helmholtz: amplitude every 0.05, growth rate over 0.25 <= t <= 0.8).
"""

import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent

from gpu_validation import draw_density_map, snapshot_arrays  # noqa: E402
OUT = ROOT / "runs" / "cpu_kh"
RESOLUTION = 192


def run(variant: str):
    import warp as wp

    from warp_sph.validation.problems import validate_kelvin_helmholtz
    from warp_sph.validation.report import json_ready

    wp.config.quiet = True
    overrides = ["physics.viscosity.switch=none"] if variant == "alpha" else []
    result = validate_kelvin_helmholtz(resolutions=(RESOLUTION,), device="cpu", t_end=1.5, overrides=overrides,
                                       configs_dir=ROOT / "configs",
                                       snapshot_times=(1.0, 1.5), log=print)
    OUT.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(OUT / f"kh{RESOLUTION}_{variant}_maps.npz", **snapshot_arrays(result["plot"]["snapshots"]))
    (OUT / f"kh{RESOLUTION}_{variant}.json").write_text(json.dumps(json_ready(result), indent=1))
    first = result["runs"][0]
    print(json.dumps({k: first.get(k) for k in ("particles", "steps", "wall_s", "growth_rate", "amplitude_end")}))


def plot(path: str):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [(variant, t) for variant in ("alpha", "balsara") for t in ("1", "1.5")]
    fig, axes = plt.subplots(1, len(panels), figsize=(3.3 * len(panels), 3.5), squeeze=False)
    for ax, (variant, t) in zip(axes[0], panels):
        maps = np.load(OUT / f"kh{RESOLUTION}_{variant}_maps.npz")
        key = f"res{RESOLUTION}_t{t}"
        label = "Balsara" if variant == "balsara" else "constant alpha"
        points = draw_density_map(ax, maps[key + "_position"], maps[key + "_density"],
                                  f"{RESOLUTION}$^2$ {label}, t = {t}", 0.5)
    fig.colorbar(points, ax=axes[0].tolist(), shrink=0.8, label="density")
    fig.savefig(path, dpi=130, bbox_inches="tight")


if __name__ == "__main__":
    if len(sys.argv) != 3 or sys.argv[1] not in ("run", "plot") or (sys.argv[1] == "run" and sys.argv[2] not in
                                                                      ("alpha", "balsara")):
        sys.exit("usage: kh_switch_cpu.py run alpha|balsara  |  kh_switch_cpu.py plot OUT.png")
    run(sys.argv[2]) if sys.argv[1] == "run" else plot(sys.argv[2])
