"""Safe (conservative) non-feasibility maps: closed meshes that contain every non-feasible D.

Data form: a `SafeMaps` holds the three maps for point D as closed, outward-wound meshes in the
lab frame B [m] (by file stem: collision_map, force_map, infeasible_map), their volumes [m^3]
and the over-reach [m]; `meshes()` adds the `_E` maps for point E (shifted down by the coupling
offset), `header(stem)` the 80-byte STL header that says what a map is.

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
kept cell from a position proven non-feasible, its own centre, a neighbour's or a probe's). Kept
cells farther than a cell diagonal from every witness are looked at again in parts and dropped
when every part is proven feasible, so on the scenes tried the force map's over-reach is the
finest cell's diagonal (at most DEFAULT_CELL_DIAGONAL, 2 cm).
"""

import time
from dataclasses import dataclass, field

import numpy as np
import trimesh

from .certified_cells import CellLattice, Subdivision, cell_lattice, certified_cells, drop_loose_cells, over_reach, witness_bounds
from .exact_map import exact_collision_map, output_mesh
from .safe_force import ForceCells, LengthCells, length_witnesses, probe_witnesses
from .solids import to_manifold
from .voxel_mesh import cells_mesh, fill_non_manifold

BOX_MARGIN = 0.01  # [m] the maps cover the workspace box grown by this, so no workspace point lies on their surface
COLLISION_TOLERANCE = 2e-3  # [m] the collision map's polytopes exceed balls and circles by at most this (coarser: faster unions)
DEFAULT_CELL_DIAGONAL = 0.02  # [m] finest cell diagonal of the force and length maps (the lattice's is at most this)
MAP_KEYS = {"collision_map": "collision_infeasible", "force_map": "force_infeasible", "infeasible_map": "infeasible"}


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


def safe_maps(scene, cell_diagonal: float = DEFAULT_CELL_DIAGONAL) -> SafeMaps:
    """The three safe maps of `scene`; force and length cells of diagonal <= `cell_diagonal` [m]."""
    timings, clock = {}, time.perf_counter()

    def lap(stage):
        nonlocal clock
        now = time.perf_counter()
        timings[stage] = now - clock
        clock = now

    workspace = scene.workspace
    low, high = np.asarray(workspace.min, float) - BOX_MARGIN, np.asarray(workspace.max, float) + BOX_MARGIN
    grown = scene.model_copy(update={"workspace": workspace.model_copy(update={"min": tuple(low), "max": tuple(high)})})
    lattice = cell_lattice(low, high, cell_diagonal)
    collision = exact_collision_map(grown, COLLISION_TOLERANCE)
    lap("collision_map")
    stats, reach = {}, {}
    force_probe = lambda points: probe_witnesses(scene.mss, points)  # noqa: E731
    length_probe = lambda points: length_witnesses(scene.mss, points)  # noqa: E731
    force = _map_cells(lattice, ForceCells(scene.mss, lattice.finest_diagonal / 2).classify, force_probe)
    stats["force"] = force.stats
    reach["force_infeasible"] = over_reach(lattice, force.open_cells, force.witness, force_probe) if force.kept.any() else 0.0
    lap("force_cells")
    lengths = _map_cells(lattice, LengthCells(scene.mss).classify, length_probe, fill=False)  # meshed only in the union
    stats["lengths"] = lengths.stats
    lap("length_cells")
    reach["collision_infeasible"] = collision.over_reach
    nearer = lambda points: _nearer(points, force_probe(points), length_probe(points))  # noqa: E731
    other = _union(lattice, force, lengths, nearer) if lengths.kept.any() else force
    del lengths
    other_reach = over_reach(lattice, other.open_cells, other.witness, nearer) if other.kept.any() else 0.0
    reach["infeasible"] = max(reach["collision_infeasible"], other_reach)
    force_mesh = cells_mesh(force.kept, lattice.box_min, lattice.finest_size)
    other_mesh = cells_mesh(other.kept, lattice.box_min, lattice.finest_size) if other is not force else force_mesh
    del force, other
    meshes = {
        "collision_map": collision.mesh,
        "force_map": force_mesh,
        "infeasible_map": mesh_union(collision.mesh, other_mesh),
    }
    lap("meshes")
    return SafeMaps(lattice, meshes, reach, scene.mss.coupling_offset, timings, stats)


def _map_cells(lattice: CellLattice, classify, probe, fill: bool = True) -> Subdivision:
    """The certified cells of one map: subdivided, loose cells looked at again (so that every kept
    cell has a witness within about a cell diagonal), then (with `fill`) filled to a manifold."""
    cells = drop_loose_cells(lattice, certified_cells(lattice, classify), classify, lattice.finest_diagonal, probe)
    if not fill:
        return cells
    added = fill_non_manifold(cells.kept, lambda added: witness_bounds(lattice, added, cells.witness, probe))
    return cells._replace(open_cells=np.concatenate([cells.open_cells, added]))


def _union(lattice: CellLattice, first: Subdivision, second: Subdivision, probe) -> Subdivision:
    """The cells of either map (filled to a manifold); open where neither has a witness."""
    kept, witness = first.kept | second.kept, first.witness | second.witness
    cells = np.concatenate([first.open_cells, second.open_cells])
    cells = cells[~witness[tuple(cells.T)]]
    cells = np.stack(np.unravel_index(np.unique(np.ravel_multi_index(cells.T, kept.shape)), kept.shape), axis=1)
    added = fill_non_manifold(kept, lambda added: witness_bounds(lattice, added, witness, probe))
    return Subdivision(kept, witness, np.concatenate([cells, added]), {})


def _nearer(points: np.ndarray, first: np.ndarray, second: np.ndarray) -> np.ndarray:
    """Per point, the nearer of two witness points (NaN: none)."""
    far = lambda w: np.nan_to_num(np.linalg.norm(w - points, axis=1), nan=np.inf)  # noqa: E731
    return np.where((far(second) < far(first))[:, None], second, first)


def mesh_union(first: trimesh.Trimesh, second: trimesh.Trimesh) -> trimesh.Trimesh:
    """Union of two closed meshes (manifold3d), as a mesh that stays closed in float32 STL."""
    if len(first.faces) == 0:
        return second
    if len(second.faces) == 0:
        return first
    return output_mesh(to_manifold(first.vertices, first.faces) + to_manifold(second.vertices, second.faces))
