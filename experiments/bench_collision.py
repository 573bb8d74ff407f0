"""Time the fast and the reference collision check on the paper's workspace grid.

Run: python experiments/bench_collision.py [--scene scenes/oos_lab/scene.yaml] [--no-reference]
Without --scene: 4 pulleys at the paper's corners, a box table, a satellite-like union of boxes
(about 1 x 1 x 2 m, a mesh) and a cylinder pillar. Prints the first (cold: builds the per-mesh
caches) and best warm time of `collisions`, per obstacle, the reference time measured once in
this run, the ratio, and whether the two results agree on every point.
"""

import argparse
import tempfile
from pathlib import Path

import numpy as np
import trimesh

from mss.collision import collisions, collisions_reference, obstacle_collisions
from mss.grid import workspace_grid
from mss.scene import MSS, Obstacle, Pose, Pulley, Scene, Workspace, load_scene
from mss.timing import timed

PULLEYS = [(-0.5, -0.5, 3.5), (6.0, -0.5, 3.5), (6.0, 5.5, 3.5), (-0.5, 5.5, 3.5)]


def satellite_mesh(folder: Path) -> Path:
    """A non-convex satellite mock-up: stand, bus and a thin solar wing, unioned (manifold3d)."""
    stand = trimesh.creation.box((0.3, 0.3, 0.6))
    stand.apply_translation((0.0, 0.0, 0.3))
    bus = trimesh.creation.box((1.0, 1.0, 1.2))
    bus.apply_translation((0.0, 0.0, 1.2))
    wing = trimesh.creation.box((0.3, 2.6, 0.05))
    wing.apply_translation((0.0, 0.0, 1.5))
    union = trimesh.boolean.union([stand, bus, wing], engine="manifold")
    path = folder / "satellite.stl"
    union.export(path)
    return path


def benchmark_scene(folder: Path) -> Scene:
    mss = MSS(
        pulleys=[Pulley(name=f"p{i + 1}", position=p) for i, p in enumerate(PULLEYS)],
        cable_diameter=0.02,
        platform_diameter=0.05,
        coupling_offset=0.35,
        tension_limits=(50.0, 800.0),
        suspension_force=500.0,
    )
    workspace = Workspace(min=(0.0, 0.0, 0.5), max=(5.5, 5.0, 3.0), spacing=(0.25, 0.25, 0.05))
    obstacles = [
        Obstacle(name="table", box=(1.2, 0.8, 0.9), pose=Pose(xyz=(1.0, 4.2, 0.45), rpy=(0.0, 0.0, 0.3))),
        Obstacle(name="satellite", mesh=satellite_mesh(folder), pose=Pose(xyz=(3.0, 2.5, 0.0), rpy=(0.0, 0.0, 0.2))),
        Obstacle(name="pillar", cylinder={"radius": 0.25, "length": 1.2}, pose=Pose(xyz=(1.2, 2.5, 0.6))),
    ]
    return Scene(name="bench-collision", mss=mss, workspace=workspace, obstacles=obstacles)


def report(scene: Scene, reference: bool) -> None:
    points = workspace_grid(scene.workspace).points
    print(f"scene {scene.name}: {len(points)} grid points, {len(scene.mss.pulleys)} pulleys, "
          f"{len(scene.obstacles)} obstacles ({', '.join(o.kind for o in scene.obstacles)})")
    _, cold, _ = timed(lambda: collisions(scene, points))
    fast, warm, _ = timed(lambda: collisions(scene, points), repeats=10)
    print(f"  collisions: cold {cold * 1e3:.1f} ms (builds per-mesh caches), warm {warm * 1e3:.1f} ms")
    for obstacle in scene.obstacles:
        column, seconds, _ = timed(lambda: obstacle_collisions(obstacle, scene.mss, points), repeats=10)
        print(f"    {obstacle.name:18s} {obstacle.kind:8s} {seconds * 1e3:6.1f} ms  blocks {int((column >= 0).sum())}")
    print(f"  collision-free fraction {fast.collision_free.mean():.4f}")
    if reference:
        slow, seconds, _ = timed(lambda: collisions_reference(scene, points))
        same = np.ones(len(points), dtype=bool)
        for name in fast._fields:
            a, b = getattr(fast, name), getattr(slow, name)
            same &= (a == b).all(axis=1) if a.ndim == 2 else a == b
        print(f"  collisions_reference: {seconds:.2f} s ({seconds / len(points) * 1e6:.0f} us per point); "
              f"fast is {seconds / warm:.0f}x faster; results differ on {int((~same).sum())} points")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scene", type=Path, help="a scene.yaml instead of the built-in benchmark scene")
    parser.add_argument("--no-reference", action="store_true", help="skip the (slow) reference")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        scene = load_scene(args.scene) if args.scene else benchmark_scene(Path(folder))
        report(scene, not args.no_reference)


if __name__ == "__main__":
    main()
