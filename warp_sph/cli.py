"""The `warp-sph` command line.

    warp-sph run CONFIG [--out DIR] [--device cpu|cuda:0] [--precision float32|float64]
                        [--set KEY=VALUE]... [--max-steps N] [--no-output] [--overwrite] [--mpi]
    mpiexec -n 4 warp-sph run CONFIG ...          the same run on 4 processes (warp_sph.parallel)
    warp-sph check CONFIG [--set KEY=VALUE]...     validate, print the resolved config and what it compiles
    warp-sph scenes                                 list the scene types
    warp-sph plot RUN_DIR [--field F] [--snapshots all|last|few|I,J] [--movie] [--log] [--out DIR]
                          [--map slice|column] [--pixels N]
                                                    PNGs (and a GIF) of a run directory (needs matplotlib)
    warp-sph docs [--out FILE] [--check]            regenerate docs/config_reference.md from the schema

Exit codes: 0 success, 2 bad config or arguments (also: a run too large for the free memory, an
absurd output plan, degenerate input, an unwritable --out, a device this machine lacks), 3 the state
became non-finite or the time step collapsed (the run stopped), 130 / 143 interrupted by SIGINT /
SIGTERM (a checkpoint was written; the line printed says how to resume).
On several processes every process exits with the same code; an unexpected error on one of them
aborts all (MPI_Abort, exit code 1) instead of leaving the others waiting.
"""

from __future__ import annotations

import argparse
import sys

EXIT_BAD_CONFIG = 2
EXIT_NON_FINITE = 3
EXIT_SIGINT = 130


