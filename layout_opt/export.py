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
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mss.conditions import map_sets, reported, volume_labels
from mss.evaluate import Evaluator, check_points, evaluate
from mss.files import check_creatable, staged_folder, write_atomic, write_text_atomic
from mss.lab_files import lab_urdf, planning_scene_text
from mss.maps import map_meshes
from mss.safe_maps import safe_maps
from mss.scene import Scene, load_scene, save_scene
from mss.urdf import build_urdf

from .errors import UsageError
from .evaluation_files import json_bytes, summary, write_maps
from .floorplan import MOVE_TOLERANCE, floorplan_png
from .front_plot import front_png
from .journal import Candidate
from .objective import objective_volumes, required_points
from .pareto import front_report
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
            raise UsageError(f"{view.run_dir}: no candidate met the constraints, so there is no best to export; name one with --candidate")
        return best
    if not 0 <= candidate_id < len(view.candidates):
        last = len(view.candidates) - 1
        known = f"ids 0-{last}" if last >= 0 else "no candidates yet"
        raise UsageError(f"--candidate {candidate_id}: no such candidate in {view.run_dir} ({known}; {hint})")
    candidate = view.candidates[candidate_id]
    status = candidate.status
    if status == "pending":
        raise UsageError(f"--candidate {candidate_id}: not evaluated yet (the run stopped before it); resume the run, or export another ({hint})")
    if status.startswith("rejected:"):
        raise UsageError(
            f"--candidate {candidate_id}: rejected before evaluation (breaks the {status.split(':', 1)[1]} constraint by "
            f"{candidate.violation:.3f} m), so it has no maps; export an evaluated candidate ({hint})"
        )
    if status != "ok":
        what = status.split(":", 1)[1]
        reason = "its required_feasible points are not feasible" if what == "required_feasible" else candidate.detail or f"it breaks the {what} constraint"
        extra = " (for the lab as it is, run `mss-layout evaluate` on the scene)" if candidate.id == 0 else ""
        raise UsageError(f"--candidate {candidate_id}: evaluated but not a solution ({status}: {reason}); export a candidate with status ok ({hint}){extra}")
    return candidate


