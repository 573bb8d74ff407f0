"""`mss-layout check-path`: continuous feasibility of a planned path (swept cables, tensions).

Exit status 0 when every straight move is feasible, 1 at the first infeasible move (printed with
its causes), 2 for bad input (one line naming the file and row).
"""

from pathlib import Path

from rich.console import Console

from .outcome import Outcome, add_json_flag

EXIT_INFEASIBLE = 1
LONG_PATH_MOVES = 2000  # a path with at least this many moves shows its progress


def register(sub):
    p = sub.add_parser(
        "check-path",
        help="check a planned path continuously: swept cables, platform and rod against obstacles, tensions along each move",
    )
    p.add_argument("scene", type=Path, help="scene YAML file")
    p.add_argument("path", type=Path, help="CSV file with a header x,y,z (optional t): one position per row [m, s]")
    p.add_argument(
        "--point", choices=("E", "D"), default="E",
        help="which point the rows give: E, the manipulator coupling (default; D = E + [0, 0, coupling_offset]), or D",
    )
    add_json_flag(p)
    p.set_defaults(run=run)


def run(args, console: Console) -> Outcome:
    from mss import load_scene, read_path_csv

    path = read_path_csv(args.path)  # before the scene, whose meshes need trimesh
    from ..progress import mesh_progress

    with mesh_progress(console) as progress:
        scene = load_scene(args.scene, progress=progress)
    from mss import platform_from_coupling
    from mss import check_path  # the evaluator stack, once the input is known to be good

    points = path.points if args.point == "D" else platform_from_coupling(path.points, scene.mss.coupling_offset)
    if len(points) - 1 < LONG_PATH_MOVES:
        result = check_path(scene, points)
    else:  # 15-30 us a move on this machine (one within ~1 cm of an obstacle: a few ms): a long path shows its progress
        from ..progress import Counter

        with Counter(console, "check-path", len(points) - 1, "moves") as counter:
            result = check_path(scene, points, progress=lambda done, total: counter.update(done))
    moves = f"{result.moves} move{'s' if result.moves != 1 else ''}"
    data = {"path": str(args.path), "point": args.point, "feasible": result.feasible, "moves": result.moves, "length_m": result.length}
    if result.feasible:
        _say(console, f"OK: {args.path}: {moves}, {result.length:.3f} m of D path, collision-free and force-feasible along every move")
        return Outcome(0, data | {"first_infeasible_move": None, "problems": []})
    first = result.first_problem
    rows = f"lines {path.lines[first.move]} -> {path.lines[first.move + 1]}"
    _say(console, f"INFEASIBLE: {args.path}: move {first.move + 1} of {result.moves} ({rows}): {first.detail}")
    for problem in result.problems[1:]:
        _say(console, f"  also: {problem.detail}")
    move = {"number": first.move + 1, "from_line": int(path.lines[first.move]), "to_line": int(path.lines[first.move + 1])}
    problems = [
        {"cause": p.cause, "pulley": scene.mss.pulleys[p.part].name if p.part >= 0 else None, "obstacle": p.obstacle, "at_m": p.at, "detail": p.detail}
        for p in result.problems
    ]
    return Outcome(EXIT_INFEASIBLE, data | {"first_infeasible_move": move, "problems": problems})


def _say(console: Console, text: str) -> None:
    console.print(text, markup=False, highlight=False, soft_wrap=True)
