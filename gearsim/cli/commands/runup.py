"""``gearsim runup CASE --from 500rpm --to 8000rpm --duration 2s``: transient run-up / run-down
with DTE order tracks and a waterfall."""

from __future__ import annotations

import json
import os
import sys

from gearsim.case.loader import load_case
from gearsim.cli.commands.dte import add_model_options, model_options, quantity
from gearsim.cli.commands._grid import add_engine_options, axis_from_option, counts, run_points
from gearsim.errors import CaseError

CHECKPOINT = "runup.checkpoint.npz"


def add_parser(sub):
    p = sub.add_parser("runup", help="transient run-up or run-down with DTE order tracks",
                       description="Integrates the gear model while the input speed ramps "
                                   "linearly (mesh phase = integral of the speed); tracks the "
                                   "DTE mesh orders by synchronous resampling in the mesh angle "
                                   "and writes DIR/runup.nc, a waterfall and the order tracks. "
                                   "Ctrl-C keeps what is done; --resume continues.")
    p.add_argument("case", help="path to a TOML case file")
    p.add_argument("--from", dest="speed_from", required=True, metavar="S",
                   help="start speed, e.g. 500rpm")
    p.add_argument("--to", dest="speed_to", required=True, metavar="S",
                   help="end speed, e.g. 8000rpm (below --from: a run-down)")
    p.add_argument("--duration", required=True, metavar="T", help="ramp time, e.g. 2s")
    p.add_argument("--torque", default=None, metavar="T",
                   help="input torque, e.g. 100Nm (default: [operating] torque); a list or "
                        "range (50,100,150Nm or 50:150:3Nm) runs a batch of run-ups, one per "
                        "torque, through the sweep engine (--executor, checkpoints, --resume)")
    add_model_options(p, backends=("newmark", "cvode", "scipy"), default="newmark")
    add_engine_options(p, "batch of run-ups")
    p.add_argument("--orders", type=int, default=3, metavar="N", help="track mesh orders 1..N")
    p.add_argument("--block-periods", type=int, default=4, metavar="P",
                   help="base periods per analysis block (default 4)")
    p.add_argument("--max-order", type=float, default=6.0,
                   help="highest mesh order in the waterfall (default 6)")
    p.add_argument("--start", choices=("steady", "static"), default="steady",
                   help="initial state: steady state at --from (default) or static")
    p.add_argument("--out", default="runup", metavar="DIR",
                   help="folder for runup.nc, the plots and the checkpoint (default ./runup)")
    p.add_argument("--resume", action="store_true",
                   help="continue an interrupted run from DIR/" + CHECKPOINT)
    p.add_argument("--overwrite", action="store_true",
                   help="start again even if DIR holds an unfinished run")
    p.add_argument("--json", action="store_true", help="print the tracks as JSON")
    p.set_defaults(func=run)


