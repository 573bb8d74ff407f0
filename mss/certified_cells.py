"""Certified subdivision of the workspace box: which cells of D positions a set may touch.

Data form: a `CellLattice` splits the box into root cells and each root cell into 2^levels cells
per axis (the finest lattice, `finest_counts` cells); a cell is named by its level and integer
index (K, 3) on that level. A *classifier* looks at cells (centres (K, 3), half sizes (3,)) and
says for each whether the set misses it entirely (FREE), fills it entirely (FULL) or may do
either (UNSURE). `certified_cells` starts from the root cells, keeps FULL cells, drops FREE ones,
splits UNSURE ones into 8 and, at the finest level, keeps the UNSURE ones. The result is a dense
boolean array over the finest lattice: every point of the set lies in a kept cell whenever the
classifier's FREE verdicts are right. A classifier may answer UNSURE_IN for an unsure cell whose
centre it knows to be in the set; with the FULL cells those are *witnesses*, and
`over_reach` bounds how far any kept point lies from the set by how far kept cells lie from
witnesses (`witness_bounds`: a neighbour's centre, else probed points, a far cell in parts).
`drop_loose_cells` looks again, in adaptively split parts, at kept cells far from every witness.

A classifier may pass per-cell context (a (K, c) array, e.g. which parts are still near which
obstacles, or whether the parent's centre is in the set) that the 8 children inherit, so each
level looks only at what the parent could not rule out.
"""

from typing import Callable, NamedTuple

import numpy as np

FREE, FULL, UNSURE, UNSURE_IN, CHILDREN_IN = 0, 1, 2, 3, 4  # UNSURE_IN: unsure, but the centre is in the set;
# CHILDREN_IN: so are its 8 children's centres (the last split keeps them as witnesses unlooked at)
ROOT_SIZE = 0.25  # [m] about this edge for root cells
CHILD_OFFSETS = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], dtype=np.int64)

Classifier = Callable[[np.ndarray, np.ndarray, object], tuple[np.ndarray, object]]


class CellLattice(NamedTuple):
    box_min: np.ndarray  # (3,) [m]
    box_max: np.ndarray  # (3,) [m]
    root_counts: np.ndarray  # (3,) int, root cells per axis
    levels: int  # splits from a root cell to a finest cell

    @property
    def finest_counts(self) -> np.ndarray:
        return self.root_counts << self.levels

    @property
    def finest_size(self) -> np.ndarray:
        """(3,) [m] edges of a finest cell."""
        return (self.box_max - self.box_min) / self.finest_counts

    @property
    def finest_diagonal(self) -> float:
        return float(np.linalg.norm(self.finest_size))

    def size(self, level: int) -> np.ndarray:
        return self.finest_size * (1 << (self.levels - level))

    def centres(self, level: int, index: np.ndarray) -> np.ndarray:
        return self.box_min + (index + 0.5) * self.size(level)


def cell_lattice(box_min, box_max, finest_diagonal: float, root_size: float = ROOT_SIZE) -> CellLattice:
    """The lattice whose finest cells have a diagonal of at most `finest_diagonal` [m]."""
    box_min, box_max = np.asarray(box_min, float), np.asarray(box_max, float)
    extent = box_max - box_min
    finest_edge = finest_diagonal / np.sqrt(3.0)
    levels = max(0, int(np.ceil(np.log2(root_size / finest_edge))))
    root_counts = np.maximum(1, np.ceil(extent / (finest_edge * (1 << levels)) - 1e-9)).astype(np.int64)
    return CellLattice(box_min, box_max, root_counts, levels)


def _children(index: np.ndarray, context):
    children = (2 * index[:, None, :] + CHILD_OFFSETS[None]).reshape(-1, 3)
    if context is not None:
        context = np.repeat(context, len(CHILD_OFFSETS), axis=0)
    return children, context


class Subdivision(NamedTuple):
    kept: np.ndarray  # dense bool over `finest_counts`: the cells the set may touch
    witness: np.ndarray  # dense bool: kept cells known to have their centre in the set
    open_cells: np.ndarray  # (K, 3) int: the kept finest cells that are no witness
    stats: dict  # cells looked at per level, "kept_finest" and "full" counts
    bounds: np.ndarray | None = None  # (K,) [m] `witness_bounds` of the open cells, once known


