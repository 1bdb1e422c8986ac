"""Where the time of a step goes: per-kernel GPU times of the box and of every shipped config.

    python benchmarks/profile_step.py [--device cuda:0] [--cases box,sod,sedov_3d,...] [--sizes 1e5,1e6]
                                      [--steps 32] [--out DIR] [--budget-s 290]

Cases: "box" (the 3D periodic box of benchmarks/throughput.py: float32, uniform h, signal-velocity
viscosity, leapfrog), the stem of every config in configs/ (its scene.resolution chosen to come
closest to each size), and "evrard_tree" (evrard.toml with physics.gravity.method = "tree", the
path no shipped config takes). 1D scenes are capped at --max-1d particles, direct-summation
self-gravity (O(N^2): evrard, polytrope) at --direct-gravity-max; a scene without a resolution
(particles_file) runs at its file's size. A size a case cannot reach is measured once.

For every case and size: construction and a warm-up (compilation, the first graph captures), then
`--steps` steps in batches of the config's run.check_interval, as a run takes them (each batch ends
with the host check: clock read, NaN guard, grid adaptation), four times:
  graph     as configured (CUDA graph replay on CUDA), wall time with wp.synchronize: "ms/step";
  graph+t   the same under Warp's activity timing (wp.timing_begin(cuda_filter=wp.TIMING_ALL)): the
            graph replays, memcpys and memsets inside the steps and in the host checks;
  eager     graph replay off (every kernel launched from Python), wall time;
  eager+t   the same under activity timing and warp_sph.launch_counter: every kernel's GPU time,
            its launches per step, memcpys (device-to-host ones counted apart) and memsets.
Activities inside the steps of a batch and those of its host check are kept apart (the timing is
cut where Simulation.step reads the clock). On the CPU there is no activity timing: the kernel
table then holds host-timed launches (CPU launches are synchronous) and the copy counts are the
calls that would copy device-to-host on a GPU (launch_counter's "d2h").

Prints one table per case (kernel, launches/step, ms/step, % of the step's GPU time) and a summary
(case, N, precision, ms/step, particle-steps/s, force evaluations/s, device, Warp, driver); with
--out writes kernels.csv, summary.csv and profile.json there after every case. Needs neither
pyvista nor matplotlib.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import gc
import json
import math
import re
import subprocess
import sys
import time
import traceback
import warnings
from pathlib import Path

import warp as wp

from throughput import build as build_box  # noqa: E402  (benchmarks/ is the script's folder)
from warp_sph.config import load_config
from warp_sph.launch_counter import LaunchCounter
from warp_sph.scenes import SCENES
from warp_sph.simulation import Simulation

ROOT = Path(__file__).resolve().parent.parent
CONFIGS = ROOT / "configs"
VARIANTS = {"evrard_tree": ("evrard", ["physics.gravity.method=tree"])}
"""Extra cases: name -> (config stem, overrides)."""

CATEGORY = {wp.TIMING_KERNEL: "kernel", wp.TIMING_KERNEL_BUILTIN: "builtin", wp.TIMING_MEMCPY: "memcpy",
            wp.TIMING_MEMSET: "memset", wp.TIMING_GRAPH: "graph"}


def short_name(name: str, width: int = 56) -> str:
    """A timing activity's name without Warp's prefix and the kernel hash."""
    name = re.sub(r"^(forward kernel|builtin kernel) ", "", name)
    name = re.sub(r"_[0-9a-f]{8}$", "", name)
    name = re.sub(r"^.*__locals__", "", name)  # kernels made by a factory: the kernel's own name
    return name if len(name) <= width else name[: width - 3] + "..."


# --- choosing a size ---------------------------------------------------------------------------
def _count(path, overrides, resolution):
    config = load_config(path, overrides=list(overrides) + [f"scene.resolution={resolution}"])
    return SCENES[config.scene_type].particle_count(config)


def scene_size(path: Path, overrides, target: int, max_1d: int, direct_max: int):
    """(resolution or None, particles, dimension, note) closest to `target` particles."""
    config = load_config(path, overrides=list(overrides))
    scene = SCENES[config.scene_type]
    gravity = config.physics.gravity
    note = []
    if gravity is not None and gravity.self_gravity and gravity.method == "direct" and target > direct_max:
        target = direct_max
        note.append(f"direct gravity: capped at {direct_max:g}")
    if not hasattr(config.scene, "resolution"):
        return None, scene.particle_count(config), None, "fixed by its file"
    r0 = int(config.scene.resolution)
    n0, n1 = _count(path, overrides, r0), _count(path, overrides, 2 * r0)
    dimension = max(1, round(math.log2(n1 / n0)))
    if dimension == 1 and target > max_1d:
        target = max_1d
        note.append(f"1D: capped at {max_1d:g}")
    low = scene.min_resolution or 1
    r, n = r0, n0
    for _ in range(6):
        guess = max(low, round(r * (target / n) ** (1.0 / dimension)))
        if guess == r:
            break
        for candidate in (guess, guess + 1):  # some scenes want an even resolution
            try:
                n, r = _count(path, overrides, candidate), candidate
                break
            except Exception:
                continue
        else:
            break
    return r, n, dimension, "; ".join(note)


# --- measuring ---------------------------------------------------------------------------------
def run_window(sim, steps: int):
    """`steps` steps in batches of run.check_interval, each ending with the host check."""
    batch = sim.config.run.check_interval
    left = steps
    while left > 0:
        k = min(batch, left)
        sim.step(k)
        left -= k


def wall_per_step(sim, steps: int) -> float:
    wp.synchronize_device(sim.device)
    start = time.perf_counter()
    run_window(sim, steps)
    wp.synchronize_device(sim.device)
    return (time.perf_counter() - start) / steps


def instrumented(sim, steps: int):
    """Activities of `steps` steps, split into those inside the steps and those of the host checks.

    Returns (step activities, check activities, counter, batches); an activity is (category, name,
    ms). CUDA: Warp's activity timing; CPU: the counter's host-timed calls."""
    cuda = sim.device.is_cuda
    step_acts, check_acts = [], []
    counter = LaunchCounter(host_timing=not cuda)
    original = sim._read_clock
    timing = False

    def read_clock():  # the first thing Simulation.step does after the batch's steps
        if cuda:
            step_acts.extend(wp.timing_end())
            wp.timing_begin(cuda_filter=wp.TIMING_ALL)
        original()

    batches = 0
    sim._read_clock = read_clock
    try:
        with counter, counter.phase_of(sim.integrator, "step"):
            batch = sim.config.run.check_interval
            left = steps
            while left > 0:
                k = min(batch, left)
                if cuda:
                    wp.timing_begin(cuda_filter=wp.TIMING_ALL)
                    timing = True
                with counter.phase_named("check"):
                    sim.step(k)
                if cuda:
                    timing = False
                    check_acts.extend(wp.timing_end())
                left -= k
                batches += 1
    finally:
        del sim._read_clock
        if timing:
            try:
                wp.timing_end()
            except Exception:
                pass
    if cuda:
        def convert(results):
            return [(CATEGORY.get(r.filter, str(r.filter)), r.name, r.elapsed) for r in results]

        return convert(step_acts), convert(check_acts), counter, batches
    category = {"launch": "kernel", "native": "builtin", "copy": "memcpy", "d2h": "memcpy", "h2d": "memcpy",
                "memset": "memset", "graph": "graph"}
    prefix = {"d2h": "DtoH ", "h2d": "HtoD "}  # as CUDA names its memcpys (device_to_host counts them)
    for phase, out in (("step", step_acts), ("check", check_acts)):
        for e in counter.events(phase, tuple(category)):
            out.append((category[e.kind], prefix.get(e.kind, "") + e.name, 1e3 * e.seconds))
    return step_acts, check_acts, counter, batches


@contextlib.contextmanager
def calls_of(owner, attr: str):
    """Counts calls of owner.attr while the context lasts (yields a one-element list)."""
    original, count = getattr(owner, attr), [0]

    def counted(*args, **kwargs):
        count[0] += 1
        return original(*args, **kwargs)

    setattr(owner, attr, counted)
    try:
        yield count
    finally:
        setattr(owner, attr, original)


@contextlib.contextmanager
def no_new_captures(integrator):
    """Steps whose launch sequence has no graph yet run eagerly (not captured) while this lasts:
    no graph capture under activity timing. Eager and replayed steps compute the same."""
    original = integrator._launch

    def launch(variant):
        current = (integrator.solver.grid_generation, integrator.state.generation) == integrator._graph_generation
        if integrator.use_graph and not (current and variant in integrator._graphs):
            integrator._launch_step(*variant)
            return
        original(variant)

    integrator._launch = launch
    try:
        yield
    finally:
        del integrator._launch


def aggregate(activities, steps: int) -> list[dict]:
    """Rows per (category, short name): calls per step, ms per step, % of the total, largest first."""
    rows = {}
    for category, name, ms in activities:
        key = (category, short_name(name))
        row = rows.setdefault(key, {"category": category, "name": key[1], "calls": 0, "ms": 0.0})
        row["calls"] += 1
        row["ms"] += ms
    total = sum(r["ms"] for r in rows.values()) or float("nan")
    out = [{"category": r["category"], "name": r["name"], "calls_per_step": r["calls"] / steps,
            "ms_per_step": r["ms"] / steps, "percent": 100.0 * r["ms"] / total} for r in rows.values()]
    return sorted(out, key=lambda r: -r["ms_per_step"])


def device_to_host(activities) -> int:
    return sum(1 for category, name, _ in activities if category == "memcpy" and "DtoH" in name)


def profile_case(case: str, target: int, args, device) -> dict | None:
    row = {"case": case, "target": target}
    setup_start = time.perf_counter()
    if case == "box":
        sim = build_box(target, "float32", "uniform", device)
        row.update(resolution=None, note="benchmarks/throughput.py box")
    else:
        stem, overrides = VARIANTS.get(case, (case, []))
        path = CONFIGS / f"{stem}.toml"
        resolution, _, _, note = scene_size(path, overrides, target, args.max_1d, args.direct_gravity_max)
        overrides = list(overrides) + list(args.set)
        overrides += [] if resolution is None else [f"scene.resolution={resolution}"]
        sim = Simulation.from_config(path, overrides=overrides, device=str(device))
        row.update(resolution=resolution, note=note, overrides=" ".join(overrides))
    n = sim.state.particle_count
    row.update(particles=n, dimension=sim.dimension, precision=sim.config.run.precision,
               scheme=sim.integrator.scheme, h_mode=sim.config.smoothing.h_mode,
               check_interval=sim.config.run.check_interval, sort_interval=sim.config.run.sort_interval)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        run_window(sim, args.warmup)
        wp.synchronize_device(sim.device)
        row["setup_s"] = time.perf_counter() - setup_start
        graphs = sim.integrator.use_graph
        row["graph"] = graphs
        steps = args.steps
        generation, replays = sim.solver.grid_generation, sim.integrator.graph_replays
        with calls_of(wp, "capture_begin") as captures:
            row["ms_per_step"] = 1e3 * wall_per_step(sim, steps)
        row["grid_resizes"] = sim.solver.grid_generation - generation
        row["graph_replays_per_step"] = (sim.integrator.graph_replays - replays) / steps
        row["graph_captures"] = captures[0]
        passes = {}
        if graphs:
            with no_new_captures(sim.integrator):
                step_acts, check_acts, counter, batches = instrumented(sim, steps)
            passes["graph"] = (step_acts, check_acts, batches)
            sim.integrator.use_graph = False
            row["eager_ms_per_step"] = 1e3 * wall_per_step(sim, steps)
        step_acts, check_acts, counter, batches = instrumented(sim, steps)
        if graphs:
            sim.integrator.use_graph = True
        passes["eager"] = (step_acts, check_acts, batches)
    row["warnings"] = sorted({str(w.message)[:200] for w in caught})
    per_step = counter.per_call("step")
    force_key = sim.solver._forces.key
    forces_per_step = counter.by_name("step").get(force_key, (0, 0.0))[0] / steps
    row.update(
        launches_per_step=per_step["launch"], native_per_step=per_step["native"],
        host_reads_in_steps=counter.totals("step")["d2h"] + counter.totals("step")["sync"],
        host_reads_per_check=counter.totals("check")["d2h"] / max(batches, 1),
        force_sweeps_per_step=forces_per_step,
        particle_steps_per_s=n / (row["ms_per_step"] * 1e-3),
        force_evaluations_per_s=n * forces_per_step / (row["ms_per_step"] * 1e-3),
    )
    tables = {}
    for name, (step_acts, check_acts, batches) in passes.items():
        tables[name] = {"step": aggregate(step_acts, steps), "check": aggregate(check_acts, max(batches, 1))}
        row[f"{name}_gpu_ms_per_step"] = sum(r["ms_per_step"] for r in tables[name]["step"])
        row[f"{name}_d2h_in_steps"] = device_to_host(step_acts)
        row[f"{name}_d2h_per_check"] = device_to_host(check_acts) / max(batches, 1)
    row["tables"] = tables
    row["kernel_timing"] = "cuda activity timing" if sim.device.is_cuda else "host-timed calls (CPU)"
    del sim
    gc.collect()
    return row


# --- printing ----------------------------------------------------------------------------------
def print_case(row: dict):
    print(f"\n### {row['case']}: N = {row['particles']}, {row['dimension']}D {row['precision']} {row['scheme']}, "
          f"h {row['h_mode']} {row.get('overrides', '') or ''} {('(' + row['note'] + ')') if row.get('note') else ''}")
    if row["graph"]:
        wall = (f"graph {row['ms_per_step']:.3f} ms/step (GPU busy {row['graph_gpu_ms_per_step']:.3f}), "
                f"eager {row['eager_ms_per_step']:.3f}")
    else:
        wall = f"{row['ms_per_step']:.3f} ms/step (no graph)"
    print(f"wall: {wall}; eager kernels+copies ({row['kernel_timing']}): {row['eager_gpu_ms_per_step']:.3f} ms/step; "
          f"{row['launches_per_step']:.1f} launches/step (+{row['native_per_step']:.1f} native), "
          f"{row['force_sweeps_per_step']:.2f} force sweeps/step; in the timed steps: {row['grid_resizes']} grid "
          f"resizes, {row['graph_captures']} graph captures, {row['graph_replays_per_step']:.2f} replays/step")
    print(f"host reads inside steps: {row['host_reads_in_steps']} (Python calls); device-to-host copies inside "
          f"steps: {row['eager_d2h_in_steps']} eager" + (f", {row['graph_d2h_in_steps']} graph" if row["graph"] else "")
          + f"; per host check: {row['eager_d2h_per_check']:.1f} copies, {row['host_reads_per_check']:.1f} reads")
    if row["warnings"]:
        print("warnings: " + " | ".join(row["warnings"]))
    for name, tables in row["tables"].items():
        for phase in ("step", "check"):
            rows = tables[phase]
            unit = "step" if phase == "step" else "host check"
            print(f"\n{name} pass, {'inside the steps' if phase == 'step' else 'host checks'} "
                  f"(per {unit}; % of their total):")
            print(f"| activity | kind | calls/{unit} | ms/{unit} | % |")
            print("| --- | --- | ---: | ---: | ---: |")
            for r in rows:
                print(f"| {r['name']} | {r['category']} | {r['calls_per_step']:.2f} | {r['ms_per_step']:.4f} | "
                      f"{r['percent']:.1f} |")


def print_summary(rows: list[dict], meta: dict):
    print(f"\n## step profile on {meta['device_name']} ({meta['device']}), warp {meta['warp']}, NVIDIA driver "
          f"{meta['nvidia_driver']} (CUDA {meta['driver']}), CUDA toolkit {meta['toolkit']}\n")
    print("| case | N | precision | scheme | graph | ms/step | GPU busy ms/step | eager ms/step | eager GPU ms/step | "
          "particle-steps/s | force evals/s | launches/step | D2H in steps | D2H per check | setup s | device | warp | "
          "driver |")
    print("| --- | ---: | --- | --- | --- |" + " ---: |" * 10 + " --- | --- | --- |")
    tail = f" {meta['device_name']} | {meta['warp']} | {meta['nvidia_driver']} (CUDA {meta['driver']}) |"
    for r in rows:
        if "error" in r:
            print(f"| {r['case']} | ~{r['target']:g} | error: {r['error']} |")
            continue
        eager, busy = r.get("eager_ms_per_step"), r.get("graph_gpu_ms_per_step")
        print(f"| {r['case']} | {r['particles']} | {r['precision']} | {r['scheme']} | "
              f"{'on' if r['graph'] else 'off'} | {r['ms_per_step']:.3f} | {'' if busy is None else f'{busy:.3f}'} | "
              f"{'' if eager is None else f'{eager:.3f}'} | {r['eager_gpu_ms_per_step']:.3f} | "
              f"{r['particle_steps_per_s']:.3g} | {r['force_evaluations_per_s']:.3g} | {r['launches_per_step']:.1f} | "
              f"{r['eager_d2h_in_steps'] + r.get('graph_d2h_in_steps', 0)} | {r['eager_d2h_per_check']:.1f} | "
              f"{r['setup_s']:.1f} |" + tail)
    print("\nms/step: wall, as configured (graph replay on CUDA), batches of run.check_interval with their host "
          "checks. GPU busy: the graph replays' GPU time per step (wall minus busy: host work, synchronisation and "
          "idle GPU). eager GPU ms/step: the eager pass's kernels, memcpys and memsets inside the steps (CPU: "
          "host-timed launches). D2H: device-to-host copies inside the steps (sum of both passes) and per host check "
          "(CUDA: memcpy DtoH activities; CPU: the calls that copy on a GPU). force evals/s: particles x force sweeps "
          "per step / s.")


def write_out(out: Path, rows: list[dict], meta: dict):
    out.mkdir(parents=True, exist_ok=True)
    (out / "profile.json").write_text(json.dumps({"meta": meta, "cases": rows}, indent=1, default=str))
    scalar_keys = []
    for r in rows:
        for k, v in r.items():
            if k not in scalar_keys and not isinstance(v, (dict, list)):
                scalar_keys.append(k)
    with open(out / "summary.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=scalar_keys + list(meta))
        writer.writeheader()
        for r in rows:
            writer.writerow({**{k: r.get(k) for k in scalar_keys}, **meta})
    with open(out / "kernels.csv", "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["case", "particles", "pass", "phase", "activity", "kind", "calls_per_unit", "ms_per_unit",
                         "percent", "device"])
        for r in rows:
            for name, tables in r.get("tables", {}).items():
                for phase, items in tables.items():
                    for k in items:
                        writer.writerow([r["case"], r["particles"], name, phase, k["name"], k["category"],
                                         f"{k['calls_per_step']:.4g}", f"{k['ms_per_step']:.6g}", f"{k['percent']:.2f}",
                                         meta["device_name"]])


FIRST = ("box", "sedov_3d", "kelvin_helmholtz", "evrard_tree", "evrard", "sod")
"""Measured first (the issue's figures), so that a spent --budget-s loses the others."""


def nvidia_driver() -> str | None:
    """The NVIDIA driver's version from nvidia-smi (None without one)."""
    try:
        found = subprocess.run(["nvidia-smi", "--query-gpu=driver_version", "--format=csv,noheader"],
                               capture_output=True, text=True, timeout=20)
        return found.stdout.strip().splitlines()[0] if found.returncode == 0 and found.stdout.strip() else None
    except (OSError, subprocess.SubprocessError):
        return None


def all_cases() -> list[str]:
    names = sorted(p.stem for p in CONFIGS.glob("*.toml")) + list(VARIANTS)
    rest = [n for n in names if n not in FIRST]
    return [n for n in FIRST if n == "box" or n in names] + sorted(rest, key=lambda n: (n.startswith("toro"), n))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", default=None)
    parser.add_argument("--cases", default="all", help=f"comma-separated, or all: {','.join(all_cases())}")
    parser.add_argument("--sizes", default=None, help="target particle counts (default 1e5,1e6; CPU 2e3)")
    parser.add_argument("--steps", type=int, default=32, help="timed steps per pass (default: two batches of 16)")
    parser.add_argument("--warmup", type=int, default=4, help="steps before timing (compile, graph capture)")
    parser.add_argument("--max-1d", type=float, default=1e5, help="largest particle count of a 1D scene")
    parser.add_argument("--direct-gravity-max", type=float, default=1e5,
                        help="largest particle count with direct-summation self-gravity (O(N^2))")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="an extra config override for every config case (repeatable), e.g. run.graph=off")
    parser.add_argument("--budget-s", type=float, default=None,
                        help="start no new case after this many seconds (what was measured is kept)")
    parser.add_argument("--out", default=None, help="directory for kernels.csv, summary.csv, profile.json")
    args = parser.parse_args()
    args.max_1d, args.direct_gravity_max = int(args.max_1d), int(args.direct_gravity_max)
    device = wp.get_device(args.device or ("cuda:0" if wp.is_cuda_available() else "cpu"))
    sizes = sorted(int(float(s)) for s in (args.sizes or ("1e5,1e6" if device.is_cuda else "2e3")).split(","))
    cases = all_cases() if args.cases == "all" else [c.strip() for c in args.cases.split(",") if c.strip()]
    unknown = [c for c in cases if c not in all_cases()]
    if unknown:
        parser.error(f"unknown cases {', '.join(unknown)}: choose from {', '.join(all_cases())}")
    driver = wp.get_cuda_driver_version() if device.is_cuda else None
    toolkit = wp.get_cuda_toolkit_version() if device.is_cuda else None
    meta = {"device": str(device), "device_name": device.name, "warp": wp.__version__, "nvidia_driver": nvidia_driver(),
            "driver": ".".join(map(str, driver)) if isinstance(driver, tuple) else driver,
            "toolkit": ".".join(map(str, toolkit)) if isinstance(toolkit, tuple) else toolkit,
            "steps": args.steps, "warmup": args.warmup}
    print(f"device: {device} ({device.name}), warp {wp.__version__}, NVIDIA driver {meta['nvidia_driver']}, "
          f"CUDA driver API {meta['driver']}, "
          f"toolkit {meta['toolkit']}; cases {','.join(cases)}; sizes {sizes}; {args.steps} steps", flush=True)
    start = time.perf_counter()
    rows = []
    with wp.ScopedDevice(device):
        for case in cases:
            seen = set()
            for target in sizes:
                if args.budget_s is not None and time.perf_counter() - start > args.budget_s:
                    rows.append({"case": case, "target": target, "error": "skipped: --budget-s spent"})
                    continue
                t0 = time.perf_counter()
                try:
                    if case != "box":
                        stem, overrides = VARIANTS.get(case, (case, []))
                        _, n, _, _ = scene_size(CONFIGS / f"{stem}.toml", overrides, target, args.max_1d,
                                                args.direct_gravity_max)
                        if n in seen:  # capped or fixed: measured already
                            continue
                        seen.add(n)
                    row = profile_case(case, target, args, device)
                except Exception as exc:  # keep going: one failing case must not lose the others
                    traceback.print_exc()
                    row = {"case": case, "target": target, "error": f"{type(exc).__name__}: {exc}"[:300]}
                    gc.collect()
                row["case_s"] = time.perf_counter() - t0
                rows.append(row)
                if "error" not in row:
                    print_case(row)
                print(f"[{case} ~{target:g}: {row['case_s']:.1f} s, {time.perf_counter() - start:.0f} s in all]",
                      flush=True)
                if args.out:
                    write_out(Path(args.out), rows, meta)
    print_summary(rows, meta)
    print(f"\npyvista imported: {'pyvista' in sys.modules}; total {time.perf_counter() - start:.0f} s")


if __name__ == "__main__":
    main()
