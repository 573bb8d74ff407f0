"""Obstacle meshes read from STL, OBJ or PLY files, validated once, with their derived structures.

A mesh obstacle must be a closed surface: collision tests decide "inside" by it, and a mesh with
holes, NaN vertices or zero-area faces would give a wrong map silently. Meshes are returned in
the obstacle's own frame, scaled, as `trimesh.Trimesh`; treat them as read-only (they are shared).

A loaded mesh travels as a `MeshBody`: the mesh and its `MeshStructures`, the structures the
checks derive from it (FCL surface, embree scenes, voxel grids, convex pieces), built on first
use and kept with it. There is no cache of files: each call reads the file, and the scene keeps
the body (`mss.scene.Obstacle.mesh_body`), so every obstacle of a loaded scene made from one file,
and every copy of it at any pose, shares one body and builds each structure once. A file is read
once, as bytes: the body keeps their SHA-256 (a run's identity), and a caller that already holds
bodies (`known`) gets the one of equal bytes and scale back without parsing the file again. A
file of LARGE_MESH_BYTES or more reports its load steps to `progress(stage, done, total)`.
"""

import hashlib
import io
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Callable

import numpy as np

from .errors import SceneError

if TYPE_CHECKING:  # imported where a file is read: a refused path needs no trimesh
    import trimesh

MESH_SUFFIXES = (".stl", ".obj", ".ply")
MIN_FACE_AREA = 1e-12  # m^2 (after scaling): smaller faces are degenerate
MIN_EXTENT = 1e-3  # m (after scaling): a smaller obstacle is a wrong scale, not a lab object
LARGE_MESH_BYTES = 10_000_000  # a file this large (about 200,000 STL faces) shows its load steps
LOAD_STEPS = ("read", "parse", "merge vertices", "check faces", "check closed", "orient")


class MeshStructures:
    """Structures derived from one read-only body-frame mesh, each built once, on first use.

    Each builder lives in the module that uses it and names its own key; pickling (to worker
    processes) drops what was built, which may not pickle (embree, FCL) and is rebuilt there.
    """

    def __init__(self, mesh: "trimesh.Trimesh"):
        self.mesh = mesh
        self._built: dict = {}

    def get(self, key, build: Callable):
        """The structure `key`, built by `build()` if this mesh has none yet."""
        if key not in self._built:
            self._built[key] = build()
        return self._built[key]

    def forget(self, key) -> None:
        """Drop structure `key` (benchmarks time a cold build)."""
        self._built.pop(key, None)

    def __getstate__(self):
        return {"mesh": self.mesh, "_built": {}}


@dataclass(frozen=True, eq=False)
class MeshBody:
    """A loaded, validated mesh (body frame, read-only) and the structures derived from it."""

    mesh: "trimesh.Trimesh"
    sha256: str = ""  # of the file's bytes as read
    scale: float = 1.0
    structures: MeshStructures = field(init=False)

    def __post_init__(self):
        object.__setattr__(self, "structures", MeshStructures(self.mesh))


def load_mesh(path: Path, scale: float, file, key: str) -> "trimesh.Trimesh":
    """The validated mesh at `path` (absolute) scaled by `scale`; errors name `file` and `key`."""
    return load_mesh_body(path, scale, file, key).mesh


def load_mesh_body(path: Path, scale: float, file, key: str, known=(), progress=None) -> MeshBody:
    """The `MeshBody` of `load_mesh`, read from the file: the body in `known` of the same bytes
    and scale, or a new one. `progress(stage, done, total)` hears a large file's load steps."""
    path = Path(path)
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise SceneError(file, key, "is not an STL, OBJ or PLY file", "convert it")
    if not path.is_file():
        raise SceneError(file, key, "mesh file not found", "check the path, relative to the scene file")
    stat = path.stat()
    if stat.st_size == 0:
        raise SceneError(file, key, "mesh file is empty (0 bytes)", "re-export it with geometry")
    stage = f"mesh {path.name} ({stat.st_size / 1e6:.0f} MB)"
    shown = progress is not None and stat.st_size >= LARGE_MESH_BYTES
    step = (lambda done: progress(stage, done, len(LOAD_STEPS))) if shown else (lambda done: None)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise SceneError(file, key, f"mesh cannot be read ({exc.strerror})", "check its permissions") from None
    digest = hashlib.sha256(data).hexdigest()
    for body in known:
        if body.sha256 == digest and body.scale == float(scale):
            return body
    step(1)
    kind = path.suffix.lower().lstrip(".")
    try:
        mesh = _parse(data, kind)
        del data  # the file's bytes are not held while it is validated
        step(2)
        return MeshBody(_validated(mesh, kind, float(scale), step), digest, float(scale))
    except _Unusable as unusable:
        raise SceneError(file, key, *unusable.args) from None


class _Unusable(Exception):
    """(problem, fix) of a mesh file, before it is known which scene key named the file."""


def _parse(data: bytes, kind: str) -> "trimesh.Trimesh | trimesh.Scene":
    """A file's bytes (`kind`: stl, obj or ply) as trimesh reads them; problems are `_Unusable`
    (the caller names the scene key)."""
    import trimesh

    try:
        return trimesh.load_mesh(io.BytesIO(data), file_type=kind, process=False)  # processing would drop NaN vertices silently
    except Exception as exc:  # trimesh raises many kinds; all mean "unreadable"
        first_line = (str(exc).splitlines() or [type(exc).__name__])[0][:160]
        raise _Unusable(f"mesh cannot be read: {first_line}", "re-export it") from None


def _validated(mesh, kind: str, scale: float, step) -> "trimesh.Trimesh":
    """The parsed mesh checked, merged, scaled and oriented (read-only); `step(done)` hears the
    steps of LOAD_STEPS done; problems are `_Unusable`."""
    import trimesh

    if isinstance(mesh, trimesh.Scene):
        mesh = mesh.to_geometry() if mesh.geometry else trimesh.Trimesh()
    if len(mesh.faces) == 0:
        raise _Unusable(f"no triangles could be read: not a valid {kind.upper()} file (corrupt, or another format)", "re-export it")
    if not np.isfinite(mesh.vertices).all():
        raise _Unusable("mesh has NaN or infinite vertices", "repair it")
    mesh.process()  # merge duplicate vertices so that edges are shared
    mesh.apply_scale(scale)
    step(3)
    extent = float(np.ptp(mesh.vertices, axis=0).max())
    if extent < MIN_EXTENT:
        raise _Unusable(f"mesh is {extent:.3g} m across at scale {scale:g}, smaller than {MIN_EXTENT * 1000:g} mm",
                         "check its scale (0.001 for a CAD export in millimetres)")
    if (mesh.area_faces < MIN_FACE_AREA).any():
        count = int((mesh.area_faces < MIN_FACE_AREA).sum())
        raise _Unusable(f"mesh has {count} zero-area faces", "repair it (e.g. merge vertices)")
    step(4)
    if not mesh.is_watertight:
        raise _Unusable("mesh is not watertight (closed)", "close its holes")
    step(5)
    if mesh.volume <= 0:
        mesh.invert()  # inside-out winding: the shape is right, the normals point in
    mesh.vertices.flags.writeable = False
    mesh.faces.flags.writeable = False
    mesh._cache.clear()  # what validation derived (edges, triangles, ...): ~220 bytes a face, rebuilt where used
    step(6)
    return mesh
