"""Scenes the benchmark builds: the bundled lab's MSS and workspace with tilted non-convex meshes.

Data form: `tilted_mesh_scene(base, folder)` writes `folder/scene.yaml` and its meshes (STL) and
returns the scene file's path. The obstacles are what makes the exact collision map costly: a torus
(every edge of its inner half is reflex), a U-channel and a drilled bracket given in millimetres
(scale 0.001, as CAD files come), each tilted about x and y.
"""

from pathlib import Path

import manifold3d as m3d
import numpy as np
import trimesh
import yaml


def _u_channel_mm() -> trimesh.Trimesh:
    """A 600 x 600 x 500 mm U-channel: two walls on a base."""
    parts = [trimesh.creation.box([600, 100, 400]).apply_translation(offset) for offset in ([0, -250, 0], [0, 250, 0])]
    parts.append(trimesh.creation.box([600, 600, 100]).apply_translation([0, 0, -250]))
    return trimesh.boolean.union(parts, engine="manifold")


def _bracket_mm() -> trimesh.Trimesh:
    """A 400 x 300 x 20 mm plate with a 150 mm rib and four 40 mm holes, tessellated finely."""
    plate = m3d.Manifold.cube((400, 300, 20), center=True)
    rib = m3d.Manifold.cube((400, 20, 150), center=True).translate((0, 0, 85))
    solid = plate + rib
    for x in (-150, 150):
        for y in (-100, 100):
            solid -= m3d.Manifold.cylinder(40, 20, 20, circular_segments=64, center=True).translate((x, y, 0))
    mesh = solid.to_mesh()
    return trimesh.Trimesh(np.asarray(mesh.vert_properties)[:, :3], np.asarray(mesh.tri_verts))


def tilted_mesh_scene(base: Path, folder: Path) -> Path:
    """The scene file of `base`'s MSS and workspace with a torus, a U-channel and a bracket, tilted."""
    data = yaml.safe_load(Path(base).read_text())
    meshes = Path(folder) / "meshes"
    meshes.mkdir(parents=True, exist_ok=True)
    trimesh.creation.torus(major_radius=0.5, minor_radius=0.12, major_sections=48, minor_sections=16).export(meshes / "torus.stl")
    _u_channel_mm().export(meshes / "u_channel_mm.stl")
    _bracket_mm().export(meshes / "bracket_mm.stl")
    data["name"] = "tilted-meshes"
    data["obstacles"] = [
        {"name": "torus", "mesh": "meshes/torus.stl", "pose": {"xyz": [1.5, 1.5, 1.2], "rpy": [0.6, 0.3, 0.0]}},
        {"name": "u_channel", "mesh": "meshes/u_channel_mm.stl", "scale": 0.001,
         "pose": {"xyz": [3.8, 2.0, 0.8], "rpy": [0.4, -0.5, 0.7]}},
        {"name": "bracket", "mesh": "meshes/bracket_mm.stl", "scale": 0.001,
         "pose": {"xyz": [2.5, 3.8, 1.5], "rpy": [-0.5, 0.4, 1.1]}},
    ]
    path = Path(folder) / "scene.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path
