"""Random scenes for the safe-map audit (`safe_map_audit.py`), one kind each, seeded.

Each writes scene.yaml (and its meshes) into a folder and returns the path. The kinds cover what
hidden scenes may hold: tilted non-convex meshes given in millimetres (a torus, a U-channel),
scaled and rotated; boxes, cylinders and spheres, rotated; 3 to 6 cables; an f_z range; the
coupling rod; obstacles that cross the workspace box's faces; tiny (millimetres) and huge ones;
edge cases of the file format (`odd`).
"""

from pathlib import Path

import numpy as np
import trimesh
import yaml


def _channel_mm() -> trimesh.Trimesh:
    parts = [trimesh.creation.box([600, 100, 400]).apply_translation(o) for o in ([0, -250, 0], [0, 250, 0])]
    parts.append(trimesh.creation.box([600, 600, 100]).apply_translation([0, 0, -250]))
    return trimesh.boolean.union(parts, engine="manifold")


def _pulleys(rng, count: int, centre, radius: float, height) -> list:
    angles = np.sort(rng.uniform(0, 2 * np.pi, count))
    while np.diff(np.concatenate([angles, [angles[0] + 2 * np.pi]])).max() > 0.9 * np.pi:  # keep D inside their hull
        angles = np.sort(rng.uniform(0, 2 * np.pi, count))
    return [{"name": f"p{i}", "position": [float(centre[0] + radius * np.cos(a)), float(centre[1] + radius * np.sin(a)),
                                          float(rng.uniform(*height))]} for i, a in enumerate(angles)]


def _pose(rng, xyz, tilt: float = 0.0) -> dict:
    return {"xyz": [float(v) for v in xyz],
            "rpy": [float(rng.uniform(-tilt, tilt)), float(rng.uniform(-tilt, tilt)), float(rng.uniform(-np.pi, np.pi))]}


def _mss(rng, count: int, f_z_range: bool, rod: bool, centre=(1.0, 1.0), radius=2.2, lengths=(0.1, 4.0)) -> dict:
    low = float(rng.uniform(380, 500))
    mss = {"pulleys": _pulleys(rng, count, centre, radius, (2.8, 3.4)),
           "cable_diameter": float(rng.choice([0.01, 0.02])), "platform_diameter": 0.05,
           "coupling_offset": float(rng.uniform(0.2, 0.4)), "tension_limits": [50.0, 800.0],
           "suspension_force": [low, low + float(rng.uniform(50, 200))] if f_z_range else low,
           "cable_length_limits": [float(v) for v in lengths]}
    if rod:
        mss["coupling_diameter"] = float(rng.choice([0.03, 0.05]))
    return mss


def _write(folder: Path, name: str, mss: dict, obstacles: list, box=((0.0, 0.0, 0.5), (2.0, 2.0, 1.8)), meshes=None) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    for file, mesh in (meshes or {}).items():
        (folder / "meshes").mkdir(exist_ok=True)
        mesh.export(folder / "meshes" / file)
    scene = {"name": name, "mss": mss,
             "workspace": {"min": list(box[0]), "max": list(box[1]), "spacing": [0.25, 0.25, 0.25]},
             "obstacles": obstacles}
    path = folder / "scene.yaml"
    path.write_text(yaml.safe_dump(scene, sort_keys=False))
    return path


def torus(folder: Path, seed: int) -> Path:
    """A tilted torus (mm, scaled) and a rotated box; 4 cables, an f_z range."""
    rng = np.random.default_rng(seed)
    ring = trimesh.creation.torus(major_radius=350, minor_radius=90, major_sections=48, minor_sections=24)
    obstacles = [
        {"name": "ring", "mesh": "meshes/torus.stl", "scale": 0.001,
         "pose": _pose(rng, [rng.uniform(0.7, 1.3), rng.uniform(0.7, 1.3), rng.uniform(0.8, 1.1)], tilt=1.2)},
        {"name": "crate", "box": [0.5, 0.3, 0.6], "pose": _pose(rng, [rng.uniform(0.2, 0.5), 1.6, 0.3], tilt=0.3)},
    ]
    return _write(folder, f"torus-{seed}", _mss(rng, 4, True, False), obstacles, meshes={"torus.stl": ring})


def channel(folder: Path, seed: int) -> Path:
    """A tilted U-channel (mm, scaled) and a tilted cylinder; 5 cables, the coupling rod."""
    rng = np.random.default_rng(seed)
    obstacles = [
        {"name": "channel", "mesh": "meshes/channel.stl", "scale": 0.001,
         "pose": _pose(rng, [1.4, rng.uniform(0.5, 0.8), 0.7], tilt=0.6)},
        {"name": "drum", "cylinder": {"radius": 0.2, "length": 0.7},
         "pose": _pose(rng, [rng.uniform(0.3, 0.6), rng.uniform(1.2, 1.6), 0.5], tilt=0.8)},
    ]
    return _write(folder, f"channel-{seed}", _mss(rng, 5, False, True), obstacles, meshes={"channel.stl": _channel_mm()})


