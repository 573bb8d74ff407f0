"""The editor's 3D scene in viser: the lab, its gizmos, the cables to the probe, and the maps.

Scene tree (lab frame: metres, z up):

    /lab/workspace                 line segments: the grid box of D positions
    /lab/bounds/<name>             wireframe box: the search bounds of a pulley or obstacle origin
    /lab/obstacles/<name>          transform gizmo at (x, y, z) turned by yaw: drags in the floor
                                   plane and about z only
    /lab/obstacles/<name>/mesh     the obstacle's surface (its roll and pitch under the gizmo)
    /lab/pulleys/<name>            transform gizmo, translation only; /sphere under it
    /lab/cables                    line segments from each pulley to D (the probe point)
    /lab/probe                     sphere at D: green feasible, red not
    /lab/required/<k>              spheres at the experiment's required_feasible points
    /lab/maps/<condition>/<colour> the map of each reported condition (`mss.conditions.reported`:
                                   W_c, W_f), one mesh per colour, as `layout_opt.colours`
                                   colours it (W_c by the obstacle that blocks, W_f by the bound)

The maps are the meshes `mss.maps.map_mesh` makes for the STL files, split by vertex colour (of
a face's first vertex); a map whose mask and attribution did not change is not sent again.
"""

from typing import Callable

import numpy as np
import trimesh
import viser

from mss import Scene, map_mesh, reported

from ..colours import CABLE_COLOURS, FEASIBLE_COLOUR, map_colours, obstacle_colour
from ..map_view import MapView
from .session import Update

BOUND_THICKNESS = 0.05  # m: a bounds box along an axis that does not move
BOUND_COLOUR = (200, 150, 0)
INFEASIBLE_COLOUR = (220, 40, 40)
WORKSPACE_COLOUR = (90, 90, 90)
GIZMO_SCALE = 0.6
PULLEY_RADIUS = 0.08
PROBE_RADIUS = 0.06
CABLE_THICKNESS = 0.02
CAMERA_OFFSET = np.array([-0.4, -0.75, 0.55])  # from the workspace centre, in workspace diagonals
MAP_OPACITY = 0.35


def yaw_quaternion(yaw: float) -> np.ndarray:
    """wxyz of a rotation by `yaw` [rad] about z."""
    return np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


def quaternion_yaw(wxyz) -> float:
    """Yaw [rad] of a rotation about z given as wxyz (the part about z of any rotation)."""
    w, x, y, z = wxyz
    return float(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))


def box_edges(low, high) -> np.ndarray:
    """(12, 2, 3) the edges of the axis-aligned box [low, high]."""
    corners = np.array([[(low, high)[i][0], (low, high)[j][1], (low, high)[k][2]] for i in (0, 1) for j in (0, 1) for k in (0, 1)])
    pairs = [(a, b) for a in range(8) for b in range(a + 1, 8) if bin(a ^ b).count("1") == 1]
    return corners[np.array(pairs)]


def split_by_label(mesh: trimesh.Trimesh, vertex_labels: np.ndarray) -> dict[int, trimesh.Trimesh]:
    """Label -> the faces of `mesh` whose first vertex has that label (vertices re-indexed)."""
    face_labels = vertex_labels[mesh.faces[:, 0]]
    parts = {}
    for label in np.unique(face_labels):
        faces = mesh.faces[face_labels == label]
        used, inverse = np.unique(faces, return_inverse=True)
        parts[int(label)] = trimesh.Trimesh(mesh.vertices[used], inverse.reshape(-1, 3), process=False)
    return parts


