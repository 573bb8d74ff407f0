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
witnesses.

A classifier may pass per-cell context (a (K, c) array, e.g. which parts are still near which
obstacles) that the 8 children inherit, so each level looks only at what the parent could not
rule out.
"""

from typing import Callable, NamedTuple

import numpy as np

FREE, FULL, UNSURE, UNSURE_IN = 0, 1, 2, 3  # UNSURE_IN: unsure, but the centre is in the set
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


def certified_cells(lattice: CellLattice, classify: Classifier, context=None) -> tuple[np.ndarray, np.ndarray, dict]:
    """(kept, witness, statistics): dense masks over `finest_counts` of a certified subdivision.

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
            _fill(witness, index[status == UNSURE_IN], 1)
            stats["kept_finest"] = int(unsure.sum())
            break
        index, context = _children(index[unsure], None if context is None else context[unsure])
    return kept, witness, stats


def over_reach(lattice: CellLattice, kept: np.ndarray, witness: np.ndarray, probe=None) -> float:
    """[m] an upper bound on how far a point of the kept cells lies from the set.

    A point of a kept cell is within half the cell's diagonal of its centre, and that centre is
    within the distance to the nearest witness centre (a KD-tree over the witnesses' boundary
    cells, where every nearest witness lies) of a point of the set, or within `probe(centres)`
    (K,) [m] (a distance to a point found and verified in the set, inf if none; it may lie
    outside the box) if that is smaller. inf if a kept cell has neither.
    """
    from scipy import ndimage
    from scipy.spatial import cKDTree

    half = lattice.finest_diagonal / 2
    missing = kept & ~witness
    if not missing.any():
        return half if kept.any() else 0.0
    boundary = witness & ~ndimage.binary_erosion(witness, np.ones((3, 3, 3), dtype=bool), border_value=1)
    size = lattice.finest_size
    cells = np.argwhere(missing)
    distance = cKDTree(np.argwhere(boundary) * size).query(cells * size)[0] if boundary.any() else np.full(len(cells), np.inf)
    if probe is not None:
        far = np.flatnonzero(distance > half)
        distance[far] = np.minimum(distance[far], probe(lattice.box_min + (cells[far] + 0.5) * size))
    return float(distance.max()) + half


def _fill(kept: np.ndarray, index: np.ndarray, block: int) -> None:
    """Mark the finest cells of the cells `index` (K, 3) of edge `block` finest cells."""
    if len(index) == 0:
        return
    nx, ny, nz = kept.shape
    blocks = kept.reshape(nx // block, block, ny // block, block, nz // block, block)
    blocks[index[:, 0], :, index[:, 1], :, index[:, 2], :] = True
