"""Continuous feasibility of a planned path of point D: every straight move, not only its samples.

Data form: a path is an (N, 3) float array of D positions in the lab frame [m], N >= 2; move k
goes straight from row k to row k + 1. The result is a `PathCheck` naming the first infeasible
move and every cause found on it (`MoveProblem`).

What is checked on a move D1 -> D2 (D(s) = D1 + s (D2 - D1) / L, s in [0, L] metres):

- Cable i sweeps the triangle (P_i, D1, D2); the cable of radius r_c sweeps that triangle grown by
  r_c. It touches obstacle O iff FCL's distance between the triangle and O is <= r_c (FCL
  returns -1 for touching pairs). Collinear triangles (a move along the cable, or no move) are
  tested as the segments P_i-D1 and P_i-D2 (capsules), since FCL misjudges zero-area triangles.
- The platform sphere sweeps the capsule D1-D2 of radius r_p (`fcl.Capsule`), tested with
  `fcl.collide`.
- The coupling rod (if `coupling_diameter` is set) sweeps the parallelogram D1, D2, E2, E1 grown
  by its radius (two triangles, FCL distance), or a vertical capsule for a vertical move.
- A mesh obstacle is a surface for FCL: D1 or D2 inside the closed mesh (trimesh `contains`)
  also collides; a swept set that reaches inside from an outside end crosses the surface.
- Cable lengths: |P_i - D(s)| is convex in s, so its maximum is at an end and its minimum is the
  distance from P_i to the segment; both are checked against `cable_length_limits` exactly.
- Tensions: certified, not sampled. `mss.force_certificate.force_radii` gives every sample a
  radius within which every D is force-feasible (both ends of the force range; first order in
  the move, with its second-order rest bounded; the same certificate the safe force map's cells
  use). The move is sampled and the samples refined (halving) until the certified radii of every
  two neighbours cover the gap between them. A sample with a negative margin makes the move
  infeasible for certain (the crossing before it is bisected to TENSION_RESOLUTION to say
  where); a gap still uncovered at TENSION_RESOLUTION (the margin is that close to 0 there) is
  reported as infeasible too, so "feasible" is always proven.

Two implementations with one result: `check_path_reference` checks every move in order with
`move_problems`; `check_path`, the fast path, first proves whole chunks of moves feasible at once
(`mss.path_proofs`: the sweeps by the collision fast path on the MSS grown by 1 cm at the
midpoints of 2 cm pieces, the lengths in closed form, the tension certificate's first sampling
batched) and gives only the moves it cannot prove to `move_problems`, in order: same verdict,
same first infeasible move, same problems (tests/mss/test_path_check.py).

What is exact and what is conservative: the sweeps are exact for capsule-shaped cables and rod
(up to FCL's distance accuracy, ~1e-9 m for triangle pairs, GJK's tolerance for primitives);
the reference's cables and rod are flat-ended cylinders, so the check is conservative by the
radius only at the far ends (a cable's end at its pulley; the rod's end at E). The capsule end of
a cable at D lies in the platform sphere when r_p >= r_c.
"""

import math
from typing import NamedTuple

import fcl
import numpy as np

from .collision import fcl_obstacle, has_coupling_rod, inside_surface, objects_collide, quaternion_z_to
from .conditions import MARGIN_TOLERANCE
from .force_certificate import force_radii
from .kinematics import cable_geometry
from .path_proofs import cleared_moves, move_lengths, tension_samples
from .tension import tension_margin

TENSION_RESOLUTION = 1e-6  # [m] a gap this short that the certificate cannot close counts as infeasible
DEGENERATE_THICKNESS = 1e-9  # [m] a swept triangle thinner than this is tested as segments
PROGRESS_MOVES = 100  # moves between two progress reports of the reference
CHUNK_MOVES = 20_000  # moves proven at once by the fast path (memory, progress and early stop)
CHUNK_METRES = 400.0  # [m] of path at most in one chunk: about 20,000 pieces and as many tension samples


class MoveProblem(NamedTuple):
    """One reason why move `move` (rows move -> move + 1, 0-based) is infeasible."""

    move: int
    cause: str  # "cable", "platform", "rod", "inside", "cable_length", "tension"
    part: int  # cable index for "cable", "cable_length" and "tension" (limiting cable), else -1
    obstacle: str | None
    at: float | None  # [m] along the move where it was found (tension, lengths), else None
    detail: str


class PathCheck(NamedTuple):
    feasible: bool
    moves: int
    length: float  # [m] of the whole path of D
    problems: tuple  # the MoveProblems of the first infeasible move (empty when feasible)

    @property
    def first_problem(self) -> MoveProblem | None:
        return self.problems[0] if self.problems else None


