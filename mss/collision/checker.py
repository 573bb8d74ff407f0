"""One obstacle against the parts of the MSS for a `PointSet`: the fast path's shared steps.

Everything runs in the obstacle's body frame (points and pulleys moved by the inverse pose), so
per-mesh structures are built once per mesh and reused for every pose. A point known to collide
with some part is not tested again for higher parts. No Python loop over points, except over the
few "undecided" points, which get exactly the FCL query the reference makes.
"""

import numpy as np

from ..geometry import segment_box_interval
from .culling import PointSet
from .fcl_queries import fcl_obstacle, part_collides
from .parts import Part

PAD = 1e-5  # [m] band around an analytic verdict that is left to FCL
SHELL_PAD = 1e-4  # [m] growth of the mesh shell beyond the part radius (embree is float32)
NO_PART = np.iinfo(np.int64).max


class ObstacleChecker:
    """One obstacle against the parts of the MSS, for a `PointSet`.

    The obstacle's shape gives the body-frame bounding box (`centre`, `half` (3,) [m]);
    subclasses implement
    `segment_verdicts(part_of, start, axis, radius)` for the segment parts (cables, rod) and
    `platform_verdicts(start)`, each giving (certain hit, undecided) masks for body-frame D and
    the vectors to the far ends (columns (3, K)) of the candidates that survive the culling. All
    segment parts of an obstacle go through one pass (numpy's per-call cost is paid once, not
    per part); the undecided go to FCL in part order, only where no lower part is already known
    to collide. `prepare` may settle points before the parts and limit the parts to check.
    """

    centre: np.ndarray
    half: np.ndarray

    def __init__(self, obstacle, mss):
        self.obstacle = obstacle
        self.shape = obstacle.shape
        self.centre, self.half = self.shape.centre, self.shape.half
        self.mss = mss
        self._fcl_object = None
        transform = obstacle.transform
        self.rotation, self.translation = transform[:3, :3], transform[:3, 3]
        self.rod_body = -self.rotation.T @ np.array([0.0, 0.0, mss.coupling_offset])  # E - D, body frame
        self.pulleys_body = self.to_body(mss.pulley_positions.T)  # (3, m)

    def to_body(self, columns) -> np.ndarray:
        """Lab-frame columns (3, K) in the body frame."""
        return self.rotation.T @ (columns - self.translation[:, None])

    def fcl_decide(self, part: Part, rows: np.ndarray) -> np.ndarray:
        """(K,) bool by the reference's per-pair FCL query; `rows` (K, 3) lab-frame D."""
        if self._fcl_object is None:
            self._fcl_object = fcl_obstacle(self.obstacle)
        return np.array([part_collides(part, self.mss, point, self._fcl_object) for point in rows], dtype=bool)

    def prepare(self, points: PointSet, result: np.ndarray, centres: np.ndarray) -> int:
        """Settle what can be settled before the parts; return how many parts to check."""
        return len(points.parts)

    def column(self, points: PointSet) -> np.ndarray:
        n = len(points.rows)
        result = np.full(n, -1, dtype=np.int64)
        if n == 0:
            return result
        centres = self.to_body(points.blocks.centres) - self.centre[:, None]  # block centres, box frame
        limit = self.prepare(points, result, centres)
        parts = points.parts[:limit]
        lowest = np.full(n, NO_PART, dtype=np.int64)  # the lowest part known to collide
        lowest[result >= 0] = result[result >= 0]
        undecided = []  # (part, point indices) for FCL
        segments = [part for part in parts if part.kind != "platform"]
        if segments:
            point, part_of, start, axis, radius = self._segment_candidates(points, segments, centres, lowest)
            if len(point):
                hit, open_ = self.segment_verdicts(part_of, start, axis, radius)
                for part in sorted(segments, key=lambda p: -p.index):  # lowest part written last
                    mine = part_of == part.index
                    lowest[point[hit & mine]] = np.minimum(lowest[point[hit & mine]], part.index)
                    undecided.append((part, point[open_ & mine]))
        platform = [part for part in parts if part.kind == "platform"]
        if platform:
            part = platform[0]
            mask = (np.abs(centres) <= self.half[:, None] + (part.radius + SHELL_PAD + points.blocks.radii)[None, :]).all(axis=0)
            point = points.blocks.points(mask)
            point = point[lowest[point] > part.index]
            if len(point):
                hit, open_ = self.platform_verdicts(self.to_body(np.take(points.columns, point, axis=1)), part.radius)
                lowest[point[hit]] = part.index
                undecided.append((part, point[open_]))
        for part, point in sorted(undecided, key=lambda entry: entry[0].index):
            point = point[lowest[point] > part.index]
            if len(point):
                hit = self.fcl_decide(part, points.rows[point])
                lowest[point[hit]] = part.index
        if limit < len(points.parts):
            lowest = np.minimum(lowest, limit)  # cable `limit` has its pulley inside the obstacle
        return np.where(lowest == NO_PART, -1, lowest)

    def _segment_candidates(self, points, segments, centres, lowest):
        """The (point, part) pairs whose segment part may come within reach of the box.

        Returns point indices (K,), part indices (K,), body-frame D (3, K), the vectors to the
        far ends (3, K) and the part radii (K,) [m].
        """
        radii = points.blocks.radii
        cables = [part for part in segments if part.kind == "cable"]
        chosen, labels = [], []
        if cables:
            index = np.array([part.index for part in cables])
            pulleys = (self.pulleys_body[:, index] - self.centre[:, None])[:, :, None]  # (3, c, 1)
            reach = self.half[:, None, None] + (cables[0].radius + SHELL_PAD + radii)[None, None, :]
            s0, s1 = segment_box_interval(pulleys, centres[:, None, :] - pulleys, reach)
            for part, mask in zip(cables, s0 <= s1):
                chosen.append(points.blocks.points(mask))
                labels.append(part.index)
        for part in segments:
            if part.kind == "rod":
                reach = self.half[:, None] + (part.radius + SHELL_PAD + radii)[None, :]
                s0, s1 = segment_box_interval(centres, self.rod_body[:, None], reach)
                chosen.append(points.blocks.points(s0 <= s1))
                labels.append(part.index)
        part_of = np.concatenate([np.full(len(c), label, dtype=np.int64) for c, label in zip(chosen, labels)])
        point = np.concatenate(chosen)
        keep = lowest[point] > part_of
        point, part_of = point[keep], part_of[keep]
        start = self.to_body(np.take(points.columns, point, axis=1))
        m = len(self.mss.pulleys)
        far = np.take(np.concatenate([self.pulleys_body, np.zeros((3, len(points.parts) - m))], axis=1), part_of, axis=1)
        is_rod = part_of > m
        far[:, is_rod] = start[:, is_rod] + self.rod_body[:, None]
        radius = np.array([part.radius for part in points.parts])[part_of]
        return point, part_of, start, far - start, radius
