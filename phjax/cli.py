"""The ``phjax`` command line: ``phjax curve | plan | sweep | replan | fleet | montecarlo``.

Each subcommand lives in ``phjax/commands/<name>.py`` and exposes ``add_parser(subparsers)``,
which registers its parser and sets ``func`` (a callable taking the parsed args and returning an
exit code).  Command modules import JAX, NumPy and matplotlib inside ``func`` only, so building
the parser (``phjax --help``) stays cheap.  Every command runs with the persistent compilation
cache on (:func:`phjax.runtime.enable_compilation_cache`) unless given ``--no-cache``.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import warnings

COMMANDS = ("curve", "plan", "sweep", "replan", "fleet", "montecarlo")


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
    parser.add_argument(
        "--no-cache", action="store_true",
        help="do not read or write the persistent compilation cache (default: on, in $PHJAX_CACHE_DIR "
        "or the user cache directory, e.g. ~/.cache/phjax; see docs/runtime.md)",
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
        if getattr(args, "out", None) is not None:
            check_out_dir(args.out)
    except ValueError as exc:
        print(f"phjax {args.command}: error: {exc}", file=sys.stderr)
        return 2
    _setup_cache(args.no_cache)
    try:
        return int(args.func(args) or 0)
    except ValueError as exc:
        print(f"phjax {args.command}: error: {exc}", file=sys.stderr)
        return 2


def check_out_dir(out: str) -> None:
    """Raise a ValueError naming ``--out`` unless it is (or can be created as) a writable directory:
    every command checks it before any work, so a bad ``--out`` never costs a plan.  The check
    creates the directory and a file in it (and removes what it created), since permission bits
    alone say nothing for root or for file systems such as ``/proc``."""
    import os
    import tempfile
    from pathlib import Path

    path = Path(out)
    if path.exists() and not path.is_dir():
        raise ValueError(f"--out {out!r} is an existing file, not a directory")
    probe = path
    while not probe.exists():  # the nearest existing ancestor must be a directory
        if probe.parent == probe:
            break
        probe = probe.parent
    if not probe.is_dir():
        raise ValueError(f"--out {out!r} cannot be created: {str(probe)!r} is not a directory")
    created = [p for p in (path, *path.parents) if not p.exists()]
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError as exc:
        raise ValueError(f"--out {out!r} cannot be created or written: {exc.strerror or exc}") from None
    finally:
        for p in created:  # deepest first; the command creates it again when it writes
            try:
                os.rmdir(p)
            except OSError:
                break


def _setup_cache(off: bool) -> None:
    """Turn the persistent compilation cache on (or, with ``--no-cache``, off); never fails."""
    from phjax import runtime

    if off:
        runtime.disable_compilation_cache()
        return
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", RuntimeWarning)
        runtime.enable_compilation_cache()
    for w in caught:
        print(f"phjax: warning: {str(w.message).removeprefix('phjax: ')}", file=sys.stderr)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
