"""Saliency maps of the eye-to-hand frame (see docs/decisions.md, "Saliency").

The paper does not say how its maps are made; dcct uses spectral residual saliency
(Hou & Zhang 2007). OpenCV contrib's implementation is used when ``cv2.saliency`` exists;
otherwise (e.g. a GPU machine with plain opencv-python-headless) a numpy port of the same
algorithm runs. Both return float32 in [0, 1], normalised per frame; the env stores the map as
1xHxW uint8.
"""

from __future__ import annotations

from collections.abc import Callable

import cv2
import numpy as np

from dcct.errors import DcctError

SaliencyFn = Callable[[np.ndarray], np.ndarray]
"""Maps an HxWx3 uint8 RGB frame to an HxW float32 map in [0, 1]."""

# OpenCV's StaticSaliencySpectralResidual works on a 64x64 grey image.
_SR_SIZE = 64


def _grey(rgb: np.ndarray) -> np.ndarray:
    # OpenCV assumes BGR; our frames are RGB, so convert explicitly.
    return cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)


def spectral_residual_numpy(rgb: np.ndarray) -> np.ndarray:
    """Spectral residual saliency, step for step as OpenCV contrib computes it."""
    grey = cv2.resize(_grey(rgb), (_SR_SIZE, _SR_SIZE), interpolation=cv2.INTER_LINEAR_EXACT)
    h, w = rgb.shape[:2]
    if grey.min() == grey.max():  # a flat frame has no spectral residual: nothing stands out
        return np.zeros((h, w), np.float32)
    spectrum = np.fft.fft2(grey.astype(np.float64))
    # Exactly-zero frequencies would give log(0) = -inf and NaNs further on; floor them at a tiny amplitude.
    log_amplitude = np.log(np.maximum(np.abs(spectrum), 1e-8))
    residual = log_amplitude - cv2.blur(log_amplitude, (3, 3))
    back = np.fft.ifft2(np.exp(residual) * np.exp(1j * np.angle(spectrum)))
    # OpenCV's inverse DFT is unscaled; the max-normalisation below removes the scale anyway.
    magnitude = cv2.GaussianBlur(np.abs(back), (5, 5), 8)
    magnitude = magnitude * magnitude
    peak = magnitude.max()
    magnitude = magnitude / peak if peak > 0 else magnitude
    return cv2.resize(magnitude.astype(np.float32), (w, h), interpolation=cv2.INTER_LINEAR)


def _opencv_static(factory_name: str) -> SaliencyFn:
    factory = getattr(cv2.saliency, factory_name)
    algorithm = factory.create() if hasattr(factory, "create") else factory()

    def compute(rgb: np.ndarray) -> np.ndarray:
        ok, raw = algorithm.computeSaliency(_grey(rgb))
        if not ok:
            raise RuntimeError(f"OpenCV {factory_name} failed on a frame of shape {rgb.shape}")
        sal: np.ndarray = raw.astype(np.float32)
        if sal.max() > 1.0:  # fine-grained returns 0..255
            sal = sal / 255.0
        return sal

    return compute


def _none(rgb: np.ndarray) -> np.ndarray:
    return np.zeros(rgb.shape[:2], np.float32)


def has_opencv_saliency() -> bool:
    return hasattr(cv2, "saliency")


SALIENCY_METHODS = ("spectral_residual", "fine_grained", "none")


def make_saliency(method: str = "spectral_residual") -> SaliencyFn:
    """Return the saliency function for a method name."""
    if method == "spectral_residual":
        if has_opencv_saliency():
            return _opencv_static("StaticSaliencySpectralResidual")
        return spectral_residual_numpy
    if method == "fine_grained":
        if not has_opencv_saliency():
            raise DcctError(
                "saliency method 'fine_grained' needs OpenCV contrib; "
                "pip install opencv-contrib-python-headless, or use --saliency spectral_residual"
            )
        return _opencv_static("StaticSaliencyFineGrained")
    if method == "none":
        return _none
    raise DcctError(f"unknown saliency method {method!r}; choose from " + ", ".join(SALIENCY_METHODS))


def to_uint8_map(sal: np.ndarray) -> np.ndarray:
    """float map in [0, 1] (HxW) -> 1xHxW uint8. A map with NaNs is a bug upstream, not a zero."""
    if not np.isfinite(sal).all():
        raise DcctError("the saliency map holds NaN or infinite values; the saliency function is broken on this frame")
    scaled: np.ndarray = np.clip(sal * 255.0 + 0.5, 0, 255).astype(np.uint8)
    return scaled[None]
