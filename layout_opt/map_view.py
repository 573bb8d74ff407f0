"""What the review pictures show of one evaluation, compactly: a worker returns it with its
assessment, so the recording draws the maps of the very evaluation the objective used.

Bits for the masks (also per obstacle, for a condition drawn per obstacle) and small integers for
the causes at the failing points only: a few kB per candidate on the bundled lab, against the full
`FeasibilityMaps` (floats per point and stage).
"""

from dataclasses import dataclass

import numpy as np

from mss import WorkspaceGrid, reported


@dataclass(frozen=True)
class MapView:
    grid: WorkspaceGrid
    obstacle_names: tuple[str, ...]
    feasible_bits: np.ndarray  # np.packbits of the feasible mask (N,)
    failing_bits: dict  # reported condition name -> np.packbits of its failing mask
    causes: dict  # reported condition name -> its attribution at the failing points (int16), or None
    obstacle_bits: dict  # reported condition name -> np.packbits of its failing mask per obstacle (tuple), or None

    @classmethod
    def of(cls, maps) -> "MapView":
        """The view of `mss.evaluate.FeasibilityMaps` `maps`."""
        failing_bits, causes, obstacle_bits = {}, {}, {}
        for condition in reported():
            result = maps.results[condition.name]
            failing = ~maps.ok(condition.name)
            failing_bits[condition.name] = np.packbits(failing)
            attribution = condition.attribution(result)
            causes[condition.name] = None if attribution is None else attribution[failing].astype(np.int16)
            per_obstacle = condition.per_obstacle(result)
            obstacle_bits[condition.name] = None if per_obstacle is None else tuple(np.packbits(column) for column in per_obstacle.T)
        return cls(maps.grid, tuple(maps.obstacle_names), np.packbits(maps.feasible), failing_bits, causes, obstacle_bits)

    def _unpack(self, bits: np.ndarray) -> np.ndarray:
        return np.unpackbits(bits, count=self.grid.count).astype(bool)

    @property
    def points(self) -> np.ndarray:
        return self.grid.points

    @property
    def feasible(self) -> np.ndarray:
        return self._unpack(self.feasible_bits)

    def failing(self, name: str) -> np.ndarray:
        """(N,) bool: where condition `name` fails (its map)."""
        return self._unpack(self.failing_bits[name])

    def failing_by_obstacle(self, name: str) -> dict[str, np.ndarray] | None:
        """Obstacle name -> (N,) bool: where that obstacle makes condition `name` fail, or None
        (a condition not drawn per obstacle)."""
        bits = self.obstacle_bits[name]
        return None if bits is None else {o: self._unpack(b) for o, b in zip(self.obstacle_names, bits)}

    def attribution(self, name: str) -> np.ndarray | None:
        """(N,) int: what causes condition `name` to fail at each point (-1 where it holds), or None."""
        causes = self.causes[name]
        if causes is None:
            return None
        full = np.full(self.grid.count, -1, np.int16)
        full[self.failing(name)] = causes
        return full

    @property
    def volumes(self) -> dict[str, float]:
        """[m^3] of each reported condition's infeasible set (as `FeasibilityMaps.volumes`)."""
        return {c.set_name: self.grid.volume(self.failing(c.name)) for c in reported()}
