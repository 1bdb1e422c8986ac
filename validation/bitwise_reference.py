"""Record or compare the exact end state of short reference runs (a refactoring check).

    python validation/bitwise_reference.py record REF.npz
    python validation/bitwise_reference.py compare REF.npz      # exit 1 on any difference

Each case is a shipped config at a small resolution (plus variants that switch on the terms no
shipped config uses: Morris-Monaghan, the conductivity switch, uniform h, leapfrog with viscosity),
run a fixed number of steps on the CPU. Every allocated state field is compared bit for bit, so
a change that should not touch the arithmetic (code layout, argument passing) proves it does not.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
CASES = {
    "sod": ("sod.toml", ["scene.resolution=100"], 20),
    "sod_mm_conduction": ("sod.toml", ["scene.resolution=100", "physics.viscosity.switch=morris_monaghan_balsara",
                                       "physics.conductivity.switch=laplacian"], 20),
    "sod_uniform_leapfrog": ("sod.toml", ["scene.resolution=100", "smoothing.h_mode=uniform",
                                          "smoothing.gradient=kernel", "integrator.scheme=leapfrog"], 20),
    "kelvin_helmholtz": ("kelvin_helmholtz.toml", ["scene.resolution=24"], 10),
    "gresho": ("gresho.toml", ["scene.resolution=16"], 10),
    "sedov_2d": ("sedov_2d.toml", ["scene.resolution=16"], 10),
    "sedov_3d": ("sedov_3d.toml", ["scene.resolution=8"], 5),
    "noh_2d": ("noh_2d.toml", ["scene.resolution=16"], 10),
    "rayleigh_taylor": ("rayleigh_taylor.toml", ["scene.resolution=16"], 10),
    "polytrope": ("polytrope.toml", ["scene.resolution=8"], 5),
    "evrard": ("evrard.toml", ["scene.resolution=8"], 5),
}


def run_case(name: str) -> dict[str, np.ndarray]:
    from warp_sph.simulation import Simulation

    config, overrides, steps = CASES[name]
    sim = Simulation.from_config(REPO / "configs" / config, overrides=overrides + ["run.device=cpu"])
    for _ in range(steps):
        sim.step()
    state = sim.state
    order = np.argsort(state.get_field("particle_id"))
    fields = {"time": np.array([sim.time])}
    for field in state.layout.fields:
        fields[field.name] = state.get_field(field.name)[order]
    return fields


def main(argv: list[str]) -> int:
    if len(argv) != 2 or argv[0] not in ("record", "compare"):
        print(__doc__)
        return 2
    mode, path = argv
    results = {f"{case}/{key}": value for case in CASES for key, value in run_case(case).items()}
    if mode == "record":
        np.savez(path, **results)
        print(f"recorded {len(CASES)} cases, {len(results)} arrays in {path}")
        return 0
    reference = np.load(path)
    differences = []
    for key in sorted(set(reference.files) | set(results)):
        if key not in reference.files or key not in results:
            differences.append(f"{key}: only in {'the new run' if key in results else 'the reference'}")
        elif not np.array_equal(reference[key], results[key]):
            a, b = reference[key], results[key]
            delta = np.max(np.abs(a.astype(float) - b.astype(float))) if a.shape == b.shape else "shape"
            differences.append(f"{key}: differs (max |delta| {delta})")
    for line in differences:
        print(line)
    print(f"{len(results)} arrays compared: {len(differences)} differ")
    return 1 if differences else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
