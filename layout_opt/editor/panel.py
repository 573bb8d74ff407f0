"""The editor's side panel in viser: volumes, status, number fields, the probe and saving.

Fields (so that a keyboard user and a test can set a pose exactly):

    Obstacles / <name>:  x [m], y [m], z [m], yaw [deg]
    Pulleys / <name>:    x [m], y [m], z [m]
    Probe:               D [m] (a vector); a click in the 3D view sets x, y at the probe's height
    Save:                file, overwrite (the explicit confirmation), Save

A field's callback applies its value only when it differs from the layout's, so setting the
fields to match the layout (after a drag) changes nothing.
"""

import math
from pathlib import Path
from typing import Callable

import numpy as np
import viser

from mss import Scene, infeasible_label, volume_labels

from .session import Update

FIELD_TOLERANCE = 1e-9  # m or deg: a field this close to the layout's value is the layout's value
LENGTH_STEP = 0.001  # m
ANGLE_STEP = 0.1  # deg


def _volume_share(volume: float, workspace: float) -> str:
    return f"{volume:.3f} m^3 ({volume / workspace:.1%})"


def volumes_markdown(update: Update) -> str:
    """The panel's volume text: the feasible volume and its parts [m^3]."""
    volumes = update.maps.volumes
    workspace = volumes["workspace"]
    lines = [
        f"**feasible volume: {volumes['feasible']:.3f} m^3** ({volumes['feasible'] / workspace:.1%} of {workspace:.2f} m^3)",
        "",
        *(f"- {label}: {_volume_share(volumes[key], workspace)}" for key, label in volume_labels()[1:]),
        f"- {infeasible_label()}: {_volume_share(volumes['infeasible'], workspace)}",
    ]
    if not math.isclose(update.volumes["feasible_m3"], volumes["feasible"]):
        lines.append(f"- feasible in the objective's region: {update.volumes['feasible_m3']:.3f} m^3")
    return "\n".join(lines)


def latency_markdown(median_latency: float | None, updates: int, coalesced: int) -> str:
    """The server's measure of change -> update shown [ms]."""
    if median_latency is None:
        return "update latency: no edit yet"
    return f"update latency: median {1e3 * median_latency:.0f} ms over {updates} updates ({coalesced} coalesced)"


def status_markdown(update: Update) -> str:
    """The journal's verdict on the layout, named as the journal names it."""
    status = update.status
    if status is None:
        return "no experiment: constraints not checked (start with --experiment)"
    if status.name.startswith("rejected:"):
        head = f"**{status.name}**: breaks the {status.name.split(':', 1)[1]} constraint by {status.violation:.3f} m"
    elif status.name == "infeasible:required_feasible":
        head = f"**{status.name}**: {int(status.violation)} of {len(status.required)} required points not feasible"
    elif status.name == "infeasible:required_path":
        head = f"**{status.name}**: {status.detail}"
    else:
        head = "**ok**: meets every constraint"
    lines = [head]
    for k, (point, ok) in enumerate(zip(status.required, status.required_ok)):
        lines.append(f"- required_feasible[{k}] at ({', '.join(f'{c:.2f}' for c in point)}): {'feasible' if ok else 'NOT feasible'}")
    if status.outside_bounds:
        lines.append(f"- outside the search bounds: {', '.join(status.outside_bounds)}")
    return "\n".join(lines)


