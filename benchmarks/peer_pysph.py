"""Peer comparison with PySPH on PySPH's own Sod shock tube: both codes timed and scored in one run.

    python benchmarks/peer_pysph.py [--quick] [--pysph-venv DIR] [--schemes mpm,gsph,...] [--nl 640,1280]
                                    [--window=-0.4,0.4] [--repeats R] [--repeat-below S]
                                    [--device cpu] [--out DIR]

The set-up is PySPH's example `pysph/examples/gas_dynamics/sod_shocktube.py` (PySPH 1.0b2), run as
shipped with only `--scheme`, `--nl` and `--no-openmp` passed: x in [-0.5, 0.5], diaphragm x0 = 0,
(rho, u, p) = (1, 0, 1) | (0.125, 0, 0.1), gamma = 1.4, t_end = 0.15, constant-mass particles
(`--dscheme constant_mass`: equal masses, right spacing 8x the left one), `nl` particles on the left
(the example's default nl = 640 gives N = 640 + 80 = 720; nl = 1280 gives N = 1440, the comparison recorded in benchmarks/RESULTS.md),
h/dx = 1.2, fixed dt = 1e-4 (1500 steps; the example passes no adaptive time step), mirror walls at
the ends (PySPH's DomainManager, 2 layers). The set-up values are read back from the PySPH
application after its set-up, and warp_sph is given the same ones through overrides only:

    configs/sod.toml  + scene.domain = [xmin, xmax], scene.x0, scene.left/right states,
                        scene.resolution = nl / (x0 - xmin) (particles per unit length on the left),
                        eos.gamma, time.t_end       (then nothing, preset=balanced or preset=accurate)

warp_sph places its particles on the same lattice (x0 -+ (k + 1/2) dx, equal masses), so both codes
start from the same N particles in [xmin, xmax]; warp_sph's shock-tube scene adds live particles
beyond the ends (the distance a signal travels by t_end) and frozen buffers, which the table counts
under "N sim". Nothing from the ends reaches the scoring window in either code.

PySPH's schemes, as the example builds them (`--schemes` picks; names are the example's):
  adke    ADKEScheme (adaptive density kernel estimation, Sigalotti et al. 2006), alpha = 1, beta = 1,
          k = 0.3, eps = 0.5, heat conduction g1 = 0.2, g2 = 0.4; Gaussian kernel, PEC integrator
          (the example's default scheme)
  mpm     GasDScheme, "MPM" (adaptive h with grad-h terms, time-dependent viscosity alpha1 and
          conductivity alpha2 of Morris & Monaghan / Price), alpha1 = 1, alpha2 = 0.1, beta = 2, both
          switches on, kernel_factor = h/dx = 1.2; Gaussian kernel, PEC integrator
  gsph    GSPHScheme (Inutsuka 2002 Godunov SPH), exact Riemann solver (rsolver = 2), interpolation 1,
          monotonicity 1, hybrid with blend_alpha = 2, g1 = 0.2, g2 = 0.4; Gaussian kernel, Euler
  crk     CRKSPHScheme (Frontiere, Raskin & Owen 2017), cl = 3, cq = 1; quintic spline, CRKSPH integrator
  psph    PSPHScheme (pressure-energy SPH, Hopkins 2013, Cullen-Dehnen switch as modified in Hopkins
          2015 App. F2), hfact = 1.2; Gaussian kernel, PEC integrator
  tsph    TSPHScheme (density-energy SPH with grad-h and a Balsara switch, Hopkins 2015 App. F1),
          hfact = 1.2; Gaussian kernel, PEC integrator
  magma2  MAGMA2Scheme (Rosswog 2020: matrix-inversion gradients, reconstruction in the dissipation,
          entropy-based trigger), ndes = 7; Wendland C6, TVD RK2 with recycled accelerations
The full parameter set of each run (the scheme object's attributes, kernel, integrator) is written
to DIR/results.json by the runner.

Scores, the same for both codes: the unnormalised means over particles of |rho - rho_exact|,
|v - v_exact| and |p - p_exact| for particles with window[0] <= x <= window[1] at t_end (default
-0.4 <= x <= 0.4, away from PySPH's mirror walls and warp_sph's extended ends), against the exact
Riemann solution of warp_sph.analysis.riemann. PySPH's fields are those its particle arrays hold at
the end of the run (what its own post-processing plots: rho and p from the last evaluation);
warp_sph's are from `sim.get` (density and pressure recomputed at the final positions).

Timing (the same rule for both, so compilation is excluded):
  PySPH    `Application.setup()` (parses options, generates and compiles the Cython extension, or
           loads it from the cache, builds particles and NNPS) is reported as "first run s"; then
           `solver.solve()` alone, the whole time stepping, is "wall s". Serial: `--no-openmp` and
           OMP_NUM_THREADS=1. Each run is a separate subprocess of the PySPH venv.
  warp_sph a throwaway Simulation of the same configuration is built and run 30 steps ("first run s":
           construction plus the compilation of every kernel, cached in WARP_CACHE_PATH), then a fresh
           Simulation is built (untimed) and `sim.run(t_end)` alone is "wall s". Device: Warp's CPU
           device by default (serial), `--device cuda:0` for a GPU.
  "cpu s" is the process CPU time (time.process_time) of the same span as "wall s", in the process
  that steps: on a machine shared with other jobs it moves much less than the wall time.
A run whose first timing is shorter than --repeat-below seconds (default 10) is timed --repeats
times in all (default 3; fresh runs: a new PySPH subprocess, a new Simulation) and the median wall
time is kept; errors come from the first run. On a shared CPU such timings move by 10-30%, so wall
ratios within ~1.1 are ties. The ratios compare each row with the PySPH scheme that has the lowest
L1(rho) at the same N, in L1(rho), wall time and CPU time.

PySPH itself is not a dependency of warp_sph. The script creates (or reuses, if it already holds
PySPH 1.0b2) a throwaway venv, default /tmp/pysph_venv, and runs PySPH only in subprocesses of it,
with HOME pointed into the venv so PySPH's compiled-extension cache (~/.pysph) stays there too.
The install: `pip install "numpy>=2,<3" "Cython>=0.20,<4" "setuptools>=42" wheel mako cyarray
"compyle>=0.8" pytools Beaker` and then `pip install --no-build-isolation pysph==1.0b2` (an sdist:
generated C++ from Cython, about 4 minutes to compile on the 2-core CPU; the dependencies, cyarray
and compyle from source too, 1 minute). Nothing had to be pinned or patched: PySPH 1.0b2 (May 2025,
the current release) built and ran with Python 3.11.7, numpy 2.4.6, Cython 3.3.2, compyle 0.9.1,
cyarray 1.2, mako 1.4.3, pytools 2026.1.1, Beaker 1.14.1, setuptools 65.5.0 (the versions installed
are written to results.json); a plain `pip install pysph==1.0b2` with build isolation builds the
same (tested: 5.6 minutes). The caps (numpy < 3, Cython < 4) only keep a future major release from
breaking the build; `--no-build-isolation` builds against exactly the numpy and Cython that the venv
runs with (and that results.json records). Without a connection to PyPI the script stops
with a message saying so (exit code 2); an existing venv with PySPH works offline.

Cost on the 2-core development CPU (shared with other jobs): creating the venv about 5.5 minutes,
once; --quick (mpm, tsph and magma2 at nl = 640, warp_sph's three variants) 2.3 minutes with
PySPH's extension cache filled, 4 minutes with it empty (PySPH compiles 16-38 s per scheme on its
first run; the cache lives in the venv); the full run (7 schemes, nl = 640 and 1280) 12 minutes with
an empty cache, of which crk's time stepping alone is about 3 minutes.

Writes DIR/results.json (every row, set-up, versions), DIR/results.md (the table), DIR/<code>_<scheme>_<N>.npz
(final x, rho, v, p of every run) and DIR/profiles_N<N>.png (rho, v, p; skipped without matplotlib),
then prints the markdown.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import textwrap
import time
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent

PYSPH_VERSION = "1.0b2"
BUILD_REQUIREMENTS = ["numpy>=2,<3", "Cython>=0.20,<4", "setuptools>=42", "wheel", "mako", "cyarray",
                      "compyle>=0.8", "pytools", "Beaker"]
PYSPH_SCHEMES = ("adke", "mpm", "gsph", "crk", "psph", "tsph", "magma2")
QUICK_SCHEMES = ("mpm", "tsph", "magma2")  # the three lowest L1(rho) of the full run at N = 720
WARP_VARIANTS = (("default", []), ("preset=balanced", ["preset=balanced"]), ("preset=accurate", ["preset=accurate"]))
WARP_CONFIG = ROOT / "configs" / "sod.toml"
WARMUP_STEPS = 30
PYPI_PROBE = "https://pypi.org/simple/pysph/"

RUNNER = r'''
"""Runs PySPH's Sod shock-tube example once and dumps the final state (written by peer_pysph.py)."""
import json, sys, time
import numpy as np
import pysph
from pysph.examples.gas_dynamics import sod_shocktube
from pysph.examples.gas_dynamics.sod_shocktube import SodShockTube

