"""The review recording of a run, or of one scene: an .rrd file for the rerun viewer.

One rerun recording, written to a file (no viewer needed), with a default blueprint
(`review_blueprint`: the lab in 3D beside the time-series plots). Everything 3D is in the lab
frame: metres, right-handed, z up. Entity tree:

    lab                        ViewCoordinates RIGHT_HAND_Z_UP                         static
    lab/workspace              Boxes3D: the grid box of D positions                    static
    lab/obstacles/<name>       Mesh3D; a fixed obstacle in the lab frame (static), a movable one
                               in its body frame (static) under a Transform3D per candidate
    lab/pulley_bounds/<name>   Boxes3D: the search bounds of a movable pulley          static
    lab/pulleys                Points3D, labelled                        per candidate, where they move
    lab/cables                 LineStrips3D: every cable to a few feasible D positions
    lab/platform               Points3D: those D positions
    lab/maps/collision/<name>  Mesh3D: where obstacle <name> blocks (W_c is their union), in its colour
    lab/maps/force             Mesh3D of W_f, coloured by the tension bound that binds
    lab/feasible_points        Points3D: feasible D positions (`review_maps.FEASIBLE_POINT_STRIDE`)
    lab/required_points        Points3D: the experiment's required_feasible points
    volumes/<key>              Scalars [m^3]: feasible_m3, best_m3, collision_infeasible_m3,
                               force_infeasible_m3
    parameters/<axis>          Scalars: each design parameter (m or rad), `<name>.<axis>`
    relocation/relocation_m    Scalars [m]: the relocation effort against the baseline
    front                      EncodedImage: the trade-off front as it grows (`front_recording`)
    candidate                  TextDocument (markdown): parameters and constraint status
    best                       TextDocument: the best so far, logged where it changes (id order)
    legend                     TextDocument: what the colours mean                     static

Time: the sequence timeline `candidate` (the candidate id; `evaluate --rrd` records id 0). A
finished run shows its best candidate again one step after its last candidate (its layout, maps
and text; no scalars), where the viewer opens. A rejected candidate (never evaluated) gets its
text entry and parameter scalars only; an evaluated one gets everything above. Its volumes and
maps are those of the evaluation the objective used (its `MapView`, returned by the worker),
so they equal the journal's; only a layout the objective did not evaluate over the grid (its
required points or paths failed), or a candidate of an earlier session of a resumed run, is
evaluated here, by an `mss.evaluate.Evaluator` (which reuses what did not change).

A recording that scales: candidates are recorded in id order whatever order the workers finish
them in, so every entity's entries are sorted on the timeline; the 3D entities per candidate
(pulleys, each map, feasible points) are logged only where they differ from the candidate
before (the viewer shows the latest entry): with fixed pulleys the force map and the maps of
the obstacles that do not move are logged once. Rows are cut into chunks every
`CANDIDATES_PER_CHUNK` candidates, never by the clock, so the same run writes the same
entities, times and values in the same chunks (only the recording id and row ids differ).
"""

import hashlib
import os
from pathlib import Path

import numpy as np
import rerun as rr
import trimesh

from mss import Evaluator, FeasibilityMaps, Scene, check_points, partial_path, remove_dead_partials, reported

from .colours import (
    CABLE_COLOURS,
    FEASIBLE_COLOUR,
    MAP_ALPHA,
    NO_DISTRIBUTION_COLOUR,
    OBSTACLE_COLOURS,
    OVERLOAD_COLOUR,
    PLAIN_VOLUME_COLOUR,
    SLACK_COLOUR,
    VOLUME_COLOURS,
    map_colours,
    obstacle_colour,
)
from .journal import VOLUME_KEYS, Candidate
from .map_view import MapView
from .objective import objective_volumes, required_points
from .review_blueprint import TIMELINE, review_blueprint
from .review_maps import FEASIBLE_POINT_STRIDE, display_map, feasible_display_points

APPLICATION_ID = "mss-layout"

CANDIDATES_PER_CHUNK = 64  # rows are flushed into the file after every this many recorded candidates
CABLE_TARGETS = ((0.5, 0.5), (0.25, 0.25), (0.75, 0.25), (0.75, 0.75), (0.25, 0.75))  # xy fractions of the box
CABLE_TARGET_HEIGHT = 0.5  # fraction of the box height
PULLEY_BOUND_THICKNESS = 0.05  # m: a pulley box along an axis that does not move

