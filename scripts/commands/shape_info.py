"""``certgrasp shape-info``: parts, facets, contact relations, immobilisation tables and free space."""

from __future__ import annotations

import argparse
import json
from typing import Any

from scripts.common import add_shape_argument, load_shape

NAME = "shape-info"
HELP = "show a shape's facets, contact relations, immobilisation tables and free-space regions"
EXAMPLES = """examples:
  certgrasp shape-info T
  certgrasp shape-info random:3:10 --box 0.2
  certgrasp shape-info my_shape.json --json > info.json"""

#: How many example sets of each immobilisation table are printed.
N_EXAMPLES = 3


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """SHAPE, --json, --box, --max-size."""
    from certifier.constants import DEFAULTS

    add_shape_argument(parser, positional=True)
    parser.add_argument("--json", action="store_true", help="print one JSON document instead of text")
    parser.add_argument("--box", type=float, default=DEFAULTS.workspace_half_width, metavar="HALF_WIDTH",
                        help="half-width (m) of the square free-space box around the body origin "
                             f"(default: {DEFAULTS.workspace_half_width})")
    parser.add_argument("--max-size", type=int, default=4,
                        help="largest facet set in the tables (default: 4)")


def _r(x: Any) -> Any:
    return [round(float(v), 9) for v in x]


def collect(shape, half_width: float, max_size: int) -> dict[str, Any]:
    """Everything the command reports, as plain JSON-ready data."""
    from certifier.geometry import (
        box_from_half_width,
        contact_relations,
        facets,
        free_space_regions,
        immobilization_table,
        region_facets,
    )

    fs = facets(shape)
    rel = contact_relations(shape)
    table = immobilization_table(shape, max_size=max_size)
    box = box_from_half_width(half_width)
    regions = free_space_regions(shape, box)
    touching = region_facets(shape, regions)
    return {
        "name": shape.name,
        "area_m2": shape.area,
        "parts": [[_r(v) for v in p] for p in shape.parts],
        "facets": [{"index": f.index, "start": _r(f.start), "end": _r(f.end), "normal": _r(f.normal),
                    "vertex_point": f.is_vertex_point, "normals": [_r(n) for n in f.normals]} for f in fs],
        "relations": {name: sorted([list(p) for p in getattr(rel, name)])
                      for name in ("antipodal", "parallel", "non_parallel", "different_direction")},
        "immobilization": {
            "max_size": table.max_size,
            **{kind: [list(s) for s in getattr(table, kind)]
               for kind in ("translational", "antipodal", "form_closure", "form_closure_repeated")},
            "minimal": {kind: [list(s) for s in table.minimal(kind)]
                        for kind in ("translational", "antipodal", "form_closure", "form_closure_repeated")},
        },
        "free_space": {
            "box": list(box),
            "regions": [{"A": [_r(a) for a in r.A], "b": _r(r.b), "area_m2": r.area,
                         "facets": sorted(t)} for r, t in zip(regions, touching, strict=True)],
        },
    }


def _print_text(info: dict[str, Any]) -> None:
    print(f"shape {info['name']}: {len(info['parts'])} convex part(s), area {info['area_m2'] * 1e4:.2f} cm^2")
    for i, p in enumerate(info["parts"]):
        print(f"  part {i}: " + " ".join(f"({x * 100:.2f}, {y * 100:.2f})" for x, y in p) + " cm")
    fs = info["facets"]
    print(f"\nfacets ({len(fs)}, counter-clockwise walk; coordinates in cm):")
    for f in fs:
        kind = "vertex point" if f["vertex_point"] else "edge"
        geom = (f"at ({f['start'][0] * 100:.2f}, {f['start'][1] * 100:.2f})" if f["vertex_point"] else
                f"({f['start'][0] * 100:.2f}, {f['start'][1] * 100:.2f}) -> "
                f"({f['end'][0] * 100:.2f}, {f['end'][1] * 100:.2f})")
        normals = " & ".join(f"({n[0]:+.3f}, {n[1]:+.3f})" for n in f["normals"])
        print(f"  {f['index']:>3} {kind:<12} {geom:<34} normal {normals}")
    print("\ncontact relations (j for each i):")
    for name, pairs in info["relations"].items():
        by_i: dict[int, list[int]] = {}
        for i, j in pairs:
            by_i.setdefault(i, []).append(j)
        print(f"  {name} ({len(pairs)} ordered pairs):")
        for i in range(len(fs)):
            print(f"    {i:>3}: {by_i.get(i, [])}")
    imm = info["immobilization"]
    print(f"\nimmobilisation tables (facet sets of size 2..{imm['max_size']}):")
    for kind in ("translational", "antipodal", "form_closure", "form_closure_repeated"):
        sets, minimal = imm[kind], imm["minimal"][kind]
        ex = ", ".join(str(tuple(s)) for s in minimal[:N_EXAMPLES])
        examples = f"  e.g. {ex}" if minimal else ""
        print(f"  {kind:<22} {len(sets):>6} sets, {len(minimal):>5} minimal{examples}")
    fsp = info["free_space"]
    print(f"\nfree space in box {fsp['box']} m: {len(fsp['regions'])} convex regions (A p <= b)")
    for k, r in enumerate(fsp["regions"]):
        rows = "; ".join(f"{a[0]:+.3f}x {a[1]:+.3f}y <= {b:+.4f}"
                         for a, b in zip(r["A"], r["b"], strict=True))
        print(f"  region {k}: area {r['area_m2'] * 1e4:.1f} cm^2, touches facets {r['facets']}\n    {rows}")


def run(args: argparse.Namespace) -> int:
    """Print the shape report as text or JSON."""
    from scripts.cli import UserError

    if not args.box > 0:
        raise UserError(f"--box must be a positive half-width in metres, got {args.box}", "e.g. --box 0.15")
    if args.max_size < 2:
        raise UserError(f"--max-size must be at least 2, got {args.max_size}", "e.g. --max-size 4")
    shape = load_shape(args.shape)
    info = collect(shape, args.box, args.max_size)
    if args.json:
        print(json.dumps(info, indent=1))
    else:
        _print_text(info)
    return 0