def check_out_folder(out: Path) -> list[str]:
    """Refuse an unusable --out; return the files a previous export listed there (relative paths)."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out: '{out}' exists and is not a folder; choose another path")
    check_creatable(out)
    if not out.is_dir() or not any(out.iterdir()):
        return []
    manifest = out / MANIFEST
    if not manifest.is_file():
        raise UsageError(f"--out: '{out}' is not empty and holds no export bundle ({MANIFEST}); choose a new or empty folder")
    try:
        files = json.loads(manifest.read_text())["files"]
        if not all(isinstance(f, str) for f in files):
            raise TypeError("files must be strings")
    except (json.JSONDecodeError, UnicodeDecodeError, KeyError, TypeError) as error:
        raise UsageError(f"--out: {manifest}: corrupted ({error}); remove it, or choose a new folder") from None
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
        scene = load_scene(scene_path)
        maps = evaluate(scene)
        baseline_maps = Evaluator().evaluate(view.scene)
        before, after = baseline_maps.volumes, maps.volumes
        moves = layout_moves(view.scene, scene)
        near = [] if candidate.id == 0 else view.space.near_bounds(candidate.values)
        safe = safe_maps(scene) if maps_kind == "safe" else None
        data = summary(maps, scene.name, scene_path, "fast", safe=safe)
        data["run"] = {"run_dir": _relative(view.run_dir, out), "experiment": _relative(view.experiment_path, out), "candidate": candidate.id}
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
        subtitle = (
            f"feasible {before['feasible']:.2f} \u2192 {after['feasible']:.2f} m\u00b3 "
            f"({before['feasible'] / box:.1%} \u2192 {after['feasible'] / box:.1%} of the {box:.2f} m\u00b3 workspace)\n"
            + ", ".join(f"{c.words} {before[c.set_name]:.2f} \u2192 {after[c.set_name]:.2f} m\u00b3" for c in reported())
        )
        required = required_points(scene, view.experiment.constraints.required_feasible)
        shown = (required, check_points(scene, required).feasible) if len(required) else None
        write_atomic(staging / "floorplan.png", floorplan_png(view.scene, scene, maps, title, subtitle, shown))
        if trade_off:
            write_atomic(staging / FRONT_IMAGE, front_png(view.candidates, f"run {view.run_dir.resolve().name}: volume against relocation", highlight=candidate.id))
        report = report_markdown(view, candidate, scene, before, after, changes, reproduces, recorded, box, list(mesh_sources), out, near, safe)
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


# --- changes in plain words ------------------------------------------------------------------


def _metres(value: float) -> str:
    return f"{abs(value):.2f} m" if abs(value) >= 0.005 else f"{abs(value) * 1000:.1f} mm"


def _degrees(value_rad: float) -> str:
    return f"{abs(math.degrees(value_rad)):.1f}".rstrip("0").rstrip(".") + " degrees"


def _wrapped(angle: float) -> float:
    """An angle difference in (-pi, pi]."""
    return math.pi - (math.pi - angle) % (2 * math.pi)


def _shift_words(delta, vertical_words: bool) -> list[str]:
    words = [f"{_metres(d)} in {'+' if d > 0 else '-'}{axis}" for axis, d in zip("xy", delta[:2]) if abs(d) > MOVE_TOLERANCE]
    dz = delta[2]
    if abs(dz) > MOVE_TOLERANCE:
        words.append(f"{_metres(dz)} {'up' if dz > 0 else 'down'}" if vertical_words else f"{_metres(dz)} in {'+' if dz > 0 else '-'}z")
    return words


def _join(words: list[str]) -> str:
    return words[0] if len(words) == 1 else ", ".join(words[:-1]) + " and " + words[-1]


def obstacle_change(name: str, before, after) -> str | None:
    """e.g. "move mockup_satellite 1.20 m in +x and 0.40 m in -y, turn it 30 degrees counter-clockwise
    (seen from above)"; None if the pose did not change. `before`, `after`: `mss.scene.Pose`."""
    delta = np.subtract(after.xyz, before.xyz)
    turns = [_wrapped(a - b) for a, b in zip(after.rpy, before.rpy)]
    parts = []
    shift = _shift_words(delta, vertical_words=True)
    if shift:
        parts.append(f"move {name} {_join(shift)}")
    rotation = []
    if abs(turns[2]) > MOVE_TOLERANCE:
        sense = "counter-clockwise" if turns[2] > 0 else "clockwise"
        rotation.append(f"turn it {_degrees(turns[2])} {sense} (seen from above)")
    for axis, turn in zip("xy", turns[:2]):
        if abs(turn) > MOVE_TOLERANCE:
            rotation.append(f"tilt it {_degrees(turn)} about {'+' if turn > 0 else '-'}{axis}")
    if not parts and not rotation:
        return None
    if not parts:
        rotation[0] = rotation[0].replace("turn it", f"turn {name}", 1).replace("tilt it", f"tilt {name}", 1)
    return ", ".join(parts + rotation)


def pulley_change(name: str, before, after) -> str | None:
    """e.g. "move pulley p1 0.20 m in -x and 0.10 m up"; None if it did not move."""
    shift = _shift_words(np.subtract(after, before), vertical_words=True)
    return f"move pulley {name} {_join(shift)}" if shift else None


def layout_moves(baseline: Scene, layout: Scene) -> list[dict]:
    """Every change from `baseline` to `layout` (obstacles first, then pulleys): what moved, from
    where to where (lab frame, m and rad) and in plain words; for summary.json and report.md."""
    moves = []
    for obstacle in layout.obstacles:
        before = baseline.obstacle(obstacle.name).pose
        words = obstacle_change(obstacle.name, before, obstacle.pose)
        if words:
            poses = {key: {"xyz": list(p.xyz), "rpy": list(p.rpy)} for key, p in (("from", before), ("to", obstacle.pose))}
            moves.append({"obstacle": obstacle.name, **poses, "words": words})
    before = {p.name: p.position for p in baseline.mss.pulleys}
    for pulley in layout.mss.pulleys:
        words = pulley_change(pulley.name, before[pulley.name], pulley.position)
        if words:
            moves.append({"pulley": pulley.name, "from": list(before[pulley.name]), "to": list(pulley.position), "words": words})
    return moves


