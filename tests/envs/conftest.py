"""Helpers for env tests: project world points into a named camera's image."""

from __future__ import annotations

import numpy as np
import pytest

from dcct.envs.mujoco_import import mujoco


def project(env, camera: str, point: np.ndarray) -> tuple[float, float]:
    """World point -> (column, row) pixel coordinates in `camera` at the env's image size."""
    model, data = env.mujoco_model, env.mujoco_data
    cam = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
    rel = np.asarray(point) - data.cam_xpos[cam]
    local = data.cam_xmat[cam].reshape(3, 3).T @ rel  # camera looks along -z, y up
    size = env.image_size
    focal = 0.5 * size / np.tan(np.deg2rad(model.cam_fovy[cam]) / 2)
    return size / 2 + focal * local[0] / -local[2], size / 2 - focal * local[1] / -local[2]


@pytest.fixture(scope="session")
def project_point():
    return project
