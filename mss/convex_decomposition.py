"""Convex decomposition of a closed solid by plane cuts through its reflex edges (notch cutting).

Data form: the input is a manifold3d `Manifold`; the pieces come back as vertex arrays (k, 3) of
convex pieces, plus the closed solids that cutting could not make convex (the exact map takes
those per triangle). Used for mesh obstacles by `mss.shapes.MeshShape.convex_pieces`.
"""

import manifold3d as m3d
import numpy as np
import trimesh

from .solids import hull, manifold_arrays, manifold_trimesh

REFLEX_TOLERANCE = 1e-6  # [m] a vertex this little beyond a neighbour face's plane counts as flat
PLANE_TOLERANCE = 1e-7  # [m] a reflex edge within this of a cutting plane lies in it
MAX_CUT_TRIES = 40  # candidate planes tried on one piece before it goes per triangle
MAX_CUTS = 5000  # plane cuts per obstacle; what is left after them goes per triangle
MIN_PIECE_VOLUME = 1e-15  # [m^3] a cut must leave at least this much on both sides
FLAP_AREA = 1e-10  # [m^2] twice the area of an in-plane face facing the other half that counts as a flap (less: rounding slivers)
HULL_TOLERANCE = 5e-5  # [m] a piece that cutting cannot improve is taken as convex if its hull is this close
HULL_SAMPLES = 4000  # random surface points (besides vertices, edge midpoints, face centres) for that test


def convex_pieces(solid: m3d.Manifold) -> tuple[list, list, float]:
    """Cut a closed solid into convex pieces by planes through its reflex edges.

    Returns (vertex arrays (k, 3) of convex pieces, closed solids left non-convex, the largest
    sampled distance [m] by which an accepted piece's hull exceeds it). The pieces
    are exact: their union is the solid (manifold3d's split is exact up to rounding). A cut plane
    is the plane of a face next to a reflex edge (oriented so that faces lying in it stay with
    their own side), the bisector of the edge's two faces or the plane through the edge that
    halves the angle between them (a torus's radial planes), whichever holds the most reflex
    edges; each cut removes at least the edge it was chosen for (the classic notch cutting).
    A piece whose hull adds next to nothing (mean thickness REFLEX_TOLERANCE) is tested against
    its hull before any cut is tried (its notches are rounding folds that no cut removes).
    Adjacent convex pieces whose union is convex are merged afterwards. A piece is taken as
    convex when no edge bends inwards by more than REFLEX_TOLERANCE and its hull adds at most
    that mean thickness, or when its hull lies within HULL_TOLERANCE of it (sampled); the rest
    are returned as leftovers (to be handled per triangle, exactly).
    """
    convex, leftovers, stack, cuts, excess = [], [], [solid], 0, 0.0
    while stack:
        piece = stack.pop()
        if cuts >= MAX_CUTS:
            leftovers.append(piece)
            continue
        tm = manifold_trimesh(piece)
        notches = reflex_edges(tm)
        gap = _hull_excess(piece)
        if len(notches) == 0 and gap <= REFLEX_TOLERANCE * piece.surface_area():
            convex.append(piece)
            excess = max(excess, REFLEX_TOLERANCE)
            continue
        if len(notches) and gap <= REFLEX_TOLERANCE * piece.surface_area() and (distance := _hull_distance(piece, tm)) <= HULL_TOLERANCE:
            convex.append(piece)  # its hull adds next to nothing (the notches are rounding folds): before trying cuts
            excess = max(excess, distance)
            continue
        if len(notches):
            halves = next(
                (h for normal, offset in _cut_planes(tm, notches)[:MAX_CUT_TRIES] if (h := _clean_split(piece, normal, offset)) is not None),
                None,
            )
            if halves is not None:
                cuts += 1
                for half in halves:
                    stack.extend(half.decompose())
                continue
        distance = _hull_distance(piece, tm)  # no notch left, or none can be cut: accept its hull if close
        if distance <= HULL_TOLERANCE:
            convex.append(piece)
            excess = max(excess, distance)
        else:
            leftovers.append(piece)
    vertices = merge_convex([manifold_arrays(piece)[0] for piece in convex], [piece.volume() for piece in convex])
    return vertices, leftovers, excess


def reflex_edges(tm: trimesh.Trimesh) -> np.ndarray:
    """Indices into `tm.face_adjacency` of the edges bent inwards by more than REFLEX_TOLERANCE.

    For each edge, the vertex of each face not on the edge is measured against the plane of the
    other face; a face thinner than 1e-9 m (a sliver: its normal is rounding noise) is not used
    as the plane.
    """
    adjacency = tm.face_adjacency
    if len(adjacency) == 0:
        return np.zeros(0, dtype=np.int64)
    edge_length = np.linalg.norm(np.diff(tm.vertices[tm.edges_unique], axis=1)[:, 0], axis=1)
    longest = np.zeros(len(tm.faces))
    np.maximum.at(longest, np.repeat(np.arange(len(tm.faces)), 3), edge_length[tm.faces_unique_edges.ravel()])
    thickness = 2.0 * tm.area_faces / np.maximum(longest, 1e-300)
    height = np.full(len(adjacency), -np.inf)
    for plane_side in (0, 1):
        face = adjacency[:, plane_side]
        other_vertex = tm.face_adjacency_unshared[:, 1 - plane_side]
        measured = np.einsum("ij,ij->i", tm.vertices[other_vertex] - tm.vertices[tm.faces[face, 0]], tm.face_normals[face])
        height = np.maximum(height, np.where(thickness[face] > 1e-9, measured, -np.inf))
    return np.nonzero(height > REFLEX_TOLERANCE)[0]


