"""``gearsim report CASE``: one HTML page with the modal table, an FRF, the static TE, the DTE
sweep, the Campbell diagram and the stability chart."""

from __future__ import annotations

import os


def add_parser(sub):
    p = sub.add_parser("report", help="write a one-page HTML report of a case",
                       description="One self-contained HTML page: case summary, modes and mode "
                                   "shapes, an FRF, loaded static TE, DTE speed sweep, Campbell "
                                   "diagram and stability chart (sections that do not apply to "
                                   "the case say why).")
    p.add_argument("case")
    p.add_argument("--out", default=None, metavar="FILE.html",
                   help="output file (default: report_<case>.html)")
    p.add_argument("--quick", action="store_true", help="coarser sweeps (for a first look)")
    p.set_defaults(func=run)


def run(args) -> int:
    import gearsim
    out = args.out or f"report_{os.path.splitext(os.path.basename(args.case))[0]}.html"
    path = gearsim.load(args.case).report(out, quick=args.quick)
    print(f"wrote {path}")
    return 0
