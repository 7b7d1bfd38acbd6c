"""Rigid transforms as (4, 4) homogeneous matrices (body → scene)."""

from __future__ import annotations

import numpy as np


def translation(offset_mm) -> np.ndarray:
    """Pose that translates by ``offset_mm`` ((3,) float, mm)."""
    T = np.eye(4)
    T[:3, 3] = np.asarray(offset_mm, dtype=float)
    return T


def rotation_matrix(axis, angle_rad: float, *, about_mm=None) -> np.ndarray:
    """Pose rotating by ``angle_rad`` (rad) about ``axis`` ((3,) float) through ``about_mm``."""
    axis = np.asarray(axis, dtype=float)
    axis = axis / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    R = np.eye(3) + np.sin(angle_rad) * K + (1 - np.cos(angle_rad)) * (K @ K)
    T = np.eye(4)
    T[:3, :3] = R
    if about_mm is not None:
        c = np.asarray(about_mm, dtype=float)
        T[:3, 3] = c - R @ c
    return T


def transform_points(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply pose ``T`` (4, 4) to points ((n, 3) float, mm)."""
    return points @ T[:3, :3].T + T[:3, 3]


def transform_vectors(T: np.ndarray, vectors: np.ndarray) -> np.ndarray:
    """Rotate direction vectors ((n, 3) float) by the rotation part of ``T``."""
    return vectors @ T[:3, :3].T


def invert(T: np.ndarray) -> np.ndarray:
    """Inverse of a rigid transform."""
    R = T[:3, :3]
    Ti = np.eye(4)
    Ti[:3, :3] = R.T
    Ti[:3, 3] = -R.T @ T[:3, 3]
    return Ti


def random_rigid(seed: int) -> np.ndarray:
    """A random rigid transform (uniform rotation, translation within ±100 mm), for tests."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(seed)
    T = np.eye(4)
    T[:3, :3] = Rotation.random(random_state=rng).as_matrix()
    T[:3, 3] = rng.uniform(-100, 100, 3)
    return T