scheme, nl, out = sys.argv[1], sys.argv[2], sys.argv[3]
app = SodShockTube(fname="sod_" + scheme)
t0 = time.perf_counter()
app.setup(["--scheme", scheme, "--nl", nl, "--no-openmp", "-d", out + "_pysph_output", "--disable-output",
           "-q", "--logfile", ""])
t1, c1 = time.perf_counter(), time.process_time()
app.solver.solve(False)
t2, c2 = time.perf_counter(), time.process_time()
pa = [a for a in app.particles if a.name == "fluid"][0]
n = pa.get_number_of_particles(real=True)
fields = {k: np.asarray(pa.get(k))[:n].copy() for k in ("x", "rho", "u", "p", "e", "h", "m", "tag")}
real = fields.pop("tag") == 0
fields = {k: v[real] for k, v in fields.items()}
np.savez(out + ".npz", **fields)

def plain(d):
    return {k: v for k, v in sorted(vars(d).items())
            if isinstance(v, (bool, int, float, str, type(None))) and not k.startswith("_")}

from compyle.config import get_config
solver = app.solver
meta = dict(
    pysph_version=pysph.__version__, scheme=scheme, nl=int(float(nl)), particles=int(real.sum()),
    setup_s=t1 - t0, solve_s=t2 - t1, solve_cpu_s=c2 - c1, steps=int(solver.count), t=float(solver.t),
    dt=float(solver.dt),
    adaptive_timestep=bool(solver.adaptive_timestep), openmp=bool(get_config().use_openmp),
    kernel=type(solver.kernel).__name__, integrator=type(solver.integrator).__name__,
    steppers={k: type(v).__name__ for k, v in solver.integrator.steppers.items()},
    scheme_parameters=plain(app.scheme.scheme),
    setup=dict(xmin=app.xmin, xmax=app.xmax, x0=app.x0, rhol=app.rhol, rhor=app.rhor, ul=app.ul, ur=app.ur,
               pl=app.pl, pr=app.pr, gamma=sod_shocktube.gamma, tf=app.tf, dt=app.dt, hdx=app.hdx,
               dxl=app.dxl, dxr=app.dxr, dscheme=app.dscheme),
)
with open(out + ".json", "w") as f:
    json.dump(meta, f, indent=1)
