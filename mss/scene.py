"""The lab scene: the MSS (pulleys, cable, limits), the workspace grid box and the obstacles.

The YAML file is the contract people write by hand; these pydantic models are both its validator
and the in-memory scene. They are frozen: a layout search makes modified copies
(`Scene.with_obstacle_pose`, `Scene.with_pulley_position`), never edits one in place.
Mesh paths are held absolute once loaded, and written relative to the file on save.
"""

import os
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import numpy as np
import yaml
from pydantic import Field, PrivateAttr, field_validator, model_validator

from .errors import SceneError
from .files import write_text_atomic
from .geometry import pose_matrix
from .validation import FileModel, Name, Real, read_yaml_mapping, validate

if TYPE_CHECKING:  # imported where used: reading and refusing a file needs no trimesh or FCL
    import trimesh

    from .meshes import MeshBody
    from .shapes import Shape

# The obstacle keys that give its shape, in file order; `mss.shapes.SHAPES` maps each to a class.
SHAPE_KEYS = ("mesh", "box", "cylinder", "sphere")

Positive = Annotated[float, Field(strict=True, gt=0)]
Vec3 = tuple[Real, Real, Real]


class Pulley(FileModel):
    """A cable exit point in the lab frame [m]."""

    name: Name
    position: Vec3


class MSS(FileModel):
    """The cable robot: pulleys, cable and platform sizes [m], tension and force limits [N]."""

    pulleys: list[Pulley] = Field(min_length=3)
    cable_diameter: Positive
    platform_diameter: Positive
    coupling_offset: Annotated[float, Field(strict=True, ge=0)]
    tension_limits: tuple[Real, Real]
    suspension_force: Positive | tuple[Positive, Positive]
    cable_length_limits: tuple[Real, Real] | None = None
    coupling_diameter: Positive | None = None

    @field_validator("tension_limits")
    @classmethod
    def _tension_range(cls, limits):
        f_min, f_max = limits
        if f_min < 0:
            raise ValueError("f_min must be >= 0 N")
        if f_min >= f_max:
            raise ValueError("f_min must be below f_max ([f_min, f_max] in N)")
        return limits

    @field_validator("suspension_force")
    @classmethod
    def _force_range(cls, force):
        if isinstance(force, tuple) and force[0] > force[1]:
            raise ValueError("range is reversed, write [f_z_min, f_z_max]")
        return force

    @field_validator("cable_length_limits")
    @classmethod
    def _length_range(cls, limits):
        if limits is not None and not 0 <= limits[0] < limits[1]:
            raise ValueError("need 0 <= min < max (m)")
        return limits

    @field_validator("pulleys")
    @classmethod
    def _unique_pulleys(cls, pulleys):
        _require_unique([p.name for p in pulleys], "pulleys")
        return pulleys

    @property
    def pulley_positions(self) -> np.ndarray:
        """Pulley exit points (m, 3) [m] in scene order."""
        return np.array([p.position for p in self.pulleys], dtype=float)

    @property
    def suspension_force_range(self) -> tuple[float, float]:
        """(f_z_min, f_z_max) [N]; a single force is a range of one value."""
        force = self.suspension_force
        return tuple(force) if isinstance(force, tuple) else (force, force)

    @property
    def cable_radius(self) -> float:
        return self.cable_diameter / 2

    @property
    def platform_radius(self) -> float:
        return self.platform_diameter / 2


class Workspace(FileModel):
    """The box of D positions [m] and the grid spacing along each axis [m]."""

    min: Vec3
    max: Vec3
    spacing: tuple[Positive, Positive, Positive]

    @model_validator(mode="after")
    def _check_box(self):
        for axis, low, high in zip("xyz", self.min, self.max):
            if low >= high:
                raise ValueError(f"min must be below max on every axis ({axis}: {low} >= {high})")
        return self


