"""Rigid transforms of the lab frame B: URDF fixed-axis roll-pitch-yaw and 4x4 poses.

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
