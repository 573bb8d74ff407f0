"""The closed surface of a set of lattice cells: a mesh that contains every cell it is given.

Data form: a dense boolean array (nx, ny, nz) of kept cells on a box lattice (origin (3,) [m],
cell edges (3,) [m]); the result a closed, outward-wound `trimesh.Trimesh` whose solid is the
union of the kept cells, possibly with a few more (below). Unlike marching cubes, which cuts the
corners of the cells, this surface follows the cells' faces, so every kept cell lies inside it.

A union of cubes can meet itself along an edge or at a corner only (two cells diagonal to each
other), which an STL reader sees as a non-manifold edge. Such places are filled first: the cells
of every 2 x 2 (x 2) block that meets there are added, which only grows the set (by at most one
cell's diagonal), and repeated until no such block is left. Every exposed cell face becomes two
triangles (no merging: a merged face would meet its neighbours' vertices mid-edge).
"""

import numpy as np
import trimesh

MAX_FILL_ROUNDS = 64

# axis, the two in-plane axes, in an order that makes the quads' winding outward for +axis faces
_FACE_AXES = ((0, 1, 2), (1, 2, 0), (2, 0, 1))


def _edge_diagonals(solid: np.ndarray) -> np.ndarray:
    """(nx-1, ny-1, nz-1)-shaped-per-plane masks of 2 x 2 blocks whose cells meet diagonally only.

    Returns a boolean array the shape of `solid` marking the cells to add.
    """
    add = np.zeros_like(solid)
    for a, b in ((0, 1), (1, 2), (0, 2)):
        s = np.moveaxis(solid, (a, b), (0, 1))
        p, q, r, t = s[:-1, :-1], s[1:, 1:], s[1:, :-1], s[:-1, 1:]
        bad = (p & q & ~r & ~t) | (r & t & ~p & ~q)
        target = np.moveaxis(add, (a, b), (0, 1))
        for da in (0, 1):
            for db in (0, 1):
                target[da:da + bad.shape[0], db:db + bad.shape[1]] |= bad
    return add


def _corner_diagonals(solid: np.ndarray) -> np.ndarray:
    """Cells to add where two cells (or two empty cells) of a 2 x 2 x 2 block meet at its centre only."""
    add = np.zeros_like(solid)
    corners = [solid[i:solid.shape[0] - 1 + i, j:solid.shape[1] - 1 + j, k:solid.shape[2] - 1 + k]
               for i in (0, 1) for j in (0, 1) for k in (0, 1)]
    count = sum(c.astype(np.int8) for c in corners)
    bad = np.zeros(count.shape, dtype=bool)
    for first in range(4):  # opposite corners: index c and 7 - c
        pair = corners[first] & corners[7 - first]
        empty_pair = ~corners[first] & ~corners[7 - first]
        bad |= (pair & (count == 2)) | (empty_pair & (count == 6))
    for i in (0, 1):
        for j in (0, 1):
            for k in (0, 1):
                add[i:i + bad.shape[0], j:j + bad.shape[1], k:k + bad.shape[2]] |= bad
    return add


def manifold_cells(kept: np.ndarray) -> np.ndarray:
    """`kept` with the cells added that make its boundary a 2-manifold (module docstring)."""
    solid = np.pad(np.asarray(kept, dtype=bool), 1)
    for _ in range(MAX_FILL_ROUNDS):
        add = (_edge_diagonals(solid) | _corner_diagonals(solid)) & ~solid
        if not add.any():
            break
        solid |= add
    else:
        raise RuntimeError("cell set did not become manifold")
    return solid


def cells_mesh(kept: np.ndarray, origin, size) -> trimesh.Trimesh:
    """Closed outward mesh [m] of the kept cells; cell (i, j, k) spans origin + [i, i+1] * size."""
    solid = manifold_cells(kept)  # padded by one empty cell on every side
    if not solid.any():
        return trimesh.Trimesh()
    shape = np.array(solid.shape) + 1  # lattice vertices
    quads = []
    for axis, u, v in _FACE_AXES:
        inside = np.moveaxis(solid, (axis, u, v), (0, 1, 2))
        change = inside[1:].astype(np.int8) - inside[:-1].astype(np.int8)  # +1: entering, -1: leaving
        for sign in (-1, 1):
            a, b, c = np.nonzero(change == sign)
            plane = a + 1  # the face lies between cells a and a + 1
            corners = [(plane, b, c), (plane, b + 1, c), (plane, b + 1, c + 1), (plane, b, c + 1)]
            if sign == 1:  # leaving the solid going -axis: outward normal is -axis
                corners = corners[::-1]
            ids = []
            for pa, pu, pv in corners:
                index = np.empty((len(a), 3), dtype=np.int64)
                index[:, axis], index[:, u], index[:, v] = pa, pu, pv
                ids.append(np.ravel_multi_index(index.T, shape))
            quads.append(np.stack(ids, axis=1))
    quads = np.concatenate(quads)
    used, inverse = np.unique(quads, return_inverse=True)
    quads = inverse.reshape(-1, 4)
    vertices = (np.stack(np.unravel_index(used, shape), axis=1) - 1) * np.asarray(size, float) + np.asarray(origin, float)
    faces = np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])
    return trimesh.Trimesh(vertices, faces, process=False)
