"""Time the fast evaluator against the paper's per-point reference, and show how its cost grows.

Run: mss-layout bench [SCENE] [--quick] [--no-scaling] [--repeats N] [--max-points N]
     python -m mss.bench ...; python experiments/bench_evaluator.py ...   (the same code)
SCENE defaults to the repository's scenes/oos_lab/scene.yaml (the paper's grid, 24,633 points)
when run from a checkout; an installed copy needs SCENE.

In one run, on this machine, with wall-clock times:
1. The paper's grid: the reference (`evaluate(scene, "reference")`: one cvxpy/Clarabel LP and one
   FCL query per part and obstacle per point) against the fast path (`evaluate(scene)`): cold
   (the first call of the process builds the per-mesh structures and the grid's blocks) and warm
   (the smallest of --repeats calls), points per second, the ratio reference/fast, the same with
   the STL maps made (`mss.maps.map_meshes`, timed warm and added to both sides), and how well the
   two maps agree: the share of equal points, and for the points that differ how far they are
   from a boundary (the reference re-run with every radius 1 mm smaller and larger: a point whose
   verdict flips is within about 1 mm of a contact boundary; the distance to the nearest grid
   point of the other class; the tension margin there). With --quick the reference runs on 2,000
   random grid points and its full cost is extrapolated (the output says so).
   The same safe maps on the scene's MSS and workspace with tilted non-convex meshes (a torus, a
   U-channel and a drilled bracket in millimetres, `mss.bench_scenes`), their share of that
   scene's reference (extrapolated from 2,000 points) against the lab's share.
2. Search reuse: `Evaluator` while only `mockup_satellite` (or the first mesh obstacle) moves, in
   candidates per second, against a fresh `evaluate` per candidate.
3. Scaling: the fast path on grids of 10^3 .. 10^6 points (the scene's spacing scaled) and with
   the moving obstacle replaced by an icosphere of 80 .. 81,920 triangles, each case in its own
   subprocess so that peak memory (VmHWM, the peak RSS) does not mix; time by stage (kinematics, tension,
   collision, meshing = the STL maps), the smallest of several warm calls, and the cold call.
The machine is shared and noisy: every warm figure is the minimum of repeats, and every ratio
is taken between figures measured in this same run.
"""

import argparse
import json
import math
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from .timing import timed

DEFAULT_SCENE = Path(__file__).resolve().parents[1] / "scenes" / "oos_lab" / "scene.yaml"  # in a checkout
QUICK_POINTS = 2000
GRID_TARGETS = (1_000, 10_000, 100_000, 1_000_000)
ICOSPHERE_SUBDIVISIONS = (1, 2, 3, 4, 5, 6)  # 80 .. 81,920 triangles
SEARCH_CANDIDATES = 40
RADIUS_CHANGE = 0.001  # [m] the re-check of disagreeing points


def resized(scene, change: float):
    """`scene` with cable, platform and rod diameters grown by 2 * `change` [m]."""
    mss = scene.mss
    update = {"cable_diameter": mss.cable_diameter + 2 * change, "platform_diameter": mss.platform_diameter + 2 * change}
    if mss.coupling_diameter is not None:
        update["coupling_diameter"] = mss.coupling_diameter + 2 * change
    return scene.model_copy(update={"mss": mss.model_copy(update=update)})


def moving_obstacle(scene) -> str | None:
    names = [o.name for o in scene.obstacles]
    if "mockup_satellite" in names:
        return "mockup_satellite"
    meshes = [o.name for o in scene.obstacles if o.kind == "mesh"]
    return meshes[0] if meshes else (names[0] if names else None)


# --- 1. the paper's grid ---------------------------------------------------------------------