# --- the check ---------------------------------------------------------------------------------


def check_path(scene, points, progress=None) -> PathCheck:
    """Continuous feasibility of the straight moves through D positions `points` (N, 3) [m].

    The fast path: moves in chunks (CHUNK_MOVES, CHUNK_METRES), each chunk's moves proven feasible at once
    (`mss.path_proofs.cleared_moves`), the others checked one by one in order (`move_problems`),
    so the verdict and problems are those of `check_path_reference`. `progress(done, total)`, if
    given, is called after each chunk and at the start.
    """
    points = _path_points(points)
    obstacles = _fcl_obstacles(scene)
    moves = len(points) - 1
    travelled = np.r_[0.0, np.cumsum(move_lengths(points[:-1], points[1:]))]  # [m] at each row
    first = 0
    while first < moves:
        if progress is not None:
            progress(first, moves)
        within = int(np.searchsorted(travelled, travelled[first] + CHUNK_METRES, side="right")) - 1
        last = min(first + CHUNK_MOVES, moves, max(within, first + 1))
        cleared = cleared_moves(scene, points[first:last], points[first + 1:last + 1])
        for k in first + np.flatnonzero(~cleared):
            ends = points[k:k + 2]
            inside = {obstacle.name: tuple(inside_surface(obstacle, ends)) for obstacle, _ in obstacles}
            problems = move_problems(scene, obstacles, points[k], points[k + 1], int(k), inside)
            if problems:
                return PathCheck(False, moves, _path_length(points), tuple(problems))
        first = last
    if progress is not None:
        progress(moves, moves)
    return PathCheck(True, moves, _path_length(points), ())


def check_path_reference(scene, points, progress=None) -> PathCheck:
    """`check_path` one move at a time (`move_problems` for every move, in order): the oracle.

    `progress(done, total)`, if given, is called every PROGRESS_MOVES moves and at the end.
    """
    points = _path_points(points)
    obstacles = _fcl_obstacles(scene)
    inside = {obstacle.name: inside_surface(obstacle, points) for obstacle, _ in obstacles}
    moves = len(points) - 1
    for k in range(moves):
        if progress is not None and k % PROGRESS_MOVES == 0:
            progress(k, moves)
        ends = {name: (bool(rows[k]), bool(rows[k + 1])) for name, rows in inside.items()}
        problems = move_problems(scene, obstacles, points[k], points[k + 1], k, ends)
        if problems:
            return PathCheck(False, moves, _path_length(points), tuple(problems))
    if progress is not None:
        progress(moves, moves)
    return PathCheck(True, moves, _path_length(points), ())


def _path_points(points) -> np.ndarray:
    points = np.asarray(points, dtype=float)
    if points.ndim != 2 or points.shape[1] != 3 or len(points) < 2:
        raise ValueError(f"a path is an (N, 3) array with N >= 2, got shape {points.shape}")
    if not np.isfinite(points).all():
        raise ValueError("path points must be finite")
    return points


def _fcl_obstacles(scene) -> list:
    return [(obstacle, fcl_obstacle(obstacle)) for obstacle in scene.obstacles]


def _path_length(points) -> float:
    """[m] of the whole path of D."""
    return float(move_lengths(points[:-1], points[1:]).sum())


def move_problems(scene, obstacles, start, end, move: int, inside: dict) -> list:
    """Every cause that makes the straight move start -> end infeasible (empty list: feasible).

    `inside`: {obstacle name: (start inside, end inside)} (`inside_surface` of its two ends).
    """
    mss = scene.mss
    pulley_names = [p.name for p in mss.pulleys]
    problems = []
    for obstacle, obstacle_object in obstacles:
        start_inside, end_inside = inside[obstacle.name]
        if start_inside or end_inside:
            which = "start" if start_inside else "end"
            problems.append(MoveProblem(move, "inside", -1, obstacle.name, None, f"D at the move's {which} is inside obstacle '{obstacle.name}'"))
            continue
        for i, pulley in enumerate(mss.pulley_positions):
            gap = swept_triangle_distance(pulley, start, end, obstacle_object)
            if gap <= mss.cable_radius:
                problems.append(MoveProblem(
                    move, "cable", i, obstacle.name, None,
                    f"cable {pulley_names[i]} sweeps into obstacle '{obstacle.name}' "
                    f"(swept triangle {'touches it' if gap <= 0 else f'{gap:.4f} m from it'}, cable radius {mss.cable_radius:g} m)",
                ))
        if objects_collide(swept_sphere(start, end, mss.platform_radius), obstacle_object):
            problems.append(MoveProblem(move, "platform", -1, obstacle.name, None, f"platform sphere sweeps into obstacle '{obstacle.name}'"))
        if has_coupling_rod(mss):
            gap = swept_rod_distance(start, end, mss.coupling_offset, obstacle_object)
            if gap <= mss.coupling_diameter / 2:
                problems.append(MoveProblem(move, "rod", -1, obstacle.name, None, f"coupling rod sweeps into obstacle '{obstacle.name}'"))
    problems.extend(cable_length_problems(mss, start, end, move, pulley_names))
    problem = tension_problem(mss, start, end, move, pulley_names)
    if problem is not None:
        problems.append(problem)
    return problems


