"""Culling for the collision fast path: positions of D grouped into small spatial blocks.

The points are grouped once per point set into small blocks (a ball of radius b around each
block's centre holds its points). A part of D can touch an obstacle only if it meets the
obstacle's body-frame bounding box grown by the part's radius; a block is dropped when the same
part placed at the block's centre misses the box grown by b more (the part at any point of the
block lies within b of it). Only the points of the surviving blocks are looked at, so the cost
follows the obstacle's shadow, not the grid. Points are held as columns (3, N) here.
"""

from typing import NamedTuple

import numpy as np

from ..geometry import norm_columns
from .parts import collision_parts

POINTS_PER_BLOCK = 8  # culling blocks: about this many points each


class Blocks(NamedTuple):
    """Points grouped into small boxes: `order[starts[b]:starts[b + 1]]` are block b's points."""

    order: np.ndarray  # (N,) point indices, block by block
    starts: np.ndarray  # (B + 1,) offsets into order
    centres: np.ndarray  # (3, B) [m] centre of each block's bounding box (lab frame)
    radii: np.ndarray  # (B,) [m] half diagonal of that box: every point is this close to the centre

    def points(self, mask) -> np.ndarray:
        """Indices of the points of the blocks where `mask` (B,) is true."""
        chosen = np.flatnonzero(mask)
        if len(chosen) == len(self.radii):
            return self.order
        first = self.starts[chosen]
        counts = self.starts[chosen + 1] - first
        total = int(counts.sum())
        if total == 0:
            return np.zeros(0, dtype=np.int64)
        offsets = np.repeat(first - (np.cumsum(counts) - counts), counts) + np.arange(total)
        return self.order[offsets]


def point_blocks(columns: np.ndarray, per_block: int = POINTS_PER_BLOCK) -> Blocks:
    """Group points (3, N) into cubic cells holding about `per_block` points each (flat axes
    get one layer of cells)."""
    n = columns.shape[1]
    if n == 0:
        return Blocks(np.zeros(0, np.int64), np.zeros(1, np.int64), np.zeros((3, 0)), np.zeros(0))
    low, high = columns.min(axis=1), columns.max(axis=1)
    extent = high - low
    spread = extent > 1e-12 * max(1.0, float(np.abs(columns).max()))
    if spread.any():
        edge = (np.prod(extent[spread]) * per_block / n) ** (1.0 / spread.sum())
    else:
        edge = 1.0
    cells = np.where(spread, np.floor(extent / edge).astype(np.int64) + 1, 1)
    index = np.where(spread[:, None], np.minimum(((columns - low[:, None]) / edge).astype(np.int64), cells[:, None] - 1), 0)
    key = (index[0] * cells[1] + index[1]) * cells[2] + index[2]
    order = np.argsort(key, kind="stable")
    sorted_key = key[order]
    starts = np.flatnonzero(np.r_[True, sorted_key[1:] != sorted_key[:-1]])
    ordered = columns[:, order]
    block_low = np.minimum.reduceat(ordered, starts, axis=1)
    block_high = np.maximum.reduceat(ordered, starts, axis=1)
    radii = norm_columns(block_high - block_low) / 2 * (1 + 1e-12) + 1e-12
    return Blocks(order, np.r_[starts, n], (block_low + block_high) / 2, radii)


class PointSet:
    """Positions of D (N, 3) [m] with what every obstacle's check shares: the points as columns,
    their culling blocks (`blocks`, if the caller kept them for these points) and the parts."""

    def __init__(self, points: np.ndarray, mss, blocks: Blocks | None = None):
        self.rows = points
        self.mss = mss
        self.parts = collision_parts(mss)
        self.columns = np.ascontiguousarray(points.T)
        self.blocks = point_blocks(self.columns) if blocks is None else blocks