def _clean_split(piece: m3d.Manifold, normal, offset: float):
    """The two halves of `piece` cut by the plane n . x = offset, or None.

    None if a half would be thinner than MIN_PIECE_VOLUME, or if, in both orientations of the
    plane, a half keeps a face lying in the plane that faces the other half: that is a
    zero-thickness flap (a face of the other side left behind), which no later cut can remove.
    Slivers of less than FLAP_AREA, which the split leaves where a float32 mesh's vertices lie
    within rounding of the plane, do not count.
    """
    normal = np.asarray(normal, float)
    for sign in (1.0, -1.0):
        halves = piece.split_by_plane(tuple(sign * normal), float(sign * offset))
        if min(half.volume() for half in halves) <= MIN_PIECE_VOLUME:
            return None
        if all(_no_flap(half, direction * sign * normal, sign * offset * direction) for half, direction in zip(halves, (1.0, -1.0))):
            return halves
    return None


def _no_flap(half: m3d.Manifold, normal: np.ndarray, offset: float) -> bool:
    """True if every face of `half` lying in the plane n . x = offset faces away from n's side...

    `half` lies on the side n . x >= offset, so its faces in the plane must have outward normal -n.
    """
    vertices, faces = manifold_arrays(half)
    triangles = vertices[faces]
    in_plane = (np.abs(triangles @ normal - offset) < PLANE_TOLERANCE).all(axis=1)
    if not in_plane.any():
        return True
    cross = np.cross(triangles[in_plane, 1] - triangles[in_plane, 0], triangles[in_plane, 2] - triangles[in_plane, 0])
    return bool((cross @ normal <= FLAP_AREA).all())


def _cut_planes(tm: trimesh.Trimesh, notches: np.ndarray) -> list:
    """Candidate (normal, offset) planes through reflex edges, most reflex edges held first."""
    faces = tm.face_adjacency[notches]
    ends = tm.vertices[tm.face_adjacency_edges[notches]]  # (k, 2, 3)
    first, second = tm.face_normals[faces[:, 0]], tm.face_normals[faces[:, 1]]
    bisector = first + second
    length = np.linalg.norm(bisector, axis=1, keepdims=True)
    bisector = np.where(length > 1e-12, bisector / np.maximum(length, 1e-300), first)
    splitter = first - second  # the plane that halves the notch's angle: its two faces end on either side
    length = np.linalg.norm(splitter, axis=1, keepdims=True)
    splitter = np.where(length > 1e-12, splitter / np.maximum(length, 1e-300), first)
    # A face plane's split normal points into its solid: faces lying in the plane stay with it.
    normals = np.vstack([-first, -second, bisector, splitter])
    offsets = np.einsum("ij,ij->i", normals, np.vstack([ends[:, 0]] * 4))
    held = (np.abs(normals @ ends[:, 0].T - offsets[:, None]) < PLANE_TOLERANCE) & (
        np.abs(normals @ ends[:, 1].T - offsets[:, None]) < PLANE_TOLERANCE
    )
    count = held.sum(axis=1)
    kind = np.repeat([0, 0, 2, 1], len(notches))  # ties: face planes, then the splitting plane
    order = np.lexsort((kind, -count))
    seen, planes = set(), []
    for k in order:
        key = (tuple(np.round(normals[k], 9)), round(float(offsets[k]), 9))
        if key not in seen:
            seen.add(key)
            planes.append((normals[k], offsets[k]))
    return planes


def _hull_distance(solid: m3d.Manifold, tm: trimesh.Trimesh) -> float:
    """Largest distance [m] from sampled points of the hull's surface to the solid `tm` (sampled:
    vertices, edge midpoints, face centres and HULL_SAMPLES random points, seed 0)."""
    hull_mesh = manifold_trimesh(m3d.Manifold.batch_hull([solid]))
    if len(hull_mesh.faces) == 0:
        return 0.0
    random_points, _ = trimesh.sample.sample_surface(hull_mesh, HULL_SAMPLES, seed=0)
    samples = np.vstack([hull_mesh.vertices, hull_mesh.triangles_center, hull_mesh.vertices[hull_mesh.edges_unique].mean(axis=1), random_points])
    _, distance, _ = trimesh.proximity.closest_point(tm, samples)
    return float(np.max(distance))


def _hull_excess(solid: m3d.Manifold) -> float:
    return m3d.Manifold.batch_hull([solid]).volume() - solid.volume()


def merge_convex(vertices: list, volumes: list) -> list:
    """Greedily merge pairs of touching convex pieces whose union is convex (hull adds ~0)."""
    pieces = [(np.asarray(v, float), float(vol)) for v, vol in zip(vertices, volumes)]
    changed = True
    while changed and len(pieces) > 1:
        changed = False
        low = np.array([v.min(axis=0) for v, _ in pieces]) - 1e-6
        high = np.array([v.max(axis=0) for v, _ in pieces]) + 1e-6
        alive = np.ones(len(pieces), dtype=bool)
        merged = []
        for a in np.argsort([-vol for _, vol in pieces]):
            if not alive[a]:
                continue
            alive[a] = False
            points, volume = pieces[a]
            lo, hi = points.min(axis=0), points.max(axis=0)
            for b in np.nonzero(alive & (low <= hi).all(axis=1) & (high >= lo).all(axis=1))[0]:
                joined = hull(np.vstack([points, pieces[b][0]]))
                union_volume = volume + pieces[b][1]
                if joined.volume() - union_volume <= REFLEX_TOLERANCE * joined.surface_area():
                    points, volume = manifold_arrays(joined)[0], union_volume
                    lo, hi = points.min(axis=0), points.max(axis=0)
                    alive[b] = False
                    changed = True
            merged.append((points, volume))
        pieces = merged
    return [v for v, _ in pieces]