class Panel:
    """The GUI controls; edits go to the `session`-like callbacks given.

    `current()` gives the layout as edited so far; the obstacles named in `expanded` have
    their fields shown at start; `move_obstacle(name, **axes)`,
    `move_pulley(name, **axes)`, `set_probe(point)` and `save(path, overwrite) -> message` are
    called from viser's callbacks.
    """

    def __init__(self, server: viser.ViserServer, current: Callable[[], Scene], probe_point, default_save: Path, expanded: list[str],
                 move_obstacle: Callable, move_pulley: Callable, set_probe: Callable, save: Callable):
        gui = server.gui
        self._current = current
        scene = current()
        self.volumes = gui.add_markdown("evaluating ...")
        self.latency = gui.add_markdown(latency_markdown(None, 0, 0))
        self.status = gui.add_markdown("")
        self.obstacle_fields: dict[str, dict[str, viser.GuiInputHandle]] = {}
        self.pulley_fields: dict[str, dict[str, viser.GuiInputHandle]] = {}
        with gui.add_folder("Probe"):
            self.probe = gui.add_vector3("D [m]", tuple(float(v) for v in probe_point), step=0.01)
            self.probe_text = gui.add_markdown("")
        self.probe.on_update(lambda event: set_probe(np.array(event.target.value, float)))
        with gui.add_folder("Obstacles"):
            for obstacle in scene.obstacles:
                with gui.add_folder(obstacle.name, expand_by_default=obstacle.name in expanded):
                    fields = {axis: gui.add_number(f"{axis} [m]", float(value), step=LENGTH_STEP) for axis, value in zip("xyz", obstacle.pose.xyz)}
                    fields["yaw"] = gui.add_number("yaw [deg]", float(np.degrees(obstacle.pose.rpy[2])), step=ANGLE_STEP)
                for axis, field in fields.items():
                    field.on_update(self._obstacle_callback(obstacle.name, axis, move_obstacle))
                self.obstacle_fields[obstacle.name] = fields
        with gui.add_folder("Pulleys", expand_by_default=False):
            for pulley in scene.mss.pulleys:
                with gui.add_folder(pulley.name, expand_by_default=False):
                    fields = {axis: gui.add_number(f"{axis} [m]", float(value), step=LENGTH_STEP) for axis, value in zip("xyz", pulley.position)}
                for axis, field in fields.items():
                    field.on_update(self._pulley_callback(pulley.name, axis, move_pulley))
                self.pulley_fields[pulley.name] = fields
        with gui.add_folder("Save"):
            self.save_path = gui.add_text("file", str(default_save))
            self.overwrite = gui.add_checkbox("overwrite an existing file", False)
            self.save_button = gui.add_button("Save scene")
            self.save_message = gui.add_markdown("")
        self.save_button.on_click(lambda _: self._save(save))

    def _obstacle_callback(self, name: str, axis: str, move: Callable):
        def changed(event) -> None:
            value = float(event.target.value)
            pose = self._current().obstacle(name).pose
            current = math.degrees(pose.rpy[2]) if axis == "yaw" else pose.xyz["xyz".index(axis)]
            if abs(value - current) > FIELD_TOLERANCE:
                move(name, **{axis: math.radians(value) if axis == "yaw" else value})
        return changed

    def _pulley_callback(self, name: str, axis: str, move: Callable):
        def changed(event) -> None:
            value = float(event.target.value)
            current = next(p.position for p in self._current().mss.pulleys if p.name == name)["xyz".index(axis)]
            if abs(value - current) > FIELD_TOLERANCE:
                move(name, **{axis: value})
        return changed

    def _save(self, save: Callable) -> None:
        self.save_message.content = save(Path(self.save_path.value.strip()), bool(self.overwrite.value))
        self.overwrite.value = False

    def follow(self, scene: Scene) -> None:
        """Set every field to the layout's value (the edit came from elsewhere, e.g. a gizmo)."""
        for obstacle in scene.obstacles:
            fields = self.obstacle_fields[obstacle.name]
            for axis, value in zip("xyz", obstacle.pose.xyz):
                fields[axis].value = float(value)
            fields["yaw"].value = float(np.degrees(obstacle.pose.rpy[2]))
        for pulley in scene.mss.pulleys:
            for axis, value in zip("xyz", pulley.position):
                self.pulley_fields[pulley.name][axis].value = float(value)

    def show(self, update: Update) -> None:
        self.volumes.content = volumes_markdown(update)
        self.status.content = status_markdown(update)
        self.probe_text.content = update.probe.text()
