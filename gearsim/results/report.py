"""One self-contained HTML page about a case: modes, FRF, static TE, DTE sweep, Campbell diagram
and stability chart (``gearsim report CASE``).

Each section is a function ``(context) -> (html, figures)`` run in turn; a section that cannot
run for this case (no time-varying mesh, say) or fails says so in its place and the page is
still written. Figures are embedded as base64 PNG, so the page is one file.
"""

from __future__ import annotations

import base64
import html
import io
import os
import time
import traceback
from dataclasses import dataclass, field

import numpy as np

from gearsim import __version__


@dataclass
class ReportContext:
    """What the sections share: the case, its model, options and the results so far."""
    case_path: str
    case: object
    model: object
    quick: bool = False
    results: dict = field(default_factory=dict)


class SectionSkipped(Exception):
    """Raised by a section that does not apply to the case (the reason is shown)."""


def figure_png(fig) -> str:
    """A matplotlib figure as a base64 ``<img>`` tag (the figure is closed)."""
    import matplotlib.pyplot as plt
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    data = base64.b64encode(buf.getvalue()).decode("ascii")
    return f'<img alt="figure" src="data:image/png;base64,{data}">'


def file_png(path: str) -> str:
    with open(path, "rb") as fh:
        data = base64.b64encode(fh.read()).decode("ascii")
    return f'<img alt="figure" src="data:image/png;base64,{data}">'


def table_html(header, rows) -> str:
    head = "".join(f"<th>{html.escape(str(h))}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in r) + "</tr>"
                   for r in rows)
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


# ---------------------------------------------------------------------------- sections
def section_summary(ctx: ReportContext) -> str:
    from gearsim.cli.commands.check import summarise
    info = summarise(ctx.case)
    rows = [(g["name"], g["body"], g["dof"], f"{g['outer_radius_mm']:.4g}",
             f"{g['inner_radius_mm']:.4g}", f"{g['thickness_mm']:.4g}", g["holes"],
             f"{g['helix_angle_deg']:.4g}") for g in info["gears"]]
    meshes = [(m["name"], " → ".join(m["gears"]), f"{m['stiffness_N_per_m']:.4g}")
              for m in info["meshes"]]
    return (table_html(["gear", "body", "dof", "ro [mm]", "ri [mm]", "t [mm]", "holes",
                        "helix [deg]"], rows)
            + table_html(["mesh", "gears", "k Γ [N/m]"], meshes)
            + f"<p>{info['dof']} degrees of freedom.</p>")


def section_modes(ctx: ReportContext) -> str:
    import tempfile

    from gearsim.analyses.modal import run_modal
    from gearsim.results.plots import plot_mode_shapes
    result = run_modal(ctx.model, n_modes=20)
    ctx.results["modal"] = result
    ref = result.reference
    rows = []
    for k, (f, lab) in enumerate(zip(result.frequencies_hz, result.labels)):
        r = ref["values"][k] if ref else None
        e = ref["error_pct"][k] if ref else None
        rows.append((k + 1, f"{f:.1f}", lab, "" if r is None else f"{r:.0f}",
                     "" if e is None else f"{e:+.2f}"))
    note = (f"<p>Reference: {html.escape(ref['label'])}; rms {ref['rms_error_pct']:.2f} %, "
            f"max {ref['max_error_pct']:.2f} %.</p>" if ref else "")
    with tempfile.TemporaryDirectory() as tmp:
        png = plot_mode_shapes(ctx.model, result, os.path.join(tmp, "modes.png"))
        img = file_png(png)
    header = ["mode", "f [Hz]", "label", "paper [Hz]", "error %"]
    if not ref:
        header, rows = header[:3], [r[:3] for r in rows]
    return table_html(header, rows) + note + img