def _version_text() -> str:
    from importlib.metadata import PackageNotFoundError, version

    from . import __version__

    try:
        warp_version = version("warp-lang")
    except PackageNotFoundError:
        warp_version = "not installed"
    return f"warp-sph {__version__} (Warp {warp_version}, Python {sys.version.split()[0]})"


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="warp-sph", description="SPH gas dynamics on NVIDIA Warp")
    parser.add_argument("--version", action="version", version=_version_text())
    sub = parser.add_subparsers(dest="command", required=True)

    def config_arguments(p):
        p.add_argument("config", help="scene config (TOML), e.g. configs/sod.toml")
        p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                       help="override a config key by its dotted name, e.g. --set time.t_end=0.1 (repeatable)")
        p.add_argument("--device", help="auto, cpu, cuda or cuda:N (overrides run.device)")
        p.add_argument("--precision", choices=("float32", "float64"), help="overrides run.precision")

    run = sub.add_parser("run", help="run a scene and write its snapshots")
    config_arguments(run)
    run.add_argument("--out", help="run directory (default: output.directory or runs/<config name>)")
    run.add_argument("--max-steps", type=int, help="stop after this many steps (a final snapshot is written)")
    run.add_argument("--no-output", action="store_true", help="write nothing (timing runs)")
    run.add_argument("--overwrite", action="store_true", help="replace warp_sph files in an existing run directory")
    run.add_argument("--quiet", action="store_true", help="print only the summary (no progress bar or snapshot lines)")
    run.add_argument("--resume", metavar="RUN_DIR",
                     help="continue RUN_DIR from its last checkpoint; CONFIG must resolve to the run's config "
                          "(RUN_DIR/config.toml continues it as started; time.t_end may grow)")
    run.add_argument("--mpi", action="store_true",
                     help="use MPI (mpi4py) even if the launcher started one process; several processes are "
                          "detected without it (mpiexec -n 4 warp-sph run ...)")

    check = sub.add_parser("check", help="validate a config and show what it will compile and allocate")
    config_arguments(check)

    sub.add_parser("scenes", help="list the scene types")

    plot = sub.add_parser("plot", help="draw a run directory's snapshots and totals as PNGs (needs matplotlib)")
    plot.add_argument("run_dir", metavar="RUN_DIR", help="a run directory written by `warp-sph run`")
    plot.add_argument("--field", default="density",
                      help="point array to colour 2D/3D maps by (velocity: magnitude; velocity_x: a component); "
                           "in 1D, added to the density/velocity/pressure/internal_energy profiles")
    plot.add_argument("--snapshots", default="all", help="all (default), last, few, or indices such as 0,5,-1")
    plot.add_argument("--movie", action="store_true", help="also write an animated GIF of the snapshots")
    plot.add_argument("--fps", type=float, default=4.0, help="movie frames per second (default 4)")
    plot.add_argument("--out", help="directory for the pictures (default RUN_DIR/plots)")
    plot.add_argument("--map", dest="map_mode", choices=("slice", "column"), default="slice",
                      help="3D maps: the cross section through the middle of the box (default) or the column "
                           "integral along z")
    plot.add_argument("--pixels", type=int, default=512, help="map pixels along the longer side (default 512)")
    plot.add_argument("--log", action="store_true",
                      help="a logarithmic colour scale for the maps (the field must be positive)")

    glass = sub.add_parser("glass", help="make (or show) the cached glass of a periodic box: scene.lattice = \"glass\"")
    glass.add_argument("--dimension", type=int, choices=(2, 3), required=True)
    glass.add_argument("--resolution", type=int, required=True, help="particles per axis (resolution^dimension in all)")
    glass.add_argument("--device", help="cpu, cuda or cuda:N (default: Warp's default device)")
    glass.add_argument("--regenerate", action="store_true", help="relax a new one even if one is cached")
    glass.add_argument("--quiet", action="store_true", help="no progress lines")

    docs = sub.add_parser("docs", help="regenerate docs/config_reference.md from the config schema")
    docs.add_argument("--out", default="docs/config_reference.md", help="file to write; - prints it")
    docs.add_argument("--check", action="store_true", help="write nothing; exit 1 if the file is not up to date")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if args.command == "scenes":
        from .scenes import SCENES

        for name, scene in SCENES.items():
            print(f"{name:20s} {scene.description}")
        return 0
    if args.command == "plot":
        return _plot(args)
    if args.command == "docs":
        return _docs(args)
    if args.command == "glass":
        return _glass(args)

    from .config import load_config
    from .interrupts import Interrupted
    from .runner import SetupError
    from .schema import ConfigError

    from .interrupts import InterruptGuard

    try:
        with InterruptGuard():  # a signal before the run steps ends the command at once, cleanly
            config = load_config(args.config, overrides=args.overrides, device=args.device,
                                 precision=args.precision)
            if args.command == "check":
                return _check(config)
            if args.max_steps is not None and args.max_steps < 1:
                raise ConfigError("--max-steps", args.max_steps, "must be >= 1")
            return _run(config, args)
    except ConfigError as err:
        _error(f"warp-sph: error: {err}")
        return EXIT_BAD_CONFIG
    except FileExistsError as err:
        _error(f"warp-sph: error: {err}")
        return EXIT_BAD_CONFIG
    except SetupError as err:
        # A valid config whose scene cannot be built (e.g. a periodic box too small for h).
        _error(f"warp-sph: error: {err}")
        return EXIT_BAD_CONFIG
    except MemoryError:
        _error("warp-sph: error: out of memory while setting up the run (the estimate of `warp-sph check` was "
               "too low for this machine): lower scene.resolution")
        return EXIT_BAD_CONFIG
    except Interrupted as err:
        from .progress import interrupt_line

        _error(interrupt_line(err))  # every process was interrupted alike: the first one says so
        return err.exit_code
    except KeyboardInterrupt:
        _error("warp-sph: interrupted (SIGINT) before the run started: nothing was written")
        return EXIT_SIGINT


def _error(message: str) -> None:
    """Print an error on stderr; on several processes only the first prints (all raised it alike)."""
    from .parallel.comm import launcher_rank

    if launcher_rank() == 0:
        print(message, file=sys.stderr)


