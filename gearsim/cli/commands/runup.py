"""``gearsim runup CASE --from 500rpm --to 8000rpm --duration 2s``: transient run-up / run-down
with DTE order tracks and a waterfall (``gearsim.load(CASE).runup(...)``; a torque list runs
``Model.runup_batch``)."""

from __future__ import annotations

import json
import os
import sys

import numpy as np

from gearsim.cli.commands._grid import (add_engine_options, add_model_options,
                                        add_unrecorded_frame_terms, cli_names, counts, is_range,
                                        model_options, save_figure, unrecorded_frame_terms)

RPM = 60.0 / (2.0 * np.pi)


def add_parser(sub):
    p = sub.add_parser("runup", help="transient run-up or run-down with DTE order tracks",
                       description="Integrates the gear model while the input speed ramps "
                                   "linearly (mesh phase = integral of the speed); tracks the "
                                   "DTE mesh orders by synchronous resampling in the mesh angle "
                                   "and writes DIR/runup.nc, a waterfall and the order tracks. "
                                   "Every chunk is checkpointed in DIR/runup.nc.parts; Ctrl-C "
                                   "keeps what is done; --resume continues.")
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
                   help="folder for runup.nc (runup_batch.nc for a torque list), its checkpoint "
                        "and the plots (default ./runup)")
    p.add_argument("--resume", action="store_true",
                   help="continue an interrupted run from its checkpoint")
    p.add_argument("--overwrite", action="store_true",
                   help="start again even if DIR holds a run")
    add_unrecorded_frame_terms(p)
    p.add_argument("--json", action="store_true", help="print the tracks as JSON")
    p.set_defaults(func=run)


def runup_options(args) -> dict:
    """The keyword arguments of ``Model.runup`` / ``Model.runup_batch`` from the options."""
    return {**model_options(args), "orders": args.orders, "block_periods": args.block_periods,
            "start": args.start}


def run(args) -> int:
    import gearsim
    from gearsim.analyses.runup import RunupInterrupted
    if is_range(args.torque):
        return run_batch(args)
    os.makedirs(args.out, exist_ok=True)
    out = os.path.join(args.out, "runup.nc")

    def write(result):
        files = {"result": result.save(out)}
        if result.speed.size:
            files["waterfall_plot"] = save_figure(
                lambda ax: result.plot_waterfall(ax, max_order=args.max_order),
                os.path.join(args.out, "waterfall.png"), figsize=(7, 5))
            files["tracks_plot"] = save_figure(result.plot_tracks,
                                               os.path.join(args.out, "tracks.png"))
        return files

    try:
        with cli_names():
            result = gearsim.load(args.case).runup(
                args.speed_from, args.speed_to, args.duration, args.torque,
                max_order=args.max_order, out=out, resume=args.resume,
                overwrite=args.overwrite, **runup_options(args))
    except RunupInterrupted as exc:
        r = exc.result
        files = write(r)
        at = f"{r.speed[-1] * RPM:.6g} rpm" if r.speed.size else "the start"
        print(f"gearsim runup: interrupted at {at} ({r.speed.size} of {r.n_blocks_total} "
              f"blocks); partial result {files['result']}; --resume continues from its "
              f"checkpoint {out}.parts", file=sys.stderr)
        return 130
    files = write(result)
    if args.json:
        d = result.to_dict()
        d["files"] = files
        print(json.dumps(d, indent=1))
        return 0
    f, t = result.speed_from, result.speed_to
    kind = "run-up" if t > f else "run-down"
    print(f"{result.case_name}: {kind} {f * RPM:.6g} -> {t * RPM:.6g} rpm in "
          f"{result.duration:.4g} s, {result.torque:.4g} N m, backend {result.backend}: "
          f"{result.speed.size} blocks of {result.block_periods} base periods "
          f"({result.wall_time:.3g} s)")
    for m in result.meshes:
        for o in result.orders:
            a = result.amplitude(m, int(o))
            i = int(a.argmax())
            print(f"  {m} order {int(o)}: peak {a[i] * 1e6:.4g} um at "
                  f"{result.speed[i] * RPM:.6g} rpm")
    for k, v in files.items():
        print(f"  {k}: {v}")
    return 0


def run_batch(args) -> int:
    """A torque list: ``Model.runup_batch`` (one run-up per torque through the sweep engine;
    the order tracks on a common speed grid ``track_speed`` in DIR/runup_batch.nc)."""
    import gearsim
    from gearsim.jobs import SweepInterrupted
    os.makedirs(args.out, exist_ok=True)
    try:
        with cli_names():
            res = gearsim.load(args.case).runup_batch(
                args.speed_from, args.speed_to, args.duration, args.torque,
                out=os.path.join(args.out, "runup_batch.nc"), resume=args.resume,
                overwrite=args.overwrite, executor=args.executor, workers=args.workers,
                scheduler=args.scheduler, max_order=args.max_order,
                unrecorded_frame_terms=unrecorded_frame_terms(args), **runup_options(args))
    except SweepInterrupted:  # main() says it in the command's words (--resume), status 130
        raise
    amp = res.dataset["track_amplitude"].values
    info = {**counts(res), "runups": int(amp.shape[0]),
            "peak_order1_um": [float(np.nanmax(a[0, :, 0]) * 1e6) for a in amp]}
    if args.json:
        print(json.dumps(info, indent=1))
    else:
        for T, pk in zip(res.dataset["torque"].values, info["peak_order1_um"]):
            print(f"  {T:.4g} N m: order-1 peak {pk:.4g} um")
        print(f"wrote {res.path} ({info['computed']} computed, {info['reused']} reused, "
              f"{info['failed']} failed)")
    return 0