def bundle_summary(data: dict, before: dict, moves: list[dict], near_bounds) -> dict:
    """summary.json of a bundle: the `evaluate` summary of scene.yaml (its `volume_m3` is the
    layout's, with `safe_maps`: the STL maps' volumes and over-reach bound), then the baseline's
    volumes, the moves and the design values at a search bound."""
    return data | {
        "baseline_volume_m3": before,
        "moves": moves,
        "near_bounds": [near.words for near in near_bounds],
    }


def _relative(path, out: Path) -> str:
    """`path` relative to the bundle folder `out` (report.md names no absolute path)."""
    return Path(os.path.relpath(Path(path).resolve(), Path(out).resolve())).as_posix()


def _pose_words(pose) -> str:
    x, y, z = pose.xyz
    roll, pitch, yaw = (math.degrees(a) for a in pose.rpy)
    text = f"x {x:.3f} m, y {y:.3f} m, z {z:.3f} m, yaw {yaw:.1f} deg"
    if abs(roll) > 0.05 or abs(pitch) > 0.05:
        text += f", roll {roll:.1f} deg, pitch {pitch:.1f} deg"
    return text


def maps_paragraph(scene, safe) -> list[str]:
    """report.md's words on what the STL maps are: conservative or not, by how much, frame, point."""
    offset = scene.mss.coupling_offset
    if safe is None:
        return [
            "The STL maps are surfaces around the non-feasible points of the workspace grid (`--maps grid`). They are "
            "**not conservative**: a non-feasible position between grid points can lie outside them. Lab frame B, metres; "
            f"`<map>.stl` for the position of D, `<map>_E.stl` for the coupling point E ({offset:.3f} m below D).",
        ]
    reach = safe.over_reach
    volumes = safe.volumes
    return [
        "The STL maps are **conservative**: every position of the cable attachment point D inside the workspace box "
        "at which the MSS collides (`collision_map.stl`), has no tension distribution within the limits "
        "(`force_map.stl`), or either of these or a cable outside its length limits (`infeasible_map.stl`) lies inside "
        "the map. A manipulator collision checker that treats them as obstacles therefore never admits a non-feasible "
        f"position. They are larger than the non-feasible sets by at most {reach['collision_infeasible']:.4f} m "
        f"(collision), {reach['force_infeasible']:.4f} m (force) and {reach['infeasible']:.4f} m (infeasible): "
        "no point of a map lies farther than that from a non-feasible position. Volumes: "
        f"{volumes['collision_infeasible']:.3f} m^3, {volumes['force_infeasible']:.3f} m^3 and "
        f"{volumes['infeasible']:.3f} m^3 (the grid volumes above count grid points only).",
        "",
        "All maps are in the lab frame B, in metres. `<map>.stl` applies to the position of D; `<map>_E.stl` is the same "
        f"map shifted {offset:.3f} m down and applies to the coupling point E (D = E + [0, 0, {offset:.3f}] m). "
        "Each STL file's 80-byte header says the same in short.",
    ]


