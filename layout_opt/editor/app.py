"""The editor: a viser server wiring the session (state, evaluation) to the drawing and the panel.

A drag of a gizmo moves the layout and sets the panel's fields to match; a typed field moves the
layout and puts the gizmo there; either way the session evaluates the newest layout and
`_show` redraws the scene and the panel in one atomic batch of messages.
"""

from pathlib import Path

import numpy as np
import viser

from mss import Scene, load_scene, save_scene

from .drawing import LabDrawing
from .panel import Panel, latency_markdown
from .session import EditorSession, Update

SCENE_SUFFIXES = (".yaml", ".yml")


def free_save_path(preferred: Path) -> Path:
    """`preferred`, or `<stem>-2<suffix>`, `-3`, ... : the first that does not exist yet."""
    candidate, k = preferred, 2
    while candidate.exists():
        candidate = preferred.with_name(f"{preferred.stem}-{k}{preferred.suffix}")
        k += 1
    return candidate


class Editor:
    """The layout editor of `scene` served at http://host:port (port 0: a free one).

    `experiment`: its bounds are drawn and its constraints checked. `default_save`: the file
    name the Save field starts with (a new file). `original`: the file the scene came from,
    which Save never replaces without the overwrite box ticked.
    """

    def __init__(self, scene: Scene, experiment=None, host: str = "127.0.0.1", port: int = 8080,
                 default_save: Path | None = None, original: Path | None = None):
        self.original = original
        self.server = viser.ViserServer(host=host, port=port, label="mss-layout edit", verbose=False)
        self.session = EditorSession(scene, experiment, show=self._show, measured=self._measured)
        self.drawing = LabDrawing(self.server, scene, self.session.space, self._dragged_obstacle, self._dragged_pulley)
        self.panel = Panel(
            self.server, lambda: self.session.scene, self.session.probe_point,
            default_save or free_save_path(Path.cwd() / f"{scene.name}-edited.yaml"),
            self.session.space.movable_obstacles if self.session.space is not None else [o.name for o in scene.obstacles[:1]],
            move_obstacle=self._typed_obstacle, move_pulley=self._typed_pulley, set_probe=self._set_probe, save=self.save,
        )
        self.server.scene.on_click()(self._clicked)
        self.session.refresh(change=False)

    @property
    def url(self) -> str:
        return f"http://{self.server.get_host()}:{self.server.get_port()}"

    def close(self) -> None:
        self.session.close()
        self.server.stop()

    # --- edits --------------------------------------------------------------------------------

    def _dragged_obstacle(self, name: str, x: float, y: float, yaw: float) -> None:
        self.session.move_obstacle(name, x=x, y=y, yaw=yaw)
        self.panel.follow(self.session.scene)

    def _dragged_pulley(self, name: str, position) -> None:
        self.session.move_pulley(name, **dict(zip("xyz", position)))
        self.panel.follow(self.session.scene)

    def _typed_obstacle(self, name: str, **axes) -> None:
        self.session.move_obstacle(name, **axes)
        self.drawing.place(self.session.scene)

    def _typed_pulley(self, name: str, **axes) -> None:
        self.session.move_pulley(name, **axes)
        self.drawing.place(self.session.scene)

    def _set_probe(self, point) -> None:
        if not np.allclose(point, self.session.probe_point, rtol=0, atol=1e-12):
            self.session.set_probe(point)

    def _clicked(self, event) -> None:
        """A click in the 3D view puts the probe where the ray meets the plane at the probe's height."""
        origin, direction = np.asarray(event.ray_origin, float), np.asarray(event.ray_direction, float)
        height = self.session.probe_point[2]
        if abs(direction[2]) < 1e-9:
            return
        t = (height - origin[2]) / direction[2]
        if t <= 0:
            return
        point = origin + t * direction
        self.panel.probe.value = tuple(float(v) for v in point)  # its callback moves the probe

    # --- output -------------------------------------------------------------------------------

    def _show(self, update: Update) -> None:
        with self.server.atomic():
            self.drawing.draw(update)
            self.panel.show(update)
        self.server.flush()

    def _measured(self) -> None:
        """After an edit's update is shown and timed: the latency line."""
        self.panel.latency.content = latency_markdown(self.session.median_latency, len(self.session.latencies), self.session.coalesced)

    def save(self, path: Path, overwrite: bool = False) -> str:
        """Write the layout as edited to `path` (a scene YAML, atomically); the message for the panel.

        An existing file (the original scene included) is replaced only with `overwrite`.
        """
        path = Path(path).expanduser()
        if path.suffix not in SCENE_SUFFIXES:
            return f"not saved: '{path}' must end in .yaml or .yml"
        if not path.parent.is_dir():
            return f"not saved: folder '{path.parent}' does not exist"
        if path.is_dir():
            return f"not saved: '{path}' is a folder"
        if path.exists() and not overwrite:
            which = "the original scene" if self.original is not None and path.resolve() == self.original.resolve() else "a file"
            return f"not saved: '{path}' is {which} that exists; tick 'overwrite an existing file' to replace it"
        scene = self.session.scene
        save_scene(scene, path)
        check = load_scene(path)
        if check != scene:
            return f"saved to '{path}', but it reads back differently; report this"
        return f"saved to '{path}'"
