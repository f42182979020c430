"""``gearsim demo``: the main job on a shipped case, with its pictures, in under a minute."""

from __future__ import annotations

import os
import time

from gearsim.errors import CaseError

DEMO_CASE = os.path.join("cases", "spur_pair_involute.toml")


def add_parser(sub):
    p = sub.add_parser("demo", help="run the main job on a shipped case and write its pictures",
                       description="Modes, forced response, static and dynamic transmission "
                                   "error of the shipped involute spur pair (or --case), as one "
                                   "HTML page with its pictures. Takes under a minute.")
    p.add_argument("--case", default=None, help=f"case file (default: {DEMO_CASE})")
    p.add_argument("--out", default="gearsim-demo", metavar="DIR", help="output folder")
    p.set_defaults(func=run)


def find_demo_case() -> str:
    checkout = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..", ".."))
    for root in (os.getcwd(), checkout):
        path = os.path.join(root, DEMO_CASE)
        if os.path.isfile(path):
            return path
    raise CaseError(f"the demo case {DEMO_CASE} was not found (run from the gearsim checkout, "
                    f"or give --case)")


def run(args) -> int:
    import gearsim
    case = args.case or find_demo_case()
    os.makedirs(args.out, exist_ok=True)
    t0 = time.perf_counter()
    path = gearsim.load(case).report(os.path.join(args.out, "report.html"), quick=True,
                                     verbose=True)
    print(f"demo finished in {time.perf_counter() - t0:.1f} s: open {path}")
    return 0
