"""Which convex pieces' shadows add nothing to W_c: those that lie in the shadow of a bigger piece.

Data form: pieces as vertex arrays (k, 3) in the lab frame [m], a pulley (3,); half-spaces as
unit normals (f, 3) and offsets (f,), n . x <= h inside.

Why it is exact. For convex A, B and a pulley P outside B, shadow(B) = {P + t (x - P) : x in B,
t >= 1} is convex and is its own shadow. If every vertex of A lies in shadow(B), then A lies in it
and so does shadow(A); growing both by a polytope Q that contains the origin keeps that, since
A + Q lies in shadow(B) + Q, which lies in shadow(B + Q). So the grown shadow of A is inside the
grown shadow of B, and leaving A out does not change the union of the shadows (`mss.exact_map`).

shadow(B) as half-spaces: the faces of B that face P, and the planes through P and B's silhouette
edges (the edges between a face towards P and one away from it). If a silhouette edge is
degenerate (in line with P), B is not used as an occluder: a missing plane would make it too big.
"""

import numpy as np

from .solids import hull, manifold_arrays

OCCLUDERS = 256  # the largest pieces (by bounding-box volume) tried as occluders per pulley (about 0.1 s for the lab)


def shadow_halfspaces(points, pulley) -> tuple[np.ndarray, np.ndarray] | None:
    """(normals, offsets) of the shadow of hull(points) from `pulley`; None if P is in the hull
    or a silhouette edge is degenerate."""
    vertices, faces = manifold_arrays(hull(points))
    triangles = vertices[faces]
    normals = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    norms = np.linalg.norm(normals, axis=1)
    if len(faces) == 0 or (norms <= 1e-18).any():
        return None
    normals /= norms[:, None]
    offsets = np.einsum("ij,ij->i", normals, triangles[:, 0])
    front = normals @ pulley - offsets > 0
    if not front.any():
        return None
    edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    face_of = np.repeat(np.arange(len(faces)), 3)
    order = np.lexsort((edges[:, 1], edges[:, 0]))
    edges, face_of = edges[order], face_of[order]
    first = np.flatnonzero((edges[1:] == edges[:-1]).all(axis=1))
    across = front[face_of[first]] != front[face_of[first + 1]]
    a, b = vertices[edges[first[across], 0]] - pulley, vertices[edges[first[across], 1]] - pulley
    lateral = np.cross(a, b)
    length = np.linalg.norm(lateral, axis=1)
    if not (length > 1e-9 * np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1)).all():
        return None
    lateral /= length[:, None]
    lateral *= np.where(lateral @ (vertices.mean(axis=0) - pulley) > 0, -1.0, 1.0)[:, None]
    return np.vstack([normals[front], lateral]), np.concatenate([offsets[front], lateral @ pulley])


def occluded(pieces: list, convex: np.ndarray, pulley) -> np.ndarray:
    """(n,) bool: pieces whose vertices all lie in the shadow of a bigger convex piece from `pulley`
    that is itself not left out. `convex` (n,) marks the pieces that may occlude (a leftover
    triangle may be occluded but does not occlude)."""
    pulley = np.asarray(pulley, float)
    count = len(pieces)
    result = np.zeros(count, dtype=bool)
    if count < 2:
        return result
    low = np.array([p.min(axis=0) for p in pieces])
    high = np.array([p.max(axis=0) for p in pieces])
    volume = np.prod(high - low, axis=1)
    counts = np.array([len(p) for p in pieces])
    starts = np.cumsum(counts) - counts
    vertices = np.vstack(pieces)
    for b in [k for k in np.argsort(-volume, kind="stable") if convex[k]][:OCCLUDERS]:
        if result[b]:
            continue
        halfspaces = shadow_halfspaces(pieces[b], pulley)
        if halfspaces is None:
            continue
        normals, offsets = halfspaces
        candidates = np.flatnonzero(~result & (vertices[starts] @ normals.T <= offsets).all(axis=1))  # first vertex in
        candidates = candidates[candidates != b]
        if len(candidates) == 0:
            continue
        sizes = counts[candidates]
        rows = np.repeat(starts[candidates] - np.cumsum(sizes) + sizes, sizes) + np.arange(int(sizes.sum()))
        inside = (vertices[rows] @ normals.T <= offsets).all(axis=1)
        result[candidates[np.logical_and.reduceat(inside, np.cumsum(sizes) - sizes)]] = True
    return result