class Pose(FileModel):
    """Position [m] and URDF roll-pitch-yaw [rad] of a body frame in the lab frame."""

    xyz: Vec3 = (0.0, 0.0, 0.0)
    rpy: Vec3 = (0.0, 0.0, 0.0)

    @property
    def matrix(self) -> np.ndarray:
        return pose_matrix(self.xyz, self.rpy)


class Cylinder(FileModel):
    radius: Positive
    length: Positive


class Sphere(FileModel):
    radius: Positive


class _Derived:
    """What an obstacle derives from its shape keys (its mesh body, its shape), made on first use
    and kept with it. Its copies share it (`model_copy` keeps private attributes), so a mesh file
    is read, and its structures are built, once per loaded scene; a copy whose shape keys differ
    starts its own. Not part of the obstacle's value: equal to any other."""

    def __init__(self):
        self.keys, self.values = None, {}

    def __eq__(self, other):
        return isinstance(other, _Derived)

    __hash__ = None


class Obstacle(FileModel):
    """A fixed body of the lab. Exactly one of mesh, box, cylinder, sphere gives its shape
    (`mss.shapes`, which everything else asks).

    Primitives are centred on the pose origin; a cylinder's axis is its local z.
    """

    name: Name
    mesh: Path | None = None
    scale: Positive | None = None
    box: tuple[Positive, Positive, Positive] | None = None
    cylinder: Cylinder | None = None
    sphere: Sphere | None = None
    pose: Pose = Pose()
    _derived: _Derived = PrivateAttr(default_factory=_Derived)

    @model_validator(mode="after")
    def _one_shape(self):
        given = [key for key in SHAPE_KEYS if getattr(self, key) is not None]
        if len(given) != 1:
            raise ValueError(f"give exactly one of {', '.join(SHAPE_KEYS)} (got {', '.join(given) or 'none'})")
        if self.scale is not None and self.mesh is None:
            raise ValueError("scale applies to a mesh only")
        return self

    @property
    def kind(self) -> str:
        """The file key of its shape: mesh, box, cylinder or sphere."""
        from .shapes import shape_kind

        return shape_kind(self)

    @property
    def shape(self) -> "Shape":
        """Its shape in the body frame, made once for it and its copies at any pose."""
        from .shapes import shape_of

        return self._kept("shape", lambda: shape_of(self))

    @property
    def mesh_body(self) -> "MeshBody":
        """Its mesh file read and validated, once for it and its copies (`load_scene` shares one
        body between the obstacles made from one file)."""
        from .meshes import load_mesh_body

        return self._kept("mesh_body", lambda: load_mesh_body(self.mesh, self.scale or 1.0, self.mesh, "mesh"))

    def _kept(self, name: str, make):
        """`make()`, kept in `_derived` while the shape keys are those it was made for."""
        keys = tuple(getattr(self, key) for key in (*SHAPE_KEYS, "scale"))
        if self._derived.keys != keys:
            if self._derived.keys is not None:  # a copy given another shape
                self._derived = _Derived()
            self._derived.keys = keys
        if name not in self._derived.values:
            self._derived.values[name] = make()
        return self._derived.values[name]

    @property
    def transform(self) -> np.ndarray:
        """Body frame -> lab frame (4, 4)."""
        return self.pose.matrix

    def local_mesh(self) -> "trimesh.Trimesh":
        """The surface in the body frame; primitives tessellated (for display and meshing only)."""
        return self.shape.local_mesh()

    def world_mesh(self) -> "trimesh.Trimesh":
        """The surface in the lab frame."""
        return self.local_mesh().copy().apply_transform(self.transform)


