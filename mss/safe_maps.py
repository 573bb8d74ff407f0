"""Safe (conservative) non-feasibility maps: closed meshes that contain every non-feasible D.

Data form: a `SafeMaps` holds the three maps for point D as closed, outward-wound meshes in the
lab frame B [m] (by file stem: collision_map, force_map, infeasible_map), their volumes [m^3]
and the over-reach [m]; `meshes()` adds the `_E` maps for point E (shifted down by the coupling
offset), `header(stem)` the 80-byte STL header that says what a map is.

The maps come from the conditions (`mss.conditions.CONDITIONS`): each gives its bound
(`Condition.safe_bound`), a closed mesh (`MeshBound`) or a certified cell classifier (`CellBound`,
subdivided here); each condition with a map stem gets its map, and the infeasible map is the union
of them all. For today's conditions:

What is guaranteed, within the workspace box grown by BOX_MARGIN (the maps end there, so no
position of the workspace box lies on a map's surface):
- collision_map: the exact shadow-volume map of `mss.exact_map` (every D whose cables, platform
  or rod touch an obstacle; conservative by its stated polytope excess, a fraction of a
  millimetre, `ExactCollisionMap.over_reach`);
- force_map: the cells `mss.certified_cells` keeps with `mss.safe_force.ForceCells`; a cell is
  dropped only where every D in it is proven force-feasible, so every force-infeasible D lies
  inside. The cells' voxel-boundary surface (`mss.voxel_mesh`) contains them all;
- infeasible_map: the union of those two and of the cells kept for the cable length limits.

Over-reach: a point of a map lies at most `over_reach[key]` from a non-feasible position of its
kind, measured on the kept cells (`mss.certified_cells.over_reach`: the farthest corner of each
kept cell from a position proven non-feasible, its own centre, a neighbour's or a probe's; a far
cell in parts). Kept cells farther than a cell diagonal from every witness are looked at again in
parts (split where unsure, down to 1/32 of the edge) and dropped when every part is proven feasible, so on the scenes tried the over-reach of the
force map and of the union's cells is the finest cell's diagonal (at most DEFAULT_CELL_DIAGONAL,
2 cm). Each cell map's bounds are computed once (`Subdivision.bounds`) and the union reuses them.
"""

import functools
from dataclasses import dataclass, field
from typing import Callable, NamedTuple

import numpy as np
import trimesh

from .certified_cells import CellLattice, Subdivision, cell_lattice, certified_cells, drop_loose_cells, over_reach, witness_bounds
from .conditions import CONDITIONS, map_sets, reported
from .exact_map import output_mesh
from .solids import to_manifold
from .timing import Stopwatch
from .voxel_mesh import cells_mesh, fill_non_manifold

BOX_MARGIN = 0.01  # [m] the maps cover the workspace box grown by this, so no workspace point lies on their surface
COLLISION_TOLERANCE = 2e-3  # [m] the collision map's polytopes exceed balls and circles by at most this (coarser: faster unions)
DEFAULT_CELL_DIAGONAL = 0.02  # [m] finest cell diagonal of the force and length maps (the lattice's is at most this)
MAP_KEYS = map_sets()  # file stem -> the set its map contains


