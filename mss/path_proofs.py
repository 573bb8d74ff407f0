"""Batched proofs that straight moves of D are feasible: the fast path of `mss.path_check`.

Data form: moves as (K, 3) arrays of start and end positions of D [m] in the lab frame;
`cleared_moves` gives a (K,) bool array, true where a move is proven feasible. Each of its three
tests is vectorised over all moves and sound (it clears no move that the per-move check
`mss.path_check.move_problems` finds infeasible), none is exact: a move it does not clear goes
to the per-move check, so the verdict and the problems reported are the per-move check's.

- Sweeps. A move is cut into pieces no longer than 2 h (h = SWEEP_REACH). For a piece X1 -> X2
  with midpoint M, the triangle (P, X1, X2) a cable sweeps, grown by r_c, lies in the capsule
  P - M of radius r_c + h (the point at t along P -> X is within t |X - M| <= h of the point at
  t along P -> M); the platform's capsule X1 - X2 lies in the ball of radius r_p + h around M;
  the rod's parallelogram, grown by r_rod, in the capsule M - E_M of radius r_rod + h. So the
  MSS at M with every radius grown by h, a platform of radius max(r_p, r_c, r_rod) + h (it holds
  the capsules' ends at M) and a rod longer by r_rod + h (its end below E_M) contains everything
  the piece sweeps, apart from the balls of radius r_c + h around the pulleys, which are tested
  once (FCL). Where the exact point check (`mss.collision.collisions`, its fast path) finds that
  MSS free at the midpoints of every piece of a move, the move's sweeps touch nothing. D inside a
  mesh obstacle at an end lies in the grown platform, so that check fails too.
- Cable lengths: the per-move check's closed form, over all moves, LENGTH_GUARD inside the limits.
- Tensions: the per-move check's first sampling (`tension_samples`) of all moves at once; cleared
  where every sample's margin is >= 0 and the certified radii (`force_radii`) of every two
  neighbours cover the gap between them, as the per-move check requires before it refines.
"""

import numpy as np

from .collision import collisions, fcl_obstacle, has_coupling_rod, objects_collide
from .force_certificate import force_radii
from .kinematics import cables

SWEEP_REACH = 0.01  # [m] half the longest piece of a move in the sweep test (the MSS grown by it)
REACH_ROUNDING = 1e-9  # [m] added to the growth, for the rounding of the pieces' midpoints
LENGTH_GUARD = 1e-9  # [m] a cable length this close to a limit is left to the per-move check
TENSION_START_STEP = 0.02  # [m] first sampling of a move for the tension certificate