def section_frf(ctx: ReportContext) -> str:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from gearsim.analyses.frf import GearPoint, run_frf
    g = ctx.case.gears[0]
    r = 0.95 * g.blank.outer_radius
    point = GearPoint(g.name, r, 0.0, 0.0, "z")
    f_top = 1.3 * max(float(ctx.results["modal"].frequencies_hz.max()), 100.0) \
        if "modal" in ctx.results else 5000.0
    freqs = np.linspace(10.0, f_top, 400 if ctx.quick else 1500)
    res = run_frf(ctx.model, point, point, freqs, ctx.case.modal_damping_ratio or 0.02)
    fig, ax = plt.subplots(figsize=(7, 3.6))
    ax.semilogy(freqs, np.abs(res.accelerance))
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("|A| [(m/s²)/N]")
    ax.grid(True, which="both", alpha=0.3)
    ax.set_title(f"driving-point accelerance, {point.describe()}", fontsize=9)
    fig.tight_layout()
    return (f"<p>Transverse driving-point accelerance at {point.describe()} "
            f"(modal superposition, ζ = {res.damping_ratio:g}).</p>" + figure_png(fig))


def _time_varying(ctx) -> bool:
    return any(getattr(m, "model", "line") == "involute" or getattr(m, "contact_ratio", None)
               for m in ctx.case.meshes)


def section_static_te(ctx: ReportContext) -> str:
    if not _time_varying(ctx):
        raise SectionSkipped("the case's meshes are time-invariant lines (no teeth or contact "
                             "ratio given), so there is no transmission error over a mesh cycle")
    from gearsim.analyses.static_te import loaded_static_te
    torque = ctx.case.operating.torque or 100.0
    res = loaded_static_te(ctx.model, torque=torque, samples=32 if ctx.quick else 64)
    d = res.to_dict()
    ctx.results["ste"] = res
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 3.4))
    ax.plot(d["theta_deg"], d["ste_um"])
    ax.set_xlabel("mesh position θ* [deg]")
    ax.set_ylabel("STE [µm]")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    ratios = ", ".join(f"{k} {v:.4g}" for k, v in d["contact_ratios"].items())
    harm = ", ".join(f"{h:.3g}" for h in d["ste_harmonics_um"][:4])
    rows = [("contact ratios", ratios),
            ("STE peak-to-peak [µm]", f"{d['ste_peak_to_peak_um']:.4g}"),
            ("STE mesh-order harmonics 1–4 [µm]", harm),
            ("mean mesh stiffness [N/m]", f"{d['mesh_stiffness_mean_N_per_m']:.4g}"),
            ("stiffness fluctuation [%]", f"{d['mesh_stiffness_fluctuation_percent']:.3g}")]
    return (f"<p>Loaded static TE of mesh {html.escape(d['mesh'])} at {torque:g} N·m.</p>"
            + table_html(["quantity", "value"], rows) + figure_png(fig))


def section_dte(ctx: ReportContext) -> str:
    import tempfile

    from gearsim.analyses.dte import run_dte
    if not _time_varying(ctx):
        raise SectionSkipped("the meshes do not vary over a mesh cycle and carry no TE, so the "
                             "dynamic transmission error is constant")
    op = ctx.case.operating
    if op.speed is None or op.torque is None:
        raise SectionSkipped("the case has no [operating] speed and torque")
    zeta = ctx.case.modal_damping_ratio or 0.02
    res = run_dte(ctx.case, op.speed, op.torque, progress=False, damping=zeta,
                  max_frequency=20e3 if ctx.quick else None)
    ctx.results["dte"] = res
    rows = []
    for mesh in res.meshes:
        d = res.summary(mesh)
        amps = res.order_amplitudes(mesh, 3)
        rows.append((mesh, f"{1e6 * d['dte_rms']:.4g}", f"{1e6 * d['dte_peak_to_peak']:.4g}",
                     ", ".join(f"{1e6 * a:.3g}" for a in amps),
                     f"{d['dynamic_factor']:.3f}"))
    with tempfile.TemporaryDirectory() as tmp:
        imgs = (file_png(res.plot_trace(os.path.join(tmp, "t.png")))
                + file_png(res.plot_spectrum(os.path.join(tmp, "s.png"))))
    return (f"<p>Steady state at {op.speed * 60 / (2 * np.pi):.0f} rpm and {op.torque:g} N·m "
            f"with {100 * zeta:g} % modal damping ({res.backend}, {res.n_periods} periods to "
            f"steady state).</p>"
            + table_html(["mesh", "DTE rms [µm]", "DTE p-p [µm]", "orders 1–3 [µm]",
                          "dynamic factor"], rows) + imgs)