def _distance(first: fcl.CollisionObject, second: fcl.CollisionObject) -> float:
    """FCL distance [m]; negative (-1) when the two touch or overlap."""
    return float(fcl.distance(first, second, fcl.DistanceRequest(), fcl.DistanceResult()))


def _triangles_object(vertices, faces) -> fcl.CollisionObject:
    model = fcl.BVHModel()
    model.beginModel(len(vertices), len(faces))
    model.addSubModel(np.asarray(vertices, dtype=float), np.asarray(faces, dtype=np.int32))
    model.endModel()
    return fcl.CollisionObject(model, fcl.Transform())


def _capsule(start, end, radius: float) -> fcl.CollisionObject:
    """A capsule of `radius` [m] around the segment start -> end (a sphere if they coincide)."""
    start, end = np.asarray(start, float), np.asarray(end, float)
    axis = end - start
    length = float(np.linalg.norm(axis))
    centre = (start + end) / 2
    if length < 1e-12:
        return fcl.CollisionObject(fcl.Sphere(radius), fcl.Transform(centre))
    return fcl.CollisionObject(fcl.Capsule(radius, length), fcl.Transform(quaternion_z_to(axis / length), centre))


def _thickness(a, b, c) -> float:
    """Smallest height [m] of triangle a, b, c (0 when its corners are collinear)."""
    a, b, c = (np.asarray(v, float) for v in (a, b, c))
    longest = max(np.linalg.norm(b - a), np.linalg.norm(c - b), np.linalg.norm(a - c))
    if longest == 0:
        return 0.0
    return float(np.linalg.norm(np.cross(b - a, c - a)) / longest)


def _segments_distance(segments, obstacle_object) -> float:
    """Smallest distance [m] from segments (pairs of points) to an obstacle (negative: touching)."""
    tiny = 1e-12
    return min(_distance(_capsule(p, q, tiny), obstacle_object) + tiny for p, q in segments)


def swept_triangle_distance(pulley, start, end, obstacle_object) -> float:
    """Distance [m] between the triangle (pulley, start, end) a cable sweeps and an obstacle."""
    if _thickness(pulley, start, end) < DEGENERATE_THICKNESS:
        return _segments_distance([(pulley, start), (pulley, end), (start, end)], obstacle_object)
    return _distance(_triangles_object([pulley, start, end], [[0, 1, 2]]), obstacle_object)


def swept_sphere(start, end, radius: float) -> fcl.CollisionObject:
    """The capsule the platform sphere of `radius` [m] sweeps from `start` to `end`."""
    return _capsule(start, end, radius)


def swept_rod_distance(start, end, offset: float, obstacle_object) -> float:
    """Distance [m] between the parallelogram the rod axis sweeps (D1, D2, E2, E1) and an obstacle."""
    down = np.array([0.0, 0.0, offset])
    start, end = np.asarray(start, float), np.asarray(end, float)
    corners = [start, end, end - down, start - down]
    if _thickness(start, end, end - down) < DEGENERATE_THICKNESS:
        z = [c[2] for c in corners]
        low, high = start.copy(), start.copy()
        low[2], high[2] = min(z), max(z)
        return _segments_distance([(low, high), (start, end)], obstacle_object)
    return _distance(_triangles_object(corners, [[0, 1, 2], [0, 2, 3]]), obstacle_object)


