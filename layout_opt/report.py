"""The export's words: what changed between two layouts, the floor plan's subtitle and report.md.

Lengths in metres and angles in degrees, as a lab team reads them; a set's name comes from
`mss.conditions`; every path is written relative to the bundle folder.
"""

import math
import os
from pathlib import Path

import numpy as np

from mss import CONDITIONS, Scene, map_sets, reported, volume_labels

from .floorplan import MOVE_TOLERANCE
from .pareto import front_report


def floorplan_subtitle(before: dict, after: dict, box: float) -> str:
    """Two lines: the feasible volume [m^3] before -> after (share of the `box` volume), then
    each condition's infeasible set."""
    return (
        f"feasible {before['feasible']:.2f} \u2192 {after['feasible']:.2f} m\u00b3 "
        f"({before['feasible'] / box:.1%} \u2192 {after['feasible'] / box:.1%} of the {box:.2f} m\u00b3 workspace)\n"
        + ", ".join(f"{c.words} {before[c.set_name]:.2f} \u2192 {after[c.set_name]:.2f} m\u00b3" for c in reported())
    )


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


def relative_path(path, out: Path) -> str:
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
    reach, volumes = safe.over_reach, safe.volumes
    mapped = [c for c in reported() if c.map_stem]
    alone = [c.failure_words for c in CONDITIONS if c not in mapped]
    these = {1: "this", 2: "either of these"}.get(len(mapped), "any of these")
    causes = [f"{c.failure_words} (`{c.map_stem}.stl`)" for c in mapped]
    causes.append(f"or {these}{''.join(f' or {words}' for words in alone)} (`infeasible_map.stl`)")
    sets = [(c.set_name, c.name) for c in mapped] + [("infeasible", "infeasible")]
    return [
        "The STL maps are **conservative**: every position of the cable attachment point D inside the workspace box "
        f"{', '.join(causes)} lies inside "
        "the map. A manipulator collision checker that treats them as obstacles therefore never admits a non-feasible "
        f"position. They are larger than the non-feasible sets by at most {_listed(f'{reach[key]:.4f} m ({name})' for key, name in sets)}: "
        "no point of a map lies farther than that from a non-feasible position. Volumes: "
        f"{_listed(f'{volumes[key]:.3f} m^3' for key, _ in sets)} (the grid volumes above count grid points only).",
        "",
        "All maps are in the lab frame B, in metres. `<map>.stl` applies to the position of D; `<map>_E.stl` is the same "
        f"map shifted {offset:.3f} m down and applies to the coupling point E (D = E + [0, 0, {offset:.3f}] m). "
        "Each STL file's 80-byte header says the same in short.",
    ]


def _listed(items) -> str:
    """"a, b and c"."""
    items = list(items)
    return " and ".join(filter(None, [", ".join(items[:-1]), items[-1]]))


def report_markdown(view, candidate, scene, before, after, changes, reproduces, recorded, box, meshes, out, near_bounds=(),
                    mesh_folder: str = "meshes", front_image: str = "front.png", safe=None) -> str:
    """report.md: what the bundle is, the volumes before and after, the changes in words and a
    warning for each design value at a search bound; paths relative to the bundle folder `out`."""
    run = view.run_dir.resolve()
    lines = [
        f"# Lab layout for the MSS: candidate {candidate.id} of run `{run.name}`",
        "",
        f"Run folder `{relative_path(run, out)}`, experiment `{relative_path(view.experiment_path, out)}`, "
        f"scene `{relative_path(view.experiment.scene, out)}` (paths from this folder); "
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
        lines += ["", *front_report(view.candidates, candidate, front_image)]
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
        "- `scene.yaml`: the layout as a full scene" + (f"; its meshes are in `{mesh_folder}/` ({', '.join(Path(m).name for m in meshes)})" if meshes else ""),
        "- `mss.urdf`: the MSS (reversed-tree URDF) with this layout's pulleys as fixed frames `pulley_<i>_anchor`",
        "- `lab.urdf`: the obstacles as fixed links (primitives or the meshes in `meshes/`) and the maps as collision meshes, lab frame, metres",
        "- `lab.scene`: the same obstacles and maps as a MoveIt planning scene (RViz: Scene Objects, Import)",
        f"- {', '.join(f'`{stem}.stl`' for stem in map_sets())}: closed non-feasibility maps (lab frame, metres) for the position of D",
        f"- {', '.join(f'`{stem}_E.stl`' for stem in map_sets())}: the same for the coupling point E ({scene.mss.coupling_offset:.3f} m below D)",
        "- `floorplan.png`: top view with the moves and the feasible workspace by usable height",
        *([f"- `{front_image}`: the run's front of feasible volume against relocation, this layout ringed"] if view.experiment.objective.trade_off else []),
        "- `summary.json`: the `mss-layout evaluate` summary of `scene.yaml`, the baseline's volumes, the moves",
        "",
    ]
    return "\n".join(lines)
