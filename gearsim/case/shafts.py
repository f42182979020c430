"""``[[shafts]]``: direct hub stiffnesses, or a shaft's geometry and bearings."""

from __future__ import annotations

from gearsim.case.reader import Section, material_ref, show
from gearsim.case.spec import Bearing, ShaftSpec
from gearsim.case.units import format_si

SUPPORTS = ("direct", "cantilever", "simply_supported", "clamped_clamped", "custom")


def _stiffness_or_keyword(sec: Section, key: str, kind: str, default):
    return sec.quantity(key, kind, required=False, default=default, nonnegative=True,
                        allow=("rigid", "free"))


def read_shaft(sec: Section, index: int, gears: dict, materials: dict) -> ShaftSpec | None:
    n0 = len(sec.problems)
    name = sec.string("name", required=False, default=f"shaft{index + 1}")
    names = sec.names("gears")
    for g in names:
        if g not in gears:
            sec.problem(f"{sec.where('gears')} names {show(g)}, which is not a gear; gears: "
                        f"{', '.join(gears) or 'none'}")
    if not 1 <= len(names) <= 2:
        sec.problem(f"{sec.where('gears')} = {show(names)} must name one gear, or two for a "
                    f"compound shaft")
    support = sec.string("support", required=False, default="direct", choices=SUPPORTS)
    direct = None
    length = diameter = material = None
    inner_d = 0.0
    bearings: list[Bearing] = []
    positions: list[float] = []
    if support == "direct":
        if len(names) != 1:
            sec.problem(f"{sec.where('support')} = direct takes one gear; a compound shaft needs "
                        f"its geometry (support = simply_supported, ...)")
        direct = {}
        for key, kind in (("lateral_stiffness", "stiffness"), ("tilt_stiffness", "rotational_stiffness"),
                          ("axial_stiffness", "stiffness"),
                          ("torsional_stiffness", "rotational_stiffness")):
            val = sec.quantity(key, kind, required=key != "torsional_stiffness", default=0.0,
                               nonnegative=True, allow=("free", "rigid"))
            direct[key] = 0.0 if val == "free" else val
        positions = [0.0]
    else:
        length = sec.quantity("length", "length", positive=True)
        diameter = sec.quantity("diameter", "length", positive=True)
        inner_d = sec.quantity("inner_diameter", "length", required=False, default=0.0,
                               nonnegative=True)
        if diameter is not None and inner_d is not None and inner_d >= diameter:
            sec.problem(f"{sec.where('inner_diameter')} = {show(sec.data.get('inner_diameter'))} "
                        f"must be smaller than diameter")
        material = material_ref(sec, "material", materials)
        raw_pos = sec.list_of("positions", required=support not in ("cantilever",))
        if raw_pos is None and support == "cantilever":
            positions = [length] if length is not None else []
        else:
            positions = []
            for i, v in enumerate(raw_pos or []):
                sub = Section({"p": v}, f"{sec.where('positions')}[{i}]", sec.problems)
                p = sub.quantity("p", "length", nonnegative=True)
                if p is not None:
                    if length is not None and p > length * (1 + 1e-12):
                        sec.problem(f"{sec.where('positions')}[{i}] = {show(v)} must lie on the "
                                    f"shaft (0 .. {format_si(length, 'length')})")
                    positions.append(p)
        if len(positions) != len(names) and not len(sec.problems) > n0:
            sec.problem(f"{sec.where('positions')} has {len(positions)} entries for "
                        f"{len(names)} gear(s)")
        bearings = _read_bearings(sec, support, length)
    torsion = sec.string("torsion", required=False, default="free", choices=("free", "fixed"))
    sec.finish()
    if len(sec.problems) > n0:
        return None
    if support != "direct" and torsion == "fixed" and bearings:
        b0 = bearings[0]
        bearings[0] = Bearing(b0.position, b0.radial, b0.tilt, b0.axial, "rigid")
    for b in bearings:
        for p in positions:
            if abs(b.position - p) < 1e-9 and "rigid" in (b.radial, b.tilt, b.axial, b.torsional):
                sec.problem(f"{sec.path}: a gear at {format_si(p, 'length')} sits on a rigid "
                            f"bearing; move it or give the bearing a finite stiffness")
                return None
    return ShaftSpec(name, tuple(names), tuple(positions), direct, length, diameter, inner_d,
                     material, tuple(bearings), support)


def _read_bearings(sec: Section, support: str, length: float | None) -> list[Bearing]:
    """Bearings of a geometric shaft: presets, optionally elastic (``bearing_stiffness``)."""
    elastic = sec.table("bearing_stiffness")
    if support == "custom":
        out = []
        for b in sec.tables("bearings", required=True, min_items=1):
            pos = b.quantity("position", "length", nonnegative=True)
            vals = [_stiffness_or_keyword(b, k, kind, d) for k, kind, d in (
                ("radial", "stiffness", "rigid"), ("tilt", "rotational_stiffness", 0.0),
                ("axial", "stiffness", 0.0), ("torsional", "rotational_stiffness", 0.0))]
            b.finish()
            if pos is not None and None not in vals:
                vals = [0.0 if v == "free" else v for v in vals]
                out.append(Bearing(pos, *vals))
        if elastic is not None:
            elastic.problem(f"{elastic.path}: with support = custom give stiffness per bearing")
        return out
    over = {}
    if elastic is not None:
        for key, kind in (("radial", "stiffness"), ("tilt", "rotational_stiffness"),
                          ("axial", "stiffness")):
            v = _stiffness_or_keyword(elastic, key, kind, None)
            if v is not None:
                over[key] = 0.0 if v == "free" else v
        elastic.finish()
    axial_support = sec.string("axial_support", required=False, default="first",
                               choices=("first", "both", "none"))
    if length is None:
        return []

    def make(pos, clamped, takes_axial):
        radial = over.get("radial", "rigid")
        tilt = over.get("tilt", "rigid") if clamped else 0.0
        axial = over.get("axial", "rigid") if takes_axial else 0.0
        return Bearing(pos, radial, tilt, axial, 0.0)

    if support == "cantilever":
        return [make(0.0, True, axial_support != "none")]
    clamped = support == "clamped_clamped"
    return [make(0.0, clamped, axial_support in ("first", "both")),
            make(length, clamped, axial_support == "both")]
