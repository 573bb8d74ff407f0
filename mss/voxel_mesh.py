"""The closed surface of a set of lattice cells: a mesh that contains every cell it is given.

Data form: a dense boolean array (nx, ny, nz) of kept cells on a box lattice (origin (3,) [m],
cell edges (3,) [m]); the result a closed, outward-wound `trimesh.Trimesh` whose solid is the
union of the kept cells, possibly with a few more (below). Unlike marching cubes, which cuts the
corners of the cells, this surface follows the cells' faces, so every kept cell lies inside it.

A union of cubes can meet itself along an edge or at a corner only (two cells diagonal to each
other), which an STL reader sees as a non-manifold edge. `fill_non_manifold` fills such places
with cells next to both, which only grows the set (by at most one cell's diagonal).

The exposed cell faces of one plane and orientation are merged into rectangles (runs along one
axis, then equal runs stacked along the other); a rectangle is two triangles, or a fan around its
centre through every surface vertex on its border, so that no vertex lies inside another face's
edge and the mesh stays closed. The exposed faces and surface vertices are found on the cells'
bits packed along z (eight cells a byte), as the lattice has tens of millions of cells.
"""

import numpy as np
import trimesh

MAX_FILL_ROUNDS = 64
CORNERS = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)])  # bit b of a vertex pattern: cell at v - 1 + CORNERS[b]

# axis, the two in-plane axes, in an order that makes the quads' winding outward for +axis faces
_FACE_AXES = ((0, 1, 2), (1, 2, 0), (2, 0, 1))


def _bad_patterns() -> np.ndarray:
    """(256,) bool: 8-cell patterns around a vertex with cells meeting diagonally only (along one
    of the six edges from the vertex, or across the vertex itself)."""
    bits = (np.arange(256)[:, None] >> np.arange(8)) & 1
    bad = np.zeros(256, dtype=bool)
    for axis in range(3):
        u, v = [k for k in range(3) if k != axis]
        for side in (0, 1):  # the edge along -axis (side 0) or +axis (side 1)
            group = [b for b in range(8) if CORNERS[b, axis] == side]
            cell = {tuple(CORNERS[b, [u, v]]): bits[:, b] for b in group}
            p, q, r, t = cell[0, 0], cell[1, 1], cell[1, 0], cell[0, 1]
            bad |= ((p & q & ~r & ~t) | (r & t & ~p & ~q)).astype(bool)
    count = bits.sum(axis=1)
    for b in range(4):
        pair, empty_pair = bits[:, b] & bits[:, 7 - b], (1 - bits[:, b]) & (1 - bits[:, 7 - b])
        bad |= (pair.astype(bool) & (count == 2)) | (empty_pair.astype(bool) & (count == 6))
    return bad


def _exposed_faces(padded: np.ndarray):
    """Per axis and sign (+1 entering the solid going +axis, -1 leaving): the lattice
    coordinates (K, 3) of each exposed face's lowest corner, of a padded solid (on its bits
    packed along z, `_packed`)."""
    packed = _packed(padded)
    ahead_z = _shift_z(packed)
    faces = []
    for axis, u, v in _FACE_AXES:
        if axis == 2:
            ahead, behind = ahead_z, packed
        else:
            low, high = [slice(None)] * 3, [slice(None)] * 3
            low[axis], high[axis] = slice(None, -1), slice(1, None)
            ahead, behind = packed[tuple(high)], packed[tuple(low)]
        for sign, change in ((1, ahead & ~behind), (-1, behind & ~ahead)):
            corner = _set_bits(change)
            corner[:, axis] += 1
            faces.append((axis, u, v, sign, corner))
    return faces


def _packed(padded: np.ndarray) -> np.ndarray:
    """The solid's cells as bits packed along z (8 per byte, the first in the highest bit):
    eight times less memory to pass over than one byte per cell."""
    return np.packbits(padded, axis=2)


def _shift_z(packed: np.ndarray) -> np.ndarray:
    """Packed bits one step along z: bit z of the result is bit z + 1 of `packed` (0 past the end)."""
    shifted = packed << 1
    shifted[..., :-1] |= packed[..., 1:] >> 7
    return shifted


def _set_bits(packed: np.ndarray) -> np.ndarray:
    """(K, 3) int64 coordinates, in C order, of the set bits of an array packed along z."""
    flat = packed.reshape(-1)
    where = np.flatnonzero(flat)
    byte, bit = np.nonzero(np.unpackbits(flat[where][:, None], axis=1))
    x, y, z_byte = np.unravel_index(where[byte], packed.shape)
    return np.stack([x, y, 8 * z_byte + bit], axis=1).astype(np.int64, copy=False)


_BLOCK_NEIGHBOURS = np.array([[b ^ 1, b ^ 2, b ^ 4] for b in range(8)])  # the block's cells sharing a face with cell b