def certified_cells(lattice: CellLattice, classify: Classifier, context=None) -> Subdivision:
    """The certified subdivision (a `Subdivision`) of the lattice's box by `classify`.

    witness: finest cells known to have their centre in the set (inside FULL cells, UNSURE_IN).

    `context`: the root cells' initial context (or None; a (1, c) row is broadcast).
    statistics: cells looked at per level, "kept_finest" and "full" counts.
    """
    counts = lattice.root_counts
    index = np.stack(np.meshgrid(*(np.arange(n) for n in counts), indexing="ij"), axis=-1).reshape(-1, 3)
    if context is not None and len(context) == 1:
        context = np.repeat(context, len(index), axis=0)
    kept = np.zeros(tuple(lattice.finest_counts), dtype=bool)
    witness = np.zeros_like(kept)
    stats = {"cells": [], "full": 0, "kept_finest": 0}
    open_cells = np.zeros((0, 3), dtype=np.int64)
    for level in range(lattice.levels + 1):
        stats["cells"].append(len(index))
        if len(index) == 0:
            break
        status, context = classify(lattice.centres(level, index), lattice.size(level) / 2, context)
        full = index[status == FULL]
        _fill(kept, full, 1 << (lattice.levels - level))
        _fill(witness, full, 1 << (lattice.levels - level))
        stats["full"] += len(full)
        unsure = status >= UNSURE
        if level == lattice.levels:
            _fill(kept, index[unsure], 1)
            _fill(witness, index[status >= UNSURE_IN], 1)
            open_cells = index[status == UNSURE]
            stats["kept_finest"] += int(unsure.sum())
            break
        if level == lattice.levels - 1:  # the children of CHILDREN_IN cells: kept, witnesses
            known = status == CHILDREN_IN
            _fill(kept, index[known], 2)
            _fill(witness, index[known], 2)
            stats["kept_finest"] += 8 * int(known.sum())
            unsure &= ~known
        index, context = _children(index[unsure], None if context is None else context[unsure])
    return Subdivision(kept, witness, open_cells, stats)


NEIGHBOURS = np.array([[i, j, k] for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1) if (i, j, k) != (0, 0, 0)])


