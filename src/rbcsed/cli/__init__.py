"""The ``rbcsed`` command line.

Each area registers its sub-commands from its own module in this package (``COMMAND_MODULES``): a module defines
``register(subparsers)`` and sets ``func`` on its parsers. Errors in user input (:class:`ParameterError`) print one
line naming the parameter, its value and the allowed range, and exit with code 2, without a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from rbcsed import __version__
from rbcsed.core.errors import Interrupted, NotSetUp, ParameterError, SimulationFailed

COMMAND_MODULES = [
    # one line per area; each module has register(subparsers)
    "validate",
    "permeability",
    "mesh",
    "scene",
    "config",
    "report",
    "collapse",
    "analyze",
    "fit",
]


class _Parser(argparse.ArgumentParser):
    """argparse exits with code 2 on bad arguments already; keep that, but print one line (no usage block)."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {_one_line(message)} (see '{self.prog} --help')\n")


def _one_line(text) -> str:
    return " ".join(str(text).split())


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="rbcsed", description="Reproducible simulation workflow for erythrocyte sedimentation")
    parser.add_argument("--version", action="version", version=f"rbcsed {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(f"rbcsed.cli.{name}").register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except Interrupted as exc:  # a LAMMPS run was stopped with rbcsed (it is not left running)
        print(f"rbcsed: {exc}; LAMMPS was stopped", file=sys.stderr)
        return 128 + exc.signum
    except ParameterError as exc:
        print(f"rbcsed: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except NotSetUp as exc:  # e.g. the LAMMPS plugin not built: say how to build it
        print(f"rbcsed: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("rbcsed: interrupted", file=sys.stderr)
        return 130
    except OSError as exc:  # an output path that cannot be written (no such folder, no permission, disk full)
        where = f"{exc.filename}: {exc.strerror}" if exc.filename is not None else _one_line(exc)
        print(f"rbcsed: error: {where}", file=sys.stderr)
        return 2
    except SimulationFailed as exc:
        print(f"rbcsed: simulation failed: {exc}", file=sys.stderr)
        return 3


if __name__ == "__main__":
    sys.exit(main())
