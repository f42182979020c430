"""The ``gearsim`` command line.

Each subcommand lives in :mod:`gearsim.cli.commands` as a module with ``add_parser(sub)`` (which
sets ``func``); modules there are found automatically. This file only wires them up and turns
errors into one-line messages.

Library messages name Python arguments (``resume=True``, ``executor='dask'``, ``damping = ...``);
:func:`translate` turns them into the command's flags (``--resume``, ``--executor dask``,
``--damping ...``) for the terminal.
"""

from __future__ import annotations

import argparse
import importlib
import re
import sys

from gearsim.version import __version__
from gearsim.errors import CaseError
from gearsim.cli.outputs import check_outputs
from gearsim.safe_write import failure_reason

#: Preferred order in --help; any other module in gearsim/commands is added after these.
ORDER = ("check", "modal", "frf", "ste", "dte", "runup", "sweep", "stability", "campbell",
         "study", "plot", "report", "demo")


def _discover() -> tuple[str, ...]:
    import pkgutil

    import gearsim.cli.commands as pkg
    found = [m.name for m in pkgutil.iter_modules(pkg.__path__) if not m.name.startswith("_")]
    return tuple([c for c in ORDER if c in found] + sorted(c for c in found if c not in ORDER))


COMMANDS = _discover()

#: Arguments of the sweep engine, the same flag on every command that runs one.
ENGINE_FLAGS = {"resume": "--resume", "overwrite": "--overwrite", "out": "--out",
                "executor": "--executor", "workers": "--workers", "scheduler": "--scheduler"}

_VALUE = r"""(True|'[^']*'|"[^"]*"|[^\s,;:)]+)"""


def translate(message: str, flags: dict | None = None) -> str:
    """A library message in the CLI's words: ``name=True`` -> ``--flag``, ``name='v'`` /
    ``name=v`` -> ``--flag v``, and a line starting with ``name = `` or ``name `` -> ``--flag``.

    Parameters
    ----------
    message : str
    flags : dict, optional
        ``{argument name: flag}``; default :data:`ENGINE_FLAGS` (a command's parser adds its own
        options, see :func:`command_flags`).
    """
    flags = dict(ENGINE_FLAGS if flags is None else flags)
    if not flags:
        return message
    names = "|".join(sorted(map(re.escape, flags), key=len, reverse=True))
    keyed = re.compile(rf"(?<![\w.\[\]-])({names})={_VALUE}")
    leading = re.compile(rf"^(\s*)({names})(\s=\s|\s)")

    def keyed_sub(m):
        flag, value = flags[m.group(1)], m.group(2)
        if value == "True":
            return flag
        if value[:1] in "'\"" and value[-1:] == value[:1]:
            value = value[1:-1]
        return f"{flag} {value}"

    lines = []
    for line in message.split("\n"):
        line = leading.sub(lambda m: f"{m.group(1)}{flags[m.group(2)]}{m.group(3)}", line)
        lines.append(keyed.sub(keyed_sub, line))
    return "\n".join(lines)


def command_flags(parser: argparse.ArgumentParser) -> dict:
    """``{argument name: flag}`` for a (sub)command parser: each option's ``dest`` and its long
    name with ``_`` for ``-`` (``n_modes`` and ``modes`` -> ``--modes``), plus
    :data:`ENGINE_FLAGS`."""
    out = dict(ENGINE_FLAGS)
    for action in parser._actions:
        longs = [o for o in action.option_strings if o.startswith("--")]
        if not longs or longs[0] in ("--help", "--version"):
            continue
        out[action.dest] = longs[0]
        out.setdefault(f"n_{action.dest}", longs[0])     # modal(n_modes=) is --modes
        out[longs[0][2:].replace("-", "_")] = longs[0]
    return out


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


_NEGATIVE = re.compile(r"^-\.?\d")


def join_negative_values(parser: argparse.ArgumentParser, argv: list[str]) -> list[str]:
    """``--torque -150Nm`` as ``--torque=-150Nm``: argparse takes a token starting with ``-``
    for an option unless it is a plain number, so a negative quantity after an option that
    takes a value is joined to it (options of the command named in ``argv``)."""
    argv = list(argv)
    if not argv:
        return argv
    sub = None
    for tok in argv:
        if not tok.startswith("-"):
            sub = _subparser(parser, tok)
            break
    takes_value = set()
    for p in (parser, sub) if sub is not None else (parser,):
        for action in p._actions:
            if action.nargs != 0:
                takes_value.update(o for o in action.option_strings if o.startswith("-"))
    out, i = [], 0
    while i < len(argv):
        tok = argv[i]
        if (tok in takes_value and i + 1 < len(argv) and _NEGATIVE.match(argv[i + 1])):
            out.append(f"{tok}={argv[i + 1]}")
            i += 2
            continue
        out.append(tok)
        i += 1
    return out


def _format_warning(command: str):
    """Each warning (e.g. :class:`gearsim.errors.GearsimWarning`) as one line on stderr."""
    def fmt(message, category, filename, lineno, line=None):
        text = " ".join(str(message).split())
        return f"gearsim {command}: warning: {text}\n"
    return fmt


def main(argv: list[str] | None = None) -> int:
    import warnings
    parser = build_parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parser.parse_args(join_negative_values(parser, argv))
    before = warnings.formatwarning
    warnings.formatwarning = _format_warning(args.command)
    try:
        return _run(parser, args)
    finally:                           # restored (main() may run in-process)
        warnings.formatwarning = before


def _run(parser, args) -> int:
    try:
        check_outputs(args)
        return int(args.func(args) or 0)
    except CaseError as exc:
        flags = command_flags(_subparser(parser, args.command))
        for line in translate(str(exc), flags).splitlines():
            print(f"gearsim {args.command}: {line.strip()}" if line.strip() else "", file=sys.stderr)
        return 2
    except BrokenPipeError:  # e.g. piped into head
        return 0
    except KeyboardInterrupt as exc:  # a sweep's SweepInterrupted says what is stored
        text = translate(str(exc)) if str(exc) else "interrupted"
        print(f"gearsim {args.command}: {text}", file=sys.stderr)
        return 130
    except (MemoryError, RecursionError) as exc:   # the size checks should prevent these
        print(f"gearsim {args.command}: out of {'memory' if isinstance(exc, MemoryError) else 'stack'}"
              f" ({type(exc).__name__}); lower the size arguments (harmonics, modes, "
              f"points ...)", file=sys.stderr)
        return 1
    except OSError as exc:  # a file that cannot be written or read: one line, not a traceback
        name = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
        why = failure_reason(exc)
        print(f"gearsim {args.command}: {name}{why}", file=sys.stderr)
        return 1
    except Exception as exc:  # solver failures etc.: one line, not a traceback
        from solvers.errors import SolverError
        if isinstance(exc, SolverError):
            print(f"gearsim {args.command}: solver failed: {exc}", file=sys.stderr)
            return 1
        raise


def _subparser(parser: argparse.ArgumentParser, command: str) -> argparse.ArgumentParser:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction) and command in action.choices:
            return action.choices[command]
    return parser


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
