"""The feasibility conditions at a position of D, as one list: `CONDITIONS`.

A position is feasible when every condition holds there (the AND over the list). Each
`Condition` has a name, evaluates at points (the vectorised fast path or the per-point
reference, same result), says how an `Evaluator` may keep its result between layouts (what it
depends on), how the safe maps bound the positions where it fails (`safe_bound`: a closed mesh
or certified cells, `mss.safe_maps`), and, if it is reported as a set of its own, that set's name,
its STL map and its words. Every list of set names (volumes, maps, safe maps, journal columns,
export, recording, editor) is derived from `CONDITIONS` here, so a new condition is a class here
and its entry in the list.

Data form: points (N, 3) [m] in the lab frame; a condition's result is its own array or named
tuple of arrays (N, ...); `ok(result)` its (N,) bool mask.
"""

from typing import Callable

import numpy as np

from .collision import PointSet, collisions, collisions_reference, combine_columns, obstacle_collisions
from .collision.culling import point_blocks
from .kinematics import kinematic_ok
from .tension import tension_margin, tension_margin_reference

MARGIN_TOLERANCE = 1e-9  # [N] round-off of an exactly balanced distribution still counts as feasible

Keep = Callable[..., object]  # keep(key, compute, counter=None): the Evaluator's store for one condition


class Condition:
    """One feasibility condition (see the module docstring).

    name: the key of its result in `PointFeasibility.results` (and of its recording entity).
    stage: the timing stage its evaluation is counted in.
    mask_name: the name of its (N,) mask in `maps.npz`.
    set_name: the volume key of the set where it fails (None: counted in "infeasible" only).
    map_stem: the file stem of that set's STL map (None: no map of its own).
    words, symbol: that set in words and as the paper's symbol, for reports ("force-infeasible",
        "W_f"); a condition without a set is named by its `words` alone ("cable lengths").
    failure_words: where it fails, as report.md's safe-maps paragraph words it ("at which the MSS
        collides", "has no tension distribution within the limits").
    safe_stage: the timing stage of its part of the safe maps.
    """

    name: str
    stage: str
    mask_name: str
    set_name: str | None = None
    map_stem: str | None = None
    words: str = ""
    symbol: str | None = None
    failure_words: str
    safe_stage: str

    @property
    def label(self) -> str:
        return f"{self.words} ({self.symbol})" if self.symbol else self.words

    def check(self, scene, points, cables, method: str, progress) -> object:
        """The result at `points` (N, 3); `cables()` gives their `mss.kinematics.CableField`."""
        raise NotImplementedError

    def check_kept(self, scene, grid_key, points, cables, keep: Keep) -> object:
        """The fast-path result on a grid, through `keep` (what an `Evaluator` reuses)."""
        raise NotImplementedError

    def ok(self, result) -> np.ndarray:
        raise NotImplementedError

    def arrays(self, result) -> dict:
        """Its per-point arrays by name (what `maps.npz` holds besides its mask)."""
        return {}

    def attribution(self, result) -> np.ndarray | None:
        """(N,) int: what causes the failure at each point (for colouring its map), or None."""
        return None

    def per_obstacle(self, result) -> np.ndarray | None:
        """(N, n_obstacles) bool: where each obstacle, whatever the others, makes it fail (its map
        drawn per obstacle, so an obstacle that does not move keeps its part), or None."""
        return None

    def safe_bound(self, scene, lattice):
        """What contains every position of D in the box of `scene.workspace` where it fails: an
        `mss.safe_maps.MeshBound` (a closed mesh) or `CellBound` (a certified classifier over the
        cells of `lattice`, a `mss.certified_cells.CellLattice`)."""
        raise NotImplementedError


def _pulleys(scene) -> tuple:
    return tuple(p.position for p in scene.mss.pulleys)


class Reachable(Condition):
    """Every cable length within `cable_length_limits` (true everywhere without limits)."""

    name, stage, mask_name, words = "reachable", "kinematics", "kinematic_ok", "cable lengths"
    failure_words, safe_stage = "a cable outside its length limits", "length_cells"

    def check(self, scene, points, cables, method, progress):
        return kinematic_ok(cables().lengths, scene.mss.cable_length_limits)

    def check_kept(self, scene, grid_key, points, cables, keep):
        limits = scene.mss.cable_length_limits
        return keep((grid_key, _pulleys(scene), limits), lambda: kinematic_ok(cables().lengths, limits), "kinematics")

    def ok(self, result):
        return result

    def safe_bound(self, scene, lattice):
        from .safe_force import LengthCells, length_witnesses
        from .safe_maps import CellBound

        return CellBound(LengthCells(scene.mss).classify, lambda points: length_witnesses(scene.mss, points))