class Scene(FileModel):
    """A whole lab layout: what `mss.evaluate` takes."""

    name: str
    mss: MSS
    workspace: Workspace
    obstacles: list[Obstacle] = []

    @field_validator("obstacles")
    @classmethod
    def _unique_obstacles(cls, obstacles):
        _require_unique([o.name for o in obstacles], "obstacles")
        return obstacles

    def obstacle(self, name: str) -> Obstacle:
        for obstacle in self.obstacles:
            if obstacle.name == name:
                return obstacle
        raise KeyError(f"no obstacle '{name}'; the scene has: {', '.join(o.name for o in self.obstacles)}")

    def mesh_bodies(self) -> tuple:
        """The loaded bodies of its mesh obstacles (`load_scene(..., known=...)` reuses them)."""
        return tuple(o.mesh_body for o in self.obstacles if o.mesh is not None)

    def with_obstacle_pose(self, name: str, xyz, rpy) -> "Scene":
        """A copy with obstacle `name` moved to the pose (xyz [m], rpy [rad])."""
        self.obstacle(name)
        pose = Pose(xyz=tuple(map(float, xyz)), rpy=tuple(map(float, rpy)))
        obstacles = [o.model_copy(update={"pose": pose}) if o.name == name else o for o in self.obstacles]
        return self.model_copy(update={"obstacles": obstacles})

    def with_pulley_position(self, name: str, position) -> "Scene":
        """A copy with pulley `name` moved to `position` [m]."""
        if name not in [p.name for p in self.mss.pulleys]:
            raise KeyError(f"no pulley '{name}'; the scene has: {', '.join(p.name for p in self.mss.pulleys)}")
        pulleys = [
            p.model_copy(update={"position": tuple(map(float, position))}) if p.name == name else p
            for p in self.mss.pulleys
        ]
        return self.model_copy(update={"mss": self.mss.model_copy(update={"pulleys": pulleys})})


def _require_unique(names, key):
    seen = set()
    for name in names:
        if name in seen:
            raise ValueError(f"duplicate name '{name}' in {key}; names must be unique")
        seen.add(name)


def load_scene(path, known=(), progress=None) -> Scene:
    """Read, validate and return the scene at `path`, its meshes included.

    `known`: mesh bodies the caller holds; a mesh file of the same bytes and scale gets its body
    back unparsed (`mss.meshes.load_mesh_body`). `progress(stage, done, total)` hears the load
    steps of large mesh files. Raises `SceneError` with one line (file, key, problem, fix) on any
    bad input.
    """
    path = Path(path)
    raw = read_yaml_mapping(path, SceneError, "name, mss, workspace, obstacles")
    written_meshes = {}
    obstacles = raw.get("obstacles")
    for index, obstacle in enumerate(obstacles if isinstance(obstacles, list) else []):
        if isinstance(obstacle, dict) and isinstance(obstacle.get("mesh"), str):
            written_meshes[index] = obstacle["mesh"]
            obstacle["mesh"] = _resolve_mesh_path(path, obstacle["mesh"], f"obstacles[{index}].mesh")
    scene = validate(Scene, raw, path, SceneError)
    _check_sizes(scene, path)
    from .meshes import load_mesh_body

    bodies = {}  # (file, scale) -> its body, shared by the obstacles made from it
    for index, obstacle in enumerate(scene.obstacles):
        if obstacle.mesh is not None:
            key = f"obstacles[{index}] ({obstacle.name}).mesh '{written_meshes[index]}'"
            source = (obstacle.mesh, obstacle.scale or 1.0)
            if source not in bodies:
                bodies[source] = load_mesh_body(*source, path, key, known, progress)
            obstacle._kept("mesh_body", lambda: bodies[source])
    _warn_if_unusual(scene, path)
    return scene


LAB_SIZE = 1e4  # m: no coordinate or length of a lab reaches this (a unit slip; beyond, the maths overflows)


