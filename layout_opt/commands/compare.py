"""`mss-layout compare A B`: two layouts' volumes side by side and where B gains or loses
feasible positions (STL maps and a plan); a side is a scene file, RUN_DIR (its best) or RUN_DIR:ID."""

from pathlib import Path

from rich.console import Console
from rich.markup import escape
from rich.table import Table

from .outcome import Outcome, add_json_flag


def register(sub):
    p = sub.add_parser("compare", help="two layouts side by side: volumes, and where B gains or loses feasible positions (STL, PNG plan)")
    p.add_argument("a", metavar="A", help="scene YAML file, RUN_DIR (the run's best) or RUN_DIR:ID (a candidate)")
    p.add_argument("b", metavar="B", help="the same for the layout compared with A")
    p.add_argument("--out", type=Path, required=True, help="folder for comparison.json, gained_feasible.stl, lost_feasible.stl, difference.png")
    add_json_flag(p)
    p.set_defaults(run=run)


def run(args, console: Console) -> Outcome:
    from ..compare import compare, read_side, write_comparison
    from ..output_folder import check_output_folder

    check_output_folder(args.out, "comparison.json", "comparison")
    a = read_side(args.a, "A")  # the evaluator stack is imported here
    comparison = compare(a, read_side(args.b, "B", known=a.scene.mesh_bodies()))  # a mesh of both sides parsed once

    from mss import volume_labels

    result = write_comparison(comparison, args.out)
    console.print(f"A: {comparison.a.what}\nB: {comparison.b.what}", markup=False, highlight=False)
    table = Table()
    for column in ("set", "A [m^3]", "B [m^3]", "B - A [m^3]"):
        table.add_column(escape(column), justify="left" if column == "set" else "right")  # "[m^3]" is no markup
    for key, label in volume_labels():
        a, b = result["a"]["volume_m3"][key], result["b"]["volume_m3"][key]
        table.add_row(label, f"{a:.3f}", f"{b:.3f}", f"{b - a:+.3f}")
    console.print(table)
    gained, lost = result["gained_feasible"], result["lost_feasible"]
    console.print(
        f"B gains {gained['volume_m3']:.3f} m^3 ({gained['points']} grid points) and loses {lost['volume_m3']:.3f} m^3 "
        f"({lost['points']} grid points) of feasible positions of D; wrote {args.out}/",
        markup=False, highlight=False,
    )
    return Outcome(0, {"out": str(args.out), **result})