def mixed(folder: Path, seed: int) -> Path:
    """6 cables, the rod and an f_z range; a sphere, a rotated box, a mesh scaled up (x2.5)."""
    rng = np.random.default_rng(seed)
    wedge = trimesh.creation.cone(radius=0.12, height=0.3, sections=24)
    obstacles = [
        {"name": "ball", "sphere": {"radius": float(rng.uniform(0.1, 0.25))}, "pose": _pose(rng, rng.uniform([0.4, 0.4, 0.6], [1.6, 1.6, 1.2]))},
        {"name": "plate", "box": [0.8, 0.05, 0.5], "pose": _pose(rng, rng.uniform([0.4, 0.4, 0.4], [1.6, 1.6, 1.0]), tilt=1.0)},
        {"name": "cone", "mesh": "meshes/cone.stl", "scale": 2.5, "pose": _pose(rng, rng.uniform([0.3, 0.3, 0.2], [1.7, 1.7, 0.6]), tilt=0.5)},
    ]
    return _write(folder, f"mixed-{seed}", _mss(rng, 6, True, True), obstacles, meshes={"cone.stl": wedge})


def boundary(folder: Path, seed: int) -> Path:
    """3 cables, tight cable lengths; a huge wall crossing a face of the box, a slab through its
    floor, a box beyond the box that only its shadows reach, and millimetre obstacles inside."""
    rng = np.random.default_rng(seed)
    obstacles = [
        {"name": "wall", "box": [0.3, 6.0, 3.0], "pose": {"xyz": [float(2.0 + rng.uniform(-0.1, 0.1)), 1.0, 0.0], "rpy": [0.0, 0.0, float(rng.uniform(-0.1, 0.1))]}},
        {"name": "slab", "box": [1.0, 1.0, 0.2], "pose": {"xyz": [float(rng.uniform(0.2, 0.8)), float(rng.uniform(0.2, 0.8)), 0.55], "rpy": [0.0, 0.0, 0.4]}},
        {"name": "outside", "box": [0.4, 0.4, 0.4], "pose": _pose(rng, [1.0, -0.5, 2.2], tilt=0.5)},
        {"name": "pebble", "sphere": {"radius": 0.003}, "pose": {"xyz": [float(v) for v in rng.uniform([0.5, 0.5, 0.9], [1.5, 1.5, 1.5])]}},
        {"name": "chip", "box": [0.005, 0.004, 0.006], "pose": _pose(rng, rng.uniform([0.5, 0.5, 0.9], [1.5, 1.5, 1.5]), tilt=1.5)},
        {"name": "rod", "cylinder": {"radius": 0.004, "length": 0.3}, "pose": _pose(rng, rng.uniform([0.5, 0.5, 1.0], [1.5, 1.5, 1.5]), tilt=1.5)},
    ]
    mss = _mss(rng, 3, bool(seed % 2), not seed % 2, lengths=(0.6, 3.0))
    return _write(folder, f"boundary-{seed}", mss, obstacles)


def odd(folder: Path, seed: int) -> Path:
    """Edge cases of the file format: f_min 0, no cable length limits, a platform thinner than the
    cable, a rod with no offset, a pulley below the box's top, overlapping boxes, a thin plate and
    an inside-out PLY mesh."""
    rng = np.random.default_rng(seed)
    mss = _mss(rng, 4, False, True)
    mss |= {"tension_limits": [0.0, 900.0], "platform_diameter": 0.015, "cable_diameter": 0.02, "coupling_offset": 0.0}
    del mss["cable_length_limits"]
    mss["pulleys"][0]["position"][2] = float(rng.uniform(1.4, 1.7))
    block = trimesh.creation.box([0.3, 0.4, 0.5])
    block.invert()
    obstacles = [
        {"name": "box_a", "box": [0.6, 0.4, 0.4], "pose": _pose(rng, [1.0, 1.0, 0.9], tilt=0.4)},
        {"name": "box_b", "box": [0.3, 0.7, 0.3], "pose": _pose(rng, [1.1, 1.1, 1.0], tilt=0.4)},
        {"name": "sheet", "box": [0.9, 0.6, 0.004], "pose": _pose(rng, rng.uniform([0.4, 0.4, 1.2], [1.6, 1.6, 1.6]), tilt=0.7)},
        {"name": "inverted", "mesh": "meshes/inverted.ply", "pose": _pose(rng, rng.uniform([0.3, 0.3, 0.5], [1.7, 1.7, 1.0]), tilt=0.3)},
    ]
    return _write(folder, f"odd-{seed}", mss, obstacles, meshes={"inverted.ply": block})


def singular(folder: Path, seed: int) -> Path:
    """3 pulleys at one height inside the box's z range (a plane of D where the cables are coplanar
    and no distribution exists), an f_z range, a tilted box."""
    rng = np.random.default_rng(seed)
    mss = _mss(rng, 3, True, False)
    height = float(rng.uniform(1.4, 1.6))
    for pulley in mss["pulleys"]:
        pulley["position"][2] = height
    obstacles = [{"name": "crate", "box": [0.4, 0.3, 0.5], "pose": _pose(rng, rng.uniform([0.5, 0.5, 0.6], [1.5, 1.5, 1.0]), tilt=0.6)}]
    return _write(folder, f"singular-{seed}", mss, obstacles)


KINDS = {"torus": torus, "channel": channel, "mixed": mixed, "boundary": boundary, "odd": odd, "singular": singular}
