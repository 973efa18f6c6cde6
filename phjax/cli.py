"""The ``phjax`` command line: ``phjax curve | plan | sweep | replan | fleet``.

Each subcommand lives in ``phjax/commands/<name>.py`` and exposes ``add_parser(subparsers)``,
which registers its parser and sets ``func`` (a callable taking the parsed args and returning an
exit code).
"""

from __future__ import annotations

import argparse
import importlib
import sys

COMMANDS = ("curve", "plan", "sweep", "replan", "fleet")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="phjax",
        description="Curvature-constrained UAV trajectories from PH quintics, optimised by an EDA.",
    )
    from phjax import __version__

    parser.add_argument("--version", action="version", version=f"phjax {__version__}")
    parser.add_argument(
        "--x64", action="store_true", help="compute in float64 (default float32)"
    )
    parser.add_argument(
        "--cpu-threads", type=int, default=None, metavar="N",
        help="pin the process to N CPU cores before JAX starts (XLA's CPU thread pool gets N "
        "threads; 1 is faster for single plans on small machines, slower for big batches)",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        try:
            mod = importlib.import_module(f"phjax.commands.{name}")
        except ModuleNotFoundError as exc:  # a command not built yet
            if exc.name != f"phjax.commands.{name}":
                raise
            continue
        mod.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    if args.cpu_threads is not None:
        from phjax.runtime import limit_cpu_threads

        try:
            limit_cpu_threads(args.cpu_threads)
        except (ValueError, RuntimeError) as exc:
            print(f"phjax: error: {exc}", file=sys.stderr)
            return 2
    if args.x64:
        import jax

        jax.config.update("jax_enable_x64", True)
    try:
        return int(args.func(args) or 0)
    except ValueError as exc:
        print(f"phjax {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
