"""The hidden checker of the safe maps, as a user would run it: the STL files of `evaluate` and `export`.

For the bundled lab and random scenes (`audit_scenes.py`: tilted tori and U-channels given in
millimetres, rotated primitives, 3 to 6 cables, f_z ranges, the coupling rod, obstacles across the
box's faces, millimetre and huge obstacles) this runs `mss-layout evaluate SCENE --out DIR` and
(`--export-seeds`) `optimise` for two candidates then `export RUN --out DIR`, both with their default
maps, loads the six STL files with trimesh and samples D:

- uniformly in the workspace box, and on its faces (a tenth as many);
- near each D map's surface (surface points moved along the normal by 0.1 mm to 2 cm, log-uniform,
  either way);
- near each obstacle (its bounding box grown by 5 cm) and in its cable shadows (a point within 1 cm
  of its bounding box pushed away from a pulley), where millimetre obstacles hide from uniform sampling.

Each point is classified by `audit_reference.py` (its own FCL scene from the YAML, its own HiGHS
tension LP; cross-checked against `mss`'s fast path on every point and its per-point reference on
a subset). A non-feasible point of the box outside its map (trimesh `contains`) is an escape; so
is a non-feasible D whose E = D - (0, 0, offset) lies outside the `_E` map. For up to `--reach`
feasible points inside each D map the distance to a non-feasible point is measured (witnesses: FCL
nearest points moved by the lever of the cable, the margin's Newton steps, mss's gradient probes,
random points in balls; each confirmed by the oracle; half of the points from the samples just
inside the map's surface, the farthest from the set) against the `over_reach_m` of summary.json.

    python experiments/safe_map_audit.py --json runs/audit.json           # lab + 4 kinds x 2 seeds, ~120,000 points
    python experiments/safe_map_audit.py --kinds torus --seeds 1 --uniform 2000 --near 1000   # a quick look
"""

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import fcl
import numpy as np
import trimesh
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
import audit_reference as oracle  # noqa: E402
from audit_scenes import KINDS  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
LAB = ROOT / "scenes" / "oos_lab" / "scene.yaml"
MAPS = {"collision_map": "collision_infeasible", "force_map": "force_infeasible", "infeasible_map": "infeasible"}
NEAR_SURFACE = 0.02  # [m] how far surface samples move along the normal
BALL_SAMPLES = 100  # random candidates per ball radius in the over-reach search