class ForceFeasible(Condition):
    """A cable tension distribution within the limits holds the suspension force (W_f outside)."""

    name, stage, mask_name = "force", "tension", "force_feasible"
    set_name, map_stem, words, symbol = "force_infeasible", "force_map", "force-infeasible", "W_f"
    failure_words, safe_stage = "has no tension distribution within the limits", "force_cells"

    def check(self, scene, points, cables, method, progress):
        mss = scene.mss
        if method == "fast":
            return tension_margin(cables().directions, mss.tension_limits, mss.suspension_force_range)
        report = (lambda done: progress("tension", done, len(points))) if progress else None
        return tension_margin_reference(cables().directions, mss.tension_limits, mss.suspension_force_range, report)

    def check_kept(self, scene, grid_key, points, cables, keep):
        mss = scene.mss
        key = (grid_key, _pulleys(scene), mss.tension_limits, mss.suspension_force_range)
        return keep(key, lambda: tension_margin(cables().directions, mss.tension_limits, mss.suspension_force_range), "tension")

    def ok(self, result):
        return result.margin >= -MARGIN_TOLERANCE

    def arrays(self, result):
        return {"tension_margin": result.margin, "limiting_cable": result.limiting_cable, "limiting_bound": result.limiting_bound}

    def attribution(self, result):
        return result.limiting_bound

    def safe_bound(self, scene, lattice):
        from .safe_force import ForceCells, probe_witnesses
        from .safe_maps import CellBound

        return CellBound(ForceCells(scene.mss, lattice.finest_diagonal / 2).classify, lambda points: probe_witnesses(scene.mss, points))


class CollisionFree(Condition):
    """No cable, the platform or the rod touches an obstacle (W_c outside); kept per obstacle."""

    name, stage, mask_name = "collision", "collision", "collision_free"
    set_name, map_stem, words, symbol = "collision_infeasible", "collision_map", "collision-infeasible", "W_c"
    failure_words, safe_stage = "at which the MSS collides", "collision_map"

    def check(self, scene, points, cables, method, progress):
        if method == "fast":
            return collisions(scene, points)
        report = (lambda done: progress("collision", done, len(points))) if progress else None
        return collisions_reference(scene, points, report)

    def check_kept(self, scene, grid_key, points, cables, keep):
        mss = scene.mss
        blocks = keep(("blocks", grid_key), lambda: point_blocks(np.ascontiguousarray(points.T)))
        point_set = PointSet(points, mss, blocks)
        geometry = (mss.cable_diameter, mss.platform_diameter, mss.coupling_offset, mss.coupling_diameter)
        mss_key = (grid_key, _pulleys(scene), geometry)
        columns = [
            keep((mss_key, obstacle), lambda o=obstacle: _compact(obstacle_collisions(o, mss, point_set)), "obstacle")
            for obstacle in scene.obstacles
        ]
        return combine_columns(columns, len(points))

    def ok(self, result):
        return result.collision_free

    def arrays(self, result):
        return {"blocked": result.blocked, "blocking_part": result.blocking_part, "blocking_obstacle": result.blocking_obstacle}

    def attribution(self, result):
        return result.blocking_obstacle

    def per_obstacle(self, result):
        return result.blocked

    def safe_bound(self, scene, lattice):
        """The exact shadow-volume map (`mss.exact_map`), larger by its stated over-reach."""
        from .exact_map import exact_collision_map
        from .safe_maps import COLLISION_TOLERANCE, MeshBound

        exact = exact_collision_map(scene, COLLISION_TOLERANCE)
        return MeshBound(exact.mesh, exact.over_reach)


def _compact(column: np.ndarray) -> np.ndarray:
    """A collision column (part indices, -1 free) as int8 when the parts fit (what is kept)."""
    return column.astype(np.int8) if column.max(initial=-1) < 127 else column


CONDITIONS: tuple[Condition, ...] = (Reachable(), CollisionFree(), ForceFeasible())


def condition(name: str) -> Condition:
    for entry in CONDITIONS:
        if entry.name == name:
            return entry
    raise KeyError(f"no condition '{name}'; the conditions are: {', '.join(c.name for c in CONDITIONS)}")


def reported() -> tuple[Condition, ...]:
    """The conditions reported as sets of their own (volumes, maps, journal), in list order."""
    return tuple(c for c in CONDITIONS if c.set_name is not None)


def set_names() -> tuple[str, ...]:
    """Every volume key of an evaluation: the box, each condition's infeasible set, the union
    of them all ("infeasible", which also holds the unreachable points) and the feasible set."""
    return ("workspace", *(c.set_name for c in reported()), "infeasible", "feasible")


def map_sets() -> dict[str, str]:
    """STL map stem -> the set it encloses: each reported condition's, and the infeasible set."""
    return {**{c.map_stem: c.set_name for c in reported() if c.map_stem}, "infeasible_map": "infeasible"}


def volume_labels() -> tuple[tuple[str, str], ...]:
    """(set name, words) of the sets reports compare: the feasible set and each condition's."""
    return (("feasible", "feasible"), *((c.set_name, c.label) for c in reported()))


def infeasible_label() -> str:
    """The union set in words: "infeasible (W_c, W_f or cable lengths)"."""
    causes = ", ".join(c.symbol for c in reported())
    others = [c.words for c in CONDITIONS if c.set_name is None]
    return f"infeasible ({causes}{' or ' + ', '.join(others) if others else ''})"


def volume_keys() -> tuple[str, ...]:
    """The journal's volume columns [m^3]: the feasible volume (in the objective's region) and
    each condition's infeasible set."""
    return ("feasible_m3", *(f"{c.set_name}_m3" for c in reported()))
