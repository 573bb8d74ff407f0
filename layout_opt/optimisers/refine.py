"""Gradient-based local refinement of the pulley positions (casadi + IPOPT), obstacles held.

The exact feasible volume is a count of grid points: piecewise constant in the pulley
coordinates, so it has no gradient. IPOPT climbs a smooth surrogate instead:

    S(P) = sum_k w_k * sigmoid(m_k(P) / TAU)

over the grid points k that are collision-free and reachable in the layout refined from (the
weights w_k, held fixed), where m_k is a smooth lower bound of the tension margin at point k: the
tensions of the *central* distribution f = A^+ b + (I - A^+ A) f_mid 1 (the solution of A f = b
closest to mid-range tensions), their distance to the nearer limit, and a soft minimum over the
cables. Each generation starts IPOPT from the best layout so far, once per trust radius (a ladder
of step sizes, so the proposals differ even when the surrogate's optimum is far away); the
proposals are then evaluated exactly, which also corrects for the cables' collisions, which the
surrogate holds fixed. No randomness: proposals depend on the journal only.
"""

import casadi as ca
import numpy as np

from mss import evaluate_scene

from ..errors import SearchSpaceError
from .base import Optimiser, Told

TRUST_RADII = (0.05, 0.1, 0.2, 0.4)  # unit-cube half widths of the boxes IPOPT may move in
GENERATION_SIZE = len(TRUST_RADII)
TAU = 10.0  # N, width of the sigmoid that counts a point as force-feasible
SOFTMIN_TAU = 5.0  # N, smoothing of the minimum over cables
MAX_POINTS = 4000  # surrogate points (a deterministic subsample of the weighted grid points)
IPOPT_OPTIONS = {
    "ipopt.print_level": 0,
    "print_time": False,
    "ipopt.max_iter": 60,
    "ipopt.tol": 1e-6,
    "ipopt.hessian_approximation": "limited-memory",
    "ipopt.sb": "yes",
}


def _smooth_margin(pulleys, point, f_min: float, f_max: float, f_z: float):
    """casadi expression of the smooth margin lower bound at one point."""
    m = pulleys.shape[0]
    columns = []
    for i in range(m):
        vector = pulleys[i, :].T - point
        columns.append(vector / ca.sqrt(ca.sumsqr(vector)))
    structure = ca.horzcat(*columns)
    pseudo_inverse = structure.T @ ca.inv(structure @ structure.T)
    middle = (f_min + f_max) / 2 * ca.DM.ones(m)
    tensions = pseudo_inverse @ ca.DM([0.0, 0.0, f_z]) + middle - pseudo_inverse @ (structure @ middle)
    slack = ca.vertcat(tensions - f_min, f_max - tensions)
    return -SOFTMIN_TAU * ca.log(ca.sum1(ca.exp(-slack / SOFTMIN_TAU)))


class Refine(Optimiser):
    name = "refine"
    generation_size = GENERATION_SIZE

    def __init__(self, space, seed: int, budget: int, constraints=None):
        super().__init__(space, seed, budget)
        self.moving = [k for k, axis in enumerate(space.axes) if axis.group == "pulleys"]
        if not self.moving:
            raise SearchSpaceError("optimiser refine moves pulleys only: give at least one range under search.pulleys")

    def propose(self, generation: int, history: list[Told]) -> list[np.ndarray]:
        ok = [c for c in history if c.status == "ok"]
        best = min(ok, key=lambda c: (c.score, c.id)).values if ok else self.space.baseline
        start = np.clip(best, self.space.low, self.space.high)
        surrogate = self._surrogate(self.space.layout(start))
        unit = self.space.to_unit(start)[self.moving]
        proposals = []
        for radius in TRUST_RADII:
            solution = surrogate(x0=unit, lbx=np.maximum(unit - radius, 0.0), ubx=np.minimum(unit + radius, 1.0))
            values = np.array(start, float)
            values[self.moving] = self.space.from_unit(self._embed(np.array(solution["x"]).ravel()))[self.moving]
            proposals.append(np.clip(values, self.space.low, self.space.high))  # IPOPT relaxes its bounds by ~1e-8
        return proposals

    def _embed(self, moving_unit: np.ndarray) -> np.ndarray:
        unit = np.zeros(len(self.space.axes))
        unit[self.moving] = moving_unit
        return unit

    def _surrogate(self, layout):
        """An IPOPT solver maximising S over the moving pulley coordinates in the unit cube."""
        maps = evaluate_scene(layout)
        weighted = maps.points[maps.collision_free & maps.kinematic_ok]
        if len(weighted) > MAX_POINTS:
            weighted = weighted[np.linspace(0, len(weighted) - 1, MAX_POINTS).astype(int)]
        mss = layout.mss
        names = [p.name for p in mss.pulleys]
        x = ca.MX.sym("x", len(self.moving))
        low, high = self.space.low[self.moving], self.space.high[self.moving]
        rows = []
        for i, name in enumerate(names):
            row = []
            for c, axis_name in enumerate("xyz"):
                k = next((j for j, axis in enumerate(self.space.axes) if axis.group == "pulleys" and axis.target == name and axis.axis == axis_name), None)
                if k is None:
                    row.append(ca.DM(mss.pulley_positions[i, c]))
                else:
                    slot = self.moving.index(k)
                    row.append(low[slot] + x[slot] * (high[slot] - low[slot]))
            rows.append(ca.horzcat(*row))
        pulleys = ca.vertcat(*rows)
        point = ca.MX.sym("d", 3)
        f_min, f_max = mss.tension_limits
        pulley_symbol = ca.MX.sym("P", len(names), 3)
        margins = [_smooth_margin(pulley_symbol, point, f_min, f_max, f_z) for f_z in set(mss.suspension_force_range)]
        margin = ca.mmin(ca.vertcat(*margins)) if len(margins) > 1 else margins[0]
        per_point = ca.Function("margin", [pulley_symbol, point], [margin]).map(len(weighted))
        counted = 1 / (1 + ca.exp(-per_point(pulleys, ca.DM(weighted.T)) / TAU))
        objective = -ca.sum2(counted) / len(weighted)
        return ca.nlpsol("refine", "ipopt", {"x": x, "f": objective}, IPOPT_OPTIONS)
