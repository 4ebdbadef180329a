"""Turn an observation dict into a picture a person can check (PNG, video frames)."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from dcct.views import ALL_VIEWS


def view_to_rgb(image: np.ndarray) -> np.ndarray:
    """CHW uint8 (C = 1 or 3) -> HWC uint8 RGB."""
    hwc = np.asarray(image).transpose(1, 2, 0)
    return np.repeat(hwc, 3, axis=2) if hwc.shape[2] == 1 else hwc


def views_side_by_side(obs: Mapping[str, np.ndarray], gap: int = 2) -> np.ndarray:
    """All views of one observation, in canonical order, left to right, on a white background."""
    tiles = [view_to_rgb(obs[v]) for v in ALL_VIEWS if v in obs]
    h = max(t.shape[0] for t in tiles)
    spacer = np.full((h, gap, 3), 255, np.uint8)
    row: list[np.ndarray] = []
    for i, tile in enumerate(tiles):
        if i:
            row.append(spacer)
        row.append(tile)
    return np.concatenate(row, axis=1)
