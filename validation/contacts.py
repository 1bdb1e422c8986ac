"""Contacts without surface tension: the static 2D contact (`square_contact`) and 1D shock
tubes with each formulation, on the CPU.

    python validation/contacts.py square RESOLUTION [--set KEY=VALUE ...]   # v_rms/c_s, max, kept at t = 0.5, 1
    python validation/contacts.py tube CONFIG T_END [--set KEY=VALUE ...]   # L1(rho) in 0.1 <= x <= 0.9

c_s is the outer gas's sound speed sqrt(gamma P / 1); "kept" is the share of the dense region's
particles still inside it (moved back by the uniform velocity). Tubes run with the kernel gradient
(`smoothing.gradient = "kernel"`: the pressure-entropy formulation is not combined with the integral one).
Results: validation/RESULTS.md.
"""

import sys
import time
from pathlib import Path

import numpy as np

from warp_sph import Simulation
from warp_sph.scenes.square_contact import region_mask
from warp_sph.validation.metrics import l1_error

FORMULATIONS = ("density_entropy", "pressure_entropy")
CONFIGS = Path(__file__).resolve().parent.parent / "configs"


def _overrides(args):
    return [a for a in args if a != "--set"]


def square(resolution: int, extra):
    for formulation in FORMULATIONS:
        start = time.time()
        sim = Simulation.from_config(CONFIGS / "square_contact.toml", overrides=[
            "run.device=cpu", f"scene.resolution={resolution}", f"physics.formulation={formulation}", *extra])
        s = sim.config.scene
        c = np.sqrt(sim.config.eos.gamma * s.pressure)
        inside = sim.scene.info["inside"]
        out = []
        for t in (0.5, 1.0):
            sim.advance_to(t)
            v = sim.get("velocity") - np.asarray(s.velocity)
            speed = np.sqrt((v * v).sum(axis=1))
            moved_back = sim.get("position") - np.asarray(s.velocity) * sim.time
            kept = region_mask(sim.config, moved_back)[inside[sim.get("particle_id")]].mean()
            out.append(f"t {t:g}: v_rms/c {np.sqrt(np.mean(speed**2)) / c:.3g} max/c {speed.max() / c:.3g} "
                       f"kept {kept:.4f}")
        print(f"{formulation} {resolution}^2 {' '.join(extra)} | " + " | ".join(out)
              + f" | {sim.step_count} steps, {time.time() - start:.0f} s", flush=True)


def tube(config: str, t_end: float, extra):
    for formulation in FORMULATIONS:
        start = time.time()
        sim = Simulation.from_config(CONFIGS / config, overrides=[
            "run.device=cpu", "smoothing.gradient=kernel", f"physics.formulation={formulation}",
            f"time.t_end={t_end}", *extra])
        sim.advance_to(t_end)
        x = sim.get("position")[:, 0]
        rho_exact, _, p_exact = sim.scene.exact_solution.sample(x, sim.time)
        window = ~sim.get("frozen").astype(bool) & (x > 0.1) & (x < 0.9)
        l1 = l1_error(sim.get("density"), rho_exact, window)
        dp = np.abs(sim.get("pressure") - p_exact)[window].max() / p_exact[window].max()
        print(f"{formulation} {config} {' '.join(extra)} | L1(rho) {l1:.4g} ({l1 / rho_exact[window].max():.3g} of "
              f"the peak), max |P - P_exact| / P_max {dp:.3g} | {sim.step_count} steps, {time.time() - start:.0f} s",
              flush=True)


if __name__ == "__main__":
    if sys.argv[1] == "square":
        square(int(sys.argv[2]), _overrides(sys.argv[3:]))
    else:
        tube(sys.argv[2], float(sys.argv[3]), _overrides(sys.argv[4:]))
