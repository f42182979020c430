"""What ``gearsim dte`` and ``gearsim runup`` share: the engine options of their point-wise
sweeps (``dte --speed A:B:N``, ``runup --torque A,B``), the model options, and the translation of
the library's argument names into this command line's flags in messages. (Not a subcommand:
the leading underscore keeps it out of the CLI's discovery.)"""

from __future__ import annotations

import contextlib
import re

from gearsim.errors import CaseError

#: Library argument names -> the flags of ``gearsim dte`` / ``gearsim runup``.
FLAGS = {"speed_from": "--from", "speed_to": "--to", "duration": "--duration",
         "speed": "--speed", "torques": "--torque", "torque": "--torque",
         "damping": "--damping", "max_frequency": "--max-frequency", "max_step": "--max-step",
         "steps_per_period": "--steps-per-period", "max_periods": "--max-periods",
         "harmonics": "--harmonics", "samples": "--samples", "rtol": "--rtol", "tol": "--tol",
         "orders": "--orders", "block_periods": "--block-periods", "max_order": "--max-order",
         "backend": "--backend"}
_SNAKE = ("max_frequency", "max_step", "steps_per_period", "max_periods", "block_periods",
          "max_order")


def add_engine_options(p, what: str) -> None:
    """``--executor/--workers/--scheduler`` for a point-wise sweep of ``what``."""
    p.add_argument("--executor", choices=("serial", "local", "dask"), default="local",
                   help=f"{what}: where the points run (default: local processes)")
    p.add_argument("--workers", type=int, default=None, help=f"{what}: local/dask workers")
    p.add_argument("--scheduler", default=None, metavar="ADDR",
                   help=f"{what}: Dask scheduler address, e.g. tcp://host:8786")


def add_model_options(p, backends=("auto", "cvode", "scipy", "newmark"), default="auto"):
    """Options shared by ``gearsim dte`` and ``gearsim runup``."""
    p.add_argument("--backend", choices=backends, default=default,
                   help=f"time integrator (default {default})")
    p.add_argument("--nonlinear", action="store_true",
                   help="NLTV: contact springs with backlash (contact loss, back contact)")
    p.add_argument("--rotation-terms", action="store_true",
                   help="rotating flexible bodies (pseudo-forces, eq. 16)")
    p.add_argument("--damping", type=float, default=None, metavar="ZETA",
                   help="modal damping ratio on every elastic mode, replacing [damping] "
                        "modal_ratio (e.g. 0.05)")
    p.add_argument("--max-frequency", default=None, metavar="F",
                   help="keep only the modes below F (e.g. 20kHz): faster, see docs/dte.md")
    p.add_argument("--samples", type=int, default=None, metavar="N",
                   help="samples of K and F per mesh cycle (dte default: chosen from the "
                        "retained modes and the stiffness steps, printed; runup default 32)")
    p.add_argument("--rtol", type=float, default=None,
                   help="cvode/scipy tolerance (default 1e-8 for dte, 1e-7 for runup)")
    p.add_argument("--max-step", default=None, metavar="DT",
                   help="largest integrator step, e.g. 2us (cvode/scipy)")
    p.add_argument("--steps-per-period", type=int, default=None, metavar="N",
                   help="newmark steps per base period (default 512 for dte, 128 for runup)")


def model_options(args) -> dict:
    """Keyword arguments of ``Model.dte`` / ``Model.runup`` from the shared options (as
    given: the library reads the quantities)."""
    kw = {"damping": args.damping, "nonlinear": args.nonlinear,
          "rotation_terms": args.rotation_terms, "backend": args.backend,
          "max_frequency": args.max_frequency,
          "max_step": args.max_step, "steps_per_period": args.steps_per_period}
    if args.samples is not None:
        kw["samples"] = args.samples
    if args.rtol is not None:
        kw["rtol"] = args.rtol
    return kw


def add_unrecorded_frame_terms(p) -> None:
    """``--unrecorded-frame-terms [on|off]``: resuming a store written before sweeps recorded
    the carrier-frame terms (planetary sets), how its points were computed (alone: on)."""
    p.add_argument("--unrecorded-frame-terms", nargs="?", const="on", default=None,
                   type=_on_off_text, metavar="on|off",
                   help="with --resume: a store written before sweeps recorded the carrier-frame "
                        "terms (planetary sets) was computed with them on (or off); it is "
                        "refused without this")


def _on_off_text(text: str) -> str:
    import argparse
    t = str(text).lower()
    if t in ("on", "true", "yes"):
        return "on"
    if t in ("off", "false", "no"):
        return "off"
    raise argparse.ArgumentTypeError(f"{text!r}: on or off")


def unrecorded_frame_terms(args):
    """The ``unrecorded_frame_terms`` argument from ``--unrecorded-frame-terms``."""
    v = getattr(args, "unrecorded_frame_terms", None)
    return None if v is None else v == "on"


def is_range(text) -> bool:
    """Whether an option's text is a range or list (``A:B:N``, ``A,B``)."""
    return text is not None and (":" in text or "," in text)


def flags(message: str) -> str:
    """A library message with its argument names as this command line's flags."""
    for name, flag in FLAGS.items():
        message = re.sub(rf"^{name}(?=[ :=])", flag, message)
    message = message.replace("resume=True", "--resume").replace("overwrite=True", "--overwrite")
    message = re.sub(r"^(resume|overwrite)(?=[ :])", r"--\1", message)
    message = message.replace("give damping", "give --damping")
    message = re.sub(r"backend='(\w+)'", r"--backend \1", message)
    for name in _SNAKE:
        message = re.sub(rf"\b{name}\b", FLAGS[name], message)
    return message


@contextlib.contextmanager
def cli_names():
    """Re-raise :class:`CaseError` and solver failures with the flags of this command line."""
    from gearsim.analyses.dte import DTEFailed
    try:
        yield
    except CaseError as exc:
        raise CaseError([flags(p) for p in exc.problems], exc.source) from None
    except DTEFailed as exc:
        raise DTEFailed(flags(str(exc)), exc.trajectory) from None


def counts(res) -> dict:
    """What a point-wise sweep did (for ``--json``)."""
    return {"result": res.path, "computed": len(res.computed), "reused": res.reused,
            "failed": res.n_failed}


def save_figure(draw, path: str, figsize=(7, 4.5), ncols: int = 1) -> str:
    """Draw with ``draw(axes...)`` on a new figure (no pyplot, no backend switch) and write
    it to ``path``."""
    from matplotlib.figure import Figure
    fig = Figure(figsize=figsize)
    axes = fig.subplots(1, ncols, squeeze=False)[0]
    draw(*axes)
    fig.tight_layout()
    from gearsim.cli.commands._figure import write_figure
    write_figure(fig, path, dpi=110)
    return path
