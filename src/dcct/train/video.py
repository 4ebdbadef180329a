"""Evaluation videos: every view of each observation side by side, as an H.264 MP4."""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from dcct.envs.pictures import views_side_by_side
from dcct.errors import DcctError
from dcct.files import replacing, writing


def compose_frame(obs: Mapping[str, np.ndarray], scale: int = 2) -> np.ndarray:
    """One observation's views side by side, upscaled `scale` times (nearest), as HWC uint8 RGB.

    The result is padded with white to even height and width, which H.264 in yuv420p needs.
    """
    picture = views_side_by_side(obs)
    if picture.dtype != np.uint8:
        raise DcctError(f"video frames must be uint8 images, got {picture.dtype}; pass the env's observations")
    picture = np.repeat(np.repeat(picture, scale, axis=0), scale, axis=1)
    h, w = picture.shape[:2]
    return np.pad(picture, ((0, h % 2), (0, w % 2), (0, 0)), constant_values=255)


def write_episode_video(
    path: str | os.PathLike[str],
    frames: Sequence[Mapping[str, np.ndarray]],
    fps: int = 25,
    scale: int = 2,
) -> Path:
    """Write one episode's observations (view -> uint8 CHW) as an MP4 at `path`; return the path.

    Views are laid out in canonical order with `views_side_by_side`. The file is written under a
    temporary name and renamed, so `path` never holds a half video.
    """
    import imageio.v2 as imageio  # imageio-ffmpeg (bundled ffmpeg) does the encoding

    path = Path(path)
    if path.suffix.lower() != ".mp4":
        raise DcctError(f"video {path}: the name must end in .mp4")
    if not frames:
        raise DcctError(f"video {path}: no frames given; pass the episode's observations")
    if not (isinstance(scale, int) and scale >= 1):
        raise DcctError(f"video {path}: scale must be a whole number >= 1, got {scale!r}")
    if not (isinstance(fps, int) and fps >= 1):
        raise DcctError(f"video {path}: fps must be a whole number >= 1, got {fps!r}")
    pictures = [compose_frame(obs, scale) for obs in frames]
    if any(p.shape != pictures[0].shape for p in pictures):
        raise DcctError(f"video {path}: frames differ in views or size; pass observations of one episode")

    with writing(path, "video"):
        path.parent.mkdir(parents=True, exist_ok=True)
    # ffmpeg picks the container from the extension, so the temporary name keeps ".mp4".
    with replacing(path, f".tmp{path.suffix}") as tmp:
        # macro_block_size=1: imageio would otherwise resize frames to multiples of 16.
        writer = imageio.get_writer(
            tmp,
            format="FFMPEG",
            fps=fps,
            codec="libx264",
            quality=8,
            pixelformat="yuv420p",
            macro_block_size=1,
        )
        try:
            for picture in pictures:
                writer.append_data(picture)
        finally:
            writer.close()
    return path