def cable_length_problems(mss, start, end, move: int, pulley_names) -> list:
    """Cable length limits along the move, exact (the length is convex along a straight move)."""
    if mss.cable_length_limits is None:
        return []
    low, high = mss.cable_length_limits
    problems = []
    axis = end - start
    span = float(axis @ axis)
    for i, pulley in enumerate(mss.pulley_positions):
        s = 0.0 if span == 0 else float(np.clip((pulley - start) @ axis / span, 0.0, 1.0))
        shortest = float(np.linalg.norm(pulley - (start + s * axis)))
        longest_at = 0.0 if np.linalg.norm(pulley - start) >= np.linalg.norm(pulley - end) else 1.0
        longest = float(np.linalg.norm(pulley - (start + longest_at * axis)))
        step = math.sqrt(span)
        if shortest < low:
            problems.append(MoveProblem(move, "cable_length", i, None, s * step, f"cable {pulley_names[i]} shorter than {low:g} m ({shortest:.4f} m)"))
        if longest > high:
            problems.append(MoveProblem(move, "cable_length", i, None, longest_at * step, f"cable {pulley_names[i]} longer than {high:g} m ({longest:.4f} m)"))
    return problems


# --- tensions along a move ---------------------------------------------------------------------


def _tension_at(mss, points):
    cables = cable_geometry(mss.pulley_positions, points)
    return tension_margin(cables.directions, mss.tension_limits, mss.suspension_force_range)


def tension_problem(mss, start, end, move: int, pulley_names) -> MoveProblem | None:
    """The first point of the move where the tension margin is (or cannot be proven) >= 0."""
    start, end = np.asarray(start, float), np.asarray(end, float)
    length = float(move_lengths(start[None], end[None])[0])
    _, pending = tension_samples(np.array([length]))  # the fast path's first sampling too
    s_known, margin, radius = np.empty(0), np.empty(0), np.empty(0)
    limiting, bound = np.empty(0, dtype=int), np.empty(0, dtype=int)
    direction = (end - start) / length if length > 0 else np.zeros(3)
    while True:
        if len(pending):
            result = _tension_at(mss, start + pending[:, None] * direction)
            s_known = np.concatenate([s_known, pending])
            margin = np.concatenate([margin, result.margin])
            radius = np.concatenate([radius, force_radii(mss, start + pending[:, None] * direction).feasible_radius])
            limiting = np.concatenate([limiting, result.limiting_cable])
            bound = np.concatenate([bound, result.limiting_bound])
            order = np.argsort(s_known, kind="stable")
            s_known, margin, radius, limiting, bound = s_known[order], margin[order], radius[order], limiting[order], bound[order]
        bad = np.nonzero(~(margin >= -MARGIN_TOLERANCE))[0]
        if len(bad):  # infeasible for certain; locate the first crossing
            return _tension_failure(mss, start, direction, s_known, margin, limiting, bound, bad[0], move, pulley_names)
        gaps = np.diff(s_known)
        uncovered = np.nonzero(radius[:-1] + radius[1:] < gaps)[0]
        if len(uncovered) == 0:
            return None
        first = uncovered[0]
        if gaps[first] <= TENSION_RESOLUTION:
            k = first if margin[first] <= margin[first + 1] else first + 1
            return MoveProblem(
                move, "tension", int(limiting[k]), None, float(s_known[k]),
                f"tension margin too close to 0 to prove the move feasible near s = {s_known[k]:.6f} m "
                f"(margin {margin[k]:.3g} N)",
            )
        wide = uncovered[gaps[uncovered] > TENSION_RESOLUTION]
        pending = (s_known[wide] + s_known[wide + 1]) / 2


def _tension_failure(mss, start, direction, s_known, margin, limiting, bound, last, move, pulley_names) -> MoveProblem:
    """Bisect between the last proven-feasible sample and the first infeasible one."""
    if last == 0:
        low = high = 0.0
    else:
        low, high = float(s_known[last - 1]), float(s_known[last])
    k_margin, k_cable, k_bound = margin[last], int(limiting[last]), int(bound[last])
    while high - low > TENSION_RESOLUTION:
        middle = (low + high) / 2
        result = _tension_at(mss, (start + middle * direction)[None])
        if result.margin[0] >= -MARGIN_TOLERANCE:
            low = middle
        else:
            high = middle
            k_margin, k_cable, k_bound = result.margin[0], int(result.limiting_cable[0]), int(result.limiting_bound[0])
    if not np.isfinite(k_margin) or k_cable < 0:
        what = "no tension distribution exists"
        cable = -1
    else:
        limit = ("f_min", "f_max")[k_bound] if k_bound in (0, 1) else "a limit"
        value = mss.tension_limits[k_bound] if k_bound in (0, 1) else float("nan")
        what = f"cable {pulley_names[k_cable]} at its tension limit {limit} = {value:g} N"
        cable = k_cable
    return MoveProblem(move, "tension", cable, None, high, f"tension infeasible from s = {high:.4f} m along the move: {what}")
