"""The `warp-sph` command line.

    warp-sph run CONFIG [--out DIR] [--device cpu|cuda:0] [--precision float32|float64]
                        [--set KEY=VALUE]... [--max-steps N] [--no-output] [--overwrite] [--mpi]
    mpiexec -n 4 warp-sph run CONFIG ...          the same run on 4 processes (warp_sph.parallel)
    warp-sph check CONFIG [--set KEY=VALUE]...     validate, print the resolved config and what it compiles
    warp-sph scenes                                 list the scene types
    warp-sph plot RUN_DIR [--field F] [--snapshots all|last|few|I,J] [--movie] [--out DIR]
                          [--map slice|column] [--pixels N]
                                                    PNGs (and a GIF) of a run directory (needs matplotlib)
    warp-sph docs [--out FILE] [--check]            regenerate docs/config_reference.md from the schema

Exit codes: 0 success, 2 bad config or arguments, 3 the state became non-finite (the run stopped).
On several processes every process exits with the same code; an unexpected error on one of them
aborts all (MPI_Abort, exit code 1) instead of leaving the others waiting.
"""

from __future__ import annotations

import argparse
import sys

EXIT_BAD_CONFIG = 2
EXIT_NON_FINITE = 3


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="warp-sph", description="SPH gas dynamics on NVIDIA Warp")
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

    from .config import load_config
    from .runner import SetupError
    from .schema import ConfigError

    try:
        config = load_config(args.config, overrides=args.overrides, device=args.device, precision=args.precision)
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


def _error(message: str) -> None:
    """Print an error on stderr; on several processes only the first prints (all raised it alike)."""
    from .parallel.comm import launcher_rank

    if launcher_rank() == 0:
        print(message, file=sys.stderr)


def _plot(args) -> int:
    from .plot import MissingDependencyError, PlotError, plot_run

    try:
        if args.pixels < 16:
            raise PlotError(f"--pixels {args.pixels}: must be >= 16")
        summary = plot_run(args.run_dir, field=args.field, snapshots=args.snapshots, movie=args.movie,
                           out=args.out, fps=args.fps, map_mode=args.map_mode, pixels=args.pixels)
    except (PlotError, MissingDependencyError) as err:
        print(f"warp-sph: error: {err}", file=sys.stderr)
        return EXIT_BAD_CONFIG
    if summary["config_error"]:
        print(f"warp-sph: note: no exact solution drawn, config.toml unusable: {summary['config_error']}",
              file=sys.stderr)
    print(f"wrote {len(summary['files'])} files to {summary['out_directory']}"
          + (f" (movie {summary['movie']})" if summary["movie"] else ""))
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
            print(f"warp-sph: run stopped: {err}", file=sys.stderr)
        return EXIT_NON_FINITE
    from .progress import format_summary

    if comm.rank == 0:
        for line in format_summary(summary):
            print(line)
    return 0


def _check(config) -> int:
    import tomli_w

    from .physics.spec import plan_run
    from .scenes import build_scene

    print(tomli_w.dumps(config.to_dict()))
    scene = build_scene(config)
    ic = scene.initial_conditions
    plan = plan_run(config, ic)
    layout = plan.layout
    bytes_per_particle = layout.bytes_per_particle()
    print(f"# scene          {config.scene_type}: {scene.description}")
    print(f"# dimension      {layout.dimension}, periodic {list(ic.domain.periodic)}")
    print(f"# particles      {ic.particle_count}")
    print(f"# kernel         {config.smoothing.kernel}, h in [{ic.smoothing_lengths.min():.4g}, "
          f"{ic.smoothing_lengths.max():.4g}]")
    print(f"# integrator     {plan.scheme}")
    print(f"# precision      {config.run.precision}")
    print(f"# compiled terms {', '.join(plan.spec.compiled_terms)}")
    print(f"# state arrays   {', '.join(layout.field_names)}")
    print(f"# memory         ~{bytes_per_particle} B/particle, "
          f"~{bytes_per_particle * ic.particle_count / 2**20:.1f} MiB of particle state")
    return 0


if __name__ == "__main__":
    sys.exit(main())
