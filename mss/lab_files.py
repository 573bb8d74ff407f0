"""The lab as robot-tool files: a URDF of the obstacles and maps, and a MoveIt planning scene.

`lab_urdf` writes `lab.urdf`: a robot `lab_<scene>` whose root link `world` is the lab frame;
each obstacle is a link on a fixed joint at its pose, with its primitive (box, cylinder, sphere:
the same centred conventions as the scene file) or its mesh file (scaled as in the scene) as
visual and collision geometry; each non-feasibility map is a link at the identity with its STL as
collision geometry (the maps are already in the lab frame). Metres and URDF roll-pitch-yaw.

`planning_scene_text` writes the text format of MoveIt's `PlanningScene::saveGeometryToStream`
(the "new" format with object poses, which `loadGeometryFromStream` and the RViz "Import scene"
button read): a scene name line, then per object `* id`, its pose (`x y z`, `qx qy qz qw`), the
number of shapes, each shape (`box` / `cylinder` / `sphere` / `mesh` with its sizes, a mesh inline
as `vertices triangles` then one vertex and one triangle per line), the shape's pose and colour
`r g b a`, the number of subframes (0), and a final `.`. Obstacles are objects at their poses
(meshes in their own frame); maps are mesh objects at the identity. `read_planning_scene` parses
that format back (the project's own check that the file says what it should).
"""

import os
from pathlib import Path
from typing import NamedTuple
from xml.sax.saxutils import quoteattr

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from .scene import Obstacle, Scene

OBSTACLE_COLOUR = (0.6, 0.6, 0.6, 1.0)
MAP_COLOUR = (0.9, 0.3, 0.1, 0.4)


def _numbers(values) -> str:
    return " ".join(repr(float(v)) for v in values)


def _primitive_urdf(obstacle: Obstacle, mesh_base: Path) -> str:
    """The obstacle's geometry element, as its shape names it (a mesh file relative to `mesh_base`)."""
    tag, attributes = obstacle.shape.file_geometry()
    written = []
    for key, value in attributes.items():
        if key == "filename":
            written.append(f"filename={quoteattr(Path(os.path.relpath(Path(value).resolve(), mesh_base.resolve())).as_posix())}")
        else:
            written.append(f'{key}="{_numbers(np.atleast_1d(value))}"')
    return f"<{tag} {' '.join(written)}/>"


def lab_urdf(scene: Scene, map_files: dict[str, str], base) -> str:
    """URDF XML of the lab of `scene`; `map_files` {map name: STL path relative to `base`}, the
    folder the URDF is written into (mesh obstacles' files are referenced relative to it)."""
    base = Path(base)
    lines = ['<?xml version="1.0"?>', f"<robot name={quoteattr('lab_' + scene.name)}>", '  <link name="world"/>']
    for obstacle in scene.obstacles:
        geometry = f"<geometry>{_primitive_urdf(obstacle, base)}</geometry>"
        lines += _fixed_link(obstacle.name, obstacle.pose.xyz, obstacle.pose.rpy, f"<visual>{geometry}</visual><collision>{geometry}</collision>")
    for name, filename in map_files.items():
        geometry = f"<geometry><mesh filename={quoteattr(filename)}/></geometry>"
        lines += _fixed_link(name, (0, 0, 0), (0, 0, 0), f"<collision>{geometry}</collision>")
    lines.append("</robot>")
    return "\n".join(lines) + "\n"


def _fixed_link(name: str, xyz, rpy, body: str) -> list[str]:
    return [
        f"  <joint name={quoteattr(name + '_joint')} type=\"fixed\">",
        '    <parent link="world"/>',
        f"    <child link={quoteattr(name)}/>",
        f'    <origin xyz="{_numbers(xyz)}" rpy="{_numbers(rpy)}"/>',
        "  </joint>",
        f"  <link name={quoteattr(name)}>{body}</link>",
    ]


# --- MoveIt planning scene -----------------------------------------------------------------


class SceneShape(NamedTuple):
    """One shape of a planning-scene object: `kind` box|cylinder|sphere|mesh; `sizes` the box
    extents, (radius, length) or (radius,) [m]; a mesh's `vertices` (V, 3) and `triangles` (T, 3)."""

    kind: str
    sizes: tuple
    vertices: np.ndarray | None
    triangles: np.ndarray | None
    pose: np.ndarray  # (4, 4), in the object's frame
    colour: tuple


class SceneObject(NamedTuple):
    pose: np.ndarray  # (4, 4), object frame -> planning frame (the lab frame)
    shapes: list[SceneShape]


def _pose_lines(transform: np.ndarray) -> list[str]:
    return [_numbers(transform[:3, 3]), _numbers(Rotation.from_matrix(transform[:3, :3]).as_quat())]


