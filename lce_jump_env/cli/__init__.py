"""The ``lce-jump`` command line (the console script maps to :func:`main`).

Subcommands live in modules that define ``register(subparsers)``; each registered parser sets
``func`` to the function that runs it:

* :mod:`.simulate` -- ``simulate``;
* :mod:`.bench` -- ``bench`` (the integrators; :mod:`.bench_env` and :mod:`.bench_ray` are the
  env and Ray benchmarks, run as ``python -m lce_jump_env.cli.bench_env`` / ``.bench_ray``);
* :mod:`.sweeps` -- ``bifurcation``, ``energy``, ``chaos``, ``basin``, ``regime-map``;
* :mod:`.reproduce` -- ``reproduce`` (the report of :mod:`lce_jump_env.report`);
* :mod:`.transients` -- ``transients``;
* :mod:`.cold_start` -- ``warmup`` and ``cold-start`` (the one-time compile of the kernels).

The shared helpers are in :mod:`.common` (re-exported here, their former place).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from typing import Sequence

from .common import (CLIError, _json_default, add_model_args, check_positive,  # noqa: F401
                     check_writable, params_from_args, parse_sets, parse_state)
from .simulate import cmd_simulate  # noqa: F401 - its former place

# Modules contributing subcommands (each defines register(subparsers)), in the order of --help.
_SUBCOMMAND_MODULES = ("lce_jump_env.cli.simulate", "lce_jump_env.cli.bench",
                       "lce_jump_env.cli.sweeps", "lce_jump_env.cli.reproduce",
                       "lce_jump_env.cli.transients", "lce_jump_env.cli.cold_start")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="lce-jump",
        description="Simulate and analyse the light-driven self-jumping LCE balloon (Sun et al., Polymers 2023).")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in _SUBCOMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except CLIError as e:
        print(f"lce-jump {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"lce-jump {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