def paper_grid(scene_path: Path, quick: bool, repeats: int, out) -> dict:
    from mss.evaluate import check_points, evaluate
    from mss.maps import map_meshes
    from mss.scene import load_scene

    scene = load_scene(scene_path)
    cold_maps, cold, _ = timed(lambda: evaluate(scene))
    fast, warm, warm_median = timed(lambda: evaluate(scene), repeats)
    n = len(fast.points)
    _, meshing, _ = timed(lambda: map_meshes(fast, coupling_offset=scene.mss.coupling_offset), repeats)
    fast_stages = dict(fast.timings)
    out(f"scene {scene.name} ({scene_path}): {n:,} grid points {fast.grid.shape}, {len(scene.mss.pulleys)} cables, "
        f"{len(scene.obstacles)} obstacles ({_triangles(scene):,} mesh triangles)")
    out(f"  fast      cold {cold * 1e3:8.1f} ms   (first call: builds per-mesh structures and the grid's blocks)")
    out(f"  fast      warm {warm * 1e3:8.1f} ms   (min of {repeats}; median {warm_median * 1e3:.1f} ms)  "
        f"{n / warm:,.0f} points/s   stages: " + ", ".join(f"{k} {v * 1e3:.1f}" for k, v in fast_stages.items()) + " ms")
    out(f"  STL maps       {meshing * 1e3:8.1f} ms   (map_meshes: 3 maps for D + 3 for E, min of {repeats})")

    rng = np.random.default_rng(0)
    if quick and n > QUICK_POINTS:
        subset = np.sort(rng.choice(n, size=QUICK_POINTS, replace=False))
        reference, seconds, _ = timed(lambda: check_points(scene, fast.points[subset], "reference"))
        reference_seconds = seconds * n / len(subset)
        how = f"EXTRAPOLATED from {len(subset):,} random grid points ({seconds:.2f} s measured)"
    else:
        subset = np.arange(n)
        reference, reference_seconds, _ = timed(lambda: evaluate(scene, "reference"))
        how = "measured on every grid point"
    out(f"  reference      {reference_seconds:8.2f} s    {how}; {n / reference_seconds:,.0f} points/s")
    ratio, ratio_cold = reference_seconds / warm, reference_seconds / cold
    ratio_maps = (reference_seconds + meshing) / (warm + meshing)
    out(f"  ratio reference/fast: {ratio:,.0f}x warm (target 1000x), {ratio_cold:,.0f}x cold; "
        f"with the STL maps on both sides {ratio_maps:,.0f}x (target 300x)")
    safe = safe_map_time(scene, reference_seconds, out)
    agreement = _agreement(scene, fast, reference, subset, out)
    return {
        "safe_maps": safe,
        "points": n, "fast_cold_s": cold, "fast_warm_s": warm, "fast_warm_median_s": warm_median,
        "meshing_s": meshing, "reference_s": reference_seconds, "reference_extrapolated": len(subset) < n,
        "ratio": ratio, "ratio_cold": ratio_cold, "ratio_with_maps": ratio_maps, "stages_ms": {k: v * 1e3 for k, v in fast_stages.items()},
        **agreement,
    }


def safe_map_time(scene, reference_seconds: float, out) -> dict:
    """The safe maps (`mss.safe_maps`, what evaluate writes by default) once, cold, as a share of
    the reference measured in this run."""
    from .safe_maps import safe_maps

    safe, seconds, _ = timed(lambda: safe_maps(scene))
    share = seconds / reference_seconds
    out(f"  safe maps      {seconds:8.2f} s    {share:.2f} of the reference's time (target <= 0.10); stages: "
        + ", ".join(f"{k} {v:.2f}" for k, v in safe.timings.items()) + " s")
    out("  safe maps: over-reach " + ", ".join(f"{k} {v:.4f} m" for k, v in safe.over_reach.items())
        + "; volumes " + ", ".join(f"{k} {v:.3f} m^3" for k, v in safe.volumes.items())
        + f"; peak memory of this process {peak_rss_mb():,.0f} MB")
    triangles = {stem: len(mesh.faces) for stem, mesh in safe.meshes_d.items()}
    out("  safe maps: triangles " + ", ".join(f"{k} {v:,}" for k, v in triangles.items()))
    return {"seconds": seconds, "share_of_reference": share, "timings_s": dict(safe.timings),
            "over_reach_m": dict(safe.over_reach), "volume_m3": safe.volumes, "triangles": triangles}


