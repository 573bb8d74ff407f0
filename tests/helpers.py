"""Shared test factories: scenes in memory (`make_mss`, `make_scene`, and the labs that the mss
tests and the command tests of one feature share) and as files, mesh files, edited copies of
mappings, a field-by-field comparison of results, and the bundled lab scene's path."""

import copy
from pathlib import Path

import numpy as np
import pytest
import trimesh
import yaml

from mss.scene import MSS, Cylinder, Obstacle, Pose, Pulley, Scene, Sphere, Workspace

REPO = Path(__file__).resolve().parents[1]
BUNDLED_SCENE = REPO / "scenes" / "oos_lab" / "scene.yaml"

BASE_SCENE = {
    "name": "test-lab",
    "mss": {
        "pulleys": [
            {"name": "p1", "position": [-0.5, -0.5, 3.5]},
            {"name": "p2", "position": [6.0, -0.5, 3.5]},
            {"name": "p3", "position": [6.0, 5.5, 3.5]},
            {"name": "p4", "position": [-0.5, 5.5, 3.5]},
        ],
        "cable_diameter": 0.02,
        "platform_diameter": 0.05,
        "coupling_offset": 0.35,
        "tension_limits": [50.0, 800.0],
        "suspension_force": 500.0,
        "cable_length_limits": [0.1, 8.0],
    },
    "workspace": {"min": [0.0, 0.0, 0.5], "max": [5.5, 5.0, 3.0], "spacing": [0.5, 0.5, 0.25]},
    "obstacles": [
        {"name": "block", "mesh": "meshes/block.stl", "pose": {"xyz": [3.0, 2.5, 0.0], "rpy": [0.0, 0.0, 0.4]}},
        {"name": "table", "box": [1.2, 0.8, 0.9], "pose": {"xyz": [1.0, 4.0, 0.45], "rpy": [0.0, 0.0, 0.3]}},
    ],
}


def make_mss(pulleys, **settings) -> MSS:
    """An MSS with pulleys p1, p2, ... at the positions `pulleys`; any other MSS field by keyword
    (cable 0.02 m, platform 0.05 m, coupling offset 0.35 m, tension 50-800 N, f_z 500 N unless given)."""
    defaults = {"cable_diameter": 0.02, "platform_diameter": 0.05, "coupling_offset": 0.35,
                "tension_limits": (50.0, 800.0), "suspension_force": 500.0}
    named = [Pulley(name=f"p{i + 1}", position=tuple(map(float, p))) for i, p in enumerate(pulleys)]
    return MSS(pulleys=named, **defaults | settings)


def make_scene(mss: MSS, obstacles=(), low=(0.0, 0.0, 0.0), high=(1.0, 1.0, 1.0), spacing=0.5, name="test") -> Scene:
    """A scene of `mss` and `obstacles` over the workspace box low-high (`spacing`: one number or three)."""
    spacing = tuple(spacing) if np.ndim(spacing) else (spacing,) * 3
    workspace = Workspace(min=tuple(map(float, low)), max=tuple(map(float, high)), spacing=spacing)
    return Scene(name=name, mss=mss, workspace=workspace, obstacles=list(obstacles))


def write_meshes(folder: Path) -> dict[str, Path]:
    """STL files: "box", a unit cube; "ico", an icosphere of radius 0.5; "union", a non-convex L
    of two boxes (1.0 x 0.4 x 0.4 and 0.4 x 0.4 x 1.0)."""
    first = trimesh.creation.box(extents=(1.0, 0.4, 0.4))
    second = trimesh.creation.box(extents=(0.4, 0.4, 1.0))
    second.apply_translation((0.3, 0.0, 0.3))
    union = trimesh.boolean.union([first, second], engine="manifold")
    assert union.is_watertight and abs(union.volume - 0.256) < 1e-6
    meshes = {"box": trimesh.creation.box(extents=(1.0, 1.0, 1.0)), "ico": trimesh.creation.icosphere(subdivisions=2, radius=0.5), "union": union}
    folder.mkdir(parents=True, exist_ok=True)
    for name, mesh in meshes.items():
        mesh.export(folder / f"{name}.stl")
    return {name: folder / f"{name}.stl" for name in meshes}


def assert_same_fields(first, second):
    """Two results (named tuples of arrays, e.g. fast path and reference) equal field by field."""
    for name in second._fields:
        np.testing.assert_array_equal(getattr(first, name), getattr(second, name), err_msg=name)


