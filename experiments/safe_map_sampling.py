"""Dense sampling of the safe maps that `mss-layout evaluate` writes by default.

For the bundled lab and for random scenes (a rotated box, a tilted non-convex mesh given in
millimetres, 3 to 6 cables, sometimes an f_z range and a coupling rod) this runs the `evaluate`
command, samples random positions of D in the workspace box, and checks them with the per-point
reference (python-fcl per point, the cvxpy/Clarabel LP per point):

- every non-feasible position must lie inside the STL map of its kind (collision_map.stl,
  force_map.stl, infeasible_map.stl; trimesh `contains`);
- a feasible position inside a map should have a non-feasible position within the over-reach
  stated in summary.json: looked for along the margin's gradient (force) and among random points
  of that ball (the fast check), for up to --search points per map and scene.

    python experiments/safe_map_sampling.py                      # lab 100,000 + 4 scenes x 25,000
    python experiments/safe_map_sampling.py --lab 2000 --scenes 1 --per-scene 2000   # a quick look
"""

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import trimesh
import yaml

from mss.evaluate import check_points
from mss.safe_force import probe_witnesses
from mss.scene import load_scene

ROOT = Path(__file__).resolve().parents[1]
LAB = ROOT / "scenes" / "oos_lab" / "scene.yaml"
MAPS = {"collision_map": "collision_infeasible", "force_map": "force_infeasible", "infeasible_map": "infeasible"}
BALL_SAMPLES = 400  # random points per ball of the local search


def random_scene(folder: Path, seed: int) -> Path:
    """A 2 m x 2 m x 1.3 m workspace with a rotated box and a tilted U-channel (mm, scaled)."""
    rng = np.random.default_rng(seed)
    (folder / "meshes").mkdir(parents=True, exist_ok=True)
    parts = [trimesh.creation.box([600, 100, 400]).apply_translation(offset) for offset in ([0, -250, 0], [0, 250, 0])]
    parts.append(trimesh.creation.box([600, 600, 100]).apply_translation([0, 0, -250]))
    trimesh.boolean.union(parts, engine="manifold").export(folder / "meshes" / "channel.stl")
    count = 3 + seed % 4
    angles = np.sort(rng.uniform(0, 2 * np.pi, count)) if count > 3 else np.array([0.3, 2.4, 4.4])
    low = float(rng.uniform(400, 500))
    mss = {
        "pulleys": [{"name": f"p{i}", "position": [float(1 + 2.2 * np.cos(a)), float(1 + 2.2 * np.sin(a)), float(rng.uniform(2.8, 3.4))]}
                    for i, a in enumerate(angles)],
        "cable_diameter": 0.02, "platform_diameter": 0.05, "coupling_offset": 0.3,
        "tension_limits": [50.0, 800.0],
        "suspension_force": [low, low + 150.0] if seed % 2 == 0 else low,
        "cable_length_limits": [0.1, 4.0],
    }
    if seed % 3 != 1:
        mss["coupling_diameter"] = 0.04
    scene = {
        "name": f"random-{seed}", "mss": mss,
        "workspace": {"min": [0.0, 0.0, 0.5], "max": [2.0, 2.0, 1.8], "spacing": [0.25, 0.25, 0.25]},
        "obstacles": [
            {"name": "crate", "box": [0.5, 0.3, 0.6],
             "pose": {"xyz": [float(rng.uniform(0.3, 0.7)), 1.5, 0.3], "rpy": [0.0, 0.2, float(rng.uniform(0, 3))]}},
            {"name": "channel", "mesh": "meshes/channel.stl", "scale": 0.001,
             "pose": {"xyz": [1.4, float(rng.uniform(0.5, 0.8)), 0.6],
                      "rpy": [float(rng.uniform(-0.6, 0.6)), float(rng.uniform(-0.6, 0.6)), float(rng.uniform(0, 3))]}},
        ],
    }
    path = folder / "scene.yaml"
    path.write_text(yaml.safe_dump(scene, sort_keys=False))
    return path


def non_feasible(result) -> dict:
    return {"collision_infeasible": ~result.collision_free, "force_infeasible": ~result.force_feasible, "infeasible": ~result.feasible}


def has_witness(scene, point, reach: float, key: str, rng) -> bool:
    """A non-feasible position of kind `key` within `reach` [m] of `point` (fast check)?"""
    candidates = [point[None]]
    offsets = rng.normal(size=(BALL_SAMPLES, 3))
    offsets *= (reach * rng.random(BALL_SAMPLES) ** (1 / 3) / np.linalg.norm(offsets, axis=1))[:, None]
    candidates.append(point + offsets)
    if key != "collision_infeasible":
        witness = probe_witnesses(scene.mss, point[None])[0]
        if np.isfinite(witness).all() and np.linalg.norm(witness - point) <= reach:
            candidates.append(witness[None])
    return bool(non_feasible(check_points(scene, np.concatenate(candidates)))[key].any())


