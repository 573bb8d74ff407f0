"""Scene files for tests, written on the fly, and the bundled lab scene's path."""

import copy
from pathlib import Path

import trimesh
import yaml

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
