"""The export bundle for the lab team: one candidate of a run as files they can load.

`export_bundle` writes, for one evaluated candidate of a run read back by
`layout_opt.run_dir.open_run`, into a folder:

    scene.yaml            the layout as a full scene; its meshes copied to meshes/, referenced relatively
    meshes/...            the mesh files the scene uses
    mss.urdf              the MSS with the layout's pulleys (reversed-tree URDF, pulley anchor frames)
    lab.urdf, lab.scene   the obstacles and the non-empty maps for robot tools (URDF; MoveIt planning scene)
    <map>.stl, <map>_E.stl  collision_map, force_map, infeasible_map for D and for E
    floorplan.png         top view: moves, pulleys, feasible workspace by usable height
    front.png             the run's volume / relocation front, this candidate ringed (trade-off runs)
    report.md             volumes before and after, and each change in plain words
    summary.json          the `evaluate` summary of the bundled scene.yaml, baseline volumes, moves
    bundle.json           what the export wrote (so that a later export can replace it cleanly)

The bundle is built whole in a temporary folder beside the target and then swapped in (its
bundle.json last), so an export that fails or is interrupted leaves the folder as it was.
Exporting again into the same folder replaces the bundle:
files a previous export wrote (as listed in its bundle.json) that the new one does not write
are removed; nothing else in the folder is touched. A non-empty folder that holds no bundle is
refused, as is everything else that is wrong, before the folder is created.
"""

import json
from dataclasses import dataclass
from pathlib import Path

from mss import (
    Evaluator, Scene, build_safe_maps, build_urdf, check_points, evaluate_scene, lab_urdf,
    load_scene, map_meshes, map_sets, planning_scene_text, save_scene, staged_folder, write_atomic,
    write_text_atomic,
)

from .errors import CandidateError, OutputFolderError
from .output_folder import check_output_folder
from .evaluation_files import json_bytes, summary, write_maps
from .floorplan import floorplan_png
from .front_plot import front_png
from .journal import Candidate
from .objective import objective_volumes, required_points
from .report import floorplan_subtitle, layout_moves, relative_path, report_markdown
from .run import best_candidate
from .run_dir import RunView

MANIFEST = "bundle.json"
FRONT_IMAGE = "front.png"  # with objective.trade_off
MESH_FOLDER = "meshes"
LAB_FILES = ("lab.urdf", "lab.scene")


def choose_candidate(view: RunView, candidate_id: int | None) -> Candidate:
    """The candidate to export: `candidate_id`, or the run's best; refused unless evaluated and ok."""
    best = best_candidate(view.candidates)
    hint = f"the best is candidate {best.id}" if best is not None else "no candidate of this run met the constraints"
    if candidate_id is None:
        if best is None:
            raise CandidateError(f"{view.run_dir}: no candidate met the constraints, so there is no best to export; name one with --candidate")
        return best
    if not 0 <= candidate_id < len(view.candidates):
        last = len(view.candidates) - 1
        known = f"ids 0-{last}" if last >= 0 else "no candidates yet"
        raise CandidateError(f"--candidate {candidate_id}: no such candidate in {view.run_dir} ({known}; {hint})")
    candidate = view.candidates[candidate_id]
    status = candidate.status
    if status == "pending":
        raise CandidateError(f"--candidate {candidate_id}: not evaluated yet (the run stopped before it); resume the run, or export another ({hint})")
    if status.startswith("rejected:"):
        raise CandidateError(
            f"--candidate {candidate_id}: rejected before evaluation (breaks the {status.split(':', 1)[1]} constraint by "
            f"{candidate.violation:.3f} m), so it has no maps; export an evaluated candidate ({hint})"
        )
    if status != "ok":
        what = status.split(":", 1)[1]
        reason = "its required_feasible points are not feasible" if what == "required_feasible" else candidate.detail or f"it breaks the {what} constraint"
        extra = " (for the lab as it is, run `mss-layout evaluate` on the scene)" if candidate.id == 0 else ""
        raise CandidateError(f"--candidate {candidate_id}: evaluated but not a solution ({status}: {reason}); export a candidate with status ok ({hint}){extra}")
    return candidate