def _plot(args) -> int:
    from .devices import configure_warp
    from .plot import MissingDependencyError, PlotError, plot_run

    configure_warp()  # the maps are rendered by Warp kernels: quiet, as in a run
    try:
        if args.pixels < 16:
            raise PlotError(f"--pixels {args.pixels}: must be >= 16")
        summary = plot_run(args.run_dir, field=args.field, snapshots=args.snapshots, movie=args.movie,
                           out=args.out, fps=args.fps, map_mode=args.map_mode, pixels=args.pixels,
                           log_scale=args.log)
    except (PlotError, MissingDependencyError) as err:
        print(f"warp-sph: error: {err}", file=sys.stderr)
        return EXIT_BAD_CONFIG
    if summary["config_error"]:
        print(f"warp-sph: note: no exact solution drawn, config.toml unusable: {summary['config_error']}",
              file=sys.stderr)
    print(f"wrote {len(summary['files'])} files to {summary['out_directory']}"
          + (f" (movie {summary['movie']})" if summary["movie"] else ""))
    return 0


def _glass(args) -> int:
    from .devices import configure_warp
    from .glass import glass_path, glass_positions, glass_quality

    configure_warp()
    if args.resolution < 4:
        print(f"warp-sph: error: --resolution {args.resolution}: must be >= 4", file=sys.stderr)
        return EXIT_BAD_CONFIG
    log = None if args.quiet else print
    path = glass_path(args.dimension, args.resolution)
    cached = path.is_file() and not args.regenerate
    positions = glass_positions(args.dimension, args.resolution, device=args.device, log=log,
                                regenerate=args.regenerate)
    quality = glass_quality(positions, args.dimension, device=args.device)
    print(f"{'cached' if cached else 'wrote'} {path}: {len(positions)} particles, density scatter "
          f"{quality['density_scatter']:.4f}, nearest neighbour {quality['mean_nearest']:.3f} (mean) and "
          f"{quality['min_distance']:.3f} (min) mean spacings, cubic order {quality['cubic_order']:+.3f} "
          f"(lattice 1, isotropic 0)")
    return 0


def _docs(args) -> int:
    from pathlib import Path

    from .config_reference import generate

    text = generate()
    if args.out == "-":
        sys.stdout.write(text)
        return 0
    path = Path(args.out)
    if args.check:
        current = path.read_text(encoding="utf-8") if path.is_file() else None
        if current != text:
            print(f"{path} is out of date with the config schema: run `warp-sph docs`", file=sys.stderr)
            return 1
        print(f"{path} is up to date")
        return 0
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")
    print(f"wrote {path}")
    return 0


def _run(config, args) -> int:
    from .parallel.comm import install_abort_on_exception, world
    from .runner import run_config
    from .simulation import NonFiniteStateError

    comm = world(force_mpi=args.mpi)
    # An error that reaches the top on one process stops all of them (the others would wait in
    # their next collective for ever); the errors handled here are raised on every process alike.
    install_abort_on_exception(comm)
    try:
        summary = run_config(
            config,
            output_directory=args.out,
            write_output=not args.no_output,
            overwrite=args.overwrite,
            max_steps=args.max_steps,
            log=None if args.quiet else sys.stdout,
            resume=args.resume,
            comm=comm,
        )
    except NonFiniteStateError as err:
        if comm.rank == 0:
            from .progress import stop_lines

            for line in stop_lines(err, config):
                print(line, file=sys.stderr)
        return EXIT_NON_FINITE
    from .progress import format_summary

    if comm.rank == 0:
        for line in format_summary(summary):
            print(line)
    return 0


CHECK_BUILD_PARTICLES = 2_000_000
"""`check` builds the whole scene (for its h range) only up to this many particles: above, the count,
the layout and the estimates come from the parameters and a small version of the scene."""


def _check(config) -> int:
    import tomli_w

    from .devices import CompileNotice, resolve
    from .runner import config_header

    print(config_header(config) + tomli_w.dumps(config.to_dict()))
    device = resolve(config)
    # stdout is the resolved config (TOML with comments): the compile notice goes to stderr.
    with CompileNotice(sys.stderr):
        return _check_on(config, device)