def fill_non_manifold(kept: np.ndarray, cost=None) -> np.ndarray:
    """Add (in place) cells that make the boundary of `kept` a 2-manifold; returns them (K, 3).

    At each vertex where cells meet diagonally only, one empty cell of its 2 x 2 x 2 block is
    added: one sharing faces with the most kept cells of the block, of the least `cost(cells)`
    (K,) among those (e.g. how far it lies from the set), until no such vertex is left. Only the
    vertices of exposed faces can be such, and after a round only those of the added cells.
    """
    bad = _bad_patterns()
    added = []
    shape = np.array(kept.shape)
    padded = np.pad(kept, 1)
    vertices = _surface_vertices(padded)  # padded lattice coordinates
    flat = padded.reshape(-1).view(np.uint8)  # gathers by flat index: much faster than by coordinates
    corner_steps = np.ravel_multi_index(CORNERS.T, padded.shape)
    for _ in range(MAX_FILL_ROUNDS):
        lowest = np.ravel_multi_index((vertices - 1).T, padded.shape)  # the block's first cell
        pattern = np.zeros(len(vertices), dtype=np.uint8)
        for bit, step in enumerate(corner_steps):
            pattern |= flat[lowest + step] << bit
        where = vertices[bad[pattern]]
        if len(where) == 0:
            return np.concatenate(added) if added else np.zeros((0, 3), dtype=np.int64)
        block = where[:, None, :] - 1 + CORNERS[None]  # padded cell indices (n, 8, 3)
        solid = padded[tuple(block.reshape(-1, 3).T)].reshape(-1, 8)
        inside = ((block >= 1) & (block <= shape)).all(axis=2)
        shared = solid[:, _BLOCK_NEIGHBOURS].sum(axis=2)
        key = np.where(~solid & inside, -shared.astype(float), np.inf)
        if cost is not None:
            rows = np.flatnonzero(np.isfinite(key).ravel())
            price = np.asarray(cost(block.reshape(-1, 3)[rows] - 1), float)
            finite = np.where(np.isfinite(price), price, np.finfo(float).max)
            key.ravel()[rows] += 0.5 * finite / max(float(finite.max()), 1e-300)  # ties of `shared` only
        choice = block[np.arange(len(block)), key.argmin(axis=1)] - 1
        cells = _distinct(choice, shape)
        kept[tuple(cells.T)] = True
        padded[tuple((cells + 1).T)] = True
        added.append(cells)
        vertices = _distinct((cells[:, None, :] + 1 + CORNERS[None]).reshape(-1, 3), shape + 3)  # the only patterns that changed
    raise RuntimeError("cell set did not become manifold")


def _distinct(index: np.ndarray, shape) -> np.ndarray:
    """The distinct rows of integer coordinates (K, 3) within `shape`."""
    return np.stack(np.unravel_index(np.unique(np.ravel_multi_index(index.T, shape)), shape), axis=1)


def _surface_vertices(padded: np.ndarray) -> np.ndarray:
    """(V, 3) distinct lattice vertices of the exposed faces of a padded solid: those whose eight
    cells are neither all empty nor all kept (separable passes along the axes, on packed bits)."""
    packed = _packed(padded)
    ahead = _shift_z(packed)
    anywhere, everywhere = packed | ahead, packed & ahead
    for axis in (0, 1):
        low, high = [slice(None)] * 3, [slice(None)] * 3
        low[axis], high[axis] = slice(None, -1), slice(1, None)
        anywhere = anywhere[tuple(low)] | anywhere[tuple(high)]
        everywhere = everywhere[tuple(low)] & everywhere[tuple(high)]
    return _set_bits(anywhere & ~everywhere) + 1  # bit (i, j, k): vertex (i + 1, j + 1, k + 1)


def _rectangles(plane_axis: int, u: int, v: int, corner: np.ndarray) -> np.ndarray:
    """(R, 5) int rectangles (plane, u0, u1, v0, v1) covering the unit faces of one orientation
    (lowest corners (K, 3)): runs along v, then equal runs stacked along u."""
    plane, fu, fv = corner[:, plane_axis], corner[:, u], corner[:, v]
    order = np.lexsort((fv, fu, plane))
    plane, fu, fv = plane[order], fu[order], fv[order]
    start = np.ones(len(plane), dtype=bool)
    start[1:] = (plane[1:] != plane[:-1]) | (fu[1:] != fu[:-1]) | (fv[1:] != fv[:-1] + 1)
    first = np.flatnonzero(start)
    length = np.diff(np.append(first, len(plane)))
    rp, ru, rv0, rv1 = plane[first], fu[first], fv[first], fv[first] + length
    order = np.lexsort((ru, rv1, rv0, rp))
    rp, ru, rv0, rv1 = rp[order], ru[order], rv0[order], rv1[order]
    start = np.ones(len(rp), dtype=bool)
    start[1:] = (rp[1:] != rp[:-1]) | (rv0[1:] != rv0[:-1]) | (rv1[1:] != rv1[:-1]) | (ru[1:] != ru[:-1] + 1)
    first = np.flatnonzero(start)
    last = np.append(first[1:], len(rp)) - 1
    return np.stack([rp[first], ru[first], ru[last] + 1, rv0[first], rv1[first]], axis=1)


