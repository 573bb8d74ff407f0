"""Obstacle meshes read from STL, OBJ or PLY files, validated once and cached.

A mesh obstacle must be a closed surface: collision tests decide "inside" by it, and a mesh with
holes, NaN vertices or zero-area faces would give a wrong map silently. Meshes are returned in
the obstacle's own frame, scaled, as `trimesh.Trimesh`; treat them as read-only (they are shared).
"""

from functools import lru_cache
from pathlib import Path

import numpy as np
import trimesh

from .errors import SceneError

MESH_SUFFIXES = (".stl", ".obj", ".ply")
MIN_FACE_AREA = 1e-12  # m^2 (after scaling): smaller faces are degenerate


def load_mesh(path: Path, scale: float, file, key: str) -> trimesh.Trimesh:
    """The validated mesh at `path` (absolute) scaled by `scale`; errors name `file` and `key`."""
    path = Path(path)
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise SceneError(file, key, "is not an STL, OBJ or PLY file", "convert it")
    if not path.is_file():
        raise SceneError(file, key, "mesh file not found", "check the path, relative to the scene file")
    stat = path.stat()
    return _load_cached(str(path), float(scale), stat.st_mtime_ns, stat.st_size, str(file), key)


@lru_cache(maxsize=64)
def _load_cached(path: str, scale: float, _mtime_ns: int, _size: int, file: str, key: str):
    try:
        mesh = trimesh.load_mesh(path, process=False)  # processing would drop NaN vertices silently
    except Exception as exc:  # trimesh raises many kinds; all mean "unreadable"
        raise SceneError(file, key, f"mesh cannot be read: {exc}", "re-export it") from None
    if isinstance(mesh, trimesh.Scene):
        mesh = mesh.to_geometry() if mesh.geometry else trimesh.Trimesh()
    if len(mesh.faces) == 0:
        raise SceneError(file, key, "mesh is empty (no faces)", "re-export it with geometry")
    if not np.isfinite(mesh.vertices).all():
        raise SceneError(file, key, "mesh has NaN or infinite vertices", "repair it")
    mesh.process()  # merge duplicate vertices so that edges are shared
    mesh.apply_scale(scale)
    if (mesh.area_faces < MIN_FACE_AREA).any():
        count = int((mesh.area_faces < MIN_FACE_AREA).sum())
        raise SceneError(file, key, f"mesh has {count} zero-area faces", "repair it (e.g. merge vertices)")
    if not mesh.is_watertight:
        raise SceneError(file, key, "mesh is not watertight (closed)", "close its holes")
    if mesh.volume <= 0:
        mesh.invert()  # inside-out winding: the shape is right, the normals point in
    mesh.vertices.flags.writeable = False
    mesh.faces.flags.writeable = False
    return mesh