def section_dte_sweep(ctx: ReportContext) -> str:
    import tempfile

    from gearsim.analyses.hb_sweep.model import SweepSettings
    from gearsim.analyses.hb_sweep.output import plot_speed_sweep, summary
    from gearsim.analyses.hb_sweep.run import run_speed_sweep
    if not _time_varying(ctx):
        raise SectionSkipped("the meshes do not vary over a mesh cycle and carry no TE")
    lo, hi = _speed_range_rpm(ctx)
    zeta = ctx.case.modal_damping_ratio or 0.02
    rpm = 2 * np.pi / 60
    settings = SweepSettings(harmonics=10 if ctx.quick else 20, damping=zeta,
                             torque=ctx.case.operating.torque,
                             stability="hill" if not ctx.quick else "none")
    run = run_speed_sweep(ctx.case, settings, lo * rpm, hi * rpm,
                          points=120 if ctx.quick else 400, progress=False)
    ds = run.dataset
    with tempfile.TemporaryDirectory() as tmp:
        img = file_png(plot_speed_sweep(ds, os.path.join(tmp, "sweep.png")))
    info = summary(ds)
    peaks = [f"{m}: max RMS {d['max_rms_um']:.3g} µm at {d['max_rms_speed_rpm']:.0f} rpm"
             for m, d in info["meshes"].items()]
    return (f"<p>Steady-state DTE against speed by harmonic balance "
            f"({settings.harmonics} harmonics, {100 * zeta:g} % modal damping"
            f"{'' if ctx.quick else ', Hill stability'}), {lo:.0f}–{hi:.0f} rpm.</p>"
            + (f"<p>{html.escape('; '.join(peaks))}.</p>" if peaks else "") + img)


def _speed_range_rpm(ctx) -> tuple[float, float]:
    """A speed range whose mesh frequency sweeps past twice the strongest mesh mode (where the
    primary parametric region and the main DTE resonance sit)."""
    from gearsim.analyses.campbell import order_lines
    from gearsim.analyses.modal import run_modal
    modal = ctx.results.get("modal") or run_modal(ctx.model, n_modes=20)
    mesh_share = np.array([e["mesh_strain"] for e in modal.energy])
    f_mesh_mode = float(modal.frequencies_hz[int(np.argmax(mesh_share))])
    lines = [ln for ln in order_lines(ctx.model, (1,)) if ln.kind == "mesh"]
    if not lines or f_mesh_mode <= 0:
        raise SectionSkipped("no mesh with tooth counts, so no mesh frequency to sweep")
    top = 2.4 * f_mesh_mode / max(ln.hz_per_rpm for ln in lines)
    return 0.05 * top, top


def section_campbell(ctx: ReportContext) -> str:
    import tempfile

    from gearsim.analyses.campbell import campbell
    if not _time_varying(ctx):
        raise SectionSkipped("no tooth counts on the meshes, so no mesh or shaft orders")
    lo, hi = _speed_range_rpm(ctx)
    speeds = np.linspace(0.0, hi, 25 if ctx.quick else 61)
    diagram = campbell(ctx.model, speeds, n_modes=10 if ctx.quick else None)
    with tempfile.TemporaryDirectory() as tmp:
        img = file_png(diagram.plot(os.path.join(tmp, "campbell.png")))
    n = len(diagram.to_dict().get("crossings", []))
    return (f"<p>LTI natural frequencies against input speed with mesh- and shaft-order lines; "
            f"{n} crossings marked.</p>" + img)