def tilted_meshes(base: Path, lab_share: float, out) -> dict:
    """The safe maps' share of the reference on `base`'s MSS and workspace with tilted non-convex
    meshes (`mss.bench_scenes`), against the lab's share measured in this run (target <= 2x)."""
    from mss.bench_scenes import tilted_mesh_scene
    from mss.evaluate import check_points, evaluate
    from mss.scene import load_scene
    from mss.solids import SolidError

    with tempfile.TemporaryDirectory() as folder:
        scene = load_scene(tilted_mesh_scene(base, Path(folder)))
        points = evaluate(scene).points
        subset = np.random.default_rng(0).choice(len(points), size=min(QUICK_POINTS, len(points)), replace=False)
        _, seconds, _ = timed(lambda: check_points(scene, points[subset], "reference"))
        reference_seconds = seconds * len(points) / len(subset)
        out(f"scene {scene.name} ({', '.join(o.name for o in scene.obstacles)}; {_triangles(scene):,} mesh triangles, tilted): "
            f"reference {reference_seconds:.2f} s EXTRAPOLATED from {len(subset):,} random grid points")
        start = time.perf_counter()
        try:
            safe = safe_map_time(scene, reference_seconds, out)
        except SolidError as error:  # a known failure of the exact collision map, reported as a figure
            seconds = time.perf_counter() - start
            out(f"  safe maps FAILED after {seconds:.2f} s ({seconds / reference_seconds:.2f} of the reference's time): {error}")
            return {"failed": str(error), "seconds": seconds, "reference_s": reference_seconds}
    ratio = safe["share_of_reference"] / lab_share
    out(f"  tilted meshes: the safe maps' share of the reference is {ratio:.2f}x the lab's (target <= 2x)")
    return {**safe, "reference_s": reference_seconds, "ratio_to_lab_share": ratio}


def _triangles(scene) -> int:
    return sum(len(o.local_mesh().faces) for o in scene.obstacles if o.kind == "mesh")


def _agreement(scene, fast, reference, subset, out) -> dict:
    from mss.evaluate import check_points

    quick = len(subset) < len(fast.points)
    where = "on the subset" if quick else "on the whole grid"
    keys = ("collision_free", "force_feasible", "kinematic_ok", "feasible")
    equal = {key: float(np.mean(getattr(fast, key)[subset] == getattr(reference, key))) for key in keys}
    same_cause = (fast.collision.blocking_part[subset] == reference.collision.blocking_part) & (
        fast.collision.blocking_obstacle[subset] == reference.collision.blocking_obstacle
    )
    out(f"  agreement {where}: " + ", ".join(f"{k} {v:.4%}" for k, v in equal.items())
        + f"; first collision (part and obstacle) {same_cause.mean():.4%}")
    margin_fast, margin_ref = fast.tension_margin[subset], reference.tension_margin
    clear = np.isfinite(margin_ref) & (np.abs(margin_ref) > 1e-3)
    margin_error = float(np.max(np.abs(margin_fast[clear] - margin_ref[clear]), initial=0.0))
    out(f"  tension margin: max |fast - reference| = {margin_error:.2e} N where |margin| > 1e-3 N")
    differ = ~(fast.collision_free[subset] == reference.collision_free) | ~same_cause
    rows = subset[differ]
    flips = 0
    if len(rows):
        points = fast.points[rows]
        flipped = np.zeros(len(rows), dtype=bool)
        for change in (-RADIUS_CHANGE, RADIUS_CHANGE):
            result = check_points(resized(scene, change), points, "reference").collision
            flipped |= (result.collision_free != reference.collision_free[differ]) | (
                result.blocking_part != reference.collision.blocking_part[differ])
        flips = int(flipped.sum())
        whole = fast if quick else reference  # the quick reference has the subset only
        distance = _distance_to_other_class(whole.collision_free.reshape(fast.grid.shape), fast.grid.spacing)
        distance = distance[np.unravel_index(rows, fast.grid.shape)]
        out(f"  collision verdicts differ on {len(rows)} points; {flips} of them change in the reference when every radius "
            f"changes by +-{RADIUS_CHANGE * 1e3:.0f} mm (within ~1 mm of a contact boundary); distance to the nearest grid "
            f"point of the other class: max {distance.max():.3f} m")
    else:
        out("  collision verdicts (free, first part, first obstacle) equal on every point")
    force_differ = fast.force_feasible[subset] != reference.force_feasible
    if force_differ.any():
        out(f"  force verdicts differ on {int(force_differ.sum())} points, |reference margin| there <= "
            f"{np.abs(margin_ref[force_differ]).max():.2e} N")
    else:
        out("  force verdicts equal on every point")
    return {"equal": equal, "first_collision_equal": float(same_cause.mean()), "margin_error_N": margin_error,
            "collision_differ": int(len(rows)), "collision_differ_near_boundary": flips,
            "force_differ": int(force_differ.sum())}