def check_out_folder(out: Path) -> list[str]:
    """Refuse an unusable --out; return the files a previous export listed there (relative paths)."""
    if not check_output_folder(out, MANIFEST, "export bundle"):
        return []
    manifest = Path(out) / MANIFEST
    try:
        files = json.loads(manifest.read_text())["files"]
        if not all(isinstance(f, str) for f in files):
            raise TypeError("files must be strings")
    except (json.JSONDecodeError, UnicodeDecodeError, KeyError, TypeError) as error:
        raise OutputFolderError(f"--out: {manifest}: corrupted ({error}); remove it, or choose a new folder") from None
    return [f for f in files if _is_bundle_path(f)]


def _is_bundle_path(relative: str) -> bool:
    """A path a bundle may hold: relative, inside the folder, no parent steps."""
    path = Path(relative)
    return not path.is_absolute() and ".." not in path.parts and len(path.parts) in (1, 2) and (len(path.parts) == 1 or path.parts[0] == MESH_FOLDER)


def _bundle_meshes(layout: Scene, out: Path) -> tuple[Scene, dict[str, Path]]:
    """The layout with each mesh obstacle's file moved to out/meshes/, and {relative name: source}."""
    names: dict[Path, str] = {}
    sources: dict[str, Path] = {}
    obstacles = []
    for obstacle in layout.obstacles:
        if obstacle.kind != "mesh":
            obstacles.append(obstacle)
            continue
        source = Path(obstacle.mesh).resolve()
        if source not in names:
            name = f"{MESH_FOLDER}/{source.name}"
            if name in sources:
                name = f"{MESH_FOLDER}/{obstacle.name}{source.suffix}"
            names[source] = name
            sources[name] = source
        obstacles.append(obstacle.model_copy(update={"mesh": (out / names[source]).resolve()}))
    return layout.model_copy(update={"obstacles": obstacles}), sources


@dataclass(frozen=True)
class ExportResult:
    out: Path
    candidate: Candidate
    files: list[str]  # relative paths written
    before: dict  # volume key -> m^3, baseline
    after: dict  # volume key -> m^3, bundled scene
    reproduces_journal: bool
    changes: list[str]


