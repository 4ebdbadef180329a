"""Image augmentations for batched observations, vectorised and on the device.

Every function takes a batched observation dict (view name -> (B, C, H, W) tensor) and returns a
new dict. Crops and shifts are pure indexing (unfold views + one advanced index), so uint8 stays
uint8 and they run on whatever device the images are on. `random_conv` and `random_overlay` (the
strong augmentations) return float in [0, 1].

One window per sample, shared by all views: the saliency view must be cut with the same window as
its eye-to-hand source (docs/decisions.md, "Saliency and crops"), and using that window for the
eye-in-hand view too keeps one rule for every view. All views of one observation must therefore
have the same height and width.
"""

from __future__ import annotations

from collections.abc import Mapping

import torch
import torch.nn.functional as F
from torch import Tensor

from dcct.data.pixels import to_unit_float
from dcct.errors import DcctError

Obs = Mapping[str, Tensor]

#: random_conv perturbs views with this many channels; others (the saliency map) pass through.
RGB_CHANNELS = 3


def _batch_geometry(obs: Obs) -> tuple[int, int, int, torch.device]:
    """Return (B, H, W, device) shared by all views, or raise if the views disagree."""
    if not obs:
        raise DcctError("empty observation dict; pass at least one view")
    shapes = {name: tuple(x.shape) for name, x in obs.items()}
    for name, shape in shapes.items():
        if len(shape) != 4:
            raise DcctError(f"view {name!r} has shape {shape}; batched views must be (B, C, H, W)")
    first = next(iter(obs.values()))
    b, _, h, w = first.shape
    if any((s[0], s[2], s[3]) != (b, h, w) for s in shapes.values()):
        raise DcctError(f"views differ in batch or image size {shapes}; render every view at the same size")
    return b, h, w, first.device


def _pick_windows(x: Tensor, top: Tensor, left: Tensor, out_h: int, out_w: int) -> Tensor:
    """Window x[b, :, top[b]:top[b]+out_h, left[b]:left[b]+out_w] of each sample b -> (B, C, out_h, out_w).

    unfold makes a view of every window position (no copy); one advanced index then copies the
    chosen window of each sample (faster on CPU than a flat `gather`; docs/performance.md).
    """
    windows = x.unfold(2, out_h, 1).unfold(3, out_w, 1)  # (B, C, nH, nW, out_h, out_w)
    batch = torch.arange(x.shape[0], device=x.device)
    return windows.permute(0, 2, 3, 1, 4, 5)[batch, top, left]


def _replicate_pad(x: Tensor, pad: int) -> Tensor:
    """Edge padding for every dtype and device (uint8 included)."""
    if x.device.type == "cpu" or x.is_floating_point():
        return F.pad(x, (pad, pad, pad, pad), mode="replicate")
    # CUDA's replication-pad kernel may lack integer types; an index gather is fast there.
    h, w = x.shape[-2:]
    rows = torch.arange(-pad, h + pad, device=x.device).clamp_(0, h - 1)
    cols = torch.arange(-pad, w + pad, device=x.device).clamp_(0, w - 1)
    return x[:, :, rows[:, None], cols[None, :]]


def crop_offsets(
    batch_size: int,
    in_size: tuple[int, int],
    out_size: int,
    device: torch.device | str = "cpu",
    generator: torch.Generator | None = None,
) -> tuple[Tensor, Tensor]:
    """Uniform top-left corners (top, left), each (B,) int64, for `out_size` windows in `in_size` images.

    Offsets run over 0..H-out_size inclusive: every window position is reachable (FERM's
    crop never drew the last one).
    """
    h, w = in_size
    if out_size > h or out_size > w:
        raise DcctError(f"crop size {out_size} is larger than the image ({h}x{w}); lower the crop size")
    top = torch.randint(0, h - out_size + 1, (batch_size,), device=device, generator=generator)
    left = torch.randint(0, w - out_size + 1, (batch_size,), device=device, generator=generator)
    return top, left


def crop_at(obs: Obs, top: Tensor, left: Tensor, out_size: int) -> dict[str, Tensor]:
    """Cut the window [top:top+out_size, left:left+out_size] of each sample, the same for every view."""
    _batch_geometry(obs)
    return {name: _pick_windows(x, top, left, out_size, out_size) for name, x in obs.items()}


def random_crop(obs: Obs, out_size: int, generator: torch.Generator | None = None) -> dict[str, Tensor]:
    """Random `out_size` crop, one window per sample shared by its views (FERM/RAD's crop)."""
    b, h, w, device = _batch_geometry(obs)
    top, left = crop_offsets(b, (h, w), out_size, device, generator)
    return crop_at(obs, top, left, out_size)