def _distance_to_other_class(mask: np.ndarray, spacing) -> np.ndarray:
    """[m] per grid point, the distance to the nearest grid point where `mask` differs."""
    from scipy import ndimage

    to_false = ndimage.distance_transform_edt(mask, sampling=spacing)
    to_true = ndimage.distance_transform_edt(~mask, sampling=spacing)
    return np.where(mask, to_false, to_true)


# --- 2. search reuse -----------------------------------------------------------------------------


def search_reuse(scene_path: Path, out) -> dict:
    from mss.evaluate import Evaluator, evaluate
    from mss.scene import load_scene

    scene = load_scene(scene_path)
    name = moving_obstacle(scene)
    if name is None:
        out("search reuse: the scene has no obstacle to move")
        return {}
    rng = np.random.default_rng(1)
    low, high = np.array(scene.workspace.min), np.array(scene.workspace.max)
    z = scene.obstacle(name).pose.xyz[2]
    poses = [((float(x), float(y), z), (0.0, 0.0, float(yaw)))
             for x, y, yaw in zip(rng.uniform(low[0] + 1, high[0] - 1, SEARCH_CANDIDATES),
                                  rng.uniform(low[1] + 1, high[1] - 1, SEARCH_CANDIDATES),
                                  rng.uniform(-math.pi, math.pi, SEARCH_CANDIDATES))]
    candidates = [scene.with_obstacle_pose(name, xyz, rpy) for xyz, rpy in poses]
    evaluator = Evaluator()
    evaluator.evaluate(scene)  # the static obstacles' columns and the tension field
    evaluate(scene)
    start = time.perf_counter()
    reused = [evaluator.evaluate(candidate) for candidate in candidates]
    reuse_seconds = time.perf_counter() - start
    start = time.perf_counter()
    fresh = [evaluate(candidate) for candidate in candidates[:10]]
    fresh_seconds = (time.perf_counter() - start) / 10 * len(candidates)
    same = all(np.array_equal(a.feasible, b.feasible) and np.array_equal(a.collision.blocking_part, b.collision.blocking_part)
               for a, b in zip(reused, fresh))
    rate, fresh_rate = len(candidates) / reuse_seconds, len(candidates) / fresh_seconds
    out(f"search reuse: moving {name} over {len(candidates)} random poses: Evaluator {rate:,.0f} candidates/s "
        f"({reuse_seconds / len(candidates) * 1e3:.1f} ms each), fresh evaluate {fresh_rate:,.0f} candidates/s; "
        f"reused equals fresh: {same}; cache hits {evaluator.hits}")
    return {"moving": name, "candidates_per_s": rate, "fresh_candidates_per_s": fresh_rate, "reuse_equals_fresh": same}


# --- 3. scaling ----------------------------------------------------------------------------------