def run_cli(*args) -> str | None:
    """Run `mss-layout ARGS`; the last line of stderr when it fails, else None."""
    run = subprocess.run([sys.executable, "-m", "layout_opt.cli", *map(str, args)], cwd=ROOT,
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    return None if run.returncode == 0 else (run.stderr.strip().splitlines() or ["?"])[-1]


def evaluated(scene_path: Path, out: Path):
    """(scene file, folder with the maps) of `evaluate`."""
    return (scene_path, out) if (failure := run_cli("evaluate", scene_path, "--out", out)) is None else failure


def exported(scene_path: Path, out: Path):
    """(scene file, bundle folder) of `export` of a two-candidate run moving the first obstacle a little."""
    scene = yaml.safe_load(scene_path.read_text())
    first = scene["obstacles"][0]
    x = first["pose"]["xyz"][0]
    experiment = {"scene": str(scene_path), "search": {"obstacles": {first["name"]: {"x": [x - 0.05, x + 0.05]}}},
                  "optimiser": {"method": "cmaes", "budget": 2, "seed": 0, "workers": 1}}
    (out / "experiment.yaml").write_text(yaml.safe_dump(experiment))
    failure = run_cli("optimise", out / "experiment.yaml", "--out", out / "run", "--no-record")
    failure = failure or run_cli("export", out / "run", "--out", out / "bundle")
    return (out / "bundle" / "scene.yaml", out / "bundle") if failure is None else failure


def sample_points(scene, maps: dict, count_uniform: int, count_near: int, rng) -> dict:
    """Sample sets by name, each (K, 3) D positions within the workspace box."""
    low, high = scene.box_min, scene.box_max
    inside_box = lambda p: p[((p >= low) & (p <= high)).all(axis=1)]  # noqa: E731
    sets = {"uniform": low + rng.random((count_uniform, 3)) * (high - low)}
    on_faces = low + rng.random((count_uniform // 10, 3)) * (high - low)  # on the box's faces, where the maps are clipped
    axis = rng.integers(3, size=len(on_faces))
    on_faces[np.arange(len(on_faces)), axis] = np.where(rng.random(len(on_faces)) < 0.5, low[axis], high[axis])
    sets["box_faces"] = on_faces
    per_map = count_near // 2 // len(MAPS)
    near = []
    for stem in MAPS:
        mesh = maps[stem]
        if len(mesh.faces):
            surface, faces = trimesh.sample.sample_surface(mesh, 3 * per_map, seed=int(rng.integers(2**31)))
            distance = NEAR_SURFACE * 10 ** rng.uniform(-2.3, 0, (len(faces), 1)) * rng.choice([-1, 1], (len(faces), 1))
            moved = surface + mesh.face_normals[faces] * distance  # log-uniform, 0.1 mm to 2 cm, either side
            near.append(inside_box(moved)[:per_map])
    sets["near_maps"] = np.concatenate(near) if near else np.zeros((0, 3))
    sets["near_obstacles"] = _near_obstacles(scene, count_near - len(sets["near_maps"]), rng, inside_box)
    return sets


def _near_obstacles(scene, count: int, rng, inside_box) -> np.ndarray:
    """Points near each obstacle and along its cable shadows (half each), within the box."""
    if not scene.obstacles or count <= 0:
        return np.zeros((0, 3))
    chunks, per = [], count // len(scene.obstacles) + 1
    for obstacle in scene.obstacles:
        close = [obstacle.low - pad + rng.random((8 * per, 3)) * (obstacle.high - obstacle.low + 2 * pad)
                 for pad in (0.05 + scene.platform_radius, scene.cable_radius + 0.01)]  # wide for the box, tight for the shadows
        pulleys = scene.pulleys[rng.integers(len(scene.pulleys), size=8 * per)]
        shadows = pulleys + (1 + rng.exponential(0.5, (8 * per, 1))) * (close[1] - pulleys)
        chunks.append(np.concatenate([inside_box(close[0])[: per // 2], inside_box(shadows)[: per - per // 2]]))
    return np.concatenate(chunks)[:count]


def _collision_witnesses(scene, point: np.ndarray) -> list:
    """D positions near `point` where a part should touch an obstacle: each part's FCL nearest
    points, D moved towards the obstacle by the gap over the part's lever (1 - s for a cable point
    a fraction s from D to its pulley; 1 for the platform and the rod)."""
    candidates = []
    for make, _, _ in oracle._part_objects(scene, point[None]):
        part = make(0)
        for obstacle in scene.obstacles:
            result = fcl.DistanceResult()
            gap = fcl.distance(part, obstacle.fcl_object(), fcl.DistanceRequest(enable_nearest_points=True), result)
            if gap <= 0:
                candidates.append(point)
                continue
            near_part, near_obstacle = (np.asarray(p, float) for p in result.nearest_points)
            along = near_obstacle - near_part
            if np.linalg.norm(along) < 1e-12:
                continue
            direction = along / np.linalg.norm(along)
            lever = 1.0
            for pulley in scene.pulleys:  # a cable point at fraction s from D moves by (1 - s)
                axis = pulley - point
                s = float(np.clip(np.dot(near_part - point, axis) / np.dot(axis, axis), 0, 1))
                if np.linalg.norm(point + s * axis - near_part) < scene.cable_radius + 1e-6:
                    lever = max(1 - s, 1e-3)
            for factor in (1.0, 1.001, 1.01, 1.1):
                candidates.append(point + direction * (gap / lever * factor + 1e-7))
    return candidates


def _force_witnesses(scene, point: np.ndarray, reach: float) -> list:
    """Newton steps towards margin 0 on the oracle's margin (finite differences), overshooting."""
    candidates, x = [], point.copy()
    for _ in range(6):
        step = max(reach * 0.02, 1e-5)
        probes = np.vstack([x, x + np.eye(3) * step])
        margins = oracle.tension_margin(scene, probes)
        if not np.isfinite(margins).all():
            break
        gradient = (margins[1:] - margins[0]) / step
        if margins[0] < 0 or np.linalg.norm(gradient) == 0:
            break
        x = x - (margins[0] / gradient.dot(gradient) * (1 + 1e-4)) * gradient - 1e-7 * gradient / np.linalg.norm(gradient)
        candidates.append(x.copy())
    return candidates


def witness_distance(scene, mss_scene, point: np.ndarray, key: str, reach: float, rng) -> float:
    """[m] the distance from `point` to the nearest confirmed non-feasible position of kind `key`
    found (inf: none within 4 x `reach`)."""
    from mss.safe_force import probe_witnesses

    candidates = []
    if key != "force_infeasible":
        candidates += _collision_witnesses(scene, point)
    if key != "collision_infeasible":
        candidates += _force_witnesses(scene, point, reach)
        probe = probe_witnesses(mss_scene.mss, point[None])[0]
        if np.isfinite(probe).all():
            candidates.append(probe)
    if key == "infeasible" and scene.length_limits is not None:
        for pulley in scene.pulleys:
            out = (point - pulley) / np.linalg.norm(point - pulley)
            candidates += [pulley + out * (limit + sign * 1e-7) for limit, sign in zip(scene.length_limits, (-1, 1))]
    for radius in (reach / 4, reach / 2, reach, 2 * reach, 4 * reach):
        offsets = rng.normal(size=(BALL_SAMPLES, 3))
        offsets *= (radius * rng.random(BALL_SAMPLES) ** (1 / 3) / np.linalg.norm(offsets, axis=1))[:, None]
        candidates += list(point + offsets)
    candidates = np.array(candidates)
    distance = np.linalg.norm(candidates - point, axis=1)
    order = np.argsort(distance)
    candidates, distance = candidates[order], distance[order]
    keep = distance <= 4 * reach + 1e-9
    bad = oracle.classify(scene, candidates[keep])[key]
    return float(distance[keep][bad][0]) if bad.any() else np.inf


def audit_scene(kind: str, scene_path: Path, folder: Path, args, rng, export: bool) -> dict:
    """One scene's row: escapes per map and sample set, over-reach, volumes, agreement with mss."""
    row = {"kind": kind}
    for command, build in (("evaluate", evaluated), ("export", exported)):
        if command == "export" and not export:
            continue
        out = folder / command
        out.mkdir(parents=True, exist_ok=True)
        started = time.perf_counter()
        made = build(scene_path, out)
        seconds = round(time.perf_counter() - started, 1)
        if isinstance(made, str):
            row[command] = {"failed": made, "seconds": seconds}
            continue
        row[command] = audit_maps(*made, args, rng) | {"seconds": seconds}
    scene = oracle.load(scene_path)
    row |= {"scene": yaml.safe_load(scene_path.read_text())["name"], "cables": len(scene.pulleys), "f_z": list(scene.forces),
            "rod": scene.rod_radius is not None}
    return row


def audit_maps(scene_path: Path, out: Path, args, rng) -> dict:
    """Escapes, over-reach and volumes of the six STL maps in `out` for the scene file `scene_path`."""
    from mss.evaluate import check_points
    from mss.scene import load_scene

    scene, mss_scene = oracle.load(scene_path), load_scene(scene_path)
    summary = json.loads((out / "summary.json").read_text())["safe_maps"]
    maps = {stem: trimesh.load_mesh(out / f"{stem}.stl") for stem in MAPS}
    maps_e = {stem: trimesh.load_mesh(out / f"{stem}_E.stl") for stem in MAPS}
    sets = sample_points(scene, maps, args.uniform, args.near, rng)
    points = np.concatenate(list(sets.values()))
    labels = np.concatenate([np.full(len(p), name) for name, p in sets.items()])
    truth = oracle.classify(scene, points)
    fast = check_points(mss_scene, points)
    mss_masks = {"collision_infeasible": ~fast.collision_free, "force_infeasible": ~fast.force_feasible, "infeasible": ~fast.feasible}
    subset = rng.choice(len(points), min(args.reference, len(points)), replace=False)
    reference = check_points(mss_scene, points[subset], "reference")
    ref_masks = {"collision_infeasible": ~reference.collision_free, "force_infeasible": ~reference.force_feasible, "infeasible": ~reference.feasible}
    box_volume = float(np.prod(scene.box_max - scene.box_min))
    uniform = labels == "uniform"
    closed = lambda mesh: bool(len(mesh.faces) == 0 or (mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0))  # noqa: E731
    headers = {stem: (out / f"{stem}.stl").read_bytes()[:80].decode("ascii", "replace").strip() for stem in MAPS}
    result = {"samples": {name: len(p) for name, p in sets.items()}, "maps": {},
              "closed": all(closed(mesh) for mesh in [*maps.values(), *maps_e.values()]), "headers": headers}
    for stem, key in MAPS.items():
        bad = truth[key]
        inside = maps[stem].contains(points)
        inside_e = maps_e[stem].contains(points - [0.0, 0.0, scene.offset])
        escapes = bad & ~inside
        depth = -trimesh.proximity.signed_distance(maps[stem], points[escapes]) if escapes.any() else np.zeros(0)
        stated = summary["over_reach_m"][key]
        loose = np.flatnonzero(inside & ~bad)
        by_surface = labels[loose] == "near_maps"  # just inside a map's surface: the farthest from the set
        checked = np.concatenate([rng.permutation(loose[by_surface])[: args.reach // 2], rng.permutation(loose[~by_surface])])[: args.reach]
        reach = np.array([witness_distance(scene, mss_scene, points[k], key, stated, rng) for k in checked])
        result["maps"][stem] = {
            "non_feasible": int(bad.sum()),
            "outside": {name: int((escapes & (labels == name)).sum()) for name in sets},
            "outside_E": int((bad & ~inside_e).sum()),
            "escape_depth_m": [round(float(d), 6) for d in depth[:20]],
            "escape_points": points[escapes][:20].round(6).tolist(),
            "stated_over_reach_m": stated,
            "feasible_inside": len(loose), "reach_checked": len(checked),
            "max_reach_found_m": float(reach[np.isfinite(reach)].max()) if np.isfinite(reach).any() else None,
            "beyond_stated": int((reach > stated + 1e-9).sum()),
            "farthest_point": points[checked[np.argmax(reach)]].round(6).tolist() if len(checked) else None,
            "volume_map_in_box_m3": round(float(inside[uniform].mean() * box_volume), 4),
            "volume_true_m3": round(float(bad[uniform].mean() * box_volume), 4),
            "volume_map_file_m3": summary["volume_m3"][key],
            "disagree_mss_fast": int((mss_masks[key] != bad).sum()),
            "disagree_mss_reference": int((ref_masks[key] != bad[subset]).sum()),
        }
    result["borderline_margins"] = int((np.abs(truth["margin"]) < 1e-6).sum())
    return result


def print_row(row: dict) -> None:
    print(f"{row['scene']} ({row['kind']}): {row['cables']} cables, f_z {row['f_z']}, rod {row['rod']}", flush=True)
    for command in ("evaluate", "export"):
        if command not in row:
            continue
        entry = row[command]
        if "failed" in entry:
            print(f"  {command}: FAILED after {entry['seconds']} s: {entry['failed']}", flush=True)
            continue
        print(f"  {command} ({entry['seconds']} s): samples {entry['samples']}; all six maps closed: {entry['closed']}", flush=True)
        for stem, m in entry["maps"].items():
            print(f"    {stem:15s} non-feasible {m['non_feasible']:6d}, outside {sum(m['outside'].values())} {m['outside']}, "
                  f"outside _E {m['outside_E']}; over-reach found {m['max_reach_found_m']} of stated {m['stated_over_reach_m']:.4f} "
                  f"({m['reach_checked']} checked, {m['beyond_stated']} beyond); volume in box {m['volume_map_in_box_m3']} "
                  f"vs true {m['volume_true_m3']}; disagree mss fast {m['disagree_mss_fast']}, reference {m['disagree_mss_reference']}",
                  flush=True)
            if m["escape_depth_m"]:
                print(f"      escapes at {m['escape_points'][:5]} depth {m['escape_depth_m'][:5]}", flush=True)


def _cell(m: dict) -> tuple:
    """One map's entries of a table row: non-feasible, escapes, stated and found over-reach, excess volume."""
    found = "none" if m["max_reach_found_m"] is None else f"{m['max_reach_found_m']:.4f}"
    excess = f"{m['volume_map_in_box_m3'] / m['volume_true_m3'] - 1:+.1%}" if m["volume_true_m3"] else "-"
    return (f"{m['non_feasible']:,}", str(sum(m["outside"].values()) + m["outside_E"]), f"{m['stated_over_reach_m']:.4f}", found, excess)


def markdown_rows(rows: list) -> list[str]:
    """One README table row per audited map set (experiments/README.md's columns)."""
    lines = []
    for r in rows:
        for command in ("evaluate", "export"):
            entry = r.get(command)
            if entry is None or "failed" in entry:
                continue
            columns = zip(*(_cell(m) for m in entry["maps"].values()))
            kind = f"{r['cables']}, {'range' if len(r['f_z']) > 1 else 'one f_z'}, {'rod' if r['rod'] else 'no rod'}"
            lines.append(f"| {r['scene']} | {command} | {kind} | {sum(entry['samples'].values()):,} | "
                         + " | ".join(" / ".join(column) for column in columns) + " |")
    return lines


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--kinds", nargs="*", default=["lab", *KINDS], help=f"lab and any of {', '.join(KINDS)}")
    parser.add_argument("--seeds", type=int, default=2, help="random scenes per kind")
    parser.add_argument("--first-seed", type=int, default=0, help="the first random scene's seed")
    parser.add_argument("--uniform", type=int, default=8000, help="uniform D samples per map set (lab: x4)")
    parser.add_argument("--near", type=int, default=4000, help="samples near maps and obstacles per map set (lab: x2)")
    parser.add_argument("--reach", type=int, default=40, help="feasible points inside each map measured for over-reach")
    parser.add_argument("--reference", type=int, default=500, help="points also checked by mss's per-point reference")
    parser.add_argument("--export-seeds", type=int, default=1, help="seeds per kind (from the first) whose export bundle is audited too (the lab's: if >= 1)")
    parser.add_argument("--export-kinds", nargs="*", help="audit export's bundle for these kinds only (default: every kind)")
    parser.add_argument("--json", type=Path, help="write the rows here")
    args = parser.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        runs = [(kind, seed) for seed in range(args.first_seed, args.first_seed + args.seeds) for kind in args.kinds
                if kind != "lab" or seed == args.first_seed]  # every kind once before the next seed
        for kind, seed in runs:
            rng = np.random.default_rng(seed)
            work = Path(folder) / f"{kind}{seed}"
            path = LAB if kind == "lab" else KINDS[kind](work / "scene", seed)
            scale = {"uniform": 4 * args.uniform, "near": 2 * args.near} if kind == "lab" else {}
            export = seed < args.first_seed + args.export_seeds and (args.export_kinds is None or kind in args.export_kinds)
            rows.append(audit_scene(kind, path, work, argparse.Namespace(**vars(args) | scale), rng, export))
            print_row(rows[-1])
            if args.json:
                args.json.write_text(json.dumps(rows, indent=1))
    audited = [r[c] for r in rows for c in ("evaluate", "export") if c in r and "failed" not in r[c]]
    total = sum(sum(entry["samples"].values()) for entry in audited)
    escapes = sum(sum(m["outside"].values()) + m["outside_E"] for entry in audited for m in entry["maps"].values())
    failed = sum("failed" in r[c] for r in rows for c in ("evaluate", "export") if c in r)
    beyond = sum(m["beyond_stated"] for entry in audited for m in entry["maps"].values())
    stated = max((m["stated_over_reach_m"] for entry in audited for m in entry["maps"].values()), default=0.0)
    found = max((m["max_reach_found_m"] or 0.0 for entry in audited for m in entry["maps"].values()), default=0.0)
    print(f"total: {total:,} points on {len(audited)} map sets, {escapes} non-feasible outside their map (D and E); "
          f"over-reach found at most {found:.4f} m, stated at most {stated:.4f} m, {beyond} measured beyond the stated; "
          f"{failed} commands failed", flush=True)
    per_kind = {}
    for r in rows:
        for c in ("evaluate", "export"):
            if c in r and "failed" not in r[c]:
                per_kind[f"{r['kind']} {c}"] = per_kind.get(f"{r['kind']} {c}", 0) + sum(r[c]["samples"].values())
    print("\n".join(markdown_rows(rows)), flush=True)
    print("points per kind: " + ", ".join(f"{k} {v:,}" for k, v in per_kind.items()), flush=True)
    open_maps = sum(not entry["closed"] for entry in audited)
    if open_maps:
        print(f"{open_maps} map sets with a map that is not closed and outward-wound", flush=True)
    return 1 if escapes or failed or open_maps else 0


if __name__ == "__main__":
    sys.exit(main())