def sample_scene(scene_path: Path, samples: int, search: int, seed: int) -> dict:
    scene = load_scene(scene_path)
    with tempfile.TemporaryDirectory() as out:
        started = time.perf_counter()
        run = subprocess.run([sys.executable, "-m", "layout_opt.cli", "evaluate", str(scene_path), "--out", out],
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        if run.returncode != 0:
            return {"scene": scene.name, "failed": (run.stderr.strip().splitlines() or ["?"])[-1]}
        evaluate_seconds = time.perf_counter() - started
        summary = json.loads((Path(out) / "summary.json").read_text())["safe_maps"]
        maps = {stem: trimesh.load_mesh(Path(out) / f"{stem}.stl") for stem in MAPS}
    rng = np.random.default_rng(seed)
    low, high = np.asarray(scene.workspace.min, float), np.asarray(scene.workspace.max, float)
    points = low + rng.random((samples, 3)) * (high - low)
    started = time.perf_counter()
    reference = non_feasible(check_points(scene, points, "reference"))
    reference_seconds = time.perf_counter() - started
    fast = non_feasible(check_points(scene, points))
    row = {"scene": scene.name, "cables": len(scene.mss.pulleys), "f_z": list(scene.mss.suspension_force_range),
           "rod": scene.mss.coupling_diameter is not None, "samples": samples, "evaluate_s": round(evaluate_seconds, 1),
           "reference_s": round(reference_seconds, 1), "maps": {}}
    for stem, key in MAPS.items():
        inside = maps[stem].contains(points)
        reach = summary["over_reach_m"][key]
        feasible_inside = np.flatnonzero(inside & ~fast[key])
        checked = feasible_inside[:search]
        found = sum(has_witness(scene, points[k], reach, key, rng) for k in checked)
        row["maps"][stem] = {
            "non_feasible": int(reference[key].sum()), "outside": int((reference[key] & ~inside).sum()),
            "over_reach_m": reach, "triangles": len(maps[stem].faces), "volume_m3": summary["volume_m3"][key],
            "feasible_inside": len(feasible_inside), "checked": len(checked), "witness_found": int(found),
        }
    return row


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lab", type=int, default=100_000, help="random D positions on the bundled lab")
    parser.add_argument("--scenes", type=int, default=4, help="random scenes (3, 4, 5, 6 cables, ...)")
    parser.add_argument("--per-scene", type=int, default=25_000, help="random D positions per random scene")
    parser.add_argument("--search", type=int, default=300, help="feasible points inside a map searched for a witness, per map and scene")
    parser.add_argument("--json", type=Path, help="also write the rows here")
    args = parser.parse_args(argv)
    rows, failed = [], []

    def run(path: Path, samples: int, seed: int) -> None:
        row = sample_scene(path, samples, args.search, seed)
        if "failed" in row:
            failed.append(row)
            print(f"{row['scene']}: evaluate failed ({row['failed']}); skipped", flush=True)
            return
        rows.append(row)
        print(f"{row['scene']}: {row['cables']} cables, f_z {row['f_z']}, rod {row['rod']}, {samples:,} samples "
              f"(evaluate {row['evaluate_s']} s, reference {row['reference_s']} s)", flush=True)
        for stem, m in row["maps"].items():
            print(f"  {stem:15s} non-feasible {m['non_feasible']:6d}, outside the map {m['outside']}; over-reach "
                  f"{m['over_reach_m']:.4f} m; feasible inside {m['feasible_inside']}, searched {m['checked']}, "
                  f"witness within the over-reach {m['witness_found']}; {m['triangles']:,} triangles, {m['volume_m3']:.3f} m^3", flush=True)

    if args.lab:
        run(LAB, args.lab, 0)
    with tempfile.TemporaryDirectory() as folder:
        for seed in range(3 * args.scenes):  # a scene whose evaluate fails is replaced by the next seed's
            if len(rows) - bool(args.lab and rows and rows[0]["scene"] == "oos-lab") >= args.scenes:
                break
            run(random_scene(Path(folder) / f"scene{seed}", seed), args.per_scene, seed)
    total = sum(r["samples"] for r in rows)
    outside = sum(m["outside"] for r in rows for m in r["maps"].values())
    missing = sum(m["checked"] - m["witness_found"] for r in rows for m in r["maps"].values())
    print(f"total: {total:,} samples on {len(rows)} scenes, {outside} non-feasible outside their map, "
          f"{missing} searched feasible points without a witness found; {len(failed)} scenes where evaluate failed")
    if args.json:
        args.json.write_text(json.dumps({"rows": rows, "failed": failed}, indent=1))
    return 1 if outside else 0


if __name__ == "__main__":
    sys.exit(main())