class LabDrawing:
    """Draws a layout into `server.scene` and reports gizmo drags.

    `on_obstacle_drag(name, x, y, yaw)` and `on_pulley_drag(name, position)` are called (in
    order, on viser's event loop) for every pose a gizmo reports.
    """

    def __init__(self, server: viser.ViserServer, scene: Scene, space=None,
                 on_obstacle_drag: Callable | None = None, on_pulley_drag: Callable | None = None):
        self.server = server
        self.obstacle_gizmos: dict[str, viser.TransformControlsHandle] = {}
        self.pulley_gizmos: dict[str, viser.TransformControlsHandle] = {}
        self.map_nodes: dict[str, dict[tuple, object]] = {}  # condition -> colour -> mesh
        self._map_masks: dict[str, bytes] = {}
        self._on_obstacle_drag, self._on_pulley_drag = on_obstacle_drag, on_pulley_drag
        self._cables = self._probe = None
        self._required: dict[int, object] = {}
        server.scene.set_up_direction("+z")
        low, high = np.asarray(scene.workspace.min), np.asarray(scene.workspace.max)
        server.initial_camera.look_at = (low + high) / 2
        server.initial_camera.position = (low + high) / 2 + CAMERA_OFFSET * np.linalg.norm(high - low)
        self._draw_static(scene, space)

    def _draw_static(self, scene: Scene, space) -> None:
        add = self.server.scene
        ws = scene.workspace
        edges = box_edges(ws.min, ws.max)
        add.add_line_segments("/lab/workspace", edges, colors=WORKSPACE_COLOUR, thickness=0.01)
        for name, (low, high) in (space.position_bounds(BOUND_THICKNESS) if space is not None else {}).items():
            add.add_line_segments(f"/lab/bounds/{name}", box_edges(low, high), colors=BOUND_COLOUR, thickness=0.015)
        for index, obstacle in enumerate(scene.obstacles):
            gizmo = add.add_transform_controls(
                f"/lab/obstacles/{obstacle.name}", scale=GIZMO_SCALE, active_axes=(True, True, False), depth_test=False,
                position=obstacle.pose.xyz, wxyz=yaw_quaternion(obstacle.pose.rpy[2]),
            )
            local = obstacle.local_mesh()
            roll, pitch, _ = obstacle.pose.rpy
            tilt = trimesh.transformations.quaternion_from_euler(roll, pitch, 0.0, "sxyz")  # Ry(pitch) Rx(roll), wxyz
            add.add_mesh_simple(f"/lab/obstacles/{obstacle.name}/mesh", np.asarray(local.vertices, np.float32),
                                np.asarray(local.faces, np.uint32), color=obstacle_colour(index), wxyz=tilt)
            gizmo.on_update(self._obstacle_callback(obstacle.name))
            self.obstacle_gizmos[obstacle.name] = gizmo
        for index, pulley in enumerate(scene.mss.pulleys):
            gizmo = add.add_transform_controls(f"/lab/pulleys/{pulley.name}", scale=GIZMO_SCALE, disable_rotations=True,
                                          depth_test=False, position=pulley.position)
            add.add_icosphere(f"/lab/pulleys/{pulley.name}/sphere", radius=PULLEY_RADIUS, color=CABLE_COLOURS[index % len(CABLE_COLOURS)])
            add.add_label(f"/lab/pulleys/{pulley.name}/label", pulley.name, position=(0.0, 0.0, 2 * PULLEY_RADIUS))
            gizmo.on_update(self._pulley_callback(pulley.name))
            self.pulley_gizmos[pulley.name] = gizmo

    def _obstacle_callback(self, name: str):
        async def moved(event) -> None:
            if self._on_obstacle_drag is not None:
                x, y, _ = event.target.position
                self._on_obstacle_drag(name, float(x), float(y), quaternion_yaw(event.target.wxyz))
        return moved

    def _pulley_callback(self, name: str):
        async def moved(event) -> None:
            if self._on_pulley_drag is not None:
                self._on_pulley_drag(name, tuple(float(v) for v in event.target.position))
        return moved

    # --- per update ---------------------------------------------------------------------------

    def place(self, scene: Scene) -> None:
        """Put every gizmo at the layout's pose (after an edit that did not come from it)."""
        for obstacle in scene.obstacles:
            gizmo = self.obstacle_gizmos[obstacle.name]
            gizmo.position = obstacle.pose.xyz
            gizmo.wxyz = yaw_quaternion(obstacle.pose.rpy[2])
        for pulley in scene.mss.pulleys:
            self.pulley_gizmos[pulley.name].position = pulley.position

    def draw(self, update: Update) -> None:
        """The parts of the scene that follow the evaluation: cables, probe, required points, maps.

        Nodes made once are updated in place (cheaper than a new node per update)."""
        add = self.server.scene
        pulleys = update.scene.mss.pulley_positions
        d = update.probe_point
        segments = np.stack([pulleys, np.broadcast_to(d, pulleys.shape)], axis=1).astype(np.float32)
        probe_colour = FEASIBLE_COLOUR if update.probe.feasible else INFEASIBLE_COLOUR
        if self._cables is None:
            colours = np.array([CABLE_COLOURS[i % len(CABLE_COLOURS)] for i in range(len(pulleys))], np.uint8)[:, None, :].repeat(2, axis=1)
            self._cables = add.add_line_segments("/lab/cables", segments, colors=colours, thickness=CABLE_THICKNESS)
            self._probe = add.add_icosphere("/lab/probe", radius=PROBE_RADIUS, position=tuple(d), color=probe_colour)
        else:
            self._cables.points = segments
            self._probe.position, self._probe.color = tuple(d), probe_colour
        if update.status is not None:
            for k, (point, ok) in enumerate(zip(update.status.required, update.status.required_ok)):
                colour = FEASIBLE_COLOUR if ok else INFEASIBLE_COLOUR
                if k not in self._required:
                    self._required[k] = add.add_icosphere(f"/lab/required/{k}", radius=PROBE_RADIUS, position=tuple(point), color=colour, opacity=0.7)
                self._required[k].position, self._required[k].color = tuple(point), colour
        for condition in reported():
            self._draw_map(condition, update.maps)

    def _draw_map(self, condition, maps) -> None:
        """Redraw `condition`'s map (only if it changed), one translucent mesh per colour."""
        mask = ~maps.ok(condition.name)
        attribution = condition.attribution(maps.results[condition.name])
        key = mask.tobytes() + (b"" if attribution is None else attribution[mask].tobytes())
        if self._map_masks.get(condition.name) == key:
            return
        self._map_masks[condition.name] = key
        mesh = map_mesh(maps.grid, mask)
        parts = {}
        if len(mesh.faces):
            rgb = map_colours(MapView.of(maps), condition.name, mesh.vertices)[:, :3].astype(np.int64)
            packed = (rgb[:, 0] << 16) | (rgb[:, 1] << 8) | rgb[:, 2]  # one int per colour
            parts = {(k >> 16, (k >> 8) & 255, k & 255): part for k, part in split_by_label(mesh, packed).items()}
        nodes = self.map_nodes.setdefault(condition.name, {})
        for colour, part in parts.items():
            vertices, faces = np.asarray(part.vertices, np.float32), np.asarray(part.faces, np.uint32)
            if colour in nodes:  # both props in the same atomic batch as the rest of the update
                nodes[colour].vertices, nodes[colour].faces = vertices, faces
            else:
                nodes[colour] = self.server.scene.add_mesh_simple(
                    f"/lab/maps/{condition.name}/rgb_{'_'.join(map(str, colour))}", vertices, faces,
                    color=colour, opacity=MAP_OPACITY, side="double", cast_shadow=False, receive_shadow=False,
                )
        for colour in [c for c in nodes if c not in parts]:
            nodes.pop(colour).remove()
