"""``gearsim check CASE``: validate a case and summarise it (``gearsim.load(case).check()``)."""

from __future__ import annotations

import json

import gearsim


def add_parser(sub):
    p = sub.add_parser("check", help="validate a case file and summarise it",
                       description="Validate a case file (every problem on its own line, with "
                                   "its field path) and print its gears, shafts, meshes and "
                                   "degrees of freedom.")
    p.add_argument("case", help="path to a TOML case file")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=run)


def run(args) -> int:
    result = gearsim.load(args.case).check()
    if args.json:
        print(json.dumps(result.to_dict(), indent=2))
        return 0
    print(f"{args.case}: OK — {result.info['name']}")
    for line in result.lines():
        print(f"  {line}")
    return 0