def peak_rss_mb() -> float:
    """Peak resident memory [MB] of this process since it started (Linux VmHWM: unlike
    ru_maxrss it does not carry the parent's peak over the fork and exec)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def spacing_for(workspace, target: int) -> tuple[float, float, float]:
    """The scene's spacing scaled by one factor so that the grid has about `target` points."""
    from mss.grid import grid_counts

    base = np.array(workspace.spacing, dtype=float)
    low, high = 1e-3, 1e3
    for _ in range(100):
        factor = math.sqrt(low * high)
        count = int(np.prod(grid_counts(workspace.min, workspace.max, base * factor)))
        low, high = (factor, high) if count > target else (low, factor)
    return tuple(float(v) for v in base * math.sqrt(low * high))


def run_case(case: dict) -> dict:
    """One scaling case, in this (fresh) process: cold call, warm repeats, stages, peak RSS."""
    import trimesh

    from mss.evaluate import evaluate
    from mss.maps import map_meshes
    from mss.scene import Workspace, load_scene

    scene = load_scene(case["scene"])
    if case["kind"] == "grid":
        workspace = scene.workspace
        spacing = spacing_for(workspace, case["target"])
        scene = scene.model_copy(update={"workspace": Workspace(min=workspace.min, max=workspace.max, spacing=spacing)})
    else:
        name = moving_obstacle(scene)
        old = scene.obstacle(name)
        sphere = trimesh.creation.icosphere(subdivisions=case["subdivisions"], radius=1.0)
        path = Path(case["folder"]) / f"icosphere_{case['subdivisions']}.stl"
        sphere.export(path)
        replacement = old.model_copy(update={"mesh": path, "scale": None, "pose": old.pose.model_copy(update={"xyz": (old.pose.xyz[0], old.pose.xyz[1], 1.2)})})
        scene = scene.model_copy(update={"obstacles": [replacement if o.name == name else o for o in scene.obstacles]})
    baseline_mb = peak_rss_mb()
    moving_triangles = len(scene.obstacle(moving_obstacle(scene)).local_mesh().faces) if case["kind"] == "triangles" else None
    start = time.perf_counter()
    maps = evaluate(scene)
    cold = time.perf_counter() - start
    repeats = case["repeats"]
    best = None
    for _ in range(repeats):
        start = time.perf_counter()
        maps = evaluate(scene)
        middle = time.perf_counter()
        map_meshes(maps, coupling_offset=scene.mss.coupling_offset)
        end = time.perf_counter()
        stages = dict(maps.timings, meshing=end - middle)
        if best is None or middle - start < best[0]:
            best = (middle - start, stages)
    return {
        **{k: v for k, v in case.items() if k != "folder"},
        "points": len(maps.points), "triangles": _triangles(scene), "cold_s": cold, "warm_s": best[0],
        "stages_s": best[1], "baseline_rss_mb": baseline_mb, "peak_rss_mb": peak_rss_mb(),
        "moving_triangles": moving_triangles,
    }