def cable_targets(maps: MapView) -> np.ndarray:
    """(K, 3), K <= 5: the feasible grid points nearest to fixed spots spread over the workspace."""
    feasible = maps.points[maps.feasible]
    if not len(feasible):
        return np.zeros((0, 3))
    low, high = maps.grid.box_min, maps.grid.box_max
    spots = np.array([[fx, fy, CABLE_TARGET_HEIGHT] for fx, fy in CABLE_TARGETS]) * (high - low) + low
    offsets = feasible[None, :, :] - spots[:, None, :]
    chosen = np.unique(np.einsum("ijk,ijk->ij", offsets, offsets).argmin(axis=1))  # squared distances: the same nearest, 4x faster
    return feasible[chosen]


def _mesh3d(mesh: trimesh.Trimesh, colours=None, albedo=None) -> rr.Mesh3D:
    return rr.Mesh3D(
        vertex_positions=np.asarray(mesh.vertices, np.float32),
        triangle_indices=np.asarray(mesh.faces, np.uint32),
        vertex_normals=np.asarray(mesh.vertex_normals, np.float32),
        vertex_colors=colours,
        albedo_factor=albedo,
    )


def _format_value(axis_name: str, value: float) -> str:
    if axis_name.rsplit(".", 1)[-1] in ("roll", "pitch", "yaw"):
        return f"{value:.4f} rad ({np.degrees(value):.1f} deg)"
    return f"{value:.4f} m"