def farthest_corner(low: np.ndarray, high: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(...) [m] the largest distance from boxes [low, high] (..., 3) to points (..., 3)
    (broadcast): how far any point of a box may lie from that point (NaN points: inf)."""
    reach = np.maximum(np.abs(points - low), np.abs(points - high))
    return np.nan_to_num(np.sqrt((reach * reach).sum(axis=-1)), nan=np.inf)


PROBE_SPOTS = np.concatenate([[[0.5, 0.5, 0.5]], CHILD_OFFSETS]).astype(float)  # a cell's centre and corners (cell units)
BOUND_PARTS = 4  # parts per axis of a far cell in `parted_bound`
PARTED_CANDIDATES = 12  # of a far cell's candidate witnesses, the nearest this many go into `parted_bound`
PART_OFFSETS = np.stack(np.meshgrid(*[np.arange(BOUND_PARTS)] * 3, indexing="ij"), axis=-1).reshape(-1, 3) / BOUND_PARTS


def parted_bound(low: np.ndarray, size: np.ndarray, candidates: np.ndarray) -> np.ndarray:
    """(K,) [m] how far any point of boxes [low, low + size] (K, 3) may lie from the nearest of
    its candidate points (K, W, 3) (NaN: none): the box in BOUND_PARTS^3 parts, each bounded by
    its own nearest candidate's farthest corner, the largest of those. Never less than the true
    largest distance, and never more than one candidate's farthest corner from the whole box."""
    part_low = low[:, None, :] + PART_OFFSETS[None] * size  # (K, P, 3)
    reach = farthest_corner(part_low[:, :, None], (part_low + size / BOUND_PARTS)[:, :, None], candidates[:, None])
    return reach.min(axis=2).max(axis=1)


def witness_bounds(lattice: CellLattice, cells: np.ndarray, witness: np.ndarray, probe=None) -> np.ndarray:
    """(K,) [m] how far any point of each finest cell `cells` (K, 3) (kept, centre no witness)
    may lie from the set.

    Such a cell is within its farthest-corner distance of a witness: the centre of a neighbouring
    witness cell (the 26 neighbours, face neighbours first: within about one cell diagonal) or,
    if that is more than a diagonal, the nearest of the neighbouring witness centres and the
    points `probe(points)` (K, 3) [m] found and verified in the set near the cell's centre and
    corners (NaN if none; they may lie outside the box), and if that is still more than a
    diagonal, `parted_bound` over the PARTED_CANDIDATES nearest of those. inf if a cell has none.
    """
    size = lattice.finest_size
    bound = np.full(len(cells), np.inf)
    offsets = NEIGHBOURS[np.argsort(np.linalg.norm((np.abs(NEIGHBOURS) + 0.5) * size, axis=1), kind="stable")]
    shape = np.array(witness.shape)
    flat, ids = witness.reshape(-1), np.ravel_multi_index(cells.T, shape)  # gathers by flat index: faster
    strides = np.array([shape[1] * shape[2], shape[2], 1])
    open_rows = np.arange(len(cells))
    for offset in offsets:
        neighbours = cells[open_rows] + offset
        inside = ((neighbours >= 0) & (neighbours < shape)).all(axis=1)
        hit = np.zeros(len(neighbours), dtype=bool)
        hit[inside] = flat[ids[open_rows[inside]] + int(offset @ strides)]
        bound[open_rows[hit]] = np.linalg.norm((np.abs(offset) + 0.5) * size)
        open_rows = open_rows[~hit]
        if len(open_rows) == 0:
            break
    far = np.flatnonzero(bound > lattice.finest_diagonal)
    if probe is not None and len(far):
        low = lattice.box_min + cells[far] * size
        neighbours = cells[far][:, None, :] + NEIGHBOURS[None]  # (F, 26, 3)
        inside = ((neighbours >= 0) & (neighbours < shape)).all(axis=2)
        known = np.zeros(inside.shape, dtype=bool)
        known[inside] = witness[tuple(neighbours[inside].T)]
        centres = np.where(known[:, :, None], lattice.box_min + (neighbours + 0.5) * size, np.nan)
        probed = probe((low[:, None, :] + PROBE_SPOTS[None] * size).reshape(-1, 3)).reshape(len(far), -1, 3)
        candidates = np.concatenate([centres, probed], axis=1)
        reach = farthest_corner(low[:, None, :], (low + size)[:, None, :], candidates)
        bound[far] = np.minimum(bound[far], reach.min(axis=1))
        still = np.flatnonzero(reach.min(axis=1) > lattice.finest_diagonal)  # only these are worth the parts
        nearest = np.argpartition(reach[still], PARTED_CANDIDATES - 1, axis=1)[:, :PARTED_CANDIDATES]
        chosen = np.take_along_axis(candidates[still], nearest[:, :, None], axis=1)
        bound[far[still]] = np.minimum(bound[far[still]], parted_bound(low[still], size, chosen))
    return bound


def over_reach(lattice: CellLattice, cells: Subdivision, probe=None) -> float:
    """[m] an upper bound on how far a point of a set of kept cells lies from the set: half a
    diagonal for a cell whose centre is a witness, `witness_bounds` for the open cells (their
    `bounds` when known)."""
    bounds = cells.bounds if cells.bounds is not None else witness_bounds(lattice, cells.open_cells, cells.witness, probe)
    return float(max(bounds.max(initial=0.0), lattice.finest_diagonal / 2))


LOOK_AGAIN_DEPTH = 5  # a loose cell is looked at again in parts down to 2^-depth of its edge


def drop_loose_cells(lattice: CellLattice, cells: Subdivision, classify: Classifier, limit: float, probe=None) -> Subdivision:
    """Look again at the open cells whose `witness_bounds` exceed `limit` [m]: a cell that
    `_proven_free` clears is dropped (from `kept` in place, and from the open cells). Returns the
    subdivision without them, with the open cells' `bounds`, "dropped" counted in its statistics."""
    bound = witness_bounds(lattice, cells.open_cells, cells.witness, probe)
    loose = np.flatnonzero(bound > limit)
    dropped = loose[_proven_free(lattice, cells.open_cells[loose], classify)]
    cells.kept[tuple(cells.open_cells[dropped].T)] = False
    stats = dict(cells.stats, dropped=len(dropped))
    return Subdivision(cells.kept, cells.witness, np.delete(cells.open_cells, dropped, axis=0), stats, np.delete(bound, dropped))


def _proven_free(lattice: CellLattice, cells: np.ndarray, classify: Classifier) -> np.ndarray:
    """(K,) bool: finest cells (K, 3) whose every part the classifier proves FREE, splitting
    only the parts it cannot (adaptively, down to LOOK_AGAIN_DEPTH); a cell is given up as soon
    as a part is FULL or has its centre in the set, or a part of the last depth is unsure."""
    failed = np.zeros(len(cells), dtype=bool)
    owner, low, size = np.arange(len(cells)), lattice.box_min + cells * lattice.finest_size, lattice.finest_size
    for depth in range(1, LOOK_AGAIN_DEPTH + 1):  # the cells themselves are unsure: their parts first
        size = size / 2
        low = (low[:, None, :] + CHILD_OFFSETS[None] * size).reshape(-1, 3)  # (P, 3) parts' lowest corners
        owner = np.repeat(owner, len(CHILD_OFFSETS))
        status, _ = classify(low + size / 2, size / 2, None)
        failed[owner[(status != FREE) & ((status != UNSURE) | (depth == LOOK_AGAIN_DEPTH))]] = True
        split = (status == UNSURE) & ~failed[owner]
        owner, low = owner[split], low[split]
        if len(owner) == 0:
            break
    return ~failed


def _fill(kept: np.ndarray, index: np.ndarray, block: int) -> None:
    """Mark the finest cells of the cells `index` (K, 3) of edge `block` finest cells."""
    if len(index) == 0:
        return
    nx, ny, nz = kept.shape
    blocks = kept.reshape(nx // block, block, ny // block, block, nz // block, block)
    blocks[index[:, 0], :, index[:, 1], :, index[:, 2], :] = True
