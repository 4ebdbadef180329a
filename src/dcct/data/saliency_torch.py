"""Spectral residual saliency (Hou & Zhang 2007) in torch: batched, on the images' device.

The env makes the saliency view with OpenCV on each rendered eye-to-hand frame
(`dcct.envs.saliency`). Strong augmentation changes that frame after rendering, so the map of the
augmented frame is made again here, step for step as OpenCV computes it: grey with OpenCV's
fixed-point weights, resized to 64x64, log amplitude minus its 3x3 mean, back through the
inverse FFT with the original phase, squared magnitude after a 5x5 Gaussian (sigma 8), max
normalised, resized back, and stored as uint8 levels. tests/data/test_saliency_torch.py checks it
against OpenCV's map: within one uint8 level on rendered Fetch frames, two on sharp synthetic ones
(float32 FFTs here, float64 in OpenCV).
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import Tensor

#: OpenCV's StaticSaliencySpectralResidual works on a 64x64 grey image.
SR_SIZE = 64
#: cv2.cvtColor RGB2GRAY's fixed-point weights (they sum to 2**14).
_GREY_WEIGHTS = (4899, 9617, 1868)


def _grey_levels(rgb: Tensor) -> Tensor:
    """(B, 3, H, W) uint8, or float in [0, 1] (taken at its nearest uint8 level) -> (B, 1, H, W) float
    grey levels 0..255, as cv2.cvtColor rounds them."""
    levels = rgb.to(torch.int32) if rgb.dtype == torch.uint8 else (rgb.clamp(0, 1) * 255).round().to(torch.int32)
    r, g, b = levels.unbind(1)
    grey = (r * _GREY_WEIGHTS[0] + g * _GREY_WEIGHTS[1] + b * _GREY_WEIGHTS[2] + (1 << 13)) >> 14
    return grey.unsqueeze(1).float()


def _filter(x: Tensor, kernel_1d: Tensor) -> Tensor:
    """Separable filter of (B, 1, H, W) with OpenCV's default border (reflect without the edge)."""
    pad = kernel_1d.numel() // 2
    x = F.pad(x, (pad, pad, pad, pad), mode="reflect")
    x = F.conv2d(x, kernel_1d.view(1, 1, 1, -1))
    return F.conv2d(x, kernel_1d.view(1, 1, -1, 1))


def _gaussian(size: int, sigma: float, device: torch.device) -> Tensor:
    x = torch.arange(size, device=device, dtype=torch.float32) - (size - 1) / 2
    weights = torch.exp(-(x**2) / (2 * sigma**2))
    return weights / weights.sum()


def _resize(x: Tensor, size: tuple[int, int]) -> Tensor:
    """Bilinear, pixel centres aligned as OpenCV's INTER_LINEAR, no antialiasing."""
    if tuple(x.shape[-2:]) == size:
        return x
    return F.interpolate(x, size=size, mode="bilinear", align_corners=False)


def spectral_residual(rgb: Tensor) -> Tensor:
    """Saliency maps of RGB frames (B, 3, H, W), uint8 or float in [0, 1] -> (B, 1, H, W) float in
    [0, 1], quantised to the uint8 levels the env stores. A flat frame maps to zeros."""
    h, w = rgb.shape[-2:]
    grey = _resize(_grey_levels(rgb), (SR_SIZE, SR_SIZE)).round()
    spectrum = torch.fft.fft2(grey)
    log_amplitude = torch.log(spectrum.abs().clamp(min=1e-8))
    box = torch.full((3,), 1.0 / 3.0, device=rgb.device)
    residual = log_amplitude - _filter(log_amplitude, box)
    back = torch.fft.ifft2(torch.polar(torch.exp(residual), spectrum.angle()))
    magnitude = _filter(back.abs(), _gaussian(5, 8.0, rgb.device)) ** 2
    peak = magnitude.amax(dim=(-2, -1), keepdim=True)
    flat = (grey.amax(dim=(-2, -1), keepdim=True) == grey.amin(dim=(-2, -1), keepdim=True)) | (peak <= 0)
    normalised = torch.where(flat, torch.zeros_like(magnitude), magnitude / peak.clamp(min=math.ulp(1.0)))
    return (_resize(normalised, (h, w)).clamp(0, 1) * 255.0 + 0.5).floor() / 255.0
