"""Rigid transforms of the lab frame B (URDF roll-pitch-yaw, 4x4 poses) and column-point helpers.

Angles are radians, lengths metres. `R = Rz(yaw) Ry(pitch) Rx(roll)` as in URDF.
"""

import numpy as np


def rpy_to_matrix(rpy) -> np.ndarray:
    """Rotation matrix (3, 3) of URDF fixed-axis roll, pitch, yaw in [rad]."""
    roll, pitch, yaw = rpy
    cr, sr = np.cos(roll), np.sin(roll)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def matrix_to_rpy(rotation) -> np.ndarray:
    """URDF roll, pitch, yaw [rad] of a rotation matrix (inverse of `rpy_to_matrix`)."""
    r = np.asarray(rotation, dtype=float)
    pitch = np.arcsin(np.clip(-r[2, 0], -1.0, 1.0))
    if abs(r[2, 0]) < 1.0 - 1e-12:
        roll = np.arctan2(r[2, 1], r[2, 2])
        yaw = np.arctan2(r[1, 0], r[0, 0])
    else:  # gimbal lock: only roll - yaw (or roll + yaw) is defined; put it all in yaw
        roll = 0.0
        yaw = np.arctan2(-r[0, 1], r[1, 1])
    return np.array([roll, pitch, yaw])


def pose_matrix(xyz, rpy) -> np.ndarray:
    """Homogeneous transform (4, 4) taking a body frame to the lab frame."""
    transform = np.eye(4)
    transform[:3, :3] = rpy_to_matrix(rpy)
    transform[:3, 3] = xyz
    return transform


def transform_points(transform, points) -> np.ndarray:
    """Apply a (4, 4) transform to points (N, 3)."""
    points = np.asarray(points, dtype=float)
    return points @ transform[:3, :3].T + transform[:3, 3]


# Points as columns (3, K): numpy is ~10x faster on them than on (K, 3) rows, whose length-3
# inner loops dominate at grid sizes (the collision fast path and the shapes' distances).


def norm_columns(columns) -> np.ndarray:
    """Euclidean norm of each column of (3, ...) [m]."""
    return np.sqrt(dot_columns(columns, columns))


def dot_columns(first, second) -> np.ndarray:
    """Dot product of matching columns of two (3, ...) arrays."""
    return first[0] * second[0] + first[1] * second[1] + first[2] * second[2]


def segment_box_interval(start, axis, half):
    """[s0, s1] within [0, 1] where start + s axis (columns) lies in |x| <= half (s0 > s1: never).

    `half` is (3,) or broadcasts against the columns. A segment lying exactly on a face plane of
    the box counts as missing it; the callers grow the box beyond anything that matters.
    An axis component of 0 gives +-inf (or NaN, ignored by fmax/fmin) for its slab.
    """
    half = np.asarray(half, dtype=float)
    if half.ndim == 1:
        half = half.reshape((3,) + (1,) * (np.ndim(start) - 1))
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        inverse = 1.0 / axis
        t1 = (-half - start) * inverse
        t2 = (half - start) * inverse
    s0 = np.fmax(np.fmax.reduce(np.fmin(t1, t2), axis=0), 0.0)
    s1 = np.fmin(np.fmin.reduce(np.fmax(t1, t2), axis=0), 1.0)
    return s0, s1
