"""Write the shipped certified sets into the README: a table and a before/after picture.

    .venv/bin/python -m scripts.plans_report

Reads every shipped certificate (``agents/plans/largest/`` and the MIP plans of ``agents/plans/``)
through :func:`agents.plan_library.library_status`, so every figure is measured from the files, and
replaces the marked section (``<!-- plans:start -->`` ... ``<!-- plans:end -->``) of ``--readme``
with the table of :func:`sets_markdown`, and draws ``--img``: per shape the largest ±t × ±t box
the certified initial set holds for each orientation half-width ±θ, for the MIP plan (before) and
the largest set (after), with the ±5 mm × ±20° target. A test checks that the README's table is
the one the shipped files give. Files are written atomically.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

import numpy as np

from scripts.results_report import replace_section

ROOT = Path(__file__).resolve().parents[1]
START, END = "<!-- plans:start -->", "<!-- plans:end -->"
#: Orientation half-widths (degrees) at which the picture reads the held translation.
CURVE_DEGREES = tuple(float(v) for v in np.linspace(0.0, 45.0, 46))


def _theta(size: Any) -> str:
    lo, hi = (math.degrees(v) for v in size.theta_range)
    return "every orientation" if size.every_orientation else f"{lo:.1f}° … {hi:.1f}°"


def _box(size: Any) -> str:
    return "none" if size.box is None else f"±{size.box[0] * 1e3:.2f} mm × ±{math.degrees(size.box[2]):.1f}°"


def _held_mm(value: float | None) -> str:
    return "–" if value is None else f"±{value * 1e3:.2f} mm"


def _held_deg(value: float | None) -> str:
    if value is None:
        return "–"
    return "every orientation" if value >= math.pi - 1e-9 else f"±{math.degrees(value):.1f}°"


def sets_markdown(largest: list[dict[str, Any]], mip: list[dict[str, Any]]) -> str:
    """The README table: per library shape the largest certified set shipped (fingers, θ range,
    inscribed box, volume, ±t held over ±20°, ±θ held at ±5 mm) against the MIP plan's volume."""
    before = {r["shape"]: r for r in mip if r.get("shipped")}
    lines = [
        "| shape | fingers | θ range | inscribed box | volume mm²·rad | ±t held over ±20° | ±θ held at ±5 mm "
        "| MIP plan: volume | × |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in largest:
        if not r.get("shipped"):
            lines.append(f"| {r['shape']} | not shipped |  |  |  |  |  |  |  |")
            continue
        size, b = r["size"], before.get(r["shape"])
        vol, bvol = size.volume * 1e6, (None if b is None else b["size"].volume * 1e6)
        ratio = "–" if not bvol else f"{vol / bvol:.3g}×"
        lines.append(
            f"| {r['shape']} | {r['n_fingers']} | {_theta(size)} | {_box(size)} | {vol:.4g} "
            f"| {_held_mm(r['held_xy'])} | {_held_deg(r['held_theta'])} "
            f"| {'–' if bvol is None else f'{bvol:.4g}'} | {ratio} |"
        )
    return "\n".join(lines) + "\n"


def held_curve(pose_set: Any) -> list[float | None]:
    """The largest ±t (mm) the set holds over ±θ for each θ of :data:`CURVE_DEGREES` (None: none)."""
    from certifier.uncertainty import max_translation_at

    out = []
    for deg in CURVE_DEGREES:
        t = max_translation_at(pose_set, math.radians(deg))
        out.append(None if t is None else t * 1e3)
    return out


def plot_sets(path: Path) -> Path:
    """Draw the before/after picture (3 × 3 panels, one per library shape) to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from agents.plan_library import library_plan
    from certifier.geometry import shape_names
    from certifier.plotting import save
    from certifier.uncertainty import max_translation_at

    names = shape_names()
    cols = 3
    fig, axes = plt.subplots(math.ceil(len(names) / cols), cols, figsize=(10, 8.5), sharex=True)
    for ax, name in zip(axes.flat, names, strict=False):
        for plan, style, label in (("mip", dict(color="0.55", ls="--"), "MIP plan"),
                                   ("largest", dict(color="tab:blue"), "largest set")):
            ys = held_curve(library_plan(name, plan).initial_set)
            ax.plot(CURVE_DEGREES, [np.nan if y is None else y for y in ys], label=label, **style)
        ax.plot([20.0], [5.0], marker="*", color="tab:red", ms=10, ls="none", label="±5 mm × ±20°")
        every = max_translation_at(library_plan(name, "largest").initial_set, math.pi)
        title = name if every is None else f"{name} (every orientation: ±{every * 1e3:.2f} mm)"
        ax.set_title(title, fontsize=10)
        ax.set_ylim(bottom=0)
        ax.grid(alpha=0.3)
    for ax in axes.flat[len(names):]:
        ax.axis("off")
    for ax in axes[-1]:
        ax.set_xlabel("orientation half-width ±θ (°)")
    for ax in axes[:, 0]:
        ax.set_ylabel("held ±t (mm)")
    axes.flat[0].legend(fontsize=7, loc="upper right")
    fig.suptitle("Certified initial sets shipped: the largest ±t × ±t box held over ±θ (4 fingers)",
                 fontsize=11)
    return Path(save(fig, path, dpi=110))


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    from agents.plan_library import library_status

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--readme", type=Path, default=ROOT / "README.md")
    ap.add_argument("--img", type=Path, default=ROOT / "docs" / "img" / "sets_before_after.png")
    ap.add_argument("--no-plot", action="store_true", help="rewrite the table only")
    args = ap.parse_args(argv)
    replace_section(args.readme, sets_markdown(library_status("largest"), library_status("mip")), START, END)
    print(f"wrote the shipped sets' table into {args.readme}")
    if not args.no_plot:
        print(f"wrote {plot_sets(args.img)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