'''


# ------------------------------------------------------------------------------------------- PySPH venv
class SetupError(RuntimeError):
    pass


def venv_python(venv: Path) -> Path:
    return venv / "bin" / "python"


def installed_pysph(venv: Path) -> str | None:
    py = venv_python(venv)
    if not py.exists():
        return None
    r = subprocess.run([str(py), "-c", "import pysph; print(pysph.__version__)"], capture_output=True, text=True,
                       check=False)
    return r.stdout.strip() if r.returncode == 0 else None


def check_pypi():
    try:
        with urllib.request.urlopen(PYPI_PROBE, timeout=20) as response:
            response.read(64)
    except (urllib.error.URLError, OSError) as exc:
        raise SetupError(
            f"cannot reach PyPI ({PYPI_PROBE}: {exc}). This benchmark installs PySPH {PYSPH_VERSION} from PyPI "
            "into a throwaway venv and needs an internet connection for that, once; or pass --pysph-venv DIR of "
            f"a venv that already has pysph=={PYSPH_VERSION}.") from None


def pip(venv: Path, args: list[str], log: Path):
    cmd = [str(venv_python(venv)), "-m", "pip", "install", "--disable-pip-version-check", *args]
    with log.open("a") as f:
        f.write("$ " + " ".join(cmd) + "\n")
        f.flush()
        r = subprocess.run(cmd, stdout=f, stderr=subprocess.STDOUT, check=False)
    if r.returncode != 0:
        tail = "".join(log.read_text().splitlines(keepends=True)[-25:])
        raise SetupError(f"`pip install {' '.join(args)}` failed in {venv} (exit {r.returncode}); "
                         f"last lines of {log}:\n{tail}")


def ensure_pysph_venv(venv: Path, python: str) -> dict:
    """Reuse venv if it holds PySPH PYSPH_VERSION, else (re)create it and build PySPH there."""
    found = installed_pysph(venv)
    if found == PYSPH_VERSION:
        return {"created": False, "build_s": 0.0}
    check_pypi()
    if venv.exists():
        if not (venv / "pyvenv.cfg").exists():
            raise SetupError(f"--pysph-venv {venv} exists and is not a venv: refusing to replace it")
        print(f"peer_pysph: {venv} holds pysph {found or 'none'}; recreating it", flush=True)
        shutil.rmtree(venv)
    t0 = time.perf_counter()
    print(f"peer_pysph: creating {venv} and building PySPH {PYSPH_VERSION} from source (about 5 minutes)...",
          flush=True)
    subprocess.run([python, "-m", "venv", str(venv)], check=True)
    log = venv / "peer_pysph_install.log"
    pip(venv, BUILD_REQUIREMENTS, log)
    pip(venv, ["--no-build-isolation", f"pysph=={PYSPH_VERSION}"], log)
    if installed_pysph(venv) != PYSPH_VERSION:
        raise SetupError(f"pysph=={PYSPH_VERSION} installed into {venv} but does not import; see {log}")
    return {"created": True, "build_s": time.perf_counter() - t0}


def venv_versions(venv: Path) -> dict:
    r = subprocess.run([str(venv_python(venv)), "-m", "pip", "list", "--format=json", "--disable-pip-version-check"],
                       capture_output=True, text=True, check=False)
    py = subprocess.run([str(venv_python(venv)), "-c", "import sys; print(sys.version.split()[0])"],
                        capture_output=True, text=True, check=False).stdout.strip()
    out = {"python": py}
    if r.returncode == 0:
        out.update({p["name"]: p["version"] for p in json.loads(r.stdout)})
    return out


def run_pysph(venv: Path, scheme: str, nl: int, out: Path, tag: str) -> dict:
    """One PySPH run in a subprocess of the venv; returns the runner's meta plus the final fields."""
    runner = out / "pysph_runner.py"
    runner.write_text(RUNNER)
    home = venv / "home"  # PySPH's ~/.pysph extension cache lives in the throwaway venv
    home.mkdir(exist_ok=True)
    env = dict(os.environ, HOME=str(home), OMP_NUM_THREADS="1", PYTHONNOUSERSITE="1")
    env.pop("PYTHONPATH", None)
    stem = out / f"pysph_{scheme}_{tag}"
    r = subprocess.run([str(venv_python(venv)), str(runner), scheme, str(nl), str(stem)], cwd=str(out), env=env,
                       capture_output=True, text=True, check=False)
    if r.returncode != 0:
        raise RuntimeError(f"PySPH {scheme} (nl = {nl}) failed (exit {r.returncode}):\n"
                           + textwrap.indent((r.stdout + r.stderr)[-3000:], "    "))
    meta = json.loads(Path(str(stem) + ".json").read_text())
    data = np.load(str(stem) + ".npz")
    meta["fields"] = {"x": data["x"], "rho": data["rho"], "v": data["u"], "p": data["p"]}
    return meta


# ------------------------------------------------------------------------------------------- warp_sph
def warp_overrides(setup: dict, nl: int) -> list[str]:
    resolution = nl / (setup["x0"] - setup["xmin"])
    if abs(resolution - round(resolution)) > 1e-9:
        raise ValueError(f"nl = {nl} gives {resolution} particles per unit length: not an integer")
    return [f"scene.domain=[{setup['xmin']!r}, {setup['xmax']!r}]", f"scene.x0={setup['x0']!r}",
            f"scene.left.density={setup['rhol']!r}", f"scene.left.velocity={setup['ul']!r}",
            f"scene.left.pressure={setup['pl']!r}", f"scene.right.density={setup['rhor']!r}",
            f"scene.right.velocity={setup['ur']!r}", f"scene.right.pressure={setup['pr']!r}",
            f"scene.resolution={round(resolution)}", f"eos.gamma={setup['gamma']!r}",
            f"time.t_end={setup['tf']!r}"]


def describe_warp(sim) -> str:
    """The scheme keys of the resolved config, where this version of warp_sph exposes them."""
    try:
        cfg = sim.scene.config
        visc = cfg.physics.viscosity
        viscosity = ("no viscosity" if visc is None else
                     f"{visc.model} alpha {visc.alpha:g} beta {visc.beta:g} switch {visc.switch}")
        return (f"{cfg.smoothing.kernel}, h {cfg.smoothing.h_mode}, eta {cfg.smoothing.eta:g}, {viscosity}, "
                f"{cfg.run.precision}, CFL {cfg.time.cfl:g}")
    except Exception:
        return ""


def run_warp(overrides: list[str], t_end: float, device: str, repeats: int, repeat_below: float,
             tube: tuple[float, float]) -> dict:
    import warp as wp

    from warp_sph import Simulation

    t0 = time.perf_counter()
    warm = Simulation.from_config(WARP_CONFIG, overrides=overrides, device=device)
    warm.run(t_end, max_steps=WARMUP_STEPS)
    wp.synchronize()
    first_s = time.perf_counter() - t0
    del warm
    walls, cpus, first = [], [], None
    while not walls or (len(walls) < repeats and walls[0] < repeat_below):
        sim = Simulation.from_config(WARP_CONFIG, overrides=overrides, device=device)
        if first is None:
            x_start = sim.get("position")[:, 0]
            in_tube = int(np.count_nonzero((x_start >= tube[0]) & (x_start <= tube[1])))
        wp.synchronize()
        t0, c0 = time.perf_counter(), time.process_time()
        finished = sim.run(t_end)
        wp.synchronize()
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
        if finished is False:
            raise RuntimeError(f"warp_sph stopped before t_end = {t_end}")
        if first is None:
            first = sim
    sim = first
    x = sim.get("position")[:, 0]
    try:
        live = sim.get("frozen") == 0
    except Exception:  # a scene without frozen buffers
        live = np.ones_like(x, dtype=bool)
    fields = {"x": x[live], "rho": sim.get("density")[live], "v": sim.get("velocity")[:, 0][live],
              "p": sim.get("pressure")[live]}
    return {"N": in_tube, "steps": int(sim.step_count), "wall_s": float(np.median(walls)), "walls": walls,
            "cpu_s": float(np.median(cpus)),
            "first_s": first_s, "particles_simulated": len(x), "fields": fields, "scheme_keys": describe_warp(sim)}


# ------------------------------------------------------------------------------------------- scoring
def score(fields: dict, exact, t: float, window: tuple[float, float]) -> dict:
    x = fields["x"]
    sel = (x >= window[0]) & (x <= window[1])
    rho_e, v_e, p_e = exact.sample(x[sel], t)
    return {"l1_rho": float(np.mean(np.abs(fields["rho"][sel] - rho_e))),
            "l1_v": float(np.mean(np.abs(fields["v"][sel] - v_e))),
            "l1_p": float(np.mean(np.abs(fields["p"][sel] - p_e))), "scored": int(sel.sum())}


def git_revision() -> str:
    try:
        rev = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                             text=True, timeout=10, check=False).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10, check=False).stdout.strip()
        return (rev + ("+dirty" if dirty else "")) or "unknown"
    except Exception:
        return "unknown"


def markdown(rows: list[dict], header: list[str], window, repeats: int, repeat_below: float) -> str:
    lines = header + ["", ("| code | scheme | N | N sim | steps | wall s | cpu s | L1 rho | L1 v | L1 p | "
                           "L1 rho / PySPH best | wall / PySPH best | cpu / PySPH best | first run s |"),
                      "| --- | --- |" + " ---: |" * 12]
    for r in rows:
        if r.get("status") != "ok":
            last = (r.get("message", "").strip().splitlines() or [""])[-1][:200].replace("|", "/")
            lines.append(f"| {r['code']} | {r['scheme']} | {r['N']} | | | FAILED | {last} | | | | | | | |")
            continue
        lines.append(f"| {r['code']} | {r['scheme']} | {r['N']} | {r['particles_simulated']} | {r['steps']} | "
                     f"{r['wall_s']:.3g} | {r['cpu_s']:.3g} | {r['l1_rho']:.4g} | {r['l1_v']:.4g} | "
                     f"{r['l1_p']:.4g} | "
                     f"{r.get('rho_ratio', math.nan):.2f} | {r.get('wall_ratio', math.nan):.2f} | "
                     f"{r.get('cpu_ratio', math.nan):.2f} | "
                     f"{r['first_s']:.3g} |")
    lines += ["", (f"L1: unnormalised mean over the particles with {window[0]:g} <= x <= {window[1]:g} at "
                   "t_end; ratios against the PySPH scheme with the lowest L1 rho at the same N. wall s: the time "
                   f"stepping only (median of {repeats} runs where the first took under {repeat_below:g} s); cpu s: "
                   "the process CPU time of the same (less sensitive than wall s to other jobs on a shared "
                   "machine); "
                   "first run s: PySPH's Application.setup() (Cython code generation and compilation, or its "
                   "cache) and warp_sph's construction plus a 30-step warm-up (kernel compilation, or Warp's "
                   "cache). N: particles in the tube at t = 0 (the same lattice in both); N sim: particles "
                   "simulated (PySPH: the same, plus its mirror ghosts; warp_sph: plus the live extension beyond "
                   "the ends, without its frozen buffers).")]
    lines += ["", "Schemes as run:", ""]
    seen = set()
    for r in rows:
        if r.get("status") != "ok" or (r["code"], r["scheme"]) in seen:
            continue
        seen.add((r["code"], r["scheme"]))
        if r["code"] == "PySPH":
            m = r["meta"]
            params = ", ".join(f"{k} = {v}" for k, v in m["scheme_parameters"].items()
                               if k not in ("dim", "fluids", "solids", "solver"))
            dt = "adaptive" if m["adaptive_timestep"] else "fixed"
            lines.append(f"- PySPH `{r['scheme']}`: {m['kernel']} kernel, {m['integrator']} "
                         f"({', '.join(m['steppers'].values())}), dt {dt} {m['dt']:g}, "
                         f"OpenMP {'on' if m['openmp'] else 'off'}; {params}")
        else:
            extra = [o for o in r["overrides"] if o.startswith("preset=")]
            lines.append(f"- warp_sph `{r['scheme']}`: configs/sod.toml"
                         + (f" + {extra[0]}" if extra else "") + (f": {r['scheme_keys']}" if r["scheme_keys"] else ""))
    return "\n".join(lines)


def plot_profiles(rows, exact, t, window, out: Path, N: int) -> bool:
    """rho, v, p against x: PySPH's schemes in the top row, warp_sph's variants in the bottom row."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return False
    fig, axes = plt.subplots(2, 3, figsize=(15, 8), sharex=True)
    xe = np.linspace(window[0], window[1], 2001)
    ref = exact.sample(xe, t)
    for row_axes, code in zip(axes, ("PySPH", "warp_sph")):
        for ax, key, e, label in zip(row_axes, ("rho", "v", "p"), ref, ("density", "velocity", "pressure")):
            ax.plot(xe, e, "k-", lw=1.0, label="exact")
            for r in rows:
                if r.get("status") == "ok" and r["N"] == N and r["code"] == code:
                    f = r["fields"]
                    order = np.argsort(f["x"])
                    ax.plot(f["x"][order], f[key][order], lw=0.9, label=f"{r['scheme']} (L1 {r['l1_' + key]:.2g})")
            ax.set_xlim(*window)
            ax.set_ylabel(f"{label} ({code})")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=6)
    for ax in axes[1]:
        ax.set_xlabel("x")
    fig.suptitle(f"PySPH's Sod set-up, N = {N}, t = {t:g} (L1 over {window[0]:g} <= x <= {window[1]:g})",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(out / f"profiles_N{N}.png", dpi=110)
    plt.close(fig)
    return True


# ------------------------------------------------------------------------------------------- main
def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help=f"PySPH schemes {','.join(QUICK_SCHEMES)} at nl = 640 only (about 2 minutes)")
    parser.add_argument("--pysph-venv", default="/tmp/pysph_venv", help="throwaway venv for PySPH (created if needed)")
    parser.add_argument("--python", default=sys.executable, help="interpreter that creates the PySPH venv")
    parser.add_argument("--schemes", default=None, help=f"comma-separated PySPH schemes of the example: "
                        f"{','.join(PYSPH_SCHEMES)} (default all; --quick: {','.join(QUICK_SCHEMES)})")
    parser.add_argument("--nl", default=None, help="comma-separated particle counts on the left of the diaphragm "
                        "(the example's --nl; default 640,1280, i.e. N = 720 and 1440; --quick: 640)")
    parser.add_argument("--window", default="-0.4,0.4", help="scoring window, --window=xlo,xhi (default -0.4,0.4)")
    parser.add_argument("--repeats", type=int, default=3,
                        help="timed runs of a row shorter than --repeat-below (median kept; default 3)")
    parser.add_argument("--repeat-below", type=float, default=10.0,
                        help="repeat only runs whose first timing is shorter than this many seconds (default 10)")
    parser.add_argument("--device", default="cpu", help="Warp device for warp_sph (default cpu)")
    parser.add_argument("--out", default="runs/peer_pysph", help="output directory (created)")
    args = parser.parse_args(argv)

    schemes = [s.strip() for s in (args.schemes or ",".join(QUICK_SCHEMES if args.quick else PYSPH_SCHEMES))
               .split(",") if s.strip()]
    unknown = [s for s in schemes if s not in PYSPH_SCHEMES]
    if unknown:
        parser.error(f"--schemes: unknown {','.join(unknown)}; the example offers {','.join(PYSPH_SCHEMES)}")
    try:
        nls = [int(v) for v in (args.nl or ("640" if args.quick else "640,1280")).split(",") if v.strip()]
        window = tuple(float(v) for v in args.window.split(","))
    except ValueError as exc:
        parser.error(f"--nl / --window: {exc}")
    if len(window) != 2 or not window[0] < window[1]:
        parser.error(f"--window {args.window!r}: need xlo,xhi with xlo < xhi")
    if any(n <= 0 for n in nls) or args.repeats < 1:
        parser.error("--nl values and --repeats must be positive")

    out = Path(args.out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    venv = Path(args.pysph_venv).resolve()
    start = time.perf_counter()
    try:
        build = ensure_pysph_venv(venv, args.python)
    except SetupError as exc:
        print(f"peer_pysph: {exc}", file=sys.stderr)
        return 2
    versions = venv_versions(venv)

    import warp as wp

    wp.config.quiet = True
    wp.init()
    from warp_sph.analysis.riemann import ExactRiemannSolution, RiemannState

    dev = wp.get_device(args.device)
    print(f"peer_pysph: PySPH {PYSPH_VERSION} in {venv} (python {versions.get('python')}, numpy "
          f"{versions.get('numpy')}, Cython {versions.get('Cython')}); warp_sph git {git_revision()}, Warp "
          f"{wp.__version__}, device {dev} ({dev.name}); schemes {','.join(schemes)}; nl {nls}", flush=True)

    rows, setup = [], None
    for nl in nls:
        group = []
        for scheme in schemes:
            row = {"code": "PySPH", "scheme": scheme, "nl": nl}
            try:
                metas = [run_pysph(venv, scheme, nl, out, f"nl{nl}")]
                while len(metas) < args.repeats and metas[0]["solve_s"] < args.repeat_below:
                    metas.append(run_pysph(venv, scheme, nl, out, f"nl{nl}_repeat"))
                meta = metas[0]
                walls = [m["solve_s"] for m in metas]
                if setup is None:
                    setup = meta["setup"]
                elif any(meta["setup"][k] != setup[k] for k in ("xmin", "xmax", "x0", "rhol", "rhor", "pl", "pr",
                                                                 "ul", "ur", "gamma", "tf")):
                    raise RuntimeError(f"set-up differs from the first run's: {meta['setup']}")
                if abs(meta["t"] - setup["tf"]) > 1e-9 * max(1.0, setup["tf"]):
                    raise RuntimeError(f"stopped at t = {meta['t']}, not tf = {setup['tf']}")
                row.update(status="ok", N=meta["particles"], particles_simulated=meta["particles"],
                           steps=meta["steps"], wall_s=float(np.median(walls)), walls=walls,
                           cpu_s=float(np.median([m["solve_cpu_s"] for m in metas])),
                           first_s=meta["setup_s"], fields=meta["fields"],
                           meta={k: v for k, v in meta.items() if k != "fields"})
            except Exception as exc:  # one scheme failing must not lose the comparison
                row.update(status="failed", N=f"nl {nl}", message=f"{type(exc).__name__}: {str(exc)[:2000]}")
                print(f"  PySPH {scheme} nl {nl}: FAILED\n{row['message']}", flush=True)
            group.append(row)
            if row["status"] == "ok":
                print(f"  PySPH    {scheme:16s} N {row['N']:5d}  steps {row['steps']:5d}  wall {row['wall_s']:7.2f} s"
                      f"  (setup {row['first_s']:.1f} s)", flush=True)
        if setup is None:
            print("peer_pysph: every PySPH run failed; nothing to compare against", file=sys.stderr)
            return 1
        exact = ExactRiemannSolution(RiemannState(setup["rhol"], setup["ul"], setup["pl"]),
                                     RiemannState(setup["rhor"], setup["ur"], setup["pr"]), setup["gamma"],
                                     x0=setup["x0"])
        overrides = warp_overrides(setup, nl)
        for name, extra in WARP_VARIANTS:
            row = {"code": "warp_sph", "scheme": name, "nl": nl, "overrides": overrides + extra}
            try:
                res = run_warp(overrides + extra, setup["tf"], args.device, args.repeats, args.repeat_below,
                               (setup["xmin"], setup["xmax"]))
                row.update(status="ok", **res)
            except Exception as exc:
                row.update(status="failed", N=f"nl {nl}", message=f"{type(exc).__name__}: {str(exc)[:300]}")
                print(f"  warp_sph {name} nl {nl}: FAILED {row['message']}", flush=True)
            group.append(row)
            if row["status"] == "ok":
                print(f"  warp_sph {name:16s} N {row['N']:5d}  sim {row['particles_simulated']:5d}  "
                      f"steps {row['steps']:5d}  wall {row['wall_s']:7.2f} s  (first run {row['first_s']:.1f} s)",
                      flush=True)
        for r in group:
            if r["status"] == "ok":
                r.update(score(r["fields"], exact, setup["tf"], window))
        pysph_ok = [r for r in group if r["code"] == "PySPH" and r["status"] == "ok"]
        if pysph_ok:
            best = min(pysph_ok, key=lambda r: r["l1_rho"])
            for r in group:
                if r["status"] == "ok":
                    r["rho_ratio"] = r["l1_rho"] / best["l1_rho"]
                    r["wall_ratio"] = r["wall_s"] / best["wall_s"]
                    r["cpu_ratio"] = r["cpu_s"] / best["cpu_s"]
                    r["best_pysph"] = best["scheme"]
        rows += group
    total = time.perf_counter() - start

    header = [f"# warp_sph against PySPH {PYSPH_VERSION} on PySPH's Sod shock tube",
              "",
              (f"PySPH's `examples/gas_dynamics/sod_shocktube.py`: x in [{setup['xmin']:g}, {setup['xmax']:g}], "
               f"x0 = {setup['x0']:g}, (rho, u, p) = ({setup['rhol']:g}, {setup['ul']:g}, {setup['pl']:g}) | "
               f"({setup['rhor']:g}, {setup['ur']:g}, {setup['pr']:g}), gamma = {setup['gamma']:g}, "
               f"t = {setup['tf']:g}, {setup['dscheme']} (equal masses), h/dx = {setup['hdx']:g}, PySPH dt = "
               f"{setup['dt']:g} fixed, serial (no OpenMP). warp_sph: `configs/sod.toml` with the same states, "
               f"domain, lattice and t_end by overrides; `default` is the file's scheme."),
              "",
              f"CPU run: `python benchmarks/peer_pysph.py{' --quick' if args.quick else ''}`; PySPH "
              f"{PYSPH_VERSION} (python {versions.get('python')}, numpy {versions.get('numpy')}, Cython "
              f"{versions.get('Cython')}), warp_sph git {git_revision()}, Warp {wp.__version__} on {dev} "
              f"({dev.name}); total {total:.0f} s"
              + (f", PySPH venv built in {build['build_s']:.0f} s" if build["created"] else "") + "."]
    text = markdown(rows, header, window, args.repeats, args.repeat_below)
    (out / "results.md").write_text(text + "\n")
    for r in rows:
        if r.get("status") == "ok":
            np.savez(out / f"{r['code']}_{r['scheme'].replace('=', '_')}_N{r['N']}.npz", **r["fields"])
    plain = [{k: v for k, v in r.items() if k != "fields"} for r in rows]
    (out / "results.json").write_text(json.dumps(
        {"setup": setup, "window": window, "pysph_venv": str(venv), "pysph_versions": versions,
         "pysph_build": build, "warp": wp.__version__, "device": f"{dev} ({dev.name})", "git": git_revision(),
         "total_s": total, "rows": plain}, indent=1, default=str))
    plotted = all(plot_profiles(rows, exact, setup["tf"], window, out, N)
                  for N in sorted({r["N"] for r in rows if r.get("status") == "ok"}))
    print(f"\nwrote {out / 'results.md'}, {out / 'results.json'}"
          + (", profiles_N*.png" if plotted else " (matplotlib missing: no figures)") + f" (total {total:.0f} s)\n")
    print(text)
    for r in rows:
        if r.get("status") == "ok" and r["code"] == "warp_sph" and "rho_ratio" in r:
            accuracy = "lower" if r["rho_ratio"] < 1 else "higher"
            speed = ("faster" if r["wall_ratio"] < 1 / 1.1 else "slower" if r["wall_ratio"] > 1.1 else
                     "as fast (within 10%)")
            verdict = "meets" if r["rho_ratio"] < 1 and r["wall_ratio"] < 1 / 1.1 else "misses"
            print(f"target (lower L1 rho than PySPH's best at equal N, and faster): at N = {r['N']} "
                  f"warp_sph {r['scheme']} {verdict} it: L1 rho {accuracy} than PySPH {r['best_pysph']} "
                  f"(ratio {r['rho_ratio']:.2f}), {speed} (wall ratio {r['wall_ratio']:.2f}, cpu ratio "
                  f"{r['cpu_ratio']:.2f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
