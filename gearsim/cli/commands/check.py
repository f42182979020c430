"""``gearsim check CASE``: validate a case and summarise it."""

from __future__ import annotations

import json

from gearsim.case.loader import load_case
from gearsim.case.units import format_si


def add_parser(sub):
    p = sub.add_parser("check", help="validate a case file and summarise it",
                       description="Validate a case file (every problem on its own line, with "
                                   "its field path) and print its gears, shafts, meshes and "
                                   "degrees of freedom.")
    p.add_argument("case", help="path to a TOML case file")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=run)


def summarise(case) -> dict:
    from gearsim.assembly.lti import build_lti_model
    model = build_lti_model(case)
    gears = []
    for g, b, c in zip(case.gears, model.bodies, model.centres):
        gears.append({"name": g.name, "body": g.body.model, "dof": b.n_dof,
                      "outer_radius_mm": g.blank.outer_radius * 1e3,
                      "inner_radius_mm": g.blank.inner_radius * 1e3,
                      "thickness_mm": g.blank.thickness * 1e3, "holes": len(g.blank.holes),
                      "helix_angle_deg": g.helix_angle * 57.29577951308232,
                      "centre_mm": [float(x) * 1e3 for x in c]})
    meshes = [{"name": m.name, "gears": list(m.gears), "stiffness_N_per_m":
               m.stiffness_per_length * m.contact_length} for m in case.meshes]
    shafts = [{"name": s.name, "gears": list(s.gears), "support": s.support} for s in case.shafts]
    return {"name": case.name, "gears": gears, "shafts": shafts, "meshes": meshes,
            "dof": model.n_dof}


def run(args) -> int:
    case = load_case(args.case)
    info = summarise(case)
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    print(f"{args.case}: OK — {case.name}")
    for g in info["gears"]:
        print(f"  gear {g['name']}: {g['body']} body, {g['dof']} dof, ro {g['outer_radius_mm']:.4g} mm, "
              f"ri {g['inner_radius_mm']:.4g} mm, t {g['thickness_mm']:.4g} mm, "
              f"{g['holes']} holes, helix {g['helix_angle_deg']:.4g} deg")
    for s in info["shafts"]:
        print(f"  shaft {s['name']}: {s['support']}, carries {', '.join(s['gears'])}")
    for m in info["meshes"]:
        print(f"  mesh {m['name']}: {m['gears'][0]} -> {m['gears'][1]}, "
              f"k = {m['stiffness_N_per_m']:.4g} N/m")
    op = case.operating
    if op.speed is not None:
        print(f"  operating point: {format_si(op.speed, 'speed')}"
              + (f", {op.torque:.4g} N m" if op.torque is not None else ""))
    print(f"  degrees of freedom: {info['dof']}")
    return 0