@dataclass(frozen=True)
class SafeMaps:
    lattice: CellLattice
    meshes_d: dict  # file stem -> closed trimesh for point D, lab frame B
    over_reach: dict  # volume key -> [m]
    coupling_offset: float  # [m]
    timings: dict = field(default_factory=dict, compare=False)
    stats: dict = field(default_factory=dict, compare=False)

    @property
    def volumes(self) -> dict:
        """[m^3] of each map's mesh, by volume key (collision_infeasible, ...)."""
        return {key: float(self.meshes_d[stem].volume) if len(self.meshes_d[stem].faces) else 0.0 for stem, key in MAP_KEYS.items()}

    @property
    def largest_over_reach(self) -> float:
        return max(self.over_reach.values())

    def meshes(self) -> dict:
        """The six maps by file stem: `<stem>` for D and `<stem>_E` for E."""
        meshes = {}
        for stem, mesh in self.meshes_d.items():
            meshes[stem] = mesh
            meshes[f"{stem}_E"] = mesh.copy().apply_translation([0.0, 0.0, -self.coupling_offset])
        return meshes

    def header(self, stem: str) -> bytes:
        """80-byte STL header: what the map holds, its over-reach, frame and point, in short."""
        point = "E" if stem.endswith("_E") else "D"
        reach = self.over_reach[MAP_KEYS[stem.removesuffix("_E")]]
        text = f"mss-layout safe map: every non-feasible {point} inside; over-reach <= {reach:.3f} m; frame B"
        return text.encode("ascii")[:80].ljust(80, b" ")

    def summary(self) -> dict:
        """What summary.json says about the safe maps (volumes [m^3], over-reach [m])."""
        return {
            "volume_m3": self.volumes,
            "over_reach_m": dict(self.over_reach),
            "cell_size_m": [float(v) for v in self.lattice.finest_size],
            "frame": "B",
            "point": "D (the _E maps: E)",
        }


class MeshBound(NamedTuple):
    """A condition's non-feasible set bounded by a closed mesh (lab frame B), `reach` [m] beyond it."""

    mesh: trimesh.Trimesh
    reach: float


class CellBound(NamedTuple):
    """A condition's non-feasible set bounded by certified cells: `classify(centres, half, context)`
    gives each cell's verdict (`mss.certified_cells`), `probe(points)` a witness of the set near
    each point (NaN: none found)."""

    classify: Callable
    probe: Callable


def safe_maps(scene, cell_diagonal: float = DEFAULT_CELL_DIAGONAL) -> SafeMaps:
    """The safe maps of `scene`: each condition's bound (`Condition.safe_bound`), a map per
    condition with a map stem and the infeasible map of them all; cells of diagonal <=
    `cell_diagonal` [m]."""
    watch = Stopwatch()
    workspace = scene.workspace
    low, high = np.asarray(workspace.min, float) - BOX_MARGIN, np.asarray(workspace.max, float) + BOX_MARGIN
    grown = scene.model_copy(update={"workspace": workspace.model_copy(update={"min": tuple(low), "max": tuple(high)})})
    lattice = cell_lattice(low, high, cell_diagonal)
    solids, cells, stats = {}, {}, {}
    for condition in CONDITIONS:
        bound = condition.safe_bound(grown, lattice)
        if isinstance(bound, MeshBound):
            solids[condition] = bound
        else:
            filled = condition.map_stem is not None  # a condition without a map of its own is meshed only in the union
            cells[condition] = (_map_cells(lattice, bound.classify, bound.probe, fill=filled), bound.probe)
            stats[condition.name] = cells[condition][0].stats
        watch.lap(condition.safe_stage)
    reach = {}  # the cell maps' over-reach first, then the meshes' (summary.json's order)
    for condition, (kept, probe) in cells.items():
        if condition.map_stem:
            reach[condition.set_name] = over_reach(lattice, kept, probe) if kept.kept.any() else 0.0
    for condition, bound in solids.items():
        if condition.map_stem:
            reach[condition.set_name] = bound.reach
    probes = [probe for _, probe in cells.values()]
    probe = lambda points: _nearest(points, [p(points) for p in probes])  # noqa: E731
    union = _union_of(lattice, {condition: kept for condition, (kept, _) in cells.items()}, probe)
    union_reach = over_reach(lattice, union, probe) if union is not None and union.kept.any() else 0.0
    reach["infeasible"] = max([union_reach, *(bound.reach for bound in solids.values())])
    mapped = {condition: kept for condition, (kept, _) in cells.items() if condition.map_stem}
    del cells  # the other conditions' cells are in the union now (each is a dense lattice)
    meshes = {}
    for condition in reported():
        if condition.map_stem:
            meshes[condition.map_stem] = solids[condition].mesh if condition in solids else _cells_mesh(lattice, mapped[condition])
    union_mesh = next((meshes[c.map_stem] for c, kept in mapped.items() if kept is union), None)
    if union is not None and union_mesh is None:
        union_mesh = _cells_mesh(lattice, union)
    del mapped, union
    meshes["infeasible_map"] = functools.reduce(mesh_union, [bound.mesh for bound in solids.values()] + ([union_mesh] if union_mesh is not None else []))
    watch.lap("meshes")
    return SafeMaps(lattice, meshes, reach, scene.mss.coupling_offset, watch.timings, stats)