# The path-check lab (mss tests and `check-path` tests): a 4 x 4 m square, thin cables, f_z 300 N.
PATH_PULLEYS = [(0.0, 0.0, 3.0), (4.0, 0.0, 3.0), (4.0, 4.0, 3.0), (0.0, 4.0, 3.0)]
D1, D2 = np.array([2.6, 1.6, 1.2]), np.array([1.6, 2.6, 1.2])
# a thin pole inside the triangle cable p1 sweeps from D1 to D2, away from both end positions
POLE_CENTRE = np.array(PATH_PULLEYS[0]) + 0.6 * ((D1 + D2) / 2 - np.array(PATH_PULLEYS[0]))
POLE = Obstacle(name="pole", cylinder=Cylinder(radius=0.01, length=0.6), pose=Pose(xyz=tuple(POLE_CENTRE)))


def path_scene(obstacles, **settings) -> Scene:
    """The path-check lab with `obstacles`; `settings`: MSS fields (a coupling rod, length limits)."""
    mss = make_mss(PATH_PULLEYS, cable_diameter=0.01, coupling_offset=0.3, tension_limits=(20.0, 800.0), suspension_force=300.0, **settings)
    return make_scene(mss, obstacles, low=(0.5, 0.5, 0.5), high=(3.5, 3.5, 2.5), name="path-test")


# The exact-map lab (mss tests and `evaluate --collision-map exact` tests).
EXACT_PULLEYS = [(-0.3, -0.3, 2.5), (2.3, -0.3, 2.5), (2.3, 2.3, 2.5), (-0.3, 2.3, 2.5)]
EXACT_BOX = ((0.0, 0.0, 0.2), (2.0, 2.0, 1.6))


def l_shape() -> trimesh.Trimesh:
    """A non-convex L: the union of two boxes by manifold3d."""
    first = trimesh.creation.box(extents=(0.8, 0.3, 0.3))
    second = trimesh.creation.box(extents=(0.3, 0.3, 0.8))
    second.apply_translation((0.25, 0.0, 0.25))
    union = trimesh.boolean.union([first, second], engine="manifold")
    assert union.is_watertight and union.volume == pytest.approx(0.8 * 0.09 + 0.3 * 0.3 * 0.5)
    return union


def exact_map_scene(mesh_path, spacing=0.1, rod=True) -> Scene:
    """The L of `l_shape` at `mesh_path`, a box across the workspace boundary x = 2, a pole, a ball."""
    mss = make_mss(EXACT_PULLEYS, platform_diameter=0.06, coupling_offset=0.3, suspension_force=300.0, coupling_diameter=0.03 if rod else None)
    obstacles = [
        Obstacle(name="l_shape", mesh=mesh_path, pose=Pose(xyz=(0.7, 0.8, 0.5), rpy=(0.2, 0.1, 0.5))),
        Obstacle(name="edge_box", box=(0.4, 0.4, 0.6), pose=Pose(xyz=(1.95, 1.0, 0.6), rpy=(0.0, 0.0, 0.3))),
        Obstacle(name="pole", cylinder=Cylinder(radius=0.02, length=1.0), pose=Pose(xyz=(1.4, 1.6, 0.5))),
        Obstacle(name="ball", sphere=Sphere(radius=0.15), pose=Pose(xyz=(0.5, 1.6, 1.0))),
    ]
    return make_scene(mss, obstacles, *EXACT_BOX, spacing=spacing, name="exact-map-test")


def scene_dict() -> dict:
    """A fresh, valid scene mapping to edit in a test."""
    return copy.deepcopy(BASE_SCENE)


def write_scene(folder: Path, data: dict | None = None, text: str | None = None) -> Path:
    """Write a scene file (and the block mesh it uses) into `folder`; return its path."""
    meshes = folder / "meshes"
    meshes.mkdir(parents=True, exist_ok=True)
    block = trimesh.creation.box(extents=[1.0, 0.8, 1.6])
    block.apply_translation([0, 0, 0.8])
    block.export(meshes / "block.stl")
    path = folder / "scene.yaml"
    path.write_text(text if text is not None else yaml.safe_dump(data or scene_dict(), sort_keys=False))
    return path


DELETE = object()  # as the value given to `edited`: remove the key


def edited(data: dict, keys, value) -> dict:
    """A deep copy of `data` with the value at the key path `keys` replaced by `value` (or removed)."""
    data = copy.deepcopy(data)
    node = data
    for key in keys[:-1]:
        node = node[key]
    if value is DELETE:
        del node[keys[-1]]
    else:
        node[keys[-1]] = value
    return data


def write_file(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def folder_digest(*folders: Path) -> dict[str, str | None]:
    """{path: sha256 of its bytes (None for a folder)} of everything under `folders`: equal
    digests before and after a refusal prove it wrote, moved and removed nothing."""
    import hashlib

    digest = {}
    for folder in folders:
        for path in sorted(Path(folder).rglob("*")) if Path(folder).exists() else []:
            if path.is_symlink():
                digest[str(path)] = f"-> {path.readlink()}"
            else:
                digest[str(path)] = None if path.is_dir() else hashlib.sha256(path.read_bytes()).hexdigest()
    return digest