def _check_on(config, device) -> int:
    """What `run` checks, through the same functions and in the same order (runner.preflight), so that
    both refuse the same input with the same message and exit code; then what the run would compile,
    allocate, write and take. Above CHECK_BUILD_PARTICLES the scene is built at a smaller resolution
    (resources.sample_config), which the timed sample also uses."""
    from . import resources
    from .physics.spec import plan_run
    from .progress import format_duration
    from .runner.preflight import build_simulation
    from .schema import ConfigError

    particles, exact = resources.particle_count(config)
    resources.check_output_plan(config, particles)
    memory_error = None
    try:
        resources.check_memory(config, device, particles=particles)
    except ConfigError as err:
        memory_error = err  # reported after the description, as the run would refuse it
    whole = particles <= CHECK_BUILD_PARTICLES and memory_error is None
    try:
        sim, scene = build_simulation(config if whole else resources.sample_config(config), device,
                                      keep_last_good=False)
    except (ConfigError, ValueError):
        if memory_error is not None:
            raise memory_error from None  # the run's first refusal
        raise
    ic = scene.initial_conditions
    if whole:
        particles, exact = ic.particle_count, True
    plan = plan_run(config, ic)
    layout = plan.layout
    estimate = resources.estimate_memory(config, particles, sample=ic, device=str(device))
    free = resources.available_memory(device)
    print(f"# scene          {config.scene_type}: {scene.description}")
    print(f"# dimension      {layout.dimension}, periodic {list(ic.domain.periodic)}")
    print(f"# particles      {particles}" + ("" if exact else " (an estimate from the scene's parameters)"))
    h_text = (f"h in [{ic.smoothing_lengths.min():.4g}, {ic.smoothing_lengths.max():.4g}]" if whole else
              f"h not computed (the scene is built only up to {CHECK_BUILD_PARTICLES:,} particles)")
    print(f"# kernel         {config.smoothing.kernel}, {h_text}")
    print(f"# integrator     {plan.scheme}")
    print(f"# precision      {config.run.precision}")
    print(f"# compiled terms {', '.join(plan.spec.compiled_terms)}")
    print(f"# state arrays   {', '.join(layout.field_names)}")
    print(f"# memory         ~{resources.format_bytes(estimate.total())} on {device} ({estimate.describe()}); free: "
          + "; ".join(f"{resources.format_bytes(b)} {'on the host' if k == 'host' else 'on the device'} ({why})"
                      for k, (b, why) in free.items()))
    plan_out = resources.output_plan(config, particles, layout)
    print(f"# disk           {plan_out.snapshots} snapshots x {resources.format_bytes(plan_out.snapshot_bytes)} "
          f"= {resources.format_bytes(plan_out.snapshots * plan_out.snapshot_bytes)} (uncompressed: zlib makes them "
          f"smaller), checkpoints {plan_out.checkpoints} x {resources.format_bytes(plan_out.checkpoint_bytes)}")
    try:
        # The sample as the run builds it (its checks included): the scene itself when it is small.
        small = resources.sample_config(config)
        if small.scene.model_dump() != sim.config.scene.model_dump():
            del sim
            sim, _ = build_simulation(small, device, keep_last_good=False)
        timing = resources.time_per_step(config, device, sim=sim)
        exponent = resources.step_cost_exponent(config)
        per_step = timing.seconds / timing.steps * (particles / timing.particles) ** exponent
        steps = config.time.t_end / timing.dt * (particles / timing.particles) ** (1.0 / layout.dimension) \
            if timing.dt > 0 else float("nan")
        scaling = "N^2 (direct self-gravity sums every pair)" if exponent == 2.0 else "N"
        print(f"# time per step  ~{format_duration(per_step)} on "
              f"{device} (from a timed sample: {timing.steps} steps of {timing.particles} particles, "
              f"{timing.rate:.3g} particle-steps/s, scaled as {scaling}; "
              + ("on a GPU small samples are launch-bound, so this is an upper bound; " if device.is_cuda else "")
              + f"~{steps:.3g} steps to t_end by the sample's dt scaled with h, ~{format_duration(steps * per_step)})")
    except Exception as err:  # the estimate is advisory: a sample that fails says so
        print(f"# time per step  not measured: the timed sample failed ({type(err).__name__}: {err})")
    if memory_error is not None:
        raise memory_error
    return 0


if __name__ == "__main__":
    sys.exit(main())