def _check_sizes(scene: Scene, path: Path) -> None:
    """Refuse a cable, platform or rod thicker than the workspace is long, and any coordinate or
    length beyond `LAB_SIZE` (a unit slip, not a lab)."""
    for key, value in _lengths(scene):
        if abs(value) > LAB_SIZE:
            raise SceneError(path, key, f"{value:g} m is beyond any lab ({LAB_SIZE:g} m)", "give lengths in metres")
    diagonal = float(np.linalg.norm(np.subtract(scene.workspace.max, scene.workspace.min)))
    for key in ("cable_diameter", "platform_diameter", "coupling_diameter", "coupling_offset"):
        value = getattr(scene.mss, key)
        if value is not None and value > diagonal:
            raise SceneError(path, f"mss.{key}", f"{value:g} m is larger than the workspace ({diagonal:.3g} m across)",
                             "give it in metres, e.g. 0.02" if key.endswith("diameter") else "give it in metres, e.g. 0.35")


def _lengths(scene: Scene):
    """(key as in the file, value [m]) of every coordinate and length of the scene."""
    for index, pulley in enumerate(scene.mss.pulleys):
        yield from ((f"mss.pulleys[{index}] ({pulley.name}).position", v) for v in pulley.position)
    for key in ("min", "max", "spacing"):
        yield from ((f"workspace.{key}", v) for v in getattr(scene.workspace, key))
    for index, obstacle in enumerate(scene.obstacles):
        where = f"obstacles[{index}] ({obstacle.name})"
        yield from ((f"{where}.pose.xyz", v) for v in obstacle.pose.xyz)
        yield from ((f"{where}.box", v) for v in obstacle.box or ())
        for kind in ("cylinder", "sphere"):
            primitive = getattr(obstacle, kind)
            yield from ((f"{where}.{kind}.{k}", v) for k, v in (primitive.model_dump().items() if primitive else ()))


class SceneWarning(UserWarning):
    """A scene that is legal but probably not what its author meant."""


MILLIMETRE_SUSPICION = 20.0  # an obstacle this many times the workspace diagonal is suspect


def _warn_if_unusual(scene: Scene, path: Path) -> None:
    box = np.array(scene.workspace.max) - np.array(scene.workspace.min)
    diagonal = float(np.linalg.norm(box))
    for index, obstacle in enumerate(scene.obstacles):
        extent = float(np.ptp(obstacle.world_mesh().vertices, axis=0).max())
        if extent > MILLIMETRE_SUSPICION * diagonal:
            warnings.warn(SceneWarning(
                f"{path}: obstacles[{index}] ({obstacle.name}): {extent:.0f} m across in a {diagonal:.1f} m workspace; "
                f"a CAD export in millimetres? (add scale: 0.001)"), stacklevel=3)
    lowest = min(scene.mss.pulleys, key=lambda p: p.position[2])
    if scene.workspace.max[2] >= lowest.position[2]:
        warnings.warn(SceneWarning(
            f"{path}: workspace.max: reaches z = {scene.workspace.max[2]} m, at or above pulley {lowest.name} "
            f"(z = {lowest.position[2]} m); those points are infeasible"), stacklevel=3)


def _resolve_mesh_path(scene_path: Path, written: str, key: str) -> str:
    if not written.strip():
        raise SceneError(scene_path, key, "mesh path is empty", "name an STL, OBJ or PLY file")
    try:
        return str((scene_path.parent / written).resolve())
    except (RuntimeError, OSError):  # Python 3.11 raises RuntimeError on a symlink loop
        raise SceneError(scene_path, f"{key} '{written}'", "mesh path is a symlink loop", "point it at a mesh file") from None


def save_scene(scene: Scene, path) -> None:
    """Write `scene` to `path` as YAML, atomically; mesh paths relative to the file's folder."""
    path = Path(path)
    data = scene.model_dump(mode="json", exclude_none=True)
    for obstacle, record in zip(scene.obstacles, data["obstacles"]):
        if obstacle.mesh is not None:
            record["mesh"] = Path(os.path.relpath(obstacle.mesh, path.parent.resolve())).as_posix()
    text = yaml.safe_dump(data, sort_keys=False, default_flow_style=None)
    write_text_atomic(path, text)