def cells_mesh(solid: np.ndarray, origin, size) -> trimesh.Trimesh:
    """Closed outward mesh [m] of the cells of `solid` (manifold: see `fill_non_manifold`); cell
    (i, j, k) spans origin + [i, i+1] * size. Coplanar faces are merged (module docstring)."""
    padded = np.pad(solid, 1)
    if not solid.any():
        return trimesh.Trimesh()
    shape = np.array(padded.shape) + 1  # lattice vertices
    pieces = []  # per orientation: rectangles, their axes and whether their winding is reversed
    for axis, u, v, sign, corner in _exposed_faces(padded):
        pieces.append((axis, u, v, sign == 1, _rectangles(axis, u, v, corner)))

    def lattice_ids(axis, u, v, plane, pu, pv):
        index = np.empty((len(plane), 3), dtype=np.int64)
        index[:, axis], index[:, u], index[:, v] = plane, pu, pv
        return np.ravel_multi_index(index.T, shape)

    marked = np.zeros(int(np.prod(shape)), dtype=bool)  # a dense mark is much faster than np.unique here
    for axis, u, v, _, r in pieces:
        marked[lattice_ids(axis, u, v, np.repeat(r[:, 0], 4), r[:, [1, 2, 2, 1]].ravel(), r[:, [3, 3, 4, 4]].ravel())] = True
    corners = np.flatnonzero(marked)
    vertex_ids, centres, triangles = [corners], [], []
    for axis, u, v, reverse, r in pieces:
        du, dv = r[:, 2] - r[:, 1], r[:, 4] - r[:, 3]
        count = 2 * (du + dv)  # lattice points on each perimeter
        owner = np.repeat(np.arange(len(r)), count)
        step = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
        if reverse:  # walk the other way round
            step = (np.repeat(count, count) - step) % np.repeat(count, count)
        a, b = du[owner], dv[owner]
        u0, u1, v0, v1 = (r[owner, k] for k in (1, 2, 3, 4))
        pu = np.select([step < a, step < a + b, step < 2 * a + b], [u0 + step, u1, u1 - (step - a - b)], u0)
        pv = np.select([step < a, step < a + b, step < 2 * a + b], [v0, v0 + (step - a), v1], v1 - (step - 2 * a - b))
        ids = lattice_ids(axis, u, v, r[owner, 0], pu, pv)
        member = marked[ids]
        owner, ids = owner[member], ids[member]
        members = np.bincount(owner, minlength=len(r))
        first = np.cumsum(members) - members
        quad = members == 4
        q = first[quad][:, None] + np.arange(4)
        triangles.append(np.concatenate([ids[q[:, [0, 1, 2]]], ids[q[:, [0, 2, 3]]]]))
        fan = ~quad[owner]
        fan_owner, fan_ids = owner[fan], ids[fan]
        if len(fan_ids):
            following = np.arange(len(fan_ids)) + 1
            group_end = np.append(fan_owner[1:] != fan_owner[:-1], True)
            group_first = np.flatnonzero(np.append(True, fan_owner[1:] != fan_owner[:-1]))
            following[group_end] = group_first
            rect = np.flatnonzero(~quad)
            centre = -(len(centres) + np.searchsorted(rect, fan_owner)) - 1  # negative: centre vertices
            plane_point = np.empty((len(rect), 3))
            plane_point[:, axis] = r[rect, 0]
            plane_point[:, u] = (r[rect, 1] + r[rect, 2]) / 2
            plane_point[:, v] = (r[rect, 3] + r[rect, 4]) / 2
            centres.extend(plane_point)
            triangles.append(np.stack([centre, fan_ids, fan_ids[following]], axis=1))
    triangles = np.concatenate(triangles)
    lattice_vertices = np.stack(np.unravel_index(corners, shape), axis=1).astype(float)
    points = np.concatenate([lattice_vertices, np.array(centres).reshape(-1, 3)])
    faces = np.where(triangles >= 0, np.searchsorted(corners, np.maximum(triangles, 0)), len(corners) + (-triangles - 1))
    vertices = (points - 1) * np.asarray(size, float) + np.asarray(origin, float)
    return trimesh.Trimesh(vertices, faces, process=False)
