"""`mss-layout export`: one candidate of a run as a bundle for the lab team."""

from pathlib import Path

from rich.console import Console

from .outcome import Outcome, add_json_flag


def register(sub):
    p = sub.add_parser("export", help="write a run's candidate (default: the best) as a bundle for the lab: scene, URDF, STL maps, floor plan, report")
    p.add_argument("run_dir", type=Path, metavar="RUN_DIR", help="the --out folder of an optimise run")
    p.add_argument("--candidate", type=int, metavar="ID", help="candidate id (default: the best of the run)")
    p.add_argument("--out", type=Path, required=True, help="bundle folder (created after validation; a previous bundle there is replaced)")
    add_json_flag(p)
    p.add_argument(
        "--maps", choices=("safe", "grid"), default="safe",
        help="safe (default): STL maps that contain every non-feasible position; grid: surfaces around the grid points (not conservative)",
    )
    p.set_defaults(run=run)


def run(args, console: Console) -> Outcome:
    from ..run_dir import open_run, read_info

    read_info(args.run_dir)  # a folder that is no run is refused before the export stack loads
    from ..export import check_out_folder, choose_candidate, export_bundle
    from ..progress import mesh_progress

    with mesh_progress(console) as progress:
        view = open_run(args.run_dir, progress)
    candidate = choose_candidate(view, args.candidate)
    check_out_folder(args.out)
    result = export_bundle(view, candidate, args.out, args.maps)
    box = sum(result.after[k] for k in ("feasible", "infeasible"))
    before, after = result.before["feasible"], result.after["feasible"]
    console.print(
        f"candidate {candidate.id}: feasible {after:.3f} m^3 ({after / box:.1%}; before {before:.3f} m^3, {before / box:.1%})"
    )
    for change in result.changes or ["no change: the scene as it is"]:
        console.print(f"  {change}")
    if not result.reproduces_journal:
        console.print("[yellow]warning: the bundled scene does not reproduce the journal's volumes; see report.md[/yellow]")
    console.print(f"wrote {args.out}/: {', '.join(f for f in result.files if '/' not in f)}")
    return Outcome(0, {
        "out": str(args.out), "candidate": candidate.id, "files": result.files, "changes": result.changes,
        "volume_m3": {"before": result.before, "after": result.after}, "reproduces_journal": result.reproduces_journal,
    })