def center_crop(obs: Obs, out_size: int) -> dict[str, Tensor]:
    """The centred `out_size` window (evaluation and acting). Returns views of the input, no copy."""
    _, h, w, _ = _batch_geometry(obs)
    if out_size > h or out_size > w:
        raise DcctError(f"crop size {out_size} is larger than the image ({h}x{w}); lower the crop size")
    top, left = (h - out_size) // 2, (w - out_size) // 2
    return {name: x[:, :, top : top + out_size, left : left + out_size] for name, x in obs.items()}


def shift_offsets(
    batch_size: int, pad: int, device: torch.device | str = "cpu", generator: torch.Generator | None = None
) -> tuple[Tensor, Tensor]:
    """Random shifts (dy, dx), each (B,) int64 in 0..2*pad: the window corners in the padded image."""
    shift_y = torch.randint(0, 2 * pad + 1, (batch_size,), device=device, generator=generator)
    shift_x = torch.randint(0, 2 * pad + 1, (batch_size,), device=device, generator=generator)
    return shift_y, shift_x


def shift_at(obs: Obs, shift_y: Tensor, shift_x: Tensor, pad: int) -> dict[str, Tensor]:
    """Replicate-pad every view by `pad`, then cut each sample's same-size window at (dy, dx)."""
    _, h, w, _ = _batch_geometry(obs)
    return {name: _pick_windows(_replicate_pad(x, pad), shift_y, shift_x, h, w) for name, x in obs.items()}


def random_shift(obs: Obs, pad: int = 4, generator: torch.Generator | None = None) -> dict[str, Tensor]:
    """DrQ/SVEA random shift: replicate-pad by `pad`, then a random same-size crop, per sample.

    Integer shifts make it identical to DrQ-v2's grid_sample version. The shift is shared by the
    views of a sample, like the crop window. Keeps the dtype (uint8 stays uint8) and the shape.
    """
    b, _, _, device = _batch_geometry(obs)
    shift_y, shift_x = shift_offsets(b, pad, device, generator)
    return shift_at(obs, shift_y, shift_x, pad)


def random_conv(obs: Obs, generator: torch.Generator | None = None) -> dict[str, Tensor]:
    """SVEA's strong augmentation: a random 3x3 conv (weights ~ N(0, 1)) per sample, then sigmoid.

    As in SVEA, one 3->3 kernel is drawn per sample and applied to each of its RGB images (SVEA
    applies it to every stacked frame; here to every RGB view), with replicate padding. The
    per-sample kernels run as one grouped conv. Views that are not RGB (the saliency map) are
    not camera images, so they pass through unchanged (as float). Output: float in [0, 1].
    """
    b, h, w, device = _batch_geometry(obs)
    kernels = torch.randn(
        b * RGB_CHANNELS, RGB_CHANNELS, 3, 3, device=device, generator=generator
    )  # sample i owns rows 3i..3i+2: a (3, 3, 3, 3) kernel
    out: dict[str, Tensor] = {}
    for name, x in obs.items():
        x = to_unit_float(x)
        if x.shape[1] != RGB_CHANNELS:
            out[name] = x
            continue
        padded = F.pad(x.reshape(1, b * RGB_CHANNELS, h, w), (1, 1, 1, 1), mode="replicate")
        out[name] = torch.sigmoid(F.conv2d(padded, kernels, groups=b)).reshape(b, RGB_CHANNELS, h, w)
    return out


def random_overlay(
    obs: Obs, photographs: Tensor, alpha: float = 0.5, generator: torch.Generator | None = None
) -> dict[str, Tensor]:
    """SVEA's random overlay: (1 - alpha) * frame + alpha * photograph, per sample, on RGB views.

    `photographs` is a uint8 (N, 3, S, S) bank (`dcct.data.overlay_images.photograph_bank`) with S at
    least the frame size. Each sample draws one photograph, one frame-sized window of it and a
    horizontal flip, the same for all its RGB views (as random_conv's kernel). Views that are not
    RGB pass through unchanged (as float). Output: float in [0, 1].
    """
    b, h, w, device = _batch_geometry(obs)
    n, _, side, _ = photographs.shape
    if side < max(h, w):
        raise DcctError(f"overlay photographs are {side} px, smaller than the {h}x{w} frames; build the bank larger")
    index = torch.randint(0, n, (b,), device=device, generator=generator)
    top = torch.randint(0, side - h + 1, (b,), device=device, generator=generator)
    left = torch.randint(0, side - w + 1, (b,), device=device, generator=generator)
    flip = torch.rand(b, device=device, generator=generator) < 0.5
    windows = photographs.unfold(2, h, 1).unfold(3, w, 1).permute(0, 2, 3, 1, 4, 5)[index, top, left]
    overlay = to_unit_float(torch.where(flip[:, None, None, None], windows.flip(-1), windows))
    out: dict[str, Tensor] = {}
    for name, x in obs.items():
        x = to_unit_float(x)
        out[name] = x if x.shape[1] != RGB_CHANNELS else (1 - alpha) * x + alpha * overlay
    return out