def export_bundle(view: RunView, candidate: Candidate, out, maps_kind: str = "safe") -> ExportResult:
    """Write the bundle of `candidate` (evaluated, status ok) into `out`; see the module docstring.

    maps_kind: "safe" (conservative maps, `mss.safe_maps`) or "grid" (surfaces around grid points).
    """
    out = Path(out)
    previous = check_out_folder(out)
    layout = view.layout(candidate)
    with staged_folder(out, last=(MANIFEST,)) as staging:  # built whole beside --out, then swapped in
        bundled, mesh_sources = _bundle_meshes(layout, staging)
        stems = [*map_sets(), *(f"{stem}_E" for stem in map_sets())]
        trade_off = view.experiment.objective.trade_off is not None
        files = ["scene.yaml", *mesh_sources, "mss.urdf", *LAB_FILES, *(f"{stem}.stl" for stem in stems), "floorplan.png",
                 *([FRONT_IMAGE] if trade_off else []), "report.md", "summary.json", MANIFEST]
        if mesh_sources:
            (staging / MESH_FOLDER).mkdir()
        for name, source in mesh_sources.items():
            write_atomic(staging / name, source.read_bytes())
        scene_path = staging / "scene.yaml"
        save_scene(bundled, scene_path)
        scene = load_scene(scene_path, known=layout.mesh_bodies())  # the copies' bytes checked, not parsed again
        maps = evaluate_scene(scene)
        baseline_maps = Evaluator().evaluate(view.scene)
        before, after = baseline_maps.volumes, maps.volumes
        moves = layout_moves(view.scene, scene)
        near = [] if candidate.id == 0 else view.space.near_bounds(candidate.values)
        safe = build_safe_maps(scene) if maps_kind == "safe" else None
        data = summary(maps, scene.name, scene_path, "fast", safe=safe)
        data["run"] = {"run_dir": relative_path(view.run_dir, out), "experiment": relative_path(view.experiment_path, out), "candidate": candidate.id}
        write_atomic(staging / "summary.json", json_bytes(bundle_summary(data, before, moves, near)))
        write_text_atomic(staging / "mss.urdf", build_urdf(scene))
        stl_maps = safe.meshes() if safe is not None else map_meshes(maps, coupling_offset=scene.mss.coupling_offset)
        write_maps(staging, stl_maps, safe)
        write_lab_files(staging, scene, stl_maps)

        recorded = objective_volumes(maps, view.experiment.objective.region)
        reproduces = all(recorded[k] == candidate.volumes.get(k) for k in recorded)
        changes = [move["words"] for move in moves]
        box = maps.grid.box_volume
        title = f"{scene.name}: candidate {candidate.id} of run {view.run_dir.resolve().name}"
        subtitle = floorplan_subtitle(before, after, box)
        required = required_points(scene, view.experiment.constraints.required_feasible)
        shown = (required, check_points(scene, required).feasible) if len(required) else None
        write_atomic(staging / "floorplan.png", floorplan_png(view.scene, scene, maps, title, subtitle, shown))
        if trade_off:
            write_atomic(staging / FRONT_IMAGE, front_png(view.candidates, f"run {view.run_dir.resolve().name}: volume against relocation", highlight=candidate.id))
        report = report_markdown(view, candidate, scene, before, after, changes, reproduces, recorded, box, list(mesh_sources), out, near, MESH_FOLDER, FRONT_IMAGE, safe)
        write_text_atomic(staging / "report.md", report)
        _write_manifest(staging, view, candidate, sorted(set(files) | set(previous)))  # last in: nothing unlisted

    for stale in sorted(set(previous) - set(files)):
        path = out / stale
        if path.is_file() or path.is_symlink():
            path.unlink()
    meshes = out / MESH_FOLDER
    if meshes.is_dir() and not any(meshes.iterdir()):
        meshes.rmdir()
    if set(previous) - set(files):
        _write_manifest(out, view, candidate, files)
    return ExportResult(out, candidate, files, before, after, reproduces, changes)


def write_lab_files(out: Path, scene: Scene, meshes: dict) -> None:
    """lab.urdf and lab.scene beside the bundle's STL maps (an empty map is left out of both)."""
    present = {stem: mesh for stem, mesh in meshes.items() if len(mesh.faces)}
    write_text_atomic(out / "lab.urdf", lab_urdf(scene, {stem: f"{stem}.stl" for stem in present}, out))
    write_text_atomic(out / "lab.scene", planning_scene_text(scene, present))


def _write_manifest(out: Path, view: RunView, candidate: Candidate, files: list[str]) -> None:
    data = {"run_dir": str(view.run_dir.resolve()), "candidate": candidate.id, "files": files}
    write_atomic(out / MANIFEST, json_bytes(data))


def bundle_summary(data: dict, before: dict, moves: list[dict], near_bounds) -> dict:
    """summary.json of a bundle: the `evaluate` summary of scene.yaml (its `volume_m3` is the
    layout's, with `safe_maps`: the STL maps' volumes and over-reach bound), then the baseline's
    volumes, the moves and the design values at a search bound."""
    return data | {
        "baseline_volume_m3": before,
        "moves": moves,
        "near_bounds": [near.words for near in near_bounds],
    }


__all__ = ["choose_candidate", "check_out_folder", "export_bundle", "ExportResult"]