def move_lengths(starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """(K,) length [m] of each move (K, 3) -> (K, 3); the one formula both paths use."""
    axis = ends - starts
    return np.sqrt(axis[:, 0] * axis[:, 0] + axis[:, 1] * axis[:, 1] + axis[:, 2] * axis[:, 2])


def tension_samples(lengths: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The first sampling of moves of `lengths` (K,) [m]: (move index, s [m] along it), moves in
    order, s increasing, each move's first sample at 0 and last at its length."""
    counts = np.maximum(2, np.ceil(lengths / TENSION_START_STEP).astype(np.int64) + 1)
    move = np.repeat(np.arange(len(lengths)), counts)
    first = np.cumsum(counts) - counts
    index = np.arange(len(move)) - first[move]
    s = index * (lengths / (counts - 1))[move]
    s[first + counts - 1] = lengths
    return move, s


def cleared_moves(scene, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """(K,) bool: moves starts -> ends (K, 3) [m] proven feasible in `scene` (module docstring)."""
    mss = scene.mss
    lengths = move_lengths(starts, ends)
    cleared = _lengths_clear(mss, starts, ends)
    cleared &= _tensions_clear(mss, starts, ends, lengths)
    if cleared.any():
        keep = np.flatnonzero(cleared)
        cleared[keep] = _sweeps_clear(scene, starts[keep], ends[keep], lengths[keep])
    return cleared


def _lengths_clear(mss, starts, ends) -> np.ndarray:
    """Cable lengths within the limits along every move (shortest: to the segment, longest: an end)."""
    if mss.cable_length_limits is None:
        return np.ones(len(starts), dtype=bool)
    low, high = mss.cable_length_limits
    axis = ends - starts
    span = (axis * axis).sum(axis=1)
    clear = np.ones(len(starts), dtype=bool)
    for pulley in mss.pulley_positions:
        to_pulley = pulley - starts
        with np.errstate(invalid="ignore", divide="ignore"):
            s = np.where(span == 0, 0.0, np.clip((to_pulley * axis).sum(axis=1) / span, 0.0, 1.0))
        shortest = np.linalg.norm(to_pulley - s[:, None] * axis, axis=1)
        longest = np.maximum(np.linalg.norm(to_pulley, axis=1), np.linalg.norm(pulley - ends, axis=1))
        clear &= (shortest >= low + LENGTH_GUARD) & (longest <= high - LENGTH_GUARD)
    return clear


def _tensions_clear(mss, starts, ends, lengths) -> np.ndarray:
    """The tension certificate of the per-move check's first sampling holds on every move."""
    move, s = tension_samples(lengths)
    with np.errstate(invalid="ignore", divide="ignore"):
        directions = np.where(lengths[:, None] > 0, (ends - starts) / lengths[:, None], 0.0)
    radii = force_radii(mss, starts[move] + s[:, None] * directions[move], infeasible=False)
    clear = np.ones(len(starts), dtype=bool)
    clear[move[~(radii.margin >= 0)]] = False
    same = move[1:] == move[:-1]
    uncovered = same & (radii.feasible_radius[:-1] + radii.feasible_radius[1:] < np.diff(s))
    clear[move[1:][uncovered]] = False
    return clear


def _sweeps_clear(scene, starts, ends, lengths) -> np.ndarray:
    """Nothing the cables, platform or rod sweep along a move touches an obstacle (module docstring)."""
    mss = scene.mss
    if not len(scene.obstacles):
        return np.ones(len(starts), dtype=bool)
    grown = _grown_scene(scene, SWEEP_REACH + REACH_ROUNDING)
    if _pulley_balls_touch(scene, mss.cable_radius + SWEEP_REACH + REACH_ROUNDING):
        return np.zeros(len(starts), dtype=bool)
    pieces = np.maximum(1, np.ceil(lengths / (2 * SWEEP_REACH)).astype(np.int64))
    move = np.repeat(np.arange(len(starts)), pieces)
    first = np.cumsum(pieces) - pieces
    fraction = (np.arange(len(move)) - first[move] + 0.5) / pieces[move]
    midpoints = starts[move] + fraction[:, None] * (ends - starts)[move]
    clear = np.ones(len(starts), dtype=bool)
    lengths_at, _ = cables(mss.pulley_positions, midpoints)
    near_pulley = lengths_at.min(axis=1) <= 2 * (mss.cable_radius + SWEEP_REACH)  # the capsule argument needs |P - M| > h
    clear[move[near_pulley]] = False
    free = collisions(grown, midpoints).collision_free
    clear[move[~free]] = False
    return clear


def _grown_scene(scene, reach: float):
    """The scene with its MSS grown by `reach` [m] as the sweep test needs (module docstring)."""
    mss = scene.mss
    rod = mss.coupling_diameter / 2 if has_coupling_rod(mss) else 0.0
    update = {
        "cable_diameter": 2 * (mss.cable_radius + reach),
        "platform_diameter": 2 * (max(mss.platform_radius, mss.cable_radius, rod) + reach),
    }
    if has_coupling_rod(mss):
        update |= {"coupling_diameter": 2 * (rod + reach), "coupling_offset": mss.coupling_offset + rod + reach}
    return scene.model_copy(update={"mss": mss.model_copy(update=update)})


def _pulley_balls_touch(scene, radius: float) -> bool:
    """Some ball of `radius` [m] around a pulley touches an obstacle (FCL)."""
    import fcl

    balls = [fcl.CollisionObject(fcl.Sphere(radius), fcl.Transform(p)) for p in scene.mss.pulley_positions]
    return any(objects_collide(ball, fcl_obstacle(obstacle)) for obstacle in scene.obstacles for ball in balls)
