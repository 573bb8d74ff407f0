"""Inverse kinematics of the MSS over arrays of positions: E -> D, cable lengths and directions.

Data form: points (N, 3) in the lab frame [m], pulleys (m, 3); per-cable results are (N, m) or
(N, m, 3), cable index last but one. The paper's "MSS helper": closed form, no iteration.
"""

from typing import NamedTuple

import numpy as np

ON_PULLEY_TOLERANCE = 1e-9  # m: a cable shorter than this has no direction


class CableGeometry(NamedTuple):
    """Straight cables from D to each pulley, with the URDF joint values that realise them."""

    lengths: np.ndarray  # (N, m) [m], |P_i - D|
    directions: np.ndarray  # (N, m, 3) unit u_i = (P_i - D) / l_i, NaN where D is on the pulley
    azimuth: np.ndarray  # (N, m) [rad], angle of u_i in the horizontal plane, from +x towards +y
    inclination: np.ndarray  # (N, m) [rad], elevation of u_i above the horizontal plane


def platform_from_coupling(coupling_points, coupling_offset: float) -> np.ndarray:
    """D positions (N, 3) of coupling points E: D = E + [0, 0, offset]."""
    return np.asarray(coupling_points, dtype=float) + np.array([0.0, 0.0, coupling_offset])


def coupling_from_platform(platform_points, coupling_offset: float) -> np.ndarray:
    """E positions (N, 3) of platform points D."""
    return np.asarray(platform_points, dtype=float) - np.array([0.0, 0.0, coupling_offset])


class Cables(NamedTuple):
    """Straight cables from D to each pulley: what the feasibility checks need."""

    lengths: np.ndarray  # (N, m) [m], |P_i - D|
    directions: np.ndarray  # (N, m, 3) unit u_i = (P_i - D) / l_i, NaN where D is on the pulley


def cables(pulleys, points) -> Cables:
    """Cable lengths and unit directions for every point D (N, 3), without the joint angles.

    Computed cable-major, (3, m, N) underneath: `directions` is a transposed view of that
    block, so `directions.transpose(2, 1, 0)` (what `mss.tension` reads) is contiguous.
    """
    pulleys = np.asarray(pulleys, dtype=float)
    points = np.atleast_2d(np.asarray(points, dtype=float))
    columns = np.ascontiguousarray(points.T)  # (3, N)
    vectors = pulleys.T[:, :, None] - columns[:, None, :]  # (3, m, N)
    lengths = np.sqrt(vectors[0] * vectors[0] + vectors[1] * vectors[1] + vectors[2] * vectors[2])
    with np.errstate(invalid="ignore", divide="ignore"):
        np.divide(vectors, lengths, out=vectors)
    vectors[:, lengths < ON_PULLEY_TOLERANCE] = np.nan
    return Cables(lengths.T, vectors.transpose(2, 1, 0))


def cable_geometry(pulleys, points) -> CableGeometry:
    """Cable lengths, unit directions and joint angles for every point D (N, 3)."""
    pulleys = np.asarray(pulleys, dtype=float)
    points = np.atleast_2d(np.asarray(points, dtype=float))
    lengths, directions = cables(pulleys, points)
    vectors = pulleys[None, :, :] - points[:, None, :]
    azimuth = np.arctan2(vectors[..., 1], vectors[..., 0])
    inclination = np.arctan2(vectors[..., 2], np.hypot(vectors[..., 0], vectors[..., 1]))
    return CableGeometry(lengths, directions, azimuth, inclination)


def kinematic_ok(lengths, cable_length_limits=None) -> np.ndarray:
    """(N,) mask: every cable has a direction and, if limits are given, a length inside them."""
    ok = (lengths >= ON_PULLEY_TOLERANCE).all(axis=1)
    if cable_length_limits is not None:
        low, high = cable_length_limits
        ok &= ((lengths >= low) & (lengths <= high)).all(axis=1)
    return ok