def report_markdown(view, candidate, scene, before, after, changes, reproduces, recorded, box, meshes, out, near_bounds=(), safe=None) -> str:
    """report.md: what the bundle is, the volumes before and after, the changes in words and a
    warning for each design value at a search bound; paths relative to the bundle folder `out`."""
    run = view.run_dir.resolve()
    lines = [
        f"# Lab layout for the MSS: candidate {candidate.id} of run `{run.name}`",
        "",
        f"Run folder `{_relative(run, out)}`, experiment `{_relative(view.experiment_path, out)}`, "
        f"scene `{_relative(view.experiment.scene, out)}` (paths from this folder); "
        f"candidate {candidate.id} (generation {candidate.generation}), status {candidate.status}.",
        "",
        f"## Volumes (positions of the cable attachment point D, {box:.2f} m^3 workspace)",
        "",
        "| set | before (the scene as it is) | after (this layout) | change |",
        "| --- | ---: | ---: | ---: |",
    ]
    for key, label in volume_labels():
        b, a = before[key], after[key]
        relative = f" ({(a - b) / b:+.1%})" if b else ""
        lines.append(f"| {label} | {b:.3f} m^3 ({b / box:.1%}) | {a:.3f} m^3 ({a / box:.1%}) | {a - b:+.3f} m^3{relative} |")
    if view.experiment.objective.region is not None:
        lines += ["", f"The search maximised the feasible volume inside the objective's region: {recorded['feasible_m3']:.3f} m^3 here."]
    lines += ["", "## Changes", ""]
    lines += [f"- {change}" for change in changes] or ["- none: this is the scene as it is"]
    lines += [f"\n**Warning**: {near.words}." for near in near_bounds]
    moved = [o for o in scene.obstacles if o.pose != view.scene.obstacle(o.name).pose]
    moved_pulleys = [p for p in scene.mss.pulleys if tuple(p.position) != next(q.position for q in view.scene.mss.pulleys if q.name == p.name)]
    if moved or moved_pulleys:
        lines += ["", "New positions (lab frame; exact values in `scene.yaml`):", ""]
        lines += [f"- {o.name}: {_pose_words(o.pose)}" for o in moved]
        lines += [f"- pulley {p.name}: x {p.position[0]:.3f} m, y {p.position[1]:.3f} m, z {p.position[2]:.3f} m" for p in moved_pulleys]
    if view.experiment.objective.trade_off is not None:
        lines += ["", *front_report(view.candidates, candidate, FRONT_IMAGE)]
    lines += ["", "## Check", ""]
    if reproduces:
        lines.append("Evaluating the bundled `scene.yaml` gives exactly the volumes the run's journal recorded for this candidate.")
    else:
        journal = ", ".join(f"{k} {v:.6f}" for k, v in candidate.volumes.items())
        now = ", ".join(f"{k} {v:.6f}" for k, v in recorded.items())
        lines.append(f"**Warning**: evaluating the bundled scene now gives {now} m^3, but the journal recorded {journal} m^3 "
                     "(has the evaluator changed since the run?). The maps in this bundle are those of the evaluation now.")
    lines += ["", "## Maps", "", *maps_paragraph(scene, safe)]
    lines += [
        "", "## Files", "",
        "- `scene.yaml`: the layout as a full scene" + (f"; its meshes are in `{MESH_FOLDER}/` ({', '.join(Path(m).name for m in meshes)})" if meshes else ""),
        "- `mss.urdf`: the MSS (reversed-tree URDF) with this layout's pulleys as fixed frames `pulley_<i>_anchor`",
        "- `lab.urdf`: the obstacles as fixed links (primitives or the meshes in `meshes/`) and the maps as collision meshes, lab frame, metres",
        "- `lab.scene`: the same obstacles and maps as a MoveIt planning scene (RViz: Scene Objects, Import)",
        f"- {', '.join(f'`{stem}.stl`' for stem in map_sets())}: closed non-feasibility maps (lab frame, metres) for the position of D",
        f"- {', '.join(f'`{stem}_E.stl`' for stem in map_sets())}: the same for the coupling point E ({scene.mss.coupling_offset:.3f} m below D)",
        "- `floorplan.png`: top view with the moves and the feasible workspace by usable height",
        *([f"- `{FRONT_IMAGE}`: the run's front of feasible volume against relocation, this layout ringed"] if view.experiment.objective.trade_off else []),
        "- `summary.json`: the `mss-layout evaluate` summary of `scene.yaml`, the baseline's volumes, the moves",
        "",
    ]
    return "\n".join(lines)


__all__ = ["choose_candidate", "check_out_folder", "export_bundle", "layout_moves", "ExportResult"]
