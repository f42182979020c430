"""The ``gearsim`` command line.

Each subcommand lives in :mod:`gearsim.cli.commands` as a module with ``add_parser(sub)`` (which
sets ``func``); modules there are found automatically. This file only wires them up and turns
errors into one-line messages.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from gearsim import __version__
from gearsim.errors import CaseError

#: Preferred order in --help; any other module in gearsim/commands is added after these.
ORDER = ("check", "modal", "frf", "ste", "dte", "runup", "sweep", "stability", "campbell",
         "study", "plot", "report", "demo")


def _discover() -> tuple[str, ...]:
    import pkgutil

    import gearsim.cli.commands as pkg
    found = [m.name for m in pkgutil.iter_modules(pkg.__path__) if not m.name.startswith("_")]
    return tuple([c for c in ORDER if c in found] + sorted(c for c in found if c not in ORDER))


COMMANDS = _discover()


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="gearsim",
        description="Dynamics of gear transmissions with compliant gear bodies "
                    "(Vinayak & Singh 1998). Run 'gearsim COMMAND --help' for each command.")
    parser.add_argument("--version", action="version", version=f"gearsim {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in COMMANDS:
        importlib.import_module(f"gearsim.cli.commands.{name}").add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except CaseError as exc:
        for line in str(exc).splitlines():
            print(f"gearsim {args.command}: {line.strip()}" if line.strip() else "", file=sys.stderr)
        return 2
    except BrokenPipeError:  # e.g. piped into head
        return 0
    except KeyboardInterrupt:
        print(f"gearsim {args.command}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # solver failures etc.: one line, not a traceback
        from solvers.errors import SolverError
        if isinstance(exc, SolverError):
            print(f"gearsim {args.command}: solver failed: {exc}", file=sys.stderr)
            return 1
        raise


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