class Recorder:
    """Writes one recording: static parts at start, then `record(...)` per candidate.

    `path`: the .rrd file; written through a temporary sibling and renamed on `close`, so the
    file at `path` is always a whole recording. `space` (a `DesignSpace`) and `experiment`
    are given for a run; without them every obstacle is fixed and there are no parameters.
    """

    def __init__(self, path, scene: Scene, space=None, experiment=None, name: str | None = None):
        self.path = Path(path)
        self.scene, self.space, self.experiment = scene, space, experiment
        self.evaluator = Evaluator()
        self.movable = list(space.movable_obstacles) if space is not None else []
        self._partial = partial_path(self.path)
        remove_dead_partials(self.path)
        self._waiting: dict[int, Candidate] = {}  # finished, not yet recorded (a lower id is still to come)
        self._next_id = 0  # the id recorded next, in id order
        self._best: float | None = None
        self._best_candidate: Candidate | None = None  # the run's best, from `on_finish`
        self._best_view: MapView | None = None  # its maps, if evaluated in this session
        self._shown: dict[str, bytes] = {}  # entity -> digest of what its latest entry shows
        self._recorded: set[int] = set()
        # flushed by `record` every CANDIDATES_PER_CHUNK candidates (and at the end), never by the clock
        self.rec = rr.RecordingStream(APPLICATION_ID, batcher_config=rr.ChunkBatcherConfig.NEVER())
        self.rec.set_log_time_enabled(False)
        self.rec.set_log_tick_enabled(False)
        with_front = experiment is not None and experiment.objective.trade_off is not None
        self.rec.save(self._partial, default_blueprint=review_blueprint(space is not None, with_front=with_front))
        self.rec.send_recording_name(name or scene.name)
        self.front = None
        if with_front:  # matplotlib (the front's PNG) is imported only by runs that have a front
            from .front_recording import FrontLog

            self.front = FrontLog(self.rec, TIMELINE, name or scene.name)
        self._log_static()
        self.rec.flush()  # static rows in chunks of their own: the batcher orders an entity's static and temporal chunks at random

    # --- the parts logged once ---------------------------------------------------------------

    def _log_static(self) -> None:
        log = self.rec.log
        log("lab", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        ws = self.scene.workspace
        log("lab/workspace", rr.Boxes3D(mins=[ws.min], sizes=[np.subtract(ws.max, ws.min)], colors=[(90, 90, 90)],
                                        fill_mode="majorwireframe", radii=0.008, labels=["workspace"], show_labels=False), static=True)
        for index, obstacle in enumerate(self.scene.obstacles):
            colour = obstacle_colour(index)
            if obstacle.name in self.movable:
                log(f"lab/obstacles/{obstacle.name}", _mesh3d(obstacle.local_mesh(), albedo=colour), static=True)
            else:
                log(f"lab/obstacles/{obstacle.name}", _mesh3d(obstacle.world_mesh(), albedo=colour), static=True)
        for name, (low, high) in self._pulley_bounds().items():
            log(f"lab/pulley_bounds/{name}", rr.Boxes3D(mins=[low], sizes=[high - low], colors=[(200, 150, 0)],
                                                        fill_mode="majorwireframe", radii=0.01, labels=[f"{name} bounds"]), static=True)
        points = {"feasible_m3": [rr.SeriesPoints(colors=[FEASIBLE_COLOUR], names=["feasible_m3"], marker_sizes=[3.0])]}
        for key in ("feasible_m3", "best_m3", *VOLUME_KEYS[1:]):  # one row per entity: one chunk, whatever the batcher
            log(f"volumes/{key}", rr.SeriesLines(colors=[VOLUME_COLOURS.get(key, PLAIN_VOLUME_COLOUR)], names=[key]), *points.get(key, []), static=True)
        for index, name in enumerate(self.space.names if self.space is not None else []):
            log(f"parameters/{name}", rr.SeriesLines(colors=[OBSTACLE_COLOURS[index % 10]], names=[name]), static=True)
        log("legend", rr.TextDocument(self._legend(), media_type=rr.MediaType.MARKDOWN), static=True)

    def _pulley_bounds(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Pulley name -> (min, max) [m] of the box it may move in (movable pulleys only)."""
        if self.space is None:
            return {}
        pulleys = {p.name for p in self.scene.mss.pulleys}
        return {name: box for name, box in self.space.position_bounds(PULLEY_BOUND_THICKNESS).items() if name in pulleys}

    def _legend(self) -> str:
        lines = ["## Colours", "", "**Collision map** (W_c, where a cable or the platform touches an obstacle): one map per obstacle, "
                 "where it blocks whatever the others do, in its colour:", ""]
        for index, obstacle in enumerate(self.scene.obstacles):
            lines.append(f"- {obstacle.name}: rgb{obstacle_colour(index)}" + (" (movable)" if obstacle.name in self.movable else ""))
        lines += [
            "", "**Force map** (W_f, where no cable tension distribution holds the suspension force), by the bound that binds:", "",
            f"- blue rgb{SLACK_COLOUR}: f_min (a cable would go slack)",
            f"- red rgb{OVERLOAD_COLOUR}: f_max (a cable would be overloaded)",
            f"- grey rgb{NO_DISTRIBUTION_COLOUR}: no distribution at all",
            "", "**Feasible points**: green, every {} grid point in x, {} in y and {} in z. ".format(*FEASIBLE_POINT_STRIDE) +
            "**Cables**: the cables to up to five feasible D positions spread over the workspace.",
            "", "Time: the `candidate` timeline is the candidate id. A rejected candidate was never evaluated: "
            "it has its text and parameters only, and the 3D view still shows the last evaluated candidate.",
        ]
        return "\n".join(lines)

    # --- one candidate -------------------------------------------------------------------------

    def on_finish(self, candidate: Candidate, best=None) -> None:
        """The `Run.on_finish` callback. Candidates finish in any order (parallel workers); each is
        recorded once every lower id is, so the file does not depend on the workers' timing. The
        first candidate of a later generation releases what still waits of the earlier ones (an
        id missing there is another driver's), and so does `close`."""
        self._best_candidate = best
        if best is not None and best.id == candidate.id:
            self._best_view = candidate.view
        if self._waiting and candidate.generation > max(c.generation for c in self._waiting.values()):
            self._release(everything=True)
        self._waiting[candidate.id] = candidate
        self._release()

    def _release(self, everything: bool = False) -> None:
        """Record the waiting candidates in id order: those next in line, or `everything`."""
        while self._waiting and (everything or self._next_id in self._waiting):
            candidate = self._waiting.pop(min(self._waiting))
            self._record_candidate(candidate)
            self._next_id = candidate.id + 1

    def _record_candidate(self, candidate: Candidate) -> None:
        """Record `candidate` (its layout rebuilt from the design space)."""
        layout = None
        if candidate.evaluated:
            layout = self.space.layout(candidate.values, baseline=candidate.id == 0)
        self.record(candidate.id, candidate.values, candidate.status, layout, candidate.view, generation=candidate.generation,
                    violation=candidate.violation, has_volumes="feasible_m3" in candidate.volumes,
                    relocation=candidate.relocation_m, detail=candidate.detail)
        if self.front is not None:
            self.front.add(candidate)

    def record(self, candidate_id: int, values, status: str, layout: Scene | None, view: MapView | None = None,
               generation: int | None = None, violation: float = 0.0, has_volumes: bool = True,
               relocation: float | None = None, detail: str = "") -> dict | None:
        """Log candidate `candidate_id` (in id order). `layout` None: not evaluated (rejected).
        Returns its volumes [m^3].

        `view`: its maps if already computed (else evaluated here). `has_volumes`:
        the objective gave it a volume (false for a candidate whose required points fail).
        `relocation`: its relocation effort [m]; `detail`: why it is infeasible, in words.
        """
        rec = self.rec
        rec.set_time(TIMELINE, sequence=int(candidate_id))
        names = self.space.names if self.space is not None else []
        for name, value in zip(names, values):
            rec.log(f"parameters/{name}", rr.Scalars(float(value)))
        if relocation is not None:
            rec.log("relocation/relocation_m", rr.Scalars(float(relocation)))
        volumes = None
        if layout is not None:
            view = view if view is not None else MapView.of(self.evaluator.evaluate(layout))
            volumes = self._log_layout(layout, view, status)
            if has_volumes:
                for key, value in volumes.items():
                    rec.log(f"volumes/{key}", rr.Scalars(value))
            else:
                volumes = None
        text = self._text(candidate_id, generation, names, values, status, violation, volumes, layout is not None, relocation, detail)
        rec.log("candidate", rr.TextDocument(text, media_type=rr.MediaType.MARKDOWN))
        self._log_best(int(candidate_id), volumes["feasible_m3"] if volumes is not None and status == "ok" else None)
        self._recorded.add(int(candidate_id))
        if len(self._recorded) % CANDIDATES_PER_CHUNK == 0:
            rec.flush()
        return volumes

    def _log_best(self, candidate_id: int, volume: float | None) -> None:
        """The best feasible volume over ids <= `candidate_id` (candidates come in id order)."""
        if volume is not None and (self._best is None or volume > self._best):
            self._best = volume
            self.rec.log("best", rr.TextDocument(
                f"## Best so far: candidate {candidate_id}\n\nfeasible {volume:.3f} m^3", media_type=rr.MediaType.MARKDOWN))
        if self._best is not None:
            self.rec.log("volumes/best_m3", rr.Scalars(self._best))

    def _log_layout(self, layout: Scene, maps: MapView, status: str) -> dict:
        log = self.rec.log
        for name in self.movable:
            transform = layout.obstacle(name).transform
            log(f"lab/obstacles/{name}", rr.Transform3D(translation=transform[:3, 3], mat3x3=transform[:3, :3]))
        pulleys = layout.mss.pulley_positions
        names = [p.name for p in layout.mss.pulleys]
        if self._changed("lab/pulleys", pulleys):
            log("lab/pulleys", rr.Points3D(pulleys, radii=0.06, colors=[CABLE_COLOURS[i % len(CABLE_COLOURS)] for i in range(len(pulleys))],
                                           labels=names, show_labels=True))
        targets = cable_targets(maps)
        strips = [np.array([d, p]) for d in targets for p in pulleys]
        colours = [CABLE_COLOURS[i % len(CABLE_COLOURS)] for _ in targets for i in range(len(pulleys))]
        log("lab/cables", rr.LineStrips3D(strips, radii=max(layout.mss.cable_radius, 0.005), colors=colours))
        log("lab/platform", rr.Points3D(targets, radii=max(layout.mss.platform_radius, 0.02), colors=[(20, 20, 20)]))
        self._log_maps(maps)
        if self.experiment is not None and self.experiment.constraints.required_feasible:
            self._log_required(layout, status)
        region = self.experiment.objective.region if self.experiment is not None else None
        return objective_volumes(maps, region)

    def _changed(self, entity: str, *arrays) -> bool:
        """Whether `entity` must be logged to show `arrays`: not if its latest entry (at the
        candidate before, as candidates come in id order) already shows them."""
        digest = hashlib.blake2b(digest_size=16)
        for array in arrays:
            digest.update(np.ascontiguousarray(array).tobytes())
        key = digest.digest()
        if self._shown.get(entity) == key:
            return False
        self._shown[entity] = key
        return True

    def _log_maps(self, maps: MapView) -> None:
        """The collision map (per obstacle), the force map and the feasible points, each only when
        it changed (the viewer shows the latest one logged at or before a candidate)."""
        for condition in reported():
            per_obstacle = maps.failing_by_obstacle(condition.name)
            if per_obstacle is not None:
                for index, (obstacle, mask) in enumerate(per_obstacle.items()):
                    self._log_map(f"lab/maps/{condition.name}/{obstacle}", maps, mask, np.packbits(mask),
                                  albedo=(*obstacle_colour(index), MAP_ALPHA))
            else:
                causes = maps.causes[condition.name]
                self._log_map(f"lab/maps/{condition.name}", maps, maps.failing(condition.name), maps.failing_bits[condition.name],
                              *(() if causes is None else (causes,)), coloured_by=condition.name)
        if self._changed("lab/feasible_points", maps.feasible_bits):
            shown = feasible_display_points(maps.grid, maps.feasible)
            self.rec.log("lab/feasible_points", rr.Points3D(shown, radii=0.02, colors=[FEASIBLE_COLOUR]))

    def _log_map(self, entity: str, maps: MapView, mask, *key, albedo=None, coloured_by: str | None = None) -> None:
        """The map of `mask` at `entity` if `key` (arrays) differs from its latest entry; one
        colour (`albedo`) or coloured by cause (`coloured_by`, a condition name)."""
        before = entity in self._shown
        if not self._changed(entity, *key):
            return
        mesh = display_map(maps.grid, mask)
        if not len(mesh.faces):
            if before:  # nothing to clear at an entity never logged
                self.rec.log(entity, rr.Clear(recursive=False))
            return
        colours = None if coloured_by is None else map_colours(maps, coloured_by, mesh.vertices)
        self.rec.log(entity, _mesh3d(mesh, colours, albedo))

    def _log_required(self, layout: Scene, status: str) -> None:
        """The required points: all feasible if the candidate passed them, else checked here."""
        required = required_points(layout, self.experiment.constraints.required_feasible)
        ok = check_points(layout, required).feasible if status == "infeasible:required_feasible" else np.ones(len(required), bool)
        self.rec.log("lab/required_points", rr.Points3D(
            required, radii=0.08, colors=[FEASIBLE_COLOUR if f else OVERLOAD_COLOUR for f in ok],
            labels=["required: feasible" if f else "required: NOT feasible" for f in ok]))

    def _text(self, candidate_id, generation, names, values, status, violation, volumes, evaluated, relocation=None, detail="") -> str:
        title = f"## Candidate {candidate_id}" + (f" (generation {generation})" if generation is not None else "") + f": {status}"
        lines = [title, ""]
        if status.startswith("rejected:"):
            lines.append(f"Rejected before evaluation: breaks the `{status.split(':', 1)[1]}` constraint by {violation:.3f} m. "
                         "The 3D view still shows the last evaluated candidate.")
        elif status.startswith("infeasible:"):
            what = status.split(":", 1)[1]
            if not detail:
                detail = f"{violation:.0f} required point(s) not feasible" if what == "required_feasible" else f"breaks `{what}` by {violation:.3f} m"
            lines.append(f"Evaluated, but does not count as a solution: {detail}.")
        if relocation is not None:
            lines += ["", f"Relocation effort against the baseline: {relocation:.3f} m."]
        if names:
            lines += ["", "| parameter | value | bounds |", "| --- | --- | --- |"]
            for axis, value in zip(self.space.axes, values):
                lines.append(f"| {axis.name} | {_format_value(axis.name, float(value))} | [{axis.low:g}, {axis.high:g}] |")
        if volumes is not None:
            box = float(np.prod(np.subtract(self.scene.workspace.max, self.scene.workspace.min)))
            lines += ["", "| volume | m^3 | share of the workspace |", "| --- | --- | --- |"]
            for key, value in volumes.items():
                lines.append(f"| {key.removesuffix('_m3').replace('_', ' ')} | {value:.3f} | {value / box:.1%} |")
        elif evaluated:
            lines += ["", "The maps shown are this layout's; it has no volume in the journal."]
        return "\n".join(lines) + "\n"

    # --- the end ---------------------------------------------------------------------------------

    def close(self) -> None:
        """Show the run's best again after its last candidate (where the viewer opens), send the
        final blueprint, finish the file and move it into place."""
        if self.rec is None:
            return
        self._release(everything=True)
        best = self._best_candidate
        if best is not None and self._recorded:
            self._show_best_again(best, max(self._recorded) + 1)
        self.rec.flush()
        self.rec.disconnect()
        self.rec = None
        os.replace(self._partial, self.path)

    def _show_best_again(self, best: Candidate, review_time: int) -> None:
        self.rec.set_time(TIMELINE, sequence=review_time)
        layout = self.space.layout(best.values, baseline=best.id == 0)
        view = self._best_view if self._best_view is not None else MapView.of(self.evaluator.evaluate(layout))
        volumes = self._log_layout(layout, view, best.status)
        text = self._text(best.id, best.generation, self.space.names, best.values, best.status, best.violation, volumes, True,
                          best.relocation_m, best.detail)
        self.rec.log("candidate", rr.TextDocument(
            f"# The run's best, shown again after its last candidate\n\n{text}", media_type=rr.MediaType.MARKDOWN))
        self.rec.send_blueprint(review_blueprint(True, best.id, self.front is not None), make_active=True, make_default=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def record_scene(path, scene: Scene, maps: FeasibilityMaps | None = None) -> dict:
    """Record one scene (`evaluate --rrd`) as candidate 0; return its volumes [m^3]."""
    with Recorder(path, scene) as recorder:
        return recorder.record(0, [], "ok", scene, None if maps is None else MapView.of(maps))
