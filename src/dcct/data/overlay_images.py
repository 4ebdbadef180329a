"""The natural photographs that random overlay blends into training frames (SVEA's `overlay`).

SVEA overlays Places365 photographs. Nothing may be downloaded at run time, so dcct uses the
photographs that scikit-image ships inside its wheel: scenes, people, animals, objects, micrographs,
an astronomical field and natural surfaces. None of them comes from what evaluation perturbs with
(`dcct.envs.perturb`: geom colours, lights, camera poses, primitive distractors, and checker,
stripe and value-noise textures), and the blend is a whole-frame mix, not a scene edit. The
synthetic images scikit-image also ships (checkerboards, a colour wheel, logos, text, binary
masks) are left out: a checkerboard is one of the evaluation's textures.
"""

from __future__ import annotations

from collections.abc import Callable

import cv2
import numpy as np
import torch
from torch import Tensor

from dcct.errors import DcctError

#: scikit-image's shipped photographs, by loader name.
PHOTOGRAPHS = (
    "astronaut",
    "chelsea",
    "coffee",
    "hubble_deep_field",
    "immunohistochemistry",
    "retina",
    "rocket",
    "stereo_motorcycle",
    "brick",
    "grass",
    "gravel",
    "camera",
    "coins",
    "moon",
)

#: Each photograph is kept at this multiple of the frame size, so that a frame-sized window of it
#: shows part of the scene at a random place (the bank then holds (size + 1)^2 windows per photo).
BANK_SCALE = 2


def _load(name: str) -> np.ndarray:
    try:
        import skimage.data
    except ImportError:
        raise DcctError("random overlay needs scikit-image's photographs; pip install scikit-image") from None
    loader: Callable[[], object] = getattr(skimage.data, name)
    image = loader()
    if isinstance(image, tuple):  # stereo_motorcycle: (left, right, disparity)
        image = image[0]
    array = np.asarray(image)
    if array.ndim == 2:
        array = np.repeat(array[:, :, None], 3, axis=2)
    return np.ascontiguousarray(array[:, :, :3], dtype=np.uint8)


def _square(image: np.ndarray, side: int) -> np.ndarray:
    """The largest centred square of `image`, resized to side x side (area filter, as a camera would)."""
    h, w = image.shape[:2]
    s = min(h, w)
    top, left = (h - s) // 2, (w - s) // 2
    return cv2.resize(image[top : top + s, left : left + s], (side, side), interpolation=cv2.INTER_AREA)


def photograph_bank(frame_size: int, device: torch.device | str = "cpu") -> Tensor:
    """Every photograph as a uint8 (N, 3, S, S) tensor on `device`, S = BANK_SCALE * frame_size."""
    side = BANK_SCALE * frame_size
    squares = [_square(_load(name), side) for name in PHOTOGRAPHS]
    return torch.from_numpy(np.stack(squares)).permute(0, 3, 1, 2).contiguous().to(device)