def section_stability(ctx: ReportContext) -> str:
    import tempfile

    from gearsim.analyses.stability import parameter_axis, speed_axis, stability_chart
    if not _time_varying(ctx):
        raise SectionSkipped("the meshes do not vary over a mesh cycle, so nothing is "
                             "parametrically excited")
    lo, hi = _speed_range_rpm(ctx)
    n_speed, n_par = (21, 5) if ctx.quick else (61, 11)
    speed = speed_axis(f"{lo:.6g}:{hi:.6g}:{n_speed}rpm")
    par, fld = parameter_axis(ctx.case.raw, f"mesh.stiffness_variation=0:2:{n_par}")
    with tempfile.TemporaryDirectory() as tmp:
        chart = stability_chart(ctx.case_path, speed, par, fld, out=os.path.join(tmp, "s.nc"),
                                samples=16 if ctx.quick else 32,
                                progress=False)
        img = file_png(chart.plot(os.path.join(tmp, "stability.png")))
    rows = [(r.label, f"{r.speed_range[0]:.0f}–{r.speed_range[1]:.0f}",
             f"{r.parameter_range[0]:.3g}–{r.parameter_range[1]:.3g}", f"{r.max_multiplier:.4g}")
            for r in chart.regions]
    return (f"<p>Floquet stability over speed and the mesh-stiffness variation (1 = the case's "
            f"own); {len(chart.regions)} unstable regions.</p>"
            + (table_html(["region", "speed [rpm]", "variation", "max |μ|"], rows) if rows else "")
            + img)


SECTIONS = [
    ("Case", section_summary),
    ("Natural frequencies and mode shapes (LTI, eq. 45)", section_modes),
    ("Forced response (eqs. 46–47)", section_frf),
    ("Loaded static transmission error", section_static_te),
    ("Dynamic transmission error at the operating point", section_dte),
    ("DTE against speed (harmonic balance)", section_dte_sweep),
    ("Campbell diagram", section_campbell),
    ("Stability chart (parametric resonance)", section_stability),
]

CSS = """body{font-family:sans-serif;max-width:1100px;margin:2em auto;color:#222}
table{border-collapse:collapse;margin:0.6em 0;font-size:0.9em}
td,th{border:1px solid #ccc;padding:2px 8px;text-align:right}th{background:#eee}
img{max-width:100%}.skip{color:#777}.fail{color:#b00}h2{border-bottom:1px solid #ccc}"""


def build_report(case_path: str, out: str, quick: bool = False, sections=None,
                 verbose: bool = False) -> str:
    """Write the report page for ``case_path`` to ``out`` (an .html file) and return its path.
    ``verbose`` prints one line per section as it finishes."""
    from gearsim.case.loader import load_case
    from gearsim.assembly.lti import build_lti_model
    case = load_case(case_path)
    ctx = ReportContext(case_path, case, build_lti_model(case), quick)
    parts = []
    for title, fn in (sections or SECTIONS):
        t0 = time.perf_counter()
        try:
            body = fn(ctx)
            status = f'<p class="skip">{time.perf_counter() - t0:.1f} s</p>'
        except SectionSkipped as why:
            body, status = f'<p class="skip">Not shown: {html.escape(str(why))}</p>', ""
        except Exception as exc:  # a failed section must not lose the page
            last = traceback.format_exception_only(type(exc), exc)[-1].strip()
            body, status = f'<p class="fail">This section failed: {html.escape(last)}</p>', ""
        parts.append(f"<h2>{html.escape(title)}</h2>{body}{status}")
        if verbose:
            state = "done" if status else ("skipped" if 'class="skip"' in body else "failed")
            print(f"  {title}: {state} ({time.perf_counter() - t0:.1f} s)", flush=True)
    page = (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>gearsim report: "
            f"{html.escape(case.name)}</title><style>{CSS}</style></head><body>"
            f"<h1>{html.escape(case.name)}</h1><p>{html.escape(case.description or '')}</p>"
            f"<p>Case file: <code>{html.escape(os.path.abspath(case_path))}</code>; gearsim "
            f"{__version__}; {time.strftime('%Y-%m-%d %H:%M')}.</p>" + "".join(parts)
            + "</body></html>")
    os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    tmp = out + ".tmp"
    with open(tmp, "w", encoding="utf-8") as fh:
        fh.write(page)
    os.replace(tmp, out)
    return out