def _shape_lines(kind: str, sizes, mesh: trimesh.Trimesh | None, colour) -> list[str]:
    lines = [kind]
    if mesh is None:
        lines.append(_numbers(sizes))
    else:
        lines.append(f"{len(mesh.vertices)} {len(mesh.faces)}")
        lines += [_numbers(v) for v in np.asarray(mesh.vertices, float)]
        lines += [" ".join(str(int(i)) for i in face) for face in np.asarray(mesh.faces)]
    return lines + _pose_lines(np.eye(4)) + [_numbers(colour)]


def _object_lines(object_id: str, pose: np.ndarray, shape: list[str]) -> list[str]:
    return [f"* {object_id}", *_pose_lines(pose), "1", *shape, "0"]


def planning_scene_text(scene: Scene, map_meshes: dict[str, trimesh.Trimesh]) -> str:
    """The MoveIt `.scene` text of the obstacles of `scene` and the (non-empty) `map_meshes`."""
    lines = [scene.name]
    for obstacle in scene.obstacles:
        tag, attributes = obstacle.shape.file_geometry()
        if "filename" in attributes:  # MoveIt holds the mesh inline
            shape = _shape_lines(tag, (), obstacle.local_mesh(), OBSTACLE_COLOUR)
        else:
            sizes = np.concatenate([np.atleast_1d(value) for value in attributes.values()])
            shape = _shape_lines(tag, sizes, None, OBSTACLE_COLOUR)
        lines += _object_lines(obstacle.name, obstacle.transform, shape)
    for name, mesh in map_meshes.items():
        lines += _object_lines(name, np.eye(4), _shape_lines("mesh", (), mesh, MAP_COLOUR))
    lines.append(".")
    return "\n".join(lines) + "\n"


_SIZE_COUNTS = {"box": 3, "cylinder": 2, "cone": 2, "sphere": 1, "plane": 4}


def read_planning_scene(text: str) -> tuple[str, dict[str, SceneObject]]:
    """(scene name, {object id: SceneObject}) of a `.scene` text in the format with object poses.

    Raises ValueError naming the line where the text stops following the format.
    """
    lines = text.splitlines()
    name, tokens = (lines[0] if lines else ""), _Tokens(lines[1:])
    objects: dict[str, SceneObject] = {}
    while True:
        marker = tokens.line()
        if marker == ".":
            return name, objects
        if not marker.startswith("* "):
            raise ValueError(f"line {tokens.number}: expected '* object id' or '.', got {marker!r}")
        object_id = marker[2:].strip()
        pose = tokens.pose()
        shapes = []
        for _ in range(tokens.integers(1)[0]):
            kind = tokens.line()
            if kind == "mesh":
                count_v, count_t = tokens.integers(2)
                vertices = np.array([tokens.floats(3) for _ in range(count_v)]).reshape(-1, 3)
                triangles = np.array([tokens.integers(3) for _ in range(count_t)], dtype=np.int64).reshape(-1, 3)
                sizes = ()
            elif kind in _SIZE_COUNTS:
                sizes, vertices, triangles = tuple(tokens.floats(_SIZE_COUNTS[kind])), None, None
            else:
                raise ValueError(f"line {tokens.number}: unknown shape type {kind!r}")
            shapes.append(SceneShape(kind, sizes, vertices, triangles, tokens.pose(), tuple(tokens.floats(4))))
        for _ in range(tokens.integers(1)[0]):  # subframes: a name and a pose each
            tokens.line()
            tokens.pose()
        objects[object_id] = SceneObject(pose, shapes)


class _Tokens:
    """The lines of a `.scene` text read one at a time, with the line number for messages."""

    def __init__(self, lines: list[str]):
        self._lines, self.number = lines, 1

    def line(self) -> str:
        while self.number - 1 < len(self._lines):
            self.number += 1
            text = self._lines[self.number - 2].strip()
            if text:
                return text
        raise ValueError(f"line {self.number}: the text ends before the closing '.'")

    def floats(self, count: int) -> list[float]:
        text = self.line()
        try:
            values = [float(v) for v in text.split()]
        except ValueError:
            values = []
        if len(values) != count:
            raise ValueError(f"line {self.number}: expected {count} numbers, got {text!r}")
        return values

    def integers(self, count: int) -> list[int]:
        values = self.floats(count)
        if any(v != int(v) or v < 0 for v in values):
            raise ValueError(f"line {self.number}: expected {count} counts or indices, got {values}")
        return [int(v) for v in values]

    def pose(self) -> np.ndarray:
        transform = np.eye(4)
        transform[:3, 3] = self.floats(3)
        transform[:3, :3] = Rotation.from_quat(self.floats(4)).as_matrix()
        return transform