def _cells_mesh(lattice: CellLattice, cells: Subdivision) -> trimesh.Trimesh:
    return cells_mesh(cells.kept, lattice.box_min, lattice.finest_size)


def _union_of(lattice: CellLattice, subdivisions: dict, probe) -> Subdivision | None:
    """The cells of any of the cell maps (condition -> its subdivision), filled to a manifold: one
    that keeps none adds none, and a map's own cells alone are the union. None without cell maps."""
    touching = [(c, s) for c, s in subdivisions.items() if s.kept.any()]
    if len(touching) == 1 and touching[0][0].map_stem is not None:
        return touching[0][1]
    parts = [s for _, s in touching] or list(subdivisions.values())[:1]
    return _union(lattice, parts, probe) if parts else None


def _map_cells(lattice: CellLattice, classify, probe, fill: bool = True) -> Subdivision:
    """The certified cells of one map: subdivided, loose cells looked at again (so that every kept
    cell has a witness within about a cell diagonal), then (with `fill`) filled to a manifold."""
    cells = drop_loose_cells(lattice, certified_cells(lattice, classify), classify, lattice.finest_diagonal, probe)
    if not fill:
        return cells
    added = fill_non_manifold(cells.kept, lambda added: witness_bounds(lattice, added, cells.witness, probe))
    bounds = np.concatenate([cells.bounds, witness_bounds(lattice, added, cells.witness, probe)])
    return cells._replace(open_cells=np.concatenate([cells.open_cells, added]), bounds=bounds)


def _union(lattice: CellLattice, parts: list, probe) -> Subdivision:
    """The cells of any of `parts` (filled to a manifold); open where none has a witness.

    An open cell's bound is the smallest of its parts' (a part's witnesses lie in the union),
    looked at again with every part's witnesses and `probe` where that exceeds a cell diagonal."""
    kept = functools.reduce(np.logical_or, [part.kept for part in parts])
    witness = functools.reduce(np.logical_or, [part.witness for part in parts])
    ids = np.concatenate([np.ravel_multi_index(part.open_cells.T, kept.shape) for part in parts])
    bounds = np.concatenate([part.bounds for part in parts])
    order = np.lexsort((bounds, ids))  # per cell its smallest bound first
    ids, bounds = ids[order], bounds[order]
    first = np.append(True, ids[1:] != ids[:-1]) & ~witness.reshape(-1)[ids]
    cells, bounds = np.stack(np.unravel_index(ids[first], kept.shape), axis=1), bounds[first]
    loose = np.flatnonzero(bounds > lattice.finest_diagonal)
    bounds[loose] = np.minimum(bounds[loose], witness_bounds(lattice, cells[loose], witness, probe))
    added = fill_non_manifold(kept, lambda added: witness_bounds(lattice, added, witness, probe))
    bounds = np.concatenate([bounds, witness_bounds(lattice, added, witness, probe)])
    return Subdivision(kept, witness, np.concatenate([cells, added]), {}, bounds)


def _nearest(points: np.ndarray, witnesses: list) -> np.ndarray:
    """Per point, the nearest of the witness points (NaN: none)."""
    far = lambda w: np.nan_to_num(np.linalg.norm(w - points, axis=1), nan=np.inf)  # noqa: E731
    return functools.reduce(lambda first, second: np.where((far(second) < far(first))[:, None], second, first), witnesses)


def mesh_union(first: trimesh.Trimesh, second: trimesh.Trimesh) -> trimesh.Trimesh:
    """Union of two closed meshes (manifold3d), as a mesh that stays closed in float32 STL."""
    if len(first.faces) == 0:
        return second
    if len(second.faces) == 0:
        return first
    return output_mesh(to_manifold(first.vertices, first.faces) + to_manifold(second.vertices, second.faces))