def run(args) -> int:
    from gearsim.analyses.dte import RPM
    from gearsim.results.io import save_result
    from gearsim.analyses.runup import RunupInterrupted, run_runup
    case = load_case(args.case)
    f = quantity(args.speed_from, "speed", "--from")
    t = quantity(args.speed_to, "speed", "--to")
    d = quantity(args.duration, "time", "--duration")
    if args.torque is not None and ("," in args.torque or ":" in args.torque):
        return run_batch(args, case, f, t, d)
    torque = quantity(args.torque, "torque", "--torque", positive=False)
    for name, v in (("--orders", args.orders), ("--block-periods", args.block_periods)):
        if v < 1:
            raise CaseError(f"{name} = {v}: must be >= 1")
    if not args.max_order > 0:
        raise CaseError(f"--max-order = {args.max_order}: must be positive")
    kw = model_options(args)
    ck = os.path.join(args.out, CHECKPOINT)
    if os.path.exists(ck) and not (args.resume or args.overwrite):
        raise CaseError(f"{args.out} holds an unfinished run-up ({CHECKPOINT}): --resume "
                        "continues it, --overwrite starts again")
    if args.overwrite and os.path.exists(ck):
        os.remove(ck)
    os.makedirs(args.out, exist_ok=True)

    def write(result):
        files = {"result": save_result(result.to_dataset(), os.path.join(args.out, "runup.nc"))}
        if result.speed.size:
            files["waterfall_plot"] = result.plot_waterfall(os.path.join(args.out, "waterfall.png"),
                                                            args.max_order)
            files["tracks_plot"] = result.plot_tracks(os.path.join(args.out, "tracks.png"))
        return files

    try:
        result = run_runup(case, f, t, d, torque, backend=args.backend, orders=args.orders,
                           block_periods=args.block_periods, max_order=args.max_order,
                           steps_per_period=args.steps_per_period or 128, start=args.start,
                           checkpoint=ck, resume=args.resume, **kw)
    except RunupInterrupted as exc:
        r = exc.result
        files = write(r)
        at = f"{r.speed[-1] * RPM:.6g} rpm" if r.speed.size else "the start"
        print(f"gearsim runup: interrupted at {at} ({r.speed.size} of {r.n_blocks_total} "
              f"blocks); partial result {files['result']}; --resume continues from {ck}",
              file=sys.stderr)
        return 130
    files = write(result)
    if os.path.exists(ck):
        os.remove(ck)
    if args.json:
        out = result.to_dict()
        out["files"] = files
        print(json.dumps(out, indent=1))
        return 0
    kind = "run-up" if t > f else "run-down"
    print(f"{result.case_name}: {kind} {f * RPM:.6g} -> {t * RPM:.6g} rpm in {d:.4g} s, "
          f"{result.torque:.4g} N m, backend {result.backend}: {result.speed.size} blocks "
          f"of {result.block_periods} base periods ({result.wall_time:.3g} s)")
    for m in result.meshes:
        for o in result.orders:
            a = result.amplitude(m, int(o))
            i = int(a.argmax())
            print(f"  {m} order {int(o)}: peak {a[i] * 1e6:.4g} um at "
                  f"{result.speed[i] * RPM:.6g} rpm")
    for k, v in files.items():
        print(f"  {k}: {v}")
    return 0


def run_batch(args, case, f, t, d) -> int:
    """A batch of run-ups, one per torque, through :func:`gearsim.jobs.run_sweep`; the order
    tracks are resampled on a common speed grid (``track_speed``) in DIR/runup_batch.nc."""
    import numpy as np

    from gearsim.analyses.runup_grid import RunupPoint
    grid = axis_from_option("torque", args.torque, "--torque", "torque", "N*m", "N*m")
    if args.orders < 1:
        raise CaseError(f"--orders = {args.orders}: must be >= 1")
    kw = model_options(args)
    kw.update(backend=args.backend, block_periods=args.block_periods,
              steps_per_period=args.steps_per_period or 128, start=args.start)
    with open(args.case, encoding="utf-8") as fh:
        text = fh.read()
    point = RunupPoint(text, os.path.abspath(args.case), f, t, d, args.orders,
                       tuple(m.name for m in case.meshes), options=tuple(sorted(kw.items())))
    run = run_points("runup", point, grid, args, case, text, "runup_batch.nc")
    if run is None:
        return 130
    amp = run.dataset["track_amplitude"].values
    info = {**counts(run), "runups": int(amp.shape[0]),
            "peak_order1_um": [float(np.nanmax(a[0, :, 0]) * 1e6) for a in amp]}
    if args.json:
        print(json.dumps(info, indent=1))
    else:
        for T, pk in zip(grid.axes[0].values, info["peak_order1_um"]):
            print(f"  {T:.4g} N m: order-1 peak {pk:.4g} um")
        print(f"wrote {run.path} ({info['computed']} computed, {info['reused']} reused, "
              f"{info['failed']} failed)")
    return 0
