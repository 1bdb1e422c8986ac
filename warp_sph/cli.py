"""The `warp-sph` command line.

    warp-sph run CONFIG [--out DIR] [--device cpu|cuda:0] [--precision float32|float64]
                        [--set KEY=VALUE]... [--max-steps N] [--no-output] [--overwrite]
    warp-sph check CONFIG [--set KEY=VALUE]...     validate, print the resolved config and what it compiles
    warp-sph scenes                                 list the scene types

Exit codes: 0 success, 2 bad config or arguments, 3 the state became non-finite (the run stopped).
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
    run.add_argument("--quiet", action="store_true", help="print only the summary")

    check = sub.add_parser("check", help="validate a config and show what it will compile and allocate")
    config_arguments(check)

    sub.add_parser("scenes", help="list the scene types")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if args.command == "scenes":
        from .scenes import SCENES

        for name, scene in SCENES.items():
            print(f"{name:20s} {scene.description}")
        return 0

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
        print(f"warp-sph: error: {err}", file=sys.stderr)
        return EXIT_BAD_CONFIG
    except FileExistsError as err:
        print(f"warp-sph: error: {err}", file=sys.stderr)
        return EXIT_BAD_CONFIG
    except SetupError as err:
        # A valid config whose scene cannot be built (e.g. a periodic box too small for h).
        print(f"warp-sph: error: {err}", file=sys.stderr)
        return EXIT_BAD_CONFIG


def _run(config, args) -> int:
    from .runner import run_config
    from .simulation import NonFiniteStateError

    try:
        summary = run_config(
            config,
            output_directory=args.out,
            write_output=not args.no_output,
            overwrite=args.overwrite,
            max_steps=args.max_steps,
            log=None if args.quiet else sys.stdout,
        )
    except NonFiniteStateError as err:
        print(f"warp-sph: run stopped: {err}", file=sys.stderr)
        return EXIT_NON_FINITE
    state = "finished" if summary.completed else "stopped at --max-steps"
    print(
        f"{state}: t = {summary.time:.6g} after {summary.steps} steps, {summary.particle_count} particles on "
        f"{summary.device}, {summary.wall_seconds:.2f} s wall ({summary.particle_steps_per_second:.3g} particle-steps/s)"
    )
    if summary.output_directory is not None:
        print(f"output: {summary.output_directory}/sim.pvd ({summary.snapshots} snapshots)")
    return 0


def _check(config) -> int:
    import tomli_w

    from .runner import compiled_terms
    from .scene import build_scene
    from .state import StateLayout

    print(tomli_w.dumps(config.to_dict()))
    scene = build_scene(config)
    options = scene.solver_options
    ic = scene.initial_conditions
    layout = StateLayout(
        dimension=ic.domain.dimension,
        precision=options.precision,
        entropy_rate=options.viscosity is not None,
        frozen=ic.frozen is not None and bool(ic.frozen.any()),
        rk2=options.resolved_integrator == "rk2",
    )
    bytes_per_particle = _bytes_per_particle(layout)
    terms = compiled_terms(options, layout.frozen)
    print(f"# scene          {config.scene_type}: {scene.description}")
    print(f"# dimension      {layout.dimension}, periodic {list(ic.domain.periodic)}")
    print(f"# particles      {ic.particle_count}")
    print(f"# kernel         {options.smoothing_kernel}, h in [{ic.smoothing_lengths.min():.4g}, "
          f"{ic.smoothing_lengths.max():.4g}]")
    print(f"# integrator     {options.resolved_integrator}")
    print(f"# precision      {options.precision}")
    print(f"# compiled terms {', '.join(terms)}")
    print(f"# state arrays   {', '.join(layout.field_names)}")
    print(f"# memory         ~{bytes_per_particle} B/particle, "
          f"~{bytes_per_particle * ic.particle_count / 2**20:.1f} MiB of particle state")
    return 0


def _bytes_per_particle(layout) -> int:
    from .state import FIELDS

    scalar = 4 if layout.precision == "float32" else 8
    sizes = {"vector": scalar * layout.dimension, "scalar": scalar, "int": 4}
    return sum(sizes[FIELDS[name][0]] for name in layout.field_names)


if __name__ == "__main__":
    sys.exit(main())
