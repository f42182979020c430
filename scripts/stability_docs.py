"""Regenerate the figures and the agreement table of docs/stability.md: the stability chart and
the Campbell diagrams of the paper's assembly III with its time-varying line mesh
(cases/paper/assembly_III_ltv.toml), and first-order perturbation against Floquet.

Run: ``.venv/bin/python scripts/stability_docs.py`` (a few minutes on two cores; ``--quick``
for a coarse check). Writes docs/img/stability_assembly_III.png,
docs/img/campbell_assembly_III.png, docs/img/campbell_assembly_III_rotation.png and the table
between the ``<!-- agreement -->`` markers of docs/stability.md. The chart's result file and
checkpoints go to ``--work`` (default a temporary folder; give one to resume an interrupted run).

Choices (stated in the document): assembly III as given (no damping in the paper's case) plus
``[damping] modal_ratio = 0.01`` for the chart, so that the regions open at distinct variation
levels; 16 modes (up to the (0,2) pair of gear 2, 1753 Hz); 16 stiffness samples per mesh
cycle; the rotation-terms Campbell diagram uses ``n_circumferential = 9`` (complete cos/sin
pairs: the paper's 8 ends with sin 4b alone).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import sys
import tempfile

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

import gearsim  # noqa: E402
from gearsim.analyses.perturbation import first_order_regions  # noqa: E402
from gearsim.analyses.stability import VARIATION, reduced_model  # noqa: E402
from solvers.floquet import floquet_ltv  # noqa: E402

CASE = os.path.join(ROOT, "cases", "paper", "assembly_III_ltv.toml")
IMG = os.path.join(ROOT, "docs", "img")
DOC = os.path.join(ROOT, "docs", "stability.md")
MODES = 16
SAMPLES = 16
ZETA = 0.01
RPM = 2 * math.pi / 60.0      # rad/s per rpm


def save(draw, path: str, size=(8.0, 4.8)) -> str:
    """Draw with ``draw(ax)`` on a new figure (no pyplot) and write it."""
    from matplotlib.figure import Figure
    fig = Figure(figsize=size)
    draw(fig.add_subplot())
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    return path


def chart(work: str, quick: bool, workers: int):
    model = gearsim.load(CASE)
    ch = model.stability("600:4500:27 rpm" if quick else "600:4500:79 rpm",
                         {VARIATION: f"0:1.5:{4 if quick else 16}"}, damping=ZETA,
                         modes=MODES, samples=SAMPLES, executor="local", workers=workers,
                         out=os.path.join(work, "chart.nc"), resume=True)
    title = (f"Assembly III, LTV mesh (50/44 teeth, contact ratio 1.6), modal damping "
             f"{ZETA:g}, {MODES} modes\nunstable: log10 max|mu|; dashed: first order")
    png = save(lambda ax: ch.plot_chart(ax=ax, title=title),
               os.path.join(IMG, "stability_assembly_III.png"))
    return ch, png


def _edge(unstable, a, b, iters):
    ua = unstable(a)
    for _ in range(iters):
        m = 0.5 * (a + b)
        if unstable(m) == ua:
            a = m
        else:
            b = m
    return 0.5 * (a + b)


def agreement(work: str, quick: bool) -> list:
    """First order against Floquet edges (bisection on max|mu| > 1 + 1e-9) for the strongest
    isolated conditions of the undamped case, and damped rows (modal damping ZETA)."""
    model = gearsim.load(CASE)
    proj, omega_per = reduced_model(model, MODES, samples=SAMPLES)
    dproj = reduced_model(model.with_damping(ZETA), MODES, samples=SAMPLES)[0]
    rpm = 2 * math.pi / omega_per / (2 * math.pi / 60.0)   # rpm per Hz of mesh frequency
    undamped = dataclasses.replace(proj, C=np.zeros_like(proj.C))
    est = first_order_regions(undamped, orders=(1, 2, 3, 4))
    strong = sorted([e for e in est if e.order == 1], key=lambda e: -e.undamped_relative_width())
    picked = []
    for e in strong:      # isolated: no other condition (orders 1..4) near at s = 0.3
        w = e.half_width_hz(0.3)
        if all(abs(o.centre_hz - e.centre_hz) > 3.0 * (w + o.half_width_hz(0.3))
               for o in est if o is not e):
            picked.append(e)
        if len(picked) == (2 if quick else 5):
            break
    rows = []
    iters = 12 if quick else 22
    dest = {e.name: e for e in first_order_regions(dproj, orders=(1,))}
    cases = [(undamped, e, s, False) for e in picked for s in (0.1, 0.3)]
    cases += [(dproj, dest[e.name], 1.0, True) for e in picked[:3]
              if dest[e.name].threshold < 0.8]
    for pr, e, s, damped in cases:
        b = e.boundaries_hz(s)
        if b is None:
            continue
        w = b[1] - b[0]

        def unstable(f, pr=pr, s=s):
            return floquet_ltv(pr.system(2 * math.pi * f, s)).max_abs > 1 + 1e-9
        if not unstable(e.centre_hz):
            continue
        lo = _edge(unstable, b[0] - 0.75 * w, e.centre_hz, iters)
        hi = _edge(unstable, e.centre_hz, b[1] + 0.75 * w, iters)
        rows.append({"condition": e.name, "modes": list(e.mode_numbers), "s": s,
                     "damping": f"modal {ZETA:g}" if damped else "none",
                     "first_order_rpm": [b[0] * rpm, b[1] * rpm],
                     "floquet_rpm": [lo * rpm, hi * rpm],
                     "width_error_pct": 100 * ((b[1] - b[0]) - (hi - lo)) / (hi - lo),
                     "threshold": e.threshold})
        print(f"  {e.name:>12} s = {s:<4} {rows[-1]['damping']:<11} first order "
              f"{b[0] * rpm:8.1f}..{b[1] * rpm:8.1f} rpm, Floquet {lo * rpm:8.1f}..{hi * rpm:8.1f}"
              f" rpm, width error {rows[-1]['width_error_pct']:+.2f} %", flush=True)
    return rows


def table(rows, labels) -> str:
    head = ("| condition | modes | s | damping | first order [rpm] | Floquet [rpm] | "
            "width error |\n|---|---|---|---|---|---|---|\n")
    body = ""
    for r in rows:
        m = " + ".join(f"{k} ({labels.get(k, '')})" for k in sorted(set(r["modes"])))
        body += (f"| {r['condition']} | {m} | {r['s']:g} | {r['damping']} | "
                 f"{r['first_order_rpm'][0]:.1f} .. {r['first_order_rpm'][1]:.1f} | "
                 f"{r['floquet_rpm'][0]:.1f} .. {r['floquet_rpm'][1]:.1f} | "
                 f"{r['width_error_pct']:+.2f} % |\n")
    return head + body


def regions_table(ch) -> str:
    head = ("| region | speed [rpm] | s | max abs mu | label | also covers |\n"
            "|---|---|---|---|---|---|\n")
    return head + "".join(
        f"| {r.id} | {r.speed_range[0] / RPM:.0f} .. {r.speed_range[1] / RPM:.0f} | "
        f"{r.parameter_range[0]:.2f} .. {r.parameter_range[1]:.2f} | {r.max_multiplier:.4f} | "
        f"{r.label} | {', '.join(c for c in r.conditions if c != r.condition)} |\n"
        for r in ch.regions)


def splice(doc: str, marker: str, text: str) -> str:
    a, b = f"<!-- {marker} -->", f"<!-- /{marker} -->"
    if a not in doc or b not in doc:
        return doc
    i, j = doc.index(a) + len(a), doc.index(b)
    return doc[:i] + "\n" + text + doc[j:]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="coarse grids (a check, not the docs)")
    ap.add_argument("--work", default=None, help="folder for the chart result (resumable)")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args(argv)
    os.makedirs(IMG, exist_ok=True)
    work = args.work or tempfile.mkdtemp(prefix="gearsim-stability-docs-")
    os.makedirs(work, exist_ok=True)
    print(f"work folder: {work}", flush=True)
    model = gearsim.load(CASE)
    print("Campbell diagrams ...", flush=True)
    sp = "0:10000:51 rpm" if args.quick else "0:10000:101 rpm"
    d = model.campbell(sp, orders=(1, 2, 3))
    save(lambda ax: d.plot(ax=ax, f_max=6000.0,
                           title="Assembly III: Campbell diagram, LTI modes\nmesh orders 1-3 "
                                 "dashed, shaft orders dotted, o: crossings"),
         os.path.join(IMG, "campbell_assembly_III.png"), (8.0, 5.2))
    n9 = model.with_changes({f"gears[{g}].body.n_circumferential": 9 for g in (0, 1)})
    dr = n9.campbell(sp, orders=(1, 2, 3), rotation_terms=True)
    save(lambda ax: dr.plot(ax=ax, f_max=6000.0,
                            title="Assembly III (n_circumferential 9): Campbell diagram with "
                                  "rotation terms\n(turning plates seen from the stationary "
                                  "mesh), o: crossings"),
         os.path.join(IMG, "campbell_assembly_III_rotation.png"), (8.0, 5.2))
    print("stability chart ...", flush=True)
    ch, png = chart(work, args.quick, args.workers)
    print(f"  {png}: {len(ch.regions)} regions", flush=True)
    print("first order against Floquet ...", flush=True)
    rows = agreement(work, args.quick)
    with open(os.path.join(work, "agreement.json"), "w") as fh:
        json.dump({"rows": rows, "regions": [r.to_dict() for r in ch.regions],
                   "campbell_crossings": len(d.crossings),
                   "campbell_rotation_min_mac": float(dr.mac_min.min())}, fh, indent=1)
    if not args.quick and os.path.exists(DOC):
        doc = open(DOC).read()
        doc = splice(doc, "agreement", table(rows, ch.mode_labels))
        doc = splice(doc, "regions", regions_table(ch))
        with open(DOC, "w") as fh:
            fh.write(doc)
        print(f"updated {DOC}")
    for name in ("stability_assembly_III.png", "campbell_assembly_III.png",
                 "campbell_assembly_III_rotation.png"):
        size = os.path.getsize(os.path.join(IMG, name))
        print(f"  docs/img/{name}: {size / 1024:.0f} kB" + ("  (over 300 kB!)" if size > 3e5 else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
