"""The torch spectral residual map matches the env's OpenCV map: within two uint8 levels at any pixel
(float32 FFTs against OpenCV's float64), a tenth of a level on average, one level on rendered frames."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from dcct.data.saliency_torch import spectral_residual
from dcct.envs.saliency import make_saliency, to_uint8_map


def opencv_maps(frames: np.ndarray) -> np.ndarray:
    """The env's saliency view of each (3, H, W) uint8 frame, as floats in [0, 1]."""
    saliency = make_saliency("spectral_residual")
    return np.stack([to_uint8_map(saliency(np.ascontiguousarray(f.transpose(1, 2, 0)))) for f in frames]) / 255.0


def scenes(size: int, count: int = 6) -> np.ndarray:
    """Frames with a few flat-coloured rectangles on a gradient, like a rendered table and objects."""
    rng = np.random.default_rng(size)
    frames = np.empty((count, 3, size, size), np.uint8)
    ramp = np.linspace(40, 200, size)[None, :, None]
    for i in range(count):
        frame = np.repeat(ramp, size, axis=0) * rng.uniform(0.5, 1.0, 3)
        for _ in range(4):
            top, left = rng.integers(0, size - 8, 2)
            h, w = rng.integers(3, size // 3, 2)
            frame[top : top + h, left : left + w] = rng.uniform(0, 255, 3)
        frames[i] = frame.clip(0, 255).astype(np.uint8).transpose(2, 0, 1)
    return frames


@pytest.mark.parametrize("size", [64, 100])
def test_the_map_matches_opencv_within_two_levels(size):
    frames = scenes(size)
    mine = spectral_residual(torch.from_numpy(frames)).numpy()
    theirs = opencv_maps(frames)
    assert mine.shape == theirs.shape == (len(frames), 1, size, size)
    assert np.abs(mine - theirs).max() <= 2 / 255 + 1e-6
    assert np.abs(mine - theirs).mean() < 0.1 / 255


@pytest.mark.slow
def test_a_rendered_frame_matches_the_env_view():
    from dcct.envs import make_env

    env = make_env("reach", views=("eye_to_hand", "saliency"), image_size=64)
    obs, _ = env.reset(seed=3)
    env.close()
    mine = spectral_residual(torch.from_numpy(obs["eye_to_hand"][None]))[0]
    assert np.abs(mine.numpy() - obs["saliency"] / 255.0).max() <= 1 / 255 + 1e-6


def test_float_frames_are_read_at_their_uint8_levels_and_a_flat_frame_has_no_saliency():
    frames = torch.from_numpy(scenes(64, 2))
    torch.testing.assert_close(spectral_residual(frames.float() / 255), spectral_residual(frames))
    assert spectral_residual(torch.full((1, 3, 64, 64), 0.4)).abs().max() == 0
