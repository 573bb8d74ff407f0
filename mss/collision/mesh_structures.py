"""Per-mesh structures of the collision fast path, built once per mesh and kept with it.

Data form: body-frame points as columns (3, K) [m]. Each structure is built on first use from a
`mss.shapes.MeshShape` and kept in its `MeshStructures` (which travel with the loaded mesh, so an
obstacle moved to a new pose reuses them): the embree scene of the mesh and of its shell prisms
per radius, near-set voxel masks per distance and inside/outside voxel sides per distance.
"""

import math

import numpy as np
import trimesh
from embreex import rtcore_scene
from embreex.mesh_construction import TriangleMesh
from scipy import ndimage

BUILD_BLOCK = 16_384  # faces (or vertices) per block while an embree soup is built: its float64 temporaries
NEAR_GRID_MAX_CELLS = 20_000_000
NEAR_GRID_MAX_SAMPLES = 5_000_000
SIDE_OUTSIDE, SIDE_INSIDE, SIDE_NEAR = 0, 1, 2
CHAMFER = math.tan(math.pi / 8)  # the chamfered prisms' short push, as a share of the radius


class RayScene:
    """An embree scene of a triangle soup; float32 relative to its bounding-box centre."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray):
        vertices = np.asarray(vertices, dtype=float)
        self.origin = (vertices.min(axis=0) + vertices.max(axis=0)) / 2
        self._vertices = np.empty(vertices.shape, dtype=np.float32)
        for start in range(0, len(vertices), BUILD_BLOCK):  # no float64 copy of the whole soup
            self._vertices[start:start + BUILD_BLOCK] = vertices[start:start + BUILD_BLOCK] - self.origin
        self._faces = np.ascontiguousarray(faces, dtype=np.int32)
        self.scene = rtcore_scene.EmbreeScene(robust=True)
        TriangleMesh(scene=self.scene, vertices=self._vertices, indices=self._faces)

    def any_hit(self, origins: np.ndarray, directions: np.ndarray, reach: np.ndarray) -> np.ndarray:
        """(K,) bool: the ray from each origin (3, K) along each unit direction (3, K) meets a
        triangle within `reach` (K,) [m]."""
        if origins.shape[1] == 0:
            return np.zeros(0, dtype=bool)
        relative = np.ascontiguousarray((origins - self.origin[:, None]).T, dtype=np.float32)
        unit = np.ascontiguousarray(directions.T, dtype=np.float32)
        return self.scene.run(relative, unit, dists=np.ascontiguousarray(reach, dtype=np.float32), query="OCCLUDED") >= 0



def ray_scene(shape) -> RayScene:
    """Embree scene of the mesh of a `MeshShape`."""
    return shape.structures.get("rays", lambda: RayScene(shape.mesh.vertices, shape.mesh.faces))


def shell_scene(shape, radius: float) -> RayScene:
    """Embree scene of the hexagonal prisms of every face grown by `radius` [m]."""

    def build():
        triangles = np.asarray(shape.mesh.triangles)
        vertices = np.empty((24 * len(triangles), 3))
        for start in range(0, len(triangles), BUILD_BLOCK):  # the float64 temporaries a block at a time
            block = prism_vertices(triangles[start:start + BUILD_BLOCK], radius)
            vertices[24 * start:24 * start + block.size // 3] = block.reshape(-1, 3)
        return RayScene(vertices, prism_faces(len(triangles)))

    return shape.structures.get(("shell", radius), build)


def shell_prisms(triangles: np.ndarray, radius: float) -> trimesh.Trimesh:
    """Each triangle (F, 3, 3) grown to a convex prism holding triangle + ball(radius), as a soup.

    In the triangle's plane each edge is pushed out by p and each corner is cut by the line
    tangent to the corner's circle of radius p, perpendicular to its bisector: a hexagon H(p).
    The prism stacks H(c r) at +r along the normal, H(r) at +c r, H(r) at -c r and H(c r) at -r
    (c = tan(pi / 8)): the hexagonal prism H(r) x [-r, r] with its rims chamfered by planes at
    45 degrees, each at distance r from the triangle's edge or corner it faces. Every bounding
    plane is at distance r from the triangle, so the prism holds triangle + ball(r); every point
    of it is within 1.48 r of the triangle (sqrt(2 + c^2) r at a sliver corner; 1.08 r beside an
    edge, where the unchamfered prism reached sqrt(2) r, so fewer grazing cables are left to FCL).
    44 triangles per input triangle.
    """
    vertices = prism_vertices(triangles, radius)
    return trimesh.Trimesh(vertices.reshape(-1, 3), prism_faces(len(triangles)), process=False, validate=False)


def prism_vertices(triangles: np.ndarray, radius: float) -> np.ndarray:
    """(F, 24, 3) corners of the prisms of `shell_prisms`: four hexagonal rings, bottom up."""
    v = triangles
    normal = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    edge = np.roll(v, -1, axis=1) - v  # edge j from corner j to j+1
    edge_unit = edge / np.linalg.norm(edge, axis=2, keepdims=True)
    outward = np.cross(edge_unit, normal[:, None, :])  # in-plane, away from the triangle
    incoming = np.roll(edge_unit, 1, axis=1)  # edge j-1, arriving at corner j
    incoming_out = np.roll(outward, 1, axis=1)
    cos_angle = np.clip(-np.einsum("fjk,fjk->fj", incoming, edge_unit), -1.0, 1.0)
    tangent = np.tan((np.pi - np.arccos(cos_angle)) / 4)[..., None]
    after = incoming_out + tangent * incoming  # per unit push: on edge j-1's line, past corner j
    before = outward - tangent * edge_unit  # on edge j's line, before corner j
    corner = np.repeat(v, 2, axis=1)  # (F, 6, 3): the corner each hexagon vertex belongs to
    push = np.stack([after, before], axis=2).reshape(len(v), 6, 3)
    up = normal[:, None, :]
    short = CHAMFER * radius
    rings = [
        corner + short * push + radius * up,
        corner + radius * push + short * up,
        corner + radius * push - short * up,
        corner + short * push - radius * up,
    ]
    return np.concatenate(rings, axis=1)


def prism_faces(count: int) -> np.ndarray:
    """(44 count, 3) int32 faces of `count` prisms whose corners are `prism_vertices` in order."""
    cap = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 5]])
    k = np.arange(6)
    strips = [
        np.concatenate([np.stack([6 * r + k, 6 * r + (k + 1) % 6, 6 * (r + 1) + (k + 1) % 6], 1),
                        np.stack([6 * r + k, 6 * (r + 1) + (k + 1) % 6, 6 * (r + 1) + k], 1)])
        for r in range(3)
    ]
    local = np.concatenate([cap, cap[:, ::-1] + 18, *strips]).astype(np.int32)  # (44, 3)
    return (local[None] + 24 * np.arange(count, dtype=np.int32)[:, None, None]).reshape(-1, 3)


def _cells(grid_entry, points):
    """Flat cell index of body-frame columns (3, N) in a voxel grid, -1 outside it."""
    origin, pitch, grid = grid_entry[:3]
    index = np.floor((points - origin[:, None]) / pitch).astype(np.int64)
    shape = grid.shape
    inside = (index[0] >= 0) & (index[0] < shape[0]) & (index[1] >= 0) & (index[1] < shape[1]) & (index[2] >= 0) & (index[2] < shape[2])
    flat = (index[0] * shape[1] + index[1]) * shape[2] + index[2]
    return np.where(inside, flat, -1)




def _near(shape, distance):
    return shape.structures.get(("near", distance), lambda: near_grid(np.asarray(shape.mesh.triangles), distance))


def near_mask(shape, distance, points) -> np.ndarray:
    """(N,) bool, true for every body-frame column (3, N) within `distance` of the surface (a
    superset)."""
    grid = _near(shape, distance)
    if points.shape[1] == 0:
        return np.zeros(0, dtype=bool)
    flat = _cells(grid, points)
    near = np.take(grid[2].ravel(), np.maximum(flat, 0))
    return near & (flat >= 0)


def side(shape, distance, points) -> np.ndarray:
    """(N,) SIDE_INSIDE, SIDE_OUTSIDE or SIDE_NEAR (within `distance` of the surface, a superset)
    for body-frame columns (3, N)."""

    def build():
        origin, pitch, near = _near(shape, distance)
        return origin, pitch, side_grid(shape, origin, pitch, near)

    grid = shape.structures.get(("side", distance), build)
    if points.shape[1] == 0:
        return np.zeros(0, dtype=np.uint8)
    flat = _cells(grid, points)
    sides = np.take(grid[2].ravel(), np.maximum(flat, 0))
    return np.where(flat >= 0, sides, SIDE_OUTSIDE)


def side_grid(shape, origin, pitch, near) -> np.ndarray:
    """uint8 voxel grid: SIDE_NEAR on the `near` cells, else the side of the mesh the cell is on.

    A cell outside `near` holds no surface point, and neither does a box of such cells that
    share faces, so each face-connected component lies on one side: decided by
    the shape's own `contains` at one cell centre of the component (far from the surface).
    """
    labels, count = ndimage.label(~near)
    if count == 0:
        return np.full(near.shape, SIDE_NEAR, dtype=np.uint8)
    flat = labels.ravel()
    if count <= 32:  # the usual case (outside, inside, a few pockets): one pass per component
        first = np.array([np.argmax(flat == label) for label in range(1, count + 1)])
    else:
        first = np.unique(flat, return_index=True)[1][1:]  # label 0 (near cells) comes first
    representatives = np.stack(np.unravel_index(first, near.shape), axis=1)
    centres = origin + (representatives + 0.5) * pitch
    inside = np.r_[False, shape.contains(centres)]
    side = np.where(inside[labels], SIDE_INSIDE, SIDE_OUTSIDE).astype(np.uint8)
    side[near] = SIDE_NEAR
    return side


def near_grid(triangles: np.ndarray, distance: float):
    """(origin, pitch, mask): voxels (floor((p - origin) / pitch)) holding every point within
    `distance` of the triangles.

    The surface is sampled on a barycentric lattice with sub-triangle edges <= spacing, so every
    surface point is within `spacing` of a sample; a point within `distance` of the surface is
    within distance + spacing of a sample on every axis, i.e. at most k = ceil((distance +
    spacing) / pitch) cells away from the sample's cell; the sample cells are dilated by k.
    """
    low, high = triangles.reshape(-1, 3).min(axis=0), triangles.reshape(-1, 3).max(axis=0)
    longest = np.linalg.norm(triangles - np.roll(triangles, 1, axis=1), axis=2).max(axis=1)
    pitch = distance / 2
    while True:
        spacing = pitch  # k = ceil(distance / pitch + 1) = 3 cells at the starting pitch
        k = int(math.ceil((distance + spacing) / pitch))
        origin = low - (k + 1) * pitch
        shape = (np.ceil((high - origin) / pitch).astype(np.int64) + k + 2)
        divisions = np.maximum(np.ceil(longest / spacing).astype(np.int64), 1)
        samples = int(((divisions + 1) * (divisions + 2) // 2).sum())
        if np.prod(shape) <= NEAR_GRID_MAX_CELLS and samples <= NEAR_GRID_MAX_SAMPLES:
            break
        pitch *= 1.5
    occupied = np.zeros(tuple(shape), dtype=bool)
    for n in np.unique(divisions):
        i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
        keep = i + j <= n
        weights = np.stack([n - i[keep] - j[keep], i[keep], j[keep]], axis=1) / n  # (P, 3)
        group = triangles[divisions == n]
        for chunk in range(0, len(group), max(1, 200_000 // len(weights))):
            block = group[chunk : chunk + max(1, 200_000 // len(weights))]
            samples_xyz = np.matmul(weights[None], block).reshape(-1, 3)
            cells = np.floor((samples_xyz - origin) / pitch).astype(np.int64)
            occupied[tuple(cells.T)] = True
    mask = ndimage.maximum_filter(occupied, size=2 * k + 1, mode="constant", cval=False)
    return origin, pitch, mask