def scaling(scene_path: Path, out, quick: bool, max_points: int | None = None) -> list[dict]:
    """The scaling table; grids above `max_points` (and so above --max-points) are skipped."""
    targets = [t for t in GRID_TARGETS if max_points is None or t <= max_points]
    if len(targets) < len(GRID_TARGETS):
        out(f"  grids above --max-points {max_points:,} skipped")
    cases = [{"kind": "grid", "target": t, "repeats": 3 if t >= 1_000_000 else 10} for t in targets]
    cases += [{"kind": "triangles", "subdivisions": s, "repeats": 10} for s in ICOSPHERE_SUBDIVISIONS]
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        for case in cases:
            case = {**case, "scene": str(scene_path), "folder": folder}
            if quick:
                case["repeats"] = max(2, case["repeats"] // 3)
            done = subprocess.run([sys.executable, "-m", "mss.bench", "--case", json.dumps(case)], capture_output=True, text=True, check=False)
            if done.returncode != 0:
                out(f"  case {case} failed:\n{done.stderr[-2000:]}")
                continue
            rows.append(json.loads(done.stdout.strip().splitlines()[-1]))
    out("scaling of the fast path (each case in its own process; warm = min of repeats; peak = VmHWM of the process, "
        "imports included; base = after imports and loading the scene):")
    header = (f"  {'case':<22} {'points':>10} {'triangles':>10} {'cold s':>8} {'warm ms':>9} {'us/point':>9} "
              f"{'kinem ms':>9} {'tension ms':>10} {'collis ms':>10} {'mesh ms':>8} {'peak MB':>8} {'base MB':>8}")
    out(header)
    for row in rows:
        stages = row["stages_s"]
        label = f"grid ~{row['target']:,}" if row["kind"] == "grid" else f"icosphere {row['moving_triangles']:,} tri"
        out(f"  {label:<22} {row['points']:>10,} {row['triangles']:>10,} {row['cold_s']:>8.2f} {row['warm_s'] * 1e3:>9.1f} "
            f"{row['warm_s'] / row['points'] * 1e6:>9.2f} {stages.get('kinematics', 0) * 1e3:>9.1f} {stages.get('tension', 0) * 1e3:>10.1f} "
            f"{stages.get('collision', 0) * 1e3:>10.1f} {stages.get('meshing', 0) * 1e3:>8.1f} {row['peak_rss_mb']:>8.0f} "
            f"{row['baseline_rss_mb']:>8.0f}")
    grid_rows = [r for r in rows if r["kind"] == "grid"]
    if len(grid_rows) >= 2:
        first, last = grid_rows[1 if len(grid_rows) > 2 else 0], grid_rows[-1]
        slope = math.log(last["warm_s"] / first["warm_s"]) / math.log(last["points"] / first["points"])
        out(f"  time ~ points^{slope:.2f} from {first['points']:,} to {last['points']:,} points (1.00 = linear; the "
            f"smallest grid is dominated by fixed per-call costs); largest grid {last['warm_s']:.2f} s warm (target < 2 s), "
            f"peak {last['peak_rss_mb']:.0f} MB (target < 1,500 MB)")
    mesh_rows = [r for r in rows if r["kind"] == "triangles"]
    if len(mesh_rows) >= 2:
        first, last = mesh_rows[0], mesh_rows[-1]
        out(f"  moving obstacle {first['moving_triangles']:,} -> {last['moving_triangles']:,} triangles (scene "
            f"{first['triangles']:,} -> {last['triangles']:,}): warm time x{last['warm_s'] / first['warm_s']:.2f} "
            f"(target <= 3x), collision stage x{last['stages_s']['collision'] / first['stages_s']['collision']:.2f}; "
            f"cold x{last['cold_s'] / first['cold_s']:.1f} (per-mesh structures, built once per mesh)")
    return rows


def run(scene_path: Path = DEFAULT_SCENE, quick: bool = False, with_scaling: bool = True, repeats: int = 20, out=print,
        max_points: int | None = None) -> dict:
    scene_path = Path(scene_path).resolve()
    report = {"paper_grid": paper_grid(scene_path, quick, repeats, out)}
    report["tilted_meshes"] = tilted_meshes(scene_path, report["paper_grid"]["safe_maps"]["share_of_reference"], out)
    report["search"] = search_reuse(scene_path, out)
    if with_scaling:
        report["scaling"] = scaling(scene_path, out, quick, max_points)
    return report


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scene", nargs="?", type=Path, default=DEFAULT_SCENE, help="scene YAML (default: the bundled lab)")
    parser.add_argument("--quick", action="store_true", help=f"reference on {QUICK_POINTS:,} random points, extrapolated; fewer repeats")
    parser.add_argument("--no-scaling", action="store_true", help="skip the scaling table")
    parser.add_argument("--repeats", type=int, default=20, help="warm calls per timing (the minimum is reported)")
    parser.add_argument("--json", type=Path, help="also write the figures to this JSON file")
    parser.add_argument("--max-points", type=int, help="skip scaling grids larger than this")
    parser.add_argument("--case", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.case:
        print(json.dumps(run_case(json.loads(args.case))))
        return 0
    report = run(args.scene, args.quick, not args.no_scaling, args.repeats, max_points=args.max_points)
    if args.json:
        args.json.write_text(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
